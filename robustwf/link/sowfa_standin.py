"""A ZeroMQ REQ client that behaves on the wire exactly like SOWFA's super controller.

What it imitates (see SOWFA's ``zeromqSSC.C`` and the protocol notes):

* every request is **9,900 bytes**: the text, a NUL, then whatever bytes lie behind it in
  memory. As in SOWFA, the send buffer is one block of memory for the whole run: it starts as
  random bytes from a seeded generator (digits, spaces and NULs included), drawn once, and
  every request overwrites only its text and NUL, so what follows is the start-up garbage and
  the stale tails of earlier, longer requests;
* numbers are C++ ``float`` printed with the default stream format (``%g``, 6 significant
  digits: ``20000.2``, ``6.41776e+06``);
* the reply is copied into a 9,900-byte receive buffer that is **never cleared** (at most 9,900
  bytes, no terminator added), read as a C string, and exactly ``n_outputs * n_turbines``
  numbers are extracted with ``stringstream >> float`` semantics;
* setpoints received at step ``k`` are applied at step ``k + 1`` (:attr:`applied_to`).

Unlike SOWFA it does not block forever: a receive waits at most ``timeout_s`` and then raises
:class:`~robustwf.errors.LinkError` (the socket is then rebuilt, so the stand-in stays usable).
"""

from __future__ import annotations

import functools
import re
import sys
import time
from types import TracebackType
from typing import Any, Self

import numpy as np
import zmq
from numpy.typing import ArrayLike

from robustwf.errors import InputError, LinkError, ProtocolError
from robustwf.link.protocol import MAX_MESSAGE_BYTES, FieldLayout, encode_request, get_layout

__all__ = ["SowfaStandIn", "stream_extract_floats", "warm_fast_paths"]

# Room for one number of the compiled request formatter ("-1.23456e+27" and a space).
_REQUEST_CHARS_PER_NUMBER = 16

# What ``std::istream >> float`` consumes after skipping whitespace.
_FLOAT_RE = re.compile(rb"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_SPACE = b" \t\n\v\f\r"


def stream_extract_floats(text: bytes, count: int) -> np.ndarray:
    """Read ``count`` numbers from ``text`` like repeated ``stringstream >> float``.

    Parameters
    ----------
    text
        The C string (everything before the first NUL).
    count
        How many numbers to read.

    Returns
    -------
    numpy.ndarray
        The numbers, rounded to ``float32`` and returned as float64, shape ``(count,)``.

    Raises
    ------
    ProtocolError
        Where SOWFA's stream would set its fail bit (and silently use 0): too few numbers, or
        a token that is not a number. A number immediately followed by other characters is
        read the way the stream reads it (the number, then the rest as the next token).
    """
    out = np.empty(count, dtype=np.float64)
    pos = 0
    for i in range(count):
        while pos < len(text) and text[pos] in _SPACE:
            pos += 1
        match = _FLOAT_RE.match(text, pos)
        if match is None:
            raise ProtocolError(
                f"reply value {i}",
                "a number (as stringstream >> float reads it)",
                text[pos : pos + 40] if pos < len(text) else "end of text",
            )
        out[i] = float(match.group())
        pos = match.end()
    return out.astype(np.float32).astype(np.float64)


class SowfaStandIn:
    """SOWFA's side of the link, for tests and the plant emulator.

    Parameters
    ----------
    address
        Server endpoint, e.g. ``"tcp://127.0.0.1:1876"``.
    n_turbines
        Number of turbines.
    layout
        Field layout name (``"2019"``, ``"2020"``) or a
        :class:`~robustwf.link.protocol.FieldLayout`.
    timeout_s
        Longest wait for a reply [s] (SOWFA would wait forever).
    source_ip
        Local address to connect from (e.g. ``"127.0.0.2"``), to test address allow-lists.
    curve_server_key
        The server's Z85 public key, to connect with CURVE (SOWFA cannot; for other clients).
    curve_keypair
        This client's ``(public, secret)`` Z85 keys for CURVE; generated if omitted.
    request_bytes
        Size of every request [bytes] (SOWFA: 9,900).
    seed
        Seed of the generator for the padding garbage.
    context
        ZeroMQ context to use; by default a private one, terminated by :meth:`close`.
    compiled
        Whether requests are formatted and replies read by compiled code (the same bytes and
        values as the Python code, faster): ``True`` loads it now, ``False`` never; ``None``
        (default) uses it once numba has started in this process anyway (a plant's process:
        the wake kernels), so that no request waits for numba's start-up (0.5-1 s). It is
        loaded (:func:`warm_fast_paths`; compiled on a fresh install, seconds) when the
        stand-in is made, or at the first exchange after numba started, never in between
        two exchanges of a run that already uses it.

    Examples
    --------
    >>> with SowfaStandIn("tcp://127.0.0.1:1876", n_turbines=9) as sowfa:  # doctest: +SKIP
    ...     setpoints_to = sowfa.exchange(20000.0, values_tm)
    """

    def __init__(
        self,
        address: str,
        n_turbines: int,
        layout: str | FieldLayout = "2019",
        *,
        timeout_s: float = 10.0,
        source_ip: str | None = None,
        curve_server_key: bytes | None = None,
        curve_keypair: tuple[bytes, bytes] | None = None,
        request_bytes: int = MAX_MESSAGE_BYTES,
        seed: int | None = 0,
        context: zmq.Context | None = None,
        compiled: bool | None = None,
    ):
        if isinstance(n_turbines, bool) or not isinstance(n_turbines, (int, np.integer)):
            raise InputError("n_turbines", "a positive integer", n_turbines)
        if n_turbines < 1:
            raise InputError("n_turbines", "a positive integer", n_turbines)
        if not (isinstance(timeout_s, (int, float)) and timeout_s > 0):
            raise InputError("timeout_s", "a positive number of seconds", timeout_s)
        if not (isinstance(request_bytes, int) and request_bytes > 0):
            raise InputError("request_bytes", "a positive integer [bytes]", request_bytes)
        self.layout = get_layout(layout)
        self.n_turbines = int(n_turbines)
        self.timeout_s = float(timeout_s)
        self.request_bytes = request_bytes
        self.address = address
        self._source_ip = source_ip
        if source_ip is not None and address.startswith("tcp://"):
            self._connect_to = f"tcp://{source_ip}:0;{address[len('tcp://') :]}"
        elif source_ip is not None:
            raise InputError("source_ip", "a tcp:// address to connect to", address)
        else:
            self._connect_to = address
        self._curve = None
        if curve_server_key is not None:
            public, secret = curve_keypair if curve_keypair is not None else zmq.curve_keypair()
            self._curve = (curve_server_key, public, secret)
        self._rng = np.random.default_rng(seed)
        self._own_context = context is None
        self._context = zmq.Context() if context is None else context
        # drawn once: later requests overwrite their text and NUL only (SOWFA's memory)
        self._send_buffer = bytearray(self._rng.integers(0, 256, request_bytes, dtype=np.uint8))
        self._recv_buffer = bytearray(self._rng.integers(1, 256, MAX_MESSAGE_BYTES, dtype=np.uint8))
        # what SOWFA's sprintf / sscanf work with: buffers set up once, written in place by
        # compiled code (the plain Python code below stays the reference and the fallback)
        self._send_view = np.frombuffer(self._send_buffer, np.uint8)
        self._recv_view = np.frombuffer(self._recv_buffer, np.uint8)
        self._scratch = np.empty(
            _REQUEST_CHARS_PER_NUMBER * (1 + self.n_turbines * self.layout.n_inputs), np.uint8
        )
        if compiled not in (None, True, False):
            raise InputError("compiled", "True, False or None", compiled)
        self._compiled = compiled
        self._fast: tuple[Any, Any] | None = None
        if compiled or (compiled is None and _numba_started()):
            self._fast = warm_fast_paths()
        self._socket: zmq.Socket | None = None
        self._closed = False
        #: Number of completed :meth:`exchange` calls.
        self.n_exchanges = 0
        #: Setpoints in force while the measurements of the last exchange were taken: those
        #: received one exchange earlier (``None`` until the second exchange).
        self.applied_to: np.ndarray | None = None
        #: Setpoints received in the last exchange; SOWFA applies them from the next step on.
        self.latest_to: np.ndarray | None = None
        self.last_reply: bytes = b""
        #: Time [s] from handing the last request to ZeroMQ until its reply was back (what
        #: SOWFA's ``zmq_send`` ... ``zmq_recv`` takes); ``nan`` before the first exchange.
        self.last_round_trip_s = float("nan")
        self._open_socket()

    # ------------------------------------------------------------------ sockets
    def _open_socket(self) -> None:
        sock = self._context.socket(zmq.REQ)
        sock.linger = 0
        sock.rcvtimeo = int(self.timeout_s * 1000)
        sock.sndtimeo = int(self.timeout_s * 1000)
        if self.address.startswith("tcp://[") or (self._source_ip or "").count(":"):
            sock.ipv6 = True
        if self._curve is not None:
            server_key, public, secret = self._curve
            sock.curve_serverkey = server_key
            sock.curve_publickey = public
            sock.curve_secretkey = secret
        try:
            sock.connect(self._connect_to)
        except zmq.ZMQError as err:
            sock.close(linger=0)
            raise LinkError(f"cannot connect to {self._connect_to!r}: {err}") from err
        self._socket = sock

    def _reset_socket(self) -> None:
        if self._socket is not None:
            self._socket.close(linger=0)
            self._socket = None
        self._open_socket()

    # ------------------------------------------------------------------ messages
    def format_request(self, time_s: float, values_tm: ArrayLike) -> bytes:
        """The exact bytes SOWFA would send: text, NUL, then stale or garbage bytes to 9,900.

        Only the text and its NUL are written into the run's send buffer; the bytes behind
        them are what the buffer held (no random draw per request).

        Parameters
        ----------
        time_s
            Simulation time [s].
        values_tm
            Request values, shape ``(n_turbines, layout.n_inputs)``, in layout units.
        """
        self._write_request(time_s, values_tm)
        return bytes(self._send_buffer)

    def _write_request(self, time_s: float, values_tm: ArrayLike) -> None:
        """Write a request's text and NUL into the send buffer (:meth:`format_request`)."""
        values = np.asarray(values_tm, dtype=np.float64)
        expected = (self.n_turbines, self.layout.n_inputs)
        if values.shape != expected and values.shape != (expected[0] * expected[1],):
            raise InputError("values_tm", f"shape {expected}", values.shape)
        fast = self._fast_paths()
        if fast is not None and isinstance(time_s, float):
            # the compiled "%g" of float32, byte for byte encode_request's text where it
            # answers (finite numbers of everyday magnitudes); else the Python path below
            if fast[0](float(time_s), values.ravel(), self._scratch, self._send_view) >= 0:
                return
        text = encode_request(time_s, values).encode("ascii")
        if len(text) + 1 > self.request_bytes:
            raise InputError(
                "values_tm",
                f"a request text of at most {self.request_bytes - 1} bytes (SOWFA would "
                "silently truncate it)",
                f"{len(text)} bytes",
            )
        buf = self._send_buffer
        buf[: len(text)] = text
        buf[len(text)] = 0

    def _fast_paths(self) -> tuple[Any, Any] | None:
        """The compiled formatter and reader, or ``None`` (see the ``compiled`` parameter)."""
        if self._fast is None and self._compiled is None and _numba_started():
            self._fast = warm_fast_paths()
        return self._fast

    def exchange_raw(self, payload: bytes | bytearray) -> bytes:
        """Send ``payload`` as it is (no padding) and return the raw reply.

        The time from the send until the reply is back is :attr:`last_round_trip_s`.

        Parameters
        ----------
        payload
            The request bytes.

        Raises
        ------
        LinkError
            If no reply arrives within ``timeout_s`` (the socket is rebuilt).
        """
        if self._closed or self._socket is None:
            raise LinkError("exchange: the stand-in is closed")
        try:
            start = time.perf_counter()
            self._socket.send(payload)
            reply = self._socket.recv()
            self.last_round_trip_s = time.perf_counter() - start
        except zmq.Again:
            self._reset_socket()
            raise LinkError(
                f"no reply from {self.address} within {self.timeout_s:g} s "
                "(SOWFA would hang here forever)"
            ) from None
        self.last_reply = reply
        return reply

    def read_reply(self, reply: bytes) -> np.ndarray:
        """Parse a reply as SOWFA does, through its never-cleared 9,900-byte buffer.

        Parameters
        ----------
        reply
            The raw reply bytes.

        Returns
        -------
        numpy.ndarray
            Reply values, shape ``(n_turbines, layout.n_outputs)``, ``float32`` precision.
        """
        count = self.n_turbines * self.layout.n_outputs
        fast = self._fast_paths()
        if fast is not None:
            out = np.empty(count)
            if fast[1](np.frombuffer(reply, np.uint8), self._recv_view, out) == count:
                return out.reshape(self.n_turbines, self.layout.n_outputs)
        buf = self._recv_buffer
        n = min(len(reply), len(buf))
        buf[:n] = reply[:n]
        end = buf.find(0)
        text = bytes(buf if end < 0 else buf[:end])
        return stream_extract_floats(text, count).reshape(self.n_turbines, self.layout.n_outputs)

    def exchange(self, time_s: float, values_tm: ArrayLike) -> np.ndarray:
        """One LES time step: send the measurements, receive the setpoints.

        Parameters
        ----------
        time_s
            Simulation time [s].
        values_tm
            Request values, shape ``(n_turbines, layout.n_inputs)``, in layout units.

        Returns
        -------
        numpy.ndarray
            The setpoints received, shape ``(n_turbines, layout.n_outputs)``, in wire units
            (compass yaw [deg], pitch [deg], torque [N m]), in layout output order. They take
            effect at the next step (:attr:`latest_to`); :attr:`applied_to` holds the ones in
            effect while these measurements were taken.

        Raises
        ------
        LinkError
            If no reply arrives within ``timeout_s``.
        ProtocolError
            If the reply would make SOWFA's ``stringstream`` fail.
        """
        self._write_request(time_s, values_tm)
        # the buffer itself goes out (ZeroMQ copies it), as SOWFA's zmq_send does
        reply = self.exchange_raw(self._send_buffer)
        setpoints_to = self.read_reply(reply)
        self.n_exchanges += 1
        self.applied_to = self.latest_to
        self.latest_to = setpoints_to
        return setpoints_to

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Close the socket (linger 0) and the private context."""
        if self._closed:
            return
        self._closed = True
        if self._socket is not None:
            self._socket.close(linger=0)
            self._socket = None
        if self._own_context:
            self._context.term()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _numba_started() -> bool:
    """Whether numba's CPU target is set up in this process (loading cached code is then
    cheap); ``False`` where numba is not imported or its internals differ."""
    registry = sys.modules.get("numba.core.registry")
    target = getattr(registry, "cpu_target", None)
    return target is not None and "_toplevel_target_context" in vars(target)


@functools.cache
def warm_fast_paths() -> tuple[Any, Any]:
    """The compiled request formatter and reply reader, each called once on scratch buffers so
    that its machine code is loaded (or compiled: seconds on a fresh install) now and no
    request waits for it.

    Returns
    -------
    tuple
        The formatter and the reader (:mod:`robustwf.link._fastformat`,
        :mod:`robustwf.link._fastparse`).
    """
    fmt, read = _format_request_text(), _read_reply_floats()
    scratch = np.empty(_REQUEST_CHARS_PER_NUMBER * 2, np.uint8)
    fmt(1.0, np.ones(1), scratch, np.zeros(64, np.uint8))
    read(np.frombuffer(b"1 \x00", np.uint8), np.ones(16, np.uint8), np.empty(1))
    return fmt, read


@functools.cache
def _format_request_text() -> Any:
    """The compiled request formatter (:mod:`robustwf.link._fastformat`), loaded on first use."""
    from robustwf.link._fastformat import format_request_text

    return format_request_text


@functools.cache
def _read_reply_floats() -> Any:
    """The compiled reply reader (:mod:`robustwf.link._fastparse`), loaded on first use."""
    from robustwf.link._fastparse import read_reply_floats

    return read_reply_floats
