"""Fixtures of the link tests: servers on random loopback ports, stand-ins, all bounded."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from link_helpers import WAIT_S

from robustwf.link import GreedyController, LinkServer, SowfaStandIn


@pytest.fixture(scope="session", autouse=True)
def _compiled_link_code_loaded() -> None:
    """Load (on a fresh install: compile, seconds) the link's compiled parser, formatter and
    the stand-in's request formatter and reply reader once, before any test, so that this
    one-off cost never falls inside a test's timeouts (a server's 0.2-0.5 s idle timeout)."""
    from robustwf.link.protocol import warm_up
    from robustwf.link.sowfa_standin import warm_fast_paths

    warm_up()
    warm_fast_paths()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def serve() -> Iterator[Callable[..., LinkServer]]:
    """Factory: start a server on a random loopback port in a background thread."""
    servers: list[LinkServer] = []

    def factory(controller: Any = None, n_turbines: int = 9, **kwargs: Any) -> LinkServer:
        kwargs.setdefault("bind", "tcp://127.0.0.1:0")
        kwargs.setdefault("idle_timeout_s", 30.0)
        kwargs.setdefault("poll_interval_s", 0.01)
        if controller is None:
            controller = GreedyController(n_turbines)
        server = LinkServer(controller, n_turbines, **kwargs)
        servers.append(server)
        return server.start()

    yield factory
    for server in servers:
        server.close(timeout_s=WAIT_S)
        assert server.join(WAIT_S), "server did not shut down"


@pytest.fixture
def standin() -> Iterator[Callable[..., SowfaStandIn]]:
    """Factory: SOWFA stand-ins with a short receive timeout, closed at teardown."""
    clients: list[SowfaStandIn] = []

    def factory(address: str, n_turbines: int = 9, **kwargs: Any) -> SowfaStandIn:
        kwargs.setdefault("timeout_s", WAIT_S)
        client = SowfaStandIn(address, n_turbines, **kwargs)
        clients.append(client)
        return client

    yield factory
    for client in clients:
        client.close()
