"""Wind-direction fusion: per-turbine estimates to one farm-level direction, and its tracking
over time.

Each turbine reports its own estimate ``phi_i`` [deg] with standard deviation ``sigma_i``
(6 deg at 8 m/s for the blade-load estimator of Bertele et al. 2017, Wind Energ. Sci. 2,
615-640, doi:10.5194/wes-2-615-2017).
For independent sensors the inverse-variance weighted mean has

``sigma = (sum_i sigma_i**-2)**-0.5``, i.e. ``sigma_i / sqrt(N_t)`` for N_t equal sensors

(2 deg for the 9 turbines of the 2019 tutorial case). Means are circular (``atan2`` of the
weighted sines and cosines), so estimates either side of north fuse correctly; the variance
above is the small-angle approximation, accurate for ``sigma_i`` up to a few tens of degrees.

Faulty sensors (a stuck vane, an offset of tens of degrees) are rejected in two ways:

* per sample: the weighted circular median of the sensors is a robust centre (it tolerates
  fewer than half faulty sensors); sensors further than ``gate_sigma * sigma_i`` from it, and
  then from the inlier mean, are dropped before the weighted mean is taken;
* over time (:class:`WindDirectionFuser`): an exponentially weighted mean of each sensor's
  deviation from the fused direction reveals a persistent offset smaller than the per-sample
  gate; a sensor whose mean deviation exceeds ``fault_gate_sigma`` times its expected scatter
  is excluded until the deviation falls below half that threshold.

:class:`WindDirectionEstimator` tracks a slowly drifting direction with a scalar Kalman filter
on the circle: a random-walk prior ``phi_k = phi_{k-1} + w``, ``var(w) = q**2 * dt``, updated by
the fused direction with variance ``sigma**2``.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from robustwf.conventions import angle_difference, wrap_360
from robustwf.errors import InputError
from robustwf.estimation.base import Measurement, controller_settings
from robustwf.estimation.result import Estimate, HistoryRecorder
from robustwf.estimation.settings import WindDirectionSettings

if TYPE_CHECKING:
    import xarray as xr

    from robustwf.cases import Case

__all__ = [
    "FusionResult",
    "WindDirectionEstimator",
    "WindDirectionFuser",
    "circular_mean",
    "circular_median",
    "fuse_wind_directions",
]


def circular_mean(angles_deg: ArrayLike, weights: ArrayLike | None = None, axis: int = -1
                  ) -> np.ndarray:
    """Weighted circular mean [deg, in [0, 360)] along ``axis``; NaN angles are ignored.

    Parameters
    ----------
    angles_deg
        Angles [deg].
    weights
        Non-negative weights broadcastable to ``angles_deg`` (default equal). Negative weights
        are accepted (the unscented transform's centre weight may be negative).
    axis
        The axis to average over.

    Returns
    -------
    numpy.ndarray
        ``atan2(sum w sin, sum w cos)`` in degrees; NaN where every angle is NaN.
    """
    angles = np.asarray(angles_deg, dtype=float)
    w = np.ones_like(angles) if weights is None else np.broadcast_to(
        np.asarray(weights, dtype=float), angles.shape)
    valid = np.isfinite(angles)
    rad = np.deg2rad(np.where(valid, angles, 0.0))
    w = np.where(valid, w, 0.0)
    s = np.sum(w * np.sin(rad), axis=axis)
    c = np.sum(w * np.cos(rad), axis=axis)
    mean = wrap_360(np.rad2deg(np.arctan2(s, c)))
    return np.where(np.any(valid, axis=axis), mean, np.nan)


def _circular_median_rows(angles_dt: np.ndarray, weights_dt: np.ndarray) -> np.ndarray:
    """Row-wise weighted circular median [deg] of (D, T) angles (NaN ignored), (D,)."""
    valid = np.isfinite(angles_dt)
    a = np.where(valid, angles_dt, 0.0)
    w = np.where(valid, weights_dt, 0.0)
    distance = np.abs(angle_difference(a[:, :, None], a[:, None, :]))  # (D, j, i)
    cost = np.einsum("dji,di->dj", distance, w)
    cost = np.where(valid, cost, np.inf)
    best = np.take_along_axis(a, np.argmin(cost, axis=1)[:, None], axis=1)[:, 0]
    return np.where(np.any(valid, axis=1), wrap_360(best), np.nan)


def circular_median(angles_deg: ArrayLike, weights: ArrayLike | None = None) -> float:
    """Weighted circular median [deg].

    The sample angle that minimises the weighted sum of absolute angular distances to the
    others (NaN angles ignored; NaN if none is finite).

    Parameters
    ----------
    angles_deg
        Angles [deg], flattened.
    weights
        Non-negative weights, one per angle (default equal).
    """
    angles = np.asarray(angles_deg, dtype=float).reshape(1, -1)
    w = np.ones_like(angles) if weights is None else np.broadcast_to(
        np.asarray(weights, dtype=float).reshape(1, -1), angles.shape)
    return float(_circular_median_rows(angles, w)[0])


@dataclass(frozen=True)
class FusionResult:
    """A fused wind direction (or, for stacked input (..., T), one per leading index).

    Parameters
    ----------
    wind_direction_deg
        Fused direction [deg, meteorological], in [0, 360); float or (...,).
    std_deg
        Its standard deviation [deg], ``(sum over inliers of sigma_i**-2)**-0.5``.
    inliers
        Sensors used, (..., T) bool.
    rejected
        Finite sensors rejected (per-sample gate or excluded as faulty), (..., T) bool.
    residuals_deg
        ``phi_i - fused`` [deg] in [-180, 180), (..., T), NaN for missing sensors.
    iterations
        Rejection passes made; int or (...,).
    """

    wind_direction_deg: float | np.ndarray
    std_deg: float | np.ndarray
    inliers: np.ndarray
    rejected: np.ndarray
    residuals_deg: np.ndarray
    iterations: int | np.ndarray

    @property
    def n_used(self) -> int | np.ndarray:
        """Number of sensors used."""
        n = np.count_nonzero(self.inliers, axis=-1)
        return int(n) if np.ndim(n) == 0 else n


def fuse_wind_directions(directions_deg: ArrayLike, std_deg: ArrayLike = 6.0,
                         gate_sigma: float | None = 3.5, exclude: ArrayLike | None = None,
                         max_iterations: int = 5) -> FusionResult:
    """Fuse per-turbine wind-direction estimates into one, rejecting outliers.

    Vectorised: stacked input (..., T) fuses each row independently in one call.

    Parameters
    ----------
    directions_deg
        Per-turbine estimates [deg, meteorological], (T,) or (..., T); NaN marks a missing one.
    std_deg
        Standard deviation of each estimate [deg], scalar, (T,) or (..., T).
    gate_sigma
        Reject a sensor further than ``gate_sigma * std_deg`` from the robust centre (the
        weighted circular median, then the inlier mean, re-gated until the inlier set is
        stable); ``None`` keeps every sensor. The default 3.5 costs about 1 % in standard
        deviation for 9 healthy sensors and rejects offsets beyond about 21 deg at 6 deg.
    exclude
        Bool mask broadcastable to (..., T) of sensors to leave out (known faulty).
    max_iterations
        Passes of "mean of inliers, re-gate" after the median pass.

    Returns
    -------
    FusionResult
        Scalars for (T,) input, arrays over the leading dimensions otherwise.

    Raises
    ------
    InputError
        If a row has no finite, non-excluded estimate.
    """
    phi = np.asarray(directions_deg, dtype=float)
    if phi.ndim == 0 or phi.shape[-1] == 0:
        raise InputError("directions_deg", "per-turbine directions [deg], shape (T,) or (..., T)",
                         np.shape(directions_deg))
    lead, n = phi.shape[:-1], phi.shape[-1]
    phi2 = phi.reshape(-1, n)
    try:
        std = np.broadcast_to(np.asarray(std_deg, dtype=float), phi.shape).reshape(-1, n)
    except ValueError as err:
        raise InputError("std_deg", f"a scalar or an array broadcastable to {phi.shape}",
                         np.shape(std_deg)) from err
    if not np.all(np.isfinite(std)) or np.any(std <= 0):
        raise InputError("std_deg", "positive standard deviations [deg]", std_deg)
    if gate_sigma is not None and not (np.isfinite(gate_sigma) and gate_sigma > 0):
        raise InputError("gate_sigma", "a positive number of standard deviations or None",
                         gate_sigma)
    finite = np.isfinite(phi2)
    available = finite.copy()
    if exclude is not None:
        try:
            excl = np.broadcast_to(np.asarray(exclude, dtype=bool), phi.shape).reshape(-1, n)
        except ValueError as err:
            raise InputError("exclude", f"a bool mask broadcastable to {phi.shape}",
                             np.shape(exclude)) from err
        available &= ~excl
    if not np.all(np.any(available, axis=1)):
        raise InputError("directions_deg", "at least one finite, non-excluded estimate [deg] "
                         "per row", directions_deg)
    w = 1.0 / std**2
    rad = np.deg2rad(np.where(finite, phi2, 0.0))
    ws, wc = w * np.sin(rad), w * np.cos(rad)

    def inlier_mean(mask: np.ndarray) -> np.ndarray:
        return wrap_360(np.rad2deg(np.arctan2(np.sum(ws * mask, axis=1),
                                                    np.sum(wc * mask, axis=1))))

    inliers = available.copy()
    iterations = np.zeros(phi2.shape[0], dtype=int)
    if gate_sigma is not None:
        centre = _circular_median_rows(np.where(available, phi2, np.nan), w)
        limit = gate_sigma * std
        active = np.ones(phi2.shape[0], dtype=bool)
        for it in range(1, max_iterations + 2):
            new = available & (np.abs(angle_difference(phi2, centre[:, None])) <= limit)
            step = active & np.any(new, axis=1)
            changed = np.any(new != inliers, axis=1)
            inliers = np.where(step[:, None], new, inliers)
            iterations[step] = it
            centre = np.where(step, inlier_mean(inliers), centre)
            active = step & (changed | (it == 1))
            if not np.any(active):
                break
    mean = inlier_mean(inliers)
    residuals = np.where(finite, angle_difference(phi2, mean[:, None]), np.nan)
    fused_std = np.sum(np.where(inliers, w, 0.0), axis=1) ** -0.5
    rejected = finite & ~inliers
    if not lead:
        return FusionResult(float(mean[0]), float(fused_std[0]), inliers[0], rejected[0],
                            residuals[0], int(iterations[0]))
    return FusionResult(mean.reshape(lead), fused_std.reshape(lead), inliers.reshape(phi.shape),
                        rejected.reshape(phi.shape), residuals.reshape(phi.shape),
                        iterations.reshape(lead))


def _sensor_std(std_deg: ArrayLike, n: int) -> np.ndarray:
    std = np.array(std_deg, dtype=float)
    if std.ndim == 0:
        std = np.full(n, float(std))
    if std.shape != (n,) or not np.all(np.isfinite(std)) or np.any(std <= 0):
        raise InputError("std_deg", f"a positive standard deviation [deg] or ({n},) of them",
                         std_deg)
    return std


class WindDirectionFuser:
    """Per-sample fusion with a memory of each sensor's persistent deviation.

    Parameters
    ----------
    n_turbines
        Number of sensors T.
    std_deg
        Standard deviation of each sensor [deg], scalar or (T,).
    gate_sigma
        Per-sample rejection gate in sensor standard deviations (see
        :func:`fuse_wind_directions`); ``None`` disables it.
    fault_memory_samples
        Memory of the exponentially weighted mean deviation [samples]; ``None`` disables the
        persistent-fault monitor.
    fault_gate_sigma
        Flag a sensor whose mean deviation exceeds this many standard deviations of that mean
        (for white errors ``std_deg * sqrt(sum of the squared averaging weights)``, which
        tends to ``std_deg * sqrt((1 - l) / (1 + l))``, ``l = 1 - 1/memory``; during the first
        ``memory`` samples the mean is a plain running mean).
    """

    def __init__(self, n_turbines: int, std_deg: ArrayLike = 6.0, gate_sigma: float | None = 3.5,
                 fault_memory_samples: float | None = 30.0, fault_gate_sigma: float = 4.0):
        self.n_turbines = int(n_turbines)
        self.std_deg = _sensor_std(std_deg, self.n_turbines)
        self.gate_sigma = gate_sigma
        if fault_memory_samples is not None and not (np.isfinite(fault_memory_samples)
                                                     and fault_memory_samples >= 1):
            raise InputError("fault_memory_samples", "a memory of at least 1 sample, or None",
                             fault_memory_samples)
        if not (np.isfinite(fault_gate_sigma) and fault_gate_sigma > 0):
            raise InputError("fault_gate_sigma", "a positive number", fault_gate_sigma)
        self.fault_memory_samples = fault_memory_samples
        self.fault_gate_sigma = float(fault_gate_sigma)
        self.reset()

    def reset(self) -> None:
        """Forget the sensors' deviation history."""
        self.bias_deg_ = np.zeros(self.n_turbines)
        self.faulty_ = np.zeros(self.n_turbines, dtype=bool)
        self._seen = np.zeros(self.n_turbines)
        self._weight2 = np.ones(self.n_turbines)

    @property
    def fault_threshold_deg(self) -> np.ndarray:
        """Mean deviation [deg] beyond which a sensor is flagged now, (T,)."""
        if self.fault_memory_samples is None:
            return np.full(self.n_turbines, np.inf)
        return self.fault_gate_sigma * self.std_deg * np.sqrt(self._weight2)

    def fuse(self, directions_deg: ArrayLike, std_scale: ArrayLike = 1.0) -> FusionResult | None:
        """Fuse one sample of per-turbine directions [deg], (T,); ``None`` if all are missing.

        Sensors flagged as faulty are left out; the deviation memory is updated with every
        finite sensor's deviation from the fused direction.

        Parameters
        ----------
        directions_deg
            Per-turbine directions [deg, meteorological], (T,); NaN where missing.
        std_scale
            Factor on the sensors' standard deviations for this sample, scalar or (T,) (for a
            window mean of independent samples: ``1 / sqrt(n_i)``); the fault monitor keeps
            counting in samples.
        """
        phi = np.asarray(directions_deg, dtype=float)
        if phi.shape != (self.n_turbines,):
            raise InputError("wind_directions_deg", f"shape ({self.n_turbines},)", phi.shape)
        finite = np.isfinite(phi)
        if not np.any(finite):
            return None
        exclude = self.faulty_ if np.any(finite & ~self.faulty_) else None
        std = self.std_deg * np.broadcast_to(np.asarray(std_scale, dtype=float), phi.shape)
        result = fuse_wind_directions(phi, std, self.gate_sigma, exclude=exclude)
        if self.fault_memory_samples is not None:
            self._seen[finite] += 1
            memory = np.clip(self._seen, 1.0, self.fault_memory_samples)
            lam = 1.0 - 1.0 / memory
            deviation = np.where(finite, result.residuals_deg, 0.0)
            self.bias_deg_ = np.where(finite, lam * self.bias_deg_ + (1.0 - lam) * deviation,
                                      self.bias_deg_)
            self._weight2 = np.where(finite, lam**2 * self._weight2 + (1.0 - lam) ** 2,
                                     self._weight2)
            threshold = self.fault_threshold_deg
            warmed = self._seen >= min(self.fault_memory_samples, 3.0)
            magnitude = np.abs(self.bias_deg_)
            self.faulty_ = np.where(self.faulty_, magnitude > 0.5 * threshold,
                                    warmed & (magnitude > threshold))
        return result


class WindDirectionEstimator:
    """Sequential wind-direction estimate: fused turbine estimates, random-walk Kalman filter.

    Only the direction is estimated; the estimate's wind speed and turbulence intensity are the
    case's nominal values with the prior standard deviations of the settings (diagnostics list
    ``estimated = ["wind_direction"]``).

    Parameters
    ----------
    case
        The case: number of turbines, nominal inflow, and ``controller`` settings
        (``wind_direction_sigma_turbine`` gives the default ``std_deg``).
    settings
        The estimator's settings (default
        :class:`~robustwf.estimation.settings.WindDirectionSettings` ``()``); the fields
        documented there.
    **overrides
        Individual settings by name (``random_walk_deg_per_sqrt_s=0.2``), applied on top of
        ``settings``; an unknown name raises :class:`~robustwf.errors.InputError`.
    """

    name = "wind-direction"
    settings_class = WindDirectionSettings

    def __init__(self, case: Case, settings: WindDirectionSettings | None = None,
                 **overrides: Any):
        self.settings = s = WindDirectionSettings.resolve(settings, overrides,
                                                          f"estimator.{self.name}")
        self.case = case
        self.std_deg = controller_settings(case)["direction_std_deg"] if s.std_deg is None \
            else s.std_deg
        self.random_walk_deg_per_sqrt_s = s.random_walk_deg_per_sqrt_s
        self.innovation_gate_sigma = s.innovation_gate_sigma
        self.max_consecutive_rejections = s.max_consecutive_rejections
        self.initial_direction_deg = s.initial_direction_deg
        self.initial_std_deg = s.initial_std_deg
        self.wind_speed_std_m_s = s.wind_speed_std_m_s
        self.turbulence_intensity_std = s.turbulence_intensity_std
        self.fuser = WindDirectionFuser(case.n_turbines, self.std_deg, s.gate_sigma,
                                        s.fault_memory_samples, s.fault_gate_sigma)
        self.reset()

    def reset(self) -> None:
        """Return to the prior and forget the history."""
        self.fuser.reset()
        self._recorder = HistoryRecorder(self.name)
        self.time_s_: float | None = None
        self._rejections = 0
        if self.initial_direction_deg is None:
            self.direction_deg_: float | None = None
            self.variance_deg2_ = float("nan")
        else:
            self.direction_deg_ = float(wrap_360(self.initial_direction_deg))
            std = self.initial_std_deg if self.initial_std_deg is not None else 10.0
            self.variance_deg2_ = float(std) ** 2
        self._last = self._make_estimate(0.0, {"iterations": 0})

    def _make_estimate(self, wall_s: float, diagnostics: dict) -> Estimate:
        if self.direction_deg_ is None:
            direction = float(self.case.wind_direction)
            variance = (self.initial_std_deg or 10.0) ** 2
        else:
            direction, variance = self.direction_deg_, self.variance_deg2_
        cov = np.diag([self.wind_speed_std_m_s**2, self.turbulence_intensity_std**2, variance])
        u, _, ti = self.case.inflow.arrays()
        diagnostics = {"estimated": ["wind_direction"], **diagnostics}
        none = self.direction_deg_ is None and self.initial_direction_deg is None
        return Estimate(float(u[0]), float(ti[0]), direction, cov, diagnostics, wall_s,
                        self.time_s_, self.name, "no-estimate" if none else "ok",
                        "no usable wind-direction reading yet: the case's nominal direction"
                        if none else "")

    def estimate(self) -> Estimate:
        """The current estimate."""
        return self._last

    def history(self) -> xr.Dataset:
        """Every estimate returned by :meth:`update`, over ``time``."""
        return self._recorder.to_dataset()

    def update(self, time_s: float, powers_W: ArrayLike | None = None,
               yaw_deg: ArrayLike | None = None, pitch_deg: ArrayLike | None = None,
               wind_directions_deg: ArrayLike | None = None) -> Estimate:
        """Feed one time step; only ``wind_directions_deg`` [deg] (T,) is used.

        Parameters
        ----------
        time_s
            Time [s], non-decreasing.
        powers_W, yaw_deg, pitch_deg
            Accepted for the common interface and validated; not used.
        wind_directions_deg
            Per-turbine direction estimates [deg], (T,); NaN where missing. ``None`` predicts
            only.

        Returns
        -------
        Estimate
        """
        start = _time.perf_counter()
        m = Measurement.from_arrays(self.case.n_turbines, time_s, powers_W, yaw_deg, pitch_deg,
                                    wind_directions_deg, require_powers=False)
        if self.time_s_ is not None and m.time_s < self.time_s_:
            raise InputError("time_s", f"a time >= the previous one ({self.time_s_} s)", m.time_s)
        if self.direction_deg_ is not None and self.time_s_ is not None:
            dt = m.time_s - self.time_s_
            self.variance_deg2_ += self.random_walk_deg_per_sqrt_s**2 * dt
        self.time_s_ = m.time_s
        diagnostics: dict = {"iterations": 0, "n_used": 0, "n_rejected": 0, "nis": np.nan,
                             "innovation": np.nan, "gated": False, "restarted": False}
        fused = None if m.wind_directions_deg is None else self.fuser.fuse(m.wind_directions_deg)
        if fused is not None:
            r = fused.std_deg**2
            diagnostics.update(iterations=fused.iterations, n_used=fused.n_used,
                               n_rejected=int(np.count_nonzero(fused.rejected)),
                               rejected=fused.rejected, faulty=self.fuser.faulty_.copy(),
                               fused_direction_deg=fused.wind_direction_deg,
                               fused_std_deg=fused.std_deg)
            if self.direction_deg_ is None:
                self.direction_deg_ = fused.wind_direction_deg
                self.variance_deg2_ = r if self.initial_std_deg is None else \
                    1.0 / (1.0 / self.initial_std_deg**2 + 1.0 / r)
                diagnostics["restarted"] = True
            else:
                innovation = float(angle_difference(fused.wind_direction_deg, self.direction_deg_))
                s = self.variance_deg2_ + r
                nis = innovation**2 / s
                diagnostics.update(innovation=innovation, nis=nis)
                gate = self.innovation_gate_sigma
                if gate is not None and nis > gate**2:
                    self._rejections += 1
                    diagnostics["gated"] = True
                    if self._rejections >= self.max_consecutive_rejections:
                        self.direction_deg_ = fused.wind_direction_deg
                        self.variance_deg2_ = r
                        self._rejections = 0
                        diagnostics["restarted"] = True
                else:
                    self._rejections = 0
                    gain = self.variance_deg2_ / s
                    self.direction_deg_ = float(
                        wrap_360(self.direction_deg_ + gain * innovation)
                    )
                    self.variance_deg2_ = (1.0 - gain) * self.variance_deg2_
        self._last = self._make_estimate(_time.perf_counter() - start, diagnostics)
        self._recorder.append(self._last, m.time_s)
        return self._last
