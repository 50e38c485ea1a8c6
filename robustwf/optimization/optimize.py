"""The entry point of the robust yaw optimisation: :func:`optimize_yaw`."""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from robustwf.conventions import heading_from_yaw
from robustwf.farm import Farm
from robustwf.optimization.problem import YawProblem
from robustwf.optimization.result import OptimizationResult
from robustwf.optimization.scenarios import Scenarios
from robustwf.optimization.settings import SolverSettings, solver_settings
from robustwf.solver import Inflow, RotorGrid
from robustwf.wake.models import WakeModel

__all__ = ["optimize_yaw"]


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
    options: Mapping[str, Any] | SolverSettings | None = None,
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
        A name of :data:`~robustwf.optimization.objectives.OBJECTIVES`: ``"expected"``
        (default), ``"cvar"`` or ``"worst"``.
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
        A name of :data:`~robustwf.optimization.settings.SOLVERS`: ``"fast"`` (default) or
        ``"scp"``.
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
        The solver's settings: a mapping of their names to values (unknown names are an
        error), or the settings object itself
        (:class:`~robustwf.optimization.settings.FastSolverSettings`,
        :class:`~robustwf.optimization.settings.ScpSettings`).

    Returns
    -------
    OptimizationResult
    """
    start = time.perf_counter()
    if isinstance(scenarios, Inflow):
        scenarios = Scenarios.deterministic(scenarios)
    settings = solver_settings(solver, options)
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
    out = settings.solve(problem, x0)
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
    value = float(problem.risk_measure.value(p_s[None, :], w)[0])
    base_value = float(problem.risk_measure.value(base_s[None, :], w)[0])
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
