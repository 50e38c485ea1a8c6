"""The ROSCO server's step replies and heading-referenced offsets, over real loopback sockets.

``replies="step"`` holds every call of a step until the step is complete and answers all of
them with the set-points the controller computed from that step; a turbine that stops reporting
holds the others at most ``budget_s``. ``yaw_reference="heading"`` sends each turbine the offset
that turns it, from its own reading, to the controller's absolute heading (SOWFA's setpoint).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from link_helpers import WAIT_S, wait_until

from robustwf.conventions import (
    heading_from_yaw,
    rosco_yaw_offset_from_heading,
    wind_direction_from_rosco,
    yaw_from_rosco_yaw_offset,
)
from robustwf.errors import InputError, LinkError
from robustwf.link import HoldController, Setpoints, open_record
from robustwf.link.rosco_protocol import ROSCO_LAYOUT
from robustwf.link.rosco_server import LockstepRoscoServer, RoscoServer
from robustwf.link.rosco_standin import RoscoStandIn, RoscoTurbineClient

N = 4
HEADING = ROSCO_LAYOUT.inputs.index("nacelle_heading_deg")
VANE = ROSCO_LAYOUT.inputs.index("nacelle_vane_deg")


class Stepwise(HoldController):
    """Yaw = the step's time [s] on every turbine: a reply shows which step it was made from."""

    runs_inline = True

    def __init__(self, n: int, wind_direction_deg: float = 270.0):
        super().__init__(Setpoints(yaw_deg=np.zeros(n), pitch_deg=np.zeros(n),
                                   wind_direction_deg=wind_direction_deg))
        self.times: list[float] = []
        self.direction = wind_direction_deg

    def update(self, time_s, measurements):
        self.times.append(time_s)
        n = measurements.n_turbines
        return Setpoints(yaw_deg=np.full(n, time_s), pitch_deg=np.full(n, 1.0),
                         wind_direction_deg=self.direction)


def readings(n: int, rng: np.random.Generator) -> np.ndarray:
    values = np.zeros((n, 14))
    values[:, 1] = rng.uniform(1e6, 5e6, n)
    values[:, HEADING] = rng.uniform(-10, 10, n)
    values[:, VANE] = rng.uniform(-5, 5, n)
    return values


@pytest.fixture
def serve() -> Iterator[Callable[..., RoscoServer]]:
    servers: list[RoscoServer] = []

    def factory(controller: Any = None, cls: type = RoscoServer, **kwargs: Any) -> RoscoServer:
        kwargs.setdefault("bind", "tcp://127.0.0.1:0")
        kwargs.setdefault("idle_timeout_s", 30.0)
        kwargs.setdefault("poll_interval_s", 0.01)
        kwargs.setdefault("budget_s", 5.0)
        server = cls(controller or Stepwise(N), N, **kwargs)
        servers.append(server)
        return server.start()

    yield factory
    for server in servers:
        server.close(timeout_s=WAIT_S)
        assert server.join(WAIT_S)


def test_defaults_and_invalid_modes():
    assert RoscoServer.default_replies == "immediate"
    assert RoscoServer.default_yaw_reference == "relative"
    assert LockstepRoscoServer.default_replies == "step"
    assert LockstepRoscoServer.default_yaw_reference == "heading"
    for kwargs, field in (({"replies": "later"}, "replies"),
                          ({"yaw_reference": "compass"}, "yaw_reference")):
        with pytest.raises(InputError) as err:
            RoscoServer(Stepwise(N), N, bind="tcp://127.0.0.1:0", **kwargs)
        assert err.value.field == field
    with pytest.raises(InputError) as err:
        RoscoStandIn("tcp://127.0.0.1:5555", N, concurrent=1)
    assert err.value.field == "concurrent"


def test_immediate_replies_give_the_early_callers_the_step_before(serve, rng):
    server = serve()
    farm = RoscoStandIn(server.endpoint, N, timeout_s=WAIT_S)  # one after another
    farm.exchange(1.0, readings(N, rng))
    out = farm.exchange(2.0, readings(N, rng))
    np.testing.assert_allclose(out[:-1, 1], 1.0, atol=1e-6)  # step 1's set-points
    np.testing.assert_allclose(out[-1, 1], 2.0, atol=1e-6)  # the last caller completed step 2
    assert server.statistics().n_held == 2 * (N - 1)


def test_step_replies_give_every_turbine_its_steps_setpoints(serve, rng, tmp_path):
    ctrl = Stepwise(N)
    server = serve(ctrl, replies="step", record=tmp_path / "step.nc")
    farm = RoscoStandIn(server.endpoint, N, timeout_s=WAIT_S, concurrent=True)
    for k in range(1, 6):
        out = farm.exchange(float(k), readings(N, rng))
        np.testing.assert_allclose(out[:, 1], float(k), atol=1e-6)
        np.testing.assert_allclose(out[:, 2:5], np.radians(1.0), atol=1e-6)
    farm.finish(6.0, readings(N, rng))
    assert server.join(WAIT_S) and server.end_reason == "all_finished"
    assert ctrl.times == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    stats = server.statistics()
    assert stats.n_held == 0 and stats.n_replies == stats.n_requests == 6 * N
    # every call recorded once, with the set-points its reply carried (its own step's)
    ds = open_record(tmp_path / "step.nc")
    assert ds.sizes["step"] == 6 * N and not ds["held"].values.any()
    for t, turbine, yaw in zip(ds["time"].values, ds["caller_turbine"].values,
                               ds["setpoint_yaw_deg"].values, strict=True):
        assert yaw[turbine] == t


def test_step_replies_do_not_wait_for_a_lost_turbine_longer_than_the_budget(serve, rng, caplog):
    ctrl = Stepwise(N)
    server = serve(ctrl, replies="step", budget_s=0.2, lost_after_steps=2)
    farm = RoscoStandIn(server.endpoint, N, timeout_s=WAIT_S, concurrent=True)
    farm.exchange(1.0, readings(N, rng))
    alive = RoscoStandIn(server.endpoint, N - 1, timeout_s=WAIT_S, concurrent=True)
    alive._status = 1
    with caplog.at_level(logging.WARNING, logger="robustwf.link"):
        out = alive.exchange(2.0, readings(N - 1, rng))  # turbine 4 stopped
        np.testing.assert_allclose(out[:, 1], 1.0, atol=1e-6)  # held: step 2 never completed
        assert "incomplete after the budget" in caplog.text and "ZMQ_ID 4" in caplog.text
        for k in (3, 4, 5):
            out = alive.exchange(float(k), readings(N - 1, rng))
    # turbine 4 is taken as stopped: the steps complete without it, fresh again
    assert "stopped reporting" in caplog.text
    np.testing.assert_allclose(out[:, 1], 5.0, atol=1e-6)
    assert ctrl.times[-1] == 5.0


def test_a_held_call_is_answered_when_the_server_stops(serve, rng):
    server = serve(replies="step", budget_s=60.0)
    turbine = RoscoTurbineClient(server.endpoint, 1, timeout_s=WAIT_S)
    got: list[Any] = []
    caller = threading.Thread(target=lambda: got.append(turbine.call(0, 1.0, readings(1, rng)[0])))
    caller.start()
    assert wait_until(lambda: server.statistics().n_requests == 1)
    assert server.statistics().n_replies == 0  # held for the step
    server.stop()
    caller.join(WAIT_S)
    assert len(got) == 1 and got[0][1] == 0.0


def test_heading_offsets_turn_each_nacelle_to_the_controllers_heading(serve, rng):
    yaw = np.array([10.0, -5.0, 0.0, 3.0])
    ctrl = HoldController(Setpoints(yaw_deg=yaw, pitch_deg=np.zeros(N), wind_direction_deg=265.0))
    server = serve(ctrl, yaw_reference="heading")
    values = readings(N, rng)
    out = RoscoStandIn(server.endpoint, N, timeout_s=WAIT_S).exchange(0.0, values)
    printed = np.array([[float("%.6e" % v) for v in row] for row in values])
    reading = wind_direction_from_rosco(printed[:, HEADING], printed[:, VANE])
    target = heading_from_yaw(yaw, 265.0)
    np.testing.assert_allclose(out[:, 1], rosco_yaw_offset_from_heading(target, reading),
                               atol=1e-6)
    # what ROSCO does with it: from its reading, turned by the offset, lands on the target
    reached = heading_from_yaw(yaw_from_rosco_yaw_offset(out[:, 1]), reading)
    np.testing.assert_allclose(reached, target, atol=1e-5)
    assert np.abs(out[:, 1] - yaw).max() > 1.0  # not the relative offsets
    # an undecodable call that names its turbine: its last reading stands in
    reply = RoscoTurbineClient(server.endpoint, 2, timeout_s=WAIT_S).call_raw(
        b"2.000000e+00,1,0," + b",".join([b"nan"] * 14))
    assert float(reply.split(b",")[1]) == pytest.approx(out[1, 1], abs=1e-6)


def test_a_concurrent_standin_reports_the_turbines_without_a_reply(rng):
    server = RoscoServer(Stepwise(N), N, bind="tcp://127.0.0.1:0", replies="step",
                         budget_s=30.0, poll_interval_s=0.01).start()
    try:
        some = RoscoStandIn(server.endpoint, 2, turbine_ids=(3, 4), timeout_s=0.3,
                            concurrent=True)
        with pytest.raises(LinkError, match=r"ZMQ_IDs \[3, 4\]"):
            some.exchange(1.0, readings(2, rng))
    finally:
        server.close(timeout_s=WAIT_S)


class Slow(Stepwise):
    """Stepwise, but the first update takes longer than the budget."""

    runs_inline = False

    def __init__(self, n: int, release: threading.Event):
        super().__init__(n)
        self.release = release

    def update(self, time_s, measurements):
        if not self.times:
            self.release.wait(WAIT_S)
        return super().update(time_s, measurements)


def test_step_replies_hold_a_late_update_and_use_it_next_step(serve, rng):
    release = threading.Event()
    ctrl = Slow(N, release)
    server = serve(ctrl, replies="step", budget_s=0.05)
    farm = RoscoStandIn(server.endpoint, N, timeout_s=WAIT_S, concurrent=True)
    out = farm.exchange(1.0, readings(N, rng))
    np.testing.assert_allclose(out[:, 1], 0.0, atol=1e-6)  # the update is late: held, all
    stats = server.statistics()
    assert stats.n_held == N and stats.n_controller_late >= 1
    release.set()
    assert wait_until(lambda: server._pending is None or server._pending.done())
    server.budget_s = 5.0  # from now on far above the update's cost, so load cannot hold it
    out = farm.exchange(2.0, readings(N, rng))
    # the late result (step 1's) was taken; step 2's own update went out to every turbine
    np.testing.assert_allclose(out[:, 1], 2.0, atol=1e-6)
    assert ctrl.times == [1.0, 2.0]
