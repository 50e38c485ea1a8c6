"""What a plant reports each step (power with measurement noise, loads as SOWFA reports them,
each turbine's wind-direction reading, the truth), the shared yaw actuator and the plant time
series."""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

import numpy as np

from robustwf.conventions import angle_difference, wrap_360
from robustwf.turbine import power as turbine_power

if TYPE_CHECKING:
    import xarray as xr

    from robustwf.plant.base import RunSettings
    from robustwf.plant.inflow import InflowRealisation

__all__ = [
    "OUTPUT_KEYS",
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

#: the keys of what :meth:`robustwf.plant.base.Plant.step` returns (see :func:`turbine_outputs`)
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
    "local_wind_direction",
    "direction_reading",
)

def run_attrs(settings: RunSettings) -> dict[str, Any]:
    """The run settings as time-series attributes ``emulator_<field>`` (the names the plant
    files have always used).

    Parameters
    ----------
    settings
        The run settings.
    """
    return {f"emulator_{k}": v for k, v in asdict(settings).items()}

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
    """What a plant reports for one step (see :meth:`robustwf.plant.base.Plant.step`).

    Power from the rotor-effective speeds with measurement noise, loads as SOWFA reports them,
    each turbine's wind-direction reading and the truth. Shared by every plant behind the link.

    The local true direction of a turbine [deg, meteorological] is ``heading + yaw`` (the
    direction the plant yawed it against: farm-wide direction advected to it plus its fixed
    offset); its reading adds the turbine's reading error of this step
    (:attr:`~robustwf.plant.inflow.InflowRealisation.direction_reading_error_kt`).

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
        turbine, u_rot, np.minimum(np.maximum(yaw_t, -89.0), 89.0), pitch_t, settings.air_density
    )
    p_meas = p_true * (1.0 + settings.power_noise * rng.standard_normal(u_rot.size))
    torque, thrust = rotor_loads(turbine, u_rot, p_true, ct_t, settings.air_density)
    local_t = wrap_360(np.asarray(heading_t, dtype=float) + np.asarray(yaw_t, dtype=float))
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
        "local_wind_direction": local_t,
        "direction_reading": wrap_360(local_t + inflow.direction_reading_error_kt[index]),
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
    return heading_t + np.minimum(np.maximum(move, -max_step_deg), max_step_deg)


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
        "local_wind_direction": ("deg", "true wind direction at the turbine (heading + yaw)"),
        "direction_reading": ("deg", "the turbine's wind-direction reading (local truth + "
                              "correlated reading error)"),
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
    import xarray as xr

    return xr.Dataset(data, coords={"time": ("time", t, {"units": "s"})}, attrs=all_attrs)
