"""Scenario-based robust yaw optimisation.

:func:`optimize_yaw` maximises a risk measure of the farm power over weighted scenarios of the
ambient conditions (:mod:`~robustwf.optimization.scenarios`): the expected power (Rott et al.
2018; the 2019 tutorial's robust optimisation), the CVaR of the power loss, or the worst case
(:mod:`~robustwf.optimization.objectives`). Two solvers share one batched problem
(:mod:`~robustwf.optimization.problem`): ``"fast"`` (:mod:`~robustwf.optimization.fast`,
default) and ``"scp"``, a cvxpy sequential convex programme
(:mod:`~robustwf.optimization.scp`).

Example
-------
>>> from robustwf.cases import load_case
>>> from robustwf.optimization import optimize_yaw, wind_direction_scenarios
>>> case = load_case("acc2019")
>>> sc = wind_direction_scenarios(case.inflow, sigma=2.0)
>>> res = optimize_yaw(case.farm, case.model, sc)   # doctest: +SKIP
"""

from __future__ import annotations

import importlib
import inspect
import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from robustwf.conventions import heading_from_yaw
from robustwf.errors import InputError
from robustwf.farm import Farm
from robustwf.optimization.objectives import (
    OBJECTIVES,
    cvar_power,
    expected_power,
    objective_value,
    worst_case_power,
)
from robustwf.optimization.problem import YawProblem
from robustwf.optimization.result import OptimizationResult
from robustwf.optimization.scenarios import (
    Scenarios,
    posterior_scenarios,
    wind_direction_points,
    wind_direction_scenarios,
)
from robustwf.solver import Inflow, RotorGrid
from robustwf.wake.models import WakeModel

__all__ = [
    "OBJECTIVES",
    "SOLVERS",
    "OptimizationResult",
    "Scenarios",
    "YawProblem",
    "cvar_power",
    "expected_power",
    "objective_value",
    "optimize_yaw",
    "posterior_scenarios",
    "wind_direction_points",
    "wind_direction_scenarios",
    "worst_case_power",
]

#: solver name -> module path of its ``solve_<name>`` function
SOLVERS = {"fast": "robustwf.optimization.fast", "scp": "robustwf.optimization.scp"}


def optimize_yaw(
    farm: Farm,
    model: str | WakeModel | None,
    scenarios: Scenarios | Inflow,
    objective: str = "expected",
    *,
    alpha: float = 0.9,
    bounds: ArrayLike = (-25.0, 25.0),
    pitch_bounds: ArrayLike | None = None,
    yaw_frame: str = "heading",
    solver: str = "fast",
    x0: ArrayLike | None = None,
    current_yaw: ArrayLike | None = None,
    yaw_travel_penalty: float = 0.0,
    rotor_grid: RotorGrid | None = None,
    options: dict[str, Any] | None = None,
) -> OptimizationResult:
    """Optimise yaw (and optionally pitch) set-points over scenarios.

    Parameters
    ----------
    farm
        Layout and turbine.
    model
        Wake model or its name (``"bastankhah2016"``, ``"floris-gauss"``).
    scenarios
        Weighted scenarios, or a scalar :class:`~robustwf.solver.Inflow` for the deterministic
        problem.
    objective
        ``"expected"`` (default), ``"cvar"`` or ``"worst"``.
    alpha
        CVaR level in [0, 1]: the mean power over the worst ``1 - alpha`` probability mass.
    bounds
        Yaw bounds ``(low, high)`` or per turbine (T, 2) [deg]; default +-25 (the paper).
    pitch_bounds
        ``None`` (pitch 0) or ``(low, high)`` / (T, 2) [deg], e.g. ``(0, 5)``, to optimise pitch.
    yaw_frame
        ``"heading"`` (default: the nacelle heading is held across scenarios) or ``"wind"`` (the
        misalignment is held, as in the 2019 code); see :mod:`robustwf.optimization.problem`.
    solver
        ``"fast"`` (default) or ``"scp"``.
    x0
        Start yaw [deg] (T,); default zero.
    current_yaw
        Current yaw set-points [deg] (T,), measured from the nominal wind direction (reference
        of the travel penalty).
    yaw_travel_penalty
        lambda [W/deg^2] of the penalty ``lambda * sum (yaw - current_yaw)**2``.
    rotor_grid
        Rotor points of the solver.
    options
        Keyword options of the solver (:func:`~robustwf.optimization.fast.solve_fast`,
        :func:`~robustwf.optimization.scp.solve_scp`).

    Returns
    -------
    OptimizationResult
    """
    start = time.perf_counter()
    if isinstance(scenarios, Inflow):
        scenarios = Scenarios.deterministic(scenarios)
    if solver not in SOLVERS:
        raise InputError("solver", f"one of {sorted(SOLVERS)}", solver)
    if options is not None and not isinstance(options, dict):
        raise InputError("options", "a mapping of solver options", options)
    problem = YawProblem(
        farm,
        model,
        scenarios,
        objective,
        alpha,
        bounds,
        pitch_bounds,
        yaw_frame=yaw_frame,
        current_yaw=current_yaw,
        yaw_travel_penalty=yaw_travel_penalty,
        rotor_grid=rotor_grid,
    )
    solve = getattr(importlib.import_module(SOLVERS[solver]), f"solve_{solver}")
    try:
        inspect.signature(solve).bind(problem, x0, **(options or {}))
    except TypeError as err:
        raise InputError("options", f"keyword options of solve_{solver}", options) from err
    out = solve(problem, x0, **(options or {}))
    if problem.baseline_power_s is None:
        problem.evaluate(problem.baseline()[None, :])
    x = out.x
    yaw, pitch = problem.split(x[None, :])
    p_s = (
        problem.best_power_s
        if np.array_equal(x, problem.best_x)
        else problem.scenario_power(x[None, :])[0]
    )
    base_s = problem.baseline_power_s
    w = scenarios.weights
    value = float(OBJECTIVES[objective](p_s[None, :], w, problem.alpha)[0])
    base_value = float(OBJECTIVES[objective](base_s[None, :], w, problem.alpha)[0])
    expected, base_expected = float(w @ p_s), float(w @ base_s)
    counters = problem.counters
    return OptimizationResult(
        yaw=yaw[0].copy(),
        heading=heading_from_yaw(yaw[0], scenarios.nominal_wind_direction),
        pitch=np.array(pitch[0]),
        objective=objective,
        alpha=problem.alpha,
        yaw_frame=yaw_frame,
        objective_value=value,
        penalty=float(problem.penalty(x[None, :])[0]),
        farm_power=p_s.copy(),
        expected_farm_power=expected,
        baseline_farm_power=base_s.copy(),
        baseline_expected_farm_power=base_expected,
        baseline_objective_value=base_value,
        gain=expected / base_expected - 1.0 if base_expected > 0 else 0.0,
        objective_gain=value / base_value - 1.0 if base_value > 0 else 0.0,
        scenarios=scenarios,
        evaluations=counters.candidates,
        model_evaluations=counters.model_evaluations,
        solver_calls=counters.calls,
        iterations=out.iterations,
        wall_time=time.perf_counter() - start,
        solver=solver,
        status=out.status,
        success=out.success,
        message=out.message,
    )
