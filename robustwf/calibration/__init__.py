"""Offline calibration of the wake parameters against high-fidelity data, and validation.

One job per module:

- :mod:`robustwf.calibration.slices` -- :class:`SliceProblem`, high-fidelity slices flattened
  for the surrogate (and how the surrogate's inflow is formed);
- :mod:`robustwf.calibration.fit` -- :func:`calibrate` (differential evolution and a
  least-squares polish, batched over the population) and :class:`CalibrationResult`;
- :mod:`robustwf.calibration.synthetic` -- :func:`synthetic_slices`, data made by the surrogate
  itself for identifiability tests;
- :mod:`robustwf.calibration.validation` -- :func:`validate_farm` against a farm flow;
- :mod:`robustwf.calibration.common` -- the progress callback they share.

Their figures are in :mod:`robustwf.plotting.calibration`.
"""

from robustwf.calibration.common import Progress, no_progress
from robustwf.calibration.fit import (
    CALIBRATED_NAMES,
    CalibrationResult,
    calibrate,
    default_bounds,
)
from robustwf.calibration.slices import SliceProblem
from robustwf.calibration.synthetic import synthetic_slices
from robustwf.calibration.validation import ValidationResult, validate_farm

__all__ = [
    "CALIBRATED_NAMES",
    "CalibrationResult",
    "Progress",
    "SliceProblem",
    "ValidationResult",
    "calibrate",
    "default_bounds",
    "no_progress",
    "synthetic_slices",
    "validate_farm",
]
