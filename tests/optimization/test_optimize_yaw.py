"""The robust yaw optimiser: reductions between problems, bounds, symmetry, frames, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robustwf.errors import InputError
from robustwf.farm import Farm
from robustwf.optimization import (
    Scenarios,
    optimize_yaw,
    posterior_scenarios,
    wind_direction_scenarios,
)
from robustwf.optimization.problem import YawProblem
from robustwf.solver import Controls, Inflow, evaluate
from robustwf.turbine import nrel5mw

D = 125.88


@pytest.fixture(scope="module")
def row3() -> Farm:
    """Three turbines in a row, 5 D apart along x."""
    return Farm([0.0, 5 * D, 10 * D], [0.0, 0.0, 0.0], nrel5mw())


@pytest.fixture(scope="module")
def oblique() -> Scenarios:
    """Wind 5 deg off the row, sigma 3 deg: a non-degenerate robust problem."""
    return wind_direction_scenarios(Inflow(8.0, 275.0, 0.06), 3.0)


def _local_optimum(farm, model, inflow, yaw, bounds, step=0.5, rtol=1e-5):
    """No single-turbine move of +-step [deg] within the bounds improves the power by rtol."""
    base = evaluate(farm, inflow, Controls(yaw=yaw), model).farm_power[0]
    rows = []
    for t in range(yaw.size):
        for s in (-step, step):
            y = yaw.copy()
            y[t] = np.clip(y[t] + s, bounds[0], bounds[1])
            rows.append(y)
    rows = np.array(rows)
    u, wd, ti = inflow.arrays()
    many = Inflow(
        np.repeat(u, len(rows)),
        np.repeat(wd, len(rows)),
        np.repeat(ti, len(rows)),
        inflow.air_density,
        inflow.shear_exponent,
        inflow.reference_height,
    )
    moved = evaluate(farm, many, Controls(yaw=rows), model).farm_power
    return np.all(moved <= base * (1 + rtol))


# ---------------------------------------------------------------- one scenario = deterministic
@pytest.mark.parametrize("wd", [270.0, 276.0])
def test_one_scenario_equals_the_deterministic_problem(acc2019, wd):
    inflow = Inflow(8.0, wd, 0.06, shear_exponent=0.0)
    as_inflow = optimize_yaw(acc2019.farm, acc2019.model, inflow)
    one = Scenarios([8.0], [wd], [0.06], [1.0], wd, shear_exponent=0.0)
    results = [
        as_inflow,
        optimize_yaw(acc2019.farm, acc2019.model, wind_direction_scenarios(inflow, 0.0)),
        optimize_yaw(acc2019.farm, acc2019.model, one, yaw_frame="heading"),
        optimize_yaw(acc2019.farm, acc2019.model, one, yaw_frame="wind"),
    ]
    for r in results:
        assert r.scenarios.n_scenarios == 1
        np.testing.assert_allclose(r.yaw, as_inflow.yaw, atol=1e-12)
        assert r.expected_farm_power == pytest.approx(as_inflow.expected_farm_power, rel=1e-12)
    direct = evaluate(acc2019.farm, inflow, Controls(yaw=as_inflow.yaw), acc2019.model)
    assert as_inflow.expected_farm_power == pytest.approx(direct.farm_power[0], rel=1e-12)
    assert as_inflow.gain > 0
    assert _local_optimum(acc2019.farm, acc2019.model, inflow, as_inflow.yaw, (-25.0, 25.0))


def test_deterministic_270_is_the_known_bound_solution(acc2019):
    r = optimize_yaw(acc2019.farm, acc2019.model, Inflow(8.0, 270.0, 0.06, shear_exponent=0.0))
    np.testing.assert_allclose(np.abs(r.yaw[:6]), 25.0)
    np.testing.assert_allclose(r.yaw[6:], 0.0, atol=1e-6)


# ---------------------------------------------------------------- CVaR limits
@pytest.fixture(scope="module")
def expected_result(row3, oblique):
    return optimize_yaw(row3, "floris-gauss", oblique, "expected")


@pytest.fixture(scope="module")
def worst_result(row3, oblique):
    return optimize_yaw(row3, "floris-gauss", oblique, "worst")


def test_cvar_alpha_to_zero_is_the_expected_power_result(row3, oblique, expected_result):
    r = optimize_yaw(row3, "floris-gauss", oblique, "cvar", alpha=1e-9)
    assert r.objective_value == pytest.approx(expected_result.objective_value, rel=2e-5)
    assert r.expected_farm_power == pytest.approx(expected_result.expected_farm_power, rel=2e-5)
    np.testing.assert_allclose(r.yaw, expected_result.yaw, atol=0.5)


def test_cvar_alpha_to_one_is_the_worst_case_result(row3, oblique, worst_result):
    # 1 - alpha below the smallest scenario weight: CVaR is the worst case exactly
    r = optimize_yaw(row3, "floris-gauss", oblique, "cvar", alpha=0.99)
    assert r.objective_value == pytest.approx(worst_result.objective_value, rel=2e-5)
    assert r.objective_value == pytest.approx(r.farm_power.min(), rel=1e-12)
    np.testing.assert_allclose(r.yaw, worst_result.yaw, atol=0.5)


def test_risk_measures_are_ordered(row3, oblique, expected_result, worst_result):
    cvar = optimize_yaw(row3, "floris-gauss", oblique, "cvar", alpha=0.6)
    # each optimum is best in its own measure
    assert expected_result.expected_farm_power >= cvar.expected_farm_power * (1 - 1e-6)
    assert expected_result.expected_farm_power >= worst_result.expected_farm_power * (1 - 1e-6)
    assert worst_result.objective_value >= cvar.farm_power.min() * (1 - 1e-6)
    assert worst_result.objective_value >= expected_result.farm_power.min() * (1 - 1e-6)


def test_batched_polish_agrees_with_scipy_lbfgsb(row3, oblique, expected_result):
    r = optimize_yaw(row3, "floris-gauss", oblique, options={"polish": "lbfgsb"})
    assert r.objective_value == pytest.approx(expected_result.objective_value, rel=2e-5)
    np.testing.assert_allclose(r.yaw, expected_result.yaw, atol=0.5)


@pytest.mark.parametrize("objective, alpha", [("expected", 0.9), ("cvar", 0.6), ("worst", 1.0)])
def test_scp_agrees_with_fast(row3, oblique, objective, alpha):
    fast = optimize_yaw(row3, "floris-gauss", oblique, objective, alpha=alpha)
    scp = optimize_yaw(row3, "floris-gauss", oblique, objective, alpha=alpha, solver="scp")
    assert scp.solver == "scp" and scp.status == "converged"
    assert scp.objective_value == pytest.approx(fast.objective_value, rel=1e-4)
    np.testing.assert_allclose(scp.yaw, fast.yaw, atol=1.0)


# ---------------------------------------------------------------- bounds
LOW = np.array([-25.0, -5.0, 0.0, -10.0, 3.0, -25.0, -1.0, 0.0, -20.0])
HIGH = np.array([25.0, 5.0, 0.0, 10.0, 15.0, -20.0, 1.0, 0.0, 20.0])


@pytest.mark.parametrize("solver", ["fast", "scp"])
@pytest.mark.parametrize("objective", ["expected", "cvar", "worst"])
@pytest.mark.parametrize("frame", ["heading", "wind"])
def test_bounds_are_always_respected(acc2019, solver, objective, frame):
    sc = wind_direction_scenarios(Inflow(8.0, 273.0, 0.06, shear_exponent=0.0), 2.0)
    r = optimize_yaw(
        acc2019.farm,
        acc2019.model,
        sc,
        objective,
        alpha=0.7,
        bounds=np.stack([LOW, HIGH], axis=1),
        yaw_frame=frame,
        solver=solver,
    )
    assert np.all(r.yaw >= LOW) and np.all(r.yaw <= HIGH)


def test_pitch_bounds_are_respected_and_pitch_never_hurts(acc2019):
    sc = wind_direction_scenarios(Inflow(8.0, 270.0, 0.06, shear_exponent=0.0), 2.0)
    yaw_only = optimize_yaw(acc2019.farm, acc2019.model, sc)
    both = optimize_yaw(acc2019.farm, acc2019.model, sc, pitch_bounds=(0.0, 5.0))
    assert np.all(both.pitch >= 0.0) and np.all(both.pitch <= 5.0)
    assert np.all(np.abs(both.yaw) <= 25.0)
    assert both.expected_farm_power >= yaw_only.expected_farm_power * (1 - 1e-6)


# ---------------------------------------------------------------- symmetry
def test_mirrored_problem_gives_the_mirrored_solution():
    x = np.array([0.0, 5 * D, 5 * D, 10 * D])
    y = np.array([0.0, 0.4 * D, -3.0 * D, -0.5 * D])
    farm, mirror = Farm(x, y, nrel5mw()), Farm(x, -y, nrel5mw())
    sc = wind_direction_scenarios(Inflow(8.0, 276.0, 0.06), 2.0)
    sc_m = wind_direction_scenarios(Inflow(8.0, 264.0, 0.06), 2.0)
    r = optimize_yaw(farm, "floris-gauss", sc)
    r_m = optimize_yaw(mirror, "floris-gauss", sc_m)
    np.testing.assert_allclose(r_m.yaw, -r.yaw, atol=0.05)
    assert r_m.expected_farm_power == pytest.approx(r.expected_farm_power, rel=1e-6)


def test_symmetric_farm_gives_symmetric_solutions():
    # two identical rows 20 D apart: the same problem twice
    x = np.array([0.0, 5 * D, 10 * D] * 2)
    y = np.repeat([0.0, 20 * D], 3)
    farm = Farm(x, y, nrel5mw())
    sc = wind_direction_scenarios(Inflow(8.0, 270.0, 0.06), 2.0)
    r = optimize_yaw(farm, "floris-gauss", sc)
    np.testing.assert_allclose(np.abs(r.yaw[:3]), np.abs(r.yaw[3:]), atol=0.05)
    # and the mirror image of the optimum (yaw -> -yaw) is worth exactly as much
    p = YawProblem(farm, "floris-gauss", sc)
    values, _ = p.evaluate(np.stack([r.yaw, -r.yaw]))
    assert values[1] == pytest.approx(values[0], rel=1e-12)


# ---------------------------------------------------------------- frames and scenarios
def test_heading_frame_holds_the_nacelle_heading(acc2019):
    sc = wind_direction_scenarios(Inflow(8.0, 272.0, 0.06, shear_exponent=0.0), 2.0)
    r = optimize_yaw(acc2019.farm, acc2019.model, sc, yaw_frame="heading")
    misalignment = r.yaw[None, :] + sc.wind_direction_offset[:, None]
    direct = evaluate(acc2019.farm, sc.inflow(), Controls(yaw=misalignment), acc2019.model)
    np.testing.assert_allclose(r.farm_power, direct.farm_power, rtol=1e-12)
    np.testing.assert_allclose(r.heading, 272.0 - r.yaw)


def test_wind_frame_holds_the_misalignment(acc2019):
    sc = wind_direction_scenarios(Inflow(8.0, 272.0, 0.06, shear_exponent=0.0), 2.0)
    r = optimize_yaw(acc2019.farm, acc2019.model, sc, yaw_frame="wind")
    direct = evaluate(acc2019.farm, sc.inflow(), Controls(yaw=r.yaw), acc2019.model)
    np.testing.assert_allclose(r.farm_power, direct.farm_power, rtol=1e-12)


def test_posterior_scenarios_drive_the_optimiser(acc2019):
    sc = posterior_scenarios([8.2, 0.065, 271.0], np.diag([0.04, 1e-4, 4.0]))
    r = optimize_yaw(acc2019.farm, acc2019.model, sc)
    assert r.scenarios.n_scenarios == 7
    assert r.objective_value >= r.baseline_objective_value
    np.testing.assert_allclose(r.expected_farm_power, sc.weights @ r.farm_power)


@pytest.mark.parametrize("solver", ["fast", "scp"])
def test_travel_penalty_keeps_yaw_near_the_current_setpoints(acc2019, solver):
    sc = wind_direction_scenarios(Inflow(8.0, 270.0, 0.06, shear_exponent=0.0), 2.0)
    current = np.full(9, 3.0)
    free = optimize_yaw(acc2019.farm, acc2019.model, sc, current_yaw=current, solver=solver)
    tied = optimize_yaw(
        acc2019.farm,
        acc2019.model,
        sc,
        current_yaw=current,
        yaw_travel_penalty=1e6,
        solver=solver,
    )
    assert np.abs(free.yaw - current).max() > 10.0
    np.testing.assert_allclose(tied.yaw, current, atol=0.5)
    assert tied.penalty >= 0.0 and free.penalty == 0.0
    mild = optimize_yaw(
        acc2019.farm,
        acc2019.model,
        sc,
        current_yaw=current,
        yaw_travel_penalty=50.0,
        solver=solver,
    )
    tied_t, mild_t, free_t = (np.sum((r.yaw - current) ** 2) for r in (tied, mild, free))
    assert tied_t <= mild_t <= free_t + 1e-9


# ---------------------------------------------------------------- result object and batching
def test_result_bookkeeping(acc2019):
    sc = wind_direction_scenarios(acc2019.inflow, 2.0)
    r = optimize_yaw(acc2019.farm, acc2019.model, sc)
    base = evaluate(
        acc2019.farm,
        sc.inflow(),
        Controls(yaw=np.tile(270.0, 9), yaw_frame="heading"),
        acc2019.model,
    )
    np.testing.assert_allclose(r.baseline_farm_power, base.farm_power, rtol=1e-12)
    assert r.baseline_expected_farm_power == pytest.approx(sc.weights @ base.farm_power)
    assert r.gain == pytest.approx(r.expected_farm_power / r.baseline_expected_farm_power - 1)
    assert r.model_evaluations == r.evaluations * sc.n_scenarios
    assert 0 < r.solver_calls < 60 < r.evaluations
    assert r.wall_time > 0 and r.iterations > 0 and r.status in ("converged", "stopped")
    payload = json.loads(json.dumps(r.to_dict()))
    for key in (
        "yaw_deg",
        "expected_farm_power_W",
        "baseline_expected_farm_power_W",
        "gain_pct",
        "evaluations",
        "wall_s",
    ):
        assert key in payload


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"bounds": (10.0, -10.0)}, "bounds"),
        ({"bounds": (np.nan, 10.0)}, "bounds"),
        ({"bounds": np.zeros((3, 2))}, "bounds"),
        ({"bounds": (-95.0, 95.0)}, "bounds"),
        ({"pitch_bounds": (5.0, 0.0)}, "pitch_bounds"),
        ({"objective": "median"}, "objective"),
        ({"objective": "cvar", "alpha": 1.2}, "alpha"),
        ({"alpha": np.nan, "objective": "cvar"}, "alpha"),
        ({"solver": "genetic"}, "solver"),
        ({"yaw_frame": "compass"}, "yaw_frame"),
        ({"x0": [np.nan] * 9}, "x0"),
        ({"current_yaw": [0.0] * 8}, "current_yaw"),
        ({"current_yaw": [np.nan] * 9}, "current_yaw"),
        ({"yaw_travel_penalty": -1.0}, "yaw_travel_penalty"),
        ({"options": {"no_such_option": 1}}, "options"),
        ({"options": {"fd_step": 0.0}}, "fd_step"),
        ({"options": {"refine_steps": (1.0, -0.5)}}, "refine_steps"),
        ({"options": {"maxiter": 0}}, "maxiter"),
        ({"options": {"polish": "newton"}}, "polish"),
        ({"solver": "scp", "options": {"trust_radius": np.nan}}, "trust_radius"),
    ],
)
def test_bad_input_is_a_clear_error(acc2019, kwargs, field):
    sc = wind_direction_scenarios(acc2019.inflow, 2.0)
    kwargs = dict(kwargs)
    objective = kwargs.pop("objective", "expected")
    with pytest.raises(InputError) as info:
        optimize_yaw(acc2019.farm, acc2019.model, sc, objective, **kwargs)
    assert field in info.value.field


@pytest.mark.parametrize("objective", ["expected", "cvar", "worst"])
@pytest.mark.parametrize("penalty", [0.0, 10.0])
def test_scp_subproblem_is_dpp(acc2019, objective, penalty):
    from robustwf.optimization.scp import build_subproblem

    sc = wind_direction_scenarios(acc2019.inflow, 2.0)
    p = YawProblem(acc2019.farm, acc2019.model, sc, objective, 0.8, yaw_travel_penalty=penalty)
    sub = build_subproblem(p)
    assert sub.is_dcp(dpp=True)


def test_negative_sigma_and_nan_inflow_are_clear_errors(acc2019):
    with pytest.raises(InputError) as info:
        wind_direction_scenarios(acc2019.inflow, -2.0)
    assert info.value.field == "sigma"
    with pytest.raises(InputError):
        optimize_yaw(acc2019.farm, acc2019.model, Inflow(np.nan, 270.0, 0.06))
    with pytest.raises(InputError):
        optimize_yaw(acc2019.farm, acc2019.model, {"wind_speed": 8.0})
