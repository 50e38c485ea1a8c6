"""The fast default solver: a batched serial-refine sweep, then a gradient polish.

The problem is non-convex and, without the rotor-induced offset ``ad``/``bd``, symmetric in the
sign of the yaw, so a local method started at zero yaw sits on a saddle. The solver therefore

1. **sweeps** the turbines from upstream to downstream in groups of (nearly) equal streamwise
   position in the nominal wind frame (the columns of an aligned grid): every turbine of a group
   tries ``sweep_points`` yaw values across its bounds with the others held, all of them and all
   scenarios in *one* solver call; each turbine then takes its best value (serial refine,
   Fleming et al. 2022, batched per group instead of per turbine);
2. **polishes** the sweep's result with a quasi-Newton method on batched finite-difference
   gradients (the point, its ``n`` or ``2n`` perturbations and all scenarios in one call): for
   a smooth objective (the expected power) a projected L-BFGS whose backtracking line search
   evaluates all its trial steps in one more call (or scipy's L-BFGS-B, ``polish="lbfgsb"``,
   which needs a gradient batch at every trial); for a non-smooth one SLSQP on its epigraph
   (:meth:`robustwf.optimization.objectives.Objective.epigraph`: the epigraph form of the worst
   case, the Rockafellar-Uryasev form of CVaR), whose constraint Jacobian is the per-scenario
   Jacobian of the same call;
3. **refines** with a batched coordinate pattern search (moves of +-1, +-0.25 and +-0.05 deg of
   every variable, all in one call per round), because the surrogate's added-turbulence
   overlap makes the objective jump by a few hundred W to a few kW where a wake edge crosses a
   rotor point, and a gradient method stops on the near side of such a step.

The best candidate evaluated anywhere is returned. The settings are a
:class:`~robustwf.optimization.settings.FastSolverSettings`, validated when made.

References
----------
Fleming, King, Doekemeijer, Simley & Bay (2022), Serial-refine method for fast wake-steering
yaw optimization, J. Phys.: Conf. Ser. 2265, 032109, doi:10.1088/1742-6596/2265/3/032109.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustwf.errors import InputError, check_count
from robustwf.optimization.problem import YawProblem
from robustwf.optimization.settings import FastSolverSettings

__all__ = ["SolverOutput", "refine", "solve_fast", "sweep"]


@dataclass
class SolverOutput:
    """What a solver hands back to :func:`robustwf.optimization.optimize.optimize_yaw`.

    Parameters
    ----------
    x
        The best decision vector found [deg], (n,).
    iterations
        Iterations of the solver.
    status
        A short status word.
    success
        Whether the solver met its stopping criterion.
    message
        The status in words.
    """

    x: np.ndarray
    iterations: int
    status: str
    success: bool
    message: str


def sweep(
    problem: YawProblem,
    x: np.ndarray,
    points: int = 5,
    passes: int = 1,
    group_tolerance: float = 1.0,
    extra: np.ndarray | None = None,
) -> tuple[np.ndarray, int]:
    """Serial-refine sweep of the yaw set-points, one solver call per turbine group.

    Parameters
    ----------
    problem
        The problem.
    x
        Start vector [deg], (n,).
    points
        Yaw values tried per turbine in the first pass, equally spaced across its bounds.
    passes
        Further passes try ``x_t +- spacing / 2**p`` and ``+- spacing / 2**(p+1)``.
    group_tolerance
        Streamwise width of a group [rotor diameters].
    extra
        Candidates (M, n) evaluated with the first group (e.g. the baseline).

    Returns
    -------
    x, calls
        The swept vector and the number of solver calls used.
    """
    points = check_count("sweep_points", points, 2)
    passes = check_count("sweep_passes", passes, 0)
    lo, hi = problem.yaw_bounds.T
    spacing = (hi - lo) / (points - 1)
    groups = problem.streamwise_groups(group_tolerance)
    x = x.copy()
    calls = 0
    for p in range(passes):
        if p == 0:
            offsets = None
        else:
            offsets = np.array([-1.0, -0.5, 0.5, 1.0]) / 2.0 ** (p - 1)
        for g in groups:
            rows, owners, values = [], [], []
            for t in g:
                if offsets is None:
                    grid = np.linspace(lo[t], hi[t], points)
                else:
                    grid = np.clip(x[t] + offsets * spacing[t] / 2.0, lo[t], hi[t])
                grid = np.unique(grid[grid != x[t]])
                for v in grid:
                    row = x.copy()
                    row[t] = v
                    rows.append(row)
                    owners.append(t)
                    values.append(v)
            if not rows:
                continue
            batch = [x[None, :], np.array(rows)]
            if extra is not None:
                batch.append(np.atleast_2d(extra))
                extra = None
            val, _ = problem.evaluate(np.vstack(batch))
            calls += 1
            base = val[0]
            cand = val[1 : 1 + len(rows)]
            owners_a, values_a = np.array(owners), np.array(values)
            new = x.copy()
            for t in g:
                mine = np.flatnonzero(owners_a == t)
                if mine.size == 0:
                    continue
                k = mine[np.argmax(cand[mine])]
                if cand[k] > base:
                    new[t] = values_a[k]
            x = new
    return x, calls


def refine(
    problem: YawProblem,
    x: np.ndarray,
    steps: tuple[float, ...] = (1.0, 0.25, 0.05),
    max_rounds: int = 20,
) -> tuple[np.ndarray, int]:
    """Batched coordinate pattern search around ``x``.

    For each step size in turn, every variable is moved by ``+-step`` [deg] (within bounds),
    all moves plus the combination of the previous round's improving moves in one solver call;
    the best candidate becomes the new point, until no move improves. This steps over the
    jumps that the added-turbulence overlap puts into the objective, where a gradient method
    stops on the near side.

    Parameters
    ----------
    problem
        The problem.
    x
        Start vector [deg], (n,).
    steps
        Step sizes [deg], used from the first to the last.
    max_rounds
        Most rounds per step size.

    Returns
    -------
    x, calls
        The refined vector and the number of solver calls used.
    """
    lo, hi = problem.bounds.T
    n = x.size
    x = x.copy()
    calls = 0
    for step in steps:
        combined = None
        for _ in range(max_rounds):
            up = np.repeat(x[None, :], n, axis=0)
            up[np.arange(n), np.arange(n)] = np.minimum(x + step, hi)
            down = np.repeat(x[None, :], n, axis=0)
            down[np.arange(n), np.arange(n)] = np.maximum(x - step, lo)
            moves = np.vstack([up, down])
            moves = moves[np.any(moves != x[None, :], axis=1)]
            rows = [x[None, :], moves] + ([combined[None, :]] if combined is not None else [])
            batch = np.vstack(rows)
            val, _ = problem.evaluate(batch)
            calls += 1
            gain = val[1 : 1 + len(moves)] - val[0]
            better = gain > 1e-12 * max(abs(val[0]), 1.0)
            best = int(np.argmax(val))
            if best == 0:
                break
            combined = x.copy()
            order = np.argsort(-gain)
            taken = np.zeros(n, dtype=bool)
            for k in order[better[order]]:
                var = int(np.flatnonzero(moves[k] != x)[0])
                if not taken[var]:
                    combined[var] = moves[k, var]
                    taken[var] = True
            x = batch[best].copy()
            if np.array_equal(combined, x):
                combined = None
    return x, calls


class _Cache:
    """Batched evaluations per distinct point: the value alone (one candidate) or the value
    with its finite-difference Jacobian (one batch), whichever is asked for first."""

    def __init__(self, problem: YawProblem, step: float, scheme: str):
        self.problem, self.step, self.scheme = problem, step, scheme
        self.key: bytes | None = None
        self.value: tuple[float, np.ndarray] | None = None
        self.jac: np.ndarray | None = None

    def _point(self, x: np.ndarray) -> np.ndarray:
        lo, hi = self.problem.bounds.T
        x = np.clip(np.asarray(x, dtype=float), lo, hi)
        key = x.tobytes()
        if key != self.key:
            self.key, self.value, self.jac = key, None, None
        return x

    def values(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """Objective value [W] and scenario powers (S,) [W] at ``x``."""
        x = self._point(x)
        if self.value is None:
            val, p_ks = self.problem.evaluate(x[None, :])
            self.value = (float(val[0]), p_ks[0])
        return self.value

    def __call__(self, x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """Value [W], scenario powers (S,) [W] and their Jacobian (S, n) [W/deg] at ``x``."""
        x = self._point(x)
        if self.jac is None:
            value, p_s, jac_sn, _ = self.problem.gradient_batch(x, self.step, self.scheme)
            self.value, self.jac = (value, p_s), jac_sn
        return self.value[0], self.value[1], self.jac


def _penalty_gradient(problem: YawProblem, x: np.ndarray) -> np.ndarray:
    grad = np.zeros_like(x)
    n_t = problem.n_turbines
    grad[:n_t] = 2.0 * problem.yaw_travel_penalty * (x[:n_t] - problem.current_yaw)
    return grad


def _smooth_gradient(
    problem: YawProblem, x: np.ndarray, p_s: np.ndarray, jac_sn: np.ndarray
) -> np.ndarray:
    """Gradient [W/deg] (n,) of a smooth objective minus the travel penalty: the objective's
    derivative in the scenario powers times their Jacobian."""
    dr_dp = problem.risk_measure.gradient(p_s[None, :], problem.scenarios.weights)[0]
    return dr_dp @ jac_sn - _penalty_gradient(problem, x)


def _polish_lbfgsb(
    problem: YawProblem,
    x: np.ndarray,
    cache: _Cache,
    scale_x: float,
    scale_f: float,
    maxiter: int,
    ftol: float,
    gtol: float,
):
    """scipy's L-BFGS-B on the finite-difference gradient of a smooth objective."""

    def fun(z: np.ndarray) -> tuple[float, np.ndarray]:
        xx = z * scale_x
        value, p_s, jac = cache(xx)
        grad = _smooth_gradient(problem, xx, p_s, jac)
        return -value / scale_f, -grad * scale_x / scale_f

    from scipy.optimize import minimize

    bounds = problem.bounds / scale_x
    return minimize(
        fun,
        x / scale_x,
        jac=True,
        method="L-BFGS-B",
        bounds=bounds,
        options={"maxiter": maxiter, "ftol": ftol, "gtol": gtol},
    )


def _two_loop(
    g: np.ndarray, pairs: list[tuple[np.ndarray, np.ndarray]], free: np.ndarray
) -> np.ndarray:
    """L-BFGS two-loop recursion: the inverse-Hessian estimate times ``g`` on the free
    variables (pairs oldest first; components of fixed variables are ignored)."""
    q = np.where(free, g, 0.0)
    stack = []
    for s, y in reversed(pairs):
        s_f, y_f = s * free, y * free
        sy = float(s_f @ y_f)
        if sy <= 0.0:
            continue
        a = float(s_f @ q) / sy
        q = q - a * y_f
        stack.append((a, s_f, y_f, sy))
    if not stack:
        return q
    _, _, y_new, sy_new = stack[0]
    r = q * (sy_new / float(y_new @ y_new))
    for a, s_f, y_f, sy in reversed(stack):
        b = float(y_f @ r) / sy
        r = r + s_f * (a - b)
    return r


@dataclass(frozen=True)
class PolishResult:
    """What the batched polish returns (the fields of scipy's ``OptimizeResult`` it sets).

    Parameters
    ----------
    x
        The polished yaw angles [deg], (T,).
    fun
        The scaled objective at ``x`` [-].
    nit
        Iterations done.
    success
        Whether a convergence test stopped it.
    message
        Why it stopped.
    """

    x: np.ndarray
    fun: float
    nit: int
    success: bool
    message: str


def _polish_batched(
    problem: YawProblem,
    x: np.ndarray,
    cache: _Cache,
    scale_x: float,
    scale_f: float,
    maxiter: int,
    ftol: float,
    gtol: float,
    memory: int = 10,
    n_steps: int = 8,
) -> PolishResult:
    """Projected L-BFGS with a batched backtracking line search.

    Each iteration costs two solver calls: the finite-difference gradient at the iterate, and
    *all* ``n_steps`` trial points ``P(x + 2**-k d)`` of the line search in one batch, of which
    the longest that satisfies the Armijo condition is taken. Line-search trials therefore cost
    one candidate each instead of a gradient batch each (as in scipy's L-BFGS-B, which needs the
    gradient at every trial), which matters where the objective's jumps make line searches
    fail and for large farms.
    """
    lo, hi = (problem.bounds / scale_x).T
    steps = 0.5 ** np.arange(n_steps)

    def value_and_gradient(z: np.ndarray) -> tuple[float, np.ndarray]:
        xx = z * scale_x
        value, p_s, jac = cache(xx)
        grad = _smooth_gradient(problem, xx, p_s, jac)
        return -value / scale_f, -grad * scale_x / scale_f

    z = np.clip(x / scale_x, lo, hi)
    f, g = value_and_gradient(z)
    pairs: list[tuple[np.ndarray, np.ndarray]] = []
    success, message, nit = False, "iteration limit", 0
    for _ in range(maxiter):
        nit += 1
        free = ~(((z <= lo) & (g > 0)) | ((z >= hi) & (g < 0)))
        pg = np.where(free, g, 0.0)
        if np.max(np.abs(pg), initial=0.0) <= gtol:
            success, message = True, "projected gradient below gtol"
            break
        d = -_two_loop(pg, pairs, free)
        if d @ pg >= 0.0:
            d, pairs = -pg, []
        if not pairs:
            d = d * min(1.0, 0.5 / np.max(np.abs(d)))
        trials = np.clip(z[None, :] + steps[:, None] * d[None, :], lo, hi)
        values, _ = problem.evaluate(trials * scale_x)
        phi = -values / scale_f
        armijo = phi <= f + 1e-4 * ((trials - z[None, :]) @ g)
        k = int(np.argmax(armijo)) if np.any(armijo) else int(np.argmin(phi))
        if phi[k] >= f:
            success, message = True, "no decrease along the search direction"
            break
        z_new = trials[k]
        f_new, g_new = value_and_gradient(z_new)
        s_k, y_k = z_new - z, g_new - g
        if s_k @ y_k > 1e-12 * np.linalg.norm(s_k) * np.linalg.norm(y_k):
            pairs = (pairs + [(s_k, y_k)])[-memory:]
        reduction = (f - f_new) / max(abs(f), abs(f_new), 1.0)
        z, f, g = z_new, f_new, g_new
        if reduction <= ftol:
            success, message = True, "relative reduction below ftol"
            break
    return PolishResult(x=z * scale_x, fun=f, nit=nit, success=success, message=message)


def _polish_epigraph(
    problem: YawProblem,
    x: np.ndarray,
    cache: _Cache,
    scale_x: float,
    scale_f: float,
    maxiter: int,
    ftol: float,
):
    """SLSQP on the objective's epigraph: ``t <= P_s`` (worst case) or the
    Rockafellar-Uryasev form ``t - z_s <= P_s``, ``z >= 0`` (CVaR).

    Variables ``[x / scale_x, (t - t0) / scale_t, z / scale_t]`` with ``scale_t`` the spread of
    the constrained scenario powers, so that every variable moves on a similar scale.
    """
    n = x.size
    epigraph = problem.risk_measure.epigraph(problem.scenarios.weights)
    slack = epigraph.slack_weights is not None
    _, p0 = cache.values(x)
    q0 = epigraph.select(p0) / scale_f
    n_s = q0.size
    n_aux = n_s if slack else 0
    w_tail = epigraph.slack_weights / epigraph.tail if slack else None
    t0 = float(q0.min())
    scale_t = max(float(q0.max() - q0.min()), 1e-4)

    def fun(v: np.ndarray) -> float:
        xx = v[:n] * scale_x
        out = -(t0 + scale_t * v[n]) + problem.penalty(xx[None, :])[0] / scale_f
        if slack:
            out += scale_t * (w_tail @ v[n + 1 :])
        return out

    def jac(v: np.ndarray) -> np.ndarray:
        g = np.zeros(v.size)
        g[:n] = _penalty_gradient(problem, v[:n] * scale_x) * scale_x / scale_f
        g[n] = -scale_t
        if slack:
            g[n + 1 :] = scale_t * w_tail
        return g

    def cons(v: np.ndarray) -> np.ndarray:
        _, p_s = cache.values(v[:n] * scale_x)
        out = (epigraph.select(p_s) / scale_f - t0) / scale_t - v[n]
        return out + v[n + 1 :] if slack else out

    def cons_jac(v: np.ndarray) -> np.ndarray:
        _, _, jac_sn = cache(v[:n] * scale_x)
        blocks = [epigraph.select(jac_sn.T).T * scale_x / scale_f / scale_t, -np.ones((n_s, 1))]
        if slack:
            blocks.append(np.eye(n_s))
        return np.hstack(blocks)

    from scipy.optimize import minimize

    v0 = np.concatenate([x / scale_x, [0.0], np.zeros(n_aux)])
    bounds = [tuple(b) for b in problem.bounds / scale_x] + [(None, None)] + [(0.0, None)] * n_aux
    return minimize(
        fun,
        v0,
        jac=jac,
        method="SLSQP",
        bounds=bounds,
        constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
        options={"maxiter": maxiter, "ftol": ftol},
    )


def solve_fast(
    problem: YawProblem,
    x0: np.ndarray | None = None,
    settings: FastSolverSettings | None = None,
) -> SolverOutput:
    """Solve ``problem``: batched sweep, local polish, batched refine.

    The polish of a smooth objective (:attr:`~robustwf.optimization.objectives.Objective.smooth`)
    is L-BFGS on its finite-difference gradient; that of a non-smooth one SLSQP on its epigraph
    (:meth:`~robustwf.optimization.objectives.Objective.epigraph`). A second gradient polish
    after the refine gains next to nothing: the refined point usually sits on the edge of a jump,
    where finite differences point across the jump and the line search fails.

    Parameters
    ----------
    problem
        The problem (its counters and best-seen candidate are updated).
    x0
        Start yaw [deg] (T,) or decision vector (n,); default zero yaw.
    settings
        The solver's settings (default :class:`~robustwf.optimization.settings.FastSolverSettings`
        with its defaults).
    """
    s = FastSolverSettings() if settings is None else settings
    if not isinstance(s, FastSolverSettings):
        raise InputError("settings", "a FastSolverSettings", settings)
    x = problem.initial(x0)
    baseline = problem.baseline()
    iterations = 0
    if s.global_stage:
        x, calls = sweep(
            problem, x, s.sweep_points, s.sweep_passes, s.group_tolerance, extra=baseline[None, :]
        )
        iterations += calls
    cache = _Cache(problem, s.fd_step, s.fd_scheme)
    value, _ = cache.values(x)
    if problem.best_x is not None and problem.best_value > value:
        x = problem.best_x.copy()
    scale_f = max(abs(problem.best_value), 1.0)
    scale_x = 10.0
    if not problem.risk_measure.smooth:
        res = _polish_epigraph(
            problem, x, cache, scale_x, scale_f, s.maxiter, s.epigraph_ftol()
        )
    else:
        polish = _polish_batched if s.polish == "batched" else _polish_lbfgsb
        res = polish(problem, x, cache, scale_x, scale_f, s.maxiter, s.smooth_ftol(), s.gtol)
    iterations += int(res.nit)
    if s.refine_steps:
        iterations += refine(problem, problem.best_x, s.refine_steps)[1]
    status = "converged" if res.success else "stopped"
    return SolverOutput(
        x=problem.best_x.copy(),
        iterations=iterations,
        status=status,
        success=bool(res.success),
        message=str(res.message),
    )
