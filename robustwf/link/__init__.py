"""The controller link: ZeroMQ REP servers speaking SOWFA's and ROSCO's wire formats.

SOWFA (the LES) is a ``ZMQ_REQ`` client sending one request per time step; every turbine's
ROSCO (FAST.Farm, OpenFAST, AMR-Wind + OpenFAST) is one sending one request per call on a
connection of its own. robustwf is the server. Modules:

:mod:`~robustwf.link.protocol`
    Field layouts (2019, 2020, user-declared), request decoding, reply encoding — pure functions.
:mod:`~robustwf.link.controller`
    :class:`Measurements`, :class:`Setpoints`, the :class:`SupervisoryController` protocol and
    the trivial :class:`GreedyController` / :class:`HoldController`. The compass <-> surrogate
    yaw conversion happens here, at the link, and nowhere else.
:mod:`~robustwf.link.server`
    :class:`LinkServer`: one reply per request, always, within a time budget.
:mod:`~robustwf.link.recorder`
    Every exchange to a NetCDF time series, written atomically and periodically. Imported on
    first use of :class:`ExchangeRecorder` or :func:`open_record` (and by a server only when it
    records), so that a process that talks over the link without recording loads neither
    h5netcdf nor xarray.
:mod:`~robustwf.link.security`
    Loopback by default, ZAP allow-lists, optional CURVE.
:mod:`~robustwf.link.sowfa_standin`
    :class:`SowfaStandIn`, a REQ client that behaves like SOWFA byte for byte.
:mod:`~robustwf.link.rosco_protocol`
    ROSCO's request and reply format (``zmq_client.c``) — pure functions.
:mod:`~robustwf.link.rosco_server`
    :class:`RoscoServer`: the same guarantees for N turbines identified by ``ZMQ_ID``, with
    measurements gathered per control step across turbines.
:mod:`~robustwf.link.rosco_standin`
    :class:`RoscoStandIn`, N turbines' ROSCO clients byte for byte.
"""

from typing import TYPE_CHECKING, Any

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
from robustwf.link.rosco_server import RoscoServer
from robustwf.link.rosco_standin import RoscoStandIn
from robustwf.link.security import SecurityConfig
from robustwf.link.server import LinkServer, LinkStatistics
from robustwf.link.sowfa_standin import SowfaStandIn

if TYPE_CHECKING:
    from robustwf.link.recorder import ExchangeRecorder, open_record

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
    "RoscoServer",
    "RoscoStandIn",
    "SecurityConfig",
    "Setpoints",
    "SowfaStandIn",
    "SupervisoryController",
    "decode_request",
    "encode_reply",
    "open_record",
]

_LAZY = {"ExchangeRecorder", "open_record"}


def __getattr__(name: str) -> Any:
    """The recorder's names, imported on first access (h5netcdf, xarray).

    Parameters
    ----------
    name
        The attribute asked for.
    """
    if name in _LAZY:
        from robustwf.link import recorder

        return getattr(recorder, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
