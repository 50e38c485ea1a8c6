"""Figures: closed-loop time series, hub-height flow fields and cross-stream slices.

Every function draws on a new figure with the non-interactive Agg backend, saves it to ``path``
(PNG) and returns the path.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import xarray as xr

if TYPE_CHECKING:
    from robustwf.closed_loop import ClosedLoopRun
    from robustwf.farm import Farm

__all__ = [
    "moving_average",
    "new_figure",
    "plot_closed_loop",
    "plot_farm_power",
    "plot_flow_field",
]


def new_figure(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float] | None = None,
               **subplot_kw: Any) -> tuple[Any, Any]:
    """A figure and its axes, detached from pyplot.

    The figure is a plain :class:`matplotlib.figure.Figure`: making it neither switches
    matplotlib's backend nor registers it with pyplot, so it leaves a notebook's inline figures
    alone and needs no closing; ``fig.savefig`` writes it and a notebook displays it.

    Parameters
    ----------
    nrows, ncols
        Grid of axes.
    figsize
        Size [inch] (width, height).
    **subplot_kw
        Passed to :meth:`matplotlib.figure.Figure.subplots` (``sharex``, ``sharey``, ...).

    Returns
    -------
    tuple
        The figure and its axes (one, or an array as from ``subplots``).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **subplot_kw)


def moving_average(values: np.ndarray, dt_s: float, half_window_s: float = 50.0) -> np.ndarray:
    """Centred (non-causal) moving average along axis 0, as in the paper's power figure.

    Parameters
    ----------
    values
        Samples over time (axis 0), any further axes.
    dt_s
        Sample interval [s].
    half_window_s
        Half-width of the window [s]: the paper averages 50 s past and future.
    """
    n = max(int(round(half_window_s / dt_s)), 0)
    if n == 0:
        return np.asarray(values, dtype=float)
    kernel = np.ones(2 * n + 1)
    arr = np.asarray(values, dtype=float)
    flat = arr.reshape(arr.shape[0], -1)
    num = np.stack([np.convolve(c, kernel, mode="same") for c in flat.T], axis=1)
    den = np.convolve(np.ones(arr.shape[0]), kernel, mode="same")[:, None]
    return (num / den).reshape(arr.shape)


def plot_closed_loop(
    run: ClosedLoopRun, path: str | Path, greedy: ClosedLoopRun | None = None
) -> Path:
    """The paper's power figure for one run: turbine power, yaw and farm power over time.

    Parameters
    ----------
    run
        The closed-loop run.
    path
        The image file to write.
    greedy
        A greedy run on the same inflow, drawn in the farm-power panel for comparison.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    ds = run.plant
    t = ds["time"].values
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    p = moving_average(ds["true_power_W"].values, dt) / 1e6
    fig, axes = new_figure(3, 1, figsize=(9, 9), sharex=True)
    for i in range(p.shape[1]):
        axes[0].plot(t, p[:, i], lw=1.0, label=f"T{i + 1}")
    axes[0].set_ylabel("turbine power [MW]\n(50 s centred mean)")
    axes[0].legend(ncol=5, fontsize=7)
    for i in range(p.shape[1]):
        axes[1].plot(t, ds["yaw_deg"].values[:, i], lw=1.0)
    axes[1].set_ylabel("yaw misalignment [deg]")
    axes[2].plot(t, p.sum(axis=1), label=run.variant, color="C3")
    if greedy is not None and greedy is not run:
        pg = moving_average(greedy.plant["true_power_W"].values, dt).sum(axis=1) / 1e6
        axes[2].plot(greedy.plant["time"].values, pg, label="greedy", color="0.4")
    axes[2].set_ylabel("farm power [MW]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend()
    for upd in run.updates:
        for ax in axes:
            ax.axvline(upd.time_s, color="0.8", lw=0.8, zorder=0)
    plant = run.plant.attrs.get("plant", "emulator")
    fig.suptitle(f"closed loop on the {plant} plant: {run.variant}")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path


def plot_farm_power(runs: dict[str, ClosedLoopRun], path: str | Path) -> Path:
    """Farm power of several runs (50 s centred mean) [MW] over time.

    Parameters
    ----------
    runs
        Closed-loop runs by label.
    path
        The image file to write.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    fig, ax = new_figure(figsize=(9, 4))
    for name, run in runs.items():
        t = run.plant["time"].values
        dt = float(t[1] - t[0]) if t.size > 1 else 1.0
        ax.plot(
            t, moving_average(run.plant["true_power_W"].values, dt).sum(axis=1) / 1e6, label=name
        )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("farm power [MW] (50 s centred mean)")
    ax.legend()
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path


def plot_flow_field(
    field: xr.DataArray, path: str | Path, farm: Farm | None = None, title: str = ""
) -> Path:
    """A hub-height plane of wind speed [m/s] as a colour map.

    Parameters
    ----------
    field
        The plane, dims (y, x) or (scenario, y, x) of which the first scenario is drawn, as
        :func:`robustwf.flowfield.hub_plane` returns.
    path
        The image file to write.
    farm
        A layout whose turbines are marked and numbered.
    title
        Title of the figure.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    da = field.isel(scenario=0) if "scenario" in field.dims else field
    fig, ax = new_figure(figsize=(9, 4.5))
    mesh = ax.pcolormesh(da["x"].values, da["y"].values, da.values, shading="auto", cmap="coolwarm")
    fig.colorbar(
        mesh, ax=ax, label=f"{da.attrs.get('long_name', 'u')} [{da.attrs.get('units', '')}]"
    )
    if farm is not None:
        ax.plot(farm.x, farm.y, "k|", ms=12, mew=2)
        for i, (x, y) in enumerate(zip(farm.x, farm.y, strict=False)):
            ax.annotate(f"T{i + 1}", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path
