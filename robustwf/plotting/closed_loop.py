"""Figures of closed-loop runs: turbine power, yaw and farm power over time."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from robustwf.plotting.common import moving_average, new_figure

if TYPE_CHECKING:
    from robustwf.closed_loop import ClosedLoopRun

__all__ = ["plot_closed_loop", "plot_farm_power"]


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
    # fixed margins [inch] for these labels: tight_layout would draw the figure twice
    _margins(fig, left=1.0, right=0.2, bottom=0.6, top=0.55, hspace=0.08)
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
    _margins(fig, left=0.8, right=0.2, bottom=0.6, top=0.2)
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path


def _margins(fig, *, left: float, right: float, bottom: float, top: float,
             hspace: float = 0.2) -> None:
    """Set the subplot margins of ``fig`` in inches (``hspace`` as a fraction of the mean
    axes height, as :meth:`matplotlib.figure.Figure.subplots_adjust` takes it)."""
    width, height = fig.get_size_inches()
    fig.subplots_adjust(left=left / width, right=1.0 - right / width, bottom=bottom / height,
                        top=1.0 - top / height, hspace=hspace)
