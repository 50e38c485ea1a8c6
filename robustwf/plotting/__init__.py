"""Figures: closed-loop time series, hub-height flow fields, calibration and validation.

Every function draws on a new figure detached from pyplot (:func:`new_figure`), saves it to
``path`` (PNG) and returns the path.

- :mod:`robustwf.plotting.common` -- :func:`new_figure` and :func:`moving_average`;
- :mod:`robustwf.plotting.closed_loop` -- power, yaw and farm power of closed-loop runs;
- :mod:`robustwf.plotting.flow` -- hub-height planes;
- :mod:`robustwf.plotting.calibration` -- slices beside the surrogate, RMS error per distance
  and the validation figures.
"""

from robustwf.plotting.calibration import rmse_by_distance, slice_comparison, validation_figures
from robustwf.plotting.closed_loop import plot_closed_loop, plot_farm_power
from robustwf.plotting.common import moving_average, new_figure
from robustwf.plotting.flow import plot_flow_field

__all__ = [
    "moving_average",
    "new_figure",
    "plot_closed_loop",
    "plot_farm_power",
    "plot_flow_field",
    "rmse_by_distance",
    "slice_comparison",
    "validation_figures",
]
