"""The ROSCO server over real loopback sockets, driven by zmq_client.c stand-ins."""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
import zmq
from link_helpers import WAIT_S, wait_until

from robustwf.errors import InputError, LinkError
from robustwf.link import HoldController, SecurityConfig, Setpoints, open_record
from robustwf.link.rosco_protocol import (
    ROSCO_DEFAULT_SETPOINTS,
    ROSCO_LAYOUT,
    ROSCO_MESSAGE_BYTES,
    parse_rosco_reply,
)
from robustwf.link.rosco_server import RoscoServer
from robustwf.link.rosco_standin import RoscoStandIn, RoscoTurbineClient

N = 3
HEADING = ROSCO_LAYOUT.inputs.index("nacelle_heading_deg")
VANE = ROSCO_LAYOUT.inputs.index("nacelle_vane_deg")
POWER = ROSCO_LAYOUT.inputs.index("generator_power_W")


class Recording(HoldController):
    """Holds fixed setpoints and keeps every step it is given."""

    def __init__(self, setpoints: Setpoints, delay_s: float = 0.0, new: Setpoints | None = None):
        super().__init__(setpoints)
        self.steps: list[tuple[float, Any]] = []
        self.delay_s = delay_s
        self.new = new
        self.runs_inline = delay_s == 0.0

    def update(self, time_s, measurements):
        self.steps.append((time_s, measurements))
        if self.delay_s:
            time.sleep(self.delay_s)
        return self.new


def setpoints(n: int, yaw=None, pitch=0.0) -> Setpoints:
    yaw = np.arange(n, dtype=float) * 5.0 - 5.0 if yaw is None else yaw
    return Setpoints(yaw_deg=np.asarray(yaw, float), pitch_deg=np.full(n, pitch))


def readings(n: int, rng: np.random.Generator, heading=0.0) -> np.ndarray:
    values = np.zeros((n, 14))
    values[:, 1] = rng.uniform(1e6, 5e6, n)  # generator power
    values[:, HEADING] = heading
    values[:, VANE] = rng.uniform(-5, 5, n)
    values[:, 7] = rng.uniform(6, 10, n)  # wind speed
    return values


@pytest.fixture
def rosco() -> Iterator[Callable[..., RoscoServer]]:
    servers: list[RoscoServer] = []

    def factory(controller: Any = None, n_turbines: int = N, **kwargs: Any) -> RoscoServer:
        kwargs.setdefault("bind", "tcp://127.0.0.1:0")
        kwargs.setdefault("idle_timeout_s", 30.0)
        kwargs.setdefault("poll_interval_s", 0.01)
        # far above a test controller's cost, so load cannot hold a reply; the tests of the
        # budget pass their own
        kwargs.setdefault("budget_s", 5.0)
        if controller is None:
            controller = Recording(setpoints(n_turbines))
        server = RoscoServer(controller, n_turbines, **kwargs)
        servers.append(server)
        return server.start()

    yield factory
    for server in servers:
        server.close(timeout_s=WAIT_S)
        assert server.join(WAIT_S)


def test_each_turbine_gets_its_own_setpoints_and_steps_reach_the_controller(rosco, rng, tmp_path):
    ctrl = Recording(setpoints(N, pitch=2.0))
    ids = (11, 12, 13)
    server = rosco(ctrl, turbine_ids=ids, record=tmp_path / "rosco.nc")
    farm = RoscoStandIn(server.endpoint, N, turbine_ids=ids, timeout_s=WAIT_S)
    sent = []
    for k in range(4):
        sent.append(readings(N, rng, heading=3.0))
        out = farm.exchange(float(k), sent[-1])
    # ZMQ_YawOffset = +FLORIS yaw; pitch offsets [rad] on every blade; ratios 1
    np.testing.assert_allclose(out[:, 1], [-5.0, 0.0, 5.0], atol=1e-6)
    np.testing.assert_allclose(out[:, 2:5], np.radians(2.0), atol=1e-6)
    np.testing.assert_array_equal(out[:, [0, 5, 6, 7]], [[0, 1, 1, 1]] * N)
    reply = farm.turbines[0].last_reply
    assert reply.endswith(b"\x00") and len(reply) <= ROSCO_MESSAGE_BYTES
    assert [t for t, _ in ctrl.steps] == [0.0, 1.0, 2.0, 3.0]
    m = ctrl.steps[-1][1]
    assert m.layout is ROSCO_LAYOUT and m.n_turbines == N
    printed = np.array([[float("%.6e" % v) for v in row] for row in sent[-1]])
    np.testing.assert_array_equal(m.generator_power_W, printed[:, POWER])
    np.testing.assert_allclose(
        m.wind_direction_reading_deg, 270.0 - (printed[:, HEADING] + printed[:, VANE])
    )
    # measured yaw: nacelle heading 3 deg counter-clockwise of X faces compass 267
    np.testing.assert_allclose(m.yaw_deg, 3.0)
    farm.finish(4.0, sent[-1])
    assert server.join(WAIT_S) and server.end_reason == "all_finished"
    ds = open_record(tmp_path / "rosco.nc")
    assert ds.attrs["complete"] == 1 and ds.attrs["end_reason"] == "all_finished"
    assert ds.attrs["protocol"] == "ROSCO" and ds.sizes["step"] == 5 * N
    assert ds["caller_turbine"].values.tolist() == [0, 1, 2] * 5
    assert ds["i_status"].values.tolist() == [0] * N + [1] * 3 * N + [-1] * N
    assert np.isnan(ds["measured_generator_power_W"].values[0, 1:]).all()


def test_turbines_of_a_step_in_any_order_make_one_update(rosco, rng):
    ctrl = Recording(setpoints(N))
    server = rosco(ctrl)
    turbines = [RoscoTurbineClient(server.endpoint, i + 1, timeout_s=WAIT_S) for i in range(N)]
    for k in range(6):
        values = readings(N, rng)
        for i in rng.permutation(N):
            turbines[i].call(0 if k == 0 else 1, 0.5 * k, values[i])
        assert len(ctrl.steps) == k + 1
        np.testing.assert_allclose(
            ctrl.steps[-1][1].generator_power_W,
            [float("%.6e" % v) for v in values[:, 1]],
        )
    stats = server.statistics()
    assert stats.n_rejected_total == 0 and stats.n_controller_updates == 6


def test_unknown_and_duplicate_ids_are_logged_answered_errors(rosco, rng, caplog):
    server = rosco(Recording(setpoints(N)))
    good = [RoscoTurbineClient(server.endpoint, i + 1, timeout_s=WAIT_S) for i in range(N)]
    values = readings(N, rng)
    with caplog.at_level(logging.WARNING, logger="robustwf.link"):
        stranger = RoscoTurbineClient(server.endpoint, 99, timeout_s=WAIT_S)
        np.testing.assert_array_equal(stranger.call(0, 0.0, values[0]), ROSCO_DEFAULT_SETPOINTS)
        for i in range(N):
            good[i].call(0, 0.0, values[i])
        twin = RoscoTurbineClient(server.endpoint, 2, timeout_s=WAIT_S, seed=9)
        out = twin.call(1, 0.0, values[1])
    np.testing.assert_allclose(out[1], 0.0)  # turbine 2's held yaw offset
    stats = server.statistics()
    assert stats.n_rejected == {"unknown_id": 1, "duplicate_id": 1}
    assert stats.n_replies == stats.n_requests == N + 2
    assert "unknown_id" in caplog.text and "duplicate_id" in caplog.text


def test_hostile_messages_each_get_one_reply_and_break_nothing(rosco, rng):
    ctrl = Recording(setpoints(N))
    server = rosco(ctrl)
    hostile = RoscoTurbineClient(server.endpoint, 1, timeout_s=WAIT_S)
    payloads = [
        b"",
        b"\x00" * ROSCO_MESSAGE_BYTES,
        b"1,1,0," + b",".join([b"nan"] * 14),
        b"3.000000e+00,1,0," + b",".join([b"1e5e5"] * 14),
        bytes(rng.integers(0, 256, ROSCO_MESSAGE_BYTES, dtype=np.uint8)),
        b"1," * 200,
        b"1,7,0," + b",".join([b"1"] * 14),
    ]
    sizes = rng.integers(1, ROSCO_MESSAGE_BYTES, 20)
    payloads += [bytes(rng.integers(0, 256, int(n), dtype=np.uint8)) for n in sizes]
    for payload in payloads:
        text = hostile.call_raw(payload)
        assert text.endswith(b"\x00")
        parse_rosco_reply(text[:-1])
    # a known ID survives in an undecodable request: turbine 3 gets its own held offset
    reply = hostile.call_raw(b"3.000000e+00,1,0," + b",".join([b"nan"] * 14))
    assert parse_rosco_reply(reply[:-1])[1] == pytest.approx(5.0)
    with zmq.Context() as ctx, ctx.socket(zmq.REQ) as sock:
        sock.linger = 0
        sock.rcvtimeo = int(WAIT_S * 1000)
        sock.connect(server.endpoint)
        sock.send_multipart([b"1", b"2"])
        assert sock.recv().endswith(b"\x00")
    farm = RoscoStandIn(server.endpoint, N, timeout_s=WAIT_S)
    farm.exchange(0.0, readings(N, rng))
    assert len(ctrl.steps) == 1
    stats = server.statistics()
    assert stats.n_replies == stats.n_requests == len(payloads) + 2 + N
    assert stats.n_internal_errors == 0 and "multipart" in stats.n_rejected


def test_message_above_max_size_drops_only_that_connection(rosco, rng):
    server = rosco(max_message_bytes=600)
    client = RoscoTurbineClient(server.endpoint, 1, timeout_s=0.3)
    with pytest.raises(LinkError):
        client.call_raw(b"1" * 4000)
    farm = RoscoStandIn(server.endpoint, N, timeout_s=WAIT_S)
    farm.exchange(0.0, readings(N, rng))
    assert server.statistics().n_requests == N


def test_a_turbine_that_stops_is_detected_and_comes_back(rosco, rng, caplog):
    ctrl = Recording(setpoints(N))
    server = rosco(ctrl, lost_after_steps=2)
    turbines = [RoscoTurbineClient(server.endpoint, i + 1, timeout_s=WAIT_S) for i in range(N)]
    values = readings(N, rng)
    for k in range(3):
        for t in turbines:
            t.call(1, float(k), values[0])
    assert len(ctrl.steps) == 3
    with caplog.at_level(logging.WARNING, logger="robustwf.link"):
        for k in range(3, 8):  # turbine 3 dies
            for t in turbines[:2]:
                t.call(1, float(k), values[0])
    assert "ZMQ_ID 3" in caplog.text and "stopped reporting" in caplog.text
    assert server.stood_aside.tolist() == [False, False, True]
    # the steps it held up go to the controller as one, the newest (4), then every step
    assert [t for t, _ in ctrl.steps][3:] == [4.0, 5.0, 6.0, 7.0]
    # its last reading stands in
    np.testing.assert_array_equal(ctrl.steps[-1][1].values_tm[2], ctrl.steps[2][1].values_tm[2])
    for t in turbines:
        t.call(1, 8.0, values[1])
    assert not server.stood_aside.any() and ctrl.steps[-1][0] == 8.0
    for t in turbines:
        t.call(1, 9.0, values[1])
    assert ctrl.steps[-1][0] == 9.0
    np.testing.assert_allclose(ctrl.steps[-1][1].values_tm[2, :14], values[1], rtol=1e-6)


def test_a_turbine_that_restarts_and_a_farm_that_restarts(rosco, rng, caplog):
    ctrl = Recording(setpoints(N))
    server = rosco(ctrl)
    turbines = [RoscoTurbineClient(server.endpoint, i + 1, timeout_s=WAIT_S) for i in range(N)]
    values = readings(N, rng)
    for k in range(4):
        for t in turbines:
            t.call(0 if k == 0 else 1, float(k), values[0])
    with caplog.at_level(logging.WARNING, logger="robustwf.link"):
        restarted = RoscoTurbineClient(server.endpoint, 2, timeout_s=WAIT_S, seed=5)
        out = restarted.call(0, 0.0, values[0])  # a new process: iStatus 0, clock at 0
    assert out[1] == pytest.approx(0.0) and "restarted" in caplog.text
    for t in (turbines[0], turbines[2]):
        t.call(1, 4.0, values[0])
    assert ctrl.steps[-1][0] == 4.0 and server.stood_aside.tolist() == [False, True, False]
    assert server.statistics().n_rejected_total == 0
    # then the whole farm restarts: steps begin again from its new clock
    for k in range(3):
        for t in turbines:
            t.call(0 if k == 0 else 1, float(k), values[0])
    assert [t for t, _ in ctrl.steps][-2:] == [1.0, 2.0]


def test_nine_concurrent_clients(rosco, rng):
    n, steps = 9, 15
    ctrl = Recording(setpoints(n))
    server = rosco(ctrl, n_turbines=n)
    barrier = threading.Barrier(n, timeout=WAIT_S)
    results: dict[int, list[np.ndarray]] = {i: [] for i in range(n)}
    errors: list[BaseException] = []
    values = readings(n, rng)

    def turbine(i: int) -> None:
        client = RoscoTurbineClient(server.endpoint, i + 1, timeout_s=WAIT_S, seed=i)
        try:
            for k in range(steps):
                barrier.wait()
                results[i].append(client.call(0 if k == 0 else 1, float(k), values[i]))
            barrier.wait()
            client.call(-1, float(steps), values[i])
        except BaseException as err:  # noqa: BLE001 - reported below
            errors.append(err)
            barrier.abort()

    threads = [threading.Thread(target=turbine, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert not errors
    assert server.join(WAIT_S) and server.end_reason == "all_finished"
    assert [t for t, _ in ctrl.steps][:steps] == [float(k) for k in range(steps)]
    for i in range(n):
        assert all(r[1] == pytest.approx(5.0 * i - 5.0) for r in results[i])
    stats = server.statistics()
    assert stats.n_rejected_total == 0 and stats.n_replies == n * (steps + 1)


def _open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


@pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="needs /proc")
def test_a_connection_per_call_leaks_nothing(rosco, rng):
    server = rosco()
    farm = RoscoStandIn(server.endpoint, N, timeout_s=WAIT_S)
    values = readings(N, rng)
    farm.exchange(0.0, values)
    assert wait_until(lambda: server.statistics().n_disconnections == N)
    before = _open_fds()
    for k in range(1, 101):
        farm.exchange(float(k), values)
    assert wait_until(lambda: server.statistics().n_disconnections == 101 * N)
    stats = server.statistics()
    assert stats.n_connections == 101 * N
    assert wait_until(lambda: _open_fds() <= before + 2)


def test_slow_controller_is_held_and_its_result_used_later(rosco, rng):
    new = setpoints(N, yaw=[10.0, 10.0, 10.0])
    ctrl = Recording(setpoints(N), delay_s=0.5, new=new)
    server = rosco(ctrl, budget_s=0.01)
    farm = RoscoStandIn(server.endpoint, N, timeout_s=WAIT_S)
    values = readings(N, rng)
    out = farm.exchange(0.0, values)
    np.testing.assert_allclose(out[:, 1], [-5.0, 0.0, 5.0], atol=1e-6)
    assert server.statistics().n_controller_late >= 1
    assert wait_until(lambda: server._pending is None or server._pending.done())
    out = farm.exchange(1.0, values)
    np.testing.assert_allclose(out[:, 1], 10.0, atol=1e-6)


def test_idle_timeout_ends_the_run(rng):
    server = RoscoServer(
        Recording(setpoints(N)), N, bind="tcp://127.0.0.1:0", idle_timeout_s=0.2,
        poll_interval_s=0.01,
    ).start()
    RoscoStandIn(server.endpoint, N, timeout_s=WAIT_S).exchange(0.0, readings(N, rng))
    assert server.join(WAIT_S) and server.end_reason == "idle_timeout"


def test_allow_list_refuses_other_addresses(rosco, rng):
    server = rosco(security=SecurityConfig(allow=("127.0.0.2",)))
    intruder = RoscoTurbineClient(server.endpoint, 1, timeout_s=0.3, source_ip="127.0.0.1")
    with pytest.raises(LinkError):
        intruder.call(0, 0.0, readings(1, rng)[0])
    friend = RoscoTurbineClient(server.endpoint, 1, timeout_s=WAIT_S, source_ip="127.0.0.2")
    assert friend.call(0, 0.0, readings(1, rng)[0]).shape == (8,)
    assert server.statistics().n_auth_failures >= 1
    with pytest.raises(LinkError, match="allow-list"):
        RoscoServer(Recording(setpoints(N)), N, bind="tcp://0.0.0.0:0")


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"turbine_ids": (1, 2)}, "turbine_ids"),
        ({"turbine_ids": (1, 1, 2)}, "turbine_ids"),
        ({"turbine_ids": (1, 2, 2.5)}, "turbine_ids"),
        ({"lost_after_steps": 0}, "lost_after_steps"),
        ({"n_turbines": 0}, "n_turbines"),
    ],
)
def test_invalid_settings(kwargs, field):
    n = kwargs.pop("n_turbines", N)
    with pytest.raises(InputError) as err:
        RoscoServer(Recording(setpoints(max(n, 1))), n, bind="tcp://127.0.0.1:0", **kwargs)
    assert err.value.field == field


def test_no_step_before_every_turbine_reported_once(rosco, rng, caplog):
    ctrl = Recording(setpoints(N))
    server = rosco(ctrl, lost_after_steps=2)
    early = [RoscoTurbineClient(server.endpoint, i + 1, timeout_s=WAIT_S) for i in range(2)]
    values = readings(N, rng)
    with caplog.at_level(logging.WARNING, logger="robustwf.link"):
        for k in range(6):
            for t in early:
                t.call(0 if k == 0 else 1, float(k), values[0])
    assert ctrl.steps == [] and caplog.text.count("never reported") == 1
    late = RoscoTurbineClient(server.endpoint, 3, timeout_s=WAIT_S)
    late.call(0, 5.0, values[2])
    assert [t for t, _ in ctrl.steps] == [5.0]
    assert np.isfinite(ctrl.steps[0][1].values_tm).all()


def test_the_tutorial_controller_runs_unchanged_over_rosco(rosco, rng):
    from robustwf.cases import load_case
    from robustwf.control import ControllerSettings, WindFarmController

    case = load_case("acc2019")
    settings = ControllerSettings.from_case(
        case, variant="closed-loop", estimator="batch", first_update_s=10.0
    )
    ctrl = WindFarmController(case, settings)
    n = case.n_turbines
    server = rosco(ctrl, n_turbines=n, budget_s=WAIT_S)
    farm = RoscoStandIn(server.endpoint, n, timeout_s=2 * WAIT_S)
    values = readings(n, rng)
    values[:, 1] = np.linspace(2.0e6, 1.2e6, n)  # generator power [W]
    for k in range(12):
        out = farm.exchange(2.0 * k, values)
    assert len(ctrl.updates) == 1 and np.isfinite(ctrl.updates[0].wind_speed_m_s)
    out = farm.exchange(24.0, values)
    # the last caller completed the step: its reply carries the update's yaw (FLORIS sign)
    assert out[-1, 1] == pytest.approx(server.held_setpoints.yaw_deg[-1], abs=1e-6)
    assert np.abs(server.held_setpoints.yaw_deg).max() > 0
    assert server.statistics().n_controller_errors == 0
