"""Time series of turbine measurements: the xarray layout, reading it from NetCDF or CSV,
feeding it to an estimator, and synthetic series from the surrogate with known truth.

Layout (an :class:`xarray.Dataset`)
-----------------------------------
dims ``time`` [s] and ``turbine``; variables

* ``power`` (time, turbine) [W], NaN where missing;
* ``yaw`` (time, turbine) [deg], the yaw in force (or (turbine,), constant);
* ``pitch`` (time, turbine) [deg], optional (default 0);
* ``wind_direction`` (time, turbine) [deg], optional per-turbine direction estimates.

A CSV file holds the same in long form, one row per time and turbine, with columns ``time``,
``turbine``, ``power``, ``yaw`` and optionally ``pitch`` and ``wind_direction`` (what
``dataset.to_dataframe().to_csv()`` writes).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from robustwf.conventions import wrap_360
from robustwf.errors import DataError, InputError
from robustwf.estimation.base import PowerModel

if TYPE_CHECKING:
    import xarray as xr

    from robustwf.cases import Case
    from robustwf.estimation.base import AmbientEstimator
    from robustwf.estimation.result import Estimate

__all__ = ["check_series", "feed_series", "random_walk", "read_series", "synthetic_series"]

_REQUIRED = ("power", "yaw")
_OPTIONAL = ("pitch", "wind_direction")


def check_series(ds: xr.Dataset, n_turbines: int | None = None) -> xr.Dataset:
    """Validate a measurement series and return it with every variable on (time, turbine).

    Parameters
    ----------
    ds
        The series, in the layout of the module docstring.
    n_turbines
        The number of turbines it must have; ``None`` accepts any.

    Raises
    ------
    DataError
        A variable or dimension is missing, of the wrong shape, or time is not increasing.
    """
    import xarray as xr

    if not isinstance(ds, xr.Dataset):
        raise DataError("series", "an xarray.Dataset", type(ds).__name__)
    for dim in ("time", "turbine"):
        if dim not in ds.dims:
            raise DataError("series", f"a '{dim}' dimension", sorted(map(str, ds.dims)))
    for var in _REQUIRED:
        if var not in ds:
            raise DataError(f"series.{var}", "a variable on (time, turbine)",
                            sorted(map(str, ds.data_vars)))
    n_t = ds.sizes["turbine"]
    if n_turbines is not None and n_t != n_turbines:
        raise DataError("series.turbine", f"{n_turbines} turbines", n_t)
    out = {}
    for var in _REQUIRED + _OPTIONAL:
        if var not in ds:
            continue
        da = ds[var]
        extra = set(da.dims) - {"time", "turbine"}
        if extra or "turbine" not in da.dims:
            raise DataError(f"series.{var}", "dims (time, turbine) or (turbine,)", da.dims)
        out[var] = da.broadcast_like(ds["power"]).transpose("time", "turbine").astype(float)
    time = np.asarray(ds["time"].values, dtype=float)
    if time.size == 0:
        raise DataError("series.time", "at least one time step", 0)
    if not np.all(np.isfinite(time)) or np.any(np.diff(time) < 0):
        raise DataError("series.time", "finite, non-decreasing times [s]", time)
    return xr.Dataset(out, coords={"time": time, "turbine": np.arange(n_t)}, attrs=dict(ds.attrs))


def read_series(path: str | Path, n_turbines: int | None = None) -> xr.Dataset:
    """Read a measurement series from NetCDF (``.nc``) or CSV (``.csv``).

    Parameters
    ----------
    path
        The file, in the layout of the module docstring.
    n_turbines
        The number of turbines it must have; ``None`` accepts any.
    """
    import pandas as pd
    import xarray as xr

    path = Path(path)
    if not path.exists():
        raise DataError("series", "an existing NetCDF or CSV file", str(path))
    suffix = path.suffix.lower()
    if suffix in (".nc", ".netcdf", ".h5", ".nc4"):
        with xr.open_dataset(path) as ds:
            data = ds.load()
    elif suffix == ".csv":
        frame = pd.read_csv(path)
        missing = {"time", "turbine"} - set(frame.columns)
        if missing:
            raise DataError("series", "CSV columns time, turbine, power, yaw [, pitch, "
                            "wind_direction]", sorted(frame.columns))
        if frame.duplicated(["time", "turbine"]).any():
            raise DataError("series", "one CSV row per (time, turbine)", "duplicated rows")
        data = frame.set_index(["time", "turbine"]).to_xarray()
    else:
        raise DataError("series", "a .nc or .csv file", str(path))
    return check_series(data, n_turbines)


def feed_series(estimator: AmbientEstimator, ds: xr.Dataset) -> Estimate:
    """Feed every time step of a series to an estimator; return the last estimate.

    Parameters
    ----------
    estimator
        The estimator; a ``flush()`` method, where it has one, gives the returned estimate.
    ds
        The series (:func:`check_series`).
    """
    ds = check_series(ds)
    time = ds["time"].values
    power = ds["power"].values
    yaw = ds["yaw"].values
    pitch = ds["pitch"].values if "pitch" in ds else None
    directions = ds["wind_direction"].values if "wind_direction" in ds else None
    estimate = estimator.estimate()
    for k, t in enumerate(time):
        estimate = estimator.update(float(t), power[k], yaw[k],
                                    None if pitch is None else pitch[k],
                                    None if directions is None else directions[k])
    flush = getattr(estimator, "flush", None)
    return flush() if callable(flush) else estimate


def random_walk(rng: np.random.Generator, n_steps: int, start: float, std_per_sqrt_s: float,
                dt_s: float = 1.0) -> np.ndarray:
    """A random-walk trajectory, shape (n_steps,).

    Parameters
    ----------
    rng
        Random generator.
    n_steps
        Number of samples.
    start
        The first sample ``x_0``.
    std_per_sqrt_s
        Standard deviation of the increments per square root of a second: each increment is
        ``N(0, std_per_sqrt_s**2 * dt_s)``.
    dt_s
        Time step [s].
    """
    steps = rng.standard_normal(n_steps - 1) * std_per_sqrt_s * np.sqrt(dt_s)
    return start + np.concatenate([[0.0], np.cumsum(steps)])


def synthetic_series(case: Case, time_s: ArrayLike, wind_speed: ArrayLike,
                     turbulence_intensity: ArrayLike, wind_direction: ArrayLike,
                     yaw: ArrayLike = 0.0, pitch: ArrayLike = 0.0, *,
                     rng: np.random.Generator, power_std_W: ArrayLike = 5.0e4,
                     direction_std_deg: ArrayLike = 6.0, dropout_probability: float = 0.0,
                     outlier_probability: float = 0.0, outlier_W: float = 2.0e6,
                     direction_offset_deg: ArrayLike = 0.0, yaw_frame: str = "wind",
                     chunk: int = 4096) -> xr.Dataset:
    """Measurements generated by the surrogate from a known truth, with noise.

    Parameters
    ----------
    case
        Farm and model.
    time_s
        Times [s], (K,).
    wind_speed, turbulence_intensity, wind_direction
        True state per step [m/s], [-], [deg], (K,) or scalar.
    yaw, pitch
        Set-points [deg]: scalar, (T,) or (K, T).
    rng
        Random generator (``np.random.default_rng(seed)``).
    power_std_W
        White Gaussian power noise [W], scalar or (T,).
    direction_std_deg
        White Gaussian noise of each turbine's direction estimate [deg], scalar or (T,).
    dropout_probability
        Probability that a power or direction value is missing (NaN), independently.
    outlier_probability
        Probability that a power value is replaced by an outlier.
    outlier_W
        An outlier is the true power plus or minus this [W].
    direction_offset_deg
        Fixed offset per turbine's direction estimate [deg], scalar or (T,) (a faulty vane).
    yaw_frame
        Frame of ``yaw`` (see :class:`~robustwf.estimation.base.PowerModel`).
    chunk
        Steps per surrogate call.

    Returns
    -------
    xarray.Dataset
        The layout of the module docstring, plus the truth: ``true_power`` (time, turbine) [W],
        ``true_wind_speed``, ``true_turbulence_intensity``, ``true_wind_direction`` (time).
    """
    import xarray as xr

    t = np.asarray(time_s, dtype=float).reshape(-1)
    n_k, n_t = t.size, case.n_turbines
    if n_k == 0:
        raise InputError("time_s", "at least one time [s]", time_s)
    truth = np.column_stack([np.broadcast_to(np.asarray(v, dtype=float), (n_k,))
                             for v in (wind_speed, turbulence_intensity, wind_direction)])
    yaw_kt = np.broadcast_to(np.asarray(yaw, dtype=float), (n_k, n_t))
    pitch_kt = np.broadcast_to(np.asarray(pitch, dtype=float), (n_k, n_t))
    model = PowerModel(case, yaw_frame)
    true_power = np.empty((n_k, n_t))
    for lo in range(0, n_k, chunk):
        hi = min(lo + chunk, n_k)
        true_power[lo:hi] = model.powers(truth[lo:hi], yaw_kt[lo:hi], pitch_kt[lo:hi])
    power = true_power + rng.standard_normal((n_k, n_t)) * np.asarray(power_std_W, dtype=float)
    if outlier_probability > 0:
        hit = rng.random((n_k, n_t)) < outlier_probability
        sign = rng.choice([-1.0, 1.0], size=(n_k, n_t))
        power = np.where(hit, true_power + sign * outlier_W, power)
    directions = wrap_360(truth[:, 2:3] + np.asarray(direction_offset_deg, dtype=float)
                          + rng.standard_normal((n_k, n_t)) * np.asarray(direction_std_deg,
                                                                         dtype=float))
    if dropout_probability > 0:
        power = np.where(rng.random((n_k, n_t)) < dropout_probability, np.nan, power)
        directions = np.where(rng.random((n_k, n_t)) < dropout_probability, np.nan, directions)
    dims = ("time", "turbine")
    return xr.Dataset(
        {
            "power": (dims, power, {"units": "W", "long_name": "measured turbine power"}),
            "yaw": (dims, np.array(yaw_kt), {"units": "deg", "long_name": f"yaw ({yaw_frame})"}),
            "pitch": (dims, np.array(pitch_kt), {"units": "deg", "long_name": "blade pitch"}),
            "wind_direction": (dims, directions, {"units": "deg",
                                                  "long_name": "per-turbine wind direction"}),
            "true_power": (dims, true_power, {"units": "W", "long_name": "noise-free power"}),
            "true_wind_speed": ("time", truth[:, 0], {"units": "m/s"}),
            "true_turbulence_intensity": ("time", truth[:, 1], {"units": "1"}),
            "true_wind_direction": ("time", truth[:, 2], {"units": "deg"}),
        },
        coords={"time": ("time", t, {"units": "s"}), "turbine": np.arange(n_t)},
        attrs={"case": case.name, "yaw_frame": yaw_frame},
    )
