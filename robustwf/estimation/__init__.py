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

import inspect
from typing import TYPE_CHECKING, Any

from robustwf.errors import InputError
from robustwf.estimation.base import AmbientEstimator, Measurement, PowerModel, estimator_overrides
from robustwf.estimation.batch import BatchEstimator
from robustwf.estimation.result import STATE_NAMES, STATE_UNITS, Estimate, HistoryRecorder
from robustwf.estimation.series import (
    check_series,
    feed_series,
    random_walk,
    read_series,
    synthetic_series,
)
from robustwf.estimation.ukf import RobustUKF, UKFEstimator, UpdateInfo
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
    "Estimate",
    "FusionResult",
    "HistoryRecorder",
    "Measurement",
    "PowerModel",
    "RobustUKF",
    "UKFEstimator",
    "UpdateInfo",
    "WindDirectionEstimator",
    "WindDirectionFuser",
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

    Settings come from the case's optional ``estimator`` section (``estimator: {ukf: {...}}``)
    and are overridden by ``settings``.

    Parameters
    ----------
    name
        ``"wind-direction"``, ``"ukf"`` or ``"batch"``.
    case
        The case.
    **settings
        Keyword settings of the estimator's class.
    """
    if name not in ESTIMATORS:
        raise InputError("estimator", f"one of {sorted(ESTIMATORS)}", name)
    merged = {**estimator_overrides(case, name), **settings}
    cls = ESTIMATORS[name]
    accepted = set(inspect.signature(cls.__init__).parameters) - {"self", "case"}
    unknown = set(merged) - accepted
    if unknown:
        raise InputError(f"estimator.{name}", f"settings among {sorted(accepted)}",
                         sorted(unknown))
    return cls(case, **merged)
