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

from robustwf.conventions import heading_from_yaw, wrap_360, yaw_from_heading
from robustwf.errors import InputError
from robustwf.estimation.advection import (
    advected_directions,
    advected_speed_ratios,
    advection_lags_s,
    delayed_setpoints,
    front_row,
    own_directions,
    wake_delays_s,
    window_mean_std,
)
from robustwf.estimation.base import (
    Measurement,
    MeasurementWindow,
    PowerModel,
    check_window,
    controller_settings,
    usable_powers,
)
from robustwf.estimation.result import Estimate, HistoryRecorder, at_bound_reason
from robustwf.estimation.settings import BatchSettings, batch_bounds, per_turbine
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
    settings
        The estimator's settings (default :class:`~robustwf.estimation.settings.BatchSettings`
        ``()``); the fields documented there.
    **overrides
        Individual settings by name (``refit_interval_s=10.0``), applied on top of
        ``settings``; an unknown name raises :class:`~robustwf.errors.InputError`.

    Attributes
    ----------
    settings : BatchSettings
        The validated settings.
    window_s, window_samples : float or None, int or None
        The window resolved for the case (a duration [s] or a sample count).
    weights : numpy.ndarray
        (T,) weights [-].
    wind_speed_bounds, ti_bounds : tuple
        Search bounds [m/s], [-].
    """

    name = "batch"
    settings_class = BatchSettings

    def __init__(self, case: Case, settings: BatchSettings | None = None, **overrides: Any):
        self.settings = s = BatchSettings.resolve(settings, overrides, f"estimator.{self.name}")
        defaults = controller_settings(case)
        self.case = case
        default_window = None if s.window_samples is not None else defaults["window_s"]
        self.window_s, self.window_samples = check_window(s.window_s, s.window_samples,
                                                          default_window)
        self.weights = (defaults["weights"] if s.weights is None
                        else per_turbine("weights", s.weights, case.n_turbines,
                                         allow_scalar=False))
        self.wind_speed_bounds = batch_bounds("wind_speed_bounds", s.wind_speed_bounds
                                              or defaults["wind_speed_bounds"])
        self.ti_bounds = batch_bounds("ti_bounds", s.ti_bounds or defaults["ti_bounds"])
        self.direction_std_deg = (defaults["direction_std_deg"] if s.direction_std_deg is None
                                  else s.direction_std_deg)
        self.prior_direction_deg = (case.wind_direction if s.prior_direction_deg is None
                                    else s.prior_direction_deg)
        self.power_model = PowerModel(case, s.yaw_frame, s.rotor_grid)
        self.advected = s.inflow == "advected"
        #: the history an ``"advected"`` fit reads: the window and the farm's longest wake
        #: delay at the lowest speed bound [s]
        self.history_s = None
        if self.advected:
            x, y = case.farm.x, case.farm.y
            extent = float(np.hypot(x[:, None] - x[None, :], y[:, None] - y[None, :]).max())
            self.history_s = self.window_s + extent / (
                self.wind_speed_bounds[0] * min(s.wake_convection_factor, 1.0))
        self.reset()

    @property
    def wants_direction_series(self) -> bool:
        """Whether the fit reads every sample's direction readings (``inflow="advected"``);
        the paper's fit reads those of the update."""
        return self.advected

    def reset(self) -> None:
        """Forget every measurement and the history."""
        self.window = MeasurementWindow(self.window_s, self.window_samples)
        self._buffer = MeasurementWindow(self.history_s) if self.advected else None
        self._recorder = HistoryRecorder(self.name)
        self.time_s_: float | None = None
        self._last_fit_time: float | None = None
        self._stale = False
        u, _, ti = self.case.inflow.arrays()
        self._guess = np.array([np.clip(ti[0], *self.ti_bounds),
                                np.clip(u[0], *self.wind_speed_bounds)])
        self._last = self._no_estimate(None)

    def _no_estimate(self, time_s: float | None) -> Estimate:
        """The ``"no-estimate"`` result: the initial guess, with the variance of a uniform
        distribution over the bounds for ``[U, I]`` (not a zero-variance prior)."""
        spans = np.array([np.diff(self.wind_speed_bounds)[0], np.diff(self.ti_bounds)[0]])
        cov = np.diag([*(spans**2 / 12.0), self.settings.prior_direction_std_deg**2])
        return Estimate(self._guess[1], self._guess[0], self.prior_direction_deg, cov,
                        {"iterations": 0, "fitted": False}, 0.0, time_s, self.name,
                        "no-estimate", "no usable power measurement in the window (finite, "
                        "and positive on at least one turbine): the guess of the last fit, or "
                        "the initial one")

    def _usable(self) -> bool:
        return any(usable_powers(s.powers_W) for s in self.window)

    def estimate(self) -> Estimate:
        """The fit to the current window: refits if samples arrived since the last fit and the
        window holds a usable sample (a finite, positive power); a ``"no-estimate"`` result
        (the initial guess, with the variance of a uniform distribution over the bounds) when
        it holds none."""
        if self._stale:
            if self._usable():
                self.fit()
            elif self._last.status != "no-estimate":
                self._last = self._no_estimate(self.time_s_)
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
        if self._buffer is not None:
            self._buffer.append(m)
        self._stale = True
        interval = self.settings.refit_interval_s
        due = (self._last_fit_time is None
               or m.time_s - self._last_fit_time >= interval * (1 - 1e-12))
        if due and usable_powers(m.powers_W):
            self.fit()
        self._recorder.append(self._last, m.time_s)
        return self._last

    def fit(self) -> Estimate:
        """Fit ``[I, U]`` to the current window now and return the estimate.

        Samples without a usable power (no finite, positive one: a stopped farm) are left out.

        Raises
        ------
        InputError
            If the window holds no usable power.
        """
        start = _time.perf_counter()
        samples = list(self.window)
        if not samples:
            raise InputError("window", "at least one measurement (call update first)", 0)
        if self.advected:
            return self._fit_advected(start)
        n_t = self.case.n_turbines
        powers = np.array([s.powers_W if usable_powers(s.powers_W) else np.full(n_t, np.nan)
                           for s in samples])
        mean_power, valid, n_valid, used = _window_means(powers)
        settings = np.array([np.concatenate([s.yaw_deg, s.pitch_deg]) for s in samples])
        unique, share = _setpoint_shares(settings, valid, n_valid)
        yaw_k, pitch_k = unique[:, :n_t], unique[:, n_t:]
        n_k = unique.shape[0]

        direction, direction_std, direction_info = self._direction(samples)
        if self.settings.power_std_W is None:
            scale = np.full(n_t, 1.0e6)
        else:
            scale = self.settings.power_std_W / np.sqrt(np.maximum(n_valid, 1))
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
        steps = self.settings.relative_step * (upper - lower)

        def residuals(p: np.ndarray) -> np.ndarray:
            return (sqrt_w * (mean_power - predict(p[None, :])[0]))[used]

        def jacobian(p: np.ndarray) -> np.ndarray:
            sign = np.where(p + steps <= upper, 1.0, -1.0)
            h = sign * steps
            rows = np.vstack([p, p + np.diag(h)])
            pred = predict(rows)
            return (-(pred[1:] - pred[0]) / h[:, None] * sqrt_w).T[used]

        from scipy.optimize import least_squares

        x0 = np.clip(self._guess, lower, upper)
        sol = least_squares(residuals, x0, jac=jacobian, bounds=(lower, upper),
                            x_scale=upper - lower, method="trf", max_nfev=self.settings.max_nfev)
        m_used = int(np.count_nonzero(used))
        jac, jac_phi = self._jacobians(sol.x, steps, upper, direction, predict, sqrt_w, used)
        dof = m_used - 2
        if self.settings.power_std_W is not None:
            s2, sigma_source = 1.0, "power_std_W"
        elif dof > 0:
            s2, sigma_source = 2.0 * sol.cost / dof, "residuals"
        else:
            s2, sigma_source = (1.0e5 / 1.0e6) ** 2, "assumed 1e5 W"
        normal_inv = np.linalg.pinv(jac.T @ jac)
        cov_iu = s2 * normal_inv
        # sensitivity of the fit to the direction it was made at: d[I, U]/dphi [1/deg, m/s/deg]
        sensitivity = np.zeros(2)
        if self.settings.propagate_direction_uncertainty:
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
            "nis": float(2.0 * sol.cost) if self.settings.power_std_W is not None else np.nan,
            "n_evaluations": model.n_evaluations - before, "fitted": True, **direction_info,
        }
        reason = at_bound_reason(sol.x[::-1], np.sqrt(np.diag(cov_iu))[::-1],
                                 self.wind_speed_bounds, self.ti_bounds)
        self._last = Estimate(sol.x[1], sol.x[0], direction, cov, diagnostics,
                              _time.perf_counter() - start, samples[-1].time_s, self.name,
                              "at-bound" if reason else "ok", reason)
        self._last_fit_time = samples[-1].time_s
        self._stale = False
        return self._last

    def _fit_advected(self, start: float) -> Estimate:
        """The ``inflow="advected"`` fit (see :class:`~robustwf.estimation.settings.
        BatchSettings`): each turbine's window inflow from the history, then ``[I, U]`` (and
        with ``fit_direction`` a farm-wide direction offset) fitted to the window-mean powers."""
        from scipy.optimize import least_squares

        st, case, n_t = self.settings, self.case, self.case.n_turbines
        history = list(self._buffer)
        times = np.array([m.time_s for m in history])
        powers = np.array([m.powers_W if usable_powers(m.powers_W) else np.full(n_t, np.nan)
                           for m in history])
        readings = np.array([np.full(n_t, np.nan) if m.wind_directions_deg is None
                             else m.wind_directions_deg for m in history])
        nominal = float(self.prior_direction_deg)
        yaw = np.array([m.yaw_deg for m in history])
        heading = yaw if st.yaw_frame == "heading" else heading_from_yaw(yaw, nominal)
        pitch = np.array([m.pitch_deg for m in history])
        window = times > times[-1] - self.window_s * (1.0 - 1e-12)

        mean_power, valid, n_valid, used = _window_means(powers[window])

        farm = case.farm
        measured = np.isfinite(readings)
        centre = float(circular_mean(readings[measured])) if np.any(measured) else nominal
        lags = advection_lags_s(farm.x, farm.y, centre, float(self._guess[1]))
        front = front_row(farm.x, farm.y, centre, farm.turbine.rotor_diameter)
        if np.any(measured):
            direction_t = advected_directions(times, readings, lags, self.window_s)
            if st.turbine_directions == "own":
                own = own_directions(times, readings, self.window_s)
                direction_t = np.where(np.isfinite(own), own, direction_t)
            sigma_t = np.broadcast_to(np.asarray(self.direction_std_deg, dtype=float), (n_t,))
            readers = np.any(measured, axis=0)
            direction_std = window_mean_std(float(np.mean(sigma_t[readers])),
                                            st.direction_error_tau_s, self.window_s) / np.sqrt(
                                                np.count_nonzero(readers))
            source = "advected readings"
        else:
            direction_t = np.full(n_t, nominal)
            direction_std, source = st.prior_direction_std_deg, "prior"
        ratio_t = advected_speed_ratios(times, powers, yaw_from_heading(heading, centre), lags,
                                        front, self.window_s, farm.turbine.cosine_loss_exponent)
        ratio_t = np.where(np.isfinite(ratio_t), ratio_t, 1.0)

        delays = wake_delays_s(farm.x, farm.y, centre, float(self._guess[1]),
                               st.wake_convection_factor)
        in_force = np.concatenate([delayed_setpoints(times, heading, delays, window),
                                   delayed_setpoints(times, pitch, delays, window)], axis=2)
        unique, share = _setpoint_shares(in_force.reshape(in_force.shape[0], -1), valid,
                                         n_valid)
        unique = unique.reshape(-1, n_t, 2 * n_t)
        heading_k, pitch_k = unique[:, :, :n_t], unique[:, :, n_t:]
        n_k = unique.shape[0]
        model = self.power_model
        before = model.n_evaluations

        def predict(rows: np.ndarray) -> np.ndarray:
            """Window-mean powers [W], (S, T), of rows [I, U, offset [deg]]."""
            n_s = rows.shape[0]
            d = np.repeat(direction_t[None, :] + rows[:, 2:3], n_k, axis=0)
            p = model.local_powers(np.repeat(rows[:, 1], n_k), np.repeat(rows[:, 0], n_k), d,
                                   ratio_t, np.tile(heading_k, (n_s, 1, 1)),
                                   np.tile(pitch_k, (n_s, 1, 1)))
            return np.einsum("skt,kt->st", p.reshape(n_s, n_k, n_t), share)

        if st.power_std_W is not None:
            scale = st.power_std_W / np.sqrt(np.maximum(n_valid, 1))
            s2, sigma_source = 1.0, "power_std_W"
        elif st.fit_direction:
            scale = np.full(n_t, _window_mean_error(times[window], powers[window], used))
            s2, sigma_source = 1.0, "block means"
        else:
            scale, s2, sigma_source = np.full(n_t, 1.0e6), None, "residuals"
        sqrt_w = np.sqrt(self.weights) / scale
        n_par = 3 if st.fit_direction else 2
        lower = np.array([self.ti_bounds[0], self.wind_speed_bounds[0], -5.0 * direction_std])
        upper = np.array([self.ti_bounds[1], self.wind_speed_bounds[1], 5.0 * direction_std])
        steps = np.append(st.relative_step * (upper[:2] - lower[:2]), st.direction_step_deg)

        def full(p: np.ndarray) -> np.ndarray:
            return np.append(p, 0.0) if p.size == 2 else p

        # Gaussian priors as extra residual rows: the direction offset's (the readings), and
        # with ti_drift_std the previous fit's I carried over its random walk
        prior_rows, prior_centre = [], []
        if n_par == 3:
            prior_rows.append(np.array([0.0, 0.0, 1.0 / direction_std]))
            prior_centre.append(0.0)
        last = self._last
        if (st.ti_drift_std is not None and last.diagnostics.get("fitted")
                and last.diagnostics.get("window_span_s", 0.0) >= 0.99 * self.window_s):
            elapsed = max(history[-1].time_s - float(last.time_s), 0.0)
            ti_std = np.sqrt(max(float(last.covariance[1, 1]), 0.0)
                             + st.ti_drift_std**2 * elapsed / 3600.0)
            if ti_std > 0:
                prior_rows.append(np.array([1.0 / ti_std, 0.0, 0.0]))
                prior_centre.append(float(last.turbulence_intensity) / ti_std)
        prior_jac = np.array(prior_rows).reshape(-1, 3)
        prior_centre = np.array(prior_centre)

        def residuals(p: np.ndarray) -> np.ndarray:
            r = (sqrt_w * (mean_power - predict(full(p)[None, :])[0]))[used]
            return np.concatenate([r, prior_jac @ full(p) - prior_centre])

        def linearise(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """Predicted powers at [I, U, offset] ``q`` and the residuals' Jacobian (data rows
            then prior rows, all three parameters), from one batched surrogate call."""
            h = np.where(q + steps <= upper, 1.0, -1.0) * steps
            pred = predict(np.vstack([q, q + np.diag(h)]))
            jac = (-(pred[1:] - pred[0]) / h[:, None] * sqrt_w).T[used]
            return pred[0], np.vstack([jac, prior_jac])

        def jacobian(p: np.ndarray) -> np.ndarray:
            return linearise(full(p))[1][:, :n_par]

        best = None
        offsets = (0.0, -1.5 * direction_std, 1.5 * direction_std) if n_par == 3 else (0.0,)
        for offset in offsets:
            x0 = np.clip(np.append(self._guess, offset)[:n_par], lower[:n_par], upper[:n_par])
            sol = least_squares(residuals, x0, jac=jacobian, bounds=(lower[:n_par],
                                                                      upper[:n_par]),
                                x_scale=(upper - lower)[:n_par], method="trf",
                                max_nfev=st.max_nfev)
            if best is None or sol.cost < best.cost:
                best = sol
        sol = best
        x = full(sol.x)
        m_used = int(np.count_nonzero(used))
        pred_x, jac_all = linearise(x)
        jac3 = jac_all[:m_used]  # the data rows
        if s2 is None:
            dof = m_used - 2
            s2 = 2.0 * sol.cost / dof if dof > 0 else (1.0e5 / 1.0e6) ** 2
            if dof <= 0:
                sigma_source = "assumed 1e5 W"
        if n_par == 3:
            cov_ipd = s2 * np.linalg.pinv(jac_all.T @ jac_all)
        else:
            jac, jac_phi = jac3[:, :2], jac3[:, 2]
            normal_inv = np.linalg.pinv(jac.T @ jac)
            sensitivity = np.zeros(2)
            if st.propagate_direction_uncertainty:
                sensitivity = -normal_inv @ jac.T @ jac_phi
                sensitivity[np.asarray(sol.active_mask) != 0] = 0.0
            cov_ipd = np.zeros((3, 3))
            cov_ipd[:2, :2] = s2 * normal_inv + np.outer(sensitivity, sensitivity) * (
                direction_std**2)
            cov_ipd[:2, 2] = cov_ipd[2, :2] = sensitivity * direction_std**2
            cov_ipd[2, 2] = direction_std**2
        order = [1, 0, 2]
        cov = cov_ipd[np.ix_(order, order)]
        cov = 0.5 * (cov + cov.T)
        direction = float(circular_mean(direction_t[front] + x[2]))
        self._guess = x[:2].copy()
        residual_full = np.full(n_t, np.nan)
        residual_full[used] = mean_power[used] - pred_x[used]
        diagnostics = {
            "iterations": int(sol.nfev), "njev": int(sol.njev) if sol.njev is not None else 0,
            "status": int(sol.status), "message": str(sol.message), "success": bool(sol.success),
            "cost": float(sol.cost), "active_mask": np.asarray(sol.active_mask, dtype=float),
            "residuals_W": residual_full, "n_used": m_used, "n_rejected": 0,
            "n_samples": int(np.count_nonzero(window)), "n_setpoints": n_k,
            "window_span_s": float(times[-1] - times[window][0] + (
                times[-1] - times[-2] if times.size > 1 else 0.0)),
            "sigma_source": sigma_source, "nis": np.nan,
            "n_evaluations": model.n_evaluations - before, "fitted": True,
            "direction_source": source, "direction_offset_deg": float(x[2]),
            "direction_std_deg": float(direction_std), "advection_lags_s": lags,
            "speed_ratios": ratio_t, "turbine_directions_deg": direction_t + x[2],
        }
        reason = at_bound_reason(x[1::-1], np.sqrt(np.diag(cov[:2, :2])),
                                 self.wind_speed_bounds, self.ti_bounds)
        self._last = Estimate(x[1], x[0], direction, cov, diagnostics,
                              _time.perf_counter() - start, history[-1].time_s, self.name,
                              "at-bound" if reason else "ok", reason)
        self._last_fit_time = history[-1].time_s
        self._stale = False
        return self._last

    def _jacobians(self, p: np.ndarray, steps: np.ndarray, upper: np.ndarray, direction: float,
                   predict: Any, sqrt_w: np.ndarray, used: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
        """Residual Jacobians at ``p`` = [I, U]: with respect to [I, U] (one-sided steps inside
        the bounds) and to the direction (central, +-``direction_step_deg``), one evaluate."""
        h = np.where(p + steps <= upper, 1.0, -1.0) * steps
        dphi = self.settings.direction_step_deg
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
            turbine_means = circular_mean(stacked, axis=0)
            if np.any(np.isfinite(turbine_means)):
                std = np.broadcast_to(np.asarray(self.direction_std_deg, dtype=float),
                                      turbine_means.shape)
                if self.settings.direction_errors_white:
                    std = std / np.sqrt(np.maximum(np.count_nonzero(np.isfinite(stacked), axis=0),
                                                   1))
                fused = fuse_wind_directions(turbine_means, std, self.settings.direction_gate_sigma)
                return fused.wind_direction_deg, fused.std_deg, {
                    "direction_source": "fused", "direction_rejected": fused.rejected}
        return float(wrap_360(self.prior_direction_deg)), self.settings.prior_direction_std_deg, {
            "direction_source": "prior"}


def _window_means(powers_kt: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                  np.ndarray]:
    """Each turbine's mean of its valid window samples [W] (NaN where it has none), the valid
    mask (K, T), each turbine's count of valid samples and which turbines have any.

    Raises
    ------
    InputError
        No turbine has a finite power in the window (field ``powers_W``).
    """
    valid = np.isfinite(powers_kt)
    n_valid = np.count_nonzero(valid, axis=0)
    used = n_valid > 0
    if not np.any(used):
        raise InputError("powers_W", "at least one finite, positive power in the window",
                         powers_kt)
    mean = np.where(used, np.nansum(powers_kt, axis=0) / np.maximum(n_valid, 1), np.nan)
    return mean, valid, n_valid, used


def _setpoint_shares(settings_k: np.ndarray, valid: np.ndarray, n_valid: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The distinct set-point rows of the window's samples (K, X), and the share (N_k, T) of
    each turbine's valid samples taken under each."""
    unique, inverse = np.unique(settings_k, axis=0, return_inverse=True)
    inverse = np.asarray(inverse).reshape(-1)
    counts = np.zeros((unique.shape[0], valid.shape[1]))
    np.add.at(counts, inverse, valid.astype(float))
    return unique, counts / np.maximum(n_valid, 1)[None, :]


def _window_mean_error(time_s: np.ndarray, powers_kt: np.ndarray, used: np.ndarray,
                       blocks: int = 5) -> float:
    """Standard error [W] of a window-mean power: the median over the used turbines of the
    spread of ``blocks`` consecutive block means, ``std(block means) / sqrt(blocks)``; at least
    1 kW (a farm at standstill or a one-sample window)."""
    edges = np.linspace(time_s[0], time_s[-1], blocks + 1)
    which = np.clip(np.searchsorted(edges, time_s, side="right") - 1, 0, blocks - 1)
    means = np.array([np.nanmean(powers_kt[which == b], axis=0) for b in range(blocks)
                      if np.any(which == b)])
    if means.shape[0] < 2:
        return 1.0e3
    se = np.nanstd(means, axis=0, ddof=1)[used] / np.sqrt(means.shape[0])
    se = se[np.isfinite(se)]
    return float(max(np.median(se), 1.0e3)) if se.size else 1.0e3
