"""Online estimation of the ambient state ``Xi = [U, I, phi]`` (free-stream wind speed [m/s],
turbulence intensity [-], wind direction [deg]).

Three estimators share one interface (:class:`AmbientEstimator`) and one result type
(:class:`Estimate`):

``"wind-direction"`` :class:`WindDirectionEstimator`
    Fusion of per-turbine direction estimates (circular, outlier-rejecting) tracked by a
    random-walk Kalman filter.
``"ukf"`` :class:`UKFEstimator`
    Unscented Kalman filter over ``[U, I, phi]`` with turbine powers (and the fused direction)
    as measurements.
``"batch"`` :class:`BatchEstimator`
    The 2019 tutorial's window-mean, bounded weighted least-squares fit of ``[I, U]``.

Typical use by a controller::

    from robustwf.cases import load_case
    from robustwf.estimation import make_estimator

    case = load_case("acc2019")
    estimator = make_estimator("ukf", case)
    for t, powers, yaw, directions in stream:
        estimate = estimator.update(t, powers, yaw, wind_directions_deg=directions)
    estimate.mean, estimate.covariance  # [U, I, phi], (3, 3)
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from robustwf.errors import ConfigError, InputError
from robustwf.estimation.base import AmbientEstimator, Measurement, PowerModel, estimator_overrides
from robustwf.estimation.batch import BatchEstimator
from robustwf.estimation.result import STATE_NAMES, STATE_UNITS, Estimate, HistoryRecorder
from robustwf.estimation.robust_ukf import RobustUKF, UpdateInfo
from robustwf.estimation.series import (
    check_series,
    feed_series,
    random_walk,
    read_series,
    synthetic_series,
)
from robustwf.estimation.settings import BatchSettings, UKFSettings, WindDirectionSettings
from robustwf.estimation.ukf import UKFEstimator
from robustwf.estimation.wind_direction import (
    FusionResult,
    WindDirectionEstimator,
    WindDirectionFuser,
    circular_mean,
    circular_median,
    fuse_wind_directions,
)

if TYPE_CHECKING:
    from robustwf.cases import Case

__all__ = [
    "ESTIMATORS",
    "STATE_NAMES",
    "STATE_UNITS",
    "AmbientEstimator",
    "BatchEstimator",
    "BatchSettings",
    "Estimate",
    "FusionResult",
    "HistoryRecorder",
    "Measurement",
    "PowerModel",
    "RobustUKF",
    "UKFEstimator",
    "UKFSettings",
    "UpdateInfo",
    "WindDirectionEstimator",
    "WindDirectionFuser",
    "WindDirectionSettings",
    "check_series",
    "circular_mean",
    "circular_median",
    "feed_series",
    "fuse_wind_directions",
    "make_estimator",
    "random_walk",
    "read_series",
    "synthetic_series",
]

#: the registered estimators, by name
ESTIMATORS: dict[str, type] = {
    WindDirectionEstimator.name: WindDirectionEstimator,
    UKFEstimator.name: UKFEstimator,
    BatchEstimator.name: BatchEstimator,
}


def make_estimator(name: str, case: Case, **settings: Any) -> AmbientEstimator:
    """Build a registered estimator for ``case``.

    Settings come from the case's optional ``estimator`` section (``estimator: {ukf: {...}}``,
    checked as :class:`~robustwf.errors.ConfigError` naming the case key) and are overridden by
    ``settings``; both become the estimator's settings object (``settings_class``), so an
    unknown name is rejected, naming it.

    Parameters
    ----------
    name
        ``"wind-direction"``, ``"ukf"`` or ``"batch"``.
    case
        The case.
    **settings
        Settings of the estimator's settings class (:class:`UKFSettings`,
        :class:`BatchSettings`, :class:`WindDirectionSettings`).

    Returns
    -------
    AmbientEstimator
        The estimator, at its prior.
    """
    if name not in ESTIMATORS:
        raise InputError("estimator", f"one of {sorted(ESTIMATORS)}", name)
    cls = ESTIMATORS[name]
    from_case = cls.settings_class.from_mapping(estimator_overrides(case, name),
                                                f"case.estimator.{name}", ConfigError)
    return cls(case, from_case.replace(f"estimator.{name}", **settings))
