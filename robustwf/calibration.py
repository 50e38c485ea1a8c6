"""Offline calibration of the wake parameters against high-fidelity flow slices, and validation.

Calibration (the paper's Section "Model calibration", with a faster optimiser)
    Psi (any subset of :class:`~robustwf.wake.params.WakeParams`, by default
    ``alpha, beta, ka, kb, ad, bd`` within the paper's bounds) minimises the RMS velocity error
    over every slice point of every case. Stage 1 is scipy's differential evolution with
    ``vectorized=True``: each generation's whole population, over every case, is ONE call of
    :func:`robustwf.flowfield.sample_points` (scenarios = population x cases). Stage 2 polishes
    with :func:`scipy.optimize.least_squares`, whose Jacobian is again one batched call
    (the point and its p forward steps). Standard errors come from that Jacobian,
    ``cov = s^2 (J^T J)^-1`` with ``s^2 = SSR / (m - p)``; they assume independent residuals,
    which neighbouring slice points are not, so they are optimistic.

The surrogate's inflow
    As in the paper (which fed the LES inflow profile to the surrogate), the surrogate's
    velocity deficit is applied to the high-fidelity turbine-free velocity at the same point:
    ``u_model = f * u_background * u_surrogate / U_inf`` with the surrogate run on uniform
    inflow. ``f`` is the data's ``blockage_factor`` (the confinement speed-up measured beside
    the wake; 1 when absent or with ``blockage=False``). Without ``u_background``
    (``reference="uniform"``) the surrogate's uniform-inflow speed is compared directly.

Validation
    :func:`validate_farm` compares a farm-flow dataset (hub-height plane and turbine powers)
    with the surrogate under several parameter sets: per-turbine power, hub-height wake
    profiles at given distances behind the turbine rows, and the plane's RMS error.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from robustwf.errors import ConfigError, DataError, InputError
from robustwf.farm import Farm
from robustwf.wake.models import WakeModel, get_model, param_vector
from robustwf.wake.params import PAPER_BOUNDS, WakeParams

__all__ = [
    "CALIBRATED_NAMES",
    "CalibrationResult",
    "SliceProblem",
    "ValidationResult",
    "calibrate",
    "default_bounds",
    "synthetic_slices",
    "validate_farm",
]

#: The paper's calibrated parameters Psi.
CALIBRATED_NAMES: tuple[str, ...] = ("alpha", "beta", "ka", "kb", "ad", "bd")
_ORDER = tuple(f.name for f in fields(WakeParams))

Progress = Callable[[str], None]


def _no_progress(_: str) -> None:
    return None


def default_bounds(model: str | WakeModel, diameter: float) -> dict[str, tuple[float, float]]:
    """The paper's bounds in the form of ``model``'s parameters.

    ``bastankhah2016`` uses the paper's Table as is. ``floris-gauss`` writes the near-wake
    coefficients as ``4 alpha`` and ``2 beta`` and the rotor offset ``ad`` in metres, so its
    bounds are the paper's divided by 4 and 2 and multiplied by ``diameter`` [m].

    Parameters
    ----------
    model
        The formulation or its name.
    diameter
        Rotor diameter [m].
    """
    name = get_model(model).name
    bounds = dict(PAPER_BOUNDS)
    if name == "floris-gauss":
        bounds["alpha"] = tuple(b / 4.0 for b in PAPER_BOUNDS["alpha"])
        bounds["beta"] = tuple(b / 2.0 for b in PAPER_BOUNDS["beta"])
        bounds["ad"] = tuple(b * diameter for b in PAPER_BOUNDS["ad"])
    return bounds


@dataclass(frozen=True)
class SliceProblem:
    """Slice data flattened for the surrogate: C cases x N points.

    Build it with :meth:`from_dataset`. Attributes ending in ``_c`` are per case, ``_cn`` per
    case and point, ``_n`` per point.

    Parameters
    ----------
    farm
        One turbine at the origin with the data's rotor diameter and hub height.
    x_n, y_n, z_n
        Point coordinates [m] (rotor at x = y = 0).
    x_D_n
        Slice distance of each point [D].
    u_cn
        High-fidelity streamwise velocity [m/s] (NaN where not sampled).
    background_cn
        Turbine-free velocity at the points [m/s], or ``None``.
    wind_speed_c, ti_c, yaw_c, pitch_c
        Case conditions [m/s], [-], [deg], [deg].
    labels_c
        Case labels.
    """

    farm: Farm
    x_n: np.ndarray
    y_n: np.ndarray
    z_n: np.ndarray
    x_D_n: np.ndarray
    u_cn: np.ndarray
    background_cn: np.ndarray | None
    wind_speed_c: np.ndarray
    ti_c: np.ndarray
    yaw_c: np.ndarray
    pitch_c: np.ndarray
    labels_c: tuple[str, ...]

    @classmethod
    def from_dataset(cls, ds: xr.Dataset, reference: str = "background",
                     cases: Sequence[str] | None = None,
                     x_D: Sequence[float] | None = None, blockage: bool = True
                     ) -> SliceProblem:
        """Flatten a :data:`~robustwf.hifi.schema.SLICES` dataset.

        Parameters
        ----------
        ds
            The slices.
        reference
            ``"background"`` (needs ``u_background``) or ``"uniform"`` (module docstring).
        blockage
            Scale the background by the data's ``blockage_factor`` (case, x_D) if present.
        cases
            Case labels to keep (default all).
        x_D
            Slice distances to keep [D] (default all).
        """
        from robustwf.hifi.schema import SLICES, validate
        from robustwf.turbine import nrel5mw

        validate(ds, SLICES)
        if reference not in ("background", "uniform"):
            raise InputError("reference", "'background' or 'uniform'", reference)
        if cases is not None:
            ds = ds.sel(case=list(cases))
        if x_D is not None:
            ds = ds.sel(x_D=list(x_D))
        if ds.sizes["case"] == 0:
            raise InputError("cases", "at least one case", cases)
        d = np.unique(ds["rotor_diameter"].values)
        hub = np.unique(ds["hub_height"].values)
        if d.size != 1 or hub.size != 1:
            raise DataError("rotor_diameter/hub_height", "one value for every case",
                            (d.tolist(), hub.tolist()))
        if reference == "background" and "u_background" not in ds:
            raise DataError("u_background", "the turbine-free velocity for "
                            "reference='background'", "missing")
        diameter = float(d[0])
        xg, yg, zg = np.meshgrid(ds["x_D"].values * diameter, ds["y"].values, ds["z"].values,
                                 indexing="ij")
        xd = np.broadcast_to(ds["x_D"].values[:, None, None], xg.shape)
        n_c = ds.sizes["case"]
        u = ds["u"].transpose("case", "x_D", "y", "z").values.reshape(n_c, -1).astype(float)
        bg = None
        if reference == "background":
            bg4 = ds["u_background"].transpose("case", "x_D", "y", "z").values.astype(float)
            if blockage and "blockage_factor" in ds:
                f = ds["blockage_factor"].transpose("case", "x_D").values.astype(float)
                bg4 = bg4 * f[:, :, None, None]
            bg = bg4.reshape(n_c, -1)
        return cls(
            farm=Farm([0.0], [0.0], nrel5mw(rotor_diameter=diameter,
                                            hub_height=float(hub[0])), name="single"),
            x_n=xg.ravel(), y_n=yg.ravel(), z_n=zg.ravel(), x_D_n=xd.ravel().copy(),
            u_cn=u, background_cn=bg,
            wind_speed_c=ds["wind_speed"].values.astype(float),
            ti_c=ds["turbulence_intensity"].values.astype(float),
            yaw_c=ds["yaw"].values.astype(float), pitch_c=ds["pitch"].values.astype(float),
            labels_c=tuple(str(c) for c in ds["case"].values),
        )

    @property
    def n_cases(self) -> int:
        """Number of cases C."""
        return int(self.u_cn.shape[0])

    @property
    def n_points(self) -> int:
        """Number of points N per case."""
        return int(self.u_cn.shape[1])

    def predict(self, model: WakeModel, params_sk: np.ndarray) -> np.ndarray:
        """Surrogate velocity [m/s] for K parameter vectors, shape (K, C, N), in ONE call.

        Parameters
        ----------
        model
            The wake formulation.
        params_sk
            Parameter vectors, (K, 10) in the kernel's order
            (:func:`robustwf.wake.models.param_vector`).
        """
        from robustwf.flowfield import sample_points
        from robustwf.solver import Controls, Inflow

        params_sk = np.atleast_2d(np.asarray(params_sk, dtype=float))
        n_k, n_c = params_sk.shape[0], self.n_cases
        inflow = Inflow(wind_speed=np.tile(self.wind_speed_c, n_k), wind_direction=270.0,
                        turbulence_intensity=np.tile(self.ti_c, n_k), shear_exponent=0.0)
        controls = Controls(yaw=np.tile(self.yaw_c, n_k)[:, None],
                            pitch=np.tile(self.pitch_c, n_k)[:, None])
        params = np.repeat(params_sk, n_c, axis=0)
        u = sample_points(self.farm, self.x_n, self.y_n, self.z_n, inflow, controls, model,
                          params).reshape(n_k, n_c, self.n_points)
        if self.background_cn is not None:
            u = u / self.wind_speed_c[None, :, None] * self.background_cn[None]
        return u

    def residuals(self, model: WakeModel, params_sk: np.ndarray) -> np.ndarray:
        """Model minus data [m/s], (K, C, N); NaN where the data are NaN.

        Parameters
        ----------
        model, params_sk
            As for :meth:`predict`.
        """
        return self.predict(model, params_sk) - self.u_cn[None]

    def rmse_by_distance(self, residual_cn: np.ndarray) -> dict[float, float]:
        """RMS error [m/s] per slice distance [D] over every case.

        Parameters
        ----------
        residual_cn
            Residuals [m/s], (C, N); NaN values are left out.
        """
        out = {}
        for xd in np.unique(self.x_D_n):
            r = residual_cn[:, self.x_D_n == xd]
            out[float(xd)] = float(np.sqrt(np.nanmean(r**2)))
        return out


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


def _check_names(names: Sequence[str]) -> tuple[str, ...]:
    names = tuple(names)
    if not names:
        raise InputError("params", "at least one parameter name", names)
    unknown = [n for n in names if n not in _ORDER]
    if unknown:
        raise InputError("params", f"names among {list(_ORDER)}", unknown)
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
    progress: Progress = _no_progress,
    reference: str = "background",
    blockage: bool = True,
) -> CalibrationResult:
    """Fit wake parameters to high-fidelity slices.

    Parameters
    ----------
    data
        A :data:`~robustwf.hifi.schema.SLICES` dataset or a prepared :class:`SliceProblem`.
    params
        Names of the parameters to fit (any subset of :class:`WakeParams`' fields).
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
        ``"background"`` or ``"uniform"`` (module docstring).
    blockage
        Apply the data's ``blockage_factor`` to the background (module docstring).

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
    names = _check_names(params)
    defaults = default_bounds(base_model, float(problem.farm.turbine.rotor_diameter))
    given = dict(bounds or {})
    unknown = set(given) - set(names)
    if unknown:
        raise InputError("bounds", f"keys among the fitted parameters {list(names)}",
                         sorted(unknown))
    box = {}
    for n in names:
        if n in given:
            box[n] = (float(given[n][0]), float(given[n][1]))
        elif n in defaults:
            box[n] = (float(defaults[n][0]), float(defaults[n][1]))
        else:
            raise InputError("bounds", f"bounds for {n!r} (no default)", sorted(given))
        if not box[n][0] < box[n][1]:
            raise InputError(f"bounds.{n}", "lower < upper", box[n])
    lo = np.array([box[n][0] for n in names])
    hi = np.array([box[n][1] for n in names])
    base_vec = param_vector(base_model.params)
    idx = np.array([_ORDER.index(n) for n in names])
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


def synthetic_slices(template: xr.Dataset, params: WakeParams, model: str | WakeModel =
                     "bastankhah2016", noise_std: float = 0.0,
                     rng: np.random.Generator | None = None,
                     reference: str = "background") -> xr.Dataset:
    """Slices generated by the surrogate itself, for identifiability tests.

    The template's grid, cases and (with ``reference="background"``) turbine-free velocity are
    kept; ``u`` becomes the surrogate's prediction with ``params`` plus Gaussian noise.

    Parameters
    ----------
    template
        A slice dataset (:data:`~robustwf.hifi.schema.SLICES`) giving grid and cases.
    params
        The parameters that generate the data.
    model
        The formulation or its name.
    noise_std
        Standard deviation of the added noise [m/s].
    rng
        Random generator of the noise; ``None`` is a generator seeded with 0.
    reference
        ``"background"`` or ``"uniform"``, as for :meth:`SliceProblem.from_dataset`.
    """
    if noise_std < 0:
        raise InputError("noise_std", "a non-negative standard deviation [m/s]", noise_std)
    problem = SliceProblem.from_dataset(template, reference=reference)
    m = get_model(get_model(model).name, params)
    u = problem.predict(m, param_vector(params)[None])[0]
    if noise_std > 0:
        u = u + (rng or np.random.default_rng(0)).normal(0.0, noise_std, u.shape)
    out = template.copy()
    shape = tuple(template.sizes[d] for d in ("case", "x_D", "y", "z"))
    out["u"] = (("case", "x_D", "y", "z"), u.reshape(shape).astype(np.float32),
                dict(template["u"].attrs))
    out.attrs = {**template.attrs, "source": "robustwf surrogate (synthetic, identifiability "
                 "test)", "synthetic_params": str(params.to_dict()),
                 "synthetic_noise_std_m_s": float(noise_std)}
    return out


@dataclass
class ValidationResult:
    """The outcome of :func:`validate_farm`.

    Parameters
    ----------
    dataset
        ``power`` (param_set, turbine) [W] with the high-fidelity ``power_hifi`` (turbine);
        hub-height profiles ``u_profile`` (param_set, station, y) and ``u_profile_hifi``
        (station, y) [m/s]; the surrogate plane ``u_plane`` (param_set, y, x).
    summary
        Per parameter set: power errors [W] and relative errors [-], plane and profile RMS
        errors [m/s].
    """

    dataset: xr.Dataset
    summary: dict[str, dict[str, Any]]


def validate_farm(farm_flow: xr.Dataset, param_sets: Mapping[str, WakeParams],
                  model: str = "bastankhah2016",
                  stations_D: Sequence[float] = (2.0, 4.0),
                  reference: str = "background", blockage: bool = True,
                  progress: Progress = _no_progress) -> ValidationResult:
    """Compare the surrogate with a high-fidelity farm flow (:data:`FARM_FLOW`).

    Parameters
    ----------
    farm_flow
        Hub-height plane with turbine positions, yaw, pitch and power.
    param_sets
        Named parameter sets to compare (e.g. nominal and calibrated).
    model
        Formulation.
    stations_D
        Distances behind each turbine column [D] where lateral hub-height profiles are
        compared (the paper's validation figure); between the 5 D spaced columns, clear of
        the next rotors' induction zone.
    reference
        ``"background"``: apply the surrogate's deficit to ``u_background`` (as in the
        calibration); ``"uniform"``: compare the uniform-inflow surrogate directly.
    blockage
        Scale the background by the data's ``blockage_factor`` (x) if present.
    progress
        Called with a line of text per parameter set.

    Returns
    -------
    ValidationResult
    """
    from robustwf.flowfield import sample_points
    from robustwf.hifi.schema import FARM_FLOW, validate
    from robustwf.solver import Controls, Inflow, evaluate
    from robustwf.turbine import nrel5mw

    validate(farm_flow, FARM_FLOW)
    for name in ("turbine_x", "turbine_y", "yaw", "power"):
        if name not in farm_flow:
            raise DataError(name, "a per-turbine variable of the farm flow", "missing")
    if not param_sets:
        raise InputError("param_sets", "at least one named parameter set", param_sets)
    if reference == "background" and "u_background" not in farm_flow:
        raise DataError("u_background", "the turbine-free plane for reference='background'",
                        "missing")
    attrs = farm_flow.attrs
    d = float(attrs.get("rotor_diameter", 126.0))
    hub = float(attrs.get("hub_height", 90.0))
    u_inf = float(attrs.get("wind_speed", 8.0))
    ti = float(attrs.get("turbulence_intensity", 0.06))
    wd = float(attrs.get("wind_direction", 270.0))
    farm = Farm(farm_flow["turbine_x"].values, farm_flow["turbine_y"].values,
                nrel5mw(rotor_diameter=d, hub_height=hub), name="validation")
    yaw = farm_flow["yaw"].values
    pitch = farm_flow["pitch"].values if "pitch" in farm_flow else np.zeros_like(yaw)
    names = list(param_sets)
    k = len(names)
    m = get_model(model)
    params = np.stack([param_vector(param_sets[n]) for n in names])
    inflow = Inflow(np.full(k, u_inf), wd, ti, shear_exponent=0.0)
    controls = Controls(yaw=np.tile(yaw, (k, 1)), pitch=np.tile(pitch, (k, 1)))
    res = evaluate(farm, inflow, controls, m, params=params)
    xs, ys = farm_flow["x"].values, farm_flow["y"].values
    gx, gy = np.meshgrid(xs, ys)
    u_plane = sample_points(farm, gx, gy, hub, inflow, controls, m, params, result=res)
    u_plane = u_plane.reshape(k, ys.size, xs.size)
    if reference == "background":
        bg = farm_flow["u_background"].values
        if blockage and "blockage_factor" in farm_flow:
            bg = bg * farm_flow["blockage_factor"].values[None, :]
        u_plane = u_plane / u_inf * bg[None]
    hifi = farm_flow["u"].values
    columns = np.unique(np.round(farm.x, 6))
    st_x = np.array([c + s * d for c in columns for s in stations_D])
    st_label = [f"col{i}_{s:g}D" for i, _ in enumerate(columns) for s in stations_D]
    keep = (st_x >= xs.min()) & (st_x <= xs.max())
    st_x = st_x[keep]
    st_label = [lab for lab, kp in zip(st_label, keep, strict=False) if kp]
    ix = [int(np.argmin(np.abs(xs - x))) for x in st_x]
    prof_model = u_plane[:, :, ix].transpose(0, 2, 1)
    prof_hifi = hifi[:, ix].T
    p_hifi = farm_flow["power"].values
    summary = {}
    for i, n in enumerate(names):
        err = res.power[i] - p_hifi
        r_plane = u_plane[i] - hifi
        summary[n] = {
            "power_error_W": err.tolist(),
            "power_relative_error": (err / p_hifi).tolist(),
            "farm_power_W": float(res.power[i].sum()),
            "farm_power_hifi_W": float(p_hifi.sum()),
            "farm_power_relative_error": float(err.sum() / p_hifi.sum()),
            "power_rmse_W": float(np.sqrt(np.mean(err**2))),
            "plane_rmse_m_s": float(np.sqrt(np.nanmean(r_plane**2))),
            "profile_rmse_m_s": float(np.sqrt(np.nanmean((prof_model[i] - prof_hifi) ** 2))),
        }
        progress(f"{n}: farm power {res.power[i].sum() / 1e6:.3f} MW vs high-fidelity "
                 f"{p_hifi.sum() / 1e6:.3f} MW, plane RMSE "
                 f"{summary[n]['plane_rmse_m_s']:.3f} m/s")
    ds = xr.Dataset(
        {
            "power": (("param_set", "turbine"), res.power,
                      {"units": "W", "long_name": "surrogate power"}),
            "power_hifi": (("turbine",), p_hifi, {"units": "W",
                                                   "long_name": "high-fidelity power"}),
            "u_profile": (("param_set", "station", "y"), prof_model,
                          {"units": "m/s", "long_name": "surrogate hub-height velocity"}),
            "u_profile_hifi": (("station", "y"), prof_hifi,
                               {"units": "m/s", "long_name": "high-fidelity hub-height "
                                "velocity"}),
            "u_plane": (("param_set", "y", "x"), u_plane,
                        {"units": "m/s", "long_name": "surrogate hub-height velocity"}),
            "u_plane_hifi": (("y", "x"), hifi, {"units": "m/s",
                                                "long_name": "high-fidelity hub-height "
                                                "velocity"}),
        },
        coords={"param_set": names, "turbine": np.arange(farm.n_turbines),
                "station": st_label, "station_x": ("station", st_x, {"units": "m"}),
                "x": ("x", xs, {"units": "m"}), "y": ("y", ys, {"units": "m"}),
                "turbine_x": ("turbine", farm.x, {"units": "m"}),
                "turbine_y": ("turbine", farm.y, {"units": "m"}),
                "yaw": ("turbine", yaw, {"units": "deg"})},
        attrs={"model": m.name, "reference": reference, "blockage": int(blockage),
               "hifi_source": str(attrs.get("source", ""))},
    )
    return ValidationResult(ds, summary)

