"""Each turbine's own inflow over an estimation window, from the farm's measurements and
Taylor's frozen-turbulence hypothesis (issue 15).

The 2019 tutorial's batch fit gives every turbine the same inflow: one farm-wide speed and the
fused direction of the window. But the ambient wind reaches a turbine ``dx / U`` after it passed
the farm's upstream edge (158 s from the first to the third row of the acc2019 case at 8 m/s),
so over a 300-s window the rows see partly different wind. The functions here estimate, for
each turbine, the window-mean inflow it saw:

- :func:`advection_lags_s`: the delay of each turbine's inflow behind the upstream edge,
  ``(x_j - min x) / U`` in the wind frame [s];
- :func:`advected_speed_ratios`: the speed each turbine saw relative to the front row's, from
  the front row's rotor-equivalent speed ``(P / cos(gamma)**pP)**(1/3)`` read back by each
  turbine's lag (free-stream turbines are their own anemometers);
- :func:`advected_directions`: each turbine's window-mean direction from all turbines'
  readings, aligned by their lags into one upstream-edge series (a reading taken at turbine i
  at time t is the upstream wind of time ``t - lag_i``), read back by each turbine's lag;
- :func:`wake_delays_s` and :func:`delayed_setpoints`: a set-point change of turbine i reaches
  turbine j with its wake, ``(x_j - x_i) / (c U)`` later (c the wake's convection factor; the
  paper's LES shows about 110 s per 5-D row at 8 m/s, c = 0.7): the set-points each turbine's
  power answers to at each sample;
- :func:`own_directions`: each turbine's window-mean direction from its own readings alone
  (keeps each turbine's fixed offset, at the price of its own reading error);
- :func:`window_mean_std`: the standard deviation of a window mean of a stationary
  Ornstein-Uhlenbeck error (the readings' error model), for the direction prior of a fit.

All are pure functions of arrays. Angles in degrees (meteorological), times in seconds.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from robustwf.conventions import wrap_180, wrap_360
from robustwf.errors import InputError
from robustwf.solver import rotate_to_wind_frame

__all__ = ["advected_directions", "advected_speed_ratios", "advection_lags_s",
           "delayed_setpoints", "front_row", "own_directions", "wake_delays_s",
           "window_mean_std"]


def _wind_frame_x(x_m: ArrayLike, y_m: ArrayLike, direction_deg: float) -> np.ndarray:
    """Downstream coordinate [m] of each turbine for wind from ``direction_deg``."""
    xw, _ = rotate_to_wind_frame(np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float),
                                 np.array([float(direction_deg)]))
    return xw[0]


def advection_lags_s(x_m: ArrayLike, y_m: ArrayLike, direction_deg: float,
                     wind_speed_m_s: float) -> np.ndarray:
    """Delay [s] of each turbine's inflow behind the farm's upstream edge, (T,).

    Parameters
    ----------
    x_m, y_m
        Turbine positions [m] (east, north), (T,).
    direction_deg
        Wind direction [deg, meteorological].
    wind_speed_m_s
        Advection speed [m/s] (Taylor: the ambient wind speed).

    Raises
    ------
    InputError
        A speed that is not positive and finite (field ``wind_speed_m_s``).
    """
    if not (np.isfinite(wind_speed_m_s) and wind_speed_m_s > 0):
        raise InputError("wind_speed_m_s", "a positive speed [m/s]", wind_speed_m_s)
    xw = _wind_frame_x(x_m, y_m, direction_deg)
    return (xw - xw.min()) / float(wind_speed_m_s)


def front_row(x_m: ArrayLike, y_m: ArrayLike, direction_deg: float,
              rotor_diameter_m: float) -> np.ndarray:
    """The turbines within one rotor diameter of the most upstream one (wind frame), (T,) bool.

    Parameters
    ----------
    x_m, y_m
        Turbine positions [m], (T,).
    direction_deg
        Wind direction [deg].
    rotor_diameter_m
        Rotor diameter [m].
    """
    xw = _wind_frame_x(x_m, y_m, direction_deg)
    return xw <= xw.min() + float(rotor_diameter_m)


def wake_delays_s(x_m: ArrayLike, y_m: ArrayLike, direction_deg: float, wind_speed_m_s: float,
                  convection_factor: float) -> np.ndarray:
    """Delay [s] of turbine i's wake at turbine j, ``delays[j, i]``, (T, T): the downstream
    distance over the wake's convection speed ``convection_factor * wind_speed_m_s``; 0 where
    i is not upstream of j.

    Parameters
    ----------
    x_m, y_m
        Turbine positions [m], (T,).
    direction_deg
        Wind direction [deg].
    wind_speed_m_s
        Ambient wind speed [m/s], positive.
    convection_factor
        Wake convection speed over the wind speed [-], positive.

    Raises
    ------
    InputError
        A speed or factor that is not positive (fields ``wind_speed_m_s``,
        ``convection_factor``).
    """
    if not (np.isfinite(convection_factor) and convection_factor > 0):
        raise InputError("convection_factor", "a positive factor [-]", convection_factor)
    lags = advection_lags_s(x_m, y_m, direction_deg, wind_speed_m_s)
    return np.maximum(lags[:, None] - lags[None, :], 0.0) / float(convection_factor)


def delayed_setpoints(time_s: ArrayLike, setpoints_kt: ArrayLike, delays_tt: ArrayLike,
                      window: ArrayLike) -> np.ndarray:
    """The set-points each turbine's power answers to at each window sample, (K_w, T, T):
    ``out[k, j, i]`` is turbine i's set-point in force at ``t_k - delays[j, i]`` (the latest
    sample at or before it; the oldest sample for earlier times).

    Parameters
    ----------
    time_s
        Sample times [s], (K,), increasing.
    setpoints_kt
        A set-point of each turbine at each sample (yaw, heading or pitch [deg]), (K, T).
    delays_tt
        :func:`wake_delays_s`, (T, T).
    window
        The window's samples, (K,) bool.
    """
    t = np.asarray(time_s, dtype=float)
    values = np.asarray(setpoints_kt, dtype=float)
    delays = np.asarray(delays_tt, dtype=float)
    when = t[np.asarray(window, dtype=bool)][:, None, None] - delays[None, :, :]
    index = np.clip(np.searchsorted(t, when + 1e-9, side="right") - 1, 0, t.size - 1)
    return values[index, np.arange(values.shape[1])[None, None, :]]


def _lagged_window_means(time_s: np.ndarray, series_k: np.ndarray, window: np.ndarray,
                         lags_s: np.ndarray) -> np.ndarray:
    """Mean of ``series_k`` (K,) at ``time_s[window] - lag`` for each lag, (T,): linear
    interpolation between samples, clamped to the oldest (the buffer holds window + lags)."""
    t = time_s[window]
    finite = np.isfinite(series_k)
    if not np.any(finite):
        return np.full(lags_s.shape, np.nan)
    return np.array([np.interp(t - lag, time_s[finite], series_k[finite]).mean()
                     for lag in lags_s])


def advected_speed_ratios(time_s: ArrayLike, powers_W: ArrayLike, yaw_deg: ArrayLike,
                          lags_s: ArrayLike, front: ArrayLike, window_s: float,
                          cosine_loss_exponent: float) -> np.ndarray:
    """Window-mean ambient speed of each turbine relative to the front row's, (T,).

    The front row's rotor-equivalent speed ``u(t) = mean_front (P / cos(gamma)**pP)**(1/3)``
    (in arbitrary units: only ratios are used) is averaged over the window shifted back by
    each turbine's lag, and divided by its mean over the window itself (lag 0).

    Parameters
    ----------
    time_s
        Sample times [s], (K,), increasing; the buffer must reach ``window_s + max(lags_s)``
        back for exact results (older samples are clamped to the oldest).
    powers_W
        Measured powers [W], (K, T); NaN marks a missing value.
    yaw_deg
        Yaw misalignments in force [deg], (K, T).
    lags_s
        Each turbine's inflow delay [s], (T,) (:func:`advection_lags_s`).
    front
        The front row, (T,) bool (:func:`front_row`).
    window_s
        The window [s]: samples with ``t > t_last - window_s``.
    cosine_loss_exponent
        The turbine's yaw power-loss exponent pP [-].
    """
    t = np.asarray(time_s, dtype=float)
    p = np.asarray(powers_W, dtype=float)
    gamma = np.deg2rad(np.asarray(yaw_deg, dtype=float))
    front = np.asarray(front, dtype=bool)
    with np.errstate(invalid="ignore", divide="ignore"):
        u_kt = np.cbrt(np.where(p > 0, p, np.nan) / np.cos(gamma) ** cosine_loss_exponent)
    counts = np.count_nonzero(np.isfinite(u_kt[:, front]), axis=1)
    u_k = np.where(counts > 0, np.nansum(u_kt[:, front], axis=1) / np.maximum(counts, 1),
                   np.nan)
    window = t > t[-1] - window_s * (1.0 - 1e-12)
    lags = np.asarray(lags_s, dtype=float)
    means = _lagged_window_means(t, u_k, window, np.append(lags, 0.0))
    return means[:-1] / means[-1]


def advected_directions(time_s: ArrayLike, readings_deg: ArrayLike, lags_s: ArrayLike,
                        window_s: float) -> np.ndarray:
    """Window-mean direction [deg] each turbine saw, from every turbine's readings, (T,).

    Turbine i's reading at time t is the upstream-edge wind of time ``t - lag_i``; the readings
    of all turbines are aligned so into one upstream-edge series (the mean of those available
    at each time: all of them for old times, the front row's alone for the last ``max(lag)``
    seconds), which is read back over the window by each turbine's lag. Directions are
    averaged as offsets from their circular mean (wrap-safe for spreads below 180 deg).

    Parameters
    ----------
    time_s
        Sample times [s], (K,), increasing.
    readings_deg
        Per-turbine direction readings [deg], (K, T); NaN marks a missing one.
    lags_s
        Each turbine's inflow delay [s], (T,).
    window_s
        The window [s].
    """
    t = np.asarray(time_s, dtype=float)
    r = np.asarray(readings_deg, dtype=float)
    lags = np.asarray(lags_s, dtype=float)
    finite = np.isfinite(r)
    if not np.any(finite):
        return np.full(lags.shape, np.nan)
    rad = np.deg2rad(r[finite])
    centre = float(np.rad2deg(np.arctan2(np.sin(rad).mean(), np.cos(rad).mean())))
    offsets = np.where(finite, wrap_180(r - centre), np.nan)
    # the upstream-edge series on the sample times: reading of turbine i at tau + lag_i
    aligned = np.full(r.shape, np.nan)
    for i, lag in enumerate(lags):
        ok = finite[:, i]
        if not np.any(ok):
            continue
        when = t + lag
        inside = (when <= t[-1] + 1e-9) & (when >= t[ok][0] - 1e-9)
        aligned[inside, i] = np.interp(when[inside], t[ok], offsets[ok, i])
    n = np.count_nonzero(np.isfinite(aligned), axis=1)
    edge = np.where(n > 0, np.nansum(aligned, axis=1) / np.maximum(n, 1), np.nan)
    window = t > t[-1] - window_s * (1.0 - 1e-12)
    return wrap_360(centre + _lagged_window_means(t, edge, window, lags))


def own_directions(time_s: ArrayLike, readings_deg: ArrayLike, window_s: float) -> np.ndarray:
    """Window-mean direction [deg] of each turbine's own readings, (T,); NaN for a turbine
    without a reading in the window.

    Unlike :func:`advected_directions`, which aligns all turbines' readings into one
    upstream-edge series (the farm's direction, its error averaged over the turbines), this
    keeps each turbine's fixed offset from the farm's direction (local flow turning: the
    plant's ``direction_heterogeneity``) together with that turbine's own reading error.
    Directions are averaged as offsets from their circular mean (wrap-safe for spreads below
    180 deg).

    Parameters
    ----------
    time_s
        Sample times [s], (K,), increasing.
    readings_deg
        Per-turbine direction readings [deg], (K, T); NaN marks a missing one.
    window_s
        The window [s]: samples with ``t > t_last - window_s``.
    """
    t = np.asarray(time_s, dtype=float)
    r = np.asarray(readings_deg, dtype=float)
    window = t > t[-1] - window_s * (1.0 - 1e-12)
    r = r[window]
    finite = np.isfinite(r)
    if not np.any(finite):
        return np.full(r.shape[1], np.nan)
    rad = np.deg2rad(r[finite])
    centre = float(np.rad2deg(np.arctan2(np.sin(rad).mean(), np.cos(rad).mean())))
    n = np.count_nonzero(finite, axis=0)
    offsets = np.where(finite, wrap_180(r - centre), 0.0).sum(axis=0)
    return np.where(n > 0, wrap_360(centre + offsets / np.maximum(n, 1)), np.nan)


def window_mean_std(std: float, tau_s: float | None, window_s: float) -> float:
    """Standard deviation of the mean over ``window_s`` of a stationary Ornstein-Uhlenbeck
    process of standard deviation ``std`` and time scale ``tau_s``.

    ``std * sqrt(2 (tau/T) (1 - (tau/T) (1 - exp(-T/tau))))``; ``tau_s`` ``None`` means fully
    correlated over the window (the paper's view of the blade-load estimator: ``std``).

    Parameters
    ----------
    std
        The process's standard deviation (any unit).
    tau_s
        Its time scale [s], positive, or ``None``.
    window_s
        The averaging window [s], positive.
    """
    if tau_s is None:
        return float(std)
    if not (np.isfinite(tau_s) and tau_s > 0):
        raise InputError("tau_s", "a positive time scale [s] or None", tau_s)
    if not (np.isfinite(window_s) and window_s > 0):
        raise InputError("window_s", "a positive duration [s]", window_s)
    ratio = tau_s / window_s
    return float(std * np.sqrt(2.0 * ratio * (1.0 - ratio * (1.0 - np.exp(-1.0 / ratio)))))
