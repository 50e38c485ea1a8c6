"""Wind farm layouts: turbine positions and the turbine type, and windIO ``wind_farm`` files."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from robustwf.errors import ConfigError, check_range, read_yaml
from robustwf.turbine import Turbine, nrel5mw

__all__ = ["COLOCATED_D", "MAX_COORDINATE_M", "Farm", "load_windio_farm"]


@dataclass(frozen=True)
class Farm:
    """Turbine positions [m] (x east, y north) and one turbine type.

    Parameters
    ----------
    x, y
        Turbine coordinates [m], shape (T,).
    turbine
        The turbine type of every turbine.
    name
        Identifier.
    allow_close
        Accept turbines closer than one rotor diameter, whose rotors would sweep into each
        other as they yaw (default, for studies of the near wake); ``False`` refuses such a
        layout, as the loaders of user layouts (case and windIO files, the command line) do.
        Turbines closer than :data:`COLOCATED_D` diameters, two rotors on one spot, are refused
        either way.
    """

    x: np.ndarray
    y: np.ndarray
    turbine: Turbine = field(default_factory=nrel5mw)
    name: str = "farm"
    allow_close: bool = True

    def __post_init__(self) -> None:
        x = np.atleast_1d(np.asarray(self.x, dtype=float))
        y = np.atleast_1d(np.asarray(self.y, dtype=float))
        if x.ndim != 1 or x.shape != y.shape or x.size == 0:
            raise ConfigError(
                "farm.x/farm.y",
                "two 1-D coordinate lists of equal, non-zero length",
                (x.shape, y.shape),
            )
        check_range("farm.x/farm.y", (x, y), -MAX_COORDINATE_M, MAX_COORDINATE_M,
                    error=ConfigError, unit="m")
        d = float(self.turbine.rotor_diameter)
        _check_spacing(x, y, COLOCATED_D * d if self.allow_close else d)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)

    @property
    def n_turbines(self) -> int:
        """Number of turbines T."""
        return int(self.x.size)

    @classmethod
    def grid(
        cls,
        n_rows: int,
        n_cols: int,
        spacing_x: float,
        spacing_y: float,
        turbine: Turbine | None = None,
        name: str = "grid",
    ) -> Farm:
        """A rectangular layout; turbines are numbered column by column.

        Parameters
        ----------
        n_rows
            Turbines per column, along y.
        n_cols
            Columns along x (downstream for wind from 270 deg).
        spacing_x, spacing_y
            Distances between columns and between rows [m].
        turbine
            The turbine type; ``None`` is the NREL 5-MW.
        name
            Identifier.
        """
        xs, ys = np.meshgrid(
            np.arange(n_cols) * spacing_x, np.arange(n_rows) * spacing_y, indexing="xy"
        )
        return cls(x=xs.T.ravel(), y=ys.T.ravel(), turbine=turbine or nrel5mw(), name=name)

    def with_turbine(self, turbine: Turbine) -> Farm:
        """The same layout with another turbine type.

        Parameters
        ----------
        turbine
            The new turbine type.
        """
        return Farm(self.x, self.y, turbine, self.name, self.allow_close)


#: largest absolute coordinate [m]: the Earth's circumference (UTM coordinates are below 10^7 m)
MAX_COORDINATE_M = 4.0e7

#: turbines closer than this many rotor diameters stand on one spot: refused by every Farm
COLOCATED_D = 1e-3

#: above this many turbines the closest pair is found with a k-d tree, not all pairs
_ALL_PAIRS_MAX = 1000


def _check_spacing(x: np.ndarray, y: np.ndarray, spacing: float) -> None:
    """``ConfigError`` if two turbines at ``x``, ``y`` [m] are closer than ``spacing`` [m]."""
    if x.size < 2:
        return
    if x.size <= _ALL_PAIRS_MAX:
        d = np.hypot(x[:, None] - x[None, :], y[:, None] - y[None, :])
        d[np.diag_indices(x.size)] = np.inf
        i, j = np.unravel_index(int(np.argmin(d)), d.shape)
        closest = float(d[i, j])
    else:
        from scipy.spatial import cKDTree

        dist, idx = cKDTree(np.c_[x, y]).query(np.c_[x, y], k=2)
        i = int(np.argmin(dist[:, 1]))
        j, closest = int(idx[i, 1]), float(dist[i, 1])
    if closest < spacing:
        i, j = sorted((int(i), int(j)))
        raise ConfigError(
            "farm.x/farm.y",
            f"turbines at least {spacing:g} m apart (closer rotors overlap)",
            f"turbines {i} and {j} at {closest:.6g} m",
        )


def load_windio_farm(source: str | Path | dict, turbine: Turbine | None = None,
                     allow_close: bool = False) -> Farm:
    """Load a layout from a windIO ``wind_farm`` YAML file or mapping.

    Reads ``layouts.coordinates.x``/``y`` (or ``layouts`` as a list of such), optional
    ``name`` and ``turbines`` (a windIO turbine mapping, loaded with
    :func:`robustwf.turbine.load_windio_turbine`). Unknown keys raise :class:`ConfigError`.

    Parameters
    ----------
    source
        Path of the YAML file, or its content as a mapping.
    turbine
        The turbine type, overriding the file's ``turbines``; without either it is the
        NREL 5-MW.
    allow_close
        Accept turbines closer than one rotor diameter (see :class:`Farm`).
    """
    from robustwf.turbine import load_windio_turbine

    if isinstance(source, dict):
        data: Any = source
    else:
        data = read_yaml(source, "wind_farm")
    if not isinstance(data, dict):
        raise ConfigError("wind_farm", "a mapping", type(data).__name__)
    known = {
        "name",
        "layouts",
        "turbines",
        "electrical_substations",
        "electrical_collection_array",
        "foundations",
    }
    unknown = set(data) - known
    if unknown:
        raise ConfigError("wind_farm", f"keys among {sorted(known)}", sorted(unknown))
    if "layouts" not in data:
        raise ConfigError("wind_farm.layouts", "a layout with coordinates (missing)", sorted(data))
    layout = data["layouts"]
    if isinstance(layout, list):
        if not layout:
            raise ConfigError("wind_farm.layouts", "at least one layout", layout)
        layout = layout[0]
    if not isinstance(layout, dict) or "coordinates" not in layout:
        raise ConfigError("wind_farm.layouts.coordinates", "a mapping with x and y", layout)
    coords = layout["coordinates"]
    if not isinstance(coords, dict):
        raise ConfigError("wind_farm.layouts.coordinates", "a mapping with x and y", coords)
    for key in ("x", "y"):
        if key not in coords:
            raise ConfigError(
                f"wind_farm.layouts.coordinates.{key}",
                "a list of numbers (missing)",
                sorted(coords),
            )
    unknown = set(coords) - {"x", "y"}
    if unknown:
        raise ConfigError("wind_farm.layouts.coordinates", "only x and y", sorted(unknown))
    if turbine is None:
        turbine = load_windio_turbine(data["turbines"]) if "turbines" in data else nrel5mw()
    return Farm(
        x=_floats(coords["x"], "x"),
        y=_floats(coords["y"], "y"),
        turbine=turbine,
        name=str(data.get("name", "windio")),
        allow_close=allow_close,
    )


def _floats(values: ArrayLike, name: str) -> np.ndarray:
    try:
        return np.asarray(values, dtype=float)
    except (TypeError, ValueError) as err:
        raise ConfigError(
            f"wind_farm.layouts.coordinates.{name}", "a list of numbers", values
        ) from err
