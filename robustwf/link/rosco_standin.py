"""ZeroMQ REQ clients that behave on the wire exactly like ROSCO's ``zmq_client.c``.

What :class:`RoscoTurbineClient` imitates, per call (ROSCO fc11f43):

* a **new context and REQ socket per call**: connect, send, receive, close, destroy;
* the request is the 17 measurements printed ``%.6e`` and joined by ``,``, copied with
  ``strncpy`` into a 357-byte buffer, and **all 357 bytes are sent**: the text, then NULs
  (``strncpy`` pads the rest of the buffer with NULs);
* the reply is received into a 357-byte buffer that is **not cleared** (longer replies are cut
  by ``zmq_recv``, no NUL is added), read as a C string, split by ``strtok`` on ``,`` and each
  token read with ``atof``; more than 8 tokens would overwrite ROSCO's memory and fewer leave
  setpoints uninitialised: both raise :class:`~robustwf.errors.ProtocolError` here;
* ``iStatus`` is 0 on the first call, 1 after, and -1 on the last (:meth:`RoscoStandIn.finish`).

Unlike ROSCO it does not block forever: a receive waits at most ``timeout_s`` and then raises
:class:`~robustwf.errors.LinkError`. :class:`RoscoStandIn` drives N turbines one call each per
step, the interface a plant driver uses (like :class:`~robustwf.link.sowfa_standin.SowfaStandIn`):
one after another (a FAST.Farm without OpenMP), or with ``concurrent=True`` all at the same time,
as FAST.Farm's OpenMP threads or AMR-Wind's ranks call (every call still a connection of its
own: all N connect and send, then all N receive and close).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from types import TracebackType
from typing import Self

import numpy as np
import zmq
from numpy.typing import ArrayLike

from robustwf.errors import InputError, LinkError
from robustwf.link.rosco_protocol import (
    ROSCO_MEASUREMENT_FIELDS,
    ROSCO_MESSAGE_BYTES,
    format_rosco_request,
    parse_rosco_reply,
)

__all__ = ["RoscoCall", "RoscoStandIn", "RoscoTurbineClient"]

_N_MEASUREMENTS = len(ROSCO_MEASUREMENT_FIELDS)


class RoscoCall:
    """One open ROSCO call: its own context and REQ socket, connected (``zmq_client.c``'s).

    Parameters
    ----------
    connect_to
        The endpoint to connect to (with a source address, if any).
    timeout_s
        Send and receive timeout [s].

    Raises
    ------
    LinkError
        If the socket cannot connect.
    """

    __slots__ = ("context", "socket")

    def __init__(self, connect_to: str, timeout_s: float):
        self.context = zmq.Context()
        self.socket = self.context.socket(zmq.REQ)
        self.socket.linger = 0
        self.socket.rcvtimeo = self.socket.sndtimeo = int(timeout_s * 1000)
        try:
            self.socket.connect(connect_to)
        except zmq.ZMQError as err:
            self.close()
            raise LinkError(f"cannot talk to {connect_to!r}: {err}") from err

    def close(self) -> None:
        """Close the socket and destroy the context, as ROSCO does after every call."""
        self.socket.close(linger=0)
        self.context.term()


class RoscoTurbineClient:
    """One turbine's ROSCO: one short-lived REQ connection per :meth:`call`.

    Parameters
    ----------
    address
        Server endpoint (ROSCO's ``ZMQ_CommAddress``), e.g. ``"tcp://127.0.0.1:5555"``.
    zmq_id
        The turbine's ``ZMQ_ID``.
    timeout_s
        Longest wait for a reply [s] (ROSCO would wait forever).
    source_ip
        Local address to connect from (e.g. ``"127.0.0.2"``), to test address allow-lists.
    seed
        Seed of the generator for the initial (stale) bytes of the receive buffer.
    """

    def __init__(
        self,
        address: str,
        zmq_id: int,
        *,
        timeout_s: float = 10.0,
        source_ip: str | None = None,
        seed: int | None = 0,
    ):
        if isinstance(zmq_id, bool) or not isinstance(zmq_id, (int, np.integer)):
            raise InputError("zmq_id", "an integer", zmq_id)
        if isinstance(timeout_s, bool) or not (
            isinstance(timeout_s, (int, float)) and timeout_s > 0
        ):
            raise InputError("timeout_s", "a positive number of seconds", timeout_s)
        if source_ip is not None and not address.startswith("tcp://"):
            raise InputError("source_ip", "a tcp:// address to connect to", address)
        self.address = address
        self.zmq_id = int(zmq_id)
        self.timeout_s = float(timeout_s)
        self._connect_to = (
            address if source_ip is None else f"tcp://{source_ip}:0;{address[len('tcp://') :]}"
        )
        self._rng = np.random.default_rng(seed)
        self._recv_buffer = bytearray(self._rng.integers(1, 256, ROSCO_MESSAGE_BYTES, np.uint8))
        #: Completed calls.
        self.n_calls = 0
        #: The raw bytes of the last reply.
        self.last_reply = b""

    def format_request(self, status: int, time_s: float, measurements: ArrayLike) -> bytes:
        """The exact 357 bytes ROSCO would send: the text, then NULs.

        Parameters
        ----------
        status
            ``iStatus``: 0 first call, 1 running, -1 last call.
        time_s
            Simulation time [s].
        measurements
            The 14 values of :data:`~robustwf.link.rosco_protocol.ROSCO_MEASUREMENT_FIELDS`.
        """
        values = np.asarray(measurements, dtype=np.float64).ravel()
        if values.size != _N_MEASUREMENTS:
            raise InputError("measurements", f"{_N_MEASUREMENTS} values", values.size)
        text = format_rosco_request(np.concatenate(([self.zmq_id, status, time_s], values)))
        if len(text) + 1 > ROSCO_MESSAGE_BYTES:
            raise InputError(
                "measurements",
                f"a request text of at most {ROSCO_MESSAGE_BYTES - 1} bytes",
                f"{len(text)} bytes",
            )
        return text.ljust(ROSCO_MESSAGE_BYTES, b"\x00")

    def call_raw(self, payload: bytes) -> bytes:
        """Send ``payload`` on a fresh connection as ROSCO does; return the raw reply.

        Parameters
        ----------
        payload
            The request bytes.

        Raises
        ------
        LinkError
            If the connection fails or no reply arrives within ``timeout_s``.
        """
        call = self.start_call(payload)
        try:
            return self.finish_call(call)
        finally:
            call.close()

    def start_call(self, payload: bytes) -> RoscoCall:
        """The first half of a call: a fresh context and REQ socket, connected, ``payload`` sent.

        Parameters
        ----------
        payload
            The request bytes.

        Returns
        -------
        RoscoCall
            The open call; :meth:`finish_call` receives its reply (close it in any case).

        Raises
        ------
        LinkError
            If the connection or the send fails.
        """
        call = RoscoCall(self._connect_to, self.timeout_s)
        try:
            call.socket.send(payload)
        except zmq.Again:
            call.close()
            raise LinkError(
                f"cannot send to {self.address} within {self.timeout_s:g} s"
            ) from None
        except zmq.ZMQError as err:
            call.close()
            raise LinkError(f"cannot talk to {self._connect_to!r}: {err}") from err
        return call

    def finish_call(self, call: RoscoCall) -> bytes:
        """The second half of a call: wait at most ``timeout_s`` for the reply; return it raw.

        Parameters
        ----------
        call
            What :meth:`start_call` returned (still open; the caller closes it).

        Raises
        ------
        LinkError
            If no reply arrives within ``timeout_s``.
        """
        try:
            reply = call.socket.recv()
        except zmq.Again:
            raise LinkError(
                f"no reply from {self.address} within {self.timeout_s:g} s "
                "(ROSCO would hang here forever)"
            ) from None
        except zmq.ZMQError as err:
            raise LinkError(f"cannot talk to {self._connect_to!r}: {err}") from err
        self.last_reply = reply
        return reply

    def read_reply(self, reply: bytes) -> np.ndarray:
        """Parse a reply as ROSCO does, through its 357-byte buffer that is never cleared.

        Parameters
        ----------
        reply
            The raw reply bytes.

        Returns
        -------
        numpy.ndarray
            The 8 setpoints, shape ``(8,)``.
        """
        buf = self._recv_buffer
        n = min(len(reply), len(buf))
        buf[:n] = reply[:n]
        end = buf.find(0)
        return parse_rosco_reply(bytes(buf if end < 0 else buf[:end]))

    def call(self, status: int, time_s: float, measurements: ArrayLike) -> np.ndarray:
        """One ROSCO call: connect, send the measurements, receive the setpoints, close.

        Parameters
        ----------
        status
            ``iStatus``: 0 first call, 1 running, -1 last call.
        time_s
            Simulation time [s].
        measurements
            The 14 values of :data:`~robustwf.link.rosco_protocol.ROSCO_MEASUREMENT_FIELDS`.

        Returns
        -------
        numpy.ndarray
            The 8 setpoints of :data:`~robustwf.link.rosco_protocol.ROSCO_SETPOINT_FIELDS`.

        Raises
        ------
        LinkError
            If no reply arrives within ``timeout_s``.
        ProtocolError
            If the reply is not 8 comma-separated setpoints.
        """
        payload = self.format_request(status, time_s, measurements)
        setpoints = self.read_reply(self.call_raw(payload))
        self.n_calls += 1
        return setpoints


class RoscoStandIn:
    """N turbines' ROSCOs: each :meth:`exchange` is one call per turbine, in turbine order.

    Parameters
    ----------
    address
        Server endpoint, e.g. ``"tcp://127.0.0.1:5555"``.
    n_turbines
        Number of turbines.
    turbine_ids
        ``ZMQ_ID`` of each turbine; default ``1 .. n_turbines``.
    timeout_s
        Longest wait for each reply [s].
    seed
        Seed of the stale receive-buffer bytes (turbine ``k`` uses ``seed + k``).
    concurrent
        Whether the N calls of a step are made at the same time (all connect and send, then
        all receive), as FAST.Farm's OpenMP threads make them; default one after another.

    Examples
    --------
    >>> with RoscoStandIn("tcp://127.0.0.1:5555", n_turbines=9) as rosco:  # doctest: +SKIP
    ...     setpoints_t8 = rosco.exchange(0.0, measurements_t14)
    ...     rosco.finish(600.0, measurements_t14)
    """

    def __init__(
        self,
        address: str,
        n_turbines: int,
        *,
        turbine_ids: Sequence[int] | None = None,
        timeout_s: float = 10.0,
        seed: int = 0,
        concurrent: bool = False,
    ):
        if isinstance(n_turbines, bool) or not isinstance(n_turbines, (int, np.integer)):
            raise InputError("n_turbines", "a positive integer", n_turbines)
        if n_turbines < 1:
            raise InputError("n_turbines", "a positive integer", n_turbines)
        if not isinstance(concurrent, bool):
            raise InputError("concurrent", "True or False", concurrent)
        self.concurrent = concurrent
        self.timeout_s = float(timeout_s)
        ids = tuple(range(1, n_turbines + 1)) if turbine_ids is None else tuple(turbine_ids)
        if len(ids) != n_turbines:
            raise InputError("turbine_ids", f"{n_turbines} ZMQ_IDs", turbine_ids)
        self.address = address
        self.n_turbines = int(n_turbines)
        self.turbines = [
            RoscoTurbineClient(address, zmq_id, timeout_s=timeout_s, seed=seed + k)
            for k, zmq_id in enumerate(ids)
        ]
        self._status = 0
        self._closed = False
        #: Number of completed :meth:`exchange` calls.
        self.n_exchanges = 0
        #: Setpoints received in the last exchange, shape ``(n_turbines, 8)``.
        self.latest_t8: np.ndarray | None = None

    def exchange(self, time_s: float, measurements_t14: ArrayLike) -> np.ndarray:
        """One control step: every turbine calls once with its measurements.

        Parameters
        ----------
        time_s
            Simulation time [s].
        measurements_t14
            Shape ``(n_turbines, 14)``: each turbine's values of
            :data:`~robustwf.link.rosco_protocol.ROSCO_MEASUREMENT_FIELDS`.

        Returns
        -------
        numpy.ndarray
            Shape ``(n_turbines, 8)``: each turbine's setpoints (``ZMQ_YawOffset`` [deg] in
            column 1, OpenFAST sign), in force from its next step on.
        """
        return self._step(self._status, time_s, measurements_t14)

    def finish(self, time_s: float, measurements_t14: ArrayLike) -> np.ndarray:
        """The last call of every turbine (``iStatus`` -1); the server then ends its run.

        Parameters
        ----------
        time_s
            Simulation time [s].
        measurements_t14
            Shape ``(n_turbines, 14)``, as for :meth:`exchange`.
        """
        return self._step(-1, time_s, measurements_t14)

    def _step(self, status: int, time_s: float, measurements_t14: ArrayLike) -> np.ndarray:
        if self._closed:
            raise LinkError("exchange: the stand-in is closed")
        values = np.asarray(measurements_t14, dtype=np.float64)
        if values.shape != (self.n_turbines, _N_MEASUREMENTS):
            raise InputError(
                "measurements_t14", f"shape ({self.n_turbines}, {_N_MEASUREMENTS})", values.shape
            )
        out = np.empty((self.n_turbines, 8))
        if self.concurrent:
            self._step_concurrently(status, time_s, values, out)
        else:
            for k, turbine in enumerate(self.turbines):
                out[k] = turbine.call(status, time_s, values[k])
        self._status = 1
        self.n_exchanges += 1
        self.latest_t8 = out
        return out

    def _step_concurrently(
        self, status: int, time_s: float, values: np.ndarray, out: np.ndarray
    ) -> None:
        payloads = [
            turbine.format_request(status, time_s, values[k])
            for k, turbine in enumerate(self.turbines)
        ]
        calls: list[RoscoCall] = []
        try:
            for turbine, payload in zip(self.turbines, payloads, strict=True):
                calls.append(turbine.start_call(payload))
            poller = zmq.Poller()
            for call in calls:
                poller.register(call.socket, zmq.POLLIN)
            pending = {call.socket: k for k, call in enumerate(calls)}
            deadline = time.monotonic() + self.timeout_s
            while pending:
                left_ms = int((deadline - time.monotonic()) * 1000)
                ready = dict(poller.poll(max(left_ms, 0))) if left_ms > 0 else {}
                if not ready:
                    ids = sorted(self.turbines[k].zmq_id for k in pending.values())
                    raise LinkError(
                        f"no reply from {self.address} within {self.timeout_s:g} s for "
                        f"ZMQ_IDs {ids} (ROSCO would hang here forever)"
                    )
                for sock in ready:
                    k = pending.pop(sock)
                    poller.unregister(sock)
                    turbine = self.turbines[k]
                    out[k] = turbine.read_reply(turbine.finish_call(calls[k]))
                    turbine.n_calls += 1
        finally:
            for call in calls:
                call.close()

    def close(self) -> None:
        """Nothing stays open between calls; further exchanges are refused."""
        self._closed = True

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
