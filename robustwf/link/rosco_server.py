"""The ZeroMQ server ROSCO's wind-farm-control interface talks to (FAST.Farm, OpenFAST).

:class:`RoscoServer` is a :class:`~robustwf.link.server.LinkServer` with ROSCO's wire: it keeps
the server's guarantees (one reply per request within ``budget_s``, zero-order hold while an
update runs, recording, loopback default, ZAP allow-list, ``ZMQ_MAXMSGSIZE``) and adds what
ROSCO needs.

* **One request per turbine and call**, on a connection of its own: every ROSCO call connects,
  sends, receives and closes. The turbine is identified by ``ZMQ_ID``, mapped to the case's
  turbines in order (``turbine_ids``). A request with an unknown ID is answered with ROSCO's
  neutral defaults and logged; a second report of a time an ID has already reported (two
  turbines with one ID, or a clock going back without a restart) is answered with that
  turbine's held setpoints and logged (``duplicate_id``).
* **Steps across turbines**: the controller gets one farm-wide
  :class:`~robustwf.link.controller.Measurements` per control step, when every turbine
  reported that time (turbines of one FAST.Farm step arrive in any order). A turbine missing
  from ``lost_after_steps`` newer steps is logged as stopped and the farm goes on without it
  (its last reading stands in; of the steps it held up, the newest complete one goes to the
  controller) until it reports again; one that reports times the farm has
  passed (restarted, ``iStatus`` 0) is logged and likewise stands aside until it catches up.
  No step reaches the controller before every turbine has reported once.
* **Replies**: each turbine gets its own 8 setpoints from the held
  :class:`~robustwf.link.controller.Setpoints`: ``ZMQ_PitOffset`` = the pitch setpoint [rad]
  on every blade, no torque offset, reference ratios 1, and ``ZMQ_YawOffset`` by
  ``yaw_reference``: ``"relative"`` (ROSCO's own meaning) sends
  :func:`robustwf.conventions.rosco_yaw_offset_from_yaw` of the yaw setpoint, a misalignment
  from the turbine's own measured wind direction; ``"heading"`` sends the offset that turns the
  nacelle, from the reading of this call, to the controller's absolute heading
  (:func:`robustwf.conventions.rosco_yaw_offset_from_heading` of ``wind_direction - yaw``),
  which is what SOWFA's compass setpoint commands.
* **When a reply goes out** (``replies``): ``"immediate"`` answers every call at once, with the
  set-points held then, so that turbines that call one after another (FAST.Farm without
  OpenMP) never wait for each other; the turbines that call before the last one of a step get
  the set-points of the step before. ``"step"`` holds each call of a step until the step is
  complete and the controller has run on it, and answers all of them with the step's
  set-points, as SOWFA's wire does with its one reply per step; the socket is a ``ROUTER`` so
  that replies go out in any order. A call still waiting ``budget_s`` after it arrived (a
  turbine of its step stopped reporting) is answered with the held set-points and logged, so
  a lost turbine never hangs the others. It needs turbines that call at the same time
  (FAST.Farm's OpenMP threads, AMR-Wind's ranks, the plant's
  :class:`~robustwf.link.rosco_standin.RoscoStandIn` with ``concurrent=True``): one after
  another, each but the last would wait the budget. :class:`LockstepRoscoServer` is the
  server of ``robustwf run --link rosco`` (``"step"``, ``"heading"``): it reproduces the SOWFA
  wire's run.
* **End of run**: when every turbine has sent ``iStatus`` -1 (``"all_finished"``) or after the
  idle timeout.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import zmq

from robustwf.conventions import (
    heading_from_rosco,
    heading_from_yaw,
    rosco_yaw_offset_from_heading,
    wind_direction_from_rosco,
    yaw_from_heading,
)
from robustwf.conventions import rosco_yaw_offset_from_yaw as _offset_from_yaw
from robustwf.errors import InputError
from robustwf.link.controller import Measurements, Setpoints
from robustwf.link.protocol import RejectReason, RequestError
from robustwf.link.rosco_protocol import (
    ROSCO_DEFAULT_SETPOINTS,
    ROSCO_LAYOUT,
    ROSCO_MEASUREMENT_FIELDS,
    ROSCO_MESSAGE_BYTES,
    RoscoRequest,
    decode_rosco_request,
    encode_rosco_reply,
)
from robustwf.link.server import _LOG_EVERY, _LOG_FIRST, LinkServer, _Held

__all__ = [
    "DEFAULT_ROSCO_BIND",
    "DEFAULT_ROSCO_MAX_MESSAGE_BYTES",
    "LockstepRoscoServer",
    "REPLY_MODES",
    "RoscoServer",
    "YAW_REFERENCES",
]

logger = logging.getLogger(__name__)

#: Default endpoint: loopback only, the port of ROSCO's examples (``tcp://localhost:5555``).
DEFAULT_ROSCO_BIND = "tcp://127.0.0.1:5555"

#: Default ``ZMQ_MAXMSGSIZE`` [bytes]: well above ROSCO's 357-byte requests.
DEFAULT_ROSCO_MAX_MESSAGE_BYTES = 1024

_HEADING = ROSCO_MEASUREMENT_FIELDS.index("nacelle_heading_deg")
_VANE = ROSCO_MEASUREMENT_FIELDS.index("nacelle_vane_deg")
_N_FIELDS = ROSCO_LAYOUT.n_inputs
_DEFAULT_REPLY = encode_rosco_reply(ROSCO_DEFAULT_SETPOINTS)

#: When a call is answered: at once, or when its step is complete (see the module docstring).
REPLY_MODES = ("immediate", "step")
#: What ``ZMQ_YawOffset`` is relative to: the turbine's reading, or absolute headings.
YAW_REFERENCES = ("relative", "heading")


class _Step:
    """The readings of one simulation time, filled as the turbines report it."""

    __slots__ = ("reported", "time_s", "values")

    def __init__(self, time_s: float, n_turbines: int):
        self.time_s = time_s
        self.values = np.full((n_turbines, _N_FIELDS), np.nan)
        self.reported = np.zeros(n_turbines, dtype=bool)


class _Waiting:
    """A call held until its step is complete: where to send the reply and what to put in it."""

    __slots__ = ("arrived", "deadline", "envelope", "index", "reading", "record", "time_s")

    def __init__(
        self,
        envelope: list[bytes],
        index: int,
        reading: float,
        time_s: float,
        arrived: float,
        deadline: float,
        record: Any,
    ):
        self.envelope = envelope
        self.index = index
        self.reading = reading
        self.time_s = time_s
        self.arrived = arrived
        self.deadline = deadline
        self.record = record


class _Capture:
    """Stands in for the recorder while a call is handled: keeps its record for later."""

    __slots__ = ("record",)

    def __init__(self) -> None:
        self.record: Any = None

    def append(self, record: Any) -> None:
        self.record = record


def _split_envelope(parts: list[bytes]) -> tuple[list[bytes], list[bytes]]:
    """A ROUTER message's routing envelope (through the empty delimiter) and its body.

    A peer that sends no delimiter (not a REQ socket) gets its routing ID back alone.
    """
    for k in range(1, len(parts)):
        if not parts[k]:
            return parts[: k + 1], parts[k + 1 :]
    return parts[:1], parts[1:]


class RoscoServer(LinkServer):
    """ZeroMQ server speaking ROSCO's wind-farm-control protocol to N turbines.

    A ``ROUTER`` socket: to ROSCO's REQ clients a REP server that can answer out of order.

    Parameters
    ----------
    controller
        The supervisory controller (see
        :class:`~robustwf.link.controller.SupervisoryController`); it gets measurements of the
        layout :data:`~robustwf.link.rosco_protocol.ROSCO_LAYOUT`.
    n_turbines
        Number of turbines.
    turbine_ids
        ``ZMQ_ID`` of each turbine, in the case's turbine order; default ``1 .. n_turbines``.
    bind
        Endpoint to bind (default loopback port 5555); port ``0`` picks a free one.
    lost_after_steps
        A turbine missing from this many newer steps is taken as stopped.
    replies
        ``"immediate"`` (default) answers every call at once; ``"step"`` holds the calls of a
        step until it is complete, at most ``budget_s`` each (see the module docstring).
    yaw_reference
        ``"relative"`` (default): ``ZMQ_YawOffset`` is the yaw setpoint, a misalignment from
        each turbine's own reading; ``"heading"``: the offset that turns the nacelle from this
        call's reading to the controller's absolute heading, as SOWFA's setpoint does.
    budget_s, idle_timeout_s, first_request_timeout_s
        As for :class:`~robustwf.link.server.LinkServer`.
    record, record_mode, flush_interval_s, security
        As for :class:`~robustwf.link.server.LinkServer`.
    max_request_bytes
        Longest request [bytes] the decoder accepts (ROSCO sends 357).
    max_message_bytes
        ``ZMQ_MAXMSGSIZE`` [bytes]: longer messages are dropped by ZeroMQ with the connection.
    poll_interval_s
        Longest wait [s] before the loop checks :meth:`stop` and the idle timeout.

    Raises
    ------
    InputError
        For invalid settings, IDs or initial setpoints.
    LinkError
        If the socket cannot be set up.
    """

    protocol = "ROSCO"
    _per_turbine_records = True
    _socket_type = zmq.ROUTER
    _blocking_receive = False
    #: Defaults of ``replies`` and ``yaw_reference``.
    default_replies = "immediate"
    default_yaw_reference = "relative"
    # every ROSCO call is a connection of its own
    _connection_log_level = logging.DEBUG

    def __init__(
        self,
        controller: Any,
        n_turbines: int,
        *,
        turbine_ids: Sequence[int] | None = None,
        bind: str = DEFAULT_ROSCO_BIND,
        lost_after_steps: int = 3,
        replies: str | None = None,
        yaw_reference: str | None = None,
        budget_s: float = 0.1,
        idle_timeout_s: float = 600.0,
        first_request_timeout_s: float | None = None,
        record: Any = None,
        record_mode: str = "new",
        flush_interval_s: float = 2.0,
        security: Any = None,
        max_request_bytes: int = ROSCO_MESSAGE_BYTES,
        max_message_bytes: int = DEFAULT_ROSCO_MAX_MESSAGE_BYTES,
        poll_interval_s: float = 0.05,
    ):
        if isinstance(n_turbines, bool) or not isinstance(n_turbines, (int, np.integer)):
            raise InputError("n_turbines", "a positive integer", n_turbines)
        if n_turbines < 1:
            raise InputError("n_turbines", "a positive integer", n_turbines)
        ids = tuple(range(1, int(n_turbines) + 1)) if turbine_ids is None else tuple(turbine_ids)
        if len(ids) != n_turbines or not all(
            isinstance(i, (int, np.integer)) and not isinstance(i, bool) for i in ids
        ):
            raise InputError("turbine_ids", f"{n_turbines} integer ZMQ_IDs", turbine_ids)
        if len(set(ids)) != len(ids):
            raise InputError("turbine_ids", "distinct ZMQ_IDs", turbine_ids)
        if isinstance(lost_after_steps, bool) or not (
            isinstance(lost_after_steps, (int, np.integer)) and lost_after_steps >= 1
        ):
            raise InputError("lost_after_steps", "a positive integer", lost_after_steps)
        replies = self.default_replies if replies is None else replies
        if replies not in REPLY_MODES:
            raise InputError("replies", f"one of {REPLY_MODES}", replies)
        yaw_reference = self.default_yaw_reference if yaw_reference is None else yaw_reference
        if yaw_reference not in YAW_REFERENCES:
            raise InputError("yaw_reference", f"one of {YAW_REFERENCES}", yaw_reference)
        #: When calls are answered (:data:`REPLY_MODES`).
        self.replies = replies
        #: What ``ZMQ_YawOffset`` is relative to (:data:`YAW_REFERENCES`).
        self.yaw_reference = yaw_reference
        self.turbine_ids = tuple(int(i) for i in ids)
        self.lost_after_steps = int(lost_after_steps)
        self._waiting: list[_Waiting] = []
        self._deferring = False
        self._wait_for: tuple[int, float, float] | None = None
        self._captured: Any = None
        self._step_fresh = False
        self._n_expired = 0
        self._index = {zmq_id: k for k, zmq_id in enumerate(self.turbine_ids)}
        n = int(n_turbines)
        self._steps: dict[float, _Step] = {}
        self._emitted_time: float | None = None
        self._latest = np.full((n, _N_FIELDS), np.nan)
        self._last_time: list[float | None] = [None] * n
        self._ever = np.zeros(n, dtype=bool)
        self._aside = np.zeros(n, dtype=bool)
        self._finished = np.zeros(n, dtype=bool)
        self._warned_never: tuple[int, ...] = ()
        #: Number of complete steps handed to the controller.
        self.n_steps = 0
        super().__init__(
            controller,
            n,
            bind=bind,
            layout=ROSCO_LAYOUT,
            budget_s=budget_s,
            idle_timeout_s=idle_timeout_s,
            first_request_timeout_s=first_request_timeout_s,
            record=record,
            record_mode=record_mode,
            flush_interval_s=flush_interval_s,
            security=security,
            max_request_bytes=max_request_bytes,
            max_message_bytes=max_message_bytes,
            poll_interval_s=poll_interval_s,
        )

    # ------------------------------------------------------------------ public API
    @property
    def finished(self) -> np.ndarray:
        """Which turbines have sent their last call (``iStatus`` -1), shape ``(n_turbines,)``."""
        return self._finished.copy()

    @property
    def stood_aside(self) -> np.ndarray:
        """Which turbines the steps currently go on without (stopped or behind)."""
        return self._aside.copy()

    def reply_for(self, zmq_id: int, reading_deg: float | None = None) -> bytes:
        """The reply a call from ``zmq_id`` would get now (ROSCO's defaults if unknown).

        Parameters
        ----------
        zmq_id
            A turbine's ``ZMQ_ID``.
        reading_deg
            The call's wind direction reading [deg, meteorological] (``yaw_reference``
            ``"heading"``); default the turbine's last accepted one. Without any (or NaN) the
            offset is the yaw setpoint, as if the reading were the controller's reference.
        """
        index = self._index.get(zmq_id)
        if index is None:
            return _DEFAULT_REPLY
        if reading_deg is None:
            reading_deg = float(self._latest[index, -1])
        return self._reply_to(index, reading_deg)

    def handle_request(self, frames: list[bytes], session: int | None = None) -> bytes:
        """Process one request as the serving loop does (see :meth:`LinkServer.handle_request`).

        Called directly, every call is answered at once (``replies="step"`` holds replies only
        in the serving loop).

        Parameters
        ----------
        frames
            The message frames (ROSCO sends one).
        session
            Unused: ROSCO's time is checked per turbine.

        Returns
        -------
        bytes
            The reply to send.
        """
        self._wait_for = None
        self._captured = None
        recorder = self._recorder
        if recorder is None or not self._deferring:
            return super().handle_request(frames, session)
        capture = _Capture()
        self._recorder = capture  # type: ignore[assignment]
        try:
            reply = super().handle_request(frames, session)
        finally:
            self._recorder = recorder
        if self._wait_for is not None:
            self._captured = capture.record  # recorded when the reply goes out
        elif capture.record is not None:
            self._append_record(capture.record)
        return reply

    # ------------------------------------------------------------------ protocol hooks
    def _check_farm(self) -> None:
        """Every reply is one turbine's 8 setpoints: any farm size fits."""

    def _record_attrs(self) -> dict[str, Any]:
        return {"protocol": "ROSCO", "zmq_ids": " ".join(map(str, self.turbine_ids))}

    def _make_held(self, setpoints: Any) -> _Held:
        if not isinstance(setpoints, Setpoints):
            raise InputError("setpoints", "a Setpoints instance", setpoints)
        if setpoints.n_turbines != self.n_turbines:
            raise InputError("setpoints", f"{self.n_turbines} turbines", setpoints.n_turbines)
        rows = np.tile(np.asarray(ROSCO_DEFAULT_SETPOINTS), (self.n_turbines, 1))
        rows[:, 1] = _offset_from_yaw(setpoints.yaw_deg)
        rows[:, 2:5] = np.deg2rad(setpoints.pitch_deg)[:, None]
        return _Held(setpoints, tuple(encode_rosco_reply(row) for row in rows))

    def _decode(self, frame: bytes) -> RoscoRequest:
        return decode_rosco_request(frame, max_bytes=self.max_request_bytes)

    def _reply(self, request: RoscoRequest) -> bytes:
        index = self._index[request.zmq_id]
        reading = float(self._latest[index, -1])  # this call's, stored by _accept
        emitted = self._emitted_time
        if (
            self._deferring
            and self._end_of_run is None
            and (emitted is None or request.time_s > emitted)
        ):
            self._wait_for = (index, reading, request.time_s)
        return self._reply_to(index, reading)

    def _rejected_reply(self, request: Any, err: RequestError) -> bytes:
        # an undecodable request still names its turbine if its first number is an ID
        if request is None:
            return self.reply_for(getattr(err, "zmq_id", None))
        return self.reply_for(request.zmq_id, float(self._row(request)[-1]))

    def _reply_to(self, index: int, reading: float) -> bytes:
        """Turbine ``index``'s reply from the held set-points, for a call reading ``reading``."""
        if self.yaw_reference == "relative" or not math.isfinite(reading):
            return self._held.reply[index]
        setpoints = self._held.setpoints
        heading = heading_from_yaw(setpoints.yaw_deg[index], setpoints.wind_direction_deg)
        row = list(ROSCO_DEFAULT_SETPOINTS)
        row[1] = float(rosco_yaw_offset_from_heading(heading, reading))
        row[2] = row[3] = row[4] = math.radians(float(setpoints.pitch_deg[index]))
        return encode_rosco_reply(row)

    # ------------------------------------------------------------------ the socket
    def _serve_one(self) -> None:
        try:
            parts = self._socket.recv_multipart(zmq.NOBLOCK)
        except zmq.Again:
            return
        except zmq.ZMQError:
            self._stats.n_internal_errors += 1
            logger.exception("receive failed")
            return
        envelope, body = _split_envelope(parts)
        arrived = time.perf_counter()
        self._deferring = self.replies == "step"
        try:
            reply = self.handle_request(body)
        finally:
            self._deferring = False
        wait = self._wait_for
        self._wait_for = None
        if wait is None:
            self._send_to(envelope, reply)
        else:
            index, reading, time_s = wait
            self._waiting.append(
                _Waiting(envelope, index, reading, time_s, arrived, arrived + self.budget_s,
                         self._captured)
            )
        if self._waiting:
            self._release(time.perf_counter())

    def _send_to(self, envelope: list[bytes], reply: bytes) -> None:
        # counted before the send, as LinkServer._send does; a peer that left drops it silently
        self._stats.n_replies += 1
        try:
            self._socket.send_multipart([*envelope, reply], zmq.NOBLOCK)
        except zmq.ZMQError:
            self._stats.n_replies -= 1
            self._stats.n_send_errors += 1
            logger.exception("sending the reply failed")

    def _append_record(self, record: Any) -> None:
        if self._recorder is None:
            return
        try:
            self._recorder.append(record)
        except Exception:
            self._stats.n_internal_errors += 1
            logger.exception("recording the exchange failed")

    def _release(self, now: float) -> None:
        """Answer the held calls whose step is complete, whose budget ran out, or all at the end."""
        emitted = self._emitted_time
        keep = []
        for waiting in self._waiting:
            if emitted is not None and waiting.time_s <= emitted:
                self._answer(waiting, now, fresh=self._step_fresh)
            elif self._end_of_run is not None or self._closed or now >= waiting.deadline:
                if self._end_of_run is None and not self._closed:
                    self._expired(waiting)
                self._answer(waiting, now, fresh=False)
            else:
                keep.append(waiting)
        self._waiting = keep

    def _expired(self, waiting: _Waiting) -> None:
        self._n_expired += 1
        step = self._steps.get(waiting.time_s)
        missing = [] if step is None else np.flatnonzero(~step.reported).tolist()
        named = [self._name(i) for i in missing[:3]]
        if len(missing) > 3:
            named.append(f"{len(missing) - 3} more")
        count = self._n_expired
        if count <= _LOG_FIRST or count % _LOG_EVERY == 0:
            logger.warning(
                "step t = %g s incomplete after the budget (%.3g s): %s answered with the held "
                "set-points (not reported yet: %s; %d such replies so far)",
                waiting.time_s,
                self.budget_s,
                self._name(waiting.index),
                ", ".join(named) or "none",
                count,
            )

    def _answer(self, waiting: _Waiting, now: float, *, fresh: bool) -> None:
        if fresh:
            self._stats.n_held -= 1  # counted held on arrival; it carries its step's update
        self._send_to(waiting.envelope, self._reply_to(waiting.index, waiting.reading))
        if waiting.record is not None:
            self._append_record(
                replace(
                    waiting.record,
                    setpoints=self._held.setpoints,
                    held=not fresh,
                    controller_late=self._pending is not None,
                    latency_s=now - waiting.arrived,
                )
            )

    def _poll_ms(self, poll_ms: int) -> int:
        if not self._waiting:
            return poll_ms
        first = min(w.deadline for w in self._waiting)
        return max(0, min(poll_ms, math.ceil((first - time.perf_counter()) * 1000)))

    def _after_poll(self) -> None:
        if self._waiting:
            self._release(time.perf_counter())

    def _run_controller(
        self, time_s: float, measurements: Measurements, deadline: float
    ) -> tuple[bool, bool]:
        # a held call must be answered within its own budget too
        if self._waiting:
            deadline = min(deadline, min(w.deadline for w in self._waiting))
        fresh, ok = super()._run_controller(time_s, measurements, deadline)
        self._step_fresh = fresh
        return fresh, ok

    def _close_sockets(self) -> None:
        if self._waiting:
            # the run is over: nobody waits for a step that will not complete
            self._release(time.perf_counter())
        super()._close_sockets()

    def _fallback_reply(self) -> bytes:
        return _DEFAULT_REPLY

    def _record_values(self, request: Any) -> tuple[float, np.ndarray | None]:
        if request is None:
            return float("nan"), None
        if self._recorder is None:
            return request.time_s, None
        values = np.full((self.n_turbines, _N_FIELDS), np.nan)
        index = self._index.get(request.zmq_id)
        if index is not None:
            values[index] = self._row(request)
        return request.time_s, values

    def _record_extra(self, request: Any, err: RequestError | None) -> tuple[int, ...]:
        if request is None:
            return (-1, 0)
        return (self._index.get(request.zmq_id, -1), request.status)

    # ------------------------------------------------------------------ steps
    @staticmethod
    def _row(request: RoscoRequest) -> np.ndarray:
        row = np.empty(_N_FIELDS)
        row[:-1] = request.values
        row[-1] = wind_direction_from_rosco(request.values[_HEADING], request.values[_VANE])
        return row

    def _name(self, index: int) -> str:
        return f"turbine {index} (ZMQ_ID {self.turbine_ids[index]})"

    def _accept(self, request: RoscoRequest) -> tuple[float, Measurements] | None:
        index = self._index.get(request.zmq_id)
        if index is None:
            raise RequestError(
                RejectReason.UNKNOWN_ID,
                "zmq_id",
                f"one of the farm's ZMQ_IDs {list(self.turbine_ids)}",
                request.zmq_id,
            )
        t = request.time_s
        self._check_time(t, None)
        last = self._last_time[index]
        if request.status == 0:
            if last is not None:
                logger.warning("%s restarted at t = %g s", self._name(index), t)
            self._finished[index] = False
        elif last is not None and (t < last or (t == last and request.status != -1)):
            raise RequestError(
                RejectReason.DUPLICATE_ID,
                "zmq_id",
                f"one report per time from ZMQ_ID {request.zmq_id} (its last: {last:g} s); a "
                "second turbine with this ID, or its clock went back without iStatus 0",
                f"t = {t:g} s",
            )
        self._last_time[index] = t
        if request.status == -1:
            self._finished[index] = True
            logger.info("%s sent its last call at t = %g s", self._name(index), t)
            if self._finished.all():
                self._end_of_run = "all_finished"
        row = self._row(request)
        self._latest[index] = row
        self._ever[index] = True
        return self._add_to_step(index, t, row, last_call=request.status == -1)

    def _add_to_step(
        self, index: int, t: float, row: np.ndarray, *, last_call: bool
    ) -> tuple[float, Measurements] | None:
        emitted = self._emitted_time
        if emitted is not None and t <= emitted:
            if last_call:
                return self._complete_step()
            if t == emitted:
                # the farm completed this step just before this turbine reported it
                if self._aside[index]:
                    self._aside[index] = False
                    logger.info("%s reports again at t = %g s", self._name(index), t)
                return None
            if not self._aside[index]:
                self._aside[index] = True
                logger.warning(
                    "%s reports t = %g s, behind the farm's last step (%g s): steps go on "
                    "without it until it catches up",
                    self._name(index),
                    t,
                    emitted,
                )
            if (self._aside | self._finished).all():
                logger.warning("every turbine is behind: the farm restarted at t = %g s", t)
                self._steps.clear()
                self._emitted_time = None
                self._aside[:] = False
            return None
        if self._aside[index]:
            self._aside[index] = False
            logger.info("%s reports again at t = %g s", self._name(index), t)
        step = self._steps.get(t)
        if step is None:
            step = self._steps[t] = _Step(t, self.n_turbines)
        step.values[index] = row
        step.reported[index] = True
        if len(self._steps) > self.lost_after_steps:
            self._stand_aside_missing()
        return self._complete_step()

    def _stand_aside_missing(self) -> None:
        times = sorted(self._steps)
        oldest = self._steps[times[0]]
        missing = ~oldest.reported & ~self._aside & ~self._finished & self._ever
        for index in np.flatnonzero(missing):
            self._aside[index] = True
            logger.warning(
                "%s stopped reporting: missing from t = %g s while others reached t = %g s",
                self._name(int(index)),
                oldest.time_s,
                times[-1],
            )
        if not self._ever.all():
            never = tuple(int(i) for i in np.flatnonzero(~self._ever))
            if never != self._warned_never:
                self._warned_never = never
                logger.warning(
                    "no step for the controller yet: %s never reported",
                    ", ".join(self._name(i) for i in never),
                )
            del self._steps[times[0]]

    def _complete_step(self) -> tuple[float, Measurements] | None:
        if not self._ever.all():
            return None
        needed = ~self._aside & ~self._finished
        done = [t for t, step in self._steps.items() if step.reported[needed].all()]
        if not done:
            return None
        t = max(done)
        step = self._steps[t]
        for older in [u for u in self._steps if u <= t]:
            del self._steps[older]
        self._emitted_time = t
        self.n_steps += 1
        values = np.where(step.reported[:, None], step.values, self._latest)
        values.setflags(write=False)
        wind = self._held.setpoints.wind_direction_deg
        yaw = yaw_from_heading(heading_from_rosco(values[:, _HEADING]), wind)
        yaw.setflags(write=False)
        measurements = Measurements(
            time_s=t, layout=self.layout, values_tm=values, yaw_deg=yaw, wind_direction_deg=wind
        )
        return t, measurements


class LockstepRoscoServer(RoscoServer):
    """The ROSCO server of ``robustwf run --link rosco``: ``replies="step"``,
    ``yaw_reference="heading"``.

    Against turbines that call at the same time (the plant's
    :class:`~robustwf.plant.wire_clients.RoscoWire`), every turbine gets the set-points computed
    from its own step, turned to the controller's absolute headings: the same set-points, at
    the same steps, as over SOWFA's wire (see :doc:`/theory/8_rosco_protocol`).

    Parameters
    ----------
    controller, n_turbines, turbine_ids, bind, lost_after_steps, replies, yaw_reference, \
budget_s, idle_timeout_s, first_request_timeout_s, record, record_mode, flush_interval_s, \
security, max_request_bytes, max_message_bytes, poll_interval_s
        As for :class:`RoscoServer`; ``replies`` and ``yaw_reference`` default to ``"step"`` and
        ``"heading"``.
    """

    default_replies = "step"
    default_yaw_reference = "heading"
