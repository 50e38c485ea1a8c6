"""Bind policy, ZAP address allow-list and CURVE, over loopback only."""

from __future__ import annotations

import numpy as np
import pytest
from link_helpers import values_2019, wait_until

from robustwf.errors import InputError, LinkError
from robustwf.link import GreedyController, LinkServer, SecurityConfig
from robustwf.link.security import (
    check_bind,
    endpoint_host,
    generate_curve_keypair,
    is_loopback_endpoint,
)

N = 3


@pytest.mark.parametrize(
    ("endpoint", "loopback"),
    [
        ("tcp://127.0.0.1:1876", True),
        ("tcp://127.3.4.5:0", True),
        ("tcp://localhost:1876", True),
        ("tcp://[::1]:1876", True),
        ("ipc:///tmp/robustwf.sock", True),
        ("inproc://link", True),
        ("tcp://*:1876", False),
        ("tcp://0.0.0.0:1876", False),
        ("tcp://[::]:1876", False),
        ("tcp://eth0:1876", False),
        ("tcp://10.1.2.3:1876", False),
        ("tcp://192.168.0.7:1876", False),
    ],
)
def test_loopback_detection(endpoint, loopback):
    assert is_loopback_endpoint(endpoint) is loopback


@pytest.mark.parametrize("endpoint", ["127.0.0.1:1876", "udp://127.0.0.1:5", "tcp://127.0.0.1"])
def test_malformed_endpoints_are_link_errors(endpoint):
    with pytest.raises(LinkError):
        endpoint_host(endpoint)


def test_exposed_bind_needs_an_allow_list():
    with pytest.raises(LinkError, match="allow-list"):
        check_bind("tcp://0.0.0.0:1876", SecurityConfig())
    check_bind("tcp://0.0.0.0:1876", SecurityConfig(allow=("10.0.0.5",)))
    check_bind("tcp://127.0.0.1:1876", SecurityConfig())
    with pytest.raises(LinkError, match="allow-list"):
        LinkServer(GreedyController(N), N, bind="tcp://*:0")


@pytest.mark.parametrize(
    "kwargs",
    [
        {"allow": "127.0.0.1"},
        {"allow": ("not-an-ip",)},
        {"curve_secret_key": b"x" * 40},
        {"curve_secret_key": b"short", "curve_public_key": b"short"},
        {"curve_client_keys": (b"k" * 40,)},
    ],
)
def test_invalid_security_settings(kwargs):
    with pytest.raises(InputError):
        SecurityConfig(**kwargs)


def test_client_outside_the_allow_list_gets_no_reply_and_breaks_nothing(serve, standin, rng):
    server = serve(n_turbines=N, security=SecurityConfig(allow=("127.0.0.2",)))
    intruder = standin(server.endpoint, N, source_ip="127.0.0.1", timeout_s=0.5)
    with pytest.raises(LinkError, match="no reply"):
        intruder.exchange(1.0, values_2019(N, rng))
    assert wait_until(lambda: server.statistics().n_auth_failures >= 1)
    stats = server.statistics()
    assert stats.n_requests == stats.n_replies == 0
    assert stats.n_rejected_total == 0
    assert stats.n_internal_errors == stats.n_connections == 0

    friend = standin(server.endpoint, N, source_ip="127.0.0.2")
    reply = friend.exchange(1.0, values_2019(N, rng))
    np.testing.assert_allclose(reply[:, 0], 270.0)
    assert server.statistics().n_requests == 1


def test_curve_server_accepts_curve_clients_only(serve, standin, rng):
    public, secret = generate_curve_keypair()
    server = serve(
        n_turbines=N, security=SecurityConfig(curve_secret_key=secret, curve_public_key=public)
    )
    plain = standin(server.endpoint, N, timeout_s=0.5)
    with pytest.raises(LinkError):
        plain.exchange(1.0, values_2019(N, rng))
    secure = standin(server.endpoint, N, curve_server_key=public)
    np.testing.assert_allclose(secure.exchange(1.0, values_2019(N, rng))[:, 1], 0.0)
    assert server.statistics().n_requests == 1


def test_curve_client_key_allow_list(serve, standin, rng):
    public, secret = generate_curve_keypair()
    known = generate_curve_keypair()
    stranger = generate_curve_keypair()
    server = serve(
        n_turbines=N,
        security=SecurityConfig(
            curve_secret_key=secret, curve_public_key=public, curve_client_keys=(known[0],)
        ),
    )
    bad = standin(
        server.endpoint, N, curve_server_key=public, curve_keypair=stranger, timeout_s=0.5
    )
    with pytest.raises(LinkError):
        bad.exchange(1.0, values_2019(N, rng))
    good = standin(server.endpoint, N, curve_server_key=public, curve_keypair=known)
    good.exchange(1.0, values_2019(N, rng))
    assert wait_until(lambda: server.statistics().n_auth_failures >= 1)
    assert server.statistics().n_requests == 1
