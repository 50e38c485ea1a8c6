"""The 2019 tutorial's batch estimator: a window of measurements, averaged, then a bounded
weighted least-squares fit of ``[I, U]`` to the mean turbine powers.

Doekemeijer, Fleming & van Wingerden (ACC 2019), Eq. (estimation)::

    Xi_opt = argmin_Xi  sum_i w_i (P_i,measured - P_i,surrogate(Xi))**2,   Xi = [I, U]

with weights 3 (upstream column), 2 (middle) and 1 (last), the measurements averaged over the
past 300 s (the paper; the published code averaged the last 300 samples, 150 s at 0.5 s) and the
search bounded to I in [0, 0.4], U in [6, 10] m/s (the code's bounds). The published code
divided the errors by [1, 1, 1, 2, 2, 2, 3, 3, 3] instead, i.e. weights [1, 1/4, 1/9] on the
squares; pass ``weights`` to reproduce it. The wind direction is not fitted: it is the fused
per-turbine estimate (each turbine's window mean, fused with its own standard deviation, so
the paper's ``sigma_i / sqrt(N_t)``), or the prior when no direction is measured.

The fit is :func:`scipy.optimize.least_squares` (trust-region reflective, bounds) with the
Jacobian from one-sided finite differences, all perturbed states evaluated in ONE batched
surrogate call. The covariance is the Gauss-Newton one, ``s**2 (J^T J)^-1``, with ``s**2`` the
residual variance (``2 cost / (m - 2)``) or 1 when ``power_std_W`` is given, plus the
direction's variance propagated through the fit's sensitivity to the direction.
"""

from __future__ import annotations

import time as _time
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import least_squares

from robustwf.errors import InputError
from robustwf.estimation.base import (
    Measurement,
    MeasurementWindow,
    PowerModel,
    check_window,
    controller_settings,
)
from robustwf.estimation.result import Estimate, HistoryRecorder, wrap_direction
from robustwf.estimation.wind_direction import circular_mean, fuse_wind_directions

if TYPE_CHECKING:
    import xarray as xr

    from robustwf.cases import Case

__all__ = ["BatchEstimator"]


class BatchEstimator:
    """Window-mean, bounded weighted least-squares estimate of ``[U, I]`` (and fused ``phi``).

    Parameters
    ----------
    case
        Farm, model, nominal inflow (initial guess and direction prior) and the ``controller``
        settings: ``estimation_window`` [s], ``estimator_weights``, ``wind_speed_bounds``
        [m/s], ``ti_bounds`` [-], ``wind_direction_sigma_turbine`` [deg].
    window_s, window_samples
        The window: a duration [s] (default the case's, 300 s) or a sample count (the
        published code: 300). At most one.
    weights
        Per-turbine weights w_i [-], (T,) (default the case's).
    wind_speed_bounds, ti_bounds
        Search bounds [m/s], [-] (default the case's).
    power_std_W
        Standard deviation of one power sample of a weight-1 turbine [W]: the covariance is then
        absolute (``var_i = power_std_W**2 / (w_i n_i)``). Default ``None``: scaled by the
        residual variance (1e5 W assumed when there are no more turbines than parameters).
    direction_std_deg
        Per-turbine direction standard deviation [deg] (default the case's, 6).
    direction_gate_sigma
        Sensor rejection gate of the direction fusion (``None`` keeps every sensor).
    direction_errors_white
        ``False`` (the paper): a turbine's window-mean direction keeps its ``sigma_i`` (the
        blade-load estimator's errors are correlated over a window), so the fused direction has
        ``sigma_i / sqrt(N_t)``. ``True``: errors independent from sample to sample, so a
        turbine's window mean of ``n_i`` samples has ``sigma_i / sqrt(n_i)``.
    prior_direction_deg, prior_direction_std_deg
        Direction used when none is measured [deg] (default: the case's nominal, 6 deg).
    refit_interval_s
        :meth:`update` refits when this long [s] has passed since the last fit (0: every
        update; the paper re-estimated every 600 s; ``math.inf``: only the first update fits).
        :meth:`estimate` always refits when samples arrived since the last fit, so a controller
        that needs the estimate once per control period can feed every step cheaply with a
        large interval and call :meth:`estimate` when it needs one.
    relative_step
        Finite-difference step relative to the bound range [-].
    max_nfev
        Function-evaluation budget of the least-squares solver.
    propagate_direction_uncertainty
        Add the direction's variance, through the fit's sensitivity ``d[I, U]/dphi``, to the
        covariance of ``[U, I]`` (and the cross terms with ``phi``). The fit is conditional on
        the fused direction, and downstream powers depend strongly on it; without this the
        reported ``[U, I]`` spread is that of the power noise alone.
    direction_step_deg
        Central finite-difference step for ``d[I, U]/dphi`` [deg].
    yaw_frame
        ``"wind"`` or ``"heading"`` (see :class:`~robustwf.estimation.base.PowerModel`).
    """

    name = "batch"

    def __init__(self, case: Case, *, window_s: float | None = None,
                 window_samples: int | None = None, weights: ArrayLike | None = None,
                 wind_speed_bounds: tuple[float, float] | None = None,
                 ti_bounds: tuple[float, float] | None = None,
                 power_std_W: float | None = None, direction_std_deg: ArrayLike | None = None,
                 direction_gate_sigma: float | None = 3.5, direction_errors_white: bool = False,
                 prior_direction_deg: float | None = None, prior_direction_std_deg: float = 6.0,
                 refit_interval_s: float = 0.0, relative_step: float = 1e-4,
                 max_nfev: int = 100, propagate_direction_uncertainty: bool = True,
                 direction_step_deg: float = 0.1, yaw_frame: str = "wind"):
        settings = controller_settings(case)
        n_t = case.n_turbines
        self.case = case
        default_window = None if window_samples is not None else settings["window_s"]
        self.window_s, self.window_samples = check_window(window_s, window_samples,
                                                          default_window)
        w = settings["weights"] if weights is None else np.array(weights, dtype=float)
        if w.shape != (n_t,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise InputError("weights", f"{n_t} positive weights", weights)
        self.weights = w
        self.wind_speed_bounds = self._bounds("wind_speed_bounds", wind_speed_bounds
                                              or settings["wind_speed_bounds"], 0.0)
        self.ti_bounds = self._bounds("ti_bounds", ti_bounds or settings["ti_bounds"], 0.0, 1.0)
        if power_std_W is not None and not (np.isfinite(power_std_W) and power_std_W > 0):
            raise InputError("power_std_W", "a positive standard deviation [W] or None",
                             power_std_W)
        self.power_std_W = power_std_W
        self.direction_std_deg = (settings["direction_std_deg"] if direction_std_deg is None
                                  else direction_std_deg)
        self.direction_gate_sigma = direction_gate_sigma
        self.direction_errors_white = bool(direction_errors_white)
        self.prior_direction_deg = (case.wind_direction if prior_direction_deg is None
                                    else float(prior_direction_deg))
        if not (np.isfinite(prior_direction_std_deg) and prior_direction_std_deg > 0):
            raise InputError("prior_direction_std_deg", "a positive standard deviation [deg]",
                             prior_direction_std_deg)
        self.prior_direction_std_deg = float(prior_direction_std_deg)
        if not (refit_interval_s >= 0):
            raise InputError("refit_interval_s", "a non-negative duration [s]", refit_interval_s)
        self.refit_interval_s = float(refit_interval_s)
        if not (np.isfinite(relative_step) and 0 < relative_step < 0.1):
            raise InputError("relative_step", "a step in (0, 0.1)", relative_step)
        self.relative_step = float(relative_step)
        if int(max_nfev) < 1:
            raise InputError("max_nfev", "a positive integer", max_nfev)
        self.max_nfev = int(max_nfev)
        self.propagate_direction_uncertainty = bool(propagate_direction_uncertainty)
        if not (np.isfinite(direction_step_deg) and 0 < direction_step_deg <= 5):
            raise InputError("direction_step_deg", "a step in (0, 5] deg", direction_step_deg)
        self.direction_step_deg = float(direction_step_deg)
        self.power_model = PowerModel(case, yaw_frame)
        self.reset()

    @staticmethod
    def _bounds(name: str, value: Any, low: float, high: float = np.inf) -> tuple[float, float]:
        try:
            lo, hi = (float(v) for v in value)
        except (TypeError, ValueError) as err:
            raise InputError(name, "a pair (low, high)", value) from err
        if not (np.isfinite(lo) and np.isfinite(hi) and low <= lo < hi <= high):
            raise InputError(name, f"bounds with {low} <= low < high <= {high}", value)
        return lo, hi

    def reset(self) -> None:
        """Forget every measurement and the history."""
        self.window = MeasurementWindow(self.window_s, self.window_samples)
        self._recorder = HistoryRecorder(self.name)
        self.time_s_: float | None = None
        self._last_fit_time: float | None = None
        self._stale = False
        u, _, ti = self.case.inflow.arrays()
        self._guess = np.array([np.clip(ti[0], *self.ti_bounds),
                                np.clip(u[0], *self.wind_speed_bounds)])
        cov = np.diag([0.0, 0.0, self.prior_direction_std_deg**2])
        self._last = Estimate(self._guess[1], self._guess[0], self.prior_direction_deg, cov,
                              {"iterations": 0, "fitted": False}, 0.0, None, self.name)

    def estimate(self) -> Estimate:
        """The fit to the current window: refits if samples arrived since the last fit (and the
        window holds a finite power); before any data, the initial guess with zero covariance
        for ``[U, I]``."""
        if self._stale and any(s.powers_W is not None and np.any(np.isfinite(s.powers_W))
                               for s in self.window):
            self.fit()
        return self._last

    def history(self) -> xr.Dataset:
        """Every estimate returned by :meth:`update`, over ``time``."""
        return self._recorder.to_dataset()

    def update(self, time_s: float, powers_W: ArrayLike | None, yaw_deg: ArrayLike,
               pitch_deg: ArrayLike | None = None,
               wind_directions_deg: ArrayLike | None = None) -> Estimate:
        """Add one sample to the window; refit when ``refit_interval_s`` has passed.

        Parameters
        ----------
        time_s
            Time [s], non-decreasing.
        powers_W
            Turbine powers [W], (T,); NaN marks a missing value.
        yaw_deg, pitch_deg
            Set-points in force [deg], (T,).
        wind_directions_deg
            Per-turbine direction estimates [deg], (T,), optional.

        Returns
        -------
        Estimate
            The latest fit.
        """
        m = Measurement.from_arrays(self.case.n_turbines, time_s,
                                    powers_W if powers_W is not None
                                    else np.full(self.case.n_turbines, np.nan),
                                    yaw_deg, pitch_deg, wind_directions_deg)
        if self.time_s_ is not None and m.time_s < self.time_s_:
            raise InputError("time_s", f"a time >= the previous one ({self.time_s_} s)", m.time_s)
        self.time_s_ = m.time_s
        self.window.append(m)
        self._stale = True
        due = (self._last_fit_time is None
               or m.time_s - self._last_fit_time >= self.refit_interval_s * (1 - 1e-12))
        if due and np.any(np.isfinite(m.powers_W)):
            self.fit()
        self._recorder.append(self._last, m.time_s)
        return self._last

    def fit(self) -> Estimate:
        """Fit ``[I, U]`` to the current window now and return the estimate.

        Raises
        ------
        InputError
            If the window holds no finite power.
        """
        start = _time.perf_counter()
        samples = list(self.window)
        if not samples:
            raise InputError("window", "at least one measurement (call update first)", 0)
        n_t = self.case.n_turbines
        powers = np.array([s.powers_W for s in samples])
        valid = np.isfinite(powers)
        n_valid = np.count_nonzero(valid, axis=0)
        used = n_valid > 0
        if not np.any(used):
            raise InputError("powers_W", "at least one finite power in the window", powers)
        mean_power = np.where(used, np.nansum(powers, axis=0) / np.maximum(n_valid, 1), np.nan)

        settings = np.array([np.concatenate([s.yaw_deg, s.pitch_deg]) for s in samples])
        unique, inverse = np.unique(settings, axis=0, return_inverse=True)
        inverse = np.asarray(inverse).reshape(-1)
        counts = np.zeros((unique.shape[0], n_t))
        np.add.at(counts, inverse, valid.astype(float))
        share = counts / np.maximum(n_valid, 1)[None, :]
        yaw_k, pitch_k = unique[:, :n_t], unique[:, n_t:]
        n_k = unique.shape[0]

        direction, direction_std, direction_info = self._direction(samples)
        if self.power_std_W is None:
            scale = np.full(n_t, 1.0e6)
        else:
            scale = self.power_std_W / np.sqrt(np.maximum(n_valid, 1))
        sqrt_w = np.sqrt(self.weights) / scale
        model = self.power_model
        before = model.n_evaluations

        def predict(params_s2: np.ndarray, directions_s: ArrayLike = direction) -> np.ndarray:
            """Window-mean predicted powers [W], (S, T), for S parameter rows [I, U] and
            directions [deg] (S,) or scalar."""
            n_s = params_s2.shape[0]
            phi_s = np.broadcast_to(np.asarray(directions_s, dtype=float), (n_s,))
            states = np.column_stack([np.repeat(params_s2[:, 1], n_k),
                                      np.repeat(params_s2[:, 0], n_k),
                                      np.repeat(phi_s, n_k)])
            p = model.powers(states, np.tile(yaw_k, (n_s, 1)), np.tile(pitch_k, (n_s, 1)))
            return np.einsum("skt,kt->st", p.reshape(n_s, n_k, n_t), share)

        lower = np.array([self.ti_bounds[0], self.wind_speed_bounds[0]])
        upper = np.array([self.ti_bounds[1], self.wind_speed_bounds[1]])
        steps = self.relative_step * (upper - lower)

        def residuals(p: np.ndarray) -> np.ndarray:
            return (sqrt_w * (mean_power - predict(p[None, :])[0]))[used]

        def jacobian(p: np.ndarray) -> np.ndarray:
            sign = np.where(p + steps <= upper, 1.0, -1.0)
            h = sign * steps
            rows = np.vstack([p, p + np.diag(h)])
            pred = predict(rows)
            return (-(pred[1:] - pred[0]) / h[:, None] * sqrt_w).T[used]

        x0 = np.clip(self._guess, lower, upper)
        sol = least_squares(residuals, x0, jac=jacobian, bounds=(lower, upper),
                            x_scale=upper - lower, method="trf", max_nfev=self.max_nfev)
        m_used = int(np.count_nonzero(used))
        jac, jac_phi = self._jacobians(sol.x, steps, upper, direction, predict, sqrt_w, used)
        dof = m_used - 2
        if self.power_std_W is not None:
            s2, sigma_source = 1.0, "power_std_W"
        elif dof > 0:
            s2, sigma_source = 2.0 * sol.cost / dof, "residuals"
        else:
            s2, sigma_source = (1.0e5 / 1.0e6) ** 2, "assumed 1e5 W"
        normal_inv = np.linalg.pinv(jac.T @ jac)
        cov_iu = s2 * normal_inv
        # sensitivity of the fit to the direction it was made at: d[I, U]/dphi [1/deg, m/s/deg]
        sensitivity = np.zeros(2)
        if self.propagate_direction_uncertainty:
            sensitivity = -normal_inv @ jac.T @ jac_phi
            sensitivity[np.asarray(sol.active_mask) != 0] = 0.0
        cov_iu = cov_iu + np.outer(sensitivity, sensitivity) * direction_std**2
        cov_iu = 0.5 * (cov_iu + cov_iu.T)
        order = [1, 0]
        cov = np.zeros((3, 3))
        cov[:2, :2] = cov_iu[np.ix_(order, order)]
        cov[:2, 2] = cov[2, :2] = sensitivity[order] * direction_std**2
        cov[2, 2] = direction_std**2
        self._guess = sol.x.copy()
        residual_full = np.full(n_t, np.nan)
        residual_full[used] = mean_power[used] - predict(sol.x[None, :])[0][used]
        diagnostics = {
            "iterations": int(sol.nfev), "njev": int(sol.njev) if sol.njev is not None else 0,
            "status": int(sol.status), "message": str(sol.message), "success": bool(sol.success),
            "cost": float(sol.cost), "active_mask": np.asarray(sol.active_mask, dtype=float),
            "residuals_W": residual_full, "n_used": m_used, "n_rejected": 0,
            "n_samples": len(samples), "n_setpoints": n_k, "sigma_source": sigma_source,
            "nis": float(2.0 * sol.cost) if self.power_std_W is not None else np.nan,
            "n_evaluations": model.n_evaluations - before, "fitted": True, **direction_info,
        }
        self._last = Estimate(sol.x[1], sol.x[0], direction, cov, diagnostics,
                              _time.perf_counter() - start, samples[-1].time_s, self.name)
        self._last_fit_time = samples[-1].time_s
        self._stale = False
        return self._last

    def _jacobians(self, p: np.ndarray, steps: np.ndarray, upper: np.ndarray, direction: float,
                   predict: Any, sqrt_w: np.ndarray, used: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
        """Residual Jacobians at ``p`` = [I, U]: with respect to [I, U] (one-sided steps inside
        the bounds) and to the direction (central, +-``direction_step_deg``), one evaluate."""
        h = np.where(p + steps <= upper, 1.0, -1.0) * steps
        dphi = self.direction_step_deg
        rows = np.vstack([p, p + np.diag(h), p, p])
        phis = np.array([direction, direction, direction, direction + dphi, direction - dphi])
        pred = predict(rows, phis)
        jac = (-(pred[1:3] - pred[0]) / h[:, None] * sqrt_w).T[used]
        jac_phi = (-(pred[3] - pred[4]) / (2.0 * dphi) * sqrt_w)[used]
        return jac, jac_phi

    def _direction(self, samples: list[Measurement]) -> tuple[float, float, dict[str, Any]]:
        directions = [s.wind_directions_deg for s in samples if s.wind_directions_deg is not None]
        if directions:
            stacked = np.array(directions)
            per_turbine = circular_mean(stacked, axis=0)
            if np.any(np.isfinite(per_turbine)):
                std = np.broadcast_to(np.asarray(self.direction_std_deg, dtype=float),
                                      per_turbine.shape)
                if self.direction_errors_white:
                    std = std / np.sqrt(np.maximum(np.count_nonzero(np.isfinite(stacked), axis=0),
                                                   1))
                fused = fuse_wind_directions(per_turbine, std, self.direction_gate_sigma)
                return fused.wind_direction_deg, fused.std_deg, {
                    "direction_source": "fused", "direction_rejected": fused.rejected}
        return float(wrap_direction(self.prior_direction_deg)), self.prior_direction_std_deg, {
            "direction_source": "prior"}
