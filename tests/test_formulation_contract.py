"""Contract tests: every registered wake formulation (and every variant of it) keeps the same
promises, so that adding one is one module, one registry line and nothing else.

- the registry, the command line's choices and the formulation's own data agree: parameter
  vector, named sets, calibration bounds (the same as :func:`robustwf.calibration.default_bounds`);
- one compiled kernel per set of pieces;
- physical invariants of :func:`robustwf.solver.evaluate` and of the flow sampling: a lone turbine
  sees the free stream, no wake acts upstream, the centre-line deficit decays downstream, a mirrored
  layout with mirrored yaw mirrors the result (no rotor offset), a batch equals its scenarios, and
  turning layout and wind together changes nothing;
- where a formulation names a FLORIS peer, FLORIS 4.7 configured that way is its oracle (turbine
  powers to 1e-4, the states upstream of the power curve to 1e-6, as in test_floris_oracle.py);
- a formulation defined outside the registry, with its own parameter type (a top-hat Jensen wake
  with one parameter), runs through the same kernels and gives its analytic answer.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace

import numba
import numpy as np
import pytest

from robustwf.calibration import default_bounds
from robustwf.cli import build_parser
from robustwf.errors import ConfigError, InputError
from robustwf.farm import Farm
from robustwf.flowfield import sample_points
from robustwf.solver import Controls, Inflow, RotorGrid, evaluate
from robustwf.turbine import nrel5mw
from robustwf.wake import kernel, registry
from robustwf.wake import turbulence as _t
from robustwf.wake.formulation import Formulation, Pieces
from robustwf.wake.models import FormulationModel, get_model, param_vector

T5 = nrel5mw()
D = T5.rotor_diameter


def variants(formulation: Formulation) -> list[Formulation]:
    """The formulation and each non-default value of each of its options."""
    out = [formulation]
    for option, values in formulation.options.items():
        out += [formulation.variant(**{option: v}) for v in list(values)[1:]]
    return out


FORMULATIONS = [v for f in registry.formulations() for v in variants(f)]
IDS = [f.pieces.label for f in FORMULATIONS]
EVERY = pytest.mark.parametrize("formulation", FORMULATIONS, ids=IDS)
PEERS = [f for f in registry.formulations() if f.floris_peer is not None]


def model_of(formulation: Formulation, params=None) -> FormulationModel:
    return FormulationModel(formulation, params)


def without_offsets(formulation: Formulation):
    """The default set with any rotor-induced lateral offset (``ad``, ``bd``) set to zero."""
    names = set(formulation.param_names)
    return replace(formulation.defaults, **{k: 0.0 for k in ("ad", "bd") if k in names})


# --- the registry and the formulation's data -----------------------------------------------------

def test_registry_names_resolve_to_their_formulations():
    assert registry.names()[0] == "bastankhah2016"  # the default model
    for name in registry.names():
        f = registry.get_formulation(name)
        assert isinstance(f, Formulation) and f.name == name
        assert get_model(name).formulation.pieces == f.pieces
    with pytest.raises(ConfigError) as err:
        registry.get_formulation("jensen")
    assert err.value.field == "model"


def test_command_line_model_choices_are_the_registry():
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    seen = 0
    for command in sub.choices.values():
        for action in command._actions:
            if "--model" in action.option_strings:
                assert list(action.choices) == registry.names()
                seen += 1
    assert seen >= 3  # the shared farm options, calibrate and validate


@pytest.mark.parametrize("formulation", registry.formulations(), ids=registry.names())
def test_parameter_vector_sets_and_bounds(formulation):
    n = formulation.n_params
    assert n == len(formulation.param_names) == len(fields(formulation.params_type))
    for name, params in formulation.parameter_sets.items():
        vec = formulation.param_vector(name)
        assert vec.shape == (formulation.n_params,)
        np.testing.assert_array_equal(vec, param_vector(params))
        np.testing.assert_array_equal(vec, [getattr(params, k) for k in formulation.param_names])
    assert formulation.resolve(None) == formulation.defaults
    bounds = formulation.calibration_bounds(D)
    assert set(bounds) <= set(formulation.param_names)
    assert all(lo < hi for lo, hi in bounds.values())
    assert bounds == default_bounds(formulation.name, D)  # calibration agrees
    with pytest.raises(ConfigError):
        formulation.parameter_set("no-such-set")


@pytest.mark.parametrize("formulation", registry.formulations(), ids=registry.names())
def test_options_and_variants(formulation):
    for option, values in formulation.options.items():
        default = next(iter(values))
        assert formulation.selected[option] == default
        assert formulation.variant(**{option: default}) is formulation
        for value in values:
            v = formulation.variant(**{option: value})
            assert v.selected[option] == value
            assert v.variant(**{option: default}).pieces == formulation.pieces
        with pytest.raises(ConfigError) as err:
            formulation.variant(**{option: "no-such-value"})
        assert err.value.field == option
    with pytest.raises(ConfigError):
        formulation.variant(no_such_option="x")


def test_one_kernel_per_set_of_pieces():
    kernels = {label: kernel.make_sweep(f.pieces) for label, f in zip(IDS, FORMULATIONS,
                                                                         strict=True)}
    assert len({id(k) for k in kernels.values()}) == len(FORMULATIONS)
    for f in FORMULATIONS:
        assert kernel.make_sweep(f.pieces) is kernels[f.pieces.label]
        assert kernel.make_sample(f.pieces) is kernel.make_sample(f.pieces)


@EVERY
def test_params_of_the_wrong_size_are_rejected(formulation):
    farm = Farm([0.0, 5 * D], [0.0, 0.0], T5)
    with pytest.raises(InputError) as err:
        evaluate(farm, model=model_of(formulation), params=np.ones(formulation.n_params + 1))
    assert err.value.field == "params"


# --- invariants -----------------------------------------------------------------------------------

@EVERY
@pytest.mark.parametrize("ws", [3.0, 8.0, 15.0])
def test_a_lone_turbine_sees_the_free_stream(formulation, ws):
    r = evaluate(Farm([0.0], [0.0], T5), Inflow(ws, 270.0, 0.07, shear_exponent=0.0),
                 model=model_of(formulation))
    assert r.rotor_speed[0, 0] == pytest.approx(ws, rel=1e-14)
    if formulation.pieces.transverse:
        # FLORIS's GCH: the rotor's own vortices add yaw-added mixing to its TI (none without
        # the mixing)
        mixing = formulation.selected.get("yaw_added_recovery", "on") == "on"
        assert (r.turbulence_intensity[0, 0] > 0.07) == mixing
        assert r.turbulence_intensity[0, 0] >= 0.07
    else:
        assert r.turbulence_intensity[0, 0] == pytest.approx(0.07, rel=1e-14)
    assert r.model == formulation.name


@EVERY
def test_no_wake_acts_upstream(formulation):
    """Adding turbines downstream leaves every turbine upstream of them exactly unchanged."""
    x, y = np.array([0.0, 800.0, 1500.0]), np.array([0.0, 60.0, -40.0])
    inflow = Inflow([7.0, 10.0], 270.0, [0.05, 0.12])
    yaw = np.array([[20.0, -10.0, 5.0], [0.0, 15.0, -25.0]])
    full = evaluate(Farm(x, y, T5), inflow, Controls(yaw), model=model_of(formulation))
    for n in (1, 2):
        part = evaluate(Farm(x[:n], y[:n], T5), inflow, Controls(yaw[:, :n]),
                        model=model_of(formulation))
        for name in ("power", "rotor_speed", "turbulence_intensity", "thrust_coefficient"):
            # rtol: the wind-frame rotation is centred on each layout's own bounding box
            np.testing.assert_allclose(getattr(part, name), getattr(full, name)[:, :n],
                                       rtol=1e-13, err_msg=name)
    assert np.all(full.power[:, 1] < full.power[:, 0])  # the layout is waked


@EVERY
@pytest.mark.parametrize("yaw", [0.0, 20.0])
def test_centre_line_deficit_decays_downstream(formulation, yaw):
    farm = Farm([0.0], [0.0], T5)
    inflow = Inflow(8.0, 270.0, 0.06, shear_exponent=0.0)
    controls = Controls([yaw])
    xs = np.linspace(6.0, 30.0, 25) * D  # the far wake
    result = evaluate(farm, inflow, controls, model=model_of(formulation))
    # follow the deflected wake: the minimum across y at each distance
    ys = np.linspace(-1.5, 1.5, 121) * D
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    u = sample_points(farm, gx, gy, T5.hub_height, inflow, controls, model_of(formulation),
                      result=result)[0].reshape(gx.shape)
    centre = u.min(axis=1)
    assert np.all(centre < 8.0)
    assert np.all(np.diff(centre) > 0.0)
    upstream = sample_points(farm, [-2 * D, -0.5 * D], [0.0, 0.3 * D], [T5.hub_height] * 2,
                             inflow, controls, model_of(formulation), result=result)
    np.testing.assert_array_equal(upstream, 8.0)


@EVERY
def test_mirrored_layout_and_yaw_mirror_the_result(formulation):
    """Exact without transverse velocities; with them (GCH) the wake-rotation vortex turns one
    way whatever the yaw, so the test removes it (a huge tip-speed ratio) and allows for FLORIS's
    0.001 m offset of the vortex axes."""
    params, rtol = without_offsets(formulation), 1e-12
    if formulation.pieces.transverse:
        params, rtol = replace(params, tip_speed_ratio=1e12), 1e-6
    m = model_of(formulation, params)
    x, y = np.array([0.0, 700.0, 1400.0, 1450.0]), np.array([0.0, 90.0, -50.0, 300.0])
    inflow = Inflow([8.0, 11.0], 270.0, [0.06, 0.1])
    yaw = np.array([[25.0, -10.0, 0.0, 5.0], [-15.0, 20.0, 10.0, 0.0]])
    a = evaluate(Farm(x, y, T5), inflow, Controls(yaw), model=m)
    b = evaluate(Farm(x, -y, T5), inflow, Controls(-yaw), model=m)
    np.testing.assert_allclose(b.power, a.power, rtol=rtol)
    np.testing.assert_allclose(b.turbulence_intensity, a.turbulence_intensity, rtol=rtol)


@EVERY
def test_a_batch_equals_its_scenarios_one_by_one(formulation):
    rng = np.random.default_rng(3)
    n_s, farm = 5, Farm(rng.uniform(0, 2000, 6), rng.uniform(-300, 300, 6), T5)
    ws, wd, ti = rng.uniform(5, 12, n_s), rng.uniform(250, 290, n_s), rng.uniform(0.04, 0.15, n_s)
    yaw = rng.uniform(-25, 25, (n_s, 6))
    m = model_of(formulation)
    params = np.stack([m.param_vector() * rng.uniform(0.9, 1.1, formulation.n_params)
                       for _ in range(n_s)])
    batch = evaluate(farm, Inflow(ws, wd, ti), Controls(yaw), m, params=params)
    for s in range(n_s):
        one = evaluate(farm, Inflow(ws[s], wd[s], ti[s]), Controls(yaw[s]), m,
                       params=params[s])
        np.testing.assert_allclose(one.power[0], batch.power[s], rtol=1e-13)


@EVERY
def test_turning_layout_and_wind_together_changes_nothing(formulation):
    x, y = np.array([0.0, 650.0, 1300.0, 600.0]), np.array([0.0, 40.0, -30.0, 500.0])
    m = model_of(formulation)
    yaw = Controls([15.0, -5.0, 0.0, 10.0])
    a = evaluate(Farm(x, y, T5), Inflow(8.0, 270.0, 0.08), yaw, m)
    theta = np.deg2rad(37.0)  # the wind turns 37 deg clockwise, the layout with it
    xr, yr = x * np.cos(theta) + y * np.sin(theta), -x * np.sin(theta) + y * np.cos(theta)
    b = evaluate(Farm(xr, yr, T5), Inflow(8.0, 307.0, 0.08), yaw, m)
    np.testing.assert_allclose(b.power, a.power, rtol=1e-9)


@EVERY
def test_sampling_at_the_rotor_points(formulation):
    """Exact for one TI per rotor; within 1 % where the formulation keeps one per point (the
    sampling uses the rotor-mean TI of each source)."""
    x, y = np.array([0.0, 5 * D, 10 * D]), np.array([0.0, 0.3 * D, -0.2 * D])
    farm, inflow, controls = Farm(x, y, T5), Inflow(8.0, 270.0, 0.07), Controls([15.0, -10.0, 0.0])
    grid = RotorGrid(3, 0.5)
    m = model_of(formulation)
    res = evaluate(farm, inflow, controls, m, grid)
    dy, dz = grid.offsets(D)
    rtol = 1e-12 if not formulation.pieces.per_point_ti else 1e-2
    for j in (1, 2):
        u = sample_points(farm, x[j] + 0.0 * dy, y[j] + dy, T5.hub_height + dz, inflow, controls,
                          m, result=res)
        np.testing.assert_allclose(np.cbrt(np.mean(u[0] ** 3)), res.rotor_speed[0, j], rtol=rtol)


# --- FLORIS as the oracle of every formulation that names a peer ---------------------------------

class PeerOracle:
    """FLORIS 4.7 configured by a formulation's ``floris_peer`` (NREL 5-MW, 3 x 3 grid)."""

    def __init__(self, peer):
        from floris import FlorisModel

        d = FlorisModel("defaults").core.as_dict()
        d["logging"]["console"]["enable"] = False
        for key, value in peer.items():
            d["wake"][key] = dict(value) if isinstance(value, Mapping) else value
        self.model = FlorisModel(d)

    def run(self, x, y, ws, wd, ti, yaw):
        fm = self.model
        fm.set(layout_x=x, layout_y=y, wind_speeds=ws, wind_directions=wd,
               turbulence_intensities=ti, yaw_angles=yaw)
        fm.run()
        return dict(power=fm.get_turbine_powers(), rotor_speed=fm.turbine_average_velocities,
                    thrust_coefficient=fm.get_turbine_thrust_coefficients(),
                    axial_induction=fm.get_turbine_ais(),
                    turbulence_intensity=fm.get_turbine_TIs())


@pytest.mark.skipif(not PEERS, reason="no registered formulation names a FLORIS peer")
@pytest.mark.parametrize("formulation", PEERS, ids=[f.name for f in PEERS])
@pytest.mark.parametrize("seed", range(4))
def test_floris_peer_is_the_oracle(formulation, seed):
    pytest.importorskip("floris")
    rng = np.random.default_rng(100 + seed)
    n_t, n_s = int(rng.integers(2, 8)), 3
    x, y = rng.uniform(0, 2500, n_t), rng.uniform(0, 1200, n_t)
    keep = [i for i in range(n_t) if all(np.hypot(x[i] - x[j], y[i] - y[j]) >= 2 * D
                                         for j in range(i))]
    x, y = x[keep], y[keep]
    ws, wd, ti = rng.uniform(4, 14, n_s), rng.uniform(0, 360, n_s), rng.uniform(0.03, 0.2, n_s)
    yaw = rng.uniform(-30, 30, (n_s, x.size))
    ref = PeerOracle(formulation.floris_peer).run(x, y, ws, wd, ti, yaw)
    ours = evaluate(Farm(x, y, T5), Inflow(ws, wd, ti), Controls(yaw), model_of(formulation))
    np.testing.assert_allclose(ours.power, ref["power"], rtol=1e-4, atol=1.0)
    for name in ("rotor_speed", "thrust_coefficient", "axial_induction", "turbulence_intensity"):
        np.testing.assert_allclose(getattr(ours, name), ref[name], rtol=1e-6, atol=1e-12,
                                   err_msg=name)


# --- a formulation from outside the registry -----------------------------------------------------

@dataclass(frozen=True)
class JensenParams:
    """Top-hat wake expansion k [-]."""

    k: float = 0.05


@numba.njit(cache=True)
def _jensen_thrust(ct, yaw_deg):
    return ct, 0.5 * (1.0 - math.sqrt(1.0 - ct))


@numba.njit(cache=True)
def _jensen_source(prm, yaw_deg, ct, ti, diameter):
    return (prm[0],)


@numba.njit(cache=True)
def _jensen_deflection(prm, src, dx, yaw_deg, ct, ti, diameter):
    return 0.0


@numba.njit(cache=True)
def _jensen_deficit(prm, src, dx, dy, dz, yaw_deg, ct, ti, diameter):
    grow = 1.0 + 2.0 * src[0] * dx / diameter
    if dx <= 0.0 or math.hypot(dy, dz) > 0.5 * diameter * grow:
        return 0.0
    return (1.0 - math.sqrt(1.0 - ct)) / (grow * grow)


@numba.njit(cache=True)
def _no_fraction(src, dx, dyc, delta, yaw_deg, diameter, hits, n_p):
    return 0.0


@numba.njit(cache=True)
def _no_added_ti(prm, ai, ti_ambient, ti_source, dx, diameter, reach):
    return 0.0


@numba.njit(cache=True)
def _linear_add(total, v):
    return total + v


@numba.njit(cache=True)
def _linear_total(total):
    return total


JENSEN = Formulation(
    name="jensen-test",
    summary="Jensen (1983) top-hat wake, linear superposition, no added turbulence",
    pieces=Pieces(label="jensen-test", thrust=_jensen_thrust, source=_jensen_source,
                  deflection=_jensen_deflection, deficit=_jensen_deficit,
                  add_deficit=_linear_add, combined_deficit=_linear_total,
                  rotor_fraction=_no_fraction, added_ti=_no_added_ti, combine_ti=_t.combine_max,
                  per_point_ti=False, ti_lateral_reach=math.inf),
    params_type=JensenParams,
    parameter_sets={"default": JensenParams()},
    default_set="default",
    bounds={"k": (0.01, 0.1)},
)


def test_a_new_formulation_needs_no_other_change():
    m = FormulationModel(JENSEN, JensenParams(k=0.075))
    assert m.name == "jensen-test" and m.param_vector().tolist() == [0.075]
    farm = Farm([0.0, 5 * D, 10 * D], [0.0, 0.0, 0.0], T5)
    r = evaluate(farm, Inflow(8.0, 270.0, 0.06, shear_exponent=0.0), model=m)
    ct0 = r.thrust_coefficient[0, 0]
    expected = 8.0 * (1.0 - (1.0 - math.sqrt(1.0 - ct0)) / (1.0 + 2.0 * 0.075 * 5.0) ** 2)
    assert r.rotor_speed[0, 1] == pytest.approx(expected, rel=1e-12)
    assert np.all(r.turbulence_intensity == 0.06)
    # one parameter: a (S, 1) parameter matrix, and the sampling, work as for any other
    s = evaluate(farm, Inflow([8.0, 8.0], 270.0, 0.06, shear_exponent=0.0), model=m,
                 params=[[0.075], [0.02]])
    np.testing.assert_array_equal(s.power[0], r.power[0])
    assert s.power[1, 1] < s.power[0, 1]
    u = sample_points(farm, 5 * D, 0.0, T5.hub_height, Inflow(8.0, 270.0, 0.06,
                                                             shear_exponent=0.0), model=m)
    assert u[0, 0] == pytest.approx(expected, rel=1e-12)
    with pytest.raises(ConfigError):
        FormulationModel(JENSEN, registry.get_formulation("bastankhah2016").defaults)
