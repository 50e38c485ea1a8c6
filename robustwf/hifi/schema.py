"""Dataset schemas of high-fidelity data: flow slices, turbine time series, farm flow fields.

Each schema names its dimensions and variables with CF-style ``units`` and ``long_name``
attributes. :func:`validate` checks a dataset against a schema and raises
:class:`~robustwf.errors.DataError` naming the first missing or malformed variable;
:func:`save` writes NetCDF atomically (a temporary file in the same folder, then
``os.replace``) so that a partial file never looks complete; :func:`load` opens and validates.

Schemas
-------
``slices`` (:data:`SLICES`)
    Time-averaged single-turbine flow slices. Dims ``case``, ``x_D`` (downstream distance in
    rotor diameters, 3, 5, 7, 10 by default), ``y`` (lateral offset from the rotor centre [m])
    and ``z`` (height above ground [m]). Required: ``u`` (case, x_D, y, z) [m/s]; optional
    ``u_background`` (the same points without the turbine), ``v``, ``w`` [m/s], ``tke``
    [m^2/s^2], ``blockage_factor`` (case, x_D) [-]. Per-case coordinates ``yaw`` [deg,
    surrogate sign], ``pitch`` [deg], ``inflow`` (inflow type), ``wind_speed`` (U_inf at hub
    height) [m/s],
    ``turbulence_intensity`` [-], ``rotor_diameter`` [m], ``hub_height`` [m].
``timeseries`` (:data:`TIMESERIES`)
    Turbine time series. Dims ``time`` [s] and ``turbine``. Variables (each optional, at least
    one present): ``power`` (generator) and ``power_rotor`` [W], ``torque_rotor`` and
    ``torque_generator`` [N m], ``thrust`` [N], ``rotor_speed`` [rpm], ``azimuth`` [deg],
    ``yaw`` [deg, surrogate sign], ``nacelle_heading`` [deg, compass], ``pitch`` [deg],
    ``rotor_wind_speed`` [m/s].
``farm_flow`` (:data:`FARM_FLOW`)
    Farm flow fields on a horizontal plane. Dims ``y``, ``x`` [m] (farm frame) and
    ``turbine``. Required ``u`` (y, x) [m/s]; optional ``u_background`` (y, x), ``v`` (y, x)
    ``blockage_factor`` (x) and per turbine ``turbine_x``, ``turbine_y`` [m], ``yaw``,
    ``pitch`` [deg], ``power`` [W], ``rotor_wind_speed`` [m/s], ``thrust_coefficient`` [-].
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from robustwf.errors import DataError
from robustwf.io import write_netcdf

__all__ = [
    "FARM_FLOW",
    "SCHEMAS",
    "SLICES",
    "TIMESERIES",
    "Schema",
    "VariableSpec",
    "apply_schema",
    "case_settings",
    "load",
    "save",
    "validate",
]


@dataclass(frozen=True)
class VariableSpec:
    """One variable or coordinate of a schema.

    Parameters
    ----------
    name
        Variable name.
    dims
        Its dimensions, in order.
    units
        CF ``units`` string (``"1"`` for dimensionless, ``""`` for labels).
    long_name
        CF ``long_name``.
    required
        Whether a dataset of the schema must hold it.
    """

    name: str
    dims: tuple[str, ...]
    units: str
    long_name: str
    required: bool = False


@dataclass(frozen=True)
class Schema:
    """A named set of dimensions, variables and coordinates.

    Parameters
    ----------
    name
        Schema id, stored in the ``robustwf_schema`` attribute.
    dims
        The dimensions every dataset of the schema has.
    variables
        Data variables.
    coords
        Coordinates.
    min_variables
        How many of the data variables must be present at least.
    """

    name: str
    dims: tuple[str, ...]
    variables: tuple[VariableSpec, ...]
    coords: tuple[VariableSpec, ...]
    min_variables: int = 1

    def spec(self, name: str) -> VariableSpec | None:
        """The specification of a variable or coordinate, or ``None``.

        Parameters
        ----------
        name
            The variable or coordinate.
        """
        for item in self.variables + self.coords:
            if item.name == name:
                return item
        return None


def _v(name: str, dims: tuple[str, ...], units: str, long_name: str,
       required: bool = False) -> VariableSpec:
    return VariableSpec(name, dims, units, long_name, required)


_SLICE_DIMS = ("case", "x_D", "y", "z")

SLICES = Schema(
    name="robustwf.hifi.slices/1",
    dims=_SLICE_DIMS,
    variables=(
        _v("u", _SLICE_DIMS, "m/s", "time-averaged streamwise velocity", True),
        _v("u_background", _SLICE_DIMS, "m/s",
           "time-averaged streamwise velocity of the turbine-free inflow"),
        _v("v", _SLICE_DIMS, "m/s", "time-averaged lateral velocity"),
        _v("w", _SLICE_DIMS, "m/s", "time-averaged vertical velocity"),
        _v("tke", _SLICE_DIMS, "m2/s2", "turbulent kinetic energy"),
        _v("blockage_factor", ("case", "x_D"), "1",
           "confinement (blockage) speed-up: median of u / u_background beside the wake"),
    ),
    coords=(
        _v("case", ("case",), "", "flow case label", True),
        _v("x_D", ("x_D",), "1", "downstream distance from the rotor in rotor diameters", True),
        _v("y", ("y",), "m", "lateral offset from the rotor centre", True),
        _v("z", ("z",), "m", "height above ground", True),
        _v("yaw", ("case",), "deg", "yaw misalignment (surrogate/FLORIS sign)", True),
        _v("pitch", ("case",), "deg", "collective blade pitch", True),
        _v("inflow", ("case",), "", "inflow type", True),
        _v("wind_speed", ("case",), "m/s", "free-stream wind speed at hub height", True),
        _v("turbulence_intensity", ("case",), "1",
           "ambient turbulence intensity at hub height", True),
        _v("rotor_diameter", ("case",), "m", "rotor diameter", True),
        _v("hub_height", ("case",), "m", "hub height", True),
        _v("thrust_coefficient", ("case",), "1", "thrust coefficient of the aligned rotor"),
    ),
)

_TS = ("time", "turbine")

TIMESERIES = Schema(
    name="robustwf.hifi.timeseries/1",
    dims=_TS,
    variables=(
        _v("power", _TS, "W", "generator power"),
        _v("power_rotor", _TS, "W", "aerodynamic rotor power"),
        _v("torque_rotor", _TS, "N m", "aerodynamic rotor torque"),
        _v("torque_generator", _TS, "N m", "generator torque"),
        _v("thrust", _TS, "N", "rotor thrust"),
        _v("rotor_speed", _TS, "rpm", "rotor rotation rate"),
        _v("rotor_speed_filtered", _TS, "rpm", "filtered rotor rotation rate"),
        _v("azimuth", _TS, "deg", "blade 1 azimuth angle"),
        _v("yaw", _TS, "deg", "yaw misalignment (surrogate/FLORIS sign)"),
        _v("nacelle_heading", _TS, "deg", "nacelle heading (compass, clockwise from north)"),
        _v("pitch", _TS, "deg", "collective blade pitch"),
        _v("rotor_wind_speed", _TS, "m/s", "rotor-effective wind speed"),
    ),
    coords=(
        _v("time", ("time",), "s", "simulation time", True),
        _v("turbine", ("turbine",), "1", "turbine index", True),
    ),
)

_PLANE = ("y", "x")

FARM_FLOW = Schema(
    name="robustwf.hifi.farm_flow/1",
    dims=("y", "x"),
    variables=(
        _v("u", _PLANE, "m/s", "time-averaged streamwise velocity", True),
        _v("u_background", _PLANE, "m/s",
           "time-averaged streamwise velocity of the turbine-free inflow"),
        _v("v", _PLANE, "m/s", "time-averaged lateral velocity"),
        _v("blockage_factor", ("x",), "1",
           "confinement (blockage) speed-up: median of u / u_background beside the wakes"),
        _v("turbine_x", ("turbine",), "m", "turbine x position"),
        _v("turbine_y", ("turbine",), "m", "turbine y position"),
        _v("yaw", ("turbine",), "deg", "yaw misalignment (surrogate/FLORIS sign)"),
        _v("pitch", ("turbine",), "deg", "collective blade pitch"),
        _v("power", ("turbine",), "W", "electrical power"),
        _v("rotor_wind_speed", ("turbine",), "m/s", "rotor-effective wind speed"),
        _v("thrust_coefficient", ("turbine",), "1", "thrust coefficient applied"),
    ),
    coords=(
        _v("x", ("x",), "m", "x (east) in the farm frame", True),
        _v("y", ("y",), "m", "y (north) in the farm frame", True),
        _v("turbine", ("turbine",), "1", "turbine index"),
    ),
)

#: Schemas by short name.
SCHEMAS: dict[str, Schema] = {"slices": SLICES, "timeseries": TIMESERIES,
                              "farm_flow": FARM_FLOW}


def _schema(schema: Schema | str) -> Schema:
    if isinstance(schema, Schema):
        return schema
    if schema not in SCHEMAS:
        raise DataError("schema", f"one of {sorted(SCHEMAS)}", schema)
    return SCHEMAS[schema]


def validate(ds: xr.Dataset, schema: Schema | str) -> None:
    """Check ``ds`` against ``schema``.

    Parameters
    ----------
    ds
        The dataset.
    schema
        A :class:`Schema` or the name of one in :data:`SCHEMAS`.

    Raises
    ------
    DataError
        Naming the first missing variable or coordinate, one with the wrong dimensions or
        units, one with non-numeric values, or too few data variables.
    """
    schema = _schema(schema)
    if not isinstance(ds, xr.Dataset):
        raise DataError("dataset", "an xarray.Dataset", type(ds).__name__)
    for spec in schema.coords + schema.variables:
        if spec.name not in ds.variables:
            if spec.required:
                kind = "coordinate" if spec in schema.coords else "variable"
                raise DataError(spec.name, f"a {kind} with dims {spec.dims} [{spec.units}] "
                                f"({spec.long_name})", "missing")
            continue
        var = ds[spec.name]
        if tuple(var.dims) != spec.dims:
            raise DataError(spec.name, f"dims {spec.dims}", tuple(var.dims))
        units = var.attrs.get("units")
        if spec.units and units is not None and units != spec.units:
            raise DataError(f"{spec.name}.units", repr(spec.units), units)
        if spec in schema.variables and not np.issubdtype(var.dtype, np.number):
            raise DataError(spec.name, "numeric values", str(var.dtype))
    present = [s.name for s in schema.variables if s.name in ds.data_vars]
    if len(present) < schema.min_variables:
        raise DataError("variables", f"at least {schema.min_variables} of "
                        f"{[s.name for s in schema.variables]}", sorted(ds.data_vars))


def apply_schema(ds: xr.Dataset, schema: Schema | str, float32: bool = True) -> xr.Dataset:
    """A copy of a dataset with the schema's attributes set.

    Every known variable gets its ``units`` and ``long_name``, the dataset the
    ``robustwf_schema`` and ``Conventions`` attributes.

    Parameters
    ----------
    ds
        The dataset.
    schema
        A :class:`Schema` or the name of one in :data:`SCHEMAS`.
    float32
        Cast the known floating-point data variables to float32.
    """
    schema = _schema(schema)
    out = ds.copy()
    for name in list(out.variables):
        spec = schema.spec(name)
        if spec is None:
            continue
        if float32 and name in out.data_vars and np.issubdtype(out[name].dtype, np.floating):
            out[name] = out[name].astype(np.float32)
        attrs = dict(out[name].attrs)
        if spec.units:
            attrs["units"] = spec.units
        attrs["long_name"] = spec.long_name
        out[name].attrs = attrs
    out.attrs = {**out.attrs, "robustwf_schema": schema.name, "Conventions": "CF-1.8"}
    return out


def save(ds: xr.Dataset, path: str | Path, schema: Schema | str | None = None) -> Path:
    """Write ``ds`` to NetCDF (h5netcdf engine) atomically and return the path.

    The data are written to a temporary file in the target folder and moved into place with
    ``os.replace``, so readers never see a partial file.

    Parameters
    ----------
    ds
        The dataset.
    path
        The NetCDF file.
    schema
        A :class:`Schema` or its name to validate against first; ``None`` skips validation.
    """
    path = Path(path)
    if schema is not None:
        validate(ds, schema)
    encoding = {name: {"zlib": True, "complevel": 4} for name in ds.data_vars
                if np.issubdtype(ds[name].dtype, np.number)}
    write_netcdf(ds, path, encoding=encoding)
    return path


def load(path: str | Path, schema: Schema | str | None = None) -> xr.Dataset:
    """Open a NetCDF file into memory and validate it against ``schema``.

    Parameters
    ----------
    path
        The NetCDF file.
    schema
        A :class:`Schema` or its name; ``None`` takes the schema named by the file's
        ``robustwf_schema`` attribute.

    Raises
    ------
    DataError
        If the file does not exist, is not NetCDF, names no known schema, or a variable is
        missing or malformed (the error names it).
    """
    path = Path(path)
    if not path.is_file():
        raise DataError("path", "an existing NetCDF file", str(path))
    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            ds = ds.load()
    except (OSError, ValueError) as err:
        raise DataError("path", "a NetCDF4/HDF5 file", f"{path}: {err}") from err
    if schema is None:
        name = ds.attrs.get("robustwf_schema")
        matches = [s for s in SCHEMAS.values() if s.name == name]
        if not matches:
            raise DataError("robustwf_schema", f"one of {[s.name for s in SCHEMAS.values()]}",
                            name)
        schema = matches[0]
    validate(ds, schema)
    return ds


def case_settings(ds: xr.Dataset) -> dict[str, Any]:
    """The ``case_settings`` attribute (JSON) of a generated dataset as a mapping.

    Parameters
    ----------
    ds
        A dataset written by the OpenFOAM generator.
    """
    text = ds.attrs.get("case_settings")
    if text is None:
        raise DataError("case_settings", "a JSON attribute with the generator settings",
                        "missing")
    value = json.loads(text)
    if not isinstance(value, Mapping):
        raise DataError("case_settings", "a JSON object", type(value).__name__)
    return dict(value)
