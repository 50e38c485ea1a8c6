"""Offline calibration of the wake parameters against high-fidelity flow slices.

The paper's Section "Model calibration", with a faster optimiser: Psi (any subset of
:class:`~robustwf.wake.params.WakeParams`, by default ``alpha, beta, ka, kb, ad, bd`` within the
paper's bounds) minimises the RMS velocity error over every slice point of every case. Stage 1 is
scipy's differential evolution with ``vectorized=True``: each generation's whole population, over
every case, is ONE call of :func:`robustwf.flowfield.sample_points` (scenarios = population x
cases). Stage 2 polishes with :func:`scipy.optimize.least_squares`, whose Jacobian is again one
batched call (the point and its p forward steps). Standard errors come from that Jacobian,
``cov = s^2 (J^T J)^-1`` with ``s^2 = SSR / (m - p)``; they assume independent residuals, which
neighbouring slice points are not, so they are optimistic.

The surrogate's inflow (``reference`` and ``blockage``) is described in
:mod:`robustwf.calibration.slices`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from robustwf.calibration.common import Progress, no_progress
from robustwf.calibration.slices import SliceProblem
from robustwf.errors import ConfigError, DataError, InputError, check_bounds
from robustwf.wake.models import WakeModel, get_model, param_vector
from robustwf.wake.params import WakeParams

__all__ = [
    "CALIBRATED_NAMES",
    "CalibrationResult",
    "calibrate",
    "default_bounds",
]

#: The paper's calibrated parameters Psi.
CALIBRATED_NAMES: tuple[str, ...] = ("alpha", "beta", "ka", "kb", "ad", "bd")
_ORDER = tuple(f.name for f in fields(WakeParams))


def default_bounds(model: str | WakeModel, diameter: float) -> dict[str, tuple[float, float]]:
    """The calibration bounds of ``model``'s formulation, in its parameters' own units.

    Each formulation states its bounds (:meth:`robustwf.wake.formulation.Formulation.
    calibration_bounds`): ``bastankhah2016`` uses the paper's Table as is; ``floris-gauss``
    writes the near-wake coefficients as ``4 alpha`` and ``2 beta`` and the rotor offset ``ad``
    in metres, so its bounds are the paper's divided by 4 and 2 and multiplied by ``diameter``
    [m].

    Parameters
    ----------
    model
        The formulation or its name.
    diameter
        Rotor diameter [m].
    """
    return get_model(model).formulation.calibration_bounds(diameter)


@dataclass
class CalibrationResult:
    """The outcome of :func:`calibrate`.

    Parameters
    ----------
    params
        The full calibrated parameter set.
    names
        The fitted parameters, in order.
    x
        Their values.
    stderr
        Standard errors from the Jacobian (optimistic: module docstring), same order.
    covariance
        ``s^2 (J^T J)^-1``, (p, p).
    bounds
        The search bounds per fitted parameter.
    rmse, rmse_initial
        RMS velocity error [m/s] over all points with the calibrated and the starting
        parameters.
    rmse_by_distance, rmse_by_distance_initial
        The same per slice distance [D] -> [m/s].
    rmse_by_case
        Calibrated RMS error per case label [m/s].
    model
        The formulation's name.
    success, message
        Status of the polish.
    n_parameter_sets
        Parameter sets evaluated (population members, Jacobian columns, ...).
    n_batched_calls
        Surrogate calls (each evaluates many parameter sets over every case).
    generations
        Differential-evolution generations.
    wall_time, cpu_time
        [s].
    n_points
        Data points used (finite values).
    extra
        Further report items: parameters at their bounds, the velocity reference, whether the
        blockage factor was applied, a note on the standard errors and the number of cases.
    """

    params: WakeParams
    names: tuple[str, ...]
    x: np.ndarray
    stderr: np.ndarray
    covariance: np.ndarray
    bounds: dict[str, tuple[float, float]]
    rmse: float
    rmse_initial: float
    rmse_by_distance: dict[float, float]
    rmse_by_distance_initial: dict[float, float]
    rmse_by_case: dict[str, float]
    model: str
    success: bool
    message: str
    n_parameter_sets: int
    n_batched_calls: int
    generations: int
    wall_time: float
    cpu_time: float
    n_points: int
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """A YAML/JSON-ready mapping: ``model``, ``params`` (all of them, loadable by
        :meth:`WakeParams.from_dict`) and a ``calibration`` report."""
        return {
            "model": self.model,
            "params": {k: float(v) for k, v in self.params.to_dict().items()},
            "calibration": {
                "fitted": {n: {"value": float(v), "stderr": float(e),
                               "bounds": [float(b) for b in self.bounds[n]]}
                           for n, v, e in zip(self.names, self.x, self.stderr, strict=False)},
                "rmse_m_s": float(self.rmse),
                "rmse_initial_m_s": float(self.rmse_initial),
                "rmse_by_distance_m_s": {f"{k:g}D": float(v)
                                         for k, v in self.rmse_by_distance.items()},
                "rmse_by_distance_initial_m_s": {f"{k:g}D": float(v) for k, v in
                                                 self.rmse_by_distance_initial.items()},
                "rmse_by_case_m_s": {k: float(v) for k, v in self.rmse_by_case.items()},
                "success": bool(self.success), "message": str(self.message),
                "n_parameter_sets": int(self.n_parameter_sets),
                "n_batched_calls": int(self.n_batched_calls),
                "generations": int(self.generations),
                "wall_time_s": float(self.wall_time), "cpu_time_s": float(self.cpu_time),
                "n_points": int(self.n_points),
                **{k: v for k, v in self.extra.items()},
            },
        }

    def save_yaml(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as YAML (atomically) and return the path.

        Parameters
        ----------
        path
            The YAML file to write.
        """
        import yaml

        from robustwf.io import write_bytes

        return write_bytes(path, yaml.safe_dump(self.to_dict(), sort_keys=False).encode())


def _check_names(names: Sequence[str], order: Sequence[str] = _ORDER) -> tuple[str, ...]:
    names = tuple(names)
    if not names:
        raise InputError("params", "at least one parameter name", names)
    unknown = [n for n in names if n not in order]
    if unknown:
        raise InputError("params", f"names among {list(order)}", unknown)
    if len(set(names)) != len(names):
        raise InputError("params", "names without repetition", names)
    return names


def calibrate(
    data: xr.Dataset | SliceProblem,
    params: Sequence[str] = CALIBRATED_NAMES,
    model: str | WakeModel = "bastankhah2016",
    initial: WakeParams | str | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    popsize: int = 12,
    maxiter: int = 150,
    tol: float = 1e-6,
    seed: int | np.random.Generator | None = 0,
    polish: bool = True,
    progress: Progress = no_progress,
    reference: str = "background",
    blockage: bool = True,
) -> CalibrationResult:
    """Fit wake parameters to high-fidelity slices.

    Parameters
    ----------
    data
        A :data:`~robustwf.hifi.schema.SLICES` dataset or a prepared :class:`SliceProblem`.
    params
        Names of the parameters to fit (any subset of the formulation's parameters, e.g.
        :class:`WakeParams`' fields).
    model
        Formulation name or wake model; its parameters are the starting point unless
        ``initial`` is given, and supply the values of the parameters not fitted.
    initial
        Starting parameter set (or a set name of the formulation).
    bounds
        Search bounds per fitted parameter; default :func:`default_bounds` (the paper's).
    popsize
        Population size multiplier of differential evolution (``popsize * len(params)``
        members).
    maxiter
        Maximum generations.
    tol
        Relative convergence tolerance of differential evolution.
    seed
        Seed or generator of differential evolution.
    polish
        Run the least-squares polish.
    progress
        Called with a line of text per generation and stage.
    reference
        ``"background"`` or ``"uniform"`` (:mod:`robustwf.calibration.slices`).
    blockage
        Apply the data's ``blockage_factor`` to the background
        (:mod:`robustwf.calibration.slices`).

    Returns
    -------
    CalibrationResult
    """
    from scipy.optimize import differential_evolution, least_squares

    t0, c0 = time.perf_counter(), time.process_time()
    problem = data if isinstance(data, SliceProblem) else SliceProblem.from_dataset(
        data, reference=reference, blockage=blockage)
    base_model = get_model(model)
    if initial is not None:
        base_model = get_model(base_model.name, initial)
    order = tuple(base_model.formulation.param_names)
    names = _check_names(params, order)
    defaults = default_bounds(base_model, float(problem.farm.turbine.rotor_diameter))
    given = dict(bounds or {})
    unknown = set(given) - set(names)
    if unknown:
        raise InputError("bounds", f"keys among the fitted parameters {list(names)}",
                         sorted(unknown))
    box = {}
    for n in names:
        if n not in given and n not in defaults:
            raise InputError("bounds", f"bounds for {n!r} (no default)", sorted(given))
        box[n] = check_bounds(f"bounds.{n}", given[n] if n in given else defaults[n])
    lo = np.array([box[n][0] for n in names])
    hi = np.array([box[n][1] for n in names])
    base_vec = param_vector(base_model.params)
    idx = np.array([order.index(n) for n in names])
    finite_cn = np.isfinite(problem.u_cn)
    if problem.background_cn is not None:
        finite_cn &= np.isfinite(problem.background_cn)
    n_points = int(finite_cn.sum())
    if n_points <= len(names):
        raise DataError("u", f"more than {len(names)} finite data points", n_points)
    counters = {"sets": 0, "calls": 0, "generations": 0}

    def full(x_kp: np.ndarray) -> np.ndarray:
        p = np.tile(base_vec, (x_kp.shape[0], 1))
        p[:, idx] = x_kp
        return p

    def residual_kcn(x_kp: np.ndarray) -> np.ndarray:
        counters["sets"] += x_kp.shape[0]
        counters["calls"] += 1
        r = problem.residuals(base_model, full(x_kp))
        return np.where(finite_cn[None], r, 0.0)

    def cost(x_pk: np.ndarray) -> np.ndarray:
        r = residual_kcn(np.atleast_2d(x_pk.T))
        return np.sqrt((r**2).sum(axis=(1, 2)) / n_points)

    x_initial = np.clip(base_vec[idx], lo, hi)
    r_initial = residual_kcn(base_vec[idx][None])[0]
    rmse_initial = float(np.sqrt((r_initial**2).sum() / n_points))
    progress(f"{problem.n_cases} cases x {problem.n_points} points, fitting {list(names)}; "
             f"initial RMSE {rmse_initial:.4f} m/s")

    def callback(xk: np.ndarray, convergence: float = 0.0) -> None:
        counters["generations"] += 1
        if counters["generations"] % 10 == 0:
            progress(f"generation {counters['generations']}: best "
                     f"{float(cost(xk[:, None])[0]):.4f} m/s, population convergence "
                     f"{convergence:.3g} (stops at 1)")

    de = differential_evolution(
        cost, list(zip(lo, hi, strict=True)), vectorized=True, updating="deferred",
        popsize=popsize,
        maxiter=maxiter, tol=tol, seed=seed, polish=False, x0=x_initial, callback=callback)
    progress(f"differential evolution: {de.nit} generations, RMSE {de.fun:.4f} m/s")
    x = np.clip(de.x, lo, hi)
    scale = hi - lo
    message, success = str(de.message), bool(de.success)

    def fun(xp: np.ndarray) -> np.ndarray:
        return residual_kcn(xp[None])[0][finite_cn]

    def jac(xp: np.ndarray) -> np.ndarray:
        return _jacobian(xp, lo, hi, scale, residual_kcn, finite_cn)

    if polish:
        ls = least_squares(fun, x, jac=jac, bounds=(lo, hi), x_scale=scale, method="trf",
                           xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=100)
        if np.sum(ls.fun**2) <= np.sum(fun(x) ** 2):
            x = ls.x
        message, success = f"{de.message}; polish: {ls.message}", bool(ls.success)
        progress(f"least-squares polish: {ls.nfev} evaluations, RMSE "
                 f"{np.sqrt(np.mean(ls.fun**2)):.4f} m/s")
    r_final = residual_kcn(x[None])[0]
    ssr = float((r_final**2).sum())
    jmat = jac(x)
    dof = max(n_points - len(names), 1)
    jtj = jmat.T @ jmat
    cov = np.linalg.pinv(jtj) * ssr / dof
    stderr = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    r_final_nan = np.where(finite_cn, r_final, np.nan)
    r_initial_nan = np.where(finite_cn, r_initial, np.nan)
    fitted = dict(zip(names, map(float, x), strict=False))
    try:
        params_out = base_model.params.with_overrides(fitted)
    except ConfigError as err:
        raise InputError("bounds", "bounds that keep every parameter valid", fitted) from err
    at_bound = [n for n, v, a, b in zip(names, x, lo, hi, strict=False)
                if min(v - a, b - v) < 1e-6 * (b - a)]
    return CalibrationResult(
        params=params_out, names=names, x=np.asarray(x, float), stderr=stderr,
        covariance=cov, bounds=box, rmse=float(np.sqrt(ssr / n_points)),
        rmse_initial=rmse_initial,
        rmse_by_distance=problem.rmse_by_distance(r_final_nan),
        rmse_by_distance_initial=problem.rmse_by_distance(r_initial_nan),
        rmse_by_case={lab: float(np.sqrt(np.nanmean(r_final_nan[i] ** 2)))
                      for i, lab in enumerate(problem.labels_c)},
        model=base_model.name, success=success, message=message,
        n_parameter_sets=counters["sets"], n_batched_calls=counters["calls"],
        generations=int(de.nit), wall_time=time.perf_counter() - t0,
        cpu_time=time.process_time() - c0, n_points=n_points,
        extra={"at_bounds": at_bound, "reference": reference,
               "blockage": bool(blockage and problem.background_cn is not None),
               "stderr_note": "from the Jacobian assuming independent residuals "
                              "(optimistic for correlated slice points)",
               "n_cases": problem.n_cases},
    )


def _jacobian(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, scale: np.ndarray,
              residual_kcn: Callable[[np.ndarray], np.ndarray], finite_cn: np.ndarray
              ) -> np.ndarray:
    """Forward-difference Jacobian (m, p) from ONE batched surrogate call."""
    p = x.size
    h = 1e-6 * scale * np.maximum(1.0, np.abs(x) / scale)
    step = np.where(x + h <= hi, h, -h)
    pts = np.tile(x, (p + 1, 1))
    pts[1:] += np.diag(step)
    r = residual_kcn(pts)
    base = r[0][finite_cn]
    return np.stack([(r[j + 1][finite_cn] - base) / step[j] for j in range(p)], axis=1)
