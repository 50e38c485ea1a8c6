"""Figures of wake-steering lookup tables: yaw versus direction, AEP gain per direction."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from robustwf.plotting.common import new_figure

if TYPE_CHECKING:
    from robustwf.lut import YawTable

__all__ = ["plot_yaw_table", "plot_gain_by_direction"]


def plot_yaw_table(table: YawTable, path: str | Path, speed_index: int = 0, ti_index: int = 0,
                   title: str = "") -> Path:
    """Yaw [deg] versus wind direction [deg], one line per turbine, at one speed and TI.

    Parameters
    ----------
    table
        The table.
    path
        The image file to write.
    speed_index, ti_index
        Which grid speed and TI to draw.
    title
        Title (default: the speed and TI).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    yaw = table.values[:, speed_index, ti_index, :]
    fig, ax = new_figure(figsize=(9, 4))
    for t in range(table.n_turbines):
        ax.plot(table.wind_direction, yaw[:, t], lw=1.2, label=f"T{t + 1}")
    ax.axhline(0.0, color="k", lw=0.5)
    if table.wind_direction.size > 1:
        ax.set_xlim(table.wind_direction[0], table.wind_direction[-1])
    ax.set_xlabel("wind direction [deg]")
    ax.set_ylabel("yaw misalignment [deg]")
    ax.set_title(title or f"{table.wind_speed[speed_index]:g} m/s, "
                          f"TI {table.turbulence_intensity[ti_index]:g}")
    ax.legend(ncol=min(table.n_turbines, 9), fontsize=7, loc="upper right")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path


def plot_gain_by_direction(results: dict[str, dict[str, np.ndarray]], path: str | Path,
                           title: str = "AEP gain per wind direction") -> Path:
    """AEP gain [%] per wind direction [deg], one line per labelled result.

    Parameters
    ----------
    results
        Label -> :meth:`robustwf.aep.AEPResult.by_direction` (``wind_direction``, ``gain``).
    path
        The image file to write.
    title
        Title.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    fig, ax = new_figure(figsize=(9, 4))
    for label, per in results.items():
        ax.plot(per["wind_direction"], 100.0 * np.asarray(per["gain"]), marker=".", label=label)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("wind direction [deg]")
    ax.set_ylabel("AEP gain [%]")
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path
