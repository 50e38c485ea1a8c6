"""The plant's wire clients: plant outputs out to the controller, plant commands back.

A :class:`PlantWire` maps one step's plant outputs (:data:`~robustwf.plant.outputs.OUTPUT_KEYS`)
to the wire's measurements and the wire's reply to the plant's commands
(:meth:`PlantWire.exchange_outputs`: target headings [deg, compass] and pitch [deg]); the driver
(:func:`robustwf.plant.driver.drive`) steps a plant against one. :class:`ValuesWire` sends
SOWFA's values (the fields of the client's layout: 2019, or 2019 plus each turbine's direction
reading) through a client of the driver's plain interface (the SOWFA stand-in);
:class:`RoscoWire` makes the plant's turbines N ROSCOs. The registry of wires is
:mod:`robustwf.plant.wires`.
"""

from __future__ import annotations

from types import TracebackType
from typing import Any, Protocol, Self

import numpy as np

from robustwf.conventions import (
    heading_from_yaw,
    rosco_readings_from_heading,
    wrap_360,
    yaw_from_rosco_yaw_offset,
)
from robustwf.errors import InputError
from robustwf.link.protocol import DIRECTION_READING_FIELD, get_layout
from robustwf.link.rosco_protocol import ROSCO_MEASUREMENT_FIELDS

__all__ = [
    "NREL5MW_GEARBOX_RATIO",
    "PlantWire",
    "RoscoWire",
    "SOWFA_FIELD_OUTPUTS",
    "ValuesWire",
    "plant_wire",
    "rosco_client",
    "rosco_measurements",
]

#: NREL 5-MW gearbox ratio [-] (Jonkman et al. 2009): generator speed = 97 rotor speed.
NREL5MW_GEARBOX_RATIO = 97.0

_FIELD = {name: k for k, name in enumerate(ROSCO_MEASUREMENT_FIELDS)}

#: SOWFA request field -> the plant output it is sent from (:class:`ValuesWire`)
SOWFA_FIELD_OUTPUTS = {
    "generator_power_W": "power_W",
    "rotor_torque_per_rho": "torque_per_rho",
    "rotor_thrust_per_rho": "thrust_per_rho",
    DIRECTION_READING_FIELD: "direction_reading",
}


class PlantWire(Protocol):
    """A wire client as the driver uses it: plant outputs out, plant commands back."""

    def exchange_outputs(
        self, time_s: float, outputs: dict[str, np.ndarray], *, last: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """Send one step's outputs; return the commands that act from the next step on.

        Parameters
        ----------
        time_s
            Simulation time sent [s].
        outputs
            What :meth:`~robustwf.plant.base.Plant.step` returned.
        last
            Whether this is the run's last step.
        """


class ValuesWire:
    """A client speaking the driver's plain interface (``exchange(time_s, values_tm)``, SOWFA's
    values) as a :class:`PlantWire`.

    Sends per turbine the fields of the client's layout (its ``layout`` attribute, default
    ``"2019"``), each from a plant output (:data:`SOWFA_FIELD_OUTPUTS`): generator power [W],
    torque / density and thrust / density (2019, (T, 3)), and with ``"2019+direction"`` also
    the turbine's wind-direction reading [deg] ((T, 4)); the reply's columns are the target
    heading [deg, compass] and pitch [deg].

    Parameters
    ----------
    client
        The entered client (e.g. :class:`~robustwf.link.sowfa_standin.SowfaStandIn`).

    Raises
    ------
    InputError
        The client's layout has a field no plant output gives (field ``layout``).
    """

    def __init__(self, client: Any):
        self.client = client
        layout = get_layout(getattr(client, "layout", "2019"))
        missing = [name for name in layout.inputs if name not in SOWFA_FIELD_OUTPUTS]
        if missing:
            raise InputError("layout", f"fields among {sorted(SOWFA_FIELD_OUTPUTS)} (what a "
                             "plant sends)", f"{layout.name!r} with {missing}")
        self._keys = tuple(SOWFA_FIELD_OUTPUTS[name] for name in layout.inputs)
        self._values: np.ndarray | None = None  # (T, F), allocated once, refilled every step

    def exchange_outputs(
        self, time_s: float, outputs: dict[str, np.ndarray], *, last: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """Send the layout's fields (power, torque, thrust, reading); return the reply's
        headings and pitch.

        Parameters
        ----------
        time_s
            Simulation time sent [s].
        outputs
            What :meth:`~robustwf.plant.base.Plant.step` returned.
        last
            Whether this is the run's last step (SOWFA has no last call).
        """
        m = outputs
        if self._values is None:
            self._values = np.empty((np.size(m["power_W"]), len(self._keys)))
        values = self._values
        for j, key in enumerate(self._keys):
            values[:, j] = m[key]
        reply = self.client.exchange(time_s, values)
        return reply[:, 0], reply[:, 1]


def plant_wire(client: Any) -> PlantWire:
    """``client`` as a :class:`PlantWire`: itself if it has ``exchange_outputs``, else wrapped
    in :class:`ValuesWire`.

    Parameters
    ----------
    client
        An entered wire client.
    """
    return client if hasattr(client, "exchange_outputs") else ValuesWire(client)


def rosco_measurements(
    outputs: dict[str, np.ndarray],
    direction_reading_deg: np.ndarray,
    azimuth_rad: np.ndarray,
    rotor_radius_m: float,
    air_density: float,
) -> np.ndarray:
    """ROSCO's 14 measurements per turbine from one step's plant outputs, shape (T, 14).

    Generator power (``VS_GenPwr``, column 1, what the controller uses) is the plant's measured
    power [W]; ``NacHeading`` and ``NacVane`` [deg] come from the nacelle heading and
    ``direction_reading_deg``
    (:func:`~robustwf.conventions.rosco_readings_from_heading`); ``HorWindV`` [m/s] is the
    rotor-effective wind speed. Derived for completeness, unused by robustwf's controllers: the
    rotor speed [rad/s] as the plant turns it (``omega = min(7.55 u / R, 12.1 rpm)``, see
    :func:`~robustwf.plant.outputs.rotor_loads`), the generator speed (x
    :data:`NREL5MW_GEARBOX_RATIO`), the generator torque (``P / (eta omega_gen)``) and the
    mechanical power (``Q omega``). Blade root moments and accelerations are not modelled (0).

    Parameters
    ----------
    outputs
        What :meth:`~robustwf.plant.base.Plant.step` returned.
    direction_reading_deg
        The wind direction each turbine reads [deg, meteorological], (T,).
    azimuth_rad
        Rotor azimuth [rad], (T,).
    rotor_radius_m
        Rotor radius [m] (sets the rotor speed below rated: ``omega = 7.55 u / R``).
    air_density
        Air density [kg/m^3].
    """
    from robustwf.plant.outputs import _GEN_EFF, _RATED_OMEGA, _TSR

    power = np.asarray(outputs["power_W"], dtype=float)
    u_rot = np.maximum(np.asarray(outputs["rotor_speed"], dtype=float), 0.0)
    omega = np.minimum(_TSR * u_rot / rotor_radius_m, _RATED_OMEGA)
    omega_gen = NREL5MW_GEARBOX_RATIO * omega
    torque = np.asarray(outputs["torque_per_rho"], dtype=float) * air_density
    heading, vane = rosco_readings_from_heading(outputs["heading_deg"], direction_reading_deg)
    m = np.zeros((power.size, len(ROSCO_MEASUREMENT_FIELDS)))
    m[:, _FIELD["mech_power_W"]] = torque * omega
    m[:, _FIELD["generator_power_W"]] = power
    m[:, _FIELD["generator_speed_rad_s"]] = omega_gen
    m[:, _FIELD["rotor_speed_rad_s"]] = omega
    m[:, _FIELD["generator_torque_Nm"]] = np.where(
        omega_gen > 0, power / (_GEN_EFF * np.maximum(omega_gen, 1e-6)), 0.0
    )
    m[:, _FIELD["nacelle_heading_deg"]] = heading
    m[:, _FIELD["nacelle_vane_deg"]] = vane
    m[:, _FIELD["wind_speed_m_s"]] = u_rot
    m[:, _FIELD["azimuth_rad"]] = azimuth_rad
    return m


class RoscoWire:
    """The plant's turbines as N ROSCOs: one call per turbine every plant step.

    Each step sends :func:`rosco_measurements` (the direction reading is each turbine's local
    wind direction, ``heading + yaw misalignment``: what ``NacHeading + NacVane`` measures) and
    turns the reply into commands as ROSCO does: the target heading is the turbine's reading
    turned by ``ZMQ_YawOffset`` (:func:`~robustwf.conventions.yaw_from_rosco_yaw_offset`, then
    :func:`~robustwf.conventions.heading_from_yaw`), the pitch is ``ZMQ_PitOffset(1)`` in
    degrees; both act from the next step on. The run's last step is ROSCO's last call
    (``iStatus`` -1), which ends the server's run (``all_finished``).

    The N calls of a step are made at the same time
    (:class:`~robustwf.link.rosco_standin.RoscoStandIn` with ``concurrent=True``, as FAST.Farm's
    OpenMP threads make them), each on a connection of its own. Against the server of
    ``robustwf run --link rosco`` (:class:`~robustwf.link.rosco_server.LockstepRoscoServer`:
    replies held until the step is complete, offsets that turn each nacelle to the
    controller's absolute heading) the plant gets SOWFA's set-points at SOWFA's steps. Against
    a plain
    :class:`~robustwf.link.rosco_server.RoscoServer` (answers at once, offsets relative to each
    turbine's reading) the turbines whose calls arrive before the last of a step get the
    set-points of the step before, and a nacelle follows its own wind direction.

    Parameters
    ----------
    address
        The server's endpoint.
    n_turbines
        Number of turbines.
    timeout_s
        Longest wait for one reply [s].
    seed
        Seed of the stand-ins' stale receive-buffer bytes.
    rotor_radius_m
        Rotor radius [m] for the derived rotor speed (default: the NREL 5-MW's 63 m).
    air_density
        Air density [kg/m^3] (the plant reports torque divided by it).
    """

    def __init__(
        self,
        address: str,
        n_turbines: int,
        *,
        timeout_s: float = 10.0,
        seed: int = 0,
        rotor_radius_m: float = 63.0,
        air_density: float = 1.225,
    ):
        from robustwf.link.rosco_standin import RoscoStandIn

        for name, value in (("rotor_radius_m", rotor_radius_m), ("air_density", air_density)):
            if isinstance(value, bool) or not (
                isinstance(value, (int, float)) and np.isfinite(value) and value > 0
            ):
                raise InputError(name, "a positive number", value)
        self.rosco = RoscoStandIn(
            address, n_turbines, timeout_s=timeout_s, seed=seed, concurrent=True
        )
        self.n_turbines = int(n_turbines)
        self.rotor_radius_m = float(rotor_radius_m)
        self.air_density = float(air_density)
        self._azimuth = np.zeros(self.n_turbines)
        self._last_time: float | None = None
        #: Setpoints of the last reply, shape (T, 8).
        self.latest_t8: np.ndarray | None = None

    def exchange_outputs(
        self, time_s: float, outputs: dict[str, np.ndarray], *, last: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """One call per turbine; return the target headings [deg] and pitch [deg].

        Each turbine's ``NacHeading + NacVane`` is the plant's direction reading (its local true
        direction plus the reading error, as a real vane measures it), the same reading the
        SOWFA wire's ``2019+direction`` layout carries.

        Parameters
        ----------
        time_s
            Simulation time sent [s].
        outputs
            What :meth:`~robustwf.plant.base.Plant.step` returned.
        last
            Whether this is the run's last step (sent as ``iStatus`` -1).
        """
        if "direction_reading" in outputs:  # the plant's measured reading, error included
            reading = wrap_360(np.asarray(outputs["direction_reading"], dtype=float))
        else:  # the local true direction
            reading = wrap_360(np.asarray(outputs["heading_deg"], dtype=float)
                               + np.asarray(outputs["yaw_deg"], dtype=float))
        values = rosco_measurements(outputs, reading, self._azimuth, self.rotor_radius_m,
                                    self.air_density)
        call = self.rosco.finish if last else self.rosco.exchange
        setpoints = call(time_s, values)
        if self._last_time is not None:
            omega = values[:, _FIELD["rotor_speed_rad_s"]]
            self._azimuth = np.mod(self._azimuth + omega * (time_s - self._last_time), 2 * np.pi)
        self._last_time = float(time_s)
        self.latest_t8 = setpoints
        heading = heading_from_yaw(yaw_from_rosco_yaw_offset(setpoints[:, 1]), reading)
        return heading, np.rad2deg(setpoints[:, 2])

    def close(self) -> None:
        """Close the stand-in (nothing stays open between calls)."""
        self.rosco.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def rosco_client(address: str, n_turbines: int, *, timeout_s: float, seed: int) -> RoscoWire:
    """The ROSCO wire client of the plant (the ``connect`` of the ``rosco`` wire).

    Parameters
    ----------
    address
        The server's endpoint.
    n_turbines
        Number of turbines.
    timeout_s
        Longest wait for one reply [s].
    seed
        Seed of the stand-ins' stale receive-buffer bytes.
    """
    return RoscoWire(address, n_turbines, timeout_s=timeout_s, seed=seed)
