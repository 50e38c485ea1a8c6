"""Wake-steering lookup tables: robust yaw over wind direction x speed x TI.

:func:`build_table` optimises the yaw at every node of a grid of wind directions [deg], speeds
[m/s] and turbulence intensities [-] (:func:`steering_yaw`: by default the serial refine of
FLORIS's ``YawOptimizationSR`` batched over all nodes, :func:`serial_refine`, or one
fast-solver problem per node; the expected farm power over ``n_points`` wind-direction
scenarios of standard deviation ``sigma`` when ``sigma > 0``; chunks of nodes go to a process
pool or a dask client). The result is a :class:`YawTable`:

- :meth:`YawTable.yaw` (or calling the table) interpolates linearly between nodes, periodic in
  direction (the last node wraps to the first + 360 deg) and clamped to the speed and TI
  ranges;
- :meth:`YawTable.smoothed` averages along direction with a periodic Gaussian kernel, the
  smoothing deployed tables get to avoid sharp switches of the yaw sign;
- :class:`Hysteresis` holds the looked-up direction until the wind has moved more than a band
  away from it and the yaw until a new set-point differs by more than a dead band -- the two
  hysteresis options deployed controllers use against yaw chatter;
- :meth:`YawTable.save` / :meth:`YawTable.load`: NetCDF with the grid as coordinates, the
  farm's layout (``x``, ``y`` per turbine) and the settings as attributes (written atomically,
  :func:`robustwf.io.write_netcdf`);
- :meth:`YawTable.check_farm` refuses a table built for another farm (turbine count, layout or
  turbine type), as the ``lut`` controller does with a table file (:mod:`robustwf.control`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from robustwf.errors import ConfigError, InputError
from robustwf.farm import Farm
from robustwf.solver import Controls, Inflow, RotorGrid, evaluate
from robustwf.wake.models import WakeModel, get_model

__all__ = [
    "YawTable", "Hysteresis", "build_table", "steering_yaw", "serial_refine", "wrap_difference",
    "STEERING_METHODS",
]

#: the optimisers of :func:`steering_yaw`
STEERING_METHODS = ("serial-refine", "fast")


def wrap_difference(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """``a - b`` wrapped into [-180, 180) [deg].

    Parameters
    ----------
    a, b
        Angles [deg].
    """
    return np.mod(np.asarray(a, dtype=float) - np.asarray(b, dtype=float) + 180.0, 360.0) - 180.0


def _axis(name: str, values: ArrayLike, *, periodic: bool = False) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(values, dtype=float))
    if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)):
        raise InputError(name, "a non-empty 1-D list of finite numbers", values)
    if periodic:
        arr = np.mod(arr, 360.0)
    if np.any(np.diff(arr) <= 0):
        raise InputError(name, "strictly increasing values" + (" within [0, 360)" if periodic
                                                               else ""), values)
    return arr


def _weights(grid: np.ndarray, x: np.ndarray, periodic: bool) -> tuple[np.ndarray, ...]:
    """Lower node, upper node and the weight of the upper node of each ``x`` on ``grid``."""
    n = grid.size
    if n == 1:
        zero = np.zeros(x.shape, dtype=int)
        return zero, zero, np.zeros(x.shape)
    if periodic:
        x = np.mod(x, 360.0)
        hi = np.searchsorted(grid, x, side="right") % n
        lo = (hi - 1) % n
        span = np.mod(grid[hi] - grid[lo], 360.0)
        span = np.where(span == 0, 360.0, span)
        return lo, hi, np.mod(x - grid[lo], 360.0) / span
    x = np.clip(x, grid[0], grid[-1])
    lo = np.clip(np.searchsorted(grid, x, side="right") - 1, 0, n - 2)
    return lo, lo + 1, (x - grid[lo]) / (grid[lo + 1] - grid[lo])


@dataclass(frozen=True)
class YawTable:
    """Yaw set-points on a grid of wind direction, speed and TI.

    Parameters
    ----------
    wind_direction
        Directions [deg], strictly increasing within [0, 360), (D,).
    wind_speed
        Speeds [m/s], strictly increasing, (U,).
    turbulence_intensity
        TIs [-], strictly increasing, (I,).
    values
        Yaw misalignment [deg] (FLORIS sign) at the nodes, (D, U, I, T); :meth:`yaw`
        interpolates it.
    attrs
        Settings and provenance (farm, model, sigma, bounds, wall time ...), plain values.
    x, y
        The layout the table was built for [m], (T,) each; ``None`` when unknown (a table made
        by hand).
    """

    wind_direction: np.ndarray
    wind_speed: np.ndarray
    turbulence_intensity: np.ndarray
    values: np.ndarray
    attrs: dict[str, Any] = field(default_factory=dict)
    x: np.ndarray | None = None
    y: np.ndarray | None = None

    def __post_init__(self) -> None:
        wd = _axis("wind_direction", self.wind_direction, periodic=True)
        ws = _axis("wind_speed", self.wind_speed)
        ti = _axis("turbulence_intensity", self.turbulence_intensity)
        yaw = np.asarray(self.values, dtype=float)
        if yaw.ndim != 4 or yaw.shape[:3] != (wd.size, ws.size, ti.size):
            raise InputError("values", f"shape ({wd.size}, {ws.size}, {ti.size}, T)", yaw.shape)
        if not np.all(np.isfinite(yaw)):
            raise InputError("values", "finite angles [deg]", "NaN or inf")
        for name, arr in (("wind_direction", wd), ("wind_speed", ws),
                          ("turbulence_intensity", ti), ("values", yaw)):
            object.__setattr__(self, name, arr)
        if (self.x is None) != (self.y is None):
            raise InputError("x, y", "both layout coordinates [m] or neither",
                             "x" if self.y is None else "y")
        for name in ("x", "y"):
            coord = getattr(self, name)
            if coord is None:
                continue
            arr = np.asarray(coord, dtype=float)
            if arr.shape != (yaw.shape[3],) or not np.all(np.isfinite(arr)):
                raise InputError(name, f"{yaw.shape[3]} finite coordinates [m] (one per "
                                 "turbine of values)", arr.shape)
            object.__setattr__(self, name, arr)

    def check_farm(self, farm: Farm, *, tolerance_m: float = 1e-3,
                   source: str = "table") -> None:
        """Refuse a table that was not built for ``farm``.

        The turbine count must match; where the table knows its layout, every turbine's
        position must match within ``tolerance_m``; where it names its turbine type
        (``attrs["turbine"]``), the name must match.

        Parameters
        ----------
        farm
            The farm the table is to steer.
        tolerance_m
            Largest position difference accepted [m].
        source
            How the table is named in the error (e.g. its file).

        Raises
        ------
        ConfigError
            Field ``<source>.turbine``, ``<source>.x, y`` or ``<source>.turbine_type``.
        """
        if self.n_turbines != farm.n_turbines:
            raise ConfigError(f"{source}.turbine", f"{farm.n_turbines} turbines (farm "
                              f"{farm.name!r})", f"{self.n_turbines} turbines")
        if self.x is not None:
            dist = np.hypot(self.x - farm.x, self.y - farm.y)
            if np.any(dist > tolerance_m):
                worst = int(np.argmax(dist))
                raise ConfigError(
                    f"{source}.x, y", f"the layout of farm {farm.name!r} (within "
                    f"{tolerance_m:g} m)", f"turbine {worst} at ({self.x[worst]:.1f}, "
                    f"{self.y[worst]:.1f}) m, {dist[worst]:.1f} m from the farm's")
        kind = self.attrs.get("turbine")
        if kind is not None and str(kind) != farm.turbine.name:
            raise ConfigError(f"{source}.turbine_type", f"turbine {farm.turbine.name!r} (farm "
                              f"{farm.name!r})", str(kind))

    @property
    def n_turbines(self) -> int:
        """Number of turbines T."""
        return int(self.values.shape[3])

    @property
    def shape(self) -> tuple[int, int, int]:
        """Grid shape (D, U, I)."""
        return tuple(self.values.shape[:3])

    def yaw(self, wind_direction: ArrayLike, wind_speed: ArrayLike,
            turbulence_intensity: ArrayLike) -> np.ndarray:
        """The interpolated yaw [deg], shape ``broadcast(inputs) + (T,)``.

        Trilinear: periodic in direction, clamped to the speed and TI ranges.

        Parameters
        ----------
        wind_direction
            Wind direction [deg].
        wind_speed
            Wind speed [m/s].
        turbulence_intensity
            Turbulence intensity [-].
        """
        wd, ws, ti = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in
                                           (wind_direction, wind_speed, turbulence_intensity)))
        if not (np.all(np.isfinite(wd)) and np.all(np.isfinite(ws)) and np.all(np.isfinite(ti))):
            raise InputError("inflow", "finite direction, speed and TI", (wd, ws, ti))
        axes = [_weights(self.wind_direction, wd, True), _weights(self.wind_speed, ws, False),
                _weights(self.turbulence_intensity, ti, False)]
        out = np.zeros(wd.shape + (self.n_turbines,))
        for corner in range(8):
            idx, w = [], np.ones(wd.shape)
            for k, (lo, hi, t) in enumerate(axes):
                upper = (corner >> k) & 1
                idx.append(hi if upper else lo)
                w = w * (t if upper else 1.0 - t)
            out += w[..., None] * self.values[idx[0], idx[1], idx[2]]
        return out

    def __call__(self, wind_direction: ArrayLike, wind_speed: ArrayLike,
                 turbulence_intensity: ArrayLike) -> np.ndarray:
        """:meth:`yaw`.

        Parameters
        ----------
        wind_direction
            Wind direction [deg].
        wind_speed
            Wind speed [m/s].
        turbulence_intensity
            Turbulence intensity [-].
        """
        return self.yaw(wind_direction, wind_speed, turbulence_intensity)

    def smoothed(self, width: float) -> YawTable:
        """The table averaged along direction with a periodic Gaussian kernel.

        Parameters
        ----------
        width
            Standard deviation of the kernel [deg]; 0 returns the table unchanged.
        """
        width = float(width)
        if not np.isfinite(width) or width < 0:
            raise InputError("width", "a non-negative standard deviation [deg]", width)
        if width == 0 or self.wind_direction.size < 3:
            return self
        d = wrap_difference(self.wind_direction[:, None], self.wind_direction[None, :])
        gap = np.diff(np.append(self.wind_direction, self.wind_direction[0] + 360.0))
        kernel = np.exp(-0.5 * (d / width) ** 2) * gap[None, :]
        kernel /= kernel.sum(axis=1, keepdims=True)
        yaw = np.einsum("ij,juvt->iuvt", kernel, self.values)
        return replace(self, values=yaw, attrs={**self.attrs, "smoothing_deg": width})

    def to_dataset(self):
        """The table as an :class:`xarray.Dataset` (``yaw`` over the grid and turbines)."""
        import xarray as xr

        coords = {
            "wind_direction": ("wind_direction", self.wind_direction, {"units": "deg"}),
            "wind_speed": ("wind_speed", self.wind_speed, {"units": "m/s"}),
            "turbulence_intensity": ("turbulence_intensity", self.turbulence_intensity,
                                     {"units": "1"}),
            "turbine": ("turbine", np.arange(self.n_turbines)),
        }
        attrs = {k: (v if isinstance(v, (int, float, str)) else str(v))
                 for k, v in self.attrs.items()}
        data = {"yaw": (("wind_direction", "wind_speed", "turbulence_intensity", "turbine"),
                        self.values,
                        {"units": "deg", "long_name": "yaw misalignment (FLORIS sign)"})}
        if self.x is not None:
            data["x"] = ("turbine", self.x, {"units": "m", "long_name": "turbine position x"})
            data["y"] = ("turbine", self.y, {"units": "m", "long_name": "turbine position y"})
        return xr.Dataset(data, coords=coords,
                          attrs={"robustwf_table": "yaw lookup table", **attrs})

    def save(self, path: str | Path) -> Path:
        """Write the table as NetCDF, atomically.

        Parameters
        ----------
        path
            The file.
        """
        from robustwf.io import write_netcdf

        return write_netcdf(self.to_dataset(), path)

    @classmethod
    def load(cls, path: str | Path) -> YawTable:
        """Read a table written by :meth:`save`.

        Parameters
        ----------
        path
            The NetCDF file.
        """
        import xarray as xr

        from robustwf.io import NETCDF_ENGINE

        path = Path(path)
        if not path.is_file():
            raise ConfigError("table", "an existing NetCDF file", str(path))
        with xr.open_dataset(path, engine=NETCDF_ENGINE) as ds:
            if "yaw" not in ds:
                raise ConfigError(f"{path.name}.yaw", "a yaw variable", sorted(ds.data_vars))
            da = ds["yaw"].transpose("wind_direction", "wind_speed", "turbulence_intensity",
                                     "turbine")
            attrs = {k: v.item() if hasattr(v, "item") else v for k, v in ds.attrs.items()
                     if k != "robustwf_table"}
            layout = ({"x": ds["x"].values, "y": ds["y"].values}
                      if "x" in ds and "y" in ds else {})
            return cls(ds["wind_direction"].values, ds["wind_speed"].values,
                       ds["turbulence_intensity"].values, da.values, attrs, **layout)


class Hysteresis:
    """Table lookup with direction hysteresis and a yaw dead band (a controller's state).

    The direction used for the lookup is held until the measured one moves more than ``band``
    away from it; the yaw set-point is held until the looked-up one differs from it by more than
    ``dead_band`` at some turbine. Both zero: plain lookup.

    Parameters
    ----------
    table
        The yaw table.
    band
        Direction hysteresis half-width [deg].
    dead_band
        Smallest change of a set-point that is passed on [deg].
    """

    def __init__(self, table: YawTable, band: float = 0.0, dead_band: float = 0.0):
        for name, value in (("band", band), ("dead_band", dead_band)):
            if not np.isfinite(value) or value < 0:
                raise InputError(name, "a non-negative angle [deg]", value)
        self.table = table
        self.band = float(band)
        self.dead_band = float(dead_band)
        self.direction: float | None = None
        self.yaw: np.ndarray | None = None

    def step(self, wind_direction: float, wind_speed: float,
             turbulence_intensity: float) -> np.ndarray:
        """The yaw set-points [deg] (T,) for the next measurement.

        Parameters
        ----------
        wind_direction
            Measured wind direction [deg].
        wind_speed
            Measured wind speed [m/s].
        turbulence_intensity
            Measured TI [-].
        """
        wd = float(wind_direction)
        if self.direction is None or abs(wrap_difference(wd, self.direction)) > self.band:
            self.direction = wd % 360.0
        new = self.table.yaw(self.direction, wind_speed, turbulence_intensity)
        if self.yaw is None or np.max(np.abs(new - self.yaw)) > self.dead_band:
            self.yaw = new
        return self.yaw.copy()

    def run(self, wind_direction: ArrayLike, wind_speed: ArrayLike,
            turbulence_intensity: ArrayLike) -> np.ndarray:
        """Set-points (N, T) [deg] for a series of N measurements (scalars broadcast).

        Parameters
        ----------
        wind_direction
            Wind directions [deg], (N,).
        wind_speed
            Wind speeds [m/s], (N,).
        turbulence_intensity
            TIs [-], (N,).
        """
        wd, ws, ti = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, dtype=float)) for v in
                                           (wind_direction, wind_speed, turbulence_intensity)))
        return np.array([self.step(a, b, c) for a, b, c in zip(wd, ws, ti, strict=True)])


def _solve_chunk(farm: Farm, model_spec: tuple[str, Any], conditions: np.ndarray,
                 base: Inflow, sigma: float, n_points: int, bounds: Any,
                 rotor_grid: RotorGrid | None, options: dict[str, Any] | None,
                 method: str) -> np.ndarray:
    """Optimal yaw (K, T) [deg] of K conditions (K, 3: speed, direction, TI): one
    :func:`serial_refine` of all, or one :func:`~robustwf.optimization.optimize_yaw` each (top
    level: it runs on workers, which rebuild the model from its name and parameters, as models
    do not pickle)."""
    from robustwf.optimization import optimize_yaw, wind_direction_scenarios

    model = get_model(*model_spec)
    if method == "serial-refine":
        return serial_refine(farm, model, conditions[:, 0], conditions[:, 1], conditions[:, 2],
                             base=base, sigma=sigma, n_points=n_points, bounds=bounds,
                             rotor_grid=rotor_grid, **(options or {}))
    out = np.zeros((len(conditions), farm.n_turbines))
    for i, (ws, wd, ti) in enumerate(conditions):
        inflow = replace(base, wind_speed=float(ws), wind_direction=float(wd),
                         turbulence_intensity=float(ti))
        sc = wind_direction_scenarios(inflow, sigma, n_points) if sigma > 0 else inflow
        res = optimize_yaw(farm, model, sc, bounds=bounds, rotor_grid=rotor_grid,
                           options=options)
        out[i] = res.yaw if res.gain > 0 else 0.0
    return out


def steering_yaw(
    farm: Farm,
    model: str | WakeModel | None,
    wind_speed: ArrayLike,
    wind_direction: ArrayLike,
    turbulence_intensity: ArrayLike,
    *,
    base: Inflow | None = None,
    sigma: float = 0.0,
    n_points: int = 5,
    bounds: ArrayLike = (-25.0, 25.0),
    rotor_grid: RotorGrid | None = None,
    options: dict[str, Any] | None = None,
    method: str = "fast",
    executor: Any = None,
    chunk: int | None = None,
) -> np.ndarray:
    """The yaw that maximises the (expected) farm power in each of C conditions.

    With ``method="fast"`` each condition is one :func:`~robustwf.optimization.optimize_yaw`
    problem (the fast solver, its batched sweep and polish); with ``"serial-refine"`` all
    conditions of a chunk are searched together by :func:`serial_refine`, one batched
    evaluation per turbine and pass. Deterministic for ``sigma == 0``, otherwise the expected
    power over ``n_points`` wind-direction scenarios of standard deviation ``sigma`` (the
    robust yaw of the 2019 tutorial). A condition whose optimum gains nothing keeps zero yaw.
    Chunks of conditions go to ``executor``.

    Parameters
    ----------
    farm
        Layout and turbine.
    model
        Wake model or its name.
    wind_speed, wind_direction, turbulence_intensity
        The conditions [m/s], [deg], [-], (C,) each (scalars broadcast).
    base
        Air density, shear and reference height of every condition (default :class:`Inflow`'s).
    sigma
        Standard deviation of the wind direction [deg] (0: deterministic).
    n_points
        Wind-direction scenarios per condition when ``sigma > 0``.
    bounds
        Yaw bounds [deg].
    rotor_grid
        Rotor points of the solver.
    options
        Settings of the fast solver (:class:`~robustwf.optimization.FastSolverSettings`), or
        keyword arguments of :func:`serial_refine` (``passes``).
    method
        One of :data:`STEERING_METHODS`: ``"fast"`` (default) or ``"serial-refine"``.
    executor
        ``None`` (solve here), or anything with ``submit(fn, *args)`` returning futures with
        ``result()``: a :class:`concurrent.futures.ProcessPoolExecutor` or a
        ``dask.distributed.Client``.
    chunk
        Conditions per chunk (default 8 for ``"fast"``; for ``"serial-refine"`` all of them
        without an executor, else an even share per task).

    Returns
    -------
    numpy.ndarray
        Yaw misalignment [deg], (C, T).
    """
    model = get_model(model)
    base = base or Inflow()
    ws, wd, ti = (np.asarray(a, dtype=float) for a in np.broadcast_arrays(
        np.atleast_1d(wind_speed), np.atleast_1d(wind_direction),
        np.atleast_1d(turbulence_intensity)))
    if method not in STEERING_METHODS:
        raise InputError("method", f"one of {list(STEERING_METHODS)}", method)
    conditions = np.column_stack([ws, wd, ti])
    if chunk is None:
        chunk = 8 if method == "fast" else max(len(conditions), 1)
        if executor is not None and method == "serial-refine":
            chunk = max(-(-len(conditions) // 8), 1)
    chunk = max(int(chunk), 1)
    pieces = [conditions[i:i + chunk] for i in range(0, len(conditions), chunk)]
    args = (base, float(sigma), int(n_points), bounds, rotor_grid, options, method)
    spec = (model.name, model.params)
    if executor is None:
        parts = [_solve_chunk(farm, spec, p, *args) for p in pieces]
    else:
        futures = [executor.submit(_solve_chunk, farm, spec, p, *args) for p in pieces]
        parts = [f.result() for f in futures]
    return np.concatenate(parts) if parts else np.zeros((0, farm.n_turbines))


#: half-width of the cone in which a turbine may wake another: ``D + WAKE_SLOPE * dx`` (wider
#: than FLORIS's ``derive_downstream_turbines``, ``D/2 + 0.3 dx``)
WAKE_SLOPE = 0.3


def _downstream_order(farm: Farm, wind_direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Turbine indices from upstream to downstream per condition, (C, T), and whether each
    turbine (in that order) has another in its wake cone, (C, T) bool."""
    theta = np.deg2rad(wind_direction)[:, None]
    sin, cos = np.sin(theta), np.cos(theta)
    x_wind = -(farm.x[None, :] * sin + farm.y[None, :] * cos)
    y_wind = farm.x[None, :] * cos - farm.y[None, :] * sin
    order = np.argsort(np.round(x_wind, 6), axis=1, kind="stable")
    dx = x_wind[:, None, :] - x_wind[:, :, None]  # [c, j, i]: i downstream of j by dx
    dy = np.abs(y_wind[:, None, :] - y_wind[:, :, None])
    d = farm.turbine.rotor_diameter
    wakes = np.any((dx > 0.1 * d) & (dy < d + WAKE_SLOPE * dx), axis=2)
    return order, np.take_along_axis(wakes, order, axis=1)


def serial_refine(
    farm: Farm,
    model: str | WakeModel | None,
    wind_speed: ArrayLike,
    wind_direction: ArrayLike,
    turbulence_intensity: ArrayLike,
    *,
    base: Inflow | None = None,
    sigma: float = 0.0,
    n_points: int = 5,
    bounds: ArrayLike = (-25.0, 25.0),
    passes: tuple[int, ...] = (5, 4),
    rotor_grid: RotorGrid | None = None,
) -> np.ndarray:
    """Yaw that maximises the expected farm power per condition, all conditions batched.

    The serial-refine search of FLORIS's ``YawOptimizationSR`` (Fleming et al. 2022): turbines
    are visited from upstream to downstream; at each one ``passes[0]`` yaw values spanning the
    bounds are tried, the best kept, and each later pass tries ``passes[k]`` values within one
    step of the previous pass around it. A turbine with no other in its wake cone
    (half-width ``D + 0.3 dx`` at ``dx`` downstream) keeps zero yaw, as FLORIS's
    ``exclude_downstream_turbines`` does. Every visit evaluates the candidates of all C
    conditions (times the direction scenarios when ``sigma > 0``: the yaw misalignment in
    scenario m is ``yaw + offset_m``, the nacelle heading being held) in one call of
    :func:`robustwf.solver.evaluate`. A candidate replaces the current yaw only if it gains.

    Parameters
    ----------
    farm
        Layout and turbine.
    model
        Wake model or its name.
    wind_speed, wind_direction, turbulence_intensity
        The conditions [m/s], [deg], [-], (C,) each (scalars broadcast).
    base
        Air density, shear and reference height (default :class:`~robustwf.solver.Inflow`'s).
    sigma
        Standard deviation of the wind direction [deg] (0: deterministic).
    n_points
        Wind-direction scenarios when ``sigma > 0``
        (:func:`robustwf.optimization.wind_direction_points`).
    bounds
        Yaw bounds ``(low, high)`` [deg], the same for every turbine.
    passes
        Candidates per turbine in each pass (default FLORIS's ``Ny_passes = [5, 4]``;
        ``(5, 5, 5)`` gains slightly more at about 1.5 times the cost).
    rotor_grid
        Rotor points of the solver.

    Returns
    -------
    numpy.ndarray
        Yaw misalignment [deg], (C, T).
    """
    from robustwf.optimization import wind_direction_points

    model = get_model(model)
    base = base or Inflow()
    ws, wd, ti = (np.array(a, dtype=float) for a in np.broadcast_arrays(
        np.atleast_1d(wind_speed), np.atleast_1d(wind_direction),
        np.atleast_1d(turbulence_intensity)))
    low, high = (float(v) for v in np.asarray(bounds, dtype=float).reshape(2))
    if not low <= 0.0 <= high:
        raise InputError("bounds", "(low, high) [deg] with low <= 0 <= high", bounds)
    if not passes or any(int(n) < 2 for n in passes):
        raise InputError("passes", "a non-empty list of counts >= 2", passes)
    offsets, weights = wind_direction_points(sigma, n_points)
    n_c, n_t, n_m = ws.size, farm.n_turbines, offsets.size

    def expected_power(rows: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """Expected farm power [W] of candidates (R, N, T) of conditions ``rows`` -> (R, N)."""
        n = yaw.shape[1]
        misalign = yaw[:, :, None, :] + offsets[None, None, :, None]
        rep = (rows.size, n, n_m)
        inflow = replace(
            base, wind_speed=np.broadcast_to(ws[rows, None, None], rep).ravel(),
            wind_direction=np.broadcast_to(wd[rows, None, None] + offsets, rep).ravel(),
            turbulence_intensity=np.broadcast_to(ti[rows, None, None], rep).ravel())
        p = evaluate(farm, inflow, Controls(misalign.reshape(-1, n_t)), model,
                     rotor_grid).farm_power
        return p.reshape(rep) @ weights

    yaw = np.zeros((n_c, n_t))
    best = expected_power(np.arange(n_c), yaw[:, None, :])[:, 0]
    order, wakes = _downstream_order(farm, wd)
    step = high - low
    centre = np.full((n_c, n_t), 0.5 * (low + high))
    for k, n in enumerate(int(n) for n in passes):
        half = 0.5 * step if k == 0 else step
        step = 2.0 * half / (n - 1)
        if k > 0:
            centre = yaw.copy()
        for depth in range(n_t):
            rows = np.flatnonzero(wakes[:, depth])  # a turbine that wakes nobody stays at 0
            if rows.size == 0:
                continue
            j = order[rows, depth]
            values = np.clip(centre[rows, j][:, None] + np.linspace(-half, half, n)[None, :],
                             low, high)
            cand = np.repeat(yaw[rows, None, :], n, axis=1)
            cand[np.arange(rows.size), :, j] = values
            p = expected_power(rows, cand)
            i = np.argmax(p, axis=1)
            p_best = p[np.arange(rows.size), i]
            better = p_best > best[rows] * (1.0 + 1e-12)
            yaw[rows[better], j[better]] = values[better, i[better]]
            best[rows[better]] = p_best[better]
    return yaw


def build_table(
    farm: Farm,
    model: str | WakeModel | None,
    wind_direction: ArrayLike,
    wind_speed: ArrayLike = 8.0,
    turbulence_intensity: ArrayLike = 0.06,
    *,
    sigma: float = 0.0,
    n_points: int = 5,
    bounds: ArrayLike = (-25.0, 25.0),
    base: Inflow | None = None,
    rotor_grid: RotorGrid | None = None,
    options: dict[str, Any] | None = None,
    method: str = "serial-refine",
    executor: Any = None,
    chunk: int | None = None,
) -> YawTable:
    """Optimise the yaw at every node of a direction x speed x TI grid.

    Parameters
    ----------
    farm
        Layout and turbine.
    model
        Wake model or its name.
    wind_direction
        Grid directions [deg] (sorted into [0, 360)).
    wind_speed
        Grid speeds [m/s].
    turbulence_intensity
        Grid TIs [-].
    sigma
        Standard deviation of the wind direction the yaw is robust to [deg] (0: deterministic).
    n_points
        Wind-direction scenarios per node when ``sigma > 0``.
    bounds
        Yaw bounds [deg].
    base
        Air density, shear and reference height (default :class:`~robustwf.solver.Inflow`'s).
    rotor_grid
        Rotor points of the solver.
    options
        Settings of the optimiser (see :func:`steering_yaw`).
    method
        ``"serial-refine"`` (default: all nodes batched, ``benchmarks/lut.py``) or ``"fast"``
        (:func:`steering_yaw`).
    executor
        ``None``, a :class:`concurrent.futures.Executor` or a ``dask.distributed.Client``
        (see :func:`robustwf.aep.steering_yaw`).
    chunk
        Nodes per chunk (see :func:`steering_yaw`).

    Returns
    -------
    YawTable
    """
    start = time.perf_counter()
    model = get_model(model)
    wd = np.unique(np.mod(np.atleast_1d(np.asarray(wind_direction, dtype=float)), 360.0))
    ws = _axis("wind_speed", wind_speed)
    ti = _axis("turbulence_intensity", turbulence_intensity)
    g_wd, g_ws, g_ti = np.meshgrid(wd, ws, ti, indexing="ij")
    yaw = steering_yaw(farm, model, g_ws.ravel(), g_wd.ravel(), g_ti.ravel(), base=base,
                       sigma=sigma, n_points=n_points, bounds=bounds, rotor_grid=rotor_grid,
                       options=options, method=method, executor=executor, chunk=chunk)
    b = np.asarray(bounds, dtype=float)
    attrs = {"farm": farm.name, "turbine": farm.turbine.name, "model": model.name,
             "method": method, "sigma_deg": float(sigma), "n_points": int(n_points),
             "yaw_bounds_deg": str(b.tolist()), "wall_time_s": time.perf_counter() - start}
    return YawTable(wd, ws, ti, yaw.reshape(g_wd.shape + (farm.n_turbines,)), attrs,
                    x=farm.x.copy(), y=farm.y.copy())
