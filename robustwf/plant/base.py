"""What every plant behind the SOWFA link shares: the :class:`Plant` protocol, the run settings,
the seeded inflow realisation, the yaw actuator and the outputs.

A plant is stepped by :func:`robustwf.plant.driver.run_plant` (the one driver): each link step it
calls :meth:`Plant.step`, sends the measurements to the controller and hands the reply's
setpoints to :meth:`Plant.apply`. What differs between plants is only their physics and its
settings (:class:`~robustwf.plant.emulator.EmulatorPhysics`,
:class:`~robustwf.plant.foxes_plant.FoxesSettings`); :class:`RunSettings` (duration, time step,
inflow statistics, measurement noise, yaw rate, seed) is common to all, and
:class:`PlantBase` holds the state every plant keeps (inflow realisation, headings, the noise
generator) so that a new plant only computes its rotor-effective wind speeds and thrust
coefficients. Plants are listed in :mod:`robustwf.plant.registry`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, Protocol, Self, runtime_checkable

import numpy as np
import xarray as xr

from robustwf.conventions import angle_difference
from robustwf.errors import InputError
from robustwf.farm import Farm
from robustwf.solver import rotate_to_wind_frame
from robustwf.turbine import power as turbine_power

__all__ = [
    "OUTPUT_KEYS",
    "InflowRealisation",
    "Plant",
    "PlantBase",
    "RunSettings",
    "plant_time_series",
    "rotor_loads",
    "run_attrs",
    "turbine_outputs",
    "yaw_actuator",
]

#: NREL 5-MW rotor: optimal tip-speed ratio [-], rated rotor speed [rad/s], generator efficiency.
_TSR = 7.55
_RATED_OMEGA = 12.1 * 2.0 * math.pi / 60.0
_GEN_EFF = 0.944

#: the keys of what :meth:`Plant.step` returns (see :func:`turbine_outputs`)
OUTPUT_KEYS = (
    "time_s",
    "power_W",
    "true_power_W",
    "torque_per_rho",
    "thrust_per_rho",
    "yaw_deg",
    "heading_deg",
    "pitch_deg",
    "wind_speed",
    "wind_direction",
    "rotor_speed",
)

#: offset of the measurement-noise generator's seed from the run's seed
_NOISE_SEED_OFFSET = 7919


@dataclass(frozen=True)
class RunSettings:
    """Settings of a plant run that every plant shares (units in brackets).

    Parameters
    ----------
    duration_s, dt_s, start_time_s
        Simulated duration [s], time step [s] and the first time stamp sent [s] (the acc2019
        LES ran from 20000 s).
    wind_speed, wind_direction, turbulence_intensity
        Mean inflow [m/s], [deg], [-] (acc2019: 8 m/s, 270 deg, 6 %).
    speed_std, speed_tau_s
        Std [m/s] and time scale [s] of the farm-wide speed variation.
    direction_std, direction_tau_s
        Std [deg] and time scale [s] of the farm-wide direction variation.
    rotor_turbulence, rotor_turbulence_tau_s
        Rotor-effective turbulence std as a fraction of ``I U`` [-] and its time scale [s].
    speed_heterogeneity, direction_heterogeneity
        Std of the fixed per-turbine speed factor [-] and direction offset [deg].
    power_noise
        Relative std of the measurement noise on generator power [-].
    yaw_rate_deg_s
        Yaw actuator rate [deg/s].
    shear_exponent
        Power-law exponent of the inflow's shear profile [-].
    air_density
        [kg/m^3].
    seed
        Fixes the inflow realisation and the noise.
    """

    duration_s: float = 2000.0
    dt_s: float = 0.5
    start_time_s: float = 20000.0
    wind_speed: float = 8.0
    wind_direction: float = 270.0
    turbulence_intensity: float = 0.06
    speed_std: float = 0.15
    speed_tau_s: float = 300.0
    direction_std: float = 2.0
    direction_tau_s: float = 300.0
    rotor_turbulence: float = 0.5
    rotor_turbulence_tau_s: float = 10.0
    speed_heterogeneity: float = 0.01
    direction_heterogeneity: float = 0.5
    power_noise: float = 0.01
    yaw_rate_deg_s: float = 1.0
    shear_exponent: float = 0.12
    air_density: float = 1.225
    seed: int = 0

    def __post_init__(self) -> None:
        for name in (
            "duration_s",
            "dt_s",
            "wind_speed",
            "yaw_rate_deg_s",
            "speed_tau_s",
            "direction_tau_s",
            "rotor_turbulence_tau_s",
            "air_density",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"emulator.{name}", "a positive number", value)
        for name in (
            "speed_std",
            "direction_std",
            "rotor_turbulence",
            "speed_heterogeneity",
            "direction_heterogeneity",
            "power_noise",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"emulator.{name}", "a non-negative number", value)
        if not 0 <= self.turbulence_intensity <= 1:
            raise InputError(
                "emulator.turbulence_intensity", "a value in [0, 1]", self.turbulence_intensity
            )

    @property
    def n_steps(self) -> int:
        """Number of time steps in ``duration_s``."""
        return int(round(self.duration_s / self.dt_s))

    def run_settings(self) -> RunSettings:
        """These settings as a plain :class:`RunSettings` (subclasses drop their own fields)."""
        names = [f.name for f in fields(RunSettings)]
        return RunSettings(**{n: getattr(self, n) for n in names})


@runtime_checkable
class Plant(Protocol):
    """What the driver needs of a plant: stepped one link time step at a time.

    A plant is built as ``Plant(farm, run_settings, physics_settings)`` (see
    :class:`~robustwf.plant.registry.PlantEntry`) and used as a context manager around the run
    (entering may compute a spin-up; leaving releases what the plant holds).
    """

    @property
    def n_turbines(self) -> int:
        """Number of turbines T."""

    def apply(self, heading_deg: np.ndarray, pitch_deg: np.ndarray) -> None:
        """Take the controller's setpoints; they act from the next step on.

        Parameters
        ----------
        heading_deg
            Target nacelle headings [deg, compass], (T,).
        pitch_deg
            Blade pitch [deg], (T,).
        """

    def step(self) -> dict[str, np.ndarray]:
        """Advance one time step and return the outputs (the keys of :data:`OUTPUT_KEYS`)."""

    def time_series_attrs(self) -> dict[str, Any]:
        """Attributes of the plant's own settings for its time series (``plant`` and more)."""

    def __enter__(self) -> Self:
        """Start the plant (e.g. a spin-up)."""

    def __exit__(self, *exc: object) -> None:
        """Release what the plant holds."""


class PlantBase:
    """State and behaviour every plant shares; a plant subclasses it and implements ``step``.

    It draws the seeded :class:`InflowRealisation` (advected through the farm at the mean speed),
    keeps the nacelle headings, targets and pitch, the measurement-noise generator and the step
    counter, and is a context manager that does nothing.

    Parameters
    ----------
    farm
        Layout and turbine.
    settings
        :class:`RunSettings` (or a subclass).
    """

    #: the plant's registry name, stored as the ``plant`` attribute of its time series
    name = "plant"

    def __init__(self, farm: Farm, settings: RunSettings):
        self.farm = farm
        self.settings = settings
        s = settings
        n_t = farm.n_turbines
        #: wind-frame x of each turbine for the mean direction [m], (T,)
        self.wind_frame_x_t = rotate_to_wind_frame(farm.x, farm.y, np.array([s.wind_direction]))[
            0
        ][0]
        xw_t = self.wind_frame_x_t
        self.advection_steps_t = np.rint((xw_t - xw_t.min()) / s.wind_speed / s.dt_s).astype(int)
        self._n_extra = int(self.advection_steps_t.max())
        self.inflow = InflowRealisation.generate(s, n_t, n_extra=self._n_extra)
        self.heading_t = np.full(n_t, s.wind_direction)
        self.heading_target_t = self.heading_t.copy()
        self.pitch_t = np.zeros(n_t)
        self._k = 0
        self._rng = np.random.default_rng(s.seed + _NOISE_SEED_OFFSET)

    @property
    def n_turbines(self) -> int:
        """Number of turbines T."""
        return self.farm.n_turbines

    def apply(self, heading_deg: np.ndarray, pitch_deg: np.ndarray) -> None:
        """Set new targets; the nacelles turn towards them at the yaw rate.

        Parameters
        ----------
        heading_deg
            Target nacelle headings [deg, compass], (T,).
        pitch_deg
            Blade pitch [deg], (T,).
        """
        self.heading_target_t = np.asarray(heading_deg, dtype=float).copy()
        self.pitch_t = np.asarray(pitch_deg, dtype=float).copy()

    def time_series_attrs(self) -> dict[str, Any]:
        """``plant``: the plant's name (subclasses add their settings)."""
        return {"plant": self.name}

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def _turn_nacelles(self) -> None:
        """Move the headings one step towards their targets (the yaw actuator)."""
        s = self.settings
        self.heading_t = yaw_actuator(self.heading_t, self.heading_target_t,
                                      s.yaw_rate_deg_s * s.dt_s)

    def _ambient_t(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Farm-wide speed [m/s] and direction [deg] at each turbine at step ``k`` (advected)."""
        idx_t = k + self._n_extra - self.advection_steps_t
        return self.inflow.wind_speed[idx_t], self.inflow.wind_direction[idx_t]

    def _outputs(self, k: int, u_rot: np.ndarray, yaw_t: np.ndarray, ct_t: np.ndarray
                 ) -> dict[str, np.ndarray]:
        """The outputs of step ``k`` (:func:`turbine_outputs`); advances the step counter."""
        self._k = k + 1
        return turbine_outputs(self.farm.turbine, self.settings, self._rng, self.inflow,
                               k + self._n_extra, u_rot, yaw_t, self.pitch_t, ct_t,
                               self.heading_t)


def run_attrs(settings: RunSettings) -> dict[str, Any]:
    """The run settings as time-series attributes ``emulator_<field>`` (the names the plant
    files have always used).

    Parameters
    ----------
    settings
        The run settings.
    """
    return {f"emulator_{k}": v for k, v in asdict(settings).items()}


def _ou(
    rng: np.random.Generator, n: int, dt: float, std: float, tau: float, shape: tuple[int, ...] = ()
) -> np.ndarray:
    """Stationary Ornstein-Uhlenbeck samples, shape (n, *shape), zero mean, std ``std``."""
    phi = math.exp(-dt / tau)
    out = np.empty((n, *shape))
    x = rng.standard_normal(shape) * std
    kick = std * math.sqrt(1.0 - phi * phi)
    for k in range(n):
        out[k] = x
        x = phi * x + kick * rng.standard_normal(shape)
    return out



@dataclass(frozen=True)
class InflowRealisation:
    """One seeded inflow: farm-wide speed and direction per step, rotor turbulence and the
    fixed heterogeneity.

    Parameters
    ----------
    time_s
        Time of each step [s], (K,); steps before t = 0 cover the advection lag.
    wind_speed, wind_direction
        Farm-wide speed [m/s] and direction [deg] at the farm's upstream edge, (K,).
    rotor_factor_kt
        Rotor turbulence: relative speed fluctuation of each rotor [-], (K, T).
    speed_factor_t
        Fixed speed factor of each turbine [-], (T,).
    direction_offset_t
        Fixed direction offset of each turbine [deg], (T,).
    """

    time_s: np.ndarray
    wind_speed: np.ndarray
    wind_direction: np.ndarray
    rotor_factor_kt: np.ndarray
    speed_factor_t: np.ndarray
    direction_offset_t: np.ndarray

    @classmethod
    def generate(
        cls, settings: RunSettings, n_turbines: int, n_extra: int = 0
    ) -> InflowRealisation:
        """Draw the realisation from the settings' seed.

        Speed, direction, rotor turbulence and the per-turbine offsets each come from their own
        stream of the seed (``SeedSequence(seed).spawn``), so the realisation of a run is the
        start of that of a longer run with the same seed.

        Parameters
        ----------
        settings
            Duration, time step, inflow statistics and seed.
        n_turbines
            Number of turbines T.
        n_extra
            Steps before t = 0, for the advection lag.
        """
        # one stream per quantity, so that a shorter run is the start of a longer one
        speed_rng, direction_rng, rotor_rng, layout_rng = (
            np.random.default_rng(child) for child in np.random.SeedSequence(settings.seed).spawn(4)
        )
        s = settings
        n = s.n_steps + n_extra + 1
        speed = s.wind_speed + _ou(speed_rng, n, s.dt_s, s.speed_std, s.speed_tau_s)
        direction = s.wind_direction + _ou(
            direction_rng, n, s.dt_s, s.direction_std, s.direction_tau_s
        )
        rotor = _ou(
            rotor_rng,
            n,
            s.dt_s,
            s.rotor_turbulence * s.turbulence_intensity,
            s.rotor_turbulence_tau_s,
            (n_turbines,),
        )
        return cls(
            time_s=(np.arange(n) - n_extra) * s.dt_s,
            wind_speed=np.maximum(speed, 0.5),
            wind_direction=direction,
            rotor_factor_kt=rotor,
            speed_factor_t=1.0 + s.speed_heterogeneity * layout_rng.standard_normal(n_turbines),
            direction_offset_t=s.direction_heterogeneity * layout_rng.standard_normal(n_turbines),
        )



def turbine_outputs(
    turbine,
    settings: RunSettings,
    rng: np.random.Generator,
    inflow: InflowRealisation,
    index: int,
    u_rot: np.ndarray,
    yaw_t: np.ndarray,
    pitch_t: np.ndarray,
    ct_t: np.ndarray,
    heading_t: np.ndarray,
) -> dict[str, np.ndarray]:
    """What a plant reports for one step (see :meth:`Plant.step`).

    Power from the rotor-effective speeds with measurement noise, loads as SOWFA reports them,
    and the truth. Shared by every plant behind the link.

    Parameters
    ----------
    turbine
        The turbine type.
    settings
        Power noise and air density.
    rng
        Random generator of the measurement noise.
    inflow
        The inflow realisation.
    index
        The step of ``inflow``.
    u_rot
        Rotor-effective wind speeds [m/s], (T,).
    yaw_t, pitch_t
        Yaw misalignment and pitch [deg], (T,).
    ct_t
        Thrust coefficients [-], (T,).
    heading_t
        Nacelle headings [deg, compass], (T,).
    """
    u_rot = np.maximum(u_rot, 0.0)
    p_true = turbine_power(
        turbine, u_rot, np.clip(yaw_t, -89.0, 89.0), pitch_t, settings.air_density
    )
    p_meas = p_true * (1.0 + settings.power_noise * rng.standard_normal(u_rot.size))
    torque, thrust = rotor_loads(turbine, u_rot, p_true, ct_t, settings.air_density)
    return {
        "time_s": np.float64(inflow.time_s[index]),
        "power_W": p_meas,
        "true_power_W": p_true,
        "torque_per_rho": torque,
        "thrust_per_rho": thrust,
        "yaw_deg": yaw_t,
        "heading_deg": np.array(heading_t, dtype=float),
        "pitch_deg": np.array(pitch_t, dtype=float),
        "wind_speed": np.float64(inflow.wind_speed[index]),
        "wind_direction": np.float64(inflow.wind_direction[index]),
        "rotor_speed": u_rot,
    }


def yaw_actuator(heading_t: np.ndarray, target_t: np.ndarray, max_step_deg: float
                 ) -> np.ndarray:
    """Nacelle headings after one step towards their targets, turning the short way round by
    at most ``max_step_deg`` (yaw rate times time step).

    Parameters
    ----------
    heading_t, target_t
        Current and target headings [deg, compass], (T,).
    max_step_deg
        Largest change of one step [deg].
    """
    move = angle_difference(target_t, heading_t)
    return heading_t + np.clip(move, -max_step_deg, max_step_deg)


def rotor_loads(
    turbine, u_rot: np.ndarray, power_W: np.ndarray, ct: np.ndarray, air_density: float
) -> tuple[np.ndarray, np.ndarray]:
    """Rotor torque and thrust divided by air density, as SOWFA reports them.

    The rotor turns at the NREL 5-MW's optimal tip-speed ratio up to its rated speed
    (``omega = min(7.55 u / R, 12.1 rpm)``); torque ``Q = P / (eta_gen omega)`` [N m] and thrust
    ``T = rho A Ct u^2 / 2`` [N], both returned divided by ``air_density``
    ([m^5/s^2] and [m^4/s^2]).

    Parameters
    ----------
    turbine
        The turbine type.
    u_rot
        Rotor-effective wind speeds [m/s].
    power_W
        Generator powers [W].
    ct
        Thrust coefficients [-].
    air_density
        Air density [kg/m^3].
    """
    omega = np.minimum(_TSR * u_rot / (turbine.rotor_diameter / 2.0), _RATED_OMEGA)
    torque = np.where(omega > 0, power_W / (_GEN_EFF * np.maximum(omega, 1e-6)), 0.0)
    return torque / air_density, 0.5 * turbine.rotor_area * ct * u_rot**2


def plant_time_series(
    rows: list[dict[str, np.ndarray]],
    settings: RunSettings,
    complete: bool,
    attrs: dict[str, Any] | None = None,
) -> xr.Dataset:
    """The plant time series (time, turbine) with units, from the steps' outputs.

    Parameters
    ----------
    rows
        What :func:`turbine_outputs` returned for each step.
    settings
        The run settings, stored as ``emulator_*`` attributes (:func:`run_attrs`; all fields of
        a subclass such as :class:`~robustwf.plant.emulator.EmulatorSettings`).
    complete
        Whether the run ended normally, stored as the ``complete`` attribute.
    attrs
        Further attributes (the plant's :meth:`Plant.time_series_attrs`).
    """

    def stack(key: str) -> np.ndarray:
        return np.array([r[key] for r in rows])

    t = stack("time_s")
    tt = ("time", "turbine")
    units = {
        "power_W": ("W", "measured generator power"),
        "true_power_W": ("W", "generator power without measurement noise"),
        "torque_per_rho": ("m5 s-2", "rotor torque divided by air density"),
        "thrust_per_rho": ("m4 s-2", "rotor thrust divided by air density"),
        "yaw_deg": ("deg", "yaw misalignment (FLORIS sign)"),
        "heading_deg": ("deg", "nacelle heading (compass)"),
        "pitch_deg": ("deg", "collective blade pitch"),
        "rotor_speed": ("m/s", "rotor-effective wind speed"),
    }
    data = {k: (tt, stack(k), {"units": u, "long_name": n}) for k, (u, n) in units.items()}
    data["wind_speed"] = (
        ("time",),
        stack("wind_speed"),
        {"units": "m/s", "long_name": "farm-wide wind speed"},
    )
    data["wind_direction"] = (
        ("time",),
        stack("wind_direction"),
        {"units": "deg", "long_name": "farm-wide wind direction"},
    )
    all_attrs = {**run_attrs(settings), **(attrs or {}), "complete": int(complete)}
    return xr.Dataset(data, coords={"time": ("time", t, {"units": "s"})}, attrs=all_attrs)
