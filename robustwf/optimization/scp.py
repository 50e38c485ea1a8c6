"""A sequential convex programme (cvxpy) with a box trust region.

At the iterate ``x`` one batched call gives the per-scenario farm powers ``P_s`` and their
finite-difference Jacobian ``J_s``. The subproblem maximises the linearised objective over the
step ``d`` inside the bounds and the trust region ``|d|_inf <= Delta``:

- expected power: ``max_d  sum_s w_s (P_s + J_s d)``  (an LP);
- worst case, epigraph form: ``max_{d,t}  t  s.t.  t <= P_s + J_s d``  for every scenario;
- CVaR, Rockafellar-Uryasev form:
  ``max_{d,t,z}  t - sum_s w_s z_s / (1 - alpha)  s.t.  z_s >= t - P_s - J_s d,  z_s >= 0``;

each objective forms its own part of the subproblem
(:meth:`robustwf.optimization.objectives.Objective.cvxpy_form`), minus the yaw-travel penalty
``lambda |yaw + d - current|^2`` when it is on (then a QP). The subproblem's optimum at
``d = 0`` equals the true objective, so the predicted gain is exact to first order; a step is
accepted when the actual gain is at least ``eta`` of the prediction, and ``Delta`` grows after
good steps that reach it and shrinks after poor ones. The problem is built once with cvxpy
parameters (DPP) and re-solved.

Without a start the problem's symmetry makes zero yaw a stationary point (zero gradient), so by
default the start is the serial-refine sweep of :func:`robustwf.optimization.fast.sweep`; after
convergence the same batched coordinate search as the fast solver's steps over the objective's
jumps (:func:`robustwf.optimization.fast.refine`).
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from robustwf.errors import InputError
from robustwf.optimization.fast import SolverOutput, refine, sweep
from robustwf.optimization.problem import YawProblem
from robustwf.optimization.settings import ScpSettings

__all__ = ["build_subproblem", "solve_scp"]


class _Subproblem:
    """The parametrised trust-region subproblem of one :class:`YawProblem`."""

    def __init__(self, problem: YawProblem):
        n, n_s = problem.n_variables, problem.scenarios.n_scenarios
        n_t = problem.n_turbines
        w = problem.scenarios.weights
        self.d = cp.Variable(n)
        self.q = cp.Parameter(n_s)
        self.jac = cp.Parameter((n_s, n))
        self.low = cp.Parameter(n)
        self.high = cp.Parameter(n)
        self.offset = cp.Parameter(n_t)
        lin = self.q + self.jac @ self.d
        gain, form = problem.risk_measure.cvxpy_form(lin, w)
        constraints = [self.d >= self.low, self.d <= self.high, *form]
        # the penalty lambda |yaw + d - current|^2 as |r d + r (yaw - current)|^2 with
        # r = sqrt(lambda): parameter times variable plus parameter, which keeps it DPP
        self.root_weight = cp.Parameter(nonneg=True)
        if problem.yaw_travel_penalty > 0:
            gain = gain - cp.sum_squares(self.root_weight * self.d[:n_t] + self.offset)
        self.problem = cp.Problem(cp.Maximize(gain), constraints)


def build_subproblem(problem: YawProblem) -> cp.Problem:
    """The cvxpy subproblem of a problem (for inspection; parameters unset).

    Parameters
    ----------
    problem
        The yaw problem.
    """
    return _Subproblem(problem).problem


def solve_scp(
    problem: YawProblem,
    x0: np.ndarray | None = None,
    settings: ScpSettings | None = None,
) -> SolverOutput:
    """Solve ``problem`` by sequential convex programming with a box trust region.

    Parameters
    ----------
    problem
        The problem.
    x0
        Start yaw [deg] (T,) or decision vector (n,).
    settings
        The solver's settings (default :class:`~robustwf.optimization.settings.ScpSettings` with
        its defaults): the sweep that provides the start, the trust region, the stopping rule,
        the finite differences, the refine after convergence (the linearisation cannot see the
        objective's jumps, and the trust region shrinks onto their near side) and the cvxpy
        solver.
    """
    s = ScpSettings() if settings is None else settings
    if not isinstance(s, ScpSettings):
        raise InputError("settings", "an ScpSettings", settings)
    x = problem.initial(x0)
    iterations = 0
    if s.global_stage:
        x, calls = sweep(
            problem,
            x,
            s.sweep_points,
            s.sweep_passes,
            s.group_tolerance,
            extra=problem.baseline()[None, :],
        )
        iterations += calls
    value, p_s, jac = problem.gradient_batch(x, s.fd_step, s.fd_scheme)[:3]
    if problem.best_x is not None and problem.best_value > value:
        x = problem.best_x.copy()
        value, p_s, jac = problem.gradient_batch(x, s.fd_step, s.fd_scheme)[:3]
    scale = max(abs(value), 1.0)
    sub = _Subproblem(problem)
    root = float(np.sqrt(problem.yaw_travel_penalty / scale))
    sub.root_weight.value = root
    lo, hi = problem.bounds.T
    n_t = problem.n_turbines
    radius = s.trust_radius
    status, message, success = "stopped", "iteration limit", False
    for _ in range(s.maxiter):
        iterations += 1
        sub.q.value = p_s / scale
        sub.jac.value = jac / scale
        sub.low.value = np.maximum(lo - x, -radius)
        sub.high.value = np.minimum(hi - x, radius)
        sub.offset.value = root * (x[:n_t] - problem.current_yaw)
        sub.problem.solve(solver=s.cvx_solver)
        if sub.problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            message = f"subproblem {sub.problem.status}"
            break
        step = np.clip(np.asarray(sub.d.value, dtype=float), sub.low.value, sub.high.value)
        predicted = float(sub.problem.value) - value / scale
        if predicted <= s.tol or not np.any(step):
            status, message, success = "converged", "predicted gain below tol", True
            break
        trial = np.clip(x + step, lo, hi)
        t_value, t_p, t_jac = problem.gradient_batch(trial, s.fd_step, s.fd_scheme)[:3]
        ratio = (t_value - value) / scale / predicted
        reach = float(np.max(np.abs(step)))
        if ratio >= s.eta:
            x, value, p_s, jac = trial, t_value, t_p, t_jac
            if ratio > 0.75 and reach >= 0.99 * radius:
                radius = min(2.0 * radius, s.max_radius)
            elif ratio < 0.25:
                radius = 0.5 * reach
        else:
            radius = 0.5 * reach
        if radius < s.min_radius:
            status, message, success = "converged", "trust radius below min_radius", True
            break
    if s.refine_steps:
        iterations += refine(problem, problem.best_x, s.refine_steps)[1]
    return SolverOutput(
        x=problem.best_x.copy(),
        iterations=iterations,
        status=status,
        success=success,
        message=message,
    )
