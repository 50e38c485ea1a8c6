"""The SOWFA loop reads the monitor after each reply: its events keep their order with requests.

ZeroMQ reports a connection (``ACCEPTED``) before its first message, but the serving loop now
takes the monitor's events after answering, so an ``ACCEPTED`` can be read after the first
request of that very connection. It must not wipe that connection's clock; a ``DISCONNECTED``
before it (a closed connection's descriptor reused) still does.
"""

from __future__ import annotations

import struct

import pytest
import zmq

from robustwf.link import GreedyController, LinkServer
from robustwf.link.server import _NOBODY


class FakeMonitor:
    """Pending monitor events, as ``recv_monitor_message`` reads them."""

    def __init__(self, events: list[tuple[int, int]]):
        self.events = list(events)

    def get(self, option: int) -> int:
        assert option == zmq.EVENTS
        return zmq.POLLIN if self.events else 0

    def recv_multipart(self, flags: int = 0, **kwargs: object) -> list[bytes]:
        if not self.events:
            raise zmq.Again()
        event, value = self.events.pop(0)
        return [struct.pack("=hi", event, value), b"tcp://127.0.0.1:1"]


@pytest.fixture
def server():
    srv = LinkServer(GreedyController(2), 2, bind="tcp://127.0.0.1:0")
    real = srv._monitor
    yield srv
    srv._monitor = real
    srv.close()


@pytest.mark.parametrize(
    "answered, events, kept",
    [
        (7, [(zmq.EVENT_ACCEPTED, 7)], True),  # the connection the answered request came on
        (7, [(zmq.EVENT_DISCONNECTED, 7), (zmq.EVENT_ACCEPTED, 7)], False),  # fd reused
        (7, [(zmq.EVENT_DISCONNECTED, 7)], False),
        (_NOBODY, [(zmq.EVENT_ACCEPTED, 7)], False),  # nothing answered since the last look
        (8, [(zmq.EVENT_ACCEPTED, 7)], False),
    ],
)
def test_monitor_events_and_the_answered_session(server, answered, events, kept):
    server._session_times = {7: 10.0, 8: 3.0}
    server._monitor = FakeMonitor(events)
    server._drain_monitor(answered)
    assert (7 in server._session_times) == kept
    assert server._session_times.get(8) == 3.0
    assert server.statistics().n_disconnections == sum(
        e == zmq.EVENT_DISCONNECTED for e, _ in events)
    assert not server._monitor.events  # all taken
