"""The SOWFA super-controller link: a ZeroMQ REP server speaking SOWFA's wire format.

SOWFA (the LES) is a ``ZMQ_REQ`` client sending one request per time step; robustwf is the
server. Modules:

:mod:`~robustwf.link.protocol`
    Field layouts (2019, 2020, user-declared), request decoding, reply encoding — pure functions.
:mod:`~robustwf.link.controller`
    :class:`Measurements`, :class:`Setpoints`, the :class:`SupervisoryController` protocol and
    the trivial :class:`GreedyController` / :class:`HoldController`. The compass <-> surrogate
    yaw conversion happens here, at the link, and nowhere else.
:mod:`~robustwf.link.server`
    :class:`LinkServer`: one reply per request, always, within a time budget.
:mod:`~robustwf.link.recorder`
    Every exchange to a NetCDF time series, written atomically and periodically.
:mod:`~robustwf.link.security`
    Loopback by default, ZAP allow-lists, optional CURVE.
:mod:`~robustwf.link.sowfa_standin`
    :class:`SowfaStandIn`, a REQ client that behaves like SOWFA byte for byte.
"""

from robustwf.link.controller import (
    GreedyController,
    HoldController,
    Measurements,
    Setpoints,
    SupervisoryController,
)
from robustwf.link.protocol import (
    LAYOUTS,
    MAX_MESSAGE_BYTES,
    FieldLayout,
    RejectReason,
    decode_request,
    encode_reply,
)
from robustwf.link.recorder import ExchangeRecorder, open_record
from robustwf.link.security import SecurityConfig
from robustwf.link.server import LinkServer, LinkStatistics
from robustwf.link.sowfa_standin import SowfaStandIn

__all__ = [
    "LAYOUTS",
    "MAX_MESSAGE_BYTES",
    "ExchangeRecorder",
    "FieldLayout",
    "GreedyController",
    "HoldController",
    "LinkServer",
    "LinkStatistics",
    "Measurements",
    "RejectReason",
    "SecurityConfig",
    "Setpoints",
    "SowfaStandIn",
    "SupervisoryController",
    "decode_request",
    "encode_reply",
    "open_record",
]
