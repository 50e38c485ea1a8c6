"""Wind resource and annual energy production (AEP), with and without wake steering.

A :class:`WindRose` is a flat list of C conditions (wind direction, speed, TI) with their
frequencies of occurrence, normalised to sum to one. It is read from

- a windIO ``energy_resource`` / ``wind_resource`` YAML (:meth:`WindRose.from_windio`): a
  discrete ``probability`` over ``wind_direction`` (x ``wind_speed``), a Weibull distribution
  per sector (``sector_probability``, ``weibull_a``, ``weibull_k``), or a time series;
- a CSV (:meth:`WindRose.from_csv`) with columns ``wind_direction``, ``wind_speed``, optional
  ``turbulence_intensity`` and ``frequency`` (without it: a time series, equal weights);
- FLORIS's ``WindRose`` layout (:meth:`WindRose.from_floris`): ``wind_directions`` (D,),
  ``wind_speeds`` (U,), ``freq_table`` (D, U) and ``ti_table`` (scalar or (D, U)), as a FLORIS
  object or a mapping of those names. Conditions are flattened direction-major and
  zero-frequency ones dropped, as FLORIS's ``WindRose`` does by default.

:func:`annual_energy` evaluates the farm in all conditions in one batched call and returns
``AEP = hours_per_year * sum_c f_c P_c`` [Wh], FLORIS's ``get_farm_AEP``. The call solves each
distinct condition (direction, speed, TI and yaw) once and skips the calm ones, where even the
undisturbed inflow at the highest rotor point is below the lowest wind speed of the power curve
with any power, so that no turbine can make any (their power is exactly 0, as the solver would
give it: wakes only slow the wind); every condition keeps its own row in the result. With
``steering=True`` the yaw is optimised per condition (:func:`robustwf.lut.steering_yaw`: a
serial refine batched over all conditions, or the fast solver of
:func:`robustwf.optimization.optimize_yaw` per condition; optionally robust to a wind-direction
uncertainty ``sigma``), and the result holds both AEPs and the gain.
"""

from __future__ import annotations

import csv
import io
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from robustwf.errors import ConfigError, InputError, check_positive
from robustwf.farm import Farm
from robustwf.lut import steering_yaw
from robustwf.solver import Controls, Inflow, RotorGrid, evaluate
from robustwf.wake.models import WakeModel, get_model
from robustwf.wake.rotor_grids import CubatureGrid, PolarGrid

__all__ = [
    "WindRose",
    "load_wind_rose",
    "AEPResult",
    "annual_energy",
    "HOURS_PER_YEAR",
]

#: hours in a year, as FLORIS's ``get_farm_AEP`` counts them
HOURS_PER_YEAR = 8760.0


def _column(name: str, value: Any) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ConfigError(name, "a 1-D list of finite numbers", value)
    return arr


@dataclass(frozen=True)
class WindRose:
    """Wind conditions with frequencies of occurrence, flattened to C conditions.

    Parameters
    ----------
    wind_direction
        Meteorological wind direction [deg], (C,).
    wind_speed
        Hub-height (reference-height) wind speed [m/s], (C,).
    turbulence_intensity
        Ambient turbulence intensity [-], (C,) or scalar.
    frequency
        Frequency of occurrence [-], (C,), >= 0; normalised to sum to one.
    name
        Identifier.
    """

    wind_direction: np.ndarray
    wind_speed: np.ndarray
    turbulence_intensity: np.ndarray
    frequency: np.ndarray
    name: str = "wind rose"

    def __post_init__(self) -> None:
        wd = np.mod(_column("wind_direction", self.wind_direction), 360.0)
        ws = _column("wind_speed", self.wind_speed)
        ti = _column("turbulence_intensity", self.turbulence_intensity)
        f = _column("frequency", self.frequency)
        try:
            wd, ws, ti, f = (np.array(a) for a in np.broadcast_arrays(wd, ws, ti, f))
        except ValueError as err:
            raise ConfigError("wind rose", "columns of equal length",
                              (wd.size, ws.size, ti.size, f.size)) from err
        if np.any(ws < 0):
            raise ConfigError("wind_speed", "non-negative speeds [m/s]", ws.min())
        if np.any((ti < 0) | (ti > 1)):
            raise ConfigError("turbulence_intensity", "values in [0, 1]", ti)
        if np.any(f < 0) or not f.sum() > 0:
            raise ConfigError("frequency", "non-negative values with a positive sum", f)
        for name, arr in (("wind_direction", wd), ("wind_speed", ws),
                          ("turbulence_intensity", ti), ("frequency", f / f.sum())):
            object.__setattr__(self, name, arr)

    @property
    def n_conditions(self) -> int:
        """Number of conditions C."""
        return int(self.frequency.size)

    def without_zero_frequencies(self) -> WindRose:
        """The rose without its conditions of zero frequency (FLORIS's default)."""
        keep = self.frequency > 0
        return replace(self, wind_direction=self.wind_direction[keep],
                       wind_speed=self.wind_speed[keep],
                       turbulence_intensity=self.turbulence_intensity[keep],
                       frequency=self.frequency[keep])

    def inflow(self, base: Inflow | None = None) -> Inflow:
        """The C conditions as one :class:`~robustwf.solver.Inflow` of C scenarios.

        Parameters
        ----------
        base
            Air density, shear and reference height to copy (default :class:`Inflow`'s).
        """
        base = base or Inflow()
        return replace(base, wind_speed=self.wind_speed, wind_direction=self.wind_direction,
                       turbulence_intensity=self.turbulence_intensity)

    @classmethod
    def from_table(cls, wind_directions: ArrayLike, wind_speeds: ArrayLike,
                   freq_table: ArrayLike, ti_table: ArrayLike = 0.06,
                   name: str = "wind rose", drop_zero: bool = True) -> WindRose:
        """A rose from a direction x speed table (FLORIS's ``WindRose`` layout).

        Parameters
        ----------
        wind_directions
            Directions [deg], (D,).
        wind_speeds
            Speeds [m/s], (U,).
        freq_table
            Frequencies [-], (D, U) (normalised here).
        ti_table
            Turbulence intensity [-], scalar or (D, U).
        name
            Identifier.
        drop_zero
            Drop zero-frequency conditions (FLORIS's ``compute_zero_freq_occurrence=False``).
        """
        wd = _column("wind_directions", wind_directions)
        ws = _column("wind_speeds", wind_speeds)
        freq = np.asarray(freq_table, dtype=float)
        if freq.shape != (wd.size, ws.size):
            raise ConfigError("freq_table", f"shape ({wd.size}, {ws.size})", freq.shape)
        ti = np.asarray(ti_table, dtype=float)
        try:
            ti = np.broadcast_to(ti, freq.shape)
        except ValueError as err:
            raise ConfigError("ti_table", f"a scalar or shape {freq.shape}", ti.shape) from err
        grid_wd, grid_ws = np.meshgrid(wd, ws, indexing="ij")
        rose = cls(grid_wd.ravel(), grid_ws.ravel(), ti.ravel(), freq.ravel(), name)
        return rose.without_zero_frequencies() if drop_zero else rose

    @classmethod
    def from_floris(cls, source: Any, drop_zero: bool = True) -> WindRose:
        """A rose from a FLORIS ``WindRose`` object or a mapping of its fields.

        Parameters
        ----------
        source
            Anything with ``wind_directions``, ``wind_speeds``, ``freq_table`` and ``ti_table``
            (attributes or keys).
        drop_zero
            Drop zero-frequency conditions.
        """
        def get(key: str) -> Any:
            if isinstance(source, dict):
                if key not in source:
                    raise ConfigError(f"wind rose.{key}", "a value (missing)", sorted(source))
                return source[key]
            return getattr(source, key)

        return cls.from_table(get("wind_directions"), get("wind_speeds"), get("freq_table"),
                              get("ti_table"), drop_zero=drop_zero)

    @classmethod
    def from_csv(cls, source: str | Path, ti: float = 0.06) -> WindRose:
        """A rose or time series from a CSV file (``#`` lines are comments).

        Parameters
        ----------
        source
            Path of the CSV: columns ``wind_direction`` [deg], ``wind_speed`` [m/s], optional
            ``turbulence_intensity`` [-] and ``frequency`` [-] (without it every row weighs
            the same: a time series).
        ti
            Turbulence intensity where the file has no column of it [-].
        """
        path = Path(source)
        text = "\n".join(line for line in path.read_text().splitlines()
                         if line.strip() and not line.startswith("#"))
        rows = list(csv.DictReader(io.StringIO(text)))
        if not rows:
            raise ConfigError(str(path), "a header and at least one row", "an empty table")
        cols = {k.strip(): k for k in rows[0]}
        for need in ("wind_direction", "wind_speed"):
            if need not in cols:
                raise ConfigError(f"{path.name}.{need}", "a column", sorted(cols))

        def col(name: str) -> np.ndarray:
            try:
                return np.array([float(r[cols[name]]) for r in rows])
            except (TypeError, ValueError) as err:
                raise ConfigError(f"{path.name}.{name}", "numbers", name) from err

        return cls(col("wind_direction"), col("wind_speed"),
                   col("turbulence_intensity") if "turbulence_intensity" in cols else ti,
                   col("frequency") if "frequency" in cols else np.ones(len(rows)),
                   name=path.stem)

    @classmethod
    def from_windio(cls, source: str | Path | dict, ti: float = 0.06) -> WindRose:
        """A rose from a windIO energy-resource file or mapping.

        Reads ``wind_resource`` (at the top or under ``energy_resource``, ``site`` or
        ``site.energy_resource``): ``wind_direction`` [deg], ``wind_speed`` [m/s] (list or
        scalar), and either ``probability`` (``data`` with ``dims`` ``[wind_direction]``,
        ``[wind_speed]`` or ``[wind_direction, wind_speed]``), or a Weibull distribution per
        sector (``sector_probability``, ``weibull_a`` [m/s], ``weibull_k`` [-] over
        ``[wind_direction]``, discretised on ``wind_speed`` with bins between midpoints,
        default speeds 0.5..29.5 m/s), or neither (a time series of equal weights).
        ``turbulence_intensity`` is a number or ``{data, dims}`` over the same dimensions.

        Parameters
        ----------
        source
            Path of the YAML file, or its content as a mapping.
        ti
            Turbulence intensity where the file gives none [-].
        """
        if isinstance(source, dict):
            data, name = source, "windio"
        else:
            from robustwf.errors import read_yaml

            data, name = read_yaml(source, "rose"), Path(source).stem
            if not isinstance(data, dict):
                raise ConfigError(str(source), "a windIO energy-resource mapping",
                                  type(data).__name__)
        res = _find_resource(data)
        if "wind_direction" not in res:
            raise ConfigError("wind_resource.wind_direction", "a list [deg] (missing)", sorted(res))
        wd = _column("wind_resource.wind_direction", res["wind_direction"])
        if "probability" in res:
            ws = _column("wind_resource.wind_speed", res.get("wind_speed", 8.0))
            prob = _on_grid("probability", res["probability"], wd, ws)
            t = _on_grid("turbulence_intensity", res.get("turbulence_intensity", ti), wd, ws)
            return replace(cls.from_table(wd, ws, prob, t), name=name)
        if "weibull_a" in res:
            ws = _column("wind_resource.wind_speed",
                         res.get("wind_speed", np.arange(0.5, 30.0, 1.0)))
            sector = _on_grid("sector_probability", res.get("sector_probability", 1.0), wd, ws)
            a = _on_grid("weibull_a", res["weibull_a"], wd, ws)
            k = _on_grid("weibull_k", res["weibull_k"], wd, ws)
            edges = np.concatenate([[max(0.0, ws[0] - 0.5 * (ws[1] - ws[0]) if ws.size > 1
                                         else 0.0)], 0.5 * (ws[1:] + ws[:-1]),
                                    [ws[-1] + (0.5 * (ws[-1] - ws[-2]) if ws.size > 1
                                               else ws[-1])]])

            def cdf(u: np.ndarray) -> np.ndarray:
                return 1.0 - np.exp(-((u / a) ** k))

            prob = sector[:, :1] * (cdf(edges[1:][None, :]) - cdf(edges[:-1][None, :]))
            t = _on_grid("turbulence_intensity", res.get("turbulence_intensity", ti), wd, ws)
            return replace(cls.from_table(wd, ws, prob, t), name=name)
        ws = _column("wind_resource.wind_speed", res.get("wind_speed", []))
        t = res.get("turbulence_intensity", ti)
        t = t["data"] if isinstance(t, dict) else t
        return cls(wd, ws, np.asarray(t, dtype=float), np.ones(max(wd.size, ws.size)), name)


def _find_resource(data: Any) -> dict:
    node = data
    for key in ("site", "energy_resource"):
        if isinstance(node, dict) and key in node:
            node = node[key]
    if isinstance(node, dict) and "wind_resource" in node:
        node = node["wind_resource"]
    if not isinstance(node, dict):
        raise ConfigError("wind_resource", "a mapping", type(node).__name__)
    return node


def _on_grid(name: str, spec: Any, wd: np.ndarray, ws: np.ndarray) -> np.ndarray:
    """A windIO ``{data, dims}`` field (or a number) broadcast to the (D, U) grid."""
    if not isinstance(spec, dict):
        return np.broadcast_to(np.asarray(spec, dtype=float), (wd.size, ws.size)).copy()
    if "data" not in spec:
        raise ConfigError(f"wind_resource.{name}.data", "a value (missing)", sorted(spec))
    dims = list(spec.get("dims", []))
    arr = np.asarray(spec["data"], dtype=float)
    sizes = {"wind_direction": wd.size, "wind_speed": ws.size}
    if any(d not in sizes for d in dims) or arr.shape != tuple(sizes[d] for d in dims):
        raise ConfigError(f"wind_resource.{name}", "data of the shape of its dims over "
                          "wind_direction and wind_speed", {"dims": dims, "shape": arr.shape})
    if dims == ["wind_speed", "wind_direction"]:
        arr = arr.T
    elif dims == ["wind_direction"]:
        arr = arr[:, None]
    elif dims == ["wind_speed"]:
        arr = arr[None, :]
    return np.broadcast_to(arr, (wd.size, ws.size)).copy()


def load_wind_rose(source: str | Path | dict | WindRose, ti: float = 0.06) -> WindRose:
    """A wind rose from a file or mapping, its format told by its suffix and keys.

    ``.csv`` is :meth:`WindRose.from_csv`; a YAML or mapping with ``wind_directions`` and
    ``freq_table`` is FLORIS's layout (:meth:`WindRose.from_floris`); any other YAML or mapping
    is windIO (:meth:`WindRose.from_windio`).

    Parameters
    ----------
    source
        The file, its content as a mapping, or a :class:`WindRose` (returned as is).
    ti
        Turbulence intensity where the source gives none [-].
    """
    if isinstance(source, WindRose):
        return source
    if not isinstance(source, dict):
        path = Path(source)
        if not path.is_file():
            raise ConfigError("rose", "an existing CSV or YAML file", str(source))
        if path.suffix.lower() == ".csv":
            return WindRose.from_csv(path, ti)
        from robustwf.errors import read_yaml

        data = read_yaml(path, "rose")
        if not isinstance(data, dict):
            raise ConfigError(str(path), "a windIO energy-resource or FLORIS WindRose mapping",
                              type(data).__name__)
        if {"wind_directions", "freq_table"} <= set(data):
            return replace(WindRose.from_floris(data), name=path.stem)
        return replace(WindRose.from_windio(data, ti), name=path.stem)
    if {"wind_directions", "freq_table"} <= set(source):
        return WindRose.from_floris(source)
    return WindRose.from_windio(source, ti)


@dataclass(frozen=True)
class AEPResult:
    """The AEP of a farm over a wind rose, per condition and in total.

    Parameters
    ----------
    rose
        The conditions (C of them).
    turbine_power
        Turbine power [W], (C, T), with ``yaw``.
    yaw
        Yaw misalignment [deg], (C, T): zero without steering.
    baseline_turbine_power
        Turbine power at zero yaw [W], (C, T).
    hours_per_year
        Hours per year of the AEP [h].
    wall_time
        Seconds the computation took [s].
    steering
        Whether ``yaw`` was optimised.
    info
        Further numbers for :meth:`summary` (a caller's labels, timings).
    """

    rose: WindRose
    turbine_power: np.ndarray
    yaw: np.ndarray
    baseline_turbine_power: np.ndarray
    hours_per_year: float = HOURS_PER_YEAR
    wall_time: float = 0.0
    steering: bool = False
    info: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def farm_power(self) -> np.ndarray:
        """Farm power per condition [W], (C,)."""
        return self.turbine_power.sum(axis=1)

    @property
    def baseline_farm_power(self) -> np.ndarray:
        """Farm power per condition at zero yaw [W], (C,)."""
        return self.baseline_turbine_power.sum(axis=1)

    @property
    def energy(self) -> np.ndarray:
        """Energy per condition per year [Wh], (C,): ``hours * f_c * P_c``."""
        return self.hours_per_year * self.rose.frequency * self.farm_power

    @property
    def baseline_energy(self) -> np.ndarray:
        """Energy per condition per year at zero yaw [Wh], (C,)."""
        return self.hours_per_year * self.rose.frequency * self.baseline_farm_power

    @property
    def aep(self) -> float:
        """Annual energy production [Wh]."""
        return float(self.energy.sum())

    @property
    def baseline_aep(self) -> float:
        """Annual energy production at zero yaw [Wh]."""
        return float(self.baseline_energy.sum())

    @property
    def gain(self) -> float:
        """Relative AEP gain from steering [-]."""
        base = self.baseline_aep
        return self.aep / base - 1.0 if base > 0 else 0.0

    def by_direction(self) -> dict[str, np.ndarray]:
        """Energy per wind direction: ``wind_direction`` [deg], ``energy`` and
        ``baseline_energy`` [Wh] and ``gain`` [-], each (D,) over the rose's directions."""
        wd, inverse = np.unique(self.rose.wind_direction, return_inverse=True)
        energy = np.bincount(inverse, self.energy, wd.size)
        base = np.bincount(inverse, self.baseline_energy, wd.size)
        gain = np.divide(energy - base, base, out=np.zeros_like(base), where=base > 0)
        return {"wind_direction": wd, "energy": energy, "baseline_energy": base, "gain": gain}

    def summary(self) -> dict[str, Any]:
        """Totals as plain numbers: AEP and baseline AEP [GWh], gain [%], conditions, wall
        time [s]."""
        return {"rose": self.rose.name, "conditions": self.rose.n_conditions,
                "aep_GWh": self.aep / 1e9, "baseline_aep_GWh": self.baseline_aep / 1e9,
                "gain_percent": 100.0 * self.gain, "steering": self.steering,
                "wall_time_s": self.wall_time, **self.info}


def annual_energy(
    farm: Farm,
    model: str | WakeModel | None,
    rose: WindRose | str | Path | dict,
    *,
    steering: bool = False,
    yaw: ArrayLike | None = None,
    base: Inflow | None = None,
    rotor_grid: RotorGrid | None = None,
    hours_per_year: float = HOURS_PER_YEAR,
    **steering_options: Any,
) -> AEPResult:
    """The AEP of ``farm`` over ``rose`` [Wh], with and without wake steering.

    Parameters
    ----------
    farm
        Layout and turbine.
    model
        Wake model or its name (``"floris-gauss"`` reproduces FLORIS 4.7's ``gauss``).
    rose
        The wind conditions (:func:`load_wind_rose` reads files and mappings).
    steering
        Optimise the yaw per condition (:func:`robustwf.lut.steering_yaw`).
    yaw
        Given yaw per condition [deg], (C, T) or (T,), instead of optimising it.
    base
        Air density, shear and reference height (default :class:`~robustwf.solver.Inflow`'s:
        shear 0.12 with the hub as reference, FLORIS's defaults).
    rotor_grid
        Rotor points (default 3 x 3, FLORIS's ``turbine_grid_points = 3``).
    hours_per_year
        Hours per year [h].
    **steering_options
        Keyword arguments of :func:`robustwf.lut.steering_yaw` (``method``, ``sigma``,
        ``bounds``, ``executor``, ...).

    Returns
    -------
    AEPResult
    """
    start = time.perf_counter()
    rose = load_wind_rose(rose)
    model = get_model(model)
    base = base or Inflow()
    check_positive("hours_per_year", hours_per_year, unit="h")
    if steering and yaw is not None:
        raise InputError("yaw", "None when steering=True (the yaw is optimised)", "an array")
    n_c, n_t = rose.n_conditions, farm.n_turbines
    baseline = _turbine_power(farm, model, rose, np.zeros((n_c, n_t)), base, rotor_grid)
    if steering:
        yaw = steering_yaw(farm, model, rose.wind_speed, rose.wind_direction,
                           rose.turbulence_intensity, base=base, rotor_grid=rotor_grid,
                           **steering_options)
    elif steering_options:
        raise InputError("steering_options", "none without steering", sorted(steering_options))
    if yaw is None:
        return AEPResult(rose, baseline, np.zeros((n_c, n_t)), baseline, float(hours_per_year),
                         time.perf_counter() - start, False)
    try:
        yaw = np.array(np.broadcast_to(np.asarray(yaw, dtype=float), (n_c, n_t)))
    except ValueError as err:
        raise InputError("yaw", f"({n_c}, {n_t}) or ({n_t},) [deg]", np.shape(yaw)) from err
    power = _turbine_power(farm, model, rose, yaw, base, rotor_grid)
    return AEPResult(rose, power, yaw, baseline, float(hours_per_year),
                     time.perf_counter() - start, bool(steering))


def _turbine_power(farm: Farm, model: WakeModel, rose: WindRose, yaw: np.ndarray, base: Inflow,
                   rotor_grid: RotorGrid | CubatureGrid | PolarGrid | None) -> np.ndarray:
    """Turbine power [W], (C, T), at yaw (C, T) [deg]: one batched solve of the distinct
    conditions that are not calm (:func:`_calm`, with every yaw within +-90 deg), their rows
    copied to their repeats, and 0 for the calm ones."""
    first, inverse = _distinct_rows(np.column_stack(
        [rose.wind_direction, rose.wind_speed, rose.turbulence_intensity, yaw]))
    live = ~(_calm(farm, rose.wind_speed[first], base, rotor_grid)
             & np.all(np.abs(yaw[first]) < 90.0, axis=1))
    if np.all(live) and first.size == rose.n_conditions:
        return evaluate(farm, rose.inflow(base), Controls(yaw), model, rotor_grid).power
    power = np.zeros((first.size, farm.n_turbines))
    if np.any(live):
        solve = first[live]
        inflow = replace(base, wind_speed=rose.wind_speed[solve],
                         wind_direction=rose.wind_direction[solve],
                         turbulence_intensity=rose.turbulence_intensity[solve])
        power[live] = evaluate(farm, inflow, Controls(yaw[solve]), model, rotor_grid).power
    return power[inverse]


def _distinct_rows(table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The first index of each distinct row of ``table`` (C, K), rows equal bit for bit, and
    each row's position in that list, (C,)."""
    bits = np.ascontiguousarray(table, dtype=float).view(np.int64)
    order = np.lexsort(bits.T[::-1])
    ranked = bits[order]
    new = np.ones(order.size, dtype=bool)
    new[1:] = (ranked[1:] != ranked[:-1]).any(axis=1)
    position = np.empty(order.size, dtype=np.intp)
    position[order] = np.cumsum(new) - 1
    return order[new], position


def _calm(farm: Farm, wind_speed: np.ndarray, base: Inflow,
          rotor_grid: RotorGrid | CubatureGrid | PolarGrid | None) -> np.ndarray:
    """Whether no turbine can make power at each reference wind speed [m/s], (C,).

    The power is interpolated in the table at ``u cbrt(rho / rho_ref) cos(gamma)**(p/3)`` with
    ``u`` the rotor's cubic mean speed, at most the undisturbed speed at its highest point (wakes
    only slow the wind); the table gives 0 up to the speed below its first positive power. A
    condition is calm where that bound, with a margin of 1e-6 for rounding, stays below it.
    """
    turbine = farm.turbine
    on = np.flatnonzero(turbine.power > 0)
    if turbine.cosine_loss_exponent < 0 or on.size == 0:
        return np.full(wind_speed.shape, on.size == 0)
    still = float(turbine.wind_speed[max(on[0] - 1, 0)])
    _, dz = (rotor_grid or RotorGrid()).offsets(turbine.rotor_diameter)
    hub = turbine.hub_height
    z_ref = hub if base.reference_height is None else base.reference_height
    shear = float(base.shear_exponent)
    z_top = hub + float(np.max(dz) if shear >= 0 else np.min(dz))
    if z_top <= 0.0:
        return np.zeros(wind_speed.shape, dtype=bool)
    top = (z_top / z_ref) ** shear * (base.air_density / turbine.ref_air_density) ** (1.0 / 3.0)
    return wind_speed * (top * (1.0 + 1e-6)) < still
