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
``closed-loop`` (deterministic); ``robust`` (closed loop, robust). Everything else comes from the
case file's ``controller`` section.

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

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robustwf.cases import Case
from robustwf.conventions import wind_direction_from_paper
from robustwf.errors import ConfigError, InputError, check_bounds
from robustwf.estimation.base import ESTIMATOR_KEYS
from robustwf.link.controller import Measurements, Setpoints
from robustwf.link.protocol import DIRECTION_READING_FIELD
from robustwf.optimization.settings import check_optimizer

__all__ = [
    "CONTROLLER_KEYS",
    "DIRECTION_READINGS",
    "VARIANTS",
    "ControllerSettings",
    "UpdateRecord",
    "WindFarmController",
]

log = logging.getLogger(__name__)

VARIANTS = ("greedy", "open-loop", "closed-loop", "robust")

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

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise InputError("variant", f"one of {VARIANTS}", self.variant)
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
        ``seed``, ``direction_readings``; the estimators read ``estimator_weights``,
        ``estimation_window`` [s], ``wind_speed_bounds`` [m/s] and ``ti_bounds``. Any other
        key is an error.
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
        ``sigma_turbine_deg / sqrt(n_turbines)`` and zero for the others.

        Parameters
        ----------
        n_turbines
            Number of turbines whose direction estimates are averaged.
        """
        if self.sigma_deg is not None:
            return float(self.sigma_deg)
        if self.variant == "robust":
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
        self._estimator = (
            None if self.settings.variant in ("greedy", "open-loop") else self._make_estimator()
        )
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
        control_step = t + 1e-9 >= self._next_update and self.settings.variant != "greedy"
        if self._estimator is not None:
            readings = self._wind_direction_readings(measurements) if control_step else None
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
