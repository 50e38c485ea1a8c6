"""Units, angle frames and array dimension names: the one place they are defined.

Units
-----
SI everywhere: lengths [m], speeds [m/s], power [W], time [s]. Angles are in degrees [deg] at
every public boundary and in radians only inside formulas.

Angle frames
------------
Wind direction
    Meteorological: the direction the wind blows *from*, clockwise from north [deg].
    270 deg is a westerly wind, flowing along +x (x east, y north).
Yaw (the surrogate's, equal to FLORIS's)
    Misalignment of the rotor axis relative to the wind direction [deg], positive
    counter-clockwise seen from above. For wind from 270 deg a positive yaw deflects the wake
    towards -y. Yaw angles pass between robustwf and FLORIS unchanged.
Nacelle heading
    Compass direction the rotor faces [deg] (clockwise from north; 270 = facing west).
    For a turbine facing into the wind with yaw ``gamma``:
    ``heading = wind_direction - gamma``.
SOWFA compass yaw
    SOWFA's ``nacYaw`` setpoint is the nacelle heading in compass degrees; the 2019 tutorial
    controller sent ``270 - gamma`` for wind from 270 deg, which is the same relation.
SOWFA standard frame
    SOWFA's internal frame: ``standard = (270 - compass) mod 360``.
ROSCO / OpenFAST frame
    OpenFAST's inertial frame has z up and angles about z positive counter-clockwise seen from
    above; robustwf takes its X axis along the case's x (east), so a flow along +X is wind
    from 270 deg. ROSCO sends ``NacHeading`` (the nacelle yaw: the shaft, pointing downwind,
    counter-clockwise from X [deg]) and ``NacVane`` (the measured yaw error: flow angle minus
    nacelle yaw [deg]); ``NacHeading + NacVane`` is the flow angle, the direction the wind
    blows *towards*, counter-clockwise from X. Hence ``wind_direction = 270 - (NacHeading +
    NacVane)`` and ``heading = 270 - NacHeading``. ROSCO steers ``NacHeading`` to
    ``NacHeading + NacVane + ZMQ_YawOffset``: in steady state the nacelle yaw minus the flow
    angle, counter-clockwise, equals the offset, which is FLORIS's yaw (rotor counter-clockwise
    of the wind). So ``ZMQ_YawOffset = +gamma`` (:data:`ROSCO_YAW_OFFSET_SIGN`), relative to
    each turbine's own measured wind direction. A compass heading ``H`` is reached from a
    reading ``phi_k`` (``270 - (NacHeading + NacVane)``) with ``ZMQ_YawOffset = phi_k - H``
    (:func:`rosco_yaw_offset_from_heading`), which is how the ROSCO server's heading-referenced
    mode sends SOWFA's absolute setpoint.
The paper / FLORISSE_M frames
    The paper's yaw has FLORIS's sign (``gamma_paper = gamma``): its controller sent the compass
    setpoint ``270 - gamma``, which is the heading relation above. Its wind direction ``phi`` is
    an offset from 270 deg measured *counter-clockwise* (FLORISSE_M's ``frame_IF2WF`` rotates the
    layout by ``Rz(phi)``): ``wind_direction = 270 - phi``. Both readings are what reproduces
    the paper's open-loop yaw table (``studies/open_loop_table.py``: phi = +10 deg is wind from
    260 deg; the pattern T1 = T2 != T3 and T4 != T5 = T6 appears only there).

Array dimension suffixes
------------------------
``_s`` scenario, ``_t`` turbine, ``_p`` rotor point, ``_k`` time step, ``_c`` flow case,
``_x``/``_y``/``_z`` grid axes. ``u_stp`` is a velocity per scenario, turbine and rotor point.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "wrap_360",
    "wrap_180",
    "angle_difference",
    "heading_from_yaw",
    "yaw_from_heading",
    "compass_from_yaw",
    "yaw_from_compass",
    "standard_from_compass",
    "compass_from_standard",
    "paper_yaw_from_yaw",
    "yaw_from_paper_yaw",
    "wind_direction_from_paper",
    "paper_wind_direction",
    "ROSCO_YAW_OFFSET_SIGN",
    "rosco_yaw_offset_from_yaw",
    "rosco_yaw_offset_from_heading",
    "yaw_from_rosco_yaw_offset",
    "wind_direction_from_rosco",
    "heading_from_rosco",
    "rosco_readings_from_heading",
]

#: Sign of ROSCO's ``ZMQ_YawOffset`` against FLORIS's yaw (derived in the module docstring):
#: ``ZMQ_YawOffset = ROSCO_YAW_OFFSET_SIGN * gamma``.
ROSCO_YAW_OFFSET_SIGN = 1.0


def wrap_360(angle: ArrayLike) -> np.ndarray:
    """Wrap an angle [deg] into [0, 360) (``np.mod`` alone gives 360.0 for tiny negatives).

    Parameters
    ----------
    angle
        Angles [deg].
    """
    wrapped = np.mod(np.asarray(angle, dtype=float), 360.0)
    return np.where(wrapped >= 360.0, 0.0, wrapped)


def wrap_180(angle: ArrayLike) -> np.ndarray:
    """Wrap an angle [deg] into [-180, 180).

    Parameters
    ----------
    angle
        Angles [deg].
    """
    return np.mod(np.asarray(angle, dtype=float) + 180.0, 360.0) - 180.0


def angle_difference(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Smallest signed difference ``a - b`` [deg], in [-180, 180).

    Parameters
    ----------
    a, b
        Angles [deg].
    """
    return wrap_180(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))


def heading_from_yaw(yaw: ArrayLike, wind_direction: ArrayLike) -> np.ndarray:
    """Nacelle heading [deg, compass] of a yawed rotor: ``wind_direction - yaw`` in [0, 360).

    Parameters
    ----------
    yaw
        Yaw misalignment [deg], FLORIS sign.
    wind_direction
        Wind direction [deg, meteorological].
    """
    return wrap_360(np.asarray(wind_direction, dtype=float) - np.asarray(yaw, dtype=float))


def yaw_from_heading(heading: ArrayLike, wind_direction: ArrayLike) -> np.ndarray:
    """Yaw misalignment [deg] of a nacelle, in [-180, 180).

    Parameters
    ----------
    heading
        Nacelle heading [deg, compass].
    wind_direction
        Wind direction [deg, meteorological].
    """
    return angle_difference(wind_direction, heading)


def compass_from_yaw(yaw: ArrayLike, wind_direction: ArrayLike = 270.0) -> np.ndarray:
    """SOWFA compass yaw setpoint [deg] for surrogate yaw ``yaw`` [deg].

    With the default westerly wind this is the 2019 tutorial's ``270 - gamma``.

    Parameters
    ----------
    yaw
        Surrogate yaw [deg], FLORIS sign.
    wind_direction
        Reference wind direction [deg, meteorological].
    """
    return heading_from_yaw(yaw, wind_direction)


def yaw_from_compass(compass: ArrayLike, wind_direction: ArrayLike = 270.0) -> np.ndarray:
    """Surrogate yaw [deg] of a SOWFA compass nacelle angle.

    Parameters
    ----------
    compass
        Nacelle angle [deg, compass].
    wind_direction
        Reference wind direction [deg, meteorological].
    """
    return yaw_from_heading(compass, wind_direction)


def standard_from_compass(compass: ArrayLike) -> np.ndarray:
    """SOWFA's internal "standard" frame angle [deg] of a compass angle [deg].

    Parameters
    ----------
    compass
        Angle [deg, compass].
    """
    return wrap_360(270.0 - np.asarray(compass, dtype=float))


def compass_from_standard(standard: ArrayLike) -> np.ndarray:
    """Compass angle [deg] of a SOWFA "standard" frame angle [deg] (the map is its own inverse).

    Parameters
    ----------
    standard
        Angle [deg, SOWFA standard frame].
    """
    return wrap_360(270.0 - np.asarray(standard, dtype=float))


def paper_yaw_from_yaw(yaw: ArrayLike) -> np.ndarray:
    """Yaw in the paper's / FLORISSE_M sign [deg] from the surrogate's (FLORIS) yaw [deg].

    The same sign, so this is a copy (kept so that the conversion is explicit at the edges).

    Parameters
    ----------
    yaw
        Surrogate yaw [deg], FLORIS sign.
    """
    return np.array(yaw, dtype=float)


def yaw_from_paper_yaw(yaw_paper: ArrayLike) -> np.ndarray:
    """Surrogate (FLORIS) yaw [deg] from the paper's / FLORISSE_M yaw [deg] (the same sign).

    Parameters
    ----------
    yaw_paper
        Yaw [deg], the paper's sign.
    """
    return np.array(yaw_paper, dtype=float)


def wind_direction_from_paper(phi: ArrayLike, reference: float = 270.0) -> np.ndarray:
    """Meteorological wind direction [deg] of the paper's wind-direction offset.

    ``reference - phi``, wrapped to [0, 360).

    Parameters
    ----------
    phi
        The paper's wind direction [deg], counter-clockwise from ``reference``.
    reference
        Direction of ``phi = 0`` [deg, meteorological].
    """
    return wrap_360(reference - np.asarray(phi, dtype=float))


def paper_wind_direction(wind_direction: ArrayLike, reference: float = 270.0) -> np.ndarray:
    """The paper's wind-direction offset [deg] of a meteorological direction.

    ``reference - wind_direction``, in [-180, 180).

    Parameters
    ----------
    wind_direction
        Wind direction [deg, meteorological].
    reference
        Direction of ``phi = 0`` [deg, meteorological].
    """
    return angle_difference(reference, wind_direction)


def rosco_yaw_offset_from_yaw(yaw: ArrayLike) -> np.ndarray:
    """ROSCO's ``ZMQ_YawOffset`` [deg] for a surrogate (FLORIS) yaw misalignment [deg].

    Parameters
    ----------
    yaw
        Yaw misalignment [deg], FLORIS sign, relative to the wind direction.
    """
    return ROSCO_YAW_OFFSET_SIGN * np.asarray(yaw, dtype=float)


def yaw_from_rosco_yaw_offset(offset: ArrayLike) -> np.ndarray:
    """Surrogate (FLORIS) yaw misalignment [deg] that ROSCO's ``ZMQ_YawOffset`` [deg] commands.

    Parameters
    ----------
    offset
        ``ZMQ_YawOffset`` [deg], OpenFAST sign.
    """
    return ROSCO_YAW_OFFSET_SIGN * np.asarray(offset, dtype=float)


def rosco_yaw_offset_from_heading(heading: ArrayLike, reading: ArrayLike) -> np.ndarray:
    """ROSCO's ``ZMQ_YawOffset`` [deg] that turns a nacelle to a compass ``heading``.

    ROSCO steers to its wind direction reading turned by the offset: the offset is the yaw
    misalignment of ``heading`` in the wind direction ``reading``,
    ``ROSCO_YAW_OFFSET_SIGN * (reading - heading)`` in [-180, 180).

    Parameters
    ----------
    heading
        Target nacelle heading [deg, compass: the way the rotor faces].
    reading
        The turbine's wind direction reading [deg, meteorological]
        (:func:`wind_direction_from_rosco` of its ``NacHeading`` and ``NacVane``).
    """
    return rosco_yaw_offset_from_yaw(yaw_from_heading(heading, reading))


def wind_direction_from_rosco(nacelle_heading: ArrayLike, nacelle_vane: ArrayLike) -> np.ndarray:
    """Meteorological wind direction [deg] of ROSCO's ``NacHeading + NacVane`` reading.

    ``270 - (NacHeading + NacVane)``, wrapped to [0, 360).

    Parameters
    ----------
    nacelle_heading
        ``NacHeading`` [deg, OpenFAST frame: counter-clockwise from X].
    nacelle_vane
        ``NacVane`` [deg]: the measured flow angle minus the nacelle yaw.
    """
    flow = np.asarray(nacelle_heading, dtype=float) + np.asarray(nacelle_vane, dtype=float)
    return wrap_360(270.0 - flow)


def heading_from_rosco(nacelle_heading: ArrayLike) -> np.ndarray:
    """Nacelle heading [deg, compass: the way the rotor faces] of ROSCO's ``NacHeading``.

    ``270 - NacHeading``, wrapped to [0, 360).

    Parameters
    ----------
    nacelle_heading
        ``NacHeading`` [deg, OpenFAST frame: the downwind shaft, counter-clockwise from X].
    """
    return wrap_360(270.0 - np.asarray(nacelle_heading, dtype=float))


def rosco_readings_from_heading(
    heading: ArrayLike, wind_direction: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """ROSCO's ``(NacHeading, NacVane)`` [deg] of a nacelle heading in a wind direction.

    The inverse of :func:`heading_from_rosco` and :func:`wind_direction_from_rosco`:
    ``NacHeading = 270 - heading`` in [-180, 180) and ``NacVane = heading - wind_direction``
    in [-180, 180) (minus the yaw misalignment). What a plant emulator sends for ROSCO.

    Parameters
    ----------
    heading
        Nacelle heading [deg, compass: the way the rotor faces].
    wind_direction
        Wind direction at the turbine [deg, meteorological].
    """
    heading = np.asarray(heading, dtype=float)
    nacelle_heading = wrap_180(270.0 - heading)
    nacelle_vane = angle_difference(heading, wind_direction)
    return nacelle_heading, nacelle_vane
