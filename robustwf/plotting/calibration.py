"""Figures of the calibration and validation (PNG), after the paper's Figs. "wake comparison at
5D", "validation: flow field", "validation: wake deficits" and "validation: power capture"."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from robustwf.plotting.common import new_figure
from robustwf.wake.params import WakeParams

__all__ = ["rmse_by_distance", "slice_comparison", "validation_figures"]


def slice_comparison(ds, param_sets: Mapping[str, WakeParams], path: str | Path,
                     case: str, x_D: float = 5.0, model: str = "bastankhah2016",
                     reference: str = "background") -> Path:
    """High-fidelity slice of one case beside the surrogate under each parameter set.

    The sampling points are marked (the paper's "wake comparison at 5D").

    Parameters
    ----------
    ds
        A slice dataset (:data:`~robustwf.hifi.schema.SLICES`).
    param_sets
        Parameter sets by label.
    path
        The image file to write.
    case
        The case label.
    x_D
        The slice distance [D].
    model
        The formulation's name.
    reference
        ``"background"`` or ``"uniform"``, as for
        :meth:`robustwf.calibration.SliceProblem.from_dataset`.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    from robustwf.calibration import SliceProblem
    from robustwf.wake.models import get_model, param_vector

    sub = ds.sel(case=[case], x_D=[x_D])
    problem = SliceProblem.from_dataset(sub, reference=reference)
    y, z = sub["y"].values, sub["z"].values
    shape = (y.size, z.size)
    panels = [("high fidelity (RANS AD)", problem.u_cn[0].reshape(shape))]
    m = get_model(model)
    for name, p in param_sets.items():
        u = problem.predict(m, param_vector(p)[None])[0, 0].reshape(shape)
        panels.append((f"surrogate, {name}", u))
    d = float(sub["rotor_diameter"].values[0])
    hub = float(sub["hub_height"].values[0])
    vmin = np.nanmin([np.nanmin(p[1]) for p in panels])
    vmax = np.nanmax([np.nanmax(p[1]) for p in panels])
    fig, axes = new_figure(len(panels), 1, figsize=(6.5, 2.2 * len(panels)), sharex=True)
    for ax, (title, u) in zip(np.atleast_1d(axes), panels, strict=False):
        im = ax.pcolormesh(y / d, (z - hub) / d, u.T, vmin=vmin, vmax=vmax, shading="auto",
                           cmap="viridis")
        ax.set_title(title, fontsize=9)
        ax.set_ylabel("(z - z_hub)/D")
        ax.set_aspect("equal")
        fig.colorbar(im, ax=ax, label="u [m/s]")
    yy, zz = np.meshgrid(y / d, (z - hub) / d)
    np.atleast_1d(axes)[0].plot(yy.ravel(), zz.ravel(), "k.", ms=1)
    np.atleast_1d(axes)[-1].set_xlabel("y/D")
    fig.suptitle(f"{case}, x = {x_D:g} D", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def rmse_by_distance(results: Mapping[str, Mapping[float, float]], path: str | Path) -> Path:
    """Bar chart of the RMS velocity error per slice distance for several parameter sets.

    Parameters
    ----------
    results
        RMS error [m/s] by slice distance [D], by parameter-set label.
    path
        The image file to write.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    names = list(results)
    dist = sorted({k for r in results.values() for k in r})
    fig, ax = new_figure(figsize=(6, 3.2))
    width = 0.8 / max(len(names), 1)
    for i, n in enumerate(names):
        ax.bar(np.arange(len(dist)) + i * width, [results[n].get(d, np.nan) for d in dist],
               width, label=n)
    ax.set_xticks(np.arange(len(dist)) + 0.4 - width / 2)
    ax.set_xticklabels([f"{d:g} D" for d in dist])
    ax.set_ylabel("RMS velocity error [m/s]")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def validation_figures(result, folder: str | Path, prefix: str = "validation") -> list[Path]:
    """Hub-height planes, wake profiles and per-turbine power of a validation; returns the PNG
    paths.

    Parameters
    ----------
    result
        A :class:`~robustwf.calibration.ValidationResult`.
    folder
        Folder of the images; created if missing.
    prefix
        Start of the image file names.
    """
    ds = result.dataset
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    names = [str(n) for n in ds["param_set"].values]
    x, y = ds["x"].values, ds["y"].values
    out = []
    panels = [("high fidelity (RANS AD)", ds["u_plane_hifi"].values)] + [
        (f"surrogate, {n}", ds["u_plane"].values[i]) for i, n in enumerate(names)]
    fig, axes = new_figure(len(panels), 1, figsize=(7.5, 2.6 * len(panels)), sharex=True)
    vmin = np.nanmin(panels[0][1])
    vmax = np.nanmax(panels[0][1])
    for ax, (title, u) in zip(np.atleast_1d(axes), panels, strict=False):
        im = ax.pcolormesh(x, y, u, vmin=vmin, vmax=vmax, shading="auto", cmap="viridis")
        ax.plot(ds["turbine_x"].values, ds["turbine_y"].values, "w|", ms=12)
        ax.set_title(title, fontsize=9)
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal")
        fig.colorbar(im, ax=ax, label="u [m/s]")
    np.atleast_1d(axes)[-1].set_xlabel("x [m]")
    fig.tight_layout()
    out.append(folder / f"{prefix}_flow.png")
    fig.savefig(out[-1], dpi=110)

    stations = [str(s) for s in ds["station"].values]
    n_col = 3
    n_row = int(np.ceil(len(stations) / n_col))
    fig, axes = new_figure(n_row, n_col, figsize=(10, 2.6 * n_row), sharey=True,
                             squeeze=False)
    for k, st in enumerate(stations):
        ax = axes[k // n_col, k % n_col]
        ax.plot(y, ds["u_profile_hifi"].values[k], "k-", lw=2, label="RANS AD")
        for i, n in enumerate(names):
            ax.plot(y, ds["u_profile"].values[i, k], "--", label=n)
        ax.set_title(f"{st} (x = {float(ds['station_x'].values[k]):.0f} m)", fontsize=8)
        ax.grid(alpha=0.3)
        ax.set_xlabel("y [m]")
    for ax in axes[:, 0]:
        ax.set_ylabel("u at hub height [m/s]")
    for k in range(len(stations), n_row * n_col):
        axes[k // n_col, k % n_col].set_visible(False)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    out.append(folder / f"{prefix}_wake_profiles.png")
    fig.savefig(out[-1], dpi=110)

    fig, ax = new_figure(figsize=(7, 3.2))
    t = ds["turbine"].values
    width = 0.8 / (len(names) + 1)
    ax.bar(t, ds["power_hifi"].values / 1e6, width, color="k", label="RANS AD")
    for i, n in enumerate(names):
        ax.bar(t + (i + 1) * width, ds["power"].values[i] / 1e6, width, label=n)
    ax.set_xticks(t + 0.4 - width / 2)
    labels = [f"T{i + 1}\n{g:+.0f}°" for i, g in zip(t, ds["yaw"].values, strict=True)]
    ax.set_xticklabels(labels, fontsize=8)
    ax.set_ylabel("power [MW]")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    out.append(folder / f"{prefix}_power.png")
    fig.savefig(out[-1], dpi=110)
    return out
