"""What every plant behind the SOWFA link shares: the :class:`Plant` protocol, the run settings
and the state every plant keeps (:class:`PlantBase`; the inflow is in
:mod:`robustwf.plant.inflow`, the outputs and the yaw actuator in :mod:`robustwf.plant.outputs`).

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

from dataclasses import dataclass, fields
from typing import Any, Protocol, Self, runtime_checkable

import numpy as np

from robustwf.errors import InputError
from robustwf.farm import Farm
from robustwf.plant.inflow import InflowRealisation
from robustwf.plant.outputs import turbine_outputs, yaw_actuator
from robustwf.solver import rotate_to_wind_frame

__all__ = ["Plant", "PlantBase", "RunSettings"]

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
    direction_reading_std, direction_reading_tau_s
        Std [deg] and time scale [s] of each turbine's wind-direction reading error, an
        Ornstein-Uhlenbeck process per turbine on top of the turbine's local true direction
        (see :mod:`robustwf.plant.inflow`). 6 deg is the blade-load estimator's std the paper
        assumes (Bertele et al. 2017); 60 s is a choice of the order of the rotor-effective
        turbulence's integral time scale at hub height (IEC 61400-1 Kaimal: 8.1 x 42 m / 8 m/s
        = 43 s, rounded up for the estimator's own low-pass filtering), far below the 600 s
        control period, so the readings of successive updates are independent as the paper's.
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
    direction_reading_std: float = 6.0
    direction_reading_tau_s: float = 60.0
    yaw_rate_deg_s: float = 1.0
    shear_exponent: float = float(1.0 / np.log(90.0 / 2.0e-4))  # 1/ln(z_hub/z0): LES z0 = 2e-4 m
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
            "direction_reading_tau_s",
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
            "direction_reading_std",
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
        """Advance one time step and return the outputs (the keys of
        :data:`~robustwf.plant.outputs.OUTPUT_KEYS`)."""

    def time_series_attrs(self) -> dict[str, Any]:
        """Attributes of the plant's own settings for its time series (``plant`` and more)."""

    def __enter__(self) -> Self:
        """Start the plant (e.g. a spin-up)."""

    def __exit__(self, *exc: object) -> None:
        """Release what the plant holds."""


class PlantBase:
    """State and behaviour every plant shares; a plant subclasses it and implements ``step``.

    It draws the seeded :class:`~robustwf.plant.inflow.InflowRealisation` (advected through the
    farm at the mean speed), keeps the nacelle headings, targets and pitch, the
    measurement-noise generator and the step counter, and is a context manager that does
    nothing.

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
        """The outputs of step ``k`` (:func:`~robustwf.plant.outputs.turbine_outputs`);
        advances the step counter."""
        self._k = k + 1
        return turbine_outputs(self.farm.turbine, self.settings, self._rng, self.inflow,
                               k + self._n_extra, u_rot, yaw_t, self.pitch_t, ct_t,
                               self.heading_t)
