"""The closed-loop wind farm controller of the 2019 tutorial: estimate, optimise, hold.

:class:`WindFarmController` is a :class:`~robustwf.link.controller.SupervisoryController`: the
link server calls :meth:`~WindFarmController.update` once per time step with the turbine
measurements. The loop (Doekemeijer et al. 2019, Section "Closed-loop controller synthesis"):

1. greedy (yaw 0 relative to the nominal wind direction) until the first update;
2. every control period (600 s) from the first update: estimate the ambient state
   Xi = [U, I, phi] from the last window of measurements (batch weighted least squares or
   UKF), optimise the yaw angles for it (deterministic, sigma = 0, or robust over the wind
   direction with sigma = 6 deg / sqrt(N_t)), then hold;
3. the set-points move towards the new optimum at a limited rate (deg/s).

Variants (:data:`VARIANTS`): ``greedy``; ``open-loop`` (one fixed, wrong Xi, sigma = 0);
``closed-loop`` (deterministic); ``robust`` (closed loop, robust); ``lut`` (the industry's
baseline: the yaw looked up in a robust wake-steering table, :mod:`robustwf.lut`, instead of
optimised). Everything else comes from the case file's ``controller`` section.

The ``lut`` variant (``controller.lut_*`` keys, :class:`ControllerSettings`):

- inflow of the lookup (``lut_inflow``): ``"estimated"`` (default) the estimated Xi, from the
  same estimator and direction readings as the closed loop (an estimate that is not credible
  holds the set-points, as there); ``"nominal"`` the case's nominal inflow (no estimator);
- the table: ``lut_file``, a NetCDF file written by ``robustwf lut`` (``robustwf run --lut``),
  refused with a :class:`~robustwf.errors.ConfigError` when its turbines, layout or turbine type
  differ from the case's; otherwise built when the controller starts (:func:`controller_table`)
  from the controller's own surrogate, its yaw bounds and the robust variant's sigma
  (``6 deg / sqrt(N_t)``), on the grid of :func:`lut_grid` around the case's inflow and over
  the estimator's bounds, and cached for the process, so the runs of a study build it once;
- the lookup interpolates the table (:meth:`robustwf.lut.YawTable.yaw`: trilinear, periodic in
  direction) through :class:`robustwf.lut.Hysteresis`: with ``lut_direction_band`` [deg] the
  direction read is held until the inflow moved further, with ``lut_dead_band`` [deg] the yaw
  until a turbine's new value differs by more (both 0 by default: plain lookup). The yaw is
  relative to the inflow direction used, clipped to ``yaw_bounds``; pitch stays 0.

Per-turbine wind-direction readings (``ControllerSettings.direction_readings``, case key
``controller.direction_readings``), fed to the estimator at each control update:

- ``"measured"``: each turbine's latest reading from the measurements, the field
  ``wind_direction_reading_deg`` (:data:`~robustwf.link.protocol.DIRECTION_READING_FIELD`) of
  the SOWFA layout ``"2019+direction"`` or of the ROSCO link (``NacHeading + NacVane``). The
  plants send their local true direction plus a correlated reading error
  (:mod:`robustwf.plant.inflow`: 6 deg std, 60 s time scale). The reading at the update, not a
  window mean: the paper's per-turbine estimates are taken at the update, and the robust
  sigma = 6 deg / sqrt(N_t) assumes N_t independent errors of 6 deg std each; a 300 s mean of
  a 60 s correlated error would have a smaller std (about 3.4 deg) than the sigma assumes, and
  readings 600 s apart are independent either way.
- ``"synthetic"``: as in the published controller (florisSSC.m), each turbine's reading is
  synthesised at the update as the case's nominal wind direction plus N(0, sigma_turbine^2)
  noise (sigma_turbine = 6 deg, the blade-load estimator of Bertele et al. 2017), from the
  controller's seeded generator; the controller never sees the plant's direction.
- ``"auto"`` (default): measured when the measurements carry the readings, else synthetic (the
  2019 layout carries none).

Seeds: the controller's generator is ``numpy.random.default_rng(seed)``, the root stream of
``SeedSequence(seed)``. ``robustwf run --seed``, :func:`robustwf.closed_loop.run_closed_loop` and
the studies give the controller the run's seed; the plant draws its inflow and reading errors
from the spawned children of the same ``SeedSequence(seed)`` and its power noise from
``default_rng(seed + 7919)``, so one seed fixes every stream and the streams are independent.
"""

from __future__ import annotations

import hashlib
import logging
import math
import pickle
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from robustwf.cases import Case
from robustwf.conventions import wind_direction_from_paper
from robustwf.errors import ConfigError, InputError, check_bounds
from robustwf.estimation.base import ESTIMATOR_KEYS
from robustwf.link.controller import Measurements, Setpoints
from robustwf.link.protocol import DIRECTION_READING_FIELD
from robustwf.lut import Hysteresis, YawTable
from robustwf.optimization.settings import check_optimizer

__all__ = [
    "CONTROLLER_KEYS",
    "DIRECTION_READINGS",
    "LUT_INFLOWS",
    "VARIANTS",
    "ControllerSettings",
    "UpdateRecord",
    "WindFarmController",
    "build_controller_table",
    "cached_table",
    "controller_table",
    "keep_table",
    "lut_grid",
    "table_build_args",
]

log = logging.getLogger(__name__)

VARIANTS = ("greedy", "open-loop", "closed-loop", "robust", "lut")

#: the inflow the ``lut`` variant looks its yaw up for (see the module docstring)
LUT_INFLOWS = ("estimated", "nominal")

#: where the per-turbine wind-direction readings come from (see the module docstring)
DIRECTION_READINGS = ("auto", "measured", "synthetic")

#: ``controller`` keys of a case read into :class:`ControllerSettings` fields of another name
_FIELD_OF_KEY = {
    "control_period": "control_period_s",
    "first_update": "first_update_s",
    "wind_direction_sigma_turbine": "sigma_turbine_deg",
    "robust_points": "robust_points",
    "variant": "variant",
    "estimator": "estimator",
    "yaw_rate": "yaw_rate_deg_s",
    "seed": "seed",
    "direction_readings": "direction_readings",
    "lut_inflow": "lut_inflow",
    "lut_file": "lut_file",
    "lut_direction_band": "lut_direction_band_deg",
    "lut_dead_band": "lut_dead_band_deg",
}

#: keys of a case's ``controller`` section: the loop's (read by
#: :meth:`ControllerSettings.from_case`) and the estimators'
#: (:data:`robustwf.estimation.base.ESTIMATOR_KEYS`)
CONTROLLER_KEYS = frozenset(
    {*_FIELD_OF_KEY, "yaw_bounds", "pitch_bounds", "open_loop_xi"} | ESTIMATOR_KEYS
)


@dataclass(frozen=True)
class ControllerSettings:
    """Settings of the closed loop (units in brackets); defaults from the paper.

    Parameters
    ----------
    variant
        One of :data:`VARIANTS`.
    estimator
        ``"batch"`` (the paper's weighted least squares) or ``"ukf"``.
    control_period_s, first_update_s
        Re-optimisation period [s] and time of the first update [s] (600, 600).
    sigma_deg
        Wind-direction std of the robust optimisation [deg]; ``None`` means
        ``sigma_turbine / sqrt(N_t)`` for ``robust`` and 0 otherwise.
    sigma_turbine_deg
        Std of each turbine's wind-direction estimate [deg] (6).
    robust_points
        Scenarios of the wind-direction distribution (5).
    yaw_bounds
        [deg] (-25, 25).
    pitch_bounds
        ``None`` (pitch held at 0) or ``(low, high)`` [deg] to optimise the collective pitch
        of every turbine together with its yaw (the paper optimised both, 0-5 deg, and found
        zero pitch every time). Pitch set-points take effect at once (no rate limit).
    yaw_rate_deg_s
        Rate limit of the set-points [deg/s] (1; the 2019 SOWFA yaw rate).
    open_loop_xi
        The open-loop controller's fixed Xi: wind-direction offset from nominal in the paper's
        frame [deg] (counter-clockwise, see :mod:`robustwf.conventions`), TI [-], wind speed
        [m/s] (paper: 10 deg, 1 %, 6.5 m/s: wind from 260 deg).
    yaw_frame
        Optimiser frame (``"heading"`` or ``"wind"``).
    objective
        ``"expected"``, ``"cvar"`` or ``"worst"``.
    alpha
        CVaR level [-].
    solver
        Optimiser: ``"fast"`` or ``"scp"``.
    seed
        Seed of the synthetic wind-direction readings (the run's seed in a closed loop).
    direction_readings
        Source of the per-turbine wind-direction readings, one of :data:`DIRECTION_READINGS`:
        ``"measured"`` (the measurements' ``wind_direction_reading_deg``), ``"synthetic"`` (the
        paper's nominal direction plus noise) or ``"auto"`` (measured when the measurements
        carry them).
    lut_inflow
        The ``lut`` variant's lookup inflow, one of :data:`LUT_INFLOWS`: ``"estimated"`` (the
        estimated Xi) or ``"nominal"`` (the case's inflow).
    lut_file
        The ``lut`` variant's table, a NetCDF file written by ``robustwf lut`` (a path relative
        to the working folder); ``None`` builds it from the case (:func:`controller_table`).
    lut_direction_band_deg
        The ``lut`` variant's direction hysteresis half-width [deg] (0: none).
    lut_dead_band_deg
        The ``lut`` variant's yaw dead band [deg] (0: none).
    """

    variant: str = "robust"
    estimator: str = "batch"
    control_period_s: float = 600.0
    first_update_s: float = 600.0
    sigma_deg: float | None = None
    sigma_turbine_deg: float = 6.0
    robust_points: int = 5
    yaw_bounds: tuple[float, float] = (-25.0, 25.0)
    pitch_bounds: tuple[float, float] | None = None
    yaw_rate_deg_s: float = 1.0
    open_loop_xi: tuple[float, float, float] = (10.0, 0.01, 6.5)
    yaw_frame: str = "heading"
    objective: str = "expected"
    alpha: float = 0.9
    solver: str = "fast"
    seed: int = 0
    direction_readings: str = "auto"
    lut_inflow: str = "estimated"
    lut_file: str | Path | None = None
    lut_direction_band_deg: float = 0.0
    lut_dead_band_deg: float = 0.0

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise InputError("variant", f"one of {VARIANTS}", self.variant)
        if self.lut_inflow not in LUT_INFLOWS:
            raise InputError("lut_inflow", f"one of {LUT_INFLOWS}", self.lut_inflow)
        if self.lut_file is not None and not isinstance(self.lut_file, (str, Path)):
            raise InputError("lut_file", "the path of a NetCDF table or None", self.lut_file)
        for name in ("lut_direction_band_deg", "lut_dead_band_deg"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    np.isfinite(value) and value >= 0):
                raise InputError(name, "a non-negative angle [deg]", value)
        if self.direction_readings not in DIRECTION_READINGS:
            raise InputError("direction_readings", f"one of {DIRECTION_READINGS}",
                             self.direction_readings)
        if self.estimator not in ("batch", "ukf"):
            raise InputError("estimator", "'batch' or 'ukf'", self.estimator)
        for name in ("control_period_s", "first_update_s", "sigma_turbine_deg", "yaw_rate_deg_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(name, "a positive number", value)
        if self.sigma_deg is not None and not (np.isfinite(self.sigma_deg) and self.sigma_deg >= 0):
            raise InputError("sigma_deg", "a non-negative number [deg] or None", self.sigma_deg)
        check_bounds("yaw_bounds", self.yaw_bounds)
        if self.pitch_bounds is not None:
            check_bounds("pitch_bounds", self.pitch_bounds)
        check_optimizer(self.objective, self.alpha, self.solver, self.yaw_frame)

    @classmethod
    def from_case(cls, case: Case, **overrides: Any) -> ControllerSettings:
        """Defaults from the case's ``controller`` and ``optimizer`` sections, then overrides.

        ``controller`` keys read here: ``variant``, ``estimator``, ``control_period`` [s],
        ``first_update`` [s], ``wind_direction_sigma_turbine`` [deg], ``robust_points``,
        ``yaw_bounds`` [deg], ``pitch_bounds`` [deg], ``yaw_rate`` [deg/s], ``open_loop_xi``,
        ``seed``, ``direction_readings``, ``lut_inflow``, ``lut_file``,
        ``lut_direction_band`` [deg], ``lut_dead_band`` [deg]; the estimators read
        ``estimator_weights``, ``estimation_window`` [s], ``wind_speed_bounds`` [m/s] and
        ``ti_bounds``. Any other key is an error.
        ``optimizer`` keys: ``objective``, ``alpha``, ``solver``, ``yaw_frame``, ``sigma`` [deg].

        Parameters
        ----------
        case
            The case.
        **overrides
            Settings by field name, applied last.
        """
        section = case.sections.get("controller", {}) or {}
        if not isinstance(section, dict):
            raise ConfigError("case.controller", "a mapping", section)
        optimizer = case.sections.get("optimizer", {}) or {}
        if not isinstance(optimizer, dict):
            raise ConfigError("case.optimizer", "a mapping", optimizer)
        known = {"objective", "alpha", "solver", "yaw_frame", "sigma"}
        if set(optimizer) - known:
            raise ConfigError(
                "case.optimizer", f"keys among {sorted(known)}", sorted(set(optimizer) - known)
            )
        spec: dict[str, Any] = {}
        unknown = set(section) - CONTROLLER_KEYS
        if unknown:
            raise ConfigError(
                "case.controller", f"keys among {sorted(CONTROLLER_KEYS)}", sorted(unknown)
            )
        for key, name in _FIELD_OF_KEY.items():
            if key in section:
                spec[name] = section[key]
        for key in ("objective", "alpha", "solver", "yaw_frame"):
            if key in optimizer:
                spec[key] = optimizer[key]
        if "sigma" in optimizer:
            spec["sigma_deg"] = optimizer["sigma"]
        for key in ("yaw_bounds", "pitch_bounds"):
            if section.get(key) is not None:
                spec[key] = check_bounds(f"case.controller.{key}", section[key], ConfigError)
        if "open_loop_xi" in section:
            xi = section["open_loop_xi"]
            spec["open_loop_xi"] = (
                float(xi["wind_direction_offset"]),
                float(xi["turbulence_intensity"]),
                float(xi["wind_speed"]),
            )
        spec.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**spec)

    def robust_sigma(self, n_turbines: int) -> float:
        """The optimiser's wind-direction std [deg] for this variant.

        ``sigma_deg`` where it is set; otherwise the robust variant's
        ``sigma_turbine_deg / sqrt(n_turbines)`` (the ``lut`` variant's table is robust alike)
        and zero for the others.

        Parameters
        ----------
        n_turbines
            Number of turbines whose direction estimates are averaged.
        """
        if self.sigma_deg is not None:
            return float(self.sigma_deg)
        if self.variant in ("robust", "lut"):
            return self.sigma_turbine_deg / math.sqrt(n_turbines)
        return 0.0


@dataclass(frozen=True)
class UpdateRecord:
    """One control update: when, what was estimated, what was optimised, how long it took.

    Parameters
    ----------
    time_s
        Time of the update [s], from the first request.
    wind_speed_m_s, turbulence_intensity, wind_direction_deg
        The ambient state the optimiser used (estimated, or fixed for open loop) [m/s], [-],
        [deg].
    sigma_deg
        The optimiser's wind-direction standard deviation [deg].
    yaw_deg
        The optimised yaw set-points [deg], (T,), relative to ``wind_direction_deg``.
    pitch_deg
        The optimised (or held) pitch set-points [deg], (T,).
    expected_power_W
        Expected farm power of those set-points [W].
    wall_s
        Wall time of the update [s].
    extra
        Further information by name, empty unless a caller adds some.
    direction_readings_deg
        The per-turbine wind-direction readings the estimator got at this update [deg], (T,);
        ``None`` for open loop.
    direction_readings_source
        ``"measured"`` or ``"synthetic"`` (``""`` for open loop).
    held
        ``True`` when the estimate was not credible (its status not ``"ok"``: no usable
        measurement, or at a bound with a large standard deviation; see
        :data:`robustwf.estimation.result.STATUSES`) and the set-points in force were held;
        ``yaw_deg``/``pitch_deg`` are then the held targets and ``expected_power_W`` is NaN.
    hold_reason
        Why they were held (the estimate's status and reason); empty otherwise.
    lut_inflow
        The ``lut`` variant's lookup inflow (``"estimated"`` or ``"nominal"``; ``""`` for the
        other variants): ``wind_speed_m_s``, ``turbulence_intensity`` and
        ``wind_direction_deg`` are the inflow the table was read for.
    table_yaw_deg
        The ``lut`` variant's table value at that inflow [deg], (T,) (``yaw_deg`` differs from
        it only through the hysteresis and the yaw bounds); ``None`` otherwise.
    lookup_direction_deg
        The direction the table was read at [deg] (the inflow's, or the one the direction
        hysteresis held); NaN for the other variants.
    """

    time_s: float
    wind_speed_m_s: float
    turbulence_intensity: float
    wind_direction_deg: float
    sigma_deg: float
    yaw_deg: np.ndarray
    pitch_deg: np.ndarray
    expected_power_W: float
    wall_s: float
    extra: dict[str, Any] = field(default_factory=dict)
    direction_readings_deg: np.ndarray | None = None
    direction_readings_source: str = ""
    held: bool = False
    hold_reason: str = ""
    lut_inflow: str = ""
    table_yaw_deg: np.ndarray | None = None
    lookup_direction_deg: float = float("nan")


#: half-width of the direction band of :func:`lut_grid` at its fine step [deg]
_LUT_FINE_HALF_WIDTH_DEG = 30.0
#: the steps of :func:`lut_grid`'s directions [deg]: inside the band, and round the circle
_LUT_FINE_STEP_DEG, _LUT_COARSE_STEP_DEG = 2.0, 30.0
#: turbulence intensities of :func:`lut_grid` inside the estimator's bounds [-]
_LUT_TI_NODES = (0.03, 0.06, 0.09, 0.12, 0.15, 0.18, 0.22, 0.3)
#: wind speeds of :func:`lut_grid` across the estimator's bounds
_LUT_N_SPEEDS = 3


def lut_grid(case: Case) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The grid of the ``lut`` variant's table built from a case.

    Directions [deg]: every 2 deg within +-30 deg of the case's nominal direction (the
    estimates and the plant's wandering inflow lie there), every 30 deg round the rest of the
    circle (the table is periodic: a lookup far off still reads a table, not a wrap of the
    band). Speeds [m/s]: 3 nodes across the estimator's ``wind_speed_bounds`` (below rated
    speed the optimal yaw barely depends on the speed). TIs [-]: the estimator's ``ti_bounds``,
    the case's TI and 0.03, 0.06, ..., 0.18, 0.22, 0.3 between them (on acc2019 the robust yaw
    falls from the bound, 25 deg, at 6 % to 0 at about 22 %). For acc2019 that is
    40 x 3 x 10 nodes.

    Parameters
    ----------
    case
        The case: nominal inflow, the estimator's bounds (``controller`` section).

    Returns
    -------
    wind_direction, wind_speed, turbulence_intensity
        The grid axes [deg], [m/s], [-], each sorted.
    """
    from robustwf.estimation.base import controller_settings

    bounds = controller_settings(case)
    nominal = case.wind_direction
    fine = nominal + np.arange(-_LUT_FINE_HALF_WIDTH_DEG,
                               _LUT_FINE_HALF_WIDTH_DEG + 1e-9, _LUT_FINE_STEP_DEG)
    coarse = np.arange(0.0, 360.0, _LUT_COARSE_STEP_DEG)
    far = np.abs(np.mod(coarse - nominal + 180.0, 360.0) - 180.0) > _LUT_FINE_HALF_WIDTH_DEG
    wd = np.unique(np.round(np.mod(np.concatenate([fine, coarse[far]]), 360.0), 9))
    ws = np.linspace(*bounds["wind_speed_bounds"], _LUT_N_SPEEDS)
    lo, hi = bounds["ti_bounds"]
    nodes = [lo, hi, float(case.inflow.turbulence_intensity), *_LUT_TI_NODES]
    ti = np.unique(np.clip(np.round(nodes, 9), lo, hi))
    return wd, np.unique(ws), ti


_TABLES: dict[str, YawTable] = {}
_TABLES_LOCK = threading.Lock()


def controller_table(case: Case, settings: ControllerSettings) -> YawTable:
    """The ``lut`` variant's yaw table for a case (see the module docstring).

    From ``settings.lut_file`` when set (checked against the case's farm); otherwise built by
    :func:`robustwf.lut.build_table` (serial refine) on :func:`lut_grid` with the case's
    surrogate, the settings' yaw bounds, ``robust_sigma`` (as the robust variant's) and
    ``robust_points``, and the case's air density, shear and reference height. A built table
    is kept for the process, keyed by all of these inputs, so later controllers (the seeds of
    a study, the runs of ``robustwf run``) reuse it, and in the disk cache of
    :mod:`robustwf.cache` (keyed by the inputs and the code that builds it), so later
    processes read it instead of building it again; its build time is its
    ``attrs["wall_time_s"]``.

    Parameters
    ----------
    case
        The case.
    settings
        The controller settings (variant ``lut`` or any other: the sigma is the lut one's).

    Raises
    ------
    ConfigError
        The file is missing or not a table (field ``table``), or its turbines, layout or
        turbine type differ from the case's (field ``<file>.turbine``, ``<file>.x, y``,
        ``<file>.turbine_type``).
    """
    from robustwf.lut import build_table

    if settings.lut_file is not None:
        path = Path(settings.lut_file)
        table = YawTable.load(path)
        table.check_farm(case.farm, source=path.name)
        return table
    key, (wd, ws, ti), kwargs = _table_inputs(case, settings)
    with _TABLES_LOCK:
        table = _known_table(key)
        if table is None:
            table = build_table(case.farm, case.model, wd, ws, ti, **kwargs)
            log.info("lut: built a %s table in %.1f s", "x".join(map(str, table.shape)),
                     table.attrs["wall_time_s"])
            _TABLES[key] = table
            _store_table(key, table)
        return table


def _known_table(key: str) -> YawTable | None:
    """The table of ``key`` from this process's cache, else from the disk cache (then kept in
    this process's too), else ``None``; the caller holds ``_TABLES_LOCK``."""
    table = _TABLES.get(key)
    if table is None:
        table = _stored_table(key)
        if table is not None:
            _TABLES[key] = table
    return table


#: the modules whose code a built table depends on (its disk cache entry's code digest)
_TABLE_CODE = ("robustwf.lut", "robustwf.solver", "robustwf.wake", "robustwf.turbine",
               "robustwf.farm", "robustwf.optimization")


def _table_entry(key: str) -> Path | None:
    """The disk cache file of the table of ``key`` (:mod:`robustwf.cache`), or ``None``."""
    from robustwf.cache import code_digest, entry_path

    digest = hashlib.sha256(f"{key}:{code_digest(*_TABLE_CODE)}".encode()).hexdigest()
    return entry_path("lut", digest)


def _stored_table(key: str) -> YawTable | None:
    """The table of ``key`` from the disk cache, or ``None`` (cache off, no entry, or an entry
    that cannot be read)."""
    path = _table_entry(key)
    if path is None or not path.is_file():
        return None
    try:
        table = YawTable.load(path)
    except Exception as exc:  # noqa: BLE001 - a bad cache entry must never fail a run
        log.warning("lut: the cached table %s cannot be read (%s); building it again", path, exc)
        return None
    log.info("lut: the %s table read from the cache %s", "x".join(map(str, table.shape)), path)
    return table


def _store_table(key: str, table: YawTable) -> None:
    """Write a built table to the disk cache (a folder that cannot be written costs only the
    next build)."""
    path = _table_entry(key)
    if path is None:
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        table.save(path)
    except Exception as exc:  # noqa: BLE001 - nor a cache that cannot be written
        log.warning("lut: the table could not be cached in %s (%s)", path, exc)


def _table_inputs(case: Case, settings: ControllerSettings
                  ) -> tuple[str, tuple[np.ndarray, ...], dict[str, Any]]:
    """The cache key, grid axes and :func:`robustwf.lut.build_table` keywords of a built
    table (see :func:`controller_table`)."""
    from dataclasses import replace

    lut_settings = replace(settings, variant="lut")
    sigma = lut_settings.robust_sigma(case.n_turbines)
    wd, ws, ti = lut_grid(case)
    kwargs = {"sigma": sigma, "n_points": settings.robust_points,
              "bounds": tuple(float(b) for b in settings.yaw_bounds), "base": case.inflow}
    key = hashlib.sha256(pickle.dumps((case.farm, case.model.name, case.model.params,
                                       wd, ws, ti, kwargs))).hexdigest()
    return key, (wd, ws, ti), kwargs


def cached_table(case: Case, settings: ControllerSettings) -> YawTable | None:
    """The built table :func:`controller_table` would return from this process's cache or the
    disk cache, or ``None`` (not built yet, or ``settings.lut_file`` is set: a file is read, not
    cached).

    Parameters
    ----------
    case
        The case.
    settings
        The controller settings.
    """
    if settings.lut_file is not None:
        return None
    with _TABLES_LOCK:
        return _known_table(_table_inputs(case, settings)[0])


def table_build_args(case: Case, settings: ControllerSettings) -> tuple[Any, ...]:
    """The arguments of :func:`build_controller_table` for the table :func:`controller_table`
    builds for this case and settings: picklable (the farm, the model's name and parameters,
    the grid, the keywords), so that another process builds it (:func:`keep_table`).

    Parameters
    ----------
    case
        The case.
    settings
        The controller settings.
    """
    _, (wd, ws, ti), kwargs = _table_inputs(case, settings)
    return case.farm, (case.model.name, case.model.params), wd, ws, ti, kwargs


def build_controller_table(farm: Any, model_spec: tuple[str, Any], wind_direction: np.ndarray,
                           wind_speed: np.ndarray, turbulence_intensity: np.ndarray,
                           kwargs: dict[str, Any]) -> YawTable:
    """The table of :func:`controller_table` from :func:`table_build_args` (the model rebuilt
    from its name and parameters, as :func:`robustwf.lut.steering_yaw`'s workers do).

    Parameters
    ----------
    farm
        Layout and turbine.
    model_spec
        The wake model's name and parameters.
    wind_direction, wind_speed, turbulence_intensity
        The grid axes [deg], [m/s], [-].
    kwargs
        Keywords of :func:`robustwf.lut.build_table`.
    """
    from robustwf.lut import build_table
    from robustwf.wake.models import get_model

    return build_table(farm, get_model(*model_spec), wind_direction, wind_speed,
                       turbulence_intensity, **kwargs)


def keep_table(case: Case, settings: ControllerSettings, table: YawTable) -> None:
    """Put a table that :func:`controller_table` built for this case and settings in another
    process (a plant-pool child, beside the closed loops) into this process's cache, so that
    the ``lut`` controller uses it instead of building it again.

    Parameters
    ----------
    case
        The case.
    settings
        The controller settings it was built for.
    table
        What ``controller_table(case, settings)`` returned there.

    Raises
    ------
    InputError
        ``settings.lut_file`` is set (such a table is read from its file, field ``lut_file``).
    """
    if settings.lut_file is not None:
        raise InputError("lut_file", "None (a table file is read, not kept)", settings.lut_file)
    key = _table_inputs(case, settings)[0]
    with _TABLES_LOCK:
        if key not in _TABLES:
            _TABLES[key] = table
            _store_table(key, table)


class WindFarmController:
    """The supervisory controller of the 2019 tutorial (see the module docstring).

    Parameters
    ----------
    case
        The case: farm, surrogate model, nominal inflow and ``controller`` section.
    settings
        :class:`ControllerSettings`; default from the case.
    """

    def __init__(self, case: Case, settings: ControllerSettings | None = None):
        self.case = case
        self.settings = settings or ControllerSettings.from_case(case)
        self.n_turbines = case.n_turbines
        self.nominal_direction = case.wind_direction
        self._rng = np.random.default_rng(self.settings.seed)
        self.updates: list[UpdateRecord] = []
        lut = self.settings.variant == "lut"
        nominal_lut = lut and self.settings.lut_inflow == "nominal"
        self._estimator = (
            None if self.settings.variant in ("greedy", "open-loop") or nominal_lut
            else self._make_estimator()
        )
        #: the ``lut`` variant's table (:func:`controller_table`); ``None`` for the others
        self.table: YawTable | None = controller_table(case, self.settings) if lut else None
        self.reset()

    def _make_estimator(self):
        from robustwf.estimation import make_estimator

        if self.settings.estimator == "batch":
            # fit only when the controller asks (estimate() refits on new samples)
            return make_estimator("batch", self.case, refit_interval_s=math.inf)
        return make_estimator("ukf", self.case)

    def reset(self) -> None:
        """Back to greedy, with no measurements."""
        self._t0: float | None = None
        self._next_update = self.settings.first_update_s
        self._target = np.zeros(self.n_turbines)
        self._yaw = np.zeros(self.n_turbines)
        self._pitch = np.zeros(self.n_turbines)
        self._direction = self.nominal_direction
        self._last_t: float | None = None
        self._readings: tuple[np.ndarray, str] | None = None
        self._hysteresis = None if self.table is None else Hysteresis(
            self.table, self.settings.lut_direction_band_deg, self.settings.lut_dead_band_deg)
        self.updates = []
        if self._estimator is not None:
            self._estimator.reset()

    def initial_setpoints(self) -> Setpoints:
        """Greedy set-points (zero yaw and pitch) for the nominal wind direction."""
        return Setpoints(
            yaw_deg=np.zeros(self.n_turbines),
            pitch_deg=np.zeros(self.n_turbines),
            wind_direction_deg=self.nominal_direction,
        )

    # ------------------------------------------------------------------ the loop
    def update(self, time_s: float, measurements: Measurements) -> Setpoints | None:
        """Feed one time step; return the set-points for the next one.

        Parameters
        ----------
        time_s
            Simulation time of the request [s].
        measurements
            The request's measurements (generator powers are used, and at a control update the
            wind-direction readings where they are measured).

        Raises
        ------
        InputError
            ``direction_readings`` is ``"measured"`` and the measurements carry no readings
            (field ``direction_readings``).
        """
        if self._t0 is None:
            self._t0 = time_s
        t = time_s - self._t0
        dt = 0.0 if self._last_t is None else max(t - self._last_t, 0.0)
        self._last_t = t
        control_step = self._control_step(t)
        if self._estimator is not None:
            if control_step:
                readings = self._wind_direction_readings(measurements)
            elif getattr(self._estimator, "wants_direction_series", False):
                readings = self._measured_readings(measurements)
            else:
                readings = None
            self._estimator.update(
                t,
                measurements.generator_power_W,
                self._yaw_relative_to(self.nominal_direction),
                self._pitch,
                wind_directions_deg=readings,
            )
        if control_step:
            self._control_update(t)
            self._next_update += self.settings.control_period_s
        step = self.settings.yaw_rate_deg_s * dt
        self._yaw = self._yaw + np.clip(self._target - self._yaw, -step, step)
        return Setpoints(
            yaw_deg=self._yaw,
            pitch_deg=self._pitch,
            wind_direction_deg=self._direction,
        )

    def _control_step(self, t: float) -> bool:
        """Whether the update at ``t`` [s] from the first request is a control update."""
        return t + 1e-9 >= self._next_update and self.settings.variant != "greedy"

    def runs_inline_at(self, time_s: float) -> bool:
        """Whether :meth:`update` for a request at ``time_s`` [s] returns at once: it is no
        control update, and the estimator (if any) is the batch one, which only stores the
        sample. The link server then calls it in its own thread instead of handing it to its
        worker (:class:`~robustwf.link.controller.SupervisoryController`); the results are the
        same either way.

        Parameters
        ----------
        time_s
            Simulation time of the request [s].
        """
        t = 0.0 if self._t0 is None else time_s - self._t0
        quick_estimator = self._estimator is None or self.settings.estimator == "batch"
        return quick_estimator and not self._control_step(t)

    def _yaw_relative_to(self, direction: float) -> np.ndarray:
        """Current set-points [deg] as misalignments from ``direction`` [deg]."""
        return self._yaw + (direction - self._direction)

    def _wind_direction_readings(self, measurements: Measurements) -> np.ndarray:
        """The per-turbine readings [deg] of this update (see the module docstring)."""
        mode = self.settings.direction_readings
        carried = DIRECTION_READING_FIELD in measurements.layout.inputs
        if mode == "measured" and not carried:
            raise InputError("direction_readings", f"measurements carrying "
                             f"{DIRECTION_READING_FIELD!r} for 'measured' readings (e.g. the "
                             "SOWFA layout '2019+direction' or the ROSCO link)",
                             f"layout {measurements.layout.name!r}")
        if mode == "measured" or (mode == "auto" and carried):
            readings = np.array(measurements.fields[DIRECTION_READING_FIELD], dtype=float)
            source = "measured"
        else:
            readings = self.nominal_direction + self.settings.sigma_turbine_deg * (
                self._rng.standard_normal(self.n_turbines))
            source = "synthetic"
        self._readings = (readings, source)
        return readings

    def _measured_readings(self, measurements: Measurements) -> np.ndarray | None:
        """The readings the measurements carry between updates (for an estimator that reads
        every sample's), or ``None`` (synthetic readings exist only at an update)."""
        if (self.settings.direction_readings == "synthetic"
                or DIRECTION_READING_FIELD not in measurements.layout.inputs):
            return None
        return np.array(measurements.fields[DIRECTION_READING_FIELD], dtype=float)

    def _readings_used(self) -> dict[str, Any]:
        """The :class:`UpdateRecord` fields of the readings the estimator got at this update."""
        if self._readings is None:
            return {"direction_readings_deg": None, "direction_readings_source": ""}
        readings, source = self._readings
        return {"direction_readings_deg": readings.copy(), "direction_readings_source": source}

    def _hold(self, t: float, est: Any, start: float) -> None:
        """Keep the set-points in force (an estimate that is not credible) and record why."""
        reason = f"{est.status}: {est.reason}"
        self.updates.append(UpdateRecord(
            time_s=t, wind_speed_m_s=float(est.wind_speed_m_s),
            turbulence_intensity=float(est.turbulence_intensity),
            wind_direction_deg=float(est.wind_direction_deg),
            sigma_deg=self.settings.robust_sigma(self.n_turbines), yaw_deg=self._target.copy(),
            pitch_deg=self._pitch.copy(), expected_power_W=float("nan"),
            wall_s=time.perf_counter() - start, held=True, hold_reason=reason,
            lut_inflow=self.settings.lut_inflow if self.settings.variant == "lut" else "",
            **self._readings_used()))
        log.warning("t=%.0f s: set-points held, the estimate is not credible (%s)", t, reason)

    def _control_update(self, t: float) -> None:
        from robustwf.optimization import optimize_yaw
        from robustwf.optimization.scenarios import wind_direction_scenarios
        from robustwf.solver import Inflow

        start = time.perf_counter()
        s = self.settings
        if s.variant == "open-loop":
            offset, ti, speed = s.open_loop_xi
            direction = float(wind_direction_from_paper(offset, self.nominal_direction))
        elif s.variant == "lut" and s.lut_inflow == "nominal":
            speed = float(self.case.inflow.wind_speed)
            ti = float(self.case.inflow.turbulence_intensity)
            direction = self.nominal_direction
        else:
            est = self._estimator.estimate()
            speed, ti, direction = (
                est.wind_speed_m_s,
                est.turbulence_intensity,
                est.wind_direction_deg,
            )
            if not est.credible:
                self._hold(t, est, start)
                return
        if s.variant == "lut":
            self._lookup(t, float(speed), float(ti), float(direction), start)
            return
        sigma = s.robust_sigma(self.n_turbines)
        inflow = Inflow(
            wind_speed=speed,
            wind_direction=direction,
            turbulence_intensity=ti,
            air_density=self.case.inflow.air_density,
            shear_exponent=self.case.inflow.shear_exponent,
            reference_height=self.case.inflow.reference_height,
        )
        scenarios = wind_direction_scenarios(inflow, sigma, n=s.robust_points)
        result = optimize_yaw(
            self.case.farm,
            self.case.model,
            scenarios,
            s.objective,
            alpha=s.alpha,
            bounds=s.yaw_bounds,
            pitch_bounds=s.pitch_bounds,
            yaw_frame=s.yaw_frame,
            solver=s.solver,
        )
        # re-reference the current set-points to the new direction, then aim at the optimum
        self._yaw = self._yaw_relative_to(direction)
        self._direction = float(direction)
        self._target = np.asarray(result.yaw, dtype=float)
        self._pitch = np.asarray(result.pitch, dtype=float).copy()
        record = UpdateRecord(
            time_s=t,
            wind_speed_m_s=float(speed),
            turbulence_intensity=float(ti),
            wind_direction_deg=float(direction),
            sigma_deg=sigma,
            yaw_deg=self._target.copy(),
            pitch_deg=self._pitch.copy(),
            expected_power_W=float(result.expected_farm_power),
            wall_s=time.perf_counter() - start,
            **self._readings_used(),
        )
        self.updates.append(record)
        log.info(
            "t=%.0f s: Xi=[%.2f deg, %.3f, %.2f m/s], sigma=%.2f deg, yaw=%s",
            t,
            direction,
            ti,
            speed,
            sigma,
            np.round(self._target, 1),
        )

    def _lookup(self, t: float, speed: float, ti: float, direction: float,
                start: float) -> None:
        """The ``lut`` variant's update: the table's yaw for the inflow (through the
        hysteresis), its expected power over the table's direction scenarios, the record."""
        from robustwf.optimization.scenarios import wind_direction_points
        from robustwf.solver import Controls, Inflow, evaluate

        s = self.settings
        table_yaw = self.table.yaw(direction, speed, ti)
        yaw = np.clip(self._hysteresis.step(direction, speed, ti), *s.yaw_bounds)
        sigma = float(self.table.attrs.get("sigma_deg", s.robust_sigma(self.n_turbines)))
        offsets, weights = wind_direction_points(sigma, s.robust_points)
        inflow = Inflow(
            wind_speed=np.full(offsets.size, speed),
            wind_direction=direction + offsets,
            turbulence_intensity=np.full(offsets.size, ti),
            air_density=self.case.inflow.air_density,
            shear_exponent=self.case.inflow.shear_exponent,
            reference_height=self.case.inflow.reference_height,
        )
        power = evaluate(self.case.farm, inflow, Controls(yaw[None, :] + offsets[:, None]),
                         self.case.model).farm_power
        self._yaw = self._yaw_relative_to(direction)
        self._direction = direction
        self._target = yaw
        self._pitch = np.zeros(self.n_turbines)
        self.updates.append(UpdateRecord(
            time_s=t, wind_speed_m_s=speed, turbulence_intensity=ti,
            wind_direction_deg=direction, sigma_deg=sigma, yaw_deg=yaw.copy(),
            pitch_deg=self._pitch.copy(), expected_power_W=float(np.asarray(power) @ weights),
            wall_s=time.perf_counter() - start, lut_inflow=s.lut_inflow,
            table_yaw_deg=table_yaw, lookup_direction_deg=float(self._hysteresis.direction),
            **self._readings_used()))
        log.info("t=%.0f s: lut (%s inflow) at [%.2f deg, %.3f, %.2f m/s]: yaw=%s", t,
                 s.lut_inflow, direction, ti, speed, np.round(yaw, 1))
