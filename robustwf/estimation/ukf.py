"""The ambient-state estimator of the common interface: an unscented Kalman filter over
``Xi = [U, I, phi]``.

:class:`UKFEstimator` runs a :class:`~robustwf.estimation.robust_ukf.RobustUKF` with a
random-walk prior, turbine powers predicted by the surrogate for the yaw/pitch in force and,
when given, the fused per-turbine wind directions. Its settings are a
:class:`~robustwf.estimation.settings.UKFSettings`.

Process noise (random walk), per second of elapsed time::

    Q = diag(q_U**2, q_I**2, q_phi**2) * dt      q = random_walk_per_sqrt_s

Measurement noise::

    R = diag(power_std_W**2 / (w_i * n_i), ..., sigma_phi**2)

with ``w_i`` the per-turbine weights, ``n_i`` the number of valid samples averaged and
``sigma_phi`` the fused direction's standard deviation. The tuning, the two-stage update
(direction first, then the powers with the direction as a consider state), the persistent
direction-error term and the consistency checks are described, with their numbers, in
docs/theory/4_estimators.md ("The unscented Kalman filter").
"""

from __future__ import annotations

import time as _time
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from robustwf.conventions import wrap_360
from robustwf.errors import InputError
from robustwf.estimation.base import (
    Measurement,
    PowerModel,
    controller_settings,
    usable_powers,
)
from robustwf.estimation.result import Estimate, HistoryRecorder, at_bound_reason
from robustwf.estimation.robust_ukf import RobustUKF, UpdateInfo, condition_covariance
from robustwf.estimation.settings import UKFSettings, per_turbine
from robustwf.estimation.wind_direction import WindDirectionFuser, circular_mean

if TYPE_CHECKING:
    import xarray as xr

    from robustwf.cases import Case

__all__ = ["UKFEstimator"]


class UKFEstimator:
    """Sequential estimate of ``[U, I, phi]`` by an unscented Kalman filter.

    Measurements per step: turbine powers [W] predicted by the surrogate for the yaw/pitch in
    force and, when given, the fused per-turbine wind directions. See the module docstring for
    the tuning of Q and R.

    Parameters
    ----------
    case
        Farm, wake model, nominal inflow (the default prior mean) and ``controller`` settings
        (``estimator_weights``, ``wind_direction_sigma_turbine``).
    settings
        The estimator's settings (default :class:`~robustwf.estimation.settings.UKFSettings`
        ``()``); the fields documented there.
    **overrides
        Individual settings by name (``power_std_W=5e4``), applied on top of ``settings``;
        an unknown name raises :class:`~robustwf.errors.InputError`.

    Attributes
    ----------
    settings : UKFSettings
        The validated settings.
    power_std_W, weights : numpy.ndarray
        (T,) power standard deviation [W] and weights [-], resolved for the case.
    initial_state : numpy.ndarray
        (3,) prior mean [U [m/s], I [-], phi [deg]].
    filter : RobustUKF
        The filter (its ``x`` and ``P`` are the current estimate).
    """

    name = "ukf"
    settings_class = UKFSettings

    def __init__(self, case: Case, settings: UKFSettings | None = None, **overrides: Any):
        self.settings = s = UKFSettings.resolve(settings, overrides, f"estimator.{self.name}")
        defaults = controller_settings(case)
        n_t = case.n_turbines
        self.case = case
        self.power_model = PowerModel(case, s.yaw_frame)
        self.power_std_W = per_turbine("power_std_W", s.power_std_W, n_t)
        self.weights = (defaults["weights"] if s.weights is None
                        else per_turbine("weights", s.weights, n_t))
        u0, _, ti0 = case.inflow.arrays()
        self.initial_state = np.array((float(u0[0]), float(ti0[0]), case.wind_direction)
                                      if s.initial_state is None else s.initial_state)
        self.random_walk_per_sqrt_s = np.array(s.random_walk_per_sqrt_s)
        self.initial_std = np.array(s.initial_std)
        self.max_std = np.array(s.max_std)
        self.direction_std_deg = (defaults["direction_std_deg"] if s.direction_std_deg is None
                                  else s.direction_std_deg)
        self.fuser = WindDirectionFuser(n_t, self.direction_std_deg, s.direction_gate_sigma,
                                        s.fault_memory_samples, s.fault_gate_sigma)
        self.reset()

    def process_noise(self, dt: float) -> np.ndarray:
        """The random-walk process noise ``Q``, (3, 3).

        Parameters
        ----------
        dt
            Time step [s].
        """
        return np.diag(self.random_walk_per_sqrt_s**2) * float(dt)

    def measurement_noise(self, n_samples: ArrayLike = 1, direction_std_deg: float = np.inf
                          ) -> np.ndarray:
        """The measurement noise ``R``, (T + 1, T + 1): power variances
        ``power_std_W**2 / (w_i * n_i)`` [W^2], then the fused direction's variance [deg^2].

        Parameters
        ----------
        n_samples
            Valid samples averaged per turbine, ``n_i``, scalar or (T,) (at least 1 is used).
        direction_std_deg
            Standard deviation of the fused direction [deg]; infinite (no direction
            measurement) gives a placeholder variance of 1, never used.
        """
        n = np.broadcast_to(np.asarray(n_samples, dtype=float), self.weights.shape)
        var = self.power_std_W**2 / (self.weights * np.maximum(n, 1.0))
        direction_var = direction_std_deg**2 if np.isfinite(direction_std_deg) else 1.0
        return np.diag(np.append(var, direction_var))

    def _constrain(self, x: np.ndarray) -> np.ndarray:
        out = np.array(x, dtype=float)
        out[0] = np.clip(out[0], *self.settings.wind_speed_bounds)
        out[1] = np.clip(out[1], *self.settings.ti_bounds)
        out[2] = wrap_360(out[2])
        return out

    def _clip_states(self, states: np.ndarray) -> np.ndarray:
        out = np.array(states, dtype=float)
        out[:, 0] = np.clip(out[:, 0], *self.settings.wind_speed_bounds)
        out[:, 1] = np.clip(out[:, 1], *self.settings.ti_bounds)
        out[:, 2] = wrap_360(out[:, 2])
        return out

    def reset(self) -> None:
        """Return to the prior and forget the history."""
        n_t = self.case.n_turbines
        s = self.settings
        self.filter = RobustUKF(
            3, n_t + 1, None, dt=1.0, angle_states=(2,), angle_measurements=(n_t,),
            alpha=s.alpha, beta=s.beta, kappa=s.kappa, state_scale=self.max_std,
            covariance_floor=1e-12, covariance_ceiling=1.0, constrain=self._constrain,
            gate_sigma=s.gate_sigma, max_gated_fraction=s.max_gated_fraction,
            farm_gate_sigma=s.farm_gate_sigma, sqrt_order=(2, 0, 1))
        self.filter.x = self._constrain(self.initial_state)
        self.filter.P = condition_covariance(np.diag(self.initial_std**2), self.max_std, 1e-12, 1.0)
        self.filter.R = self.measurement_noise()
        self.fuser.reset()
        self._recorder = HistoryRecorder(self.name)
        self.time_s_: float | None = None
        self._block: list[Measurement] = []
        self.n_updates_ = 0
        self.n_power_updates_ = 0
        self._misfit = False
        self._direction_memory = 1.0
        self._state_memory = 0.0
        self._n_down_weighted = 0
        self.n_recoveries_ = 0
        self._last = self._make_estimate(0.0, {"iterations": 0})

    def _record_direction_memory(self, phi_prior: float, updated: bool) -> None:
        """The direction error's step-to-step correlation ``1 - K_phi = P_post / P_prior``
        (1 when no direction measurement was used)."""
        ratio = self.filter.P[2, 2] / phi_prior if updated and phi_prior > 0 else 1.0
        self._direction_memory = float(np.clip(ratio, 0.0, 1.0))

    def persistence_factor(self) -> float:
        """The factor ``f = (1 + r) / (1 - r)``, ``r = rho**2 * lambda``, by which the power
        error that is quadratic in the direction error is more harmful than white noise of
        the same variance (docs/theory/4_estimators.md, "Persistent direction error"); 1 when
        ``persistent_direction_error`` is off."""
        if not self.settings.persistent_direction_error:
            return 1.0
        r = min(self._direction_memory**2 * self._state_memory, 1.0 - 1e-6)
        return (1.0 + r) / (1.0 - r)

    def _persistence_noise(self, sigmas: np.ndarray, predictions: np.ndarray) -> np.ndarray:
        """``(f - 1) * 2 b b^T``: the extra power-noise covariance of the direction error's
        quadratic effect ``b (xi**2 - 1)``, ``b`` from the direction's sigma-point pair."""
        n_t = self.case.n_turbines
        extra = np.zeros((n_t + 1, n_t + 1))
        factor = self.persistence_factor()
        if factor <= 1.0:
            return extra
        n = self.filter.dim_x
        c = self.filter.sigma_spread
        b = (predictions[1, :n_t] + predictions[n + 1, :n_t] - 2.0 * predictions[0, :n_t]) / (
            2.0 * c**2)
        extra[:n_t, :n_t] = (factor - 1.0) * 2.0 * np.outer(b, b)
        return extra

    def _at_bound(self) -> bool:
        """Whether the mean wind speed or turbulence intensity sits at one of its bounds."""
        s = self.settings
        u, ti = self.filter.x[0], self.filter.x[1]
        return bool(np.isclose(u, s.wind_speed_bounds, rtol=0.0, atol=1e-6).any()
                    or np.isclose(ti, s.ti_bounds, rtol=0.0, atol=1e-9).any())

    def _check_lost(self, info: UpdateInfo, powers: np.ndarray, variances: np.ndarray,
                    yaw: np.ndarray, pitch: np.ndarray) -> bool:
        """Count consecutive down-weighted power updates; re-initialise when the state is
        lost (``recovery_steps`` of them, or one while at a bound). Returns whether it was."""
        if not info.n_used:
            return False
        if info.weight >= 1.0:
            self._n_down_weighted = 0
            return False
        self._n_down_weighted += 1
        steps = self.settings.recovery_steps
        if steps is None or (self._n_down_weighted < steps and not self._at_bound()):
            return False
        self._reinitialise(powers, variances, yaw, pitch)
        return True

    def _reinitialise(self, powers: np.ndarray, variances: np.ndarray, yaw: np.ndarray,
                      pitch: np.ndarray) -> None:
        """Restart ``U`` from a grid fit of ``powers`` [W] (weighted by ``1 / variances``
        [W^2]) and ``I`` from the prior, both with the prior's standard deviations; the
        direction and its variance are kept."""
        s = self.settings
        lo, hi = s.wind_speed_bounds
        grid = np.linspace(lo, hi, int(np.ceil((hi - lo) / 0.05)) + 1)
        ti = self.initial_state[1]
        states = np.column_stack([grid, np.full(grid.size, ti),
                                  np.full(grid.size, self.filter.x[2])])
        predicted = self.power_model.powers(self._clip_states(states), yaw, pitch)
        valid = np.isfinite(powers)
        cost = np.sum((powers[valid] - predicted[:, valid])**2 / variances[valid], axis=1)
        # a flat region (above rated) fits equally well: the candidate nearest the current mean
        near = np.flatnonzero(cost <= np.nanmin(cost) + max(1.0, float(np.count_nonzero(valid))))
        u = grid[near[np.argmin(np.abs(grid[near] - self.filter.x[0]))]]
        x = self.filter.x.copy()
        x[0], x[1] = u, ti
        P = self.filter.P.copy()
        P[:2, :] = 0.0
        P[:, :2] = 0.0
        P[0, 0], P[1, 1] = self.initial_std[0]**2, self.initial_std[1]**2
        self.filter.x = self._constrain(x)
        self.filter.P = condition_covariance(P, self.max_std, 1e-12, 1.0)
        self._n_down_weighted = 0
        self.n_recoveries_ += 1

    def _make_estimate(self, wall_s: float, diagnostics: dict[str, Any]) -> Estimate:
        x, P = self.filter.x, self.filter.P
        s = self.settings
        if self.n_power_updates_ == 0:
            status, reason = "no-estimate", ("no usable power measurement yet (finite, and "
                                             "positive on at least one turbine): the prior")
        else:
            reason = at_bound_reason(x, np.sqrt(np.diag(P)), s.wind_speed_bounds, s.ti_bounds,
                                     self._misfit)
            status = "at-bound" if reason else "ok"
        return Estimate(x[0], x[1], x[2], P, diagnostics, wall_s, self.time_s_, self.name,
                        status, reason)

    def estimate(self) -> Estimate:
        """The current estimate (the prior before the first update)."""
        return self._last

    def history(self) -> xr.Dataset:
        """Every estimate returned by :meth:`update`, over ``time``."""
        return self._recorder.to_dataset()

    def update(self, time_s: float, powers_W: ArrayLike | None, yaw_deg: ArrayLike,
               pitch_deg: ArrayLike | None = None,
               wind_directions_deg: ArrayLike | None = None) -> Estimate:
        """Feed one time step of measurements.

        Parameters
        ----------
        time_s
            Time [s], non-decreasing; the prior is propagated over the elapsed time.
        powers_W
            Turbine powers [W], (T,); NaN (or non-finite) marks a missing turbine, and the
            update uses the remaining ones. ``None``: no power measurement this step.
        yaw_deg
            Yaw in force [deg], (T,), in the estimator's ``yaw_frame``.
        pitch_deg
            Pitch in force [deg], (T,) (default zero).
        wind_directions_deg
            Per-turbine wind-direction estimates [deg], (T,), optional.

        Returns
        -------
        Estimate
            The posterior after this step (diagnostics: ``innovation`` [W ..., deg] (T + 1,),
            ``used`` and ``gated`` masks, ``nis``, ``n_used``, ``n_rejected``, ``dt``).
        """
        start = _time.perf_counter()
        m = Measurement.from_arrays(self.case.n_turbines, time_s,
                                    powers_W if powers_W is not None
                                    else np.full(self.case.n_turbines, np.nan),
                                    yaw_deg, pitch_deg, wind_directions_deg)
        last_time = self._block[-1].time_s if self._block else self.time_s_
        if last_time is not None and m.time_s < last_time:
            raise InputError("time_s", f"a time >= the previous one ({last_time} s)", m.time_s)
        diagnostics = None
        average_s, average_samples = self.settings.average_s, self.settings.average_samples
        if average_s is None and average_samples is None:
            diagnostics = self._process([m])
        else:
            if self._block and (self._settings_changed(m) or self._block_full(m)):
                diagnostics = self._process(self._block)
                self._block = []
            self._block.append(m)
            if average_samples is not None and len(self._block) >= average_samples:
                diagnostics = self._process(self._block)
                self._block = []
        if diagnostics is not None:
            self._last = self._make_estimate(_time.perf_counter() - start, diagnostics)
        self._recorder.append(self._last, m.time_s)
        return self._last

    def flush(self) -> Estimate:
        """Process a partly filled averaging block now; return the current estimate."""
        start = _time.perf_counter()
        if self._block:
            diagnostics = self._process(self._block)
            self._block = []
            self._last = self._make_estimate(_time.perf_counter() - start, diagnostics)
        return self._last

    def _settings_changed(self, m: Measurement) -> bool:
        first = self._block[0]
        return not (np.array_equal(first.yaw_deg, m.yaw_deg)
                    and np.array_equal(first.pitch_deg, m.pitch_deg))

    def _block_full(self, m: Measurement) -> bool:
        average_s = self.settings.average_s
        return average_s is not None and m.time_s - self._block[0].time_s >= average_s

    def _process(self, block: list[Measurement]) -> dict[str, Any]:
        """One predict/update with the mean of ``block`` (one or more samples, same set-points);
        returns the diagnostics."""
        n_t = self.case.n_turbines
        last = block[-1]
        powers = np.array([b.powers_W for b in block])
        n_valid = np.count_nonzero(np.isfinite(powers), axis=0)
        sums = np.nansum(powers, axis=0)
        mean_powers = np.where(n_valid > 0, sums / np.maximum(n_valid, 1), np.nan)
        powers_usable = usable_powers(mean_powers)
        if not powers_usable:
            mean_powers = np.full(n_t, np.nan)
        fused = None
        directions = [b.wind_directions_deg for b in block if b.wind_directions_deg is not None]
        if directions:
            stacked = np.array(directions)
            if len(directions) == 1:
                fused = self.fuser.fuse(stacked[0])
            else:
                n_dir = np.count_nonzero(np.isfinite(stacked), axis=0)
                white = self.settings.direction_errors_white
                scale = np.sqrt(np.maximum(n_dir, 1)) if white else 1.0
                fused = self.fuser.fuse(circular_mean(stacked, axis=0), std_scale=1.0 / scale)

        diagnostics: dict[str, Any] = {"iterations": 0, "dt": 0.0, "n_samples": len(block),
                                       "powers_usable": powers_usable}
        if self.time_s_ is not None:
            dt = last.time_s - self.time_s_
            diagnostics["dt"] = dt
            if dt > 0:
                self.filter.Q = self.process_noise(dt)
                self.filter.predict(dt=dt)
        self.time_s_ = last.time_s

        z = np.append(mean_powers, np.nan if fused is None else fused.wind_direction_deg)
        R = self.measurement_noise(n_valid, np.inf if fused is None else fused.std_deg)
        yaw, pitch = last.yaw_deg, last.pitch_deg
        model = self.power_model

        def hx_batch(states: np.ndarray) -> np.ndarray:
            clipped = self._clip_states(states)
            return np.column_stack([model.powers(clipped, yaw, pitch), states[:, 2]])

        gateable = np.append(np.ones(n_t, dtype=bool), False)
        before = model.n_evaluations
        phi_prior = self.filter.P[2, 2]
        if self.settings.direction_from_powers:
            power_prior = np.diag(self.filter.P)[:2].copy()
            info = self.filter.update(z, R, hx_batch=hx_batch, gateable=gateable,
                                      extra_noise=self._persistence_noise)
            self._record_direction_memory(phi_prior, info.n_used > 0)
            infos = [info]
        else:
            first = self.filter.update_linear(z[n_t:], np.array([[0.0, 0.0, 1.0]]),
                                              R[n_t:, n_t:], angle_measurements=(0,))
            self._record_direction_memory(phi_prior, first.n_used > 0)
            z_pow = np.append(z[:n_t], np.nan)
            power_prior = np.diag(self.filter.P)[:2].copy()
            second = self.filter.update(z_pow, R, hx_batch=hx_batch, gateable=gateable,
                                        consider=np.array([False, False, True]),
                                        extra_noise=self._persistence_noise)
            infos = [first, second]
            info = UpdateInfo(
                np.append(second.innovation[:n_t], first.innovation),
                np.append(second.innovation_std[:n_t], first.innovation_std),
                np.append(second.used[:n_t], first.used), second.gated,
                second.gate_released,
                float(np.nansum([i.nis for i in infos])) if any(i.n_used for i in infos)
                else float("nan"))
        if infos[-1].n_used:
            ratio = np.diag(self.filter.P)[:2] / np.maximum(power_prior, 1e-300)
            self._state_memory = float(np.clip(np.max(ratio), 0.0, 1.0))
        weight = infos[-1].weight
        recovered = self._check_lost(infos[-1], z[:n_t], np.diag(R)[:n_t], yaw, pitch)
        if info.n_used:
            self.n_updates_ += 1
        if np.any(info.used[:n_t]):
            self.n_power_updates_ += 1
            gate = self.settings.farm_gate_sigma or 4.0
            self._misfit = not recovered and bool(infos[-1].nis > gate**2 * infos[-1].n_used)
        diagnostics.update(
            iterations=sum(int(i.n_used > 0) for i in infos), innovation=info.innovation,
            innovation_std=info.innovation_std, used=info.used, gated=info.gated,
            gate_released=info.gate_released, nis=info.nis, n_used=info.n_used,
            n_rejected=int(np.count_nonzero(info.gated)),
            n_evaluations=model.n_evaluations - before, farm_weight=weight,
            recovered=recovered)
        if fused is not None:
            diagnostics.update(fused_direction_deg=fused.wind_direction_deg,
                               fused_std_deg=fused.std_deg, direction_rejected=fused.rejected,
                               direction_faulty=self.fuser.faulty_.copy())
            diagnostics["n_rejected"] += int(np.count_nonzero(fused.rejected))
        return diagnostics
