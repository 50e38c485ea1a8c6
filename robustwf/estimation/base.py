"""What the estimators share: the measurement record, the batched surrogate power prediction,
measurement windows, the case's controller settings and the estimator interface.

Every estimator follows one interface (:class:`AmbientEstimator`): settings in ``__init__``
(built from a :class:`~robustwf.cases.Case`), one call per time step,

``estimator.update(time_s, powers_W, yaw_deg, pitch_deg=None, wind_directions_deg=None)``

which returns the current :class:`~robustwf.estimation.result.Estimate`, ``estimate()`` for the
current estimate without new data, ``history()`` for every estimate so far as an
:class:`xarray.Dataset`, and ``reset()``.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from robustwf.conventions import yaw_from_heading
from robustwf.errors import ConfigError, InputError, all_finite, check_bounds
from robustwf.solver import Controls, FarmEvaluator, evaluate
from robustwf.wake.rotor_grids import rotor_grid_from_spec

if TYPE_CHECKING:
    import xarray as xr

    from robustwf.cases import Case
    from robustwf.estimation.result import Estimate

__all__ = [
    "AmbientEstimator",
    "Measurement",
    "MeasurementWindow",
    "PowerModel",
    "controller_settings",
    "estimator_overrides",
    "usable_powers",
]


@runtime_checkable
class AmbientEstimator(Protocol):
    """The interface every ambient-state estimator follows."""

    name: str

    def update(self, time_s: float, powers_W: ArrayLike | None, yaw_deg: ArrayLike | None,
               pitch_deg: ArrayLike | None = None,
               wind_directions_deg: ArrayLike | None = None) -> Estimate:
        """Feed the measurements of one time step; return the current estimate.

        Parameters
        ----------
        time_s
            Time of the measurements [s].
        powers_W
            Turbine powers [W], (T,); NaN marks a missing value.
        yaw_deg
            Yaw in force [deg], (T,).
        pitch_deg
            Pitch in force [deg], (T,); ``None`` is zero.
        wind_directions_deg
            Per-turbine wind-direction estimates [deg, meteorological], (T,), NaN where
            missing.
        """
        ...

    def estimate(self) -> Estimate:
        """The current estimate (the prior before any measurement)."""
        ...

    def history(self) -> xr.Dataset:
        """Every estimate returned by :meth:`update` so far, over ``time``."""
        ...

    def reset(self) -> None:
        """Forget all measurements and return to the prior."""
        ...


def _turbine_vector(name: str, value: ArrayLike, n_turbines: int, *, allow_nan: bool) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n_turbines if n_turbines > 1 else 1, float(arr))
    if arr.shape != (n_turbines,):
        raise InputError(name, f"one value per turbine, shape ({n_turbines},)", arr.shape)
    if not all_finite(arr):
        if not allow_nan:
            raise InputError(name, "finite numbers (no NaN or inf)", value)
        arr[~np.isfinite(arr)] = np.nan
    return arr


@dataclass(frozen=True)
class Measurement:
    """The measurements of one time step, validated.

    Parameters
    ----------
    time_s
        Time [s].
    powers_W
        Turbine powers [W], (T,); NaN marks a missing value. ``None`` when not measured.
    yaw_deg
        Yaw in force [deg], (T,), in the estimator's yaw frame.
    pitch_deg
        Pitch in force [deg], (T,).
    wind_directions_deg
        Per-turbine wind-direction estimates [deg, meteorological], (T,), NaN where missing;
        ``None`` when not measured.
    """

    time_s: float
    powers_W: np.ndarray | None
    yaw_deg: np.ndarray
    pitch_deg: np.ndarray
    wind_directions_deg: np.ndarray | None

    @classmethod
    def from_arrays(cls, n_turbines: int, time_s: float, powers_W: ArrayLike | None,
                    yaw_deg: ArrayLike | None, pitch_deg: ArrayLike | None = None,
                    wind_directions_deg: ArrayLike | None = None, *,
                    require_powers: bool = True) -> Measurement:
        """Validate one step's measurements.

        Non-finite powers and wind directions are treated as missing (NaN); yaw and pitch must
        be finite. ``yaw_deg`` and ``pitch_deg`` default to zero where ``None`` is allowed
        (``require_powers=False``, or pitch).

        Parameters
        ----------
        n_turbines
            Number of turbines T; a scalar measurement is repeated for each.
        time_s, powers_W, yaw_deg, pitch_deg, wind_directions_deg
            The fields of :class:`Measurement`.
        require_powers
            Require powers and yaw; ``False`` allows ``None`` for both.
        """
        try:
            t = float(time_s)
        except (TypeError, ValueError) as err:
            raise InputError("time_s", "a finite time [s]", time_s) from err
        if not np.isfinite(t):
            raise InputError("time_s", "a finite time [s]", time_s)
        if powers_W is None:
            if require_powers:
                raise InputError("powers_W", f"turbine powers [W], shape ({n_turbines},)", None)
            powers = None
        else:
            powers = _turbine_vector("powers_W", powers_W, n_turbines, allow_nan=True)
        if yaw_deg is None:
            if require_powers:
                raise InputError("yaw_deg", f"the yaw in force [deg], shape ({n_turbines},)", None)
            yaw = np.zeros(n_turbines)
        else:
            yaw = _turbine_vector("yaw_deg", yaw_deg, n_turbines, allow_nan=False)
        pitch = (np.zeros(n_turbines) if pitch_deg is None
                 else _turbine_vector("pitch_deg", pitch_deg, n_turbines, allow_nan=False))
        directions = (None if wind_directions_deg is None else
                      _turbine_vector("wind_directions_deg", wind_directions_deg, n_turbines,
                                      allow_nan=True))
        return cls(t, powers, yaw, pitch, directions)


def usable_powers(powers_W: ArrayLike | None) -> bool:
    """Whether turbine powers carry information about the free stream: at least one is finite
    and positive. A farm in which every turbine reports zero, a negative power or nothing is
    stopped, below cut-in or faulty; such a step is no measurement of ``U`` or ``I``.

    Parameters
    ----------
    powers_W
        Turbine powers [W], any shape; ``None`` is no measurement.

    Returns
    -------
    bool
        ``True`` when some power is finite and > 0.
    """
    if powers_W is None:
        return False
    p = np.asarray(powers_W, dtype=float)
    return bool(np.any(np.isfinite(p) & (p > 0.0)))


#: the keys of a case's ``controller`` section that :func:`controller_settings` reads
ESTIMATOR_KEYS = frozenset({
    "estimation_window", "estimator_weights", "wind_speed_bounds", "ti_bounds",
    "wind_direction_sigma_turbine",
})


def controller_settings(case: Case) -> dict[str, Any]:
    """Estimator defaults read from a case's ``controller`` section.

    Parameters
    ----------
    case
        The case.

    Returns
    -------
    dict
        ``window_s`` [s] (``estimation_window``, default 300), ``weights`` (T,) [-]
        (``estimator_weights``, default ones), ``wind_speed_bounds`` [m/s] (default (6, 10)),
        ``ti_bounds`` [-] (default (0, 0.4)) and ``direction_std_deg`` [deg]
        (``wind_direction_sigma_turbine``, default 6).
    """
    section = case.sections.get("controller", {}) or {}
    if not isinstance(section, dict):
        raise ConfigError("case.controller", "a mapping", section)
    n_t = case.n_turbines
    weights = np.asarray(section.get("estimator_weights", np.ones(n_t)), dtype=float)
    if weights.shape != (n_t,) or not np.all(np.isfinite(weights)) or np.any(weights <= 0):
        raise ConfigError("case.controller.estimator_weights",
                          f"{n_t} positive weights, one per turbine",
                          section.get("estimator_weights"))

    def pair(key: str, default: tuple[float, float]) -> tuple[float, float]:
        return check_bounds(f"case.controller.{key}", section.get(key, default), ConfigError)

    window_s = float(section.get("estimation_window", 300.0))
    if not (np.isfinite(window_s) and window_s > 0):
        raise ConfigError("case.controller.estimation_window", "a positive duration [s]", window_s)
    std = float(section.get("wind_direction_sigma_turbine", 6.0))
    if not (np.isfinite(std) and std > 0):
        raise ConfigError("case.controller.wind_direction_sigma_turbine",
                          "a positive standard deviation [deg]", std)
    return {
        "window_s": window_s,
        "weights": weights,
        "wind_speed_bounds": pair("wind_speed_bounds", (6.0, 10.0)),
        "ti_bounds": pair("ti_bounds", (0.0, 0.4)),
        "direction_std_deg": std,
    }


def estimator_overrides(case: Case, name: str) -> dict[str, Any]:
    """Keyword settings for an estimator from the case's optional ``estimator`` section.

    The section maps estimator names to settings (``estimator: {ukf: {power_std_W: 5.0e4}}``).

    Parameters
    ----------
    case
        The case.
    name
        The estimator's name (``"ukf"``, ``"batch"``, ``"wind-direction"``).
    """
    section = case.sections.get("estimator", {}) or {}
    if not isinstance(section, dict):
        raise ConfigError("case.estimator", "a mapping of estimator name to settings", section)
    settings = section.get(name, {}) or {}
    if not isinstance(settings, dict):
        raise ConfigError(f"case.estimator.{name}", "a mapping of settings", settings)
    return dict(settings)


def check_window(window_s: float | None, window_samples: int | None, default_s: float | None
                 ) -> tuple[float | None, int | None]:
    """Validate a window given as a duration [s] or a sample count (at most one of them)."""
    if window_s is not None and window_samples is not None:
        raise InputError("window_s/window_samples", "at most one of a duration and a sample count",
                         (window_s, window_samples))
    if window_samples is not None:
        if isinstance(window_samples, bool) or int(window_samples) != window_samples \
                or window_samples < 1:
            raise InputError("window_samples", "a positive integer", window_samples)
        return None, int(window_samples)
    if window_s is None:
        window_s = default_s
    if window_s is not None and not (np.isfinite(window_s) and window_s > 0):
        raise InputError("window_s", "a positive duration [s]", window_s)
    return (None if window_s is None else float(window_s)), None


class MeasurementWindow:
    """A sliding window of measurements.

    Parameters
    ----------
    window_s
        Keep the samples within this duration [s] of the newest (times
        ``t > t_newest - window_s``).
    window_samples
        Keep the last this many samples instead; give exactly one of the two.
    """

    def __init__(self, window_s: float | None = None, window_samples: int | None = None):
        self.window_s, self.window_samples = check_window(window_s, window_samples, None)
        if self.window_s is None and self.window_samples is None:
            raise InputError("window_s/window_samples", "a duration or a sample count", None)
        self._items: deque[Measurement] = deque(maxlen=self.window_samples)

    def __len__(self) -> int:
        return len(self._items)

    def __iter__(self) -> Iterator[Measurement]:
        return iter(self._items)

    def clear(self) -> None:
        """Remove every sample."""
        self._items.clear()

    def append(self, measurement: Measurement) -> None:
        """Add a sample and drop those that fall out of the window.

        Parameters
        ----------
        measurement
            The newest sample.
        """
        self._items.append(measurement)
        if self.window_s is not None:
            limit = measurement.time_s - self.window_s * (1.0 - 1e-12)
            while self._items and self._items[0].time_s <= limit:
                self._items.popleft()


class PowerModel:
    """Surrogate turbine powers for many candidate ambient states in one :func:`evaluate` call.

    Parameters
    ----------
    case
        The farm, wake model and the fixed inflow properties (air density, shear).
    yaw_frame
        ``"wind"``: yaw is the misalignment relative to the wind [deg] (FLORIS sign), the same
        for every candidate direction; ``"heading"``: yaw is the nacelle heading [deg, compass],
        so each candidate direction implies its own misalignment.
    rotor_grid
        The rotor grid (:mod:`robustwf.wake.rotor_grids`), or a spec of
        :func:`~robustwf.wake.rotor_grids.rotor_grid_from_spec`; ``None``: the solver's default.
    """

    def __init__(self, case: Case, yaw_frame: str = "wind", rotor_grid: Any = None):
        if yaw_frame not in ("wind", "heading"):
            raise InputError("yaw_frame", "'wind' or 'heading'", yaw_frame)
        self.case = case
        self.yaw_frame = yaw_frame
        self.rotor_grid = (rotor_grid_from_spec(rotor_grid) if isinstance(rotor_grid, str)
                           else rotor_grid)
        self.n_evaluations = 0
        self._evaluator: FarmEvaluator | None = None

    def _farm_evaluator(self) -> FarmEvaluator:
        """The farm, model, grid and tables set up once (the estimators call the model every
        step or fit iteration)."""
        if self._evaluator is None:
            ref = self.case.inflow
            self._evaluator = FarmEvaluator(
                self.case.farm, self.case.model, self.rotor_grid, air_density=ref.air_density,
                shear_exponent=ref.shear_exponent, reference_height=ref.reference_height)
        return self._evaluator

    @property
    def n_turbines(self) -> int:
        """Number of turbines T."""
        return self.case.n_turbines

    def powers(self, states_s3: ArrayLike, yaw: ArrayLike, pitch: ArrayLike = 0.0) -> np.ndarray:
        """Turbine powers [W], shape (S, T), for S states ``[U [m/s], I [-], phi [deg]]``.

        Parameters
        ----------
        states_s3
            Candidate states, shape (S, 3).
        yaw, pitch
            Set-points [deg], shape (T,) (the same for every state) or (S, T).
        """
        states = np.atleast_2d(np.asarray(states_s3, dtype=float))
        if states.ndim != 2 or states.shape[1] != 3:
            raise InputError("states_s3", "an (S, 3) array of [U, I, phi]", states.shape)
        self.n_evaluations += 1
        if self.yaw_frame == "wind":
            return self._farm_evaluator().solve(states[:, 0], states[:, 2], states[:, 1], yaw,
                                                pitch).power
        inflow = dataclasses.replace(self.case.inflow, wind_speed=states[:, 0],
                                     turbulence_intensity=states[:, 1],
                                     wind_direction=states[:, 2])
        controls = Controls(yaw=yaw, pitch=pitch, yaw_frame=self.yaw_frame)
        return evaluate(self.case.farm, inflow, controls, self.case.model, self.rotor_grid).power

    def local_powers(self, wind_speed_s: ArrayLike, turbulence_intensity_s: ArrayLike,
                     direction_st: ArrayLike, speed_ratio_t: ArrayLike, heading_st: ArrayLike,
                     pitch_st: ArrayLike = 0.0) -> np.ndarray:
        """Turbine powers [W], (S, T), each turbine under its own inflow.

        Turbine j of state s is evaluated in the farm under the uniform inflow it sees: speed
        ``wind_speed_s[s] * speed_ratio_t[j]``, direction ``direction_st[s, j]``, the state's
        turbulence intensity, every nacelle at ``heading_st[s]`` (so the direction implies each
        rotor's misalignment); only turbine j and those upstream of it are solved.

        Parameters
        ----------
        wind_speed_s, turbulence_intensity_s
            The states' speed [m/s] and turbulence intensity [-], (S,).
        direction_st
            Each turbine's wind direction [deg], (S, T).
        speed_ratio_t
            Each turbine's speed relative to ``wind_speed_s`` [-], (T,).
        heading_st
            Nacelle headings [deg, compass], (S, T), or (S, T, T) with row j the headings
            turbine j's power answers to (:func:`~robustwf.estimation.advection.
            delayed_setpoints`).
        pitch_st
            Pitch [deg], as ``heading_st`` or broadcastable.
        """
        d = np.atleast_2d(np.asarray(direction_st, dtype=float))
        n_s, n_t = d.shape
        if n_t != self.n_turbines:
            raise InputError("direction_st", f"(S, {self.n_turbines}) directions", d.shape)
        self.n_evaluations += 1
        u = (np.asarray(wind_speed_s, dtype=float).reshape(n_s, 1)
             * np.asarray(speed_ratio_t, dtype=float).reshape(1, n_t)).reshape(-1)
        ti = np.repeat(np.asarray(turbulence_intensity_s, dtype=float).reshape(n_s), n_t)
        def per_target(values: ArrayLike) -> np.ndarray:
            arr = np.asarray(values, dtype=float)
            if arr.ndim < 3:
                arr = np.broadcast_to(arr, (n_s, n_t))[:, None, :]
            return np.broadcast_to(arr, (n_s, n_t, n_t)).reshape(n_s * n_t, n_t)

        yaw = yaw_from_heading(per_target(heading_st), d.reshape(-1, 1))
        pitch = per_target(pitch_st)
        targets = np.tile(np.arange(n_t), n_s)
        p = self._farm_evaluator().solve(u, d.reshape(-1), ti, yaw, pitch, targets=targets).power
        return p.reshape(n_s, n_t, n_t)[:, np.arange(n_t), np.arange(n_t)]
