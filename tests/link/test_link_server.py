"""The REP server over real loopback sockets, against the SOWFA stand-in."""

from __future__ import annotations

import itertools
import threading
import time

import numpy as np
import pytest
import zmq
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from link_helpers import WAIT_S, values_2019, wait_until

from robustwf.conventions import standard_from_compass
from robustwf.errors import InputError, LinkError
from robustwf.link import (
    GreedyController,
    HoldController,
    LinkServer,
    Measurements,
    Setpoints,
    SupervisoryController,
    open_record,
)
from robustwf.link.protocol import MAX_MESSAGE_BYTES, encode_request
from robustwf.link.sowfa_standin import stream_extract_floats

N = 9


class TimeYawController:
    """Yaw = f(time) so every reply shows which request produced it; records its calls."""

    def __init__(self, n_turbines: int = N):
        self.n = n_turbines
        self.calls: list[tuple[float, Measurements]] = []

    def initial_setpoints(self) -> Setpoints:
        return Setpoints.uniform(self.n)

    def update(self, time_s: float, measurements: Measurements) -> Setpoints | None:
        self.calls.append((time_s, measurements))
        return Setpoints(
            yaw_deg=np.full(self.n, (time_s % 20.0) - 10.0),
            pitch_deg=np.arange(self.n, dtype=float),
        )


def held_reply_of(server: LinkServer) -> bytes:
    return server._held.reply


# ---------------------------------------------------------------- the normal run
def test_controller_types_satisfy_the_protocol():
    assert isinstance(GreedyController(3), SupervisoryController)
    assert isinstance(TimeYawController(), SupervisoryController)
    with pytest.raises(InputError):
        LinkServer(object(), 3, bind="tcp://127.0.0.1:0")


def test_full_exchange_of_many_steps(serve, standin, rng, tmp_path):
    controller = TimeYawController()
    record = tmp_path / "run.nc"
    # a budget far above the controller's cost, so a loaded machine cannot turn a reply into a
    # held one: this test is about the exchange, the budget has tests of its own
    server = serve(controller, record=record, flush_interval_s=0.05, budget_s=5.0)
    sowfa = standin(server.endpoint)
    n_steps = 300
    sent = []
    replies = []
    for k in range(n_steps):
        time_s = 20000.0 + 0.5 * k
        values = values_2019(N, rng)
        sent.append(values)
        replies.append(sowfa.exchange(time_s, values))
        if k:
            np.testing.assert_array_equal(sowfa.applied_to, replies[-2])
    server.close()
    assert server.join(WAIT_S)

    stats = server.statistics()
    assert stats.n_requests == stats.n_replies == stats.n_accepted == n_steps
    assert stats.n_held == 0 and stats.n_rejected_total == 0
    assert stats.n_controller_errors == stats.n_internal_errors == 0
    assert len(controller.calls) == n_steps
    for k, (time_s, meas) in enumerate(controller.calls):
        sent_time = float(encode_request(20000.0 + 0.5 * k, []))
        assert time_s == sent_time == meas.time_s
        np.testing.assert_allclose(meas.generator_power_W, sent[k][:, 0], rtol=1e-5)
        np.testing.assert_allclose(meas.rotor_thrust_per_rho, sent[k][:, 2], rtol=1e-5)
        expected_compass = 270.0 - ((time_s % 20.0) - 10.0)
        np.testing.assert_allclose(replies[k][:, 0], expected_compass, atol=1e-4)
        np.testing.assert_allclose(replies[k][:, 1], np.arange(N), atol=1e-6)

    ds = open_record(record)
    assert ds.attrs["complete"] == 1 and ds.attrs["end_reason"] == "stopped"
    assert ds.sizes == {"step": n_steps, "turbine": N}
    assert (ds.held == 0).all() and (ds.rejected == 0).all()
    np.testing.assert_allclose(
        ds.setpoint_yaw_compass_deg.values[:, 0], [r[0, 0] for r in replies], atol=1e-4
    )
    np.testing.assert_allclose(
        ds.measured_generator_power_W.values, np.stack(sent)[:, :, 0], rtol=1e-5
    )
    assert not (tmp_path / "run.nc.part").exists()


def test_measurements_expose_named_read_only_fields(serve, standin, rng):
    controller = TimeYawController(2)
    server = serve(controller, n_turbines=2)
    standin(server.endpoint, 2).exchange(1.0, values_2019(2, rng))
    meas = controller.calls[0][1]
    assert meas.n_turbines == 2
    assert set(meas.fields) == {"generator_power_W", "rotor_torque_per_rho", "rotor_thrust_per_rho"}
    assert meas.yaw_deg is None
    with pytest.raises(ValueError):
        meas.generator_power_W[0] = 1.0
    with pytest.raises(AttributeError, match="no field"):
        _ = meas.wind_speed


def test_2020_layout_converts_yaw_both_ways(serve, standin):
    n = 3

    class YawBack:
        def __init__(self):
            self.seen: list[Measurements] = []

        def initial_setpoints(self):
            return Setpoints.uniform(n, generator_torque_Nm=4.0e4, wind_direction_deg=260.0)

        def update(self, time_s, m):
            self.seen.append(m)
            return Setpoints(
                yaw_deg=[20.0, -10.0, 0.0],
                pitch_deg=[1.0, 2.0, 3.0],
                generator_torque_Nm=[1e4, 2e4, 3e4],
                wind_direction_deg=260.0,
            )

    controller = YawBack()
    server = serve(controller, n_turbines=n, layout="2020")
    sowfa = standin(server.endpoint, n, layout="2020")
    compass = np.array([240.0, 270.0, 265.0])
    values = np.zeros((n, 8))
    values[:, 6] = standard_from_compass(compass)
    reply = sowfa.exchange(5.0, values)
    np.testing.assert_allclose(controller.seen[0].yaw_deg, [20.0, -10.0, -5.0], atol=1e-4)
    np.testing.assert_allclose(reply[:, 0], [1e4, 2e4, 3e4])
    np.testing.assert_allclose(reply[:, 1], [240.0, 270.0, 260.0], atol=1e-4)
    np.testing.assert_allclose(reply[:, 2], [1.0, 2.0, 3.0])


def test_farm_too_large_for_sowfa_buffer_is_refused():
    with pytest.raises(InputError, match="n_turbines"):
        LinkServer(GreedyController(400), 400, bind="tcp://127.0.0.1:0")


def test_initial_setpoints_must_match_the_farm_and_layout():
    with pytest.raises(InputError, match="initial_setpoints"):
        LinkServer(GreedyController(3), 4, bind="tcp://127.0.0.1:0")
    with pytest.raises(InputError, match="generator_torque"):
        LinkServer(GreedyController(3), 3, bind="tcp://127.0.0.1:0", layout="2020")


# ---------------------------------------------------------------- slow and failing controllers
class GatedController:
    """update(t=1) blocks until ``gate`` is set; update(t=2) holds; otherwise yaw = t."""

    def __init__(self, n: int = N):
        self.n = n
        self.gate = threading.Event()
        self.started = threading.Event()
        self.finished = threading.Event()
        self.times: list[float] = []

    def initial_setpoints(self):
        return Setpoints.uniform(self.n)

    def update(self, time_s, measurements):
        self.times.append(time_s)
        if time_s == 1.0:
            self.started.set()
            self.gate.wait(WAIT_S)
            self.finished.set()
        if time_s == 2.0:
            return None
        return Setpoints.uniform(self.n, yaw_deg=time_s)


def test_slow_controller_never_delays_the_reply_and_its_result_is_used_later(serve, standin, rng):
    controller = GatedController()
    server = serve(controller, budget_s=0.05)
    sowfa = standin(server.endpoint)
    try:
        first = sowfa.exchange(1.0, values_2019(N, rng))
        second = sowfa.exchange(1.5, values_2019(N, rng))
    finally:
        controller.gate.set()
    np.testing.assert_allclose(first[:, 0], 270.0)
    np.testing.assert_allclose(second[:, 0], 270.0)
    assert controller.finished.wait(WAIT_S)
    third = sowfa.exchange(2.0, values_2019(N, rng))
    fourth = sowfa.exchange(3.0, values_2019(N, rng))
    np.testing.assert_allclose(third[:, 0], 269.0, atol=1e-4)
    np.testing.assert_allclose(fourth[:, 0], 267.0, atol=1e-4)
    assert controller.times == [1.0, 2.0, 3.0]
    stats = server.statistics()
    assert stats.n_requests == stats.n_replies == 4
    assert stats.n_controller_late == 2
    assert stats.n_controller_busy == 1
    assert stats.n_held == 2
    assert stats.n_controller_errors == 0


def test_a_controller_still_running_does_not_block_shutdown(serve, standin, rng):
    controller = GatedController()
    server = serve(controller, budget_s=0.01)
    try:
        standin(server.endpoint).exchange(1.0, values_2019(N, rng))
        assert controller.started.wait(WAIT_S)
        server.close()
        assert server.join(WAIT_S)
    finally:
        controller.gate.set()


def test_zero_budget_sends_held_setpoints_and_uses_results_next_time(serve, standin, rng):
    class Fast:
        returned = threading.Event()

        def initial_setpoints(self):
            return Setpoints.uniform(N)

        def update(self, time_s, m):
            self.returned.set()
            return Setpoints.uniform(N, yaw_deg=time_s)

    controller = Fast()
    server = serve(controller, budget_s=0.0)
    sowfa = standin(server.endpoint)
    first = sowfa.exchange(4.0, values_2019(N, rng))
    assert controller.returned.wait(WAIT_S)
    time.sleep(0.05)
    second = sowfa.exchange(5.0, values_2019(N, rng))
    np.testing.assert_allclose(first[:, 0], 270.0)
    np.testing.assert_allclose(second[:, 0], 266.0, atol=1e-4)


def test_controller_that_raises_or_returns_garbage_is_counted_and_held(serve, standin, rng):
    class Faulty:
        def initial_setpoints(self):
            return Setpoints.uniform(N, yaw_deg=5.0)

        def update(self, time_s, m):
            if time_s == 1.0:
                raise RuntimeError("optimiser diverged")
            if time_s == 2.0:
                return Setpoints.uniform(N + 1)
            if time_s == 3.0:
                return "not setpoints"
            if time_s == 4.0:
                return Setpoints.uniform(N, pitch_deg=1.0e9)
            return Setpoints.uniform(N, yaw_deg=-5.0)

    server = serve(Faulty())
    sowfa = standin(server.endpoint)
    replies = [sowfa.exchange(float(t), values_2019(N, rng))[0, 0] for t in (1, 2, 3, 4, 5)]
    np.testing.assert_allclose(replies, [265.0, 265.0, 265.0, 265.0, 275.0], atol=1e-4)
    stats = server.statistics()
    assert stats.n_controller_errors == 4
    assert stats.n_held == 4
    assert stats.n_requests == stats.n_replies == 5
    assert stats.n_internal_errors == 0


# ---------------------------------------------------------------- malformed requests
def test_malformed_and_oversize_requests_get_the_held_reply(serve, standin, rng):
    server = serve(HoldController(Setpoints.uniform(N, yaw_deg=-3.0, pitch_deg=1.5)))
    sowfa = standin(server.endpoint)
    held = held_reply_of(server)
    good = encode_request(10.0, values_2019(N, rng)).encode()
    assert sowfa.exchange_raw(good + b"\x00") == held
    bad = {
        "wrong_count": good.rsplit(b" ", 1)[0],
        "not_a_number": good.replace(b" ", b" x", 1),
        "not_finite": good.replace(b" ", b" nan ", 1).rsplit(b" ", 1)[0],
        "time_backwards": encode_request(5.0, values_2019(N, rng)).encode(),
        "oversize": (good + b"\x00" + b"\xff" * 10000)[:10000],
        "not_text": b"",
    }
    for payload in bad.values():
        assert sowfa.exchange_raw(payload) == held
    raw = server._context.socket(zmq.REQ)
    try:
        raw.linger = 0
        raw.rcvtimeo = int(WAIT_S * 1000)
        raw.connect(server.endpoint)
        raw.send_multipart([good, b"second frame"])
        assert raw.recv() == held
    finally:
        raw.close(linger=0)
    after = sowfa.exchange(11.0, values_2019(N, rng))
    np.testing.assert_allclose(after, np.tile([273.0, 1.5], (N, 1)), atol=1e-4)

    stats = server.statistics()
    assert stats.n_rejected == {**{k: 1 for k in bad}, "multipart": 1}
    assert stats.n_requests == stats.n_replies == len(bad) + 3
    assert stats.n_held == len(bad) + 1
    assert stats.n_internal_errors == 0


def test_message_above_max_message_size_is_dropped_by_zmq_and_server_stays_usable(
    serve, standin, rng
):
    server = serve()
    sowfa = standin(server.endpoint, timeout_s=0.5)
    with pytest.raises(LinkError, match="no reply"):
        sowfa.exchange_raw(b"1 " * 20000)
    assert wait_until(lambda: server.statistics().n_disconnections >= 1)
    assert server.statistics().n_requests == 0
    reply = sowfa.exchange(1.0, values_2019(N, rng))
    np.testing.assert_allclose(reply[:, 0], 270.0)


def test_time_restarts_only_for_a_new_client_and_a_dead_client_is_harmless(serve, standin, rng):
    class Blocking(GatedController):
        def update(self, time_s, measurements):
            if time_s == 100.0:
                self.started.set()
                self.gate.wait(WAIT_S)

    controller = Blocking()
    server = serve(controller, budget_s=2.0)
    context = zmq.Context()
    ghost = context.socket(zmq.REQ)
    try:
        ghost.connect(server.endpoint)
        ghost.send(encode_request(100.0, values_2019(N, rng)).encode() + b"\x00")
        assert controller.started.wait(WAIT_S)
        ghost.close(linger=0)
    finally:
        controller.gate.set()
        context.term()
    assert wait_until(lambda: server.statistics().n_replies == 1)

    sowfa = standin(server.endpoint)
    np.testing.assert_allclose(sowfa.exchange(0.5, values_2019(N, rng))[:, 0], 270.0)
    sowfa.exchange(1.0, values_2019(N, rng))
    sowfa.exchange(0.5, values_2019(N, rng))
    stats = server.statistics()
    assert stats.n_requests == stats.n_replies == 4
    assert stats.n_rejected == {"time_backwards": 1}
    assert stats.n_connections == 2


def test_fuzzed_payloads_over_the_socket_each_get_one_reply(serve, standin, rng):
    server = serve(n_turbines=2)
    sowfa = standin(server.endpoint, 2)
    held = held_reply_of(server)
    for _ in range(40):
        size = int(rng.integers(0, 9900))
        alphabet = np.frombuffer(b"0123456789 .e+-\x00nax\xff", dtype=np.uint8)
        payload = rng.choice(alphabet, size).tobytes()
        assert sowfa.exchange_raw(payload) == held
    stats = server.statistics()
    assert stats.n_requests == stats.n_replies == 40
    assert stats.n_internal_errors == 0


# ---------------------------------------------------------------- lifetime
def test_idle_timeout_ends_the_run_cleanly(tmp_path, standin, rng):
    record = tmp_path / "idle.nc"
    server = LinkServer(
        GreedyController(2),
        2,
        bind="tcp://127.0.0.1:0",
        idle_timeout_s=0.3,
        poll_interval_s=0.01,
        record=record,
    )
    server.start()
    standin(server.endpoint, 2).exchange(1.0, values_2019(2, rng))
    assert server.join(WAIT_S)
    assert server.end_reason == "idle_timeout"
    ds = open_record(record)
    assert ds.attrs["complete"] == 1
    assert ds.attrs["end_reason"] == "idle_timeout"
    assert ds.sizes["step"] == 1


def test_first_request_timeout_and_blocking_serve_forever():
    server = LinkServer(
        GreedyController(2),
        2,
        bind="tcp://127.0.0.1:0",
        idle_timeout_s=60.0,
        first_request_timeout_s=0.1,
        poll_interval_s=0.01,
    )
    assert server.serve_forever() == "idle_timeout"
    with pytest.raises(LinkError):
        server.serve_forever()


def test_stop_from_another_thread_and_close_without_serving():
    server = LinkServer(GreedyController(2), 2, bind="tcp://127.0.0.1:0", poll_interval_s=0.01)
    with server:
        pass
    assert server.join(WAIT_S)
    assert server.end_reason == "stopped"
    unused = LinkServer(GreedyController(2), 2, bind="tcp://127.0.0.1:0")
    unused.close()
    unused.close()


def test_address_in_use_is_a_link_error():
    first = LinkServer(GreedyController(2), 2, bind="tcp://127.0.0.1:0")
    try:
        with pytest.raises(LinkError, match="cannot serve"):
            LinkServer(GreedyController(2), 2, bind=first.endpoint)
    finally:
        first.close()


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"budget_s": -1.0}, "budget_s"),
        ({"idle_timeout_s": 0.0}, "idle_timeout_s"),
        ({"max_message_bytes": 100}, "max_message_bytes"),
        ({"layout": "1999"}, "layout"),
        ({"security": "open"}, "security"),
    ],
)
def test_invalid_settings_are_input_errors(kwargs, field):
    with pytest.raises(InputError) as info:
        LinkServer(GreedyController(2), 2, bind="tcp://127.0.0.1:0", **kwargs)
    assert info.value.field == field


class Capricious:
    """Raises, holds, returns garbage or new setpoints depending on the time it is given."""

    def initial_setpoints(self):
        return Setpoints.uniform(2)

    def update(self, time_s, measurements):
        choice = int(abs(time_s)) % 4
        if choice == 0:
            raise ZeroDivisionError("bad luck")
        if choice == 1:
            return None
        if choice == 2:
            return {"yaw": 1}
        return Setpoints.uniform(2, yaw_deg=float(time_s % 30.0))


_clock = itertools.count()
_valid_texts = st.tuples(
    st.lists(st.floats(-1e7, 1e7, width=32), min_size=6, max_size=6),
    st.binary(max_size=64),
).map(lambda t: encode_request(next(_clock), t[0]).encode() + b"\x00" + t[1])
_backwards_texts = st.tuples(
    st.floats(-1e6, -1.0, width=32),
    st.lists(st.floats(-1e7, 1e7, width=32), min_size=6, max_size=6),
).map(lambda t: encode_request(t[0], t[1]).encode())
_payloads = st.one_of(
    _valid_texts,
    _valid_texts,
    _backwards_texts,
    st.binary(max_size=10300),
    st.just(b"1 2 3 4 5 6 7 " * 800),
)
_frames = st.one_of(
    _payloads.map(lambda p: [p]),
    _payloads.map(lambda p: [p]),
    st.lists(_payloads, min_size=2, max_size=3),
)


def test_fuzz_decode_or_hold_path_always_returns_a_sowfa_readable_reply():
    server = LinkServer(Capricious(), 2, bind="tcp://127.0.0.1:0", budget_s=0.5)

    @settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(frames=_frames)
    def check(frames):
        reply = server.handle_request(frames)
        assert reply.endswith(b" \x00") and len(reply) <= MAX_MESSAGE_BYTES
        values = stream_extract_floats(reply[:-1], 4)
        assert np.isfinite(values).all()

    try:
        check()
    finally:
        server.close()
    stats = server.statistics()
    assert stats.n_internal_errors == 0
    assert stats.n_requests == stats.n_accepted + stats.n_rejected_total


def test_start_then_close_at_once_is_race_free():
    errors = []
    previous = threading.excepthook
    threading.excepthook = lambda args: errors.append(args.exc_value)
    try:
        for _ in range(20):
            server = LinkServer(
                GreedyController(2), 2, bind="tcp://127.0.0.1:0", poll_interval_s=0.01
            )
            server.start()
            server.close()
            assert server.join(WAIT_S)
            with pytest.raises(LinkError):
                server.start()
    finally:
        threading.excepthook = previous
    assert errors == []


def test_ipv6_loopback(standin, rng):
    try:
        server = LinkServer(GreedyController(2), 2, bind="tcp://[::1]:0", poll_interval_s=0.01)
    except LinkError as err:
        pytest.skip(f"no IPv6 loopback here: {err}")
    with server:
        assert server.endpoint.startswith("tcp://[::1]:")
        reply = standin(server.endpoint, 2).exchange(1.0, values_2019(2, rng))
    np.testing.assert_allclose(reply[:, 0], 270.0)


class SaysWhenQuick(HoldController):
    """Holds, notes the thread of each update, and calls every other request quick (or
    raises when asked, which must send the update to the worker)."""

    def __init__(self, setpoints: Setpoints, raises: bool = False):
        super().__init__(setpoints)
        self.threads: list[tuple[float, str]] = []
        self.raises = raises

    runs_inline = False

    def runs_inline_at(self, time_s: float) -> bool:
        if self.raises:
            raise RuntimeError("cannot say")
        return int(time_s) % 2 == 0

    def update(self, time_s, measurements):
        self.threads.append((time_s, threading.current_thread().name))
        return Setpoints(yaw_deg=np.full(N, time_s), pitch_deg=np.zeros(N))


@pytest.mark.parametrize("raises", [False, True])
def test_updates_declared_quick_run_in_the_serving_thread_the_others_in_the_worker(raises):
    rng = np.random.default_rng(3)
    ctrl = SaysWhenQuick(Setpoints(yaw_deg=np.zeros(N), pitch_deg=np.zeros(N)), raises=raises)
    server = LinkServer(ctrl, N, bind="tcp://127.0.0.1:0", budget_s=5.0)
    # the same controller behind a server that never asks: every update in the worker
    plain = SaysWhenQuick(Setpoints(yaw_deg=np.zeros(N), pitch_deg=np.zeros(N)))
    plain.runs_inline_at = None
    reference = LinkServer(plain, N, bind="tcp://127.0.0.1:0", budget_s=5.0)
    me = threading.current_thread().name
    requests = [[encode_request(float(t), values_2019(N, rng)).encode()] for t in range(1, 7)]
    try:
        replies = [server.handle_request(frames) for frames in requests]
        expected = [reference.handle_request(frames) for frames in requests]
    finally:
        server.close()
        reference.close()
    assert [t for t, _ in ctrl.threads] == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    for t, thread in ctrl.threads:
        quick = not raises and int(t) % 2 == 0
        assert (thread == me) == quick, (t, thread)
    assert all(thread != me for _, thread in plain.threads)
    # either way each update's set-points are the reply to its own request
    assert replies == expected
    assert len(set(replies)) == 6
    assert server.statistics().n_controller_errors == 0
