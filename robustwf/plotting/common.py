"""What every figure shares: a detached figure, and the centred moving average of time series."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["moving_average", "new_figure", "warm_up"]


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


def warm_up() -> None:
    """Import matplotlib's figure and Agg canvas and draw a small figure with text into memory.

    It loads the font cache, the fonts and the renderer, so that a process forked afterwards (a
    figure child of the plant pool, :meth:`robustwf.plant.pool.PlantPool.prepare`) draws its
    first figure without paying them; nothing is written.
    """
    import io

    fig, ax = new_figure(figsize=(2, 2))
    ax.plot([0.0, 1.0], [0.0, 1.0], label="T1")
    ax.legend(fontsize=7)
    ax.set_xlabel("time [s]")
    fig.suptitle("warm-up")
    fig.tight_layout()
    fig.savefig(io.BytesIO(), format="png", dpi=30)
