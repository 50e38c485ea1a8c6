"""ROSCO's ZeroMQ wind-farm-control wire format: request decoding, reply encoding, pure functions.

What ROSCO does on the wire (``rosco/controller/src/zmq_client.c``, ROSCO fc11f43)
----------------------------------------------------------------------------------
Every turbine runs its own ROSCO, a ``ZMQ_REQ`` client. Every ``ZMQ_UpdatePeriod`` (and on its
last call) it creates a context and a socket, connects, sends one request, receives one reply,
closes the socket and destroys the context. The request is the 17 measurements of
:data:`ROSCO_REQUEST_FIELDS`, each printed ``%.6e`` and joined by ``,`` without spaces, in a
buffer of 17 x 21 = **357 bytes, all of which are sent** (the text, a NUL, then stale bytes).
The reply is received into a 357-byte buffer that is not cleared (longer replies are cut),
split on ``,`` by ``strtok`` and read by ``atof`` into the 8 setpoints of
:data:`ROSCO_SETPOINT_FIELDS`; a 9th value would overwrite memory.

Hence :func:`decode_rosco_request` parses only up to the first NUL and :func:`encode_rosco_reply`
sends exactly 8 numbers followed by a NUL, never more than 357 bytes.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike

from robustwf.errors import ProtocolError
from robustwf.link.protocol import FieldLayout, RejectReason, RequestError

__all__ = [
    "ROSCO_DEFAULT_SETPOINTS",
    "ROSCO_LAYOUT",
    "ROSCO_MEASUREMENT_FIELDS",
    "ROSCO_MESSAGE_BYTES",
    "ROSCO_REQUEST_FIELDS",
    "ROSCO_SETPOINT_FIELDS",
    "RoscoRequest",
    "decode_rosco_request",
    "encode_rosco_reply",
    "format_rosco_request",
    "parse_rosco_reply",
]

#: Size of ROSCO's send and receive buffers [bytes]: 17 x (20 + 1).
ROSCO_MESSAGE_BYTES = 357

#: The 17 request values in wire order, with their units (wfc_interface.yaml, ROSCO_Types).
ROSCO_REQUEST_FIELDS: Mapping[str, str] = MappingProxyType(
    {
        "zmq_id": "-",
        "i_status": "-",
        "time": "s",
        "mech_power_W": "W",
        "generator_power_W": "W",
        "generator_speed_rad_s": "rad/s",
        "rotor_speed_rad_s": "rad/s",
        "generator_torque_Nm": "N m",
        "nacelle_heading_deg": "deg",
        "nacelle_vane_deg": "deg",
        "wind_speed_m_s": "m/s",
        "root_moop_1_Nm": "N m",
        "root_moop_2_Nm": "N m",
        "root_moop_3_Nm": "N m",
        "tower_top_fa_acc_m_s2": "m/s^2",
        "nacelle_imu_fa_acc_rad_s2": "rad/s^2",
        "azimuth_rad": "rad",
    }
)

#: The per-turbine measurement fields (request values 4 to 17), in wire order.
ROSCO_MEASUREMENT_FIELDS: tuple[str, ...] = tuple(ROSCO_REQUEST_FIELDS)[3:]

#: The 8 reply values in wire order, with their units.
ROSCO_SETPOINT_FIELDS: Mapping[str, str] = MappingProxyType(
    {
        "ZMQ_TorqueOffset": "N m",
        "ZMQ_YawOffset": "deg",
        "ZMQ_PitOffset(1)": "rad",
        "ZMQ_PitOffset(2)": "rad",
        "ZMQ_PitOffset(3)": "rad",
        "ZMQ_R_Speed": "-",
        "ZMQ_R_Torque": "-",
        "ZMQ_R_Pitch": "-",
    }
)

#: ROSCO's own defaults: no offsets, reference ratios 1 (what an unknown turbine gets back).
ROSCO_DEFAULT_SETPOINTS: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0)

#: Field layout of the farm-wide measurements a controller gets from the ROSCO link: the 14
#: measurement fields, then ``wind_direction_reading_deg`` [deg, meteorological], the turbine's
#: wind direction from ``NacHeading + NacVane``
#: (:func:`robustwf.conventions.wind_direction_from_rosco`).
ROSCO_LAYOUT = FieldLayout(
    name="rosco",
    inputs=(*ROSCO_MEASUREMENT_FIELDS, "wind_direction_reading_deg"),
    outputs=("yaw_compass_deg", "pitch_deg"),
    input_units=(*tuple(ROSCO_REQUEST_FIELDS.values())[3:], "deg"),
    description="ROSCO ZeroMQ interface: 14 measurements per turbine and the wind direction "
    "reading NacHeading + NacVane; replies are 8 setpoints per turbine call",
)

_N_REQUEST = len(ROSCO_REQUEST_FIELDS)
_N_SETPOINTS = len(ROSCO_SETPOINT_FIELDS)
_REPLY_MAX_ABS = 1.0e7
_NUMBER_CHARS = frozenset(b"0123456789+-.eE")
_STATUSES = (0, 1, -1)
_STRICT_RE = re.compile(rb"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|inf|nan)")
_ATOF_RE = re.compile(
    rb"[ \t\n\v\f\r]*([+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|inf(?:inity)?|nan))",
    re.IGNORECASE,
)


@dataclass(frozen=True, slots=True, eq=False)
class RoscoRequest:
    """One decoded ROSCO request.

    Parameters
    ----------
    zmq_id
        The turbine's ``ZMQ_ID`` [-].
    status
        ROSCO's ``iStatus``: 0 first call, 1 running, -1 last call.
    time_s
        Simulation time [s] (``%.6e``: 7 significant digits).
    values
        The 14 measurements of :data:`ROSCO_MEASUREMENT_FIELDS`, shape ``(14,)``.
    """

    zmq_id: int
    status: int
    time_s: float
    values: np.ndarray


def decode_rosco_request(
    buf: bytes | bytearray | memoryview, *, max_bytes: int = ROSCO_MESSAGE_BYTES
) -> RoscoRequest:
    """Decode one ROSCO request.

    Parameters
    ----------
    buf
        The raw message; everything from the first NUL on is ignored.
    max_bytes
        Longest acceptable message [bytes], padding included (ROSCO: 357).

    Returns
    -------
    RoscoRequest
        The turbine's ID, status, time and measurements.

    Raises
    ------
    RequestError
        Naming the field, what was expected and what was received; ``reason`` says which rule
        the request broke (size, text, numbers, count, finiteness, ``iStatus``).
    """
    size = len(buf)
    if size > max_bytes:
        raise RequestError(
            RejectReason.OVERSIZE, "request", f"at most {max_bytes} bytes", f"{size} bytes"
        )
    raw = bytes(buf)
    cut = raw.find(0)
    if cut >= 0:
        raw = raw[:cut]
    tokens = raw.split(b",")
    guess = _id_of(tokens[0])

    def fail(reason: RejectReason, field: str, expected: str, received: object) -> RequestError:
        err = RequestError(reason, field, expected, received)
        err.zmq_id = guess
        return err

    if len(tokens) != _N_REQUEST:
        raise fail(
            RejectReason.WRONG_COUNT,
            "request",
            f"{_N_REQUEST} comma-separated numbers (ROSCO's measurements)",
            len(tokens),
        )
    if not _NUMBER_CHARS.issuperset(raw.replace(b",", b"")):
        try:
            raw.decode("ascii")
        except UnicodeDecodeError:
            raise fail(
                RejectReason.NOT_TEXT, "request", "ASCII text before the first NUL", raw[:60]
            ) from None
        bad = next((tok for tok in tokens if not _is_strict_number(tok)), None)
        if bad is not None:
            raise fail(
                RejectReason.NOT_A_NUMBER, "request", "decimal numbers (%.6e format)", bad
            )
    try:
        numbers = np.array([float(tok) for tok in tokens])
    except ValueError:
        bad = next(tok for tok in tokens if not _is_strict_number(tok))
        raise fail(
            RejectReason.NOT_A_NUMBER, "request", "decimal numbers (%.6e format)", bad
        ) from None
    finite = np.isfinite(numbers)
    if not finite.all():
        idx = int(np.flatnonzero(~finite)[0])
        raise fail(
            RejectReason.NOT_FINITE,
            tuple(ROSCO_REQUEST_FIELDS)[idx],
            "a finite number (no NaN or inf)",
            tokens[idx],
        )
    status = numbers[1]
    if guess is None:
        raise fail(RejectReason.UNKNOWN_ID, "zmq_id", "an integer ZMQ_ID", tokens[0])
    if status not in _STATUSES:
        raise fail(RejectReason.BAD_STATUS, "i_status", "0, 1 or -1", tokens[1])
    values = numbers[3:]
    values.setflags(write=False)
    return RoscoRequest(guess, int(status), float(numbers[2]), values)


def _id_of(token: bytes) -> int | None:
    """The integer a ``ZMQ_ID`` token stands for, or ``None``."""
    if not _is_strict_number(token):
        return None
    value = float(token)
    if not np.isfinite(value) or value != round(value) or abs(value) > 2**31:
        return None
    return int(value)


def _is_strict_number(token: bytes) -> bool:
    """Whether ``token`` is a number as ``%.6e`` prints it (``inf``, ``nan``; no blanks)."""
    return _STRICT_RE.fullmatch(token) is not None


def encode_rosco_reply(setpoints: ArrayLike) -> bytes:
    """Encode one turbine's 8 setpoints for ROSCO.

    Parameters
    ----------
    setpoints
        The 8 values of :data:`ROSCO_SETPOINT_FIELDS`, in their units; each finite and below
        1e7 in magnitude.

    Returns
    -------
    bytes
        ``%.6f`` numbers joined by ``,`` and a terminating NUL (ROSCO does not clear its receive
        buffer): at most 128 bytes, well inside ROSCO's 357.

    Raises
    ------
    ProtocolError
        If there are not exactly 8 values, or one is not finite or too large.
    """
    flat = np.asarray(setpoints, dtype=np.float64).ravel()
    if flat.size != _N_SETPOINTS:
        raise ProtocolError("reply", f"{_N_SETPOINTS} setpoints", flat.size)
    if not np.isfinite(flat).all() or np.abs(flat).max() >= _REPLY_MAX_ABS:
        raise ProtocolError("reply", f"finite values below {_REPLY_MAX_ABS:g}", flat)
    return (",".join(["%.6f"] * _N_SETPOINTS) % tuple(flat.tolist())).encode("ascii") + b"\x00"


def format_rosco_request(measurements: ArrayLike) -> bytes:
    """The request text ROSCO's ``zmq_client.c`` builds (without the NUL and padding).

    Parameters
    ----------
    measurements
        The 17 values of :data:`ROSCO_REQUEST_FIELDS` in their units.

    Raises
    ------
    ProtocolError
        If there are not exactly 17 values.
    """
    flat = np.asarray(measurements, dtype=np.float64).ravel()
    if flat.size != _N_REQUEST:
        raise ProtocolError("measurements", f"{_N_REQUEST} values", flat.size)
    return (",".join(["%.6e"] * _N_REQUEST) % tuple(flat.tolist())).encode("ascii")


def _atof(token: bytes) -> float:
    """C's ``atof``: skip leading blanks, read the longest number prefix, 0.0 if there is none.

    Decimal numbers, ``inf``/``infinity`` and ``nan`` as glibc reads them (hexadecimal floats,
    which no server sends, read as their leading ``0``).
    """
    match = _ATOF_RE.match(token)
    return 0.0 if match is None else float(match.group(1))


def parse_rosco_reply(text: bytes) -> np.ndarray:
    """Read a reply C string as ``zmq_client.c`` does (``strtok`` on ``,`` then ``atof``).

    Parameters
    ----------
    text
        The receive buffer's C string (everything before its first NUL).

    Returns
    -------
    numpy.ndarray
        The 8 setpoints, shape ``(8,)``.

    Raises
    ------
    ProtocolError
        If the string holds more than 8 tokens (ROSCO would write past its setpoint array) or
        fewer (ROSCO would use uninitialised memory).
    """
    tokens = [tok for tok in text.split(b",") if tok]
    if len(tokens) != _N_SETPOINTS:
        raise ProtocolError(
            "reply", f"{_N_SETPOINTS} comma-separated setpoints", f"{len(tokens)} tokens"
        )
    return np.array([_atof(tok) for tok in tokens])
