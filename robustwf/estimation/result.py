"""The result type shared by every estimator, and histories of results as xarray Datasets.

The ambient state is ``Xi = [U, I, phi]``: free-stream wind speed [m/s], ambient turbulence
intensity [-] and meteorological wind direction [deg], always in this order
(:data:`STATE_NAMES`). :class:`Estimate` holds one posterior: its mean, a 3 x 3 covariance in the
same order and the estimator's diagnostics. :class:`HistoryRecorder` collects estimates over time
in compact arrays and returns them as an :class:`xarray.Dataset` over ``time``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from robustwf.conventions import wrap_360
from robustwf.errors import InputError

__all__ = ["STATE_NAMES", "STATE_UNITS", "STATUSES", "Estimate", "HistoryRecorder",
           "at_bound_reason"]

#: order of the state vector and of the covariance's rows and columns
STATE_NAMES: tuple[str, str, str] = ("wind_speed", "turbulence_intensity", "wind_direction")
#: units of the state components
STATE_UNITS: tuple[str, str, str] = ("m/s", "1", "deg")

#: what an :class:`Estimate` is worth: ``"ok"``; ``"no-estimate"`` (no usable measurement has
#: arrived: the mean is the prior, not a fit, and its covariance is the prior's); ``"at-bound"``
#: (the wind speed or turbulence intensity sits at a bound of its range with a standard
#: deviation of at least :data:`AT_BOUND_STD_FRACTION` of that range, or while the measurements
#: contradict it: the data did not place it there)
STATUSES: tuple[str, str, str] = ("ok", "no-estimate", "at-bound")

#: standard deviation, as a fraction of a component's bound range [-], from which a mean at
#: that bound is ``"at-bound"`` rather than ``"ok"``: ``1 / sqrt(12)``, the standard deviation
#: of a uniform distribution over the range, i.e. the data say less than the bounds alone
AT_BOUND_STD_FRACTION = 1.0 / math.sqrt(12.0)

#: scalar diagnostics that :class:`HistoryRecorder` keeps per step (NaN where an estimator has none)
HISTORY_DIAGNOSTICS: dict[str, tuple[str, str]] = {
    "iterations": ("1", "solver iterations or filter updates in this step"),
    "nis": ("1", "normalised innovation squared of the measurements used"),
    "n_used": ("1", "number of measurement components used"),
    "n_rejected": ("1", "number of measurement components rejected (gated or faulty)"),
    "n_evaluations": ("1", "surrogate evaluate calls in this step"),
}


def _frozen_array(value: ArrayLike) -> np.ndarray:
    arr = np.array(value, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Estimate:
    """One posterior estimate of the ambient state ``[U, I, phi]``.

    Parameters
    ----------
    wind_speed_m_s
        Free-stream wind speed U [m/s].
    turbulence_intensity
        Ambient turbulence intensity I [-].
    wind_direction_deg
        Meteorological wind direction phi [deg], in [0, 360).
    covariance
        Posterior covariance, shape (3, 3), rows and columns in the order [U, I, phi]
        ([m^2/s^2], [-], [deg^2] on the diagonal). Symmetric positive semi-definite.
    diagnostics
        Estimator-specific diagnostics: at least ``iterations``; filters add ``innovation``
        [W and deg], ``nis`` [-], ``used`` and ``rejected`` masks; the batch fit adds the solver
        status and residuals. Arrays in it are read-only.
    wall_s
        Wall-clock time the update took [s].
    time_s
        Time of the last measurement used [s]; ``None`` before any measurement.
    estimator
        Name of the estimator that produced it.
    status
        One of :data:`STATUSES` (default ``"ok"``); see :attr:`credible`.
    reason
        Why the status is not ``"ok"``, in words (empty when it is).
    """

    wind_speed_m_s: float
    turbulence_intensity: float
    wind_direction_deg: float
    covariance: np.ndarray
    diagnostics: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0
    time_s: float | None = None
    estimator: str = ""
    status: str = "ok"
    reason: str = ""

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise InputError("status", f"one of {STATUSES}", self.status)
        for name in ("wind_speed_m_s", "turbulence_intensity", "wind_direction_deg", "wall_s"):
            value = getattr(self, name)
            try:
                value = float(value)
            except (TypeError, ValueError) as err:
                raise InputError(name, "a real number", value) from err
            if not math.isfinite(value):
                raise InputError(name, "a finite number", value)
            object.__setattr__(self, name, value)
        object.__setattr__(
            self, "wind_direction_deg", float(wrap_360(self.wind_direction_deg))
        )
        cov = np.array(self.covariance, dtype=float)
        if cov.shape != (3, 3):
            raise InputError("covariance", "a (3, 3) matrix in the order [U, I, phi]", cov.shape)
        if not np.all(np.isfinite(cov)):
            raise InputError("covariance", "finite entries", cov)
        if np.max(np.abs(cov - cov.T)) > 1e-9 * max(1e-300, np.abs(cov).max()):
            raise InputError("covariance", "a symmetric matrix", cov)
        if np.any(np.diag(cov) < 0):
            raise InputError("covariance", "non-negative variances on the diagonal", np.diag(cov))
        cov = 0.5 * (cov + cov.T)
        cov.setflags(write=False)
        object.__setattr__(self, "covariance", cov)
        diagnostics = {k: (_frozen_array(v) if isinstance(v, np.ndarray) else v)
                       for k, v in dict(self.diagnostics).items()}
        object.__setattr__(self, "diagnostics", diagnostics)
        if self.time_s is not None:
            object.__setattr__(self, "time_s", float(self.time_s))

    @property
    def credible(self) -> bool:
        """Whether the estimate may be acted on: ``status == "ok"`` (a controller holds its
        set-points otherwise)."""
        return self.status == "ok"

    @property
    def mean(self) -> np.ndarray:
        """The state vector ``[U [m/s], I [-], phi [deg]]``, shape (3,)."""
        return np.array([self.wind_speed_m_s, self.turbulence_intensity, self.wind_direction_deg])

    @property
    def std(self) -> np.ndarray:
        """Standard deviations ``[U [m/s], I [-], phi [deg]]``, shape (3,)."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def wind_speed_m_s_std(self) -> float:
        """Standard deviation of U [m/s]."""
        return float(self.std[0])

    @property
    def turbulence_intensity_std(self) -> float:
        """Standard deviation of I [-]."""
        return float(self.std[1])

    @property
    def wind_direction_deg_std(self) -> float:
        """Standard deviation of phi [deg]."""
        return float(self.std[2])

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready mapping: the three estimates, their ``*_std``, the covariance, the
        estimator, time and wall time, and the scalar diagnostics (arrays become lists,
        non-finite numbers ``None``)."""

        def clean(value: Any) -> Any:
            if isinstance(value, np.ndarray):
                return [clean(v) for v in value.tolist()]
            if isinstance(value, (list, tuple)):
                return [clean(v) for v in value]
            if isinstance(value, dict):
                return {str(k): clean(v) for k, v in value.items()}
            if isinstance(value, (bool, np.bool_)):
                return bool(value)
            if isinstance(value, (int, np.integer)):
                return int(value)
            if isinstance(value, (float, np.floating)):
                return float(value) if math.isfinite(value) else None
            if value is None or isinstance(value, str):
                return value
            return str(value)

        return {
            "estimator": self.estimator,
            "status": self.status,
            "reason": self.reason,
            "time_s": self.time_s,
            "wind_speed_m_s": self.wind_speed_m_s,
            "turbulence_intensity": self.turbulence_intensity,
            "wind_direction_deg": self.wind_direction_deg,
            "wind_speed_m_s_std": self.wind_speed_m_s_std,
            "turbulence_intensity_std": self.turbulence_intensity_std,
            "wind_direction_deg_std": self.wind_direction_deg_std,
            "covariance": clean(self.covariance),
            "state_order": list(STATE_NAMES),
            "wall_s": self.wall_s,
            "diagnostics": clean(self.diagnostics),
        }


def at_bound_reason(mean: ArrayLike, std: ArrayLike, wind_speed_bounds: tuple[float, float],
                    ti_bounds: tuple[float, float], misfit: bool = False) -> str:
    """Why a wind speed or turbulence intensity is ``"at-bound"`` (see :data:`STATUSES`), or
    ``""`` when neither is.

    Parameters
    ----------
    mean, std
        ``[U [m/s], I [-]]`` (or the full state; the first two components are read) and their
        standard deviations, same units.
    wind_speed_bounds, ti_bounds
        The ranges [m/s], [-].
    misfit
        The latest measurements contradict the estimate (a filter's innovation far outside
        its covariance): a mean at a bound is then ``"at-bound"`` whatever its std.

    Returns
    -------
    str
        The reason in words, or ``""``.
    """
    mean, std = np.asarray(mean, dtype=float), np.asarray(std, dtype=float)
    for j, (name, unit, (lo, hi)) in enumerate(
            (("wind speed", "m/s", wind_speed_bounds), ("turbulence intensity", "", ti_bounds))):
        span = hi - lo
        at = min(abs(mean[j] - lo), abs(mean[j] - hi)) <= 1e-6 * max(span, 1e-12)
        if at and (misfit or std[j] >= AT_BOUND_STD_FRACTION * span):
            why = ("the measurements contradict it" if misfit
                   else f"a standard deviation of {std[j]:.3g} {unit}")
            return (f"{name} {mean[j]:.4g} {unit} at a bound of [{lo:g}, {hi:g}] with "
                    f"{why}").replace("  ", " ")
    return ""


class HistoryRecorder:
    """Collects estimates over time in compact arrays (about 120 bytes per step).

    Parameters
    ----------
    estimator
        Name written into the Dataset's attributes.
    """

    _GROW = 1024

    def __init__(self, estimator: str = ""):
        self.estimator = estimator
        self.clear()

    def clear(self) -> None:
        """Forget every recorded step."""
        self._n = 0
        self._time = np.empty(self._GROW)
        self._mean = np.empty((self._GROW, 3))
        self._cov = np.empty((self._GROW, 3, 3))
        self._wall = np.empty(self._GROW)
        self._diag = {k: np.empty(self._GROW) for k in HISTORY_DIAGNOSTICS}

    def __len__(self) -> int:
        return self._n

    def _grow(self) -> None:
        size = 2 * self._time.size
        self._time = np.resize(self._time, size)
        self._mean = np.resize(self._mean, (size, 3))
        self._cov = np.resize(self._cov, (size, 3, 3))
        self._wall = np.resize(self._wall, size)
        self._diag = {k: np.resize(v, size) for k, v in self._diag.items()}

    def append(self, estimate: Estimate, time_s: float | None = None) -> None:
        """Record one estimate.

        Parameters
        ----------
        estimate
            The estimate.
        time_s
            Its time [s]; ``None`` is the estimate's own ``time_s``.
        """
        time_s = estimate.time_s if time_s is None else float(time_s)
        if time_s is None:
            raise InputError("time_s", "the time of the estimate [s]", None)
        if self._n == self._time.size:
            self._grow()
        i = self._n
        self._time[i] = time_s
        self._mean[i] = estimate.mean
        self._cov[i] = estimate.covariance
        self._wall[i] = estimate.wall_s
        for key, arr in self._diag.items():
            value = estimate.diagnostics.get(key, np.nan)
            arr[i] = float(value) if np.isscalar(value) and value is not None else np.nan
        self._n += 1

    def to_dataset(self):
        """The recorded estimates as an :class:`xarray.Dataset` over ``time``.

        Variables: ``wind_speed`` [m/s], ``turbulence_intensity`` [1], ``wind_direction`` [deg],
        their ``*_std``, ``covariance`` (time, state, state2), ``wall_s`` [s] and the scalar
        diagnostics of :data:`HISTORY_DIAGNOSTICS`; each with a ``units`` attribute.
        """
        import xarray as xr

        n = self._n
        time = self._time[:n].copy()
        mean = self._mean[:n]
        cov = self._cov[:n]
        std = np.sqrt(np.clip(np.diagonal(cov, axis1=1, axis2=2), 0.0, None))
        long_names = ("free-stream wind speed", "ambient turbulence intensity",
                      "wind direction (meteorological)")
        data: dict[str, Any] = {}
        rows = zip(STATE_NAMES, STATE_UNITS, long_names, strict=True)
        for j, (name, unit, long) in enumerate(rows):
            data[name] = ("time", mean[:, j].copy(), {"units": unit, "long_name": long})
            data[f"{name}_std"] = ("time", std[:, j].copy(),
                                   {"units": unit, "long_name": f"standard deviation of {long}"})
        data["covariance"] = (("time", "state", "state2"), cov.copy(),
                              {"units": "products of the state units",
                               "long_name": "posterior covariance in the order [U, I, phi]"})
        data["wall_s"] = ("time", self._wall[:n].copy(), {"units": "s",
                                                          "long_name": "wall time of the update"})
        for key, (unit, long) in HISTORY_DIAGNOSTICS.items():
            data[key] = ("time", self._diag[key][:n].copy(), {"units": unit, "long_name": long})
        coords = {
            "time": ("time", time, {"units": "s", "long_name": "time of the update call"}),
            "state": ("state", list(STATE_NAMES)),
            "state2": ("state2", list(STATE_NAMES)),
        }
        return xr.Dataset(data, coords=coords, attrs={"estimator": self.estimator,
                                                      "state_units": ", ".join(STATE_UNITS)})
