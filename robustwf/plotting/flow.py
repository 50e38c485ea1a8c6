"""Figures of flow fields: a hub-height plane of wind speed."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from robustwf.plotting.common import new_figure

if TYPE_CHECKING:
    import xarray as xr

    from robustwf.farm import Farm

__all__ = ["plot_flow_field"]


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
