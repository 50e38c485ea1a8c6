"""The ZeroMQ REP server SOWFA's super controller talks to.

Guarantees
----------
* **Exactly one reply per request**, always. SOWFA blocks in ``zmq_recv`` with no timeout, so an
  unanswered request hangs the LES. Anything that goes wrong with a request — it cannot be
  decoded, has the wrong count, holds NaN/inf, goes back in time, is too long — is counted,
  logged and answered with the held setpoints. Nothing raises out of the serving loop.
* **The controller never delays a reply past** ``budget_s``. Its ``update`` runs in one worker
  thread; if the result is not ready by the deadline, the held setpoints go out (zero-order
  hold) and the result is used from the next request on. While an update is still running,
  new measurements are not queued for it (counted as ``n_controller_busy``). An update the
  controller declares quick (``runs_inline``, or ``runs_inline_at(time_s)`` true for that
  request: :class:`~robustwf.link.controller.SupervisoryController`) is called in the serving
  thread instead, without the hand-off.
* **End of run** is detected by an idle timeout (SOWFA sends no end message). The server then
  shuts down cleanly: sockets closed with linger 0, authenticator stopped, recording written
  with ``complete = 1``.

**Time is checked per client session** (one ZeroMQ connection, told apart by its socket's file
descriptor, ``ZMQ_SRCFD``): a request earlier than its session's last accepted time is rejected
as ``time_backwards``; one whose time is beyond ``max_time_s`` in magnitude, or that jumps more
than ``max_time_jump_s`` past its session's last accepted time, is rejected as
``time_out_of_range``. A rejected time never becomes the session's reference, and one client
cannot make another's requests look out of order: a restarted SOWFA run (a new connection)
starts its clock anew, and a stray client sending ``t = 1e38`` is refused on its own.

Messages longer than ``max_message_bytes`` are refused by ZeroMQ itself (``ZMQ_MAXMSGSIZE``):
the connection is dropped without a reply and the server never sees them; ``n_disconnections``
counts it. Messages between ``max_request_bytes`` (9,900, SOWFA's size) and that limit are
answered with the held setpoints and counted as ``oversize``.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from os import PathLike
from typing import TYPE_CHECKING, Any, NamedTuple, Self

import numpy as np
import zmq
from zmq.utils.monitor import recv_monitor_message

from robustwf.errors import InputError, LinkError, ProtocolError, check_positive
from robustwf.link.controller import (
    Measurements,
    Setpoints,
    SupervisoryController,
    _wrap_measurements,
    measurements_from_values,
    wire_values_from_setpoints,
)
from robustwf.link.protocol import (
    MAX_MESSAGE_BYTES,
    YAW_INPUT_FIELDS,
    FieldLayout,
    RejectReason,
    RequestError,
    encode_reply,
    get_layout,
    max_reply_bytes,
    warm_up,
)
from robustwf.link.protocol import _decode as _decode_request
from robustwf.link.security import SecurityConfig, apply_security, check_bind, endpoint_host

if TYPE_CHECKING:
    from robustwf.link.recorder import ExchangeRecorder

__all__ = [
    "DEFAULT_BIND",
    "DEFAULT_MAX_MESSAGE_BYTES",
    "DEFAULT_MAX_TIME_JUMP_S",
    "DEFAULT_MAX_TIME_S",
    "LinkServer",
    "LinkStatistics",
]

logger = logging.getLogger(__name__)

#: Default endpoint: loopback only, SOWFA's example port.
DEFAULT_BIND = "tcp://127.0.0.1:1876"

#: Default ``ZMQ_MAXMSGSIZE`` [bytes]: slightly above SOWFA's 9,900-byte messages.
DEFAULT_MAX_MESSAGE_BYTES = 10240

_MONITOR_EVENTS = (
    zmq.EVENT_HANDSHAKE_SUCCEEDED
    | zmq.EVENT_ACCEPTED
    | zmq.EVENT_HANDSHAKE_FAILED_AUTH
    | zmq.EVENT_HANDSHAKE_FAILED_PROTOCOL
    | zmq.EVENT_HANDSHAKE_FAILED_NO_DETAIL
    | zmq.EVENT_DISCONNECTED
)

# Rejections of one kind logged at WARNING before the log switches to every N-th.
_LOG_FIRST = 10
_LOG_EVERY = 1000

#: Default largest simulation time accepted [s] (in magnitude; about three years).
DEFAULT_MAX_TIME_S = 1e8
#: Default largest forward step of one client's simulation time [s].
DEFAULT_MAX_TIME_JUMP_S = 3600.0


def _log_limited(count: int, level: int, message: str, *args: Any) -> None:
    """Log the first :data:`_LOG_FIRST` events of a kind (``count``), then every
    :data:`_LOG_EVERY`-th.

    Parameters
    ----------
    count
        How many events of this kind so far, this one included.
    level
        Logging level.
    message, *args
        The log message and its arguments.
    """
    if count <= _LOG_FIRST:
        logger.log(level, message, *args)
    elif count % _LOG_EVERY == 0:
        logger.log(level, "%d so far; latest: " + message, count, *args)


@dataclass
class LinkStatistics:
    """Counters of a :class:`LinkServer` (a snapshot from :meth:`LinkServer.statistics`).

    Parameters
    ----------
    n_requests, n_replies
        Requests received and replies sent; equal unless a send failed.
    n_accepted
        Requests decoded and passed on to the controller.
    n_held
        Replies that repeated setpoints not computed for their request (rejected request,
        controller late, busy or failed).
    n_rejected
        Rejected requests by reason (:class:`~robustwf.link.protocol.RejectReason` name).
    n_controller_updates
        Calls of ``controller.update``.
    n_controller_errors
        Updates that raised or returned invalid setpoints.
    n_controller_late
        Replies sent while an update was still running.
    n_controller_busy
        Accepted requests whose measurements the controller did not get because an earlier
        update was still running.
    n_connections, n_disconnections
        Client handshakes completed, client connections closed (including ones ZeroMQ dropped
        for exceeding ``max_message_bytes``).
    n_auth_failures
        Handshakes refused by authentication (address not allowed, unknown CURVE key).
    n_handshake_failures
        Other failed handshakes (protocol errors).
    n_send_errors, n_internal_errors
        Replies that could not be sent; unexpected errors while handling a request.
    """

    n_requests: int = 0
    n_replies: int = 0
    n_accepted: int = 0
    n_held: int = 0
    n_rejected: dict[str, int] = field(default_factory=dict)
    n_controller_updates: int = 0
    n_controller_errors: int = 0
    n_controller_late: int = 0
    n_controller_busy: int = 0
    n_connections: int = 0
    n_disconnections: int = 0
    n_auth_failures: int = 0
    n_handshake_failures: int = 0
    n_send_errors: int = 0
    n_internal_errors: int = 0

    @property
    def n_rejected_total(self) -> int:
        """All rejected requests."""
        return sum(self.n_rejected.values())

    def copy(self) -> LinkStatistics:
        """An independent copy."""
        return replace(self, n_rejected=dict(self.n_rejected))


class _Held(NamedTuple):
    setpoints: Setpoints
    reply: bytes


class _Call:
    """One call handed to the :class:`_Worker`: done once the worker has run it.

    Lighter than a :class:`concurrent.futures.Future` (no condition variable, nothing
    allocated per wait): the worker releases one lock when the call has finished, and the
    serving thread waits on that lock with a timeout.
    """

    __slots__ = ("args", "error", "fn", "finished", "value")

    def __init__(self, fn: Callable[..., Any], args: tuple[Any, ...]):
        self.fn = fn
        self.args = args
        self.value: Any = None
        self.error: BaseException | None = None
        self.finished = threading.Lock()
        self.finished.acquire()

    def done(self) -> bool:
        """Whether the call has finished (returned or raised)."""
        return not self.finished.locked()

    def wait(self, timeout_s: float) -> bool:
        """Wait at most ``timeout_s`` [s] for the call to finish; whether it has.

        Parameters
        ----------
        timeout_s
            Longest wait [s]; zero or less only looks.
        """
        if not self.finished.locked():
            return True
        if self.finished.acquire(timeout=min(max(0.0, timeout_s), threading.TIMEOUT_MAX)):
            self.finished.release()
            return True
        return False

    def exception(self) -> BaseException | None:
        """What the finished call raised, or ``None``."""
        return self.error

    def result(self) -> Any:
        """What the finished call returned."""
        return self.value


class _Worker:
    """One daemon thread running submitted calls in order; returns :class:`_Call` handles.

    A daemon thread (unlike :class:`concurrent.futures.ThreadPoolExecutor`'s) cannot keep the
    interpreter from exiting when a controller hangs forever.
    """

    def __init__(self) -> None:
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._thread = threading.Thread(
            target=self._run, name="robustwf-link-controller", daemon=True
        )
        self._thread.start()

    def submit(self, fn: Callable[..., Any], *args: Any) -> _Call:
        call = _Call(fn, args)
        self._queue.put(call)
        return call

    def shutdown(self) -> None:
        self._queue.put(None)

    def _run(self) -> None:
        get = self._queue.get
        while True:
            call = get()
            if call is None:
                return
            try:
                call.value = call.fn(*call.args)
            except BaseException as err:  # noqa: BLE001 - every outcome must reach the call
                call.error = err
            call.finished.release()


def _same_wire_values(a: Setpoints, b: Setpoints) -> bool:
    """Whether ``a`` and ``b`` hold bit for bit the same numbers (hence the same reply)."""
    wa, wb = a.wind_direction_deg, b.wind_direction_deg
    if wa != wb or math.copysign(1.0, wa) != math.copysign(1.0, wb):
        return False
    if a.yaw_deg.tobytes() != b.yaw_deg.tobytes() or a.pitch_deg.tobytes() != b.pitch_deg.tobytes():
        return False
    ta, tb = a.generator_torque_Nm, b.generator_torque_Nm
    if ta is None or tb is None:
        return ta is tb
    return ta.tobytes() == tb.tobytes()


#: "No request answered since the monitor was last read" (sessions are descriptors or None).
_NOBODY = object()


def _session_of(parts: list[zmq.Frame]) -> int | None:
    """The client session of a received message: its connection's file descriptor.

    ``None`` where the transport has none (``inproc://``): one session for all such clients.
    """
    try:
        return int(parts[0].get(zmq.SRCFD)) if parts else None
    except zmq.ZMQError:
        return None


class LinkServer:
    """ZeroMQ REP server speaking SOWFA's super-controller protocol.

    Parameters
    ----------
    controller
        The supervisory controller (see
        :class:`~robustwf.link.controller.SupervisoryController`).
    n_turbines
        Number of turbines; every request must describe exactly this many.
    bind
        Endpoint to bind. Port ``0`` or ``*`` picks a free port (see :attr:`endpoint`).
        Non-loopback endpoints need ``security.allow``.
    layout
        Field layout: ``"2019"``, ``"2020"`` or a :class:`~robustwf.link.protocol.FieldLayout`.
    budget_s
        Longest time [s] a reply waits for the controller after the request arrived.
    idle_timeout_s
        The run is over after this long [s] without a request.
    first_request_timeout_s
        How long [s] to wait for the very first request (SOWFA's start-up can take a while);
        ``None`` means ``idle_timeout_s``.
    record
        NetCDF file to record every exchange to, or ``None``.
    record_mode
        What to do with an existing ``record``: ``"new"`` (default) refuses it,
        ``"overwrite"`` replaces it, ``"append"`` continues it.
    flush_interval_s
        Seconds [s] between periodic appends to the recording; finite.
    security
        Allow-list and CURVE settings; default: none (loopback only).
    max_request_bytes
        Longest request [bytes] the decoder accepts.
    max_message_bytes
        ``ZMQ_MAXMSGSIZE`` [bytes]: longer messages are dropped by ZeroMQ with the connection.
    poll_interval_s
        Longest wait [s] before the loop checks :meth:`stop` and the idle timeout.
    max_time_s
        Largest simulation time [s] (in magnitude) a request may carry.
    max_time_jump_s
        Largest forward step [s] of a client session's simulation time.

    Raises
    ------
    InputError
        For invalid settings, initial setpoints or recording paths (an existing file with
        ``record_mode="new"``, a folder, a file another server is recording to).
    LinkError
        If the socket cannot be set up (address in use, exposed bind without allow-list).
    """

    def __init__(
        self,
        controller: SupervisoryController,
        n_turbines: int,
        *,
        bind: str = DEFAULT_BIND,
        layout: str | FieldLayout = "2019",
        budget_s: float = 0.1,
        idle_timeout_s: float = 600.0,
        first_request_timeout_s: float | None = None,
        record: str | PathLike[str] | None = None,
        record_mode: str = "new",
        flush_interval_s: float = 2.0,
        security: SecurityConfig | None = None,
        max_request_bytes: int = MAX_MESSAGE_BYTES,
        max_message_bytes: int = DEFAULT_MAX_MESSAGE_BYTES,
        poll_interval_s: float = 0.05,
        max_time_s: float = DEFAULT_MAX_TIME_S,
        max_time_jump_s: float = DEFAULT_MAX_TIME_JUMP_S,
    ):
        if not isinstance(controller, SupervisoryController):
            raise InputError(
                "controller", "an object with initial_setpoints() and update(time_s, m)", controller
            )
        if isinstance(n_turbines, bool) or not isinstance(n_turbines, (int, np.integer)):
            raise InputError("n_turbines", "a positive integer", n_turbines)
        if n_turbines < 1:
            raise InputError("n_turbines", "a positive integer", n_turbines)
        self.controller = controller
        self.n_turbines = int(n_turbines)
        self.layout = get_layout(layout)
        self.budget_s = check_positive("budget_s", budget_s, allow_zero=True, unit="s")
        self.idle_timeout_s = check_positive("idle_timeout_s", idle_timeout_s, unit="s")
        self.first_request_timeout_s = (
            self.idle_timeout_s
            if first_request_timeout_s is None
            else check_positive("first_request_timeout_s", first_request_timeout_s, unit="s")
        )
        self.poll_interval_s = check_positive("poll_interval_s", poll_interval_s, unit="s")
        self.max_time_s = check_positive("max_time_s", max_time_s, unit="s")
        self.max_time_jump_s = check_positive("max_time_jump_s", max_time_jump_s, unit="s")
        self.security = security if security is not None else SecurityConfig()
        if not isinstance(self.security, SecurityConfig):
            raise InputError("security", "a SecurityConfig", security)
        if not (isinstance(max_request_bytes, int) and max_request_bytes > 0):
            raise InputError("max_request_bytes", "a positive integer [bytes]", max_request_bytes)
        if not (isinstance(max_message_bytes, int) and max_message_bytes >= max_request_bytes):
            raise InputError(
                "max_message_bytes",
                f"an integer >= max_request_bytes ({max_request_bytes})",
                max_message_bytes,
            )
        self.max_request_bytes = max_request_bytes
        self.max_message_bytes = max_message_bytes
        self._check_farm()
        self._yaw_input = next((f for f in YAW_INPUT_FIELDS if f in self.layout.inputs), None)
        warm_up()
        initial = controller.initial_setpoints()
        try:
            self._held = self._make_held(initial)
        except (InputError, ProtocolError) as err:
            raise InputError("controller.initial_setpoints()", "valid setpoints", str(err)) from err

        self._stats = LinkStatistics()
        self._stop = threading.Event()
        self._done = threading.Event()
        self._state_lock = threading.Lock()
        self._serving = False
        self._closed = False
        self._thread: threading.Thread | None = None
        self._pending: _Call | None = None
        # last accepted simulation time [s] per client session (socket fd; None: no socket)
        self._session_times: dict[int | None, float] = {}
        self._session: int | None = None
        self._reject_log_counts: dict[RejectReason, int] = {}
        self._end_of_run: str | None = None
        self.end_reason = ""

        check_bind(bind, self.security)
        self._context = zmq.Context()
        self._auth = None
        self._monitor: zmq.Socket | None = None
        self._socket = self._context.socket(self._socket_type)
        try:
            self._socket.linger = 0
            self._socket.setsockopt(zmq.MAXMSGSIZE, self.max_message_bytes)
            if ":" in endpoint_host(bind)[1]:
                self._socket.ipv6 = True
            self._auth = apply_security(self._context, self._socket, self.security)
            self._monitor = self._socket.get_monitor_socket(_MONITOR_EVENTS)
            self._socket.bind(bind)
            self.endpoint: str = self._socket.getsockopt_string(zmq.LAST_ENDPOINT)
        except (zmq.ZMQError, InputError) as err:
            self._close_sockets()
            raise LinkError(f"bind: expected an endpoint this server can bind, received "
                            f"{bind!r} (cannot serve on it: {err})") from err

        self._recorder: ExchangeRecorder | None = None
        if record is not None:
            try:
                # imported here: a server that does not record loads neither h5netcdf nor xarray
                from robustwf.link.recorder import ExchangeRecord, ExchangeRecorder

                self._record_type = ExchangeRecord
                self._recorder = ExchangeRecorder(
                    record,
                    self.layout,
                    self.n_turbines,
                    mode=record_mode,
                    flush_interval_s=flush_interval_s,
                    attrs={
                        "endpoint": self.endpoint,
                        "controller": type(controller).__qualname__,
                        "budget_s": self.budget_s,
                        **self._record_attrs(),
                    },
                    per_turbine=self._per_turbine_records,
                )
            except Exception:
                self._close_sockets()
                raise
        self._worker = _Worker()
        # a controller that promises to return at once is called in the serving thread: no
        # hand-off to the worker (about 30 us per request on a 2-core machine)
        self._inline = getattr(controller, "runs_inline", False) is True
        # one that says, request by request, when its update returns at once
        inline_at = getattr(controller, "runs_inline_at", None)
        self._inline_at = inline_at if callable(inline_at) else None
        logger.info(
            "%s link serving on %s: %d turbines, layout %s, budget %.3g s, idle timeout %.3g s",
            self.protocol,
            self.endpoint,
            self.n_turbines,
            self.layout.name,
            self.budget_s,
            self.idle_timeout_s,
        )

    #: Name of the wire protocol, for logs and recordings.
    protocol = "SOWFA"
    #: Whether a recording row holds one turbine's request (ROSCO) or the farm's (SOWFA).
    _per_turbine_records = False
    #: Log level of connection and disconnection events.
    _connection_log_level = logging.INFO
    #: ZeroMQ socket type served on (ROSCO's server: ``ROUTER``, to answer out of order).
    _socket_type = zmq.REP
    #: Whether the loop waits in the socket's own receive (SOWFA's REP wire: one request at a
    #: time, answered at once) instead of polling the socket and the monitor (ROSCO's server,
    #: whose held replies fall due between requests).
    _blocking_receive = True

    # ------------------------------------------------------------------ public API
    @property
    def held_setpoints(self) -> Setpoints:
        """The setpoints the next reply would carry if nothing new arrives."""
        return self._held.setpoints

    @property
    def recorder(self) -> ExchangeRecorder | None:
        """The exchange recorder, if recording."""
        return self._recorder

    def statistics(self) -> LinkStatistics:
        """A snapshot of the counters."""
        return self._stats.copy()

    def serve_forever(self) -> str:
        """Serve until the idle timeout or :meth:`stop`, then shut down cleanly.

        May be called from any thread, once per server.

        Returns
        -------
        str
            Why it ended: ``"idle_timeout"`` or ``"stopped"`` (``"interrupted"`` is recorded
            when a ``KeyboardInterrupt`` ends it, which is then re-raised); the ROSCO server
            also ends with ``"all_finished"`` when every turbine has sent its last call.
        """
        self._claim("serve_forever")
        return self._serve()

    def start(self) -> LinkServer:
        """Serve in a background thread; returns ``self``."""
        self._claim("start")
        self._thread = threading.Thread(
            target=self._serve, name="robustwf-link-server", daemon=True
        )
        self._thread.start()
        return self

    def stop(self) -> None:
        """Ask the serving loop to finish (thread-safe; returns at once)."""
        self._stop.set()

    def join(self, timeout_s: float | None = None) -> bool:
        """Wait until the server has shut down; returns whether it has.

        Parameters
        ----------
        timeout_s
            Longest wait [s]; ``None`` waits for ever.
        """
        return self._done.wait(timeout_s)

    def close(self, timeout_s: float = 10.0) -> None:
        """Stop, wait for the shutdown and release everything (also if never served).

        Parameters
        ----------
        timeout_s
            Longest wait for a serving server to shut down [s].
        """
        self.stop()
        with self._state_lock:
            serving = self._serving
            self._serving = True
        if serving:
            self.join(timeout_s)
        else:
            self._shutdown("stopped")

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ the loop
    def _claim(self, caller: str) -> None:
        with self._state_lock:
            if self._serving or self._closed:
                raise LinkError(f"{caller}: this server is already serving or closed")
            self._serving = True

    def _serve(self) -> str:
        reason = "internal_error"
        try:
            reason = self._loop()
        except KeyboardInterrupt:
            reason = "interrupted"
            raise
        finally:
            self._shutdown(reason)
        return reason

    def _loop(self) -> str:
        if self._blocking_receive:
            return self._receive_loop()
        return self._poll_loop()

    def _receive_loop(self) -> str:
        """The SOWFA loop: wait in the socket's receive (at most ``poll_interval_s``), answer.

        No poll of the socket and the monitor per request: the monitor's events are taken
        after each reply has gone out (off the round trip), at every receive timeout, and
        before a request's time is refused (:meth:`_accept`: a new connection on a closed
        one's descriptor starts its clock afresh).
        """
        sock = self._socket
        sock.rcvtimeo = max(1, int(self.poll_interval_s * 1000))
        recv = sock.recv
        stop = self._stop
        last_activity = time.monotonic()
        timeout = self.first_request_timeout_s
        self._drain_monitor()
        while not stop.is_set():
            try:
                frame = recv(copy=False)
            except zmq.Again:
                self._drain_monitor()
                if time.monotonic() - last_activity > timeout:
                    logger.info("no request for %.3g s: end of run", timeout)
                    return "idle_timeout"
                continue
            except zmq.ZMQError as err:
                if err.errno != zmq.EINTR:
                    self._receive_failed(err)
                continue
            self._drain_monitor(self._serve_frame(frame))
            last_activity = time.monotonic()
            timeout = self.idle_timeout_s
            if self._end_of_run is not None:
                return self._end_of_run
        return "stopped"

    def _serve_frame(self, frame: zmq.Frame) -> Any:
        """Answer the request that begins with ``frame`` (its other frames are read here);
        returns the request's session (:data:`_NOBODY` if it could not be read)."""
        if frame.more:
            parts = [frame]
            try:
                while parts[-1].more:  # a message arrives whole: the rest is there
                    parts.append(self._socket.recv(zmq.NOBLOCK, copy=False))
            except zmq.ZMQError as err:
                self._receive_failed(err)
                return _NOBODY
            session = _session_of(parts)
            self._send(self.handle_request([p.bytes for p in parts], session=session))
            return session
        try:
            session = int(frame.get(zmq.SRCFD))
        except zmq.ZMQError:
            session = None
        self._send(self.handle_request([frame.bytes], session))
        return session

    def _receive_failed(self, err: zmq.ZMQError) -> None:
        """Count and log a failed receive; pay a reply still owed (``EFSM``) with the held one."""
        self._stats.n_internal_errors += 1
        logger.error("receive failed", exc_info=(type(err), err, err.__traceback__))
        if err.errno == zmq.EFSM:
            # The REP socket still owes a reply (a send failed earlier): pay it with the
            # held setpoints so the state machine can receive again.
            self._send(self._fallback_reply())

    def _poll_loop(self) -> str:
        poller = zmq.Poller()
        poller.register(self._socket, zmq.POLLIN)
        poller.register(self._monitor, zmq.POLLIN)
        last_activity = time.monotonic()
        timeout = self.first_request_timeout_s
        poll_ms = max(1, int(self.poll_interval_s * 1000))
        while True:
            if self._stop.is_set():
                return "stopped"
            try:
                ready = dict(poller.poll(self._poll_ms(poll_ms)))
            except zmq.ZMQError as err:
                if err.errno == zmq.EINTR:
                    continue
                logger.exception("poll failed")
                self._stats.n_internal_errors += 1
                time.sleep(self.poll_interval_s)
                continue
            self._after_poll()
            if self._monitor in ready:
                self._drain_monitor()
            if self._socket in ready:
                self._serve_one()
                last_activity = time.monotonic()
                timeout = self.idle_timeout_s
                if self._end_of_run is not None:
                    return self._end_of_run
            elif time.monotonic() - last_activity > timeout:
                logger.info("no request for %.3g s: end of run", timeout)
                return "idle_timeout"

    def _drain_monitor(self, answered: Any = _NOBODY) -> None:
        """Take the monitor's pending events: connection counts, sessions' clocks.

        ``answered`` is the session of the request answered since the last look, if any
        (:meth:`_receive_loop` looks after each reply). An ``ACCEPTED`` event for that very
        descriptor, with no ``DISCONNECTED`` before it, is the connection that request came on
        (ZeroMQ reports a connection before its first message): its clock is kept.
        """
        monitor = self._monitor
        closed: set[int] = set()
        while monitor is not None:
            try:
                if not monitor.get(zmq.EVENTS) & zmq.POLLIN:
                    return
                event = recv_monitor_message(monitor, zmq.NOBLOCK)
            except zmq.Again:
                return
            except zmq.ZMQError:
                logger.exception("monitor socket failed")
                return
            kind = event["event"]
            if kind == zmq.EVENT_ACCEPTED:
                # a new connection (its fd may be a closed one's): its clock starts afresh
                if event["value"] != answered or event["value"] in closed:
                    self._session_times.pop(event["value"], None)
            elif kind == zmq.EVENT_HANDSHAKE_SUCCEEDED:
                self._stats.n_connections += 1
                logger.log(
                    self._connection_log_level,
                    "client connected (%d so far)",
                    self._stats.n_connections,
                )
            elif kind == zmq.EVENT_DISCONNECTED:
                self._stats.n_disconnections += 1
                self._session_times.pop(event["value"], None)
                closed.add(event["value"])
                logger.log(self._connection_log_level, "client disconnected")
            elif kind == zmq.EVENT_HANDSHAKE_FAILED_AUTH:
                self._stats.n_auth_failures += 1
                _log_limited(
                    self._stats.n_auth_failures,
                    logging.WARNING,
                    "client refused by authentication (%s)",
                    event["endpoint"],
                )
            else:
                self._stats.n_handshake_failures += 1
                _log_limited(
                    self._stats.n_handshake_failures,
                    logging.WARNING,
                    "client handshake failed: event %s",
                    event,
                )

    def _serve_one(self) -> None:
        try:
            parts = self._socket.recv_multipart(zmq.NOBLOCK, copy=False)
        except zmq.Again:
            return
        except zmq.ZMQError as err:
            self._receive_failed(err)
            return
        self._send(self.handle_request([p.bytes for p in parts], session=_session_of(parts)))

    def _send(self, reply: bytes) -> None:
        # Counted before the send so that a client that has its reply also sees it counted.
        self._stats.n_replies += 1
        try:
            self._socket.send(reply)
        except zmq.ZMQError:
            self._stats.n_replies -= 1
            self._stats.n_send_errors += 1
            logger.exception("sending the reply failed")

    def handle_request(self, frames: list[bytes], session: int | None = None) -> bytes:
        """Process one request exactly as the serving loop does, without the socket.

        Decodes or rejects the request, runs the controller within the budget, records the
        exchange and returns the reply. Never raises: anything unexpected is logged, counted as
        an internal error and answered with the held setpoints. The serving loop calls it for
        every message; call it yourself only on a server that is not serving (tests, replays).

        Parameters
        ----------
        frames
            The message frames (SOWFA sends one).
        session
            The client session the request came from (the serving loop passes the
            connection's file descriptor); its simulation time is checked against that
            session's alone. ``None``: one session for every call without a socket.

        Returns
        -------
        bytes
            The reply to send.
        """
        start = time.perf_counter()
        self._stats.n_requests += 1
        self._session = session
        try:
            reply, partial = self._process(frames, start)
        except Exception:
            self._stats.n_internal_errors += 1
            logger.exception("unexpected error while handling a request; replying held setpoints")
            reply = self._fallback_reply()
            partial = (float("nan"), None, int(RejectReason.ACCEPTED), True, False, False)
        if self._recorder is not None:
            time_s, values, rejected, held, late, error = partial[:6]
            try:
                self._recorder.append(
                    self._record_type(
                        wall_time_s=time.time() - (time.perf_counter() - start),
                        time_s=time_s,
                        values_tm=values,
                        setpoints=self._held.setpoints,
                        rejected=rejected,
                        held=held,
                        controller_late=late,
                        controller_error=error,
                        latency_s=time.perf_counter() - start,
                        request_bytes=sum(len(f) for f in frames),
                        turbine=partial[6] if len(partial) > 6 else -1,
                        status=partial[7] if len(partial) > 7 else 0,
                    )
                )
            except Exception:
                self._stats.n_internal_errors += 1
                logger.exception("recording the exchange failed")
        return reply

    def _process(self, frames: list[bytes], start: float) -> tuple[bytes, tuple[Any, ...]]:
        error = False
        if self._pending is not None and self._pending.done():
            error = not self._absorb()
        request: Any = None
        try:
            if len(frames) != 1:
                raise RequestError(
                    RejectReason.MULTIPART,
                    "request",
                    "a single-frame message",
                    f"{len(frames)} frames",
                )
            request = self._decode(frames[0])
            step = self._accept(request)
        except RequestError as err:
            self._reject(err)
            self._stats.n_held += 1
            late = self._pending is not None
            if late:
                self._stats.n_controller_late += 1
            time_s, values_tm = self._record_values(request)
            return self._rejected_reply(request, err), (
                time_s,
                values_tm,
                int(err.reason),
                True,
                late,
                error,
                *self._record_extra(request, err),
            )
        self._stats.n_accepted += 1
        fresh = False
        if step is not None:
            fresh, ok = self._run_controller(*step, start + self.budget_s)
            error = (not ok) or error
        late = self._pending is not None
        if late:
            self._stats.n_controller_late += 1
        if not fresh:
            self._stats.n_held += 1
        time_s, values_tm = self._record_values(request)
        return self._reply(request), (
            time_s,
            values_tm,
            0,
            not fresh,
            late,
            error,
            *self._record_extra(request, None),
        )

    def _run_controller(
        self, time_s: float, measurements: Measurements, deadline: float
    ) -> tuple[bool, bool]:
        """Hand one step to the controller within the budget; returns ``(fresh, ok)``."""
        ok = True
        fresh = False
        if self._pending is not None:
            if self._pending.wait(deadline - time.perf_counter()):
                ok = self._absorb()
        if self._pending is None:
            self._stats.n_controller_updates += 1
            if self._inline or self._quick(time_s):
                # called here, in the serving thread: no future, no hand-off
                try:
                    result = self.controller.update(time_s, measurements)
                except Exception as err:  # noqa: BLE001 - a controller failure is held
                    self._controller_failed(
                        "controller update raised; holding setpoints",
                        exc_info=(type(err), err, err.__traceback__),
                    )
                    return False, False
                taken = self._take(result)
                return taken, taken and ok
            else:
                self._pending = self._worker.submit(self.controller.update, time_s, measurements)
            if self._pending.wait(deadline - time.perf_counter()):
                absorbed = self._absorb()
                ok = absorbed and ok
                fresh = absorbed
        else:
            self._stats.n_controller_busy += 1
        return fresh, ok

    def _quick(self, time_s: float) -> bool:
        """Whether the controller says its update at ``time_s`` returns at once
        (``runs_inline_at``); a controller that cannot say (it raises) gets the worker."""
        if self._inline_at is None:
            return False
        try:
            return self._inline_at(time_s) is True
        except Exception:  # noqa: BLE001 - the worker path is always safe
            return False

    # ------------------------------------------------------------------ protocol hooks
    # The SOWFA wire; :class:`~robustwf.link.rosco_server.RoscoServer` overrides these.
    def _check_farm(self) -> None:
        """Refuse a farm whose worst-case reply does not fit the client's buffer."""
        worst = max_reply_bytes(self.layout, self.n_turbines)
        if worst > MAX_MESSAGE_BYTES:
            raise InputError(
                "n_turbines",
                f"a farm whose reply fits SOWFA's {MAX_MESSAGE_BYTES}-byte buffer "
                f"(layout {self.layout.name!r}: at most "
                f"{(MAX_MESSAGE_BYTES - 2) // (16 * self.layout.n_outputs)} turbines)",
                self.n_turbines,
            )

    def _record_attrs(self) -> dict[str, Any]:
        """Extra global attributes of the recording."""
        return {}

    def _decode(self, frame: bytes) -> tuple[float, np.ndarray]:
        """Decode one request frame (raises :class:`RequestError`)."""
        return _decode_request(frame, self.layout, self.n_turbines, self.max_request_bytes)

    def _accept(self, request: Any) -> tuple[float, Measurements] | None:
        """Check a decoded request against the run; the step for the controller, if any."""
        time_s, values_tm = request
        last = self._session_times.get(self._session)
        # in order and in range (decoded times are finite): _check_time's test, without the call
        in_order = last is None or (last <= time_s and time_s - last <= self.max_time_jump_s)
        if not (in_order and abs(time_s) <= self.max_time_s):
            try:
                self._check_time(time_s, last)
            except RequestError:
                if last is None:
                    raise
                # the loop takes the monitor's events after each reply: one that came since
                # (a new connection on a closed one's descriptor) may clear this session's clock
                self._drain_monitor()
                self._check_time(time_s, self._session_times.get(self._session))
        self._session_times[self._session] = time_s
        wind = self._held.setpoints.wind_direction_deg
        if self._yaw_input is None:
            # what measurements_from_values does for a layout without a nacelle-yaw field
            values_tm.setflags(write=False)
            return time_s, _wrap_measurements(time_s, self.layout, values_tm, None, wind)
        return time_s, measurements_from_values(time_s, values_tm, self.layout, wind)

    def _check_time(self, time_s: float, last_s: float | None) -> None:
        """Refuse an absurd time, or one out of order after the same client's ``last_s`` [s]."""
        if not abs(time_s) <= self.max_time_s:
            raise RequestError(
                RejectReason.TIME_OUT_OF_RANGE,
                "time",
                f"a simulation time within +-{self.max_time_s:g} s",
                time_s,
            )
        if last_s is None:
            return
        if time_s < last_s:
            raise RequestError(
                RejectReason.TIME_BACKWARDS,
                "time",
                f"a time >= this client's last accepted one ({last_s:g} s)",
                time_s,
            )
        if time_s - last_s > self.max_time_jump_s:
            raise RequestError(
                RejectReason.TIME_OUT_OF_RANGE,
                "time",
                f"at most {self.max_time_jump_s:g} s after this client's last accepted time "
                f"({last_s:g} s)",
                time_s,
            )

    def _record_values(self, request: Any) -> tuple[float, np.ndarray | None]:
        """Simulation time [s] and farm values of a request for the recording."""
        if request is None:
            return float("nan"), None
        return request

    def _record_extra(self, request: Any, err: RequestError | None) -> tuple[int, ...]:
        """Extra recording fields of a request: ``()`` or ``(turbine, status)``."""
        return ()

    def _reply(self, request: Any) -> bytes:
        """The reply to an accepted request: the held setpoints."""
        return self._held.reply

    def _rejected_reply(self, request: Any, err: RequestError) -> bytes:
        """The reply to a rejected request: the held setpoints."""
        return self._held.reply

    def _fallback_reply(self) -> bytes:
        """The reply when handling a request failed unexpectedly."""
        return self._held.reply

    def _poll_ms(self, poll_ms: int) -> int:
        """How long [ms] the loop's next poll may wait (at most ``poll_ms``)."""
        return poll_ms

    def _after_poll(self) -> None:
        """Called after every poll of the loop (ROSCO: replies whose budget ran out go out)."""

    # ------------------------------------------------------------------ helpers
    def _make_held(self, setpoints: Any) -> _Held:
        if not isinstance(setpoints, Setpoints):
            raise InputError("setpoints", "a Setpoints instance", setpoints)
        if setpoints.n_turbines != self.n_turbines:
            raise InputError("setpoints", f"{self.n_turbines} turbines", setpoints.n_turbines)
        held = self.__dict__.get("_held")
        if held is not None and _same_wire_values(held.setpoints, setpoints):
            # the same numbers as the reply in force: its bytes again (a controller that
            # returns new Setpoints objects every step with values that rarely change)
            return _Held(setpoints, held.reply)
        wire = wire_values_from_setpoints(setpoints, self.layout)
        return _Held(setpoints, encode_reply(wire, max_bytes=MAX_MESSAGE_BYTES))

    def _absorb(self) -> bool:
        """Take the finished update's result; returns ``False`` if it failed."""
        future = self._pending
        self._pending = None
        if future is None:
            return True
        err = future.exception()
        if err is not None:
            self._controller_failed(
                "controller update raised; holding setpoints",
                exc_info=(type(err), err, err.__traceback__),
            )
            return False
        return self._take(future.result())

    def _take(self, result: Any) -> bool:
        """Hold an update's result (``None``: keep holding); ``False`` if it is invalid."""
        if result is None:
            return True
        try:
            self._held = self._make_held(result)
        except (InputError, ProtocolError) as bad:
            self._controller_failed(f"controller returned invalid setpoints ({bad}); holding")
            return False
        return True

    def _controller_failed(self, message: str, exc_info: Any = None) -> None:
        self._stats.n_controller_errors += 1
        count = self._stats.n_controller_errors
        if count <= _LOG_FIRST:
            logger.error(message, exc_info=exc_info)
        elif count % _LOG_EVERY == 0:
            logger.error("%d controller failures so far; latest: %s", count, message)

    def _reject(self, err: RequestError) -> None:
        name = err.reason.name.lower()
        self._stats.n_rejected[name] = self._stats.n_rejected.get(name, 0) + 1
        count = self._reject_log_counts.get(err.reason, 0) + 1
        self._reject_log_counts[err.reason] = count
        if count <= _LOG_FIRST:
            logger.warning("rejected request (%s): %s; replying held setpoints", name, err)
        elif count % _LOG_EVERY == 0:
            logger.warning("%d requests rejected as %s so far; latest: %s", count, name, err)

    def _close_sockets(self) -> None:
        if self._monitor is not None:
            try:
                self._socket.disable_monitor()
            except zmq.ZMQError:
                pass
            self._monitor.close(linger=0)
            self._monitor = None
        self._socket.close(linger=0)
        if self._auth is not None:
            self._auth.stop()
            self._auth = None
        self._context.term()

    def _shutdown(self, reason: str) -> None:
        if self._closed:
            return
        self._closed = True
        self.end_reason = reason
        try:
            self._close_sockets()
        except Exception:
            logger.exception("closing the sockets failed")
        self._worker.shutdown()
        if self._recorder is not None:
            self._recorder.close(end_reason=reason)
        stats = self._stats
        logger.info(
            "%s link closed (%s): %d requests, %d replies, %d held, rejected %s, "
            "%d controller errors",
            self.protocol,
            reason,
            stats.n_requests,
            stats.n_replies,
            stats.n_held,
            stats.n_rejected or "none",
            stats.n_controller_errors,
        )
        self._done.set()
