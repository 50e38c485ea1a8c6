"""FLORIS 4.7 as the oracle of ``model="floris-gauss"``.

FLORIS runs with ``gauss`` velocity and deflection, ``crespo_hernandez`` turbulence, ``sosfs``
combination and the GCH extras off (see ``conftest.FlorisOracle``); ``floris-gauss`` reproduces
that code, so the two must agree on every turbine quantity FLORIS exposes.

Tolerances. Both sides evaluate the same expressions in double precision and agree to about
1e-14 relative when measured; the tests leave room for a different order of floating-point
operations (compiled kernels, numexpr) but catch any modelling difference: a changed near-wake
width, x0 or TI rule moves waked powers by 1e-3 or more.

- turbine power: 1e-4 relative (the project's acceptance criterion), plus 1 W absolute so that
  powers of (almost) zero below cut-in compare;
- rotor speed, thrust coefficient, axial induction and turbine TI, which are upstream of the
  power curve: 1e-6 relative;
- single-wake functions against FLORIS's own model functions: 1e-9 relative, 1e-12 absolute.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

pytest.importorskip("floris")

from robustwf.farm import Farm  # noqa: E402
from robustwf.solver import Controls, Inflow, RotorGrid, evaluate  # noqa: E402
from robustwf.turbine import nrel5mw  # noqa: E402
from robustwf.turbine_library import library_file, library_turbine, turbine_names  # noqa: E402
from robustwf.wake import deficit, deflection, turbulence  # noqa: E402
from robustwf.wake.params import parameter_set  # noqa: E402

POWER_RTOL, POWER_ATOL = 1e-4, 1.0  # [-], [W]
STATE_RTOL = 1e-6  # [-]
D = 125.88  # rotor diameter of FLORIS's NREL 5-MW [m]


@pytest.fixture(scope="module")
def oracle(floris_factory):
    return floris_factory()


def assert_same(ours, ref, *, check_states: bool = True) -> None:
    np.testing.assert_allclose(ours.power, ref.power, rtol=POWER_RTOL, atol=POWER_ATOL,
                               err_msg="turbine power [W]")
    if not check_states:
        return
    for name in ("rotor_speed", "thrust_coefficient", "axial_induction", "turbulence_intensity"):
        np.testing.assert_allclose(getattr(ours, name), getattr(ref, name), rtol=STATE_RTOL,
                                   atol=1e-12, err_msg=name)


def run_both(oracle, x, y, ws, wd, ti, yaw, *, inflow_kw=None, rotor_grid=None, pitch=0.0,
             turbine=None):
    ws, wd, ti = (np.atleast_1d(np.asarray(v, float)) for v in (ws, wd, ti))
    ws, wd, ti = np.broadcast_arrays(ws, wd, ti)
    yaw = np.broadcast_to(np.asarray(yaw, float), (ws.size, len(x)))
    ref = oracle.run(x, y, ws, wd, ti, yaw)
    ours = evaluate(Farm(x, y, turbine or nrel5mw()), Inflow(ws, wd, ti, **(inflow_kw or {})),
                    Controls(yaw, pitch=pitch), model="floris-gauss", rotor_grid=rotor_grid)
    return ours, ref


# --- FLORIS's own regression case: three turbines in a row at 5 D -----------------------------

@pytest.mark.parametrize("yaw_first", [0.0, 5.0])
def test_floris_regression_case(oracle, yaw_first):
    x, y = np.array([0.0, 630.0, 1260.0]), np.zeros(3)
    ws = np.array([8.0, 9.0, 10.0, 11.0])
    yaw = np.zeros((4, 3))
    yaw[:, 0] = yaw_first
    ours, ref = run_both(oracle, x, y, ws, 270.0, 0.10, yaw)
    assert_same(ours, ref)
    assert np.all(ref.power[:, 1] < ref.power[:, 0])  # the case is waked: it tests the wakes


# --- random layouts, yaws, wind directions and inflows -------------------------------------------

def random_case(seed: int):
    """2-9 turbines at least 2 D apart in a 2.5 km x 1.2 km box, 3 scenarios each."""
    rng = np.random.default_rng(seed)
    n_t = int(rng.integers(2, 10))
    points: list[np.ndarray] = []
    while len(points) < n_t:
        p = rng.uniform([0.0, 0.0], [2500.0, 1200.0])
        if all(np.hypot(*(p - q)) >= 2 * D for q in points):
            points.append(p)
    xy = np.array(points)
    n_s = 3
    return dict(
        x=xy[:, 0], y=xy[:, 1],
        ws=rng.uniform(4.0, 14.0, n_s),
        wd=rng.uniform(0.0, 360.0, n_s),
        ti=rng.uniform(0.03, 0.20, n_s),
        yaw=rng.uniform(-30.0, 30.0, (n_s, n_t)),
    )


@pytest.mark.parametrize("seed", range(36))
def test_random_layouts_yaws_and_inflows(oracle, seed):
    c = random_case(seed)
    ours, ref = run_both(oracle, c["x"], c["y"], c["ws"], c["wd"], c["ti"], c["yaw"])
    assert_same(ours, ref)


def test_aligned_grid_at_every_15_degrees(oracle):
    """A 3 x 4 grid whose rows align with the wind at 0, 90, 180 and 270 deg, where rotated
    coordinates tie up to rounding and the upstream-to-downstream order is ambiguous."""
    xs, ys = np.meshgrid(np.arange(4) * 5 * D, np.arange(3) * 3 * D)
    wd = np.arange(0.0, 360.0, 15.0)
    ours, ref = run_both(oracle, xs.ravel(), ys.ravel(), 8.0, wd, 0.06, 0.0)
    assert_same(ours, ref)


def test_acc2019_layout_with_robust_yaws(oracle, acc2019):
    """The shipped case's layout (with FLORIS's D) at the paper's robust yaw set-points."""
    yaw = np.array([-24.4, -24.4, -24.4, -23.3, -23.3, -23.3, 0.0, 0.0, 0.0])
    wd = 270.0 + np.array([-4.0, -2.0, 0.0, 2.0, 4.0])
    ours, ref = run_both(oracle, acc2019.farm.x, acc2019.farm.y, 8.0, wd, 0.06, yaw)
    assert_same(ours, ref)


def test_wind_speeds_outside_the_table(oracle):
    """Below cut-in, above cut-out and beyond the table's last speed (Ct falls back to 1e-4)."""
    ws = np.array([2.0, 3.0, 25.0, 26.0, 30.0, 60.0])
    ours, ref = run_both(oracle, [0.0, 630.0, 1260.0], [0.0, 0.0, 0.0], ws, 270.0, 0.1, 0.0)
    assert_same(ours, ref)


@pytest.mark.parametrize("ti", [0.0, 0.5, 1.0])
def test_turbulence_intensity_limits(oracle, ti):
    ours, ref = run_both(oracle, [0.0, 630.0, 1260.0], [0.0, 50.0, -50.0], 8.0, 270.0, ti,
                         [[20.0, -10.0, 0.0]])
    assert_same(ours, ref)


def test_zero_pitch_leaves_floris_numbers_unchanged(oracle):
    c = random_case(99)
    ours, ref = run_both(oracle, c["x"], c["y"], c["ws"], c["wd"], c["ti"], c["yaw"],
                         pitch=np.zeros_like(c["yaw"]))
    assert_same(ours, ref)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_rotor_grid_matches_floris_turbine_grid(floris_factory, n):
    c = random_case(7)
    ours, ref = run_both(floris_factory(grid_points=n), c["x"], c["y"], c["ws"], c["wd"], c["ti"],
                         c["yaw"], rotor_grid=RotorGrid(n))
    assert_same(ours, ref)


def test_shear_reference_height_and_air_density(floris_factory):
    flow = dict(wind_shear=0.2, reference_wind_height=110.0, air_density=1.1)
    c = random_case(11)
    ours, ref = run_both(floris_factory(**flow), c["x"], c["y"], c["ws"], c["wd"], c["ti"],
                         c["yaw"], inflow_kw=dict(shear_exponent=0.2, reference_height=110.0,
                                                  air_density=1.1))
    assert_same(ours, ref)


# --- every turbine of the library ---------------------------------------------------------------

#: library name -> FLORIS 4.7's turbine_type of the same turbine, or None where FLORIS has none
#: (then FLORIS runs on a turbine definition built from the shipped windIO file's curves)
FLORIS_TURBINES = {"nrel_5mw": "nrel_5MW", "iea_3.4mw": None, "iea_10mw": "iea_10MW",
                   "iea_15mw": "iea_15MW", "iea_22mw": "iea_22MW", "dtu_10mw": None}
_LIBRARY_ORACLES: dict = {}


def floris_turbine(name: str):
    """FLORIS's own library turbine, or a cosine-loss FLORIS turbine from the windIO file."""
    if FLORIS_TURBINES[name] is not None:
        return FLORIS_TURBINES[name]
    import yaml

    w = yaml.safe_load(library_file(name).read_text())
    pc, cc = w["performance"]["power_curve"], w["performance"]["Ct_curve"]
    assert pc["power_wind_speeds"] == cc["Ct_wind_speeds"]
    return {
        "turbine_type": name, "hub_height": w["hub_height"],
        "rotor_diameter": w["rotor_diameter"], "TSR": 8.0, "operation_model": "cosine-loss",
        "power_thrust_table": {
            "ref_air_density": 1.225, "ref_tilt": 5.0, "cosine_loss_exponent_yaw": 1.88,
            "cosine_loss_exponent_tilt": 1.88, "wind_speed": pc["power_wind_speeds"],
            "power": [p / 1e3 for p in pc["power_values"]],
            "thrust_coefficient": cc["Ct_values"]},
    }


def library_oracle(floris_factory, name: str, grid_points: int = 3):
    """A copy of the floris-gauss oracle running library turbine ``name``, with the shear's
    reference height at its hub (FLORIS's default is 90 m; ours is the hub height)."""
    key = (name, grid_points)
    if key not in _LIBRARY_ORACLES:
        base = floris_factory(grid_points=grid_points)
        oracle = copy.copy(base)
        oracle.model = base.model.copy()
        oracle.model.set(turbine_type=[floris_turbine(name)],
                         reference_wind_height=library_turbine(name).hub_height)
        _LIBRARY_ORACLES[key] = oracle
    return _LIBRARY_ORACLES[key]


def scaled(c: dict, turbine) -> dict:
    """``random_case`` with the layout scaled from FLORIS's NREL 5-MW D to ``turbine``'s."""
    k = turbine.rotor_diameter / D
    return {**c, "x": c["x"] * k, "y": c["y"] * k}


def test_every_library_turbine_has_an_oracle():
    assert set(FLORIS_TURBINES) == set(turbine_names())


@pytest.mark.parametrize("name", sorted(FLORIS_TURBINES))
def test_library_turbine_curves_are_floris_curves(floris_factory, name):
    """The FLORIS model really runs the turbine: hub height and diameter as shipped."""
    oracle = library_oracle(floris_factory, name)
    t = library_turbine(name)
    farm = oracle.model.core.farm
    np.testing.assert_allclose(farm.rotor_diameters, t.rotor_diameter)
    np.testing.assert_allclose(farm.hub_heights, t.hub_height)


@pytest.mark.parametrize("name", sorted(FLORIS_TURBINES))
@pytest.mark.parametrize("seed", range(8))
def test_library_turbine_random_layouts(floris_factory, name, seed):
    t = library_turbine(name)
    c = scaled(random_case(seed), t)
    ours, ref = run_both(library_oracle(floris_factory, name), c["x"], c["y"], c["ws"], c["wd"],
                         c["ti"], c["yaw"], turbine=t)
    assert_same(ours, ref)


@pytest.mark.parametrize("name", sorted(FLORIS_TURBINES))
def test_library_turbine_row_over_the_whole_curve(floris_factory, name):
    """Three turbines in a row at 5 D from below cut-in to beyond cut-out, aligned and yawed."""
    t = library_turbine(name)
    d = t.rotor_diameter
    ws = np.array([2.0, 3.5, 5.0, 7.0, 8.0, 9.5, 11.0, 13.0, 18.0, 24.9, 26.0, 40.0])
    yaw = np.zeros((ws.size, 3))
    yaw[::2, 0] = 20.0
    ours, ref = run_both(library_oracle(floris_factory, name), [0.0, 5 * d, 10 * d],
                         [0.0, 0.3 * d, 0.0], ws, 270.0, 0.08, yaw, turbine=t)
    assert_same(ours, ref)
    assert np.any(ref.power[:, 1] < 0.9 * ref.power[:, 0])  # waked somewhere


@pytest.mark.parametrize("name", ["iea_15mw", "dtu_10mw"])
@pytest.mark.parametrize("n", [1, 2])
def test_library_turbine_rotor_grids(floris_factory, name, n):
    t = library_turbine(name)
    c = scaled(random_case(7), t)
    ours, ref = run_both(library_oracle(floris_factory, name, n), c["x"], c["y"], c["ws"],
                         c["wd"], c["ti"], c["yaw"], rotor_grid=RotorGrid(n), turbine=t)
    assert_same(ours, ref)


# --- single-wake functions against FLORIS's model functions --------------------------------------

@pytest.fixture(scope="module")
def wake_points():
    """Points from 1.5 D upstream to 25 D downstream, across +-3 D and +-1 D vertically, so
    that the near wake, x0 and the far wake are all sampled; FLORIS's 4-D array shape."""
    dx, dy, dz = np.meshgrid(np.linspace(-1.5 * D, 25 * D, 61), np.linspace(-3 * D, 3 * D, 13),
                             np.linspace(-D, D, 5), indexing="ij")
    return dx.reshape(1, 1, -1, 1), dy.reshape(1, 1, -1, 1), dz.reshape(1, 1, -1, 1)


SOURCES = [  # (projected Ct [-], TI [-], yaw [deg])
    (0.76, 0.06, 0.0), (0.76, 0.06, 25.0), (0.30, 0.15, -20.0), (0.95, 0.02, 10.0),
    (0.10, 0.30, -30.0),
]


def floris_source(ct, ti, yaw):
    full = (1, 1, 1, 1)
    return np.full(full, ct), np.full(full, ti), np.full(full, yaw)


@pytest.mark.parametrize("ct, ti, yaw", SOURCES)
def test_deflection_equals_floris_gauss_deflection(wake_points, ct, ti, yaw):
    from floris.core.wake_deflection.gauss import GaussVelocityDeflection

    dx, dy, dz = wake_points
    p = parameter_set("floris-gauss", "floris_v4")
    ct4, ti4, yaw4 = floris_source(ct, ti, yaw)
    ref = GaussVelocityDeflection(ad=2.0, bd=-0.01).function(
        np.zeros_like(ct4), np.zeros_like(ct4), yaw4.copy(), ti4, ct4, D,
        x=dx, y=dy, z=dz, freestream_velocity=np.full_like(dx, 8.0), wind_veer=0.0)
    ours = deflection.deflection_floris(dx, yaw, ct, ti, D, p.alpha, p.beta, p.ka, p.kb, 2.0, -0.01)
    np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("ct, ti, yaw", SOURCES)
def test_deficit_equals_floris_gauss_velocity_deficit(wake_points, ct, ti, yaw):
    from floris.core.wake_velocity.gauss import GaussVelocityDeficit

    dx, dy, dz = wake_points
    p = parameter_set("floris-gauss", "floris_v4")
    ct4, ti4, yaw4 = floris_source(ct, ti, yaw)
    delta = np.where(dx > 0, 0.05 * dx * np.sign(yaw), 0.0)  # any deflection field will do
    hub = 90.0
    ref = GaussVelocityDeficit().function(
        np.zeros_like(ct4), np.zeros_like(ct4), np.full_like(ct4, hub), None, delta, yaw4.copy(),
        ti4, ct4, hub, D, x=dx, y=dy, z=hub + dz, u_initial=np.full_like(dx, 8.0), wind_veer=0.0)
    ours = deficit.deficit_floris(dx, dy - delta, dz, yaw, ct, ti, D, p.alpha, p.beta, p.ka, p.kb)
    np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-12)
    assert np.max(ref) > 0.1  # the points do sample the wake


def test_crespo_hernandez_equals_floris():
    from floris.core.wake_turbulence.crespo_hernandez import CrespoHernandez

    p = parameter_set("floris-gauss", "floris_v4")
    dx = np.linspace(0.5, 20.0, 40) * D
    a, ti0 = 0.27, 0.08
    ref = CrespoHernandez(initial=p.ti_initial, constant=p.ti_constant, ai=p.ti_ai,
                          downstream=p.ti_downstream).function(ti0, dx, 0.0, D, a)
    ours = turbulence.crespo_hernandez(a, ti0, dx / D, p.ti_constant, p.ti_ai, p.ti_initial,
                                       p.ti_downstream)
    np.testing.assert_allclose(ours, ref, rtol=1e-12)
