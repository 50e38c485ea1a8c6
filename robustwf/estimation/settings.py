"""Validated settings of the ambient-state estimators, one frozen dataclass per estimator.

Each settings object is checked once, when it is made (``__post_init__``), and raises
:class:`~robustwf.errors.InputError` naming the field. Settings that default to the case's
values (weights, bounds, the prior, the direction sensors' standard deviation) are ``None``
here and resolved by the estimator from its case. A case file's ``estimator`` section becomes
a settings object through :meth:`UKFSettings.from_mapping` (and its siblings), which rejects
unknown keys, naming them, and reports bad values as :class:`~robustwf.errors.ConfigError`
with the case key (``case.estimator.ukf.power_std_W``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from robustwf.errors import InputError, check_bounds, check_finite, check_range
from robustwf.estimation.base import check_window

__all__ = ["BatchSettings", "UKFSettings", "WindDirectionSettings", "batch_bounds", "bounds_within",
           "per_turbine"]

_S = TypeVar("_S", bound="_Settings")

#: what the batch estimator assumes of each turbine's inflow (:class:`BatchSettings` ``inflow``)
BATCH_INFLOWS = ("uniform", "advected")
#: where an ``"advected"`` batch fit takes each turbine's direction from
TURBINE_DIRECTIONS = ("advected", "own")
#: the yaw frames :class:`~robustwf.estimation.base.PowerModel` understands
YAW_FRAMES = ("wind", "heading")


def _floats(name: str, value: ArrayLike, low: float, closed: str
            ) -> float | tuple[float, ...]:
    """A number, or a 1-D sequence of them, each in ``(low, inf)`` / ``[low, inf)``."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1 or arr.size == 0:
        raise InputError(name, "a number or a 1-D sequence of numbers", value)
    check_range(name, arr, low, np.inf, closed=closed)
    return float(arr) if arr.ndim == 0 else tuple(float(v) for v in arr)


def _positive(name: str, value: ArrayLike) -> float | tuple[float, ...]:
    return _floats(name, value, 0.0, "neither")


def _positive_or_none(name: str, value: ArrayLike | None) -> float | tuple[float, ...] | None:
    return None if value is None else _positive(name, value)


def _number(name: str, value: Any, low: float = -np.inf, closed: str = "neither") -> float:
    try:
        number = float(value)
    except (TypeError, ValueError) as err:
        raise InputError(name, "a real number", value) from err
    if np.isfinite(low):
        check_range(name, number, low, np.inf, closed=closed)
    else:
        check_finite(name, number)
    return number


def _number_or_inf(name: str, value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError) as err:
        raise InputError(name, "a real number", value) from err


def per_turbine(name: str, value: float | tuple[float, ...], n_turbines: int,
                allow_scalar: bool = True) -> np.ndarray:
    """A setting given per turbine as an (T,) array; a scalar is repeated when allowed.

    Parameters
    ----------
    name
        Field named in the error.
    value
        A validated setting: a number or a sequence of numbers.
    n_turbines
        Number of turbines T.
    allow_scalar
        Repeat a single number for every turbine.

    Returns
    -------
    numpy.ndarray
        (T,) floats.
    """
    arr = np.array(value, dtype=float)
    if arr.ndim == 0 and allow_scalar:
        arr = np.full(n_turbines, float(arr))
    if arr.shape != (n_turbines,):
        expected = (f"a number or ({n_turbines},) numbers" if allow_scalar
                    else f"{n_turbines} values, one per turbine")
        raise InputError(name, expected, value)
    return arr


def _gate(name: str, value: float | None) -> float | None:
    return None if value is None else _number(name, value, 0.0)


def _vector3(name: str, value: ArrayLike, low: float | None, closed: str = "neither"
             ) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,):
        raise InputError(name, "three numbers in the order [U, I, phi]", value)
    if low is None:
        check_finite(name, arr)
    else:
        check_range(name, arr, low, np.inf, closed=closed)
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def bounds_within(name: str, value: Any, low: float, high: float, closed: str
                  ) -> tuple[float, float]:
    """A pair ``(lo, hi)``, ``lo < hi``, both in the interval from ``low`` to ``high``.

    Parameters
    ----------
    name
        Field named in the error.
    value
        The pair.
    low, high
        The interval.
    closed
        Which ends of the interval are allowed (:func:`robustwf.errors.check_range`).

    Returns
    -------
    tuple
        ``(lo, hi)`` as floats.
    """
    pair = check_bounds(name, value)
    check_range(name, pair, low, high, closed=closed)
    return pair


def _flag(name: str, value: Any) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise InputError(name, "True or False", value)
    return bool(value)


def _yaw_frame(value: Any) -> str:
    if value not in YAW_FRAMES:
        raise InputError("yaw_frame", " or ".join(repr(f) for f in YAW_FRAMES), value)
    return str(value)


class _Settings:
    """What every settings dataclass shares: building from a mapping, with overrides."""

    def _set(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The settings' names, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))  # type: ignore[arg-type]

    @classmethod
    def _unknown(cls, keys: Any, field: str, error: type[InputError]) -> None:
        unknown = sorted(set(keys) - set(cls.field_names()))
        if unknown:
            raise error(field, f"settings among {sorted(cls.field_names())}", unknown)

    @classmethod
    def from_mapping(cls: type[_S], mapping: Mapping[str, Any] | None,
                     field: str = "settings", error: type[InputError] = InputError) -> _S:
        """Settings from a mapping (a case file's section), rejecting unknown keys.

        Parameters
        ----------
        mapping
            Setting name to value; ``None`` or empty gives the defaults.
        field
            Name of the mapping in errors (``"case.estimator.ukf"``); a bad value is reported
            as ``field.name``.
        error
            The error class raised (:class:`~robustwf.errors.ConfigError` for case files).

        Returns
        -------
        settings
            A validated settings object.
        """
        mapping = dict(mapping or {})
        cls._unknown(mapping, field, error)
        try:
            return cls(**mapping)
        except InputError as err:
            if error is InputError:
                raise
            raise error(f"{field}.{err.field}", err.expected, err.received) from err

    def replace(self: _S, field: str = "settings", /, **changes: Any) -> _S:
        """A copy with ``changes`` applied and validated; unknown names are rejected.

        Parameters
        ----------
        field
            Name shown when a change names no setting.
        **changes
            New values by setting name.

        Returns
        -------
        settings
            The new settings object.
        """
        self._unknown(changes, field, InputError)
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]

    @classmethod
    def resolve(cls: type[_S], settings: _S | None, overrides: Mapping[str, Any],
                field: str) -> _S:
        """``settings`` (default: the defaults) with keyword ``overrides`` applied.

        Parameters
        ----------
        settings
            A settings object of this class, or ``None``.
        overrides
            Setting name to value, applied on top.
        field
            Name shown when an override names no setting.

        Returns
        -------
        settings
            The validated settings.
        """
        if settings is None:
            return cls.from_mapping(overrides, field)
        if not isinstance(settings, cls):
            raise InputError("settings", f"a {cls.__name__} or None", settings)
        return settings.replace(field, **overrides) if overrides else settings


@dataclass(frozen=True)
class UKFSettings(_Settings):
    """Settings of :class:`~robustwf.estimation.ukf.UKFEstimator` (tuning: docs/theory,
    "The unscented Kalman filter").

    Parameters
    ----------
    power_std_W
        Standard deviation of one power sample of a weight-1 turbine [W], scalar or (T,).
    weights
        Per-turbine weights w_i [-], (T,) (default ``None``: the case's ``estimator_weights``);
        the measurement variance of turbine i is ``power_std_W**2 / w_i``.
    random_walk_per_sqrt_s
        Random-walk intensities ``(q_U [m/s], q_I [-], q_phi [deg])`` per sqrt(s).
    initial_state
        Prior mean ``[U [m/s], I [-], phi [deg]]`` (default ``None``: the case's nominal inflow).
    initial_std
        Prior standard deviations, same units.
    max_std
        Ceiling of the standard deviations (the covariance's eigenvalues in coordinates scaled
        by it are kept <= 1); keeps unobservable directions bounded.
    wind_speed_bounds, ti_bounds
        The state is kept within these physical bounds [m/s], [-] (sigma points are clipped
        before the surrogate is evaluated; the mean is projected after each update).
    direction_std_deg
        Per-turbine wind-direction standard deviation [deg], scalar or (T,) (default ``None``:
        the case's, 6).
    direction_gate_sigma, fault_memory_samples, fault_gate_sigma
        Sensor rejection of the wind-direction fusion (see
        :class:`~robustwf.estimation.wind_direction.WindDirectionFuser`).
    direction_errors_white
        Only for ``average_s``/``average_samples``: ``True`` treats direction errors as
        independent from sample to sample, so a turbine's block mean of ``n_i`` samples has
        ``sigma_i / sqrt(n_i)`` (what the filter assumes between instantaneous updates anyway);
        ``False`` keeps ``sigma_i`` for the block mean (the 2019 tutorial's assumption).
    gate_sigma
        Innovation gate for the turbine powers [innovation standard deviations]; ``None``
        disables it. The fused direction is not gated (its sensors are already screened).
    max_gated_fraction
        If more than this fraction of the powers fail the gate at once, all are used (the
        state changed).
    farm_gate_sigma
        Farm-level gate of the powers [innovation standard deviations, RMS over the used
        turbines]: an update whose normalised innovation squared exceeds
        ``farm_gate_sigma**2 * k`` (k powers used) is down-weighted so that its NIS equals
        that threshold (see :mod:`~robustwf.estimation.robust_ukf`), so a spike on every
        turbine at once barely moves the state; ``None`` disables it. The threshold is far
        above the chi-square quantiles of a consistent filter (144 for nine turbines, where
        ``P(chi2_9 > 144) ~ 1e-25``) because the surrogate's mismatch to a plant inflates the
        NIS (median ~ 22 for nine turbines against the plant emulator).
    recovery_steps
        Consecutive down-weighted power updates after which the filter is taken to have lost
        the state (a real jump, or a state stuck where the powers carry no information, e.g.
        above rated or at a bound) and the wind speed is re-initialised from a fit of the
        current powers (the turbulence intensity from the prior, both with the prior's
        standard deviations); a down-weighted update while the mean sits at a bound counts as
        lost at once. ``None`` disables the recovery.
    direction_from_powers
        ``False`` (default): the direction is updated by the fused direction only; the powers
        then treat it as a "consider" state (its uncertainty widens their predictions, they do
        not move it; Schmidt-Kalman). The powers of an aligned farm are symmetric in the
        direction about the aligned one, so letting them move it can lock the filter onto the
        mirror image of the true direction (the paper's over-fitting warning). ``True``: one
        joint update, the powers inform the direction too (useful when yawed, or without
        direction sensors).
    persistent_direction_error
        ``True`` (default): the powers' noise covariance is enlarged by the part of their
        error that is quadratic in the direction error and persists from step to step
        (docs/theory, "Persistent direction error"); ``False``: that part is treated as white.
    alpha, beta, kappa
        Scaled sigma-point parameters [-].
    average_s, average_samples
        Update once per block of this duration [s] or sample count with the block's mean
        powers (R divided by the number of valid samples) and per-turbine mean directions.
        Default: every sample. A block is processed when the first sample past it arrives,
        when the yaw or pitch changes, or on ``flush``.
    yaw_frame
        ``"wind"`` (yaw is the misalignment [deg]) or ``"heading"`` (nacelle heading [deg]; the
        misalignment then follows each candidate direction).
    """

    power_std_W: float | tuple[float, ...] = 1.0e5
    weights: tuple[float, ...] | None = None
    random_walk_per_sqrt_s: tuple[float, float, float] = (0.02, 5.0e-4, 0.1)
    initial_state: tuple[float, float, float] | None = None
    initial_std: tuple[float, float, float] = (1.0, 0.03, 6.0)
    max_std: tuple[float, float, float] = (3.0, 0.1, 20.0)
    wind_speed_bounds: tuple[float, float] = (0.5, 30.0)
    ti_bounds: tuple[float, float] = (1.0e-3, 0.5)
    direction_std_deg: float | tuple[float, ...] | None = None
    direction_gate_sigma: float | None = 3.5
    direction_errors_white: bool = True
    fault_memory_samples: float | None = 30.0
    fault_gate_sigma: float = 4.0
    gate_sigma: float | None = 4.0
    max_gated_fraction: float = 0.5
    farm_gate_sigma: float | None = 4.0
    recovery_steps: int | None = 5
    direction_from_powers: bool = False
    persistent_direction_error: bool = True
    alpha: float = 1.0
    beta: float = 2.0
    kappa: float = 0.0
    average_s: float | None = None
    average_samples: int | None = None
    yaw_frame: str = "wind"

    def __post_init__(self) -> None:
        s = self._set
        s("power_std_W", _positive("power_std_W", self.power_std_W))
        s("weights", _positive_or_none("weights", self.weights))
        s("random_walk_per_sqrt_s", _vector3("random_walk_per_sqrt_s",
                                             self.random_walk_per_sqrt_s, 0.0, "left"))
        if self.initial_state is not None:
            s("initial_state", _vector3("initial_state", self.initial_state, None))
        s("initial_std", _vector3("initial_std", self.initial_std, 0.0))
        s("max_std", _vector3("max_std", self.max_std, 0.0))
        s("wind_speed_bounds", bounds_within("wind_speed_bounds", self.wind_speed_bounds,
                                             0.0, np.inf, "neither"))
        s("ti_bounds", bounds_within("ti_bounds", self.ti_bounds, 0.0, 1.0, "neither"))
        s("direction_std_deg", _positive_or_none("direction_std_deg", self.direction_std_deg))
        s("direction_gate_sigma", _gate("direction_gate_sigma", self.direction_gate_sigma))
        if self.fault_memory_samples is not None:
            s("fault_memory_samples", _number("fault_memory_samples", self.fault_memory_samples,
                                              1.0, "left"))
        s("fault_gate_sigma", _number("fault_gate_sigma", self.fault_gate_sigma, 0.0))
        s("gate_sigma", _gate("gate_sigma", self.gate_sigma))
        s("max_gated_fraction", _number("max_gated_fraction", self.max_gated_fraction))
        check_range("max_gated_fraction", self.max_gated_fraction, 0.0, 1.0)
        s("farm_gate_sigma", _gate("farm_gate_sigma", self.farm_gate_sigma))
        if self.farm_gate_sigma == 0.0:
            raise InputError("farm_gate_sigma", "a positive number or None", 0.0)
        if self.recovery_steps is not None:
            steps = self.recovery_steps
            if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 1:
                raise InputError("recovery_steps", "a positive integer or None", steps)
            s("recovery_steps", int(steps))
        for name in ("direction_errors_white", "direction_from_powers",
                     "persistent_direction_error"):
            s(name, _flag(name, getattr(self, name)))
        s("alpha", _number("alpha", self.alpha, 0.0))
        s("beta", _number("beta", self.beta))
        s("kappa", _number("kappa", self.kappa))
        average_s, average_samples = check_window(self.average_s, self.average_samples, None)
        s("average_s", average_s)
        s("average_samples", average_samples)
        s("yaw_frame", _yaw_frame(self.yaw_frame))


@dataclass(frozen=True)
class BatchSettings(_Settings):
    """Settings of :class:`~robustwf.estimation.batch.BatchEstimator`.

    Parameters
    ----------
    window_s, window_samples
        The window: a duration [s] (default ``None``: the case's ``estimation_window``, 300 s)
        or a sample count (the published code: 300). At most one.
    weights
        Per-turbine weights w_i [-], (T,) (default ``None``: the case's).
    wind_speed_bounds, ti_bounds
        Search bounds [m/s], [-] (default ``None``: the case's).
    power_std_W
        Standard deviation of one power sample of a weight-1 turbine [W]: the covariance is then
        absolute (``var_i = power_std_W**2 / (w_i n_i)``). Default ``None``: scaled by the
        residual variance (1e5 W assumed when there are no more turbines than parameters).
    direction_std_deg
        Per-turbine direction standard deviation [deg], scalar or (T,) (default ``None``: the
        case's, 6).
    direction_gate_sigma
        Sensor rejection gate of the direction fusion (``None`` keeps every sensor).
    direction_errors_white
        ``False`` (the paper): a turbine's window-mean direction keeps its ``sigma_i`` (the
        blade-load estimator's errors are correlated over a window), so the fused direction has
        ``sigma_i / sqrt(N_t)``. ``True``: errors independent from sample to sample, so a
        turbine's window mean of ``n_i`` samples has ``sigma_i / sqrt(n_i)``.
    prior_direction_deg, prior_direction_std_deg
        Direction used when none is measured [deg] (default ``None``: the case's nominal;
        6 deg).
    refit_interval_s
        ``update`` refits when this long [s] has passed since the last fit (0: every update;
        the paper re-estimated every 600 s; ``math.inf``: only the first update fits).
        ``estimate`` always refits when samples arrived since the last fit.
    relative_step
        Finite-difference step relative to the bound range [-], in (0, 0.1).
    max_nfev
        Function-evaluation budget of the least-squares solver.
    propagate_direction_uncertainty
        Add the direction's variance, through the fit's sensitivity ``d[I, U]/dphi``, to the
        covariance of ``[U, I]`` (and the cross terms with ``phi``).
    direction_step_deg
        Central finite-difference step for ``d[I, U]/dphi`` [deg], in (0, 5].
    yaw_frame
        ``"wind"`` or ``"heading"`` (see :class:`~robustwf.estimation.base.PowerModel`).
    inflow
        ``"uniform"`` (the paper): every turbine sees the fitted speed and the fused direction.
        ``"advected"``: each turbine sees its own window-mean inflow, estimated by
        :mod:`robustwf.estimation.advection` (Taylor's hypothesis at the last fitted speed): its
        speed relative to the front row's (``U`` is fitted for the front row) and its direction
        from all turbines' readings aligned by their delays; the yaw set-points are taken as
        relative to ``prior_direction_deg`` (the controller's convention), so each turbine's
        direction implies its misalignment. Needs a window (``window_s``), and the readings of
        every sample for the directions (the controller then passes them every step).
    fit_direction
        Fit a farm-wide direction offset jointly with ``[I, U]`` (``"advected"`` only), with
        the readings' direction as its Gaussian prior (std: the fused window mean's, see
        ``direction_error_tau_s``); the powers' scale is then the window means' standard error,
        from five block means of the window. Default ``False``.
    turbine_directions
        Where an ``"advected"`` fit takes each turbine's window-mean direction from:
        ``"advected"`` (default): all turbines' readings aligned by their delays into the
        farm's direction (:func:`~robustwf.estimation.advection.advected_directions`; the
        reading errors averaged over the turbines, each turbine's fixed offset lost);
        ``"own"``: its own readings alone (:func:`~robustwf.estimation.advection.
        own_directions`: its fixed offset kept, with its own reading error; what a farm with
        accurate per-turbine direction sensors would use).
    direction_error_tau_s
        Time scale [s] of each turbine's direction-reading error (an Ornstein-Uhlenbeck
        process): a window mean of readings then has the std of
        :func:`~robustwf.estimation.advection.window_mean_std`. ``None`` (default): errors fully
        correlated over the window (the paper's ``sigma_i``). Used by ``"advected"``.
    ti_drift_std
        With it, an ``"advected"`` fit takes the previous fit's turbulence intensity as a
        Gaussian prior, its variance grown by a random walk of this std per hour [-/sqrt(h)]
        (the ambient TI changes over hours; the paper's fit forgets every window). Default
        ``None``: no prior.
    wake_convection_factor
        Wake convection speed over the wind speed [-] of an ``"advected"`` fit: each turbine's
        power answers to the upstream set-points of ``dx / (c U)`` earlier (0.7: the about
        110 s per 5-D row at 8 m/s of the paper's LES, Doekemeijer et al. 2019).
    rotor_grid
        The surrogate's rotor grid, a spec of
        :func:`~robustwf.wake.rotor_grids.rotor_grid_from_spec` (``"cubature3"``: FLORIS's disc
        cubature); ``None`` (default): the solver's default grid.
    """

    window_s: float | None = None
    window_samples: int | None = None
    weights: tuple[float, ...] | None = None
    wind_speed_bounds: tuple[float, float] | None = None
    ti_bounds: tuple[float, float] | None = None
    power_std_W: float | None = None
    direction_std_deg: float | tuple[float, ...] | None = None
    direction_gate_sigma: float | None = 3.5
    direction_errors_white: bool = False
    prior_direction_deg: float | None = None
    prior_direction_std_deg: float = 6.0
    refit_interval_s: float = 0.0
    relative_step: float = 1e-4
    max_nfev: int = 100
    propagate_direction_uncertainty: bool = True
    direction_step_deg: float = 0.1
    yaw_frame: str = "wind"
    inflow: str = "uniform"
    fit_direction: bool = False
    direction_error_tau_s: float | None = None
    turbine_directions: str = "advected"
    ti_drift_std: float | None = None
    wake_convection_factor: float = 0.7
    rotor_grid: str | None = None

    def __post_init__(self) -> None:
        s = self._set
        window_s, window_samples = check_window(self.window_s, self.window_samples, None)
        if self.inflow not in BATCH_INFLOWS:
            raise InputError("inflow", f"one of {BATCH_INFLOWS}", self.inflow)
        if self.inflow == "advected" and window_samples is not None:
            raise InputError("window_samples", "None with inflow 'advected' (a duration, "
                             "window_s, aligns the rows' delays)", window_samples)
        s("fit_direction", _flag("fit_direction", self.fit_direction))
        if self.fit_direction and self.inflow != "advected":
            raise InputError("fit_direction", "False unless inflow is 'advected'",
                             self.fit_direction)
        if self.turbine_directions not in TURBINE_DIRECTIONS:
            raise InputError("turbine_directions", f"one of {TURBINE_DIRECTIONS}",
                             self.turbine_directions)
        if self.turbine_directions != "advected" and self.inflow != "advected":
            raise InputError("turbine_directions", "'advected' unless inflow is 'advected'",
                             self.turbine_directions)
        if self.direction_error_tau_s is not None:
            s("direction_error_tau_s", _number("direction_error_tau_s",
                                               self.direction_error_tau_s, 0.0))
        if self.ti_drift_std is not None:
            s("ti_drift_std", _number("ti_drift_std", self.ti_drift_std, 0.0, "left"))
        s("wake_convection_factor", _number("wake_convection_factor",
                                            self.wake_convection_factor, 0.0))
        if self.rotor_grid is not None:
            from robustwf.wake.rotor_grids import rotor_grid_from_spec

            rotor_grid_from_spec(self.rotor_grid)
        s("window_s", window_s)
        s("window_samples", window_samples)
        s("weights", _positive_or_none("weights", self.weights))
        if self.wind_speed_bounds is not None:
            s("wind_speed_bounds", batch_bounds("wind_speed_bounds", self.wind_speed_bounds))
        if self.ti_bounds is not None:
            s("ti_bounds", batch_bounds("ti_bounds", self.ti_bounds))
        if self.power_std_W is not None:
            s("power_std_W", _number("power_std_W", self.power_std_W, 0.0))
        s("direction_std_deg", _positive_or_none("direction_std_deg", self.direction_std_deg))
        s("direction_gate_sigma", _gate("direction_gate_sigma", self.direction_gate_sigma))
        if self.prior_direction_deg is not None:
            s("prior_direction_deg", _number("prior_direction_deg", self.prior_direction_deg))
        s("prior_direction_std_deg", _number("prior_direction_std_deg",
                                             self.prior_direction_std_deg, 0.0))
        refit = _number_or_inf("refit_interval_s", self.refit_interval_s)
        if not refit >= 0:
            raise InputError("refit_interval_s", "a non-negative duration [s]", refit)
        s("refit_interval_s", refit)
        s("relative_step", _number("relative_step", self.relative_step))
        check_range("relative_step", self.relative_step, 0.0, 0.1, closed="neither")
        if isinstance(self.max_nfev, bool) or int(self.max_nfev) != self.max_nfev \
                or self.max_nfev < 1:
            raise InputError("max_nfev", "a positive integer", self.max_nfev)
        s("max_nfev", int(self.max_nfev))
        s("propagate_direction_uncertainty", _flag("propagate_direction_uncertainty",
                                                   self.propagate_direction_uncertainty))
        s("direction_errors_white", _flag("direction_errors_white", self.direction_errors_white))
        s("direction_step_deg", _number("direction_step_deg", self.direction_step_deg))
        check_range("direction_step_deg", self.direction_step_deg, 0.0, 5.0, closed="right")
        s("yaw_frame", _yaw_frame(self.yaw_frame))


def batch_bounds(name: str, value: Any) -> tuple[float, float]:
    """The batch fit's search bounds: ``0 <= lo < hi``, and ``hi <= 1`` for the turbulence
    intensity.

    Parameters
    ----------
    name
        ``"wind_speed_bounds"`` [m/s] or ``"ti_bounds"`` [-].
    value
        The pair.

    Returns
    -------
    tuple
        ``(lo, hi)``.
    """
    return bounds_within(name, value, 0.0, 1.0 if name == "ti_bounds" else np.inf, "both")


@dataclass(frozen=True)
class WindDirectionSettings(_Settings):
    """Settings of :class:`~robustwf.estimation.wind_direction.WindDirectionEstimator`.

    Parameters
    ----------
    std_deg
        Per-turbine estimate standard deviation [deg], scalar or (T,) (default ``None``: the
        case's, 6).
    random_walk_deg_per_sqrt_s
        Random-walk intensity q [deg/sqrt(s)]: the prior variance grows by ``q**2 * dt``.
    gate_sigma, fault_memory_samples, fault_gate_sigma
        Sensor rejection (see :class:`~robustwf.estimation.wind_direction.WindDirectionFuser`).
    innovation_gate_sigma
        Reject a fused direction further than this many innovation standard deviations from the
        prediction; after ``max_consecutive_rejections`` rejections in a row the filter restarts
        at the fused direction (a real jump). ``None`` disables the gate.
    max_consecutive_rejections
        See ``innovation_gate_sigma``.
    initial_direction_deg, initial_std_deg
        Prior [deg]. Default: none, the filter starts at the first fused measurement with its
        standard deviation (combined with ``initial_std_deg`` when only that is given); a given
        direction without a standard deviation gets 10 deg.
    wind_speed_std_m_s, turbulence_intensity_std
        Prior standard deviations reported for the quantities not estimated [m/s], [-].
    """

    std_deg: float | tuple[float, ...] | None = None
    random_walk_deg_per_sqrt_s: float = 0.1
    gate_sigma: float | None = 3.5
    fault_memory_samples: float | None = 30.0
    fault_gate_sigma: float = 4.0
    innovation_gate_sigma: float | None = 6.0
    max_consecutive_rejections: int = 5
    initial_direction_deg: float | None = None
    initial_std_deg: float | None = None
    wind_speed_std_m_s: float = 1.0
    turbulence_intensity_std: float = 0.03

    def __post_init__(self) -> None:
        s = self._set
        s("std_deg", _positive_or_none("std_deg", self.std_deg))
        for name in ("random_walk_deg_per_sqrt_s", "wind_speed_std_m_s",
                     "turbulence_intensity_std"):
            s(name, _number(name, getattr(self, name), 0.0, "left"))
        s("gate_sigma", _gate("gate_sigma", self.gate_sigma))
        if self.fault_memory_samples is not None:
            s("fault_memory_samples", _number("fault_memory_samples", self.fault_memory_samples,
                                              1.0, "left"))
        s("fault_gate_sigma", _number("fault_gate_sigma", self.fault_gate_sigma, 0.0))
        s("innovation_gate_sigma", _gate("innovation_gate_sigma", self.innovation_gate_sigma))
        n = self.max_consecutive_rejections
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise InputError("max_consecutive_rejections", "an integer >= 1", n)
        s("max_consecutive_rejections", int(n))
        if self.initial_direction_deg is not None:
            s("initial_direction_deg", _number("initial_direction_deg",
                                               self.initial_direction_deg))
        if self.initial_std_deg is not None:
            s("initial_std_deg", _number("initial_std_deg", self.initial_std_deg, 0.0))
