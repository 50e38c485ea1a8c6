"""The seeded inflow every plant faces: farm-wide speed and direction (Ornstein-Uhlenbeck
processes), rotor-effective turbulence and the fixed per-turbine heterogeneity, and the error of
each turbine's wind-direction reading.

A turbine's direction reading (``direction_reading`` of the plant's outputs) is its local true
direction (the farm-wide direction advected to it plus its fixed offset: the direction the plant
yaws it against) plus :attr:`InflowRealisation.direction_reading_error_kt`, a stationary
Ornstein-Uhlenbeck process per turbine, independent between turbines, of std
``direction_reading_std`` [deg] and time scale ``direction_reading_tau_s`` [s]: the correlated
error of a blade-load direction estimator (Bertele et al. 2017: 6 deg std).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from robustwf.plant.base import RunSettings

__all__ = ["InflowRealisation"]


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
    direction_reading_error_kt
        Error of each turbine's wind-direction reading [deg], (K, T); zeros if not given.
    """

    time_s: np.ndarray
    wind_speed: np.ndarray
    wind_direction: np.ndarray
    rotor_factor_kt: np.ndarray
    speed_factor_t: np.ndarray
    direction_offset_t: np.ndarray
    direction_reading_error_kt: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.direction_reading_error_kt is None:
            shape = (np.size(self.time_s), np.size(self.direction_offset_t))
            object.__setattr__(self, "direction_reading_error_kt", np.zeros(shape))

    @classmethod
    def generate(
        cls, settings: RunSettings, n_turbines: int, n_extra: int = 0
    ) -> InflowRealisation:
        """Draw the realisation from the settings' seed.

        Speed, direction, rotor turbulence, the per-turbine offsets and the direction-reading
        errors each come from their own stream of the seed (children 0-4 of
        ``SeedSequence(seed)``; the readings' stream, the fifth, was added last, so the first
        four are those of earlier versions), so the realisation of a run is the start of that
        of a longer run with the same seed.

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
        speed_rng, direction_rng, rotor_rng, layout_rng, reading_rng = (
            np.random.default_rng(child) for child in np.random.SeedSequence(settings.seed).spawn(5)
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
            direction_reading_error_kt=_ou(
                reading_rng,
                n,
                s.dt_s,
                s.direction_reading_std,
                s.direction_reading_tau_s,
                (n_turbines,),
            ),
        )
