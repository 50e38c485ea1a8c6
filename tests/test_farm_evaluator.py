"""The prepared evaluator :class:`robustwf.solver.FarmEvaluator`: its solves equal
:func:`robustwf.solver.evaluate`'s bit for bit, a solve limited to target turbines equals the
full solve where it solves, and it refuses what :func:`evaluate` refuses."""

from __future__ import annotations

import numpy as np
import pytest

from robustwf.errors import InputError
from robustwf.farm import Farm
from robustwf.solver import Controls, CubatureGrid, FarmEvaluator, Inflow, RotorGrid, evaluate
from robustwf.turbine import nrel5mw

T5 = nrel5mw()
MODELS = ["bastankhah2016", "floris-gauss", "floris-gch"]
FIELDS = ("rotor_speed", "turbulence_intensity", "thrust_coefficient", "axial_induction", "power")


def farm_and_scenarios(seed: int, n_s: int = 6, n_t: int = 8):
    """A random layout and S random inflows, yaw and (partly non-zero) pitch."""
    rng = np.random.default_rng(seed)
    farm = Farm(rng.uniform(0.0, 2500.0, n_t), rng.uniform(-600.0, 600.0, n_t), T5)
    inflow = (rng.uniform(4.0, 14.0, n_s), rng.uniform(0.0, 360.0, n_s),
              rng.uniform(0.03, 0.15, n_s))
    yaw = rng.uniform(-25.0, 25.0, (n_s, n_t))
    pitch = np.where(rng.uniform(size=(n_s, n_t)) < 0.3, rng.uniform(0.0, 3.0, (n_s, n_t)), 0.0)
    return farm, inflow, yaw, pitch


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("grid", [RotorGrid(), CubatureGrid(3)], ids=["square3", "cubature3"])
def test_solve_equals_evaluate_bit_for_bit(model, grid):
    farm, (u, wd, ti), yaw, pitch = farm_and_scenarios(3)
    ev = FarmEvaluator(farm, model, grid, air_density=1.2, shear_exponent=0.09)
    got = ev.solve(u, wd, ti, yaw, pitch)
    want = evaluate(farm, Inflow(u, wd, ti, air_density=1.2, shear_exponent=0.09),
                    Controls(yaw=yaw, pitch=pitch), model, grid)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    assert got.extra.keys() == want.extra.keys()
    for name in want.extra:
        np.testing.assert_array_equal(got.extra[name], want.extra[name], err_msg=name)
    # a second call on the same evaluator is the same again (nothing set up is consumed)
    again = ev.solve(u, wd, ti, yaw, pitch)
    np.testing.assert_array_equal(again.power, want.power)


@pytest.mark.parametrize("model", MODELS)
def test_targets_solve_what_the_target_depends_on(model):
    farm, (u, wd, ti), yaw, pitch = farm_and_scenarios(5, n_s=8, n_t=8)
    ev = FarmEvaluator(farm, model, CubatureGrid(3))
    full = ev.solve(u, wd, ti, yaw, pitch)
    targets = np.arange(8)[::-1].copy()
    part = ev.solve(u, wd, ti, yaw, pitch, targets=targets)
    rows = np.arange(8)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(part, name)[rows, targets],
                                      getattr(full, name)[rows, targets], err_msg=name)
        got = getattr(part, name)
        solved = np.isfinite(got)
        np.testing.assert_array_equal(got[solved], getattr(full, name)[solved], err_msg=name)
    # the turbines downstream of a target are not solved: some entries are NaN
    assert np.isnan(part.rotor_speed).any()
    assert np.isfinite(part.rotor_speed[rows, targets]).all()


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("with_targets", [False, True])
def test_unchecked_solve_equals_the_checked_one(model, with_targets):
    farm, (u, wd, ti), yaw, pitch = farm_and_scenarios(7, n_s=8, n_t=8)
    wd[0] = -20.0  # outside [0, 360): wrapped on both paths
    ev = FarmEvaluator(farm, model, CubatureGrid(3), shear_exponent=0.08)
    targets = np.arange(8)[::-1].copy() if with_targets else None
    want = ev.solve(u, wd, ti, yaw, pitch, targets=targets)
    got = ev.solve(u, wd, ti, yaw, pitch, targets=targets, check=False)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    np.testing.assert_array_equal(got.wind_direction, want.wind_direction)
    no_power = ev.solve(u, wd, ti, yaw, pitch, targets=targets, check=False, power=False)
    assert np.isnan(no_power.power).all()
    np.testing.assert_array_equal(no_power.rotor_speed, want.rotor_speed)


def test_the_most_upstream_target_solves_one_turbine():
    farm = Farm([0.0, 630.0, 1260.0], [0.0, 0.0, 0.0], T5)
    ev = FarmEvaluator(farm, "bastankhah2016")
    part = ev.solve([8.0], [270.0], [0.06], targets=np.array([0]))
    assert np.isfinite(part.rotor_speed[0, 0])
    assert np.isnan(part.rotor_speed[0, 1:]).all()
    assert np.isnan(part.power[0, 1:]).all()


def test_scalars_broadcast_as_in_evaluate():
    farm, _, yaw, _ = farm_and_scenarios(7, n_s=4)
    ev = FarmEvaluator(farm, "floris-gauss")
    got = ev.solve(9.0, 265.0, 0.08, yaw)
    want = evaluate(farm, Inflow(9.0, 265.0, 0.08), Controls(yaw=yaw), "floris-gauss")
    np.testing.assert_array_equal(got.power, want.power)
    # directions outside [0, 360) are wrapped as Inflow wraps them
    wrapped = ev.solve([9.0], [265.0 - 720.0], [0.08], yaw[:1])
    np.testing.assert_array_equal(wrapped.power, want.power[:1])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"wind_speed": [np.nan, 8.0]}, "wind_speed"),
        ({"wind_speed": [-1.0, 8.0]}, "wind_speed"),
        ({"wind_direction": [270.0, np.inf]}, "wind_direction"),
        ({"turbulence_intensity": [0.06, 1.5]}, "turbulence_intensity"),
        ({"wind_speed": [8.0, 8.0, 8.0]}, "inflow"),
        ({"yaw": 95.0}, "yaw"),
        ({"yaw": np.nan}, "yaw"),
        ({"pitch": 91.0}, "pitch"),
        ({"yaw": np.zeros((2, 5))}, "yaw"),
        ({"targets": [0, 1.5]}, "targets"),
        ({"targets": np.array([0, 3])}, "targets"),
        ({"targets": np.array([0])}, "targets"),
    ],
)
def test_bad_inputs_are_refused_with_the_field(kwargs, field):
    farm = Farm([0.0, 630.0, 1260.0], [0.0, 0.0, 0.0], T5)
    ev = FarmEvaluator(farm)
    args = {"wind_speed": [8.0, 8.0], "wind_direction": [270.0, 270.0],
            "turbulence_intensity": [0.06, 0.06], **kwargs}
    with pytest.raises(InputError) as err:
        ev.solve(**args)
    assert err.value.field == field


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"air_density": 0.0}, "air_density"), ({"shear_exponent": np.nan}, "shear_exponent"),
     ({"reference_height": -1.0}, "reference_height")],
)
def test_bad_settings_are_refused(kwargs, field):
    with pytest.raises(InputError) as err:
        FarmEvaluator(Farm([0.0, 630.0], [0.0, 0.0], T5), **kwargs)
    assert err.value.field == field
