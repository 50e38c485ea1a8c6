"""Who may talk to the link server: bind-address policy, ZAP allow-list, optional CURVE.

SOWFA's protocol has no authentication, and the server's reply drives real actuators in the
LES, so the default is to bind to the loopback interface only. Binding anywhere else needs an
explicit allow-list of client IP addresses, enforced by ZeroMQ's ZAP handshake
(:class:`zmq.auth.thread.ThreadAuthenticator`): a client from any other address never gets a
message through. Clients that can speak CURVE (not SOWFA itself) can additionally be required
to hold a known key, which also encrypts the traffic.
"""

from __future__ import annotations

import ipaddress
import logging
from collections.abc import Iterable
from dataclasses import dataclass

import zmq
import zmq.auth
from zmq.auth.thread import ThreadAuthenticator

from robustwf.errors import InputError, LinkError

__all__ = [
    "MAX_PORT",
    "ZAP_DOMAIN",
    "SecurityConfig",
    "apply_security",
    "check_bind",
    "endpoint_host",
    "generate_curve_keypair",
    "is_loopback_endpoint",
]

logger = logging.getLogger(__name__)

#: Largest TCP port.
MAX_PORT = 65535

# Refused CURVE keys logged at WARNING before the log switches to every N-th.
_LOG_FIRST = 10
_LOG_EVERY = 1000

#: ZAP domain set on the server socket (needed for the allow-list to apply to NULL clients).
ZAP_DOMAIN = "robustwf"


@dataclass(frozen=True)
class SecurityConfig:
    """Security settings of the server socket.

    Parameters
    ----------
    allow
        Client IP addresses allowed to connect (exact addresses, IPv4 or IPv6). Empty means no
        address filter, which is only permitted on loopback / IPC endpoints.
    curve_secret_key, curve_public_key
        The server's CURVE key pair (Z85, 40 characters each). When given, clients must use
        CURVE with the server's public key; SOWFA itself cannot.
    curve_client_keys
        Z85 public keys of the CURVE clients allowed in. ``None`` admits any client that knows
        the server key; only meaningful with a server key pair.
    """

    allow: tuple[str, ...] = ()
    curve_secret_key: bytes | None = None
    curve_public_key: bytes | None = None
    curve_client_keys: tuple[bytes, ...] | None = None

    def __post_init__(self) -> None:
        if isinstance(self.allow, str):
            raise InputError("allow", "a sequence of IP addresses", self.allow)
        allow = tuple(self.allow)
        for address in allow:
            try:
                ipaddress.ip_address(address)
            except (ValueError, TypeError):
                raise InputError("allow", "IP addresses such as '10.0.0.5'", address) from None
        object.__setattr__(self, "allow", allow)
        secret = _z85_key("curve_secret_key", self.curve_secret_key)
        public = _z85_key("curve_public_key", self.curve_public_key)
        if (secret is None) != (public is None):
            raise InputError(
                "curve_secret_key/curve_public_key", "both keys of the pair or neither", "one"
            )
        object.__setattr__(self, "curve_secret_key", secret)
        object.__setattr__(self, "curve_public_key", public)
        if self.curve_client_keys is not None:
            if secret is None:
                raise InputError(
                    "curve_client_keys", "a server CURVE key pair as well", "no server keys"
                )
            keys = tuple(_z85_key("curve_client_keys", k) for k in self.curve_client_keys)
            object.__setattr__(self, "curve_client_keys", keys)

    @property
    def uses_curve(self) -> bool:
        """Whether the server requires CURVE."""
        return self.curve_secret_key is not None

    @property
    def needs_authenticator(self) -> bool:
        """Whether a ZAP handler must run (an allow-list or CURVE is configured)."""
        return bool(self.allow) or self.uses_curve


def _z85_key(name: str, key: bytes | str | None) -> bytes | None:
    if key is None:
        return None
    if isinstance(key, str):
        key = key.encode("ascii", errors="replace")
    if not isinstance(key, bytes) or len(key) != 40:
        raise InputError(name, "a Z85-encoded CURVE key (40 characters)", key)
    return key


def generate_curve_keypair() -> tuple[bytes, bytes]:
    """A fresh CURVE key pair ``(public, secret)``, Z85-encoded."""
    public, secret = zmq.curve_keypair()
    return public, secret


def endpoint_host(endpoint: str) -> tuple[str, str]:
    """Split a ZeroMQ endpoint into ``(transport, host)``.

    ``"tcp://127.0.0.1:1876"`` gives ``("tcp", "127.0.0.1")``; ``"tcp://[::1]:5"`` gives
    ``("tcp", "::1")``; ``"ipc:///tmp/x"`` gives ``("ipc", "/tmp/x")``. A TCP port must be
    ``1`` to ``65535``, or ``0`` or ``*`` for any free port (ZeroMQ itself would bind
    ``70000`` as port ``4464``).

    Parameters
    ----------
    endpoint
        A ``tcp://``, ``ipc://`` or ``inproc://`` endpoint.
    """
    if not isinstance(endpoint, str) or "://" not in endpoint:
        raise LinkError(
            f"bind: expected an endpoint like 'tcp://127.0.0.1:1876', received {endpoint!r}")
    transport, rest = endpoint.split("://", 1)
    if transport not in ("tcp", "ipc", "inproc"):
        raise LinkError(f"bind: expected a tcp, ipc or inproc endpoint, received {endpoint!r}")
    if transport != "tcp":
        return transport, rest
    if rest.startswith("["):
        host, sep, tail = rest[1:].partition("]")
        if not sep or not tail.startswith(":"):
            raise LinkError(f"bind: expected 'tcp://[IPv6]:PORT', received {endpoint!r}")
        port = tail[1:]
    else:
        host, sep, port = rest.rpartition(":")
        if not sep or not host or not port:
            raise LinkError(f"bind: expected 'tcp://HOST:PORT', received {endpoint!r}")
    if port != "*" and not (port.isascii() and port.isdigit() and int(port) <= MAX_PORT):
        raise LinkError(
            f"bind: port: expected 1 to {MAX_PORT} (0 or * for any free port), "
            f"received {port!r} in {endpoint!r}"
        )
    return transport, host


def is_loopback_endpoint(endpoint: str) -> bool:
    """Whether binding ``endpoint`` exposes the server to this machine only.

    True for ``ipc://`` and ``inproc://`` endpoints, ``localhost`` and loopback addresses
    (``127.0.0.0/8``, ``::1``); false for wildcards (``*``, ``0.0.0.0``), interface names and
    every other address.

    Parameters
    ----------
    endpoint
        A ZeroMQ endpoint (:func:`endpoint_host`).
    """
    transport, host = endpoint_host(endpoint)
    if transport != "tcp":
        return True
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_bind(endpoint: str, security: SecurityConfig) -> None:
    """Refuse a bind that would expose the server without an allow-list.

    Parameters
    ----------
    endpoint
        The endpoint the server binds.
    security
        The server's security settings.

    Raises
    ------
    LinkError
        If ``endpoint`` is not loopback and ``security.allow`` is empty.
    """
    if not is_loopback_endpoint(endpoint) and not security.allow:
        raise LinkError(
            "bind: expected a loopback endpoint (tcp://127.0.0.1:PORT) or an explicit allow-list "
            f"of client addresses (allow=..., --allow IP), received {endpoint!r}, which is "
            "reachable from other machines"
        )


class _ClientKeys:
    """CURVE credentials provider for :meth:`ThreadAuthenticator.configure_curve_callback`."""

    def __init__(self, keys: Iterable[bytes]):
        self._keys = frozenset(keys)
        self.n_refused = 0

    def callback(self, domain: str, key: bytes) -> bool:
        allowed = key in self._keys
        if not allowed:
            self.n_refused += 1
            if self.n_refused <= _LOG_FIRST:
                logger.warning("CURVE client key not in the allowed set: %r", key)
            elif self.n_refused % _LOG_EVERY == 0:
                logger.warning(
                    "%d CURVE client keys refused so far; latest: %r", self.n_refused, key
                )
        return allowed


def apply_security(
    context: zmq.Context, socket: zmq.Socket, security: SecurityConfig
) -> ThreadAuthenticator | None:
    """Configure ``socket`` (before it binds) and start a ZAP authenticator if one is needed.

    Parameters
    ----------
    context
        The socket's ZeroMQ context, which the authenticator joins.
    socket
        The server socket, not yet bound.
    security
        The security settings to apply.

    Returns
    -------
    ThreadAuthenticator or None
        The running authenticator; the caller stops it when the socket closes.
    """
    if not security.needs_authenticator:
        return None
    auth = ThreadAuthenticator(context, log=logging.getLogger("robustwf.link.zap"))
    auth.start()
    try:
        if security.allow:
            auth.allow(*security.allow)
        if security.uses_curve:
            if security.curve_client_keys is None:
                auth.configure_curve(domain="*", location=zmq.auth.CURVE_ALLOW_ANY)
            else:
                # pyzmq looks the provider up by the socket's ZAP domain ("*" only matches an
                # empty domain).
                auth.configure_curve_callback(
                    domain=ZAP_DOMAIN,
                    credentials_provider=_ClientKeys(security.curve_client_keys),
                )
            socket.curve_secretkey = security.curve_secret_key
            socket.curve_publickey = security.curve_public_key
            socket.curve_server = True
        socket.zap_domain = ZAP_DOMAIN.encode("ascii")
    except Exception:
        auth.stop()
        raise
    return auth
