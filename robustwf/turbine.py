"""Turbine model: power, thrust coefficient and axial induction from tables.

A :class:`Turbine` holds the power and thrust-coefficient curves versus hub-height wind speed
and, optionally, Cp/Ct tables versus blade pitch for derating. The physics are the pure
functions :func:`power`, :func:`thrust_coefficient` and :func:`axial_induction`; they take
arrays of any shape and broadcast.

Operation model (FLORIS's ``cosine-loss``):

- rotor-effective speed for power ``u_p = u * (rho / rho_ref)**(1/3) * cos(gamma)**(pP/3)``
  and ``P = P_curve(u_p) * r_Cp(pitch, u)`` [W], so that ``P ~ cos(gamma)**pP`` below rated
  (pP = 1.88 default);
- ``Ct = Ct_curve(u) * cos(gamma) * r_Ct(pitch, u)`` [-] (thrust along the rotor axis,
  projected on the wind);
- ``r_Cp``/``r_Ct`` are the derating ratios ``Cp(pitch, u) / Cp(0, u)`` of the pitch table
  (FLORISSE_M), equal to 1 at zero pitch, so that at zero pitch the model is FLORIS's exactly.

Sources: FLORIS v4.7 ``floris/core/turbine/operation_models.py`` (BSD-3-Clause);
FLORISSE_M ``nrel5mw_cpct.m`` (MIT). Table licences are in ``data/LICENSES.md``.
"""

from __future__ import annotations

import csv
import functools
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from robustwf.datafiles import data_path
from robustwf.errors import (
    ConfigError,
    InputError,
    check_finite,
    check_positive,
    check_range,
    read_yaml,
)

__all__ = [
    "Turbine",
    "PitchTable",
    "power",
    "thrust_coefficient",
    "axial_induction",
    "nrel5mw",
    "load_windio_turbine",
    "read_table",
    "power_coefficient",
    "BETZ_LIMIT",
    "BETZ_TOLERANCE",
    "CT_MAX",
    "MAX_SIZE_M",
]


def read_table(name: str) -> tuple[dict[str, np.ndarray], list[str]]:
    """Read a shipped CSV table from ``data/``: columns as arrays and the ``#`` header lines.

    Parameters
    ----------
    name
        File name relative to ``data/``.
    """
    text = data_path(name).read_text()
    comments = [line[1:].strip() for line in text.splitlines() if line.startswith("#")]
    body = "\n".join(line for line in text.splitlines() if not line.startswith("#"))
    rows = list(csv.reader(io.StringIO(body)))
    header, values = rows[0], np.array(rows[1:], dtype=float)
    return {h: values[:, i] for i, h in enumerate(header)}, comments


@dataclass(frozen=True)
class PitchTable:
    """Cp and Ct versus blade pitch [deg] and wind speed [m/s] on a regular grid.

    Used only through the derating ratios ``Cp(pitch, u)/Cp(0, u)`` and
    ``Ct(pitch, u)/Ct(0, u)``, capped at 1, tabulated on the same grid and interpolated
    bilinearly (clamped to the grid).

    Parameters
    ----------
    pitch_deg
        Pitch grid [deg], ascending, starting at 0, shape (n_pitch,).
    wind_speed
        Wind-speed grid [m/s], ascending, shape (n_wind_speed,).
    cp, ct
        Power and thrust coefficients [-], shape (n_pitch, n_wind_speed).
    """

    pitch_deg: np.ndarray
    wind_speed: np.ndarray
    cp: np.ndarray  # shape (n_pitch, n_wind_speed)
    ct: np.ndarray

    @functools.cached_property
    def cp_ratio(self) -> np.ndarray:
        """``min(Cp(pitch, u) / Cp(0, u), 1)`` on the grid [-]: derating never adds power
        (above rated the FLORISSE_M table's ratio exceeds 1)."""
        return np.minimum(self.cp / self.cp[0], 1.0)

    @functools.cached_property
    def ct_ratio(self) -> np.ndarray:
        """``min(Ct(pitch, u) / Ct(0, u), 1)`` on the grid [-] (computed once, like
        :attr:`cp_ratio`)."""
        return np.minimum(self.ct / self.ct[0], 1.0)

    def ratios(self, pitch: ArrayLike, wind_speed: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Derating ratios of power and thrust [-], broadcast over the inputs.

        Bilinear on the grid, with the arithmetic of scipy's ``RegularGridInterpolator``
        (``method="linear"``) term for term, so the values equal its values bit for bit
        (``tests/test_turbine.py`` checks that) at a fraction of its per-call cost.

        Parameters
        ----------
        pitch
            Blade pitch [deg].
        wind_speed
            Wind speed [m/s].
        """
        return self.ratio(pitch, wind_speed, "cp"), self.ratio(pitch, wind_speed, "ct")

    def ratio(self, pitch: ArrayLike, wind_speed: ArrayLike, which: str) -> np.ndarray:
        """One derating ratio of :meth:`ratios` [-]: of power (``"cp"``) or thrust (``"ct"``).

        Parameters
        ----------
        pitch
            Blade pitch [deg].
        wind_speed
            Wind speed [m/s].
        which
            ``"cp"`` or ``"ct"``.

        Raises
        ------
        InputError
            ``which`` is neither.
        """
        if which not in ("cp", "ct"):
            raise InputError("which", "'cp' or 'ct'", which)
        p = np.clip(np.asarray(pitch, dtype=float), self.pitch_deg[0], self.pitch_deg[-1])
        u = np.clip(np.asarray(wind_speed, dtype=float), self.wind_speed[0], self.wind_speed[-1])
        p, u = np.broadcast_arrays(p, u)
        i, y0 = _cell(self.pitch_deg, p)
        j, y1 = _cell(self.wind_speed, u)
        flat = self._ratio_tables[0 if which == "cp" else 1]
        k = i * self.wind_speed.size + j
        return _bilinear(flat, k, self.wind_speed.size, y0, y1)

    @functools.cached_property
    def _ratio_tables(self) -> tuple[np.ndarray, np.ndarray]:
        """:attr:`cp_ratio` and :attr:`ct_ratio`, flattened (row-major), computed once."""
        return self.cp_ratio.ravel(), self.ct_ratio.ravel()

    def __getstate__(self) -> dict[str, Any]:
        """The fields only: the cached tables are rebuilt after unpickling."""
        cached = ("cp_ratio", "ct_ratio", "_ratio_tables")
        return {k: v for k, v in self.__dict__.items() if k not in cached}


def _cell(grid: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The grid cell of each ``x`` (clamped into the grid) and the normalised distance from
    its lower node [-], as scipy's ``RegularGridInterpolator`` finds them (the last node
    belongs to the last cell)."""
    i = np.clip(np.searchsorted(grid, x, side="right") - 1, 0, grid.size - 2)
    lo = grid[i]
    return i, (x - lo) / (grid[i + 1] - lo)


def _bilinear(flat: np.ndarray, k: np.ndarray, row: int, y0: np.ndarray, y1: np.ndarray
              ) -> np.ndarray:
    """Bilinear interpolation in a row-major table ``flat`` (rows of ``row`` values; ``k`` the
    flat index of each cell's lower corner), in the order of scipy's ``evaluate_linear_2d``."""
    return (flat.take(k) * (1 - y0) * (1 - y1) + flat.take(k + 1) * (1 - y0) * y1
            + flat.take(k + row) * y0 * (1 - y1) + flat.take(k + row + 1) * y0 * y1)


@dataclass(frozen=True)
class Turbine:
    """A turbine type: geometry and performance tables.

    Parameters
    ----------
    name
        Identifier.
    rotor_diameter
        Rotor diameter D [m].
    hub_height
        Hub height [m].
    wind_speed
        Table wind speeds [m/s], increasing.
    power
        Electrical power at each table wind speed [W].
    ct
        Thrust coefficient at each table wind speed [-] (aligned rotor).
    ref_air_density
        Air density of the tables [kg/m^3].
    cosine_loss_exponent
        pP of the yaw loss ``cos(gamma)**pP`` on power [-].
    pitch_table
        Optional Cp/Ct versus pitch for derating; ``None`` ignores pitch.
    """

    name: str
    rotor_diameter: float
    hub_height: float
    wind_speed: np.ndarray
    power: np.ndarray
    ct: np.ndarray
    ref_air_density: float = 1.225
    cosine_loss_exponent: float = 1.88
    pitch_table: PitchTable | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        for name in ("wind_speed", "power", "ct"):
            arr = np.atleast_1d(check_finite(f"turbine.{name}", getattr(self, name),
                                             error=ConfigError))
            if arr.ndim != 1 or arr.size < 2:
                raise ConfigError(
                    f"turbine.{name}", "a 1-D table of at least 2 finite numbers", arr
                )
            object.__setattr__(self, name, arr)
        if not (self.wind_speed.size == self.power.size == self.ct.size):
            raise ConfigError(
                "turbine tables",
                "wind_speed, power and ct of equal length",
                (self.wind_speed.size, self.power.size, self.ct.size),
            )
        if np.any(np.diff(self.wind_speed) <= 0):
            raise ConfigError("turbine.wind_speed", "strictly increasing values", self.wind_speed)
        for name, unit in (("rotor_diameter", "m"), ("hub_height", "m"),
                           ("ref_air_density", "kg/m^3")):
            if np.ndim(getattr(self, name)) != 0:
                raise ConfigError(f"turbine.{name}", f"one number [{unit}]", getattr(self, name))
            check_positive(f"turbine.{name}", getattr(self, name), error=ConfigError, unit=unit)
        for name in ("rotor_diameter", "hub_height"):
            check_range(f"turbine.{name}", getattr(self, name), 0.0, MAX_SIZE_M, closed="right",
                        error=ConfigError, unit="m")
        _check_physics(self)

    @property
    def rotor_area(self) -> float:
        """Swept area [m^2]."""
        return float(np.pi * self.rotor_diameter**2 / 4.0)

    def replace(self, **changes: Any) -> Turbine:
        """A copy with some attributes changed.

        Parameters
        ----------
        **changes
            New values of fields by name.
        """
        from dataclasses import replace

        return replace(self, **changes)


#: largest rotor diameter and hub height [m]: four times today's largest rotors (~260 m)
MAX_SIZE_M = 1000.0

#: the Betz limit: no rotor extracts more than 16/27 of the kinetic energy flux through it
BETZ_LIMIT = 16.0 / 27.0

#: relative tolerance of the Betz check: tabulated curves are rounded and interpolated, and a
#: power curve measured at another density than ``ref_air_density`` reads a little high
BETZ_TOLERANCE = 0.02

#: largest thrust coefficient [-]: momentum theory with Glauert's empirical correction (Buhl
#: 2005) reaches Ct = 2 at full axial induction (a = 1)
CT_MAX = 2.0


def power_coefficient(turbine: Turbine) -> np.ndarray:
    """The power coefficient of the table, ``P / (rho A u^3 / 2)`` [-] at ``ref_air_density``;
    where the energy flux is 0 (no wind, or a rotor too small to have an area in floating
    point), 0 for no power and infinite for some.

    Parameters
    ----------
    turbine
        The turbine type.

    Returns
    -------
    numpy.ndarray
        Cp at each table wind speed, shape of ``turbine.wind_speed``.
    """
    u = turbine.wind_speed
    flux = 0.5 * turbine.ref_air_density * turbine.rotor_area * u**3
    none = np.where(turbine.power > 0, np.inf, 0.0)  # power from no energy flux
    return np.divide(turbine.power, flux, out=none, where=flux > 0)


def _check_physics(turbine: Turbine) -> None:
    """``ConfigError`` unless the tables can be right: power >= 0, Cp <= Betz (within
    :data:`BETZ_TOLERANCE`), 0 <= Ct <= :data:`CT_MAX`."""
    if np.any(turbine.power < 0):
        raise ConfigError("turbine.power", "non-negative powers [W]", turbine.power)
    if np.any(turbine.wind_speed < 0):
        raise ConfigError("turbine.wind_speed", "non-negative wind speeds [m/s]",
                          turbine.wind_speed)
    cp = power_coefficient(turbine)
    limit = BETZ_LIMIT * (1.0 + BETZ_TOLERANCE)
    if np.any(cp > limit):
        k = int(np.argmax(cp))
        raise ConfigError(
            "turbine.power",
            f"a power coefficient within the Betz limit 16/27 (+{BETZ_TOLERANCE:.0%}) for the "
            f"rotor diameter {turbine.rotor_diameter:g} m",
            f"Cp = {cp[k]:.4g} at {turbine.wind_speed[k]:g} m/s",
        )
    if np.any((turbine.ct < 0) | (turbine.ct > CT_MAX)):
        raise ConfigError("turbine.ct", f"thrust coefficients in [0, {CT_MAX:g}]", turbine.ct)


def _interp(x: np.ndarray, xp: np.ndarray, fp: np.ndarray, fill: float) -> np.ndarray:
    return np.interp(x, xp, fp, left=fill, right=fill)


def power(
    turbine: Turbine,
    rotor_speed: ArrayLike,
    yaw: ArrayLike = 0.0,
    pitch: ArrayLike = 0.0,
    air_density: ArrayLike | None = None,
) -> np.ndarray:
    """Electrical power [W].

    Parameters
    ----------
    turbine
        The turbine type.
    rotor_speed
        Rotor-averaged (cubic mean) wind speed [m/s].
    yaw
        Yaw misalignment [deg].
    pitch
        Collective blade pitch above the optimal schedule [deg]; needs a pitch table.
    air_density
        Air density [kg/m^3]; ``None`` means the tables' reference density.
    """
    u = np.asarray(rotor_speed, dtype=float)
    gamma = np.deg2rad(np.asarray(yaw, dtype=float))
    rho = turbine.ref_air_density if air_density is None else np.asarray(air_density, dtype=float)
    u_eff = (
        u
        * np.cbrt(rho / turbine.ref_air_density)
        * np.cos(gamma) ** (turbine.cosine_loss_exponent / 3.0)
    )
    p = _interp(u_eff, turbine.wind_speed, turbine.power, 0.0)
    if turbine.pitch_table is not None and np.any(np.asarray(pitch) != 0):
        p = p * turbine.pitch_table.ratio(pitch, u, "cp")
    return p


def thrust_coefficient(
    turbine: Turbine, rotor_speed: ArrayLike, yaw: ArrayLike = 0.0, pitch: ArrayLike = 0.0
) -> np.ndarray:
    """Thrust coefficient projected on the wind, ``Ct(u) * cos(gamma)`` [-], in [1e-4, 0.9999].

    Parameters
    ----------
    turbine
        The turbine type.
    rotor_speed
        Rotor-averaged wind speed [m/s].
    yaw
        Yaw misalignment [deg].
    pitch
        Blade pitch [deg] (derating ratio of the pitch table).
    """
    u = np.asarray(rotor_speed, dtype=float)
    ct = np.clip(_interp(u, turbine.wind_speed, turbine.ct, 1e-4), 1e-4, 0.9999)
    if turbine.pitch_table is not None and np.any(np.asarray(pitch) != 0):
        ct = np.clip(ct * turbine.pitch_table.ratio(pitch, u, "ct"), 1e-4, 0.9999)
    return ct * np.cos(np.deg2rad(np.asarray(yaw, dtype=float)))


def axial_induction(ct: ArrayLike, yaw: ArrayLike = 0.0) -> np.ndarray:
    """Axial induction [-] from the projected thrust coefficient and the yaw.

    ``a = (1 - sqrt(1 - ct*cos(gamma))) / (2 cos(gamma))`` (FLORIS's cosine-loss model).

    Parameters
    ----------
    ct
        Thrust coefficient projected on the wind [-].
    yaw
        Yaw misalignment gamma [deg].
    """
    c = np.cos(np.deg2rad(np.asarray(yaw, dtype=float)))
    return 0.5 / c * (1.0 - np.sqrt(1.0 - np.asarray(ct, dtype=float) * c))


def _sorted_unique(values: np.ndarray) -> np.ndarray:
    """``np.unique`` of finite values (the same sort and mask; ``np.unique`` itself imports
    ``numpy.ma``, ~20 ms of a one-shot command's start-up)."""
    a = np.sort(values)
    return a[np.concatenate(([True], a[1:] != a[:-1]))]


def _nrel5mw_pitch_table() -> PitchTable:
    cols, _ = read_table("nrel5mw_cpct_pitch.csv")
    pitch = _sorted_unique(cols["pitch_deg"])
    ws = _sorted_unique(cols["wind_speed_m_s"])
    shape = (pitch.size, ws.size)
    order = np.lexsort((cols["wind_speed_m_s"], cols["pitch_deg"]))
    if order.size != pitch.size * ws.size:
        raise ConfigError("nrel5mw_cpct_pitch.csv", "a full pitch x wind-speed grid", order.size)
    return PitchTable(
        pitch_deg=pitch,
        wind_speed=ws,
        cp=cols["Cp"][order].reshape(shape),
        ct=cols["Ct"][order].reshape(shape),
    )


def nrel5mw(rotor_diameter: float | None = None, hub_height: float = 90.0) -> Turbine:
    """The NREL 5-MW reference turbine of FLORIS v4.7 (D = 125.88 m, hub 90 m).

    Power and thrust curves from ``data/nrel5mw_power_thrust.csv`` (FLORIS, BSD-3-Clause);
    pitch derating from ``data/nrel5mw_cpct_pitch.csv`` (FLORISSE_M, MIT).

    Parameters
    ----------
    rotor_diameter
        Override of the rotor diameter [m] (the paper's surrogate used 126.4 m).
    hub_height
        Hub height [m].
    """
    cols, _ = read_table("nrel5mw_power_thrust.csv")
    return Turbine(
        name="nrel_5MW",
        rotor_diameter=125.88 if rotor_diameter is None else float(rotor_diameter),
        hub_height=float(hub_height),
        wind_speed=cols["wind_speed_m_s"],
        power=cols["power_kW"] * 1e3,
        ct=cols["thrust_coefficient"],
        ref_air_density=1.225,
        cosine_loss_exponent=1.88,
        pitch_table=_nrel5mw_pitch_table(),
    )


_WINDIO_TURBINE_KEYS = {
    "name",
    "hub_height",
    "rotor_diameter",
    "performance",
    "cost",
    "description",
}
_WINDIO_PERFORMANCE_KEYS = {
    "power_curve",
    "Cp_curve",
    "Ct_curve",
    "rated_power",
    "cutin_wind_speed",
    "cutout_wind_speed",
    "rated_wind_speed",
}


def _curve(mapping: Any, where: str, xkey: str, ykey: str) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(mapping, dict):
        raise ConfigError(where, f"a mapping with {xkey!r} and {ykey!r}", mapping)
    for key in (xkey, ykey):
        if key not in mapping:
            raise ConfigError(f"{where}.{key}", "a list of numbers (missing)", sorted(mapping))
    unknown = set(mapping) - {xkey, ykey}
    if unknown:
        raise ConfigError(where, f"only {xkey!r} and {ykey!r}", sorted(unknown))
    try:
        x = np.asarray(mapping[xkey], dtype=float)
        y = np.asarray(mapping[ykey], dtype=float)
    except (TypeError, ValueError) as err:
        raise ConfigError(where, "lists of numbers", mapping) from err
    if x.shape != y.shape or x.ndim != 1:
        raise ConfigError(where, f"{xkey} and {ykey} of equal length", (x.shape, y.shape))
    return x, y


def load_windio_turbine(source: str | Path | dict, ref_air_density: float = 1.225) -> Turbine:
    """Load a turbine from a windIO ``turbine`` YAML file or mapping.

    Reads ``name``, ``hub_height`` [m], ``rotor_diameter`` [m] and ``performance`` with
    ``Ct_curve`` (``Ct_wind_speeds``, ``Ct_values``) and either ``power_curve``
    (``power_wind_speeds``, ``power_values`` [W]) or ``Cp_curve`` (``Cp_wind_speeds``,
    ``Cp_values``). Unknown keys and missing fields raise :class:`ConfigError`.

    Parameters
    ----------
    source
        Path of the YAML file, or its content as a mapping.
    ref_air_density
        Air density the power curve refers to [kg/m^3].
    """
    if isinstance(source, dict):
        data = source
    else:
        data = read_yaml(source, "turbine")
    if not isinstance(data, dict):
        raise ConfigError("turbine", "a mapping", type(data).__name__)
    unknown = set(data) - _WINDIO_TURBINE_KEYS
    if unknown:
        raise ConfigError("turbine", f"keys among {sorted(_WINDIO_TURBINE_KEYS)}", sorted(unknown))
    for key in ("hub_height", "rotor_diameter", "performance"):
        if key not in data:
            raise ConfigError(f"turbine.{key}", "a value (missing)", sorted(data))
    perf = data["performance"]
    if not isinstance(perf, dict):
        raise ConfigError("turbine.performance", "a mapping", perf)
    unknown = set(perf) - _WINDIO_PERFORMANCE_KEYS
    if unknown:
        raise ConfigError(
            "turbine.performance", f"keys among {sorted(_WINDIO_PERFORMANCE_KEYS)}", sorted(unknown)
        )
    if "Ct_curve" not in perf:
        raise ConfigError("turbine.performance.Ct_curve", "a Ct curve (missing)", sorted(perf))
    d = check_positive("turbine.rotor_diameter", data["rotor_diameter"], error=ConfigError,
                       unit="m")
    hub = check_positive("turbine.hub_height", data["hub_height"], error=ConfigError, unit="m")
    ws_ct, ct = _curve(
        perf["Ct_curve"], "turbine.performance.Ct_curve", "Ct_wind_speeds", "Ct_values"
    )
    if "power_curve" in perf:
        ws_p, p = _curve(
            perf["power_curve"],
            "turbine.performance.power_curve",
            "power_wind_speeds",
            "power_values",
        )
    elif "Cp_curve" in perf:
        ws_p, cp = _curve(
            perf["Cp_curve"], "turbine.performance.Cp_curve", "Cp_wind_speeds", "Cp_values"
        )
        p = 0.5 * ref_air_density * np.pi * d**2 / 4.0 * cp * ws_p**3
    else:
        raise ConfigError(
            "turbine.performance", "'power_curve' or 'Cp_curve' (both missing)", sorted(perf)
        )
    ws = np.union1d(ws_p, ws_ct)
    return Turbine(
        name=str(data.get("name", "windio")),
        rotor_diameter=d,
        hub_height=hub,
        wind_speed=ws,
        power=np.interp(ws, ws_p, p),
        ct=np.interp(ws, ws_ct, ct),
        ref_air_density=ref_air_density,
    )
