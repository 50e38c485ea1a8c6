"""SOWFA super-controller wire format: field layouts, request decoding, reply encoding.

Pure functions only: no sockets, no state. The server (:mod:`robustwf.link.server`) and the
SOWFA stand-in (:mod:`robustwf.link.sowfa_standin`) both build on them.

What SOWFA does on the wire
---------------------------
SOWFA is a ``ZMQ_REQ`` client. Once per LES time step it sends one ASCII request
``"<time> v_0 v_1 ..."``: numbers are C++ ``float`` printed in the default stream format
(6 significant digits, ``%g``: ``20000.2``, ``6.41776e+06``), space-separated, turbine-major
(all fields of turbine 0, then turbine 1, ...). It always sends **9,900 bytes**: the text, a NUL
and then whatever bytes follow in memory. It reads the reply into a 9,900-byte buffer that it
never clears, as a C string, with ``stringstream >> float`` for exactly
``n_outputs * n_turbines`` values.

Hence :func:`decode_request` parses only up to the first NUL, and :func:`encode_reply` ends every
reply with a space and a NUL so that the last number can never merge with stale bytes.

Layouts (:data:`LAYOUTS`): ``"2019"`` (the tutorial case), ``"2020"`` (the later SOWFA fork) and
``"2019+direction"``, the 2019 fields plus each turbine's wind-direction reading
(:data:`DIRECTION_READING_FIELD`, [deg, meteorological]). SOWFA's ``nInputsToSSC`` sets how many
fields per turbine a case sends, so a case can carry the reading of a per-turbine direction
estimator as a fourth field; robustwf's plants send it by default. The field has the name the
ROSCO link gives the same reading, so a controller reads both wires alike.
"""

from __future__ import annotations

import enum
import functools
import keyword
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from robustwf.errors import ConfigError, InputError, ProtocolError

__all__ = [
    "DIRECTION_READING_FIELD",
    "LAYOUTS",
    "MAX_MESSAGE_BYTES",
    "SETPOINT_FIELDS",
    "YAW_INPUT_FIELDS",
    "FieldLayout",
    "RejectReason",
    "RequestError",
    "decode_request",
    "encode_reply",
    "encode_request",
    "get_layout",
    "max_reply_bytes",
    "warm_up",
]

#: Size of SOWFA's message buffers [bytes]: every request is exactly this long, and a reply
#: must not be longer.
MAX_MESSAGE_BYTES = 9900

#: Reply fields the server knows how to fill from :class:`~robustwf.link.controller.Setpoints`,
#: with their units. A layout's outputs must be drawn from these.
SETPOINT_FIELDS: Mapping[str, str] = {
    "yaw_compass_deg": "deg",
    "pitch_deg": "deg",
    "generator_torque_Nm": "N m",
}

#: Request field of a turbine's wind-direction reading [deg, meteorological] (layout
#: ``"2019+direction"``; the ROSCO link's :data:`~robustwf.link.rosco_protocol.ROSCO_LAYOUT`
#: gives the same name to ``NacHeading + NacVane``).
DIRECTION_READING_FIELD = "wind_direction_reading_deg"

#: Request fields that carry the measured nacelle orientation, and the frame each is in. The
#: server converts them to surrogate yaw (``Measurements.yaw_deg``).
YAW_INPUT_FIELDS: Mapping[str, str] = {
    "nacelle_yaw_standard_deg": "standard",
    "nacelle_yaw_compass_deg": "compass",
}

# Worst-case characters of one reply number: "%.6f" of a value below 1e7 in magnitude is at most
# "-9999999.999999" (15 characters), plus one separator.
_REPLY_CHARS_PER_NUMBER = 16
_REPLY_MAX_ABS = 1.0e7
# Room the compiled formatter asks for per number: a value just below 1e7 rounds up to
# "-10000000.000000" (16 characters), plus the separator.
_FORMAT_BYTES_PER_NUMBER = 17
_REPLY_TERMINATOR = " \x00"


@dataclass(frozen=True)
class FieldLayout:
    """Per-turbine field layout of requests and replies.

    Parameters
    ----------
    name
        Short name of the layout (``"2019"``, ``"2020"`` or a user's own).
    inputs
        Names of the per-turbine request fields, in wire order. Each must be a Python identifier
        (it becomes an attribute of :class:`~robustwf.link.controller.Measurements`).
    outputs
        Names of the per-turbine reply fields, in wire order, each one of
        :data:`SETPOINT_FIELDS`, with no repeats.
    input_units
        Unit of each input field, in words (``"W"``, ``"m^5/s^2"``); empty for "not declared".
    description
        One line saying where the layout comes from.
    """

    name: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    input_units: tuple[str, ...] = ()
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError("layout.name", "a non-empty string", self.name)
        inputs = tuple(self.inputs)
        outputs = tuple(self.outputs)
        units = tuple(self.input_units)
        object.__setattr__(self, "inputs", inputs)
        object.__setattr__(self, "outputs", outputs)
        object.__setattr__(self, "input_units", units)
        if not inputs:
            raise ConfigError("layout.inputs", "at least one field name", inputs)
        for name in inputs:
            if not isinstance(name, str) or not name.isidentifier() or keyword.iskeyword(name):
                raise ConfigError("layout.inputs", "Python identifiers", name)
            if name.startswith("_") or name in _RESERVED_MEASUREMENT_NAMES:
                raise ConfigError(
                    "layout.inputs",
                    "names not starting with '_' and not one of "
                    f"{sorted(_RESERVED_MEASUREMENT_NAMES)}",
                    name,
                )
        if len(set(inputs)) != len(inputs):
            raise ConfigError("layout.inputs", "distinct field names", inputs)
        if not outputs:
            raise ConfigError("layout.outputs", "at least one field name", outputs)
        for name in outputs:
            if name not in SETPOINT_FIELDS:
                raise ConfigError("layout.outputs", f"names from {sorted(SETPOINT_FIELDS)}", name)
        if len(set(outputs)) != len(outputs):
            raise ConfigError("layout.outputs", "distinct field names", outputs)
        if units and len(units) != len(inputs):
            raise ConfigError(
                "layout.input_units", f"{len(inputs)} units (one per input) or none", units
            )

    @property
    def n_inputs(self) -> int:
        """Number of request fields per turbine."""
        return len(self.inputs)

    @property
    def n_outputs(self) -> int:
        """Number of reply fields per turbine."""
        return len(self.outputs)

    def unit_of(self, name: str) -> str:
        """Declared unit of an input field (``""`` if none was declared).

        Parameters
        ----------
        name
            The input field.
        """
        if not self.input_units:
            return ""
        return self.input_units[self.inputs.index(name)]

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> FieldLayout:
        """Build a user-declared layout from a mapping (e.g. parsed YAML or JSON).

        Parameters
        ----------
        mapping
            Keys ``name``, ``inputs``, ``outputs`` (required), ``input_units`` and
            ``description``; unknown keys are rejected.
        """
        if not isinstance(mapping, Mapping):
            raise ConfigError("layout", "a mapping with keys name, inputs, outputs", mapping)
        allowed = {"name", "inputs", "outputs", "input_units", "description"}
        unknown = sorted(set(mapping) - allowed)
        if unknown:
            raise ConfigError("layout", f"only the keys {sorted(allowed)}", unknown)
        missing = sorted({"name", "inputs", "outputs"} - set(mapping))
        if missing:
            raise ConfigError("layout", "the keys name, inputs and outputs", f"missing {missing}")
        for key in ("inputs", "outputs", "input_units"):
            value = mapping.get(key, ())
            if isinstance(value, str) or not isinstance(value, Sequence):
                raise ConfigError(f"layout.{key}", "a list of strings", value)
        return cls(
            name=str(mapping["name"]),
            inputs=tuple(mapping["inputs"]),
            outputs=tuple(mapping["outputs"]),
            input_units=tuple(mapping.get("input_units", ())),
            description=str(mapping.get("description", "")),
        )


_RESERVED_MEASUREMENT_NAMES = frozenset(
    {"time_s", "layout", "values_tm", "fields", "yaw_deg", "wind_direction_deg", "n_turbines"}
)

LAYOUTS: Mapping[str, FieldLayout] = {
    "2019": FieldLayout(
        name="2019",
        inputs=("generator_power_W", "rotor_torque_per_rho", "rotor_thrust_per_rho"),
        outputs=("yaw_compass_deg", "pitch_deg"),
        input_units=("W", "m^5/s^2", "m^4/s^2"),
        description="2019 ACC tutorial case: 3 in (power, torque/rho, thrust/rho), "
        "2 out (compass yaw, minimum pitch)",
    ),
    "2019+direction": FieldLayout(
        name="2019+direction",
        inputs=(
            "generator_power_W",
            "rotor_torque_per_rho",
            "rotor_thrust_per_rho",
            DIRECTION_READING_FIELD,
        ),
        outputs=("yaw_compass_deg", "pitch_deg"),
        input_units=("W", "m^5/s^2", "m^4/s^2", "deg"),
        description="2019 layout plus each turbine's wind-direction reading: 4 in (power, "
        "torque/rho, thrust/rho, direction [deg, meteorological]), 2 out (compass yaw, pitch)",
    ),
    "2020": FieldLayout(
        name="2020",
        inputs=(
            "generator_power_W",
            "rotor_speed_filtered_rad_s",
            "azimuth_deg",
            "rotor_thrust_per_rho",
            "rotor_torque_per_rho",
            "generator_torque_Nm",
            "nacelle_yaw_standard_deg",
            "pitch_deg",
        ),
        outputs=("generator_torque_Nm", "yaw_compass_deg", "pitch_deg"),
        input_units=("W", "rad/s", "deg", "m^4/s^2", "m^5/s^2", "N m", "deg", "deg"),
        description="2020+ SOWFA fork: 8 in, 3 out (generator torque, compass yaw, pitch)",
    ),
}


def get_layout(layout: str | FieldLayout) -> FieldLayout:
    """A field layout, given as itself or by name.

    Parameters
    ----------
    layout
        A :class:`FieldLayout`, returned as it is, or the name of one in :data:`LAYOUTS`.
    """
    if isinstance(layout, FieldLayout):
        return layout
    try:
        return LAYOUTS[layout]
    except (KeyError, TypeError):
        raise InputError("layout", f"a FieldLayout or one of {sorted(LAYOUTS)}", layout) from None


class RejectReason(enum.IntEnum):
    """Why a request was answered with the held setpoints instead of being used.

    The integer values are stored in recordings (variable ``rejected``).
    """

    ACCEPTED = 0
    OVERSIZE = 1
    NOT_TEXT = 2
    NOT_A_NUMBER = 3
    WRONG_COUNT = 4
    NOT_FINITE = 5
    TIME_BACKWARDS = 6
    MULTIPART = 7
    UNKNOWN_ID = 8
    DUPLICATE_ID = 9
    BAD_STATUS = 10
    TIME_OUT_OF_RANGE = 11


class RequestError(ProtocolError):
    """A request that cannot be used; :attr:`reason` says which rule it broke.

    Parameters
    ----------
    reason
        The rule the request broke.
    field, expected, received
        As for :class:`~robustwf.errors.InputError`.
    """

    def __init__(self, reason: RejectReason, field: str, expected: str, received: Any):
        self.reason = reason
        super().__init__(field, expected, received)


def _check_n_turbines(n_turbines: int) -> int:
    if isinstance(n_turbines, bool) or not isinstance(n_turbines, (int, np.integer)):
        raise InputError("n_turbines", "a positive integer", n_turbines)
    if n_turbines < 1:
        raise InputError("n_turbines", "a positive integer", n_turbines)
    return int(n_turbines)


def decode_request(
    buf: bytes | bytearray | memoryview,
    layout: str | FieldLayout,
    n_turbines: int,
    *,
    max_bytes: int = MAX_MESSAGE_BYTES,
) -> tuple[float, np.ndarray]:
    """Decode one SOWFA request.

    Parameters
    ----------
    buf
        The raw message. Everything from the first NUL on is ignored (SOWFA pads with whatever
        lies in memory); a message without NUL is parsed whole.
    layout
        Field layout, or the name of a registered one.
    n_turbines
        Number of turbines the message must describe.
    max_bytes
        Longest acceptable message [bytes], padding included.

    Returns
    -------
    time_s
        Simulation time [s] as sent (6 significant digits).
    values_tm
        Request values, shape ``(n_turbines, layout.n_inputs)``, in the units of the layout.

    Raises
    ------
    RequestError
        A :class:`~robustwf.errors.ProtocolError` naming the field, what was expected and what
        was received; its ``reason`` is a :class:`RejectReason`.
    """
    lay = get_layout(layout)
    return _decode(buf, lay, _check_n_turbines(n_turbines), max_bytes)


def _decode(
    buf: bytes | bytearray | memoryview, lay: FieldLayout, n_t: int, max_bytes: int
) -> tuple[float, np.ndarray]:
    """:func:`decode_request` with checked arguments (the server's per-request path)."""
    size = len(buf)
    if size > max_bytes:
        raise RequestError(
            RejectReason.OVERSIZE, "request", f"at most {max_bytes} bytes", f"{size} bytes"
        )
    raw = buf if type(buf) is bytes else bytes(buf)
    # the compiled parser reads well-formed requests in one pass (up to the NUL), exactly as
    # float() does; anything else goes down the checks below, which also name what is wrong
    values = np.empty((n_t, lay.n_inputs))
    time_s = _parse_request()(raw, values)
    if time_s == time_s:  # not NaN: read
        return time_s, values
    cut = raw.find(b"\x00")
    if cut >= 0:
        raw = raw[:cut]
    return _decode_slowly(raw, lay, n_t)


def _decode_slowly(raw: bytes, lay: FieldLayout, n_t: int) -> tuple[float, np.ndarray]:
    """:func:`decode_request`'s checks one by one (the text before the NUL)."""
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError as err:
        raise RequestError(
            RejectReason.NOT_TEXT, "request", "ASCII text before the first NUL", raw[:60]
        ) from err
    tokens = text.split()
    if not tokens:
        raise RequestError(RejectReason.NOT_TEXT, "request", "space-separated numbers", raw[:60])
    if "_" in text:
        raise RequestError(RejectReason.NOT_A_NUMBER, "request", "numbers without '_'", raw[:60])
    expected_count = 1 + n_t * lay.n_inputs
    if len(tokens) != expected_count:
        raise RequestError(
            RejectReason.WRONG_COUNT,
            "request",
            f"{expected_count} numbers (time + {n_t} turbines x {lay.n_inputs} fields of "
            f"layout {lay.name!r})",
            len(tokens),
        )
    try:
        numbers = np.array(tokens, dtype=np.float64)
    except ValueError as err:
        bad = next((tok for tok in tokens if not _is_float(tok)), tokens[0])
        raise RequestError(
            RejectReason.NOT_A_NUMBER, "request", "decimal numbers (%g format)", bad
        ) from err
    if not np.isfinite(numbers).all():
        idx = int(np.flatnonzero(~np.isfinite(numbers))[0])
        if idx == 0:
            name = "time"
        else:
            turbine, j = divmod(idx - 1, lay.n_inputs)
            name = f"{lay.inputs[j]}[turbine {turbine}]"
        raise RequestError(
            RejectReason.NOT_FINITE, name, "a finite number (no NaN or inf)", tokens[idx]
        )
    return float(numbers[0]), numbers[1:].reshape(n_t, lay.n_inputs)


@functools.cache
def _parse_request() -> Any:
    """The compiled request parser (:mod:`robustwf.link._fastparse`), loaded on first use."""
    from robustwf.link._fastparse import parse_request

    return parse_request


@functools.cache
def _format_fixed6() -> Any:
    """The compiled reply formatter (:mod:`robustwf.link._fastformat`), loaded on first use."""
    from robustwf.link._fastformat import format_fixed6

    return format_fixed6


def warm_up() -> None:
    """Load (or compile) the compiled request parser and reply formatter now, so no request
    waits for them."""
    _parse_request()(b"1 2\x00", np.empty((1, 1)))
    _format_fixed6()(np.zeros(1), np.empty(_FORMAT_BYTES_PER_NUMBER, np.uint8))


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def max_reply_bytes(layout: str | FieldLayout, n_turbines: int) -> int:
    """Longest reply [bytes] :func:`encode_reply` can produce for this layout and farm size.

    Parameters
    ----------
    layout
        A :class:`FieldLayout` or the name of one.
    n_turbines
        Number of turbines.
    """
    lay = get_layout(layout)
    n_t = _check_n_turbines(n_turbines)
    return n_t * lay.n_outputs * _REPLY_CHARS_PER_NUMBER + len(_REPLY_TERMINATOR)


def encode_reply(values_to: ArrayLike, *, max_bytes: int = MAX_MESSAGE_BYTES) -> bytes:
    """Encode the reply values for SOWFA.

    Parameters
    ----------
    values_to
        Reply values, shape ``(n_turbines, n_outputs)`` (or already flat, turbine-major), in
        the wire units of the layout's outputs (compass yaw [deg], pitch [deg], torque [N m]).
        Each must be finite and below 1e7 in magnitude.
    max_bytes
        Longest acceptable reply [bytes].

    Returns
    -------
    bytes
        Space-separated fixed-point numbers with 6 decimals (resolution 1e-6 of the unit, finer
        than SOWFA's ``float``), byte for byte what ``"%.6f"`` writes (a compiled formatter,
        :mod:`robustwf.link._fastformat`), turbine-major, ending in ``" \\0"`` so the last
        number cannot merge with stale bytes in SOWFA's receive buffer.

    Raises
    ------
    ProtocolError
        If a value is not finite, too large, or the reply would exceed ``max_bytes``.
    """
    flat = np.ascontiguousarray(np.asarray(values_to, dtype=np.float64).ravel())
    if flat.size == 0:
        raise ProtocolError("reply", "at least one value", "no values")
    # the compiled formatter writes what "%.6f " % v writes, for every value; it refuses
    # (-1) a value that is not finite or not below the limit, and the checks below say which
    buf = np.empty(_FORMAT_BYTES_PER_NUMBER * flat.size + 1, np.uint8)
    n = _format_fixed6()(flat, buf)
    if n < 0:
        if not np.isfinite(flat).all():
            raise ProtocolError("reply", "finite values (no NaN or inf)", flat)
        raise ProtocolError("reply", f"values below {_REPLY_MAX_ABS:g} in magnitude", flat)
    buf[n] = 0  # after the space that follows the last number: " \0"
    out = buf[: n + 1].tobytes()
    if len(out) > max_bytes:
        raise ProtocolError("reply", f"at most {max_bytes} bytes", f"{len(out)} bytes")
    return out


def encode_request(time_s: float, values_tm: ArrayLike) -> str:
    """Format a request's text as SOWFA does (without padding).

    Every number is rounded to a C++ ``float`` and printed with the default stream format:
    ``%g``, 6 significant digits (``20000.25`` becomes ``20000.2``, ``6417760`` becomes
    ``6.41776e+06``). Non-finite values print as ``nan`` / ``inf`` like glibc does.

    Parameters
    ----------
    time_s
        Simulation time [s].
    values_tm
        Values, shape ``(n_turbines, n_inputs)`` or flat, turbine-major.
    """
    flat = np.asarray(values_tm, dtype=np.float64).ravel()
    numbers = np.concatenate(([float(time_s)], flat)).astype(np.float32).astype(np.float64)
    return ("%g " * numbers.size % tuple(numbers.tolist()))[:-1]
