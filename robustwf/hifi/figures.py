"""Deprecated alias of :mod:`robustwf.plotting.calibration`, where the calibration and validation
figures now live (kept for old imports; import :mod:`robustwf.plotting` instead)."""

from robustwf.plotting.calibration import rmse_by_distance, slice_comparison, validation_figures

__all__ = ["rmse_by_distance", "slice_comparison", "validation_figures"]
