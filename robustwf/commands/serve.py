"""``robustwf serve``: run the controller link until the simulation's run ends.

Two wires: SOWFA's super-controller protocol (:class:`~robustwf.link.server.LinkServer`, the
default) and ROSCO's wind-farm-control interface for FAST.Farm, OpenFAST and AMR-Wind +
OpenFAST (``--protocol rosco``, :class:`~robustwf.link.rosco_server.RoscoServer`). The same
controllers drive both. Registered by :mod:`robustwf.cli`.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from pathlib import Path
from typing import Any

from robustwf.errors import ConfigError, InputError, RobustWFError
from robustwf.link.controller import GreedyController, HoldController, Setpoints
from robustwf.link.protocol import LAYOUTS, FieldLayout
from robustwf.link.rosco_server import (
    DEFAULT_ROSCO_BIND,
    DEFAULT_ROSCO_MAX_MESSAGE_BYTES,
    REPLY_MODES,
    YAW_REFERENCES,
    RoscoServer,
)
from robustwf.link.security import SecurityConfig
from robustwf.link.server import DEFAULT_BIND, DEFAULT_MAX_MESSAGE_BYTES, LinkServer

__all__ = ["CONTROLLERS", "MAX_TURBINES", "PROTOCOLS", "main", "register", "serve_command"]

logger = logging.getLogger(__name__)

#: greedy/hold: trivial controllers; the others: the tutorial's closed loop
#: (:class:`robustwf.control.WindFarmController`), which needs ``--case``
CONTROLLERS = ("greedy", "hold", "open-loop", "closed-loop", "robust", "lut")

#: wire protocols: SOWFA's super controller (default) and ROSCO's ZeroMQ interface
PROTOCOLS = ("sowfa", "rosco")

#: most turbines of one link: the largest farms have a few hundred, and every request and reply
#: carries fields per turbine (10^8 turbines would allocate gigabytes before the first request)
MAX_TURBINES = 10_000


def _check_args(args: argparse.Namespace) -> None:
    """``InputError`` for a set-point, count or time that cannot be right, before serving."""
    from robustwf.errors import check_count, check_positive, check_range

    if args.n_turbines is not None:
        check_count("--n-turbines", args.n_turbines, 1, MAX_TURBINES,
                    "every message carries fields per turbine")
    check_range("--yaw", args.yaw, -90.0, 90.0, closed="neither", unit="deg")
    check_range("--pitch", args.pitch, -90.0, 90.0, unit="deg")
    if args.generator_torque is not None:
        check_positive("--generator-torque", args.generator_torque, allow_zero=True, unit="N m")
    if args.wind_direction is not None:
        check_range("--wind-direction", args.wind_direction, -3600.0, 3600.0, unit="deg")
    check_positive("--budget", args.budget, unit="s")
    check_positive("--flush-interval", args.flush_interval, unit="s")
    check_count("--lost-after-steps", args.lost_after_steps)


class _DefaultBind(str):
    """The ``--bind`` default (SOWFA's); told apart from the same address given explicitly."""


class _DefaultMaxBytes(int):
    """The ``--max-message-bytes`` default (SOWFA's); told apart from an explicit value."""


#: default endpoint and ``ZMQ_MAXMSGSIZE`` [bytes] of each protocol
_DEFAULTS = {
    "sowfa": (DEFAULT_BIND, DEFAULT_MAX_MESSAGE_BYTES),
    "rosco": (DEFAULT_ROSCO_BIND, DEFAULT_ROSCO_MAX_MESSAGE_BYTES),
}


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``serve`` subcommand to an ``argparse`` subparsers object.

    Parameters
    ----------
    subparsers
        What ``ArgumentParser.add_subparsers`` returned.

    Returns
    -------
    argparse.ArgumentParser
        The subcommand's parser.
    """
    parser = subparsers.add_parser(
        "serve",
        help="serve the SOWFA or ROSCO ZeroMQ controller link until the run ends",
        description=(
            "Serve the wind farm controller's ZeroMQ link (REP socket): SOWFA's "
            "super-controller protocol, or ROSCO's interface (FAST.Farm, OpenFAST, AMR-Wind) "
            "with --protocol rosco. Every request gets exactly one reply within the budget; "
            "the run ends after --idle-timeout seconds without a request (ROSCO: also when "
            "every turbine sent its last call)."
        ),
    )
    parser.add_argument(
        "--protocol",
        choices=PROTOCOLS,
        default="sowfa",
        help="wire protocol: sowfa (default) or rosco (one REQ call per turbine, ZMQ_ID)",
    )
    farm = parser.add_mutually_exclusive_group(required=True)
    farm.add_argument(
        "--case",
        help="case name or file (e.g. acc2019): number of turbines and reference wind direction",
    )
    farm.add_argument("--n-turbines", type=int, metavar="N", help="number of turbines (no case)")
    parser.add_argument(
        "--bind",
        default=_DefaultBind(DEFAULT_BIND),
        help=f"endpoint to bind (default {DEFAULT_BIND}, with --protocol rosco "
        f"{DEFAULT_ROSCO_BIND}; port 0 picks one)",
    )
    parser.add_argument(
        "--layout",
        default=None,
        help="SOWFA field layout: 2019, 2020, or a YAML/JSON file with name, inputs, "
        "outputs (default 2019; not with --protocol rosco)",
    )
    parser.add_argument(
        "--replies",
        choices=REPLY_MODES,
        default=None,
        help="--protocol rosco: immediate (default: answer every call at once) or step (hold "
        "the calls of a time step until every turbine has reported it, then answer all with "
        "that step's set-points; for a FAST.Farm that calls its turbines concurrently)",
    )
    parser.add_argument(
        "--yaw-reference",
        choices=YAW_REFERENCES,
        default=None,
        help="--protocol rosco: relative (default: the yaw offset from each turbine's own "
        "measured direction, as ROSCO applies it) or heading (the offset that turns each "
        "nacelle to the controller's absolute heading from the reading of that call)",
    )
    parser.add_argument(
        "--zmq-ids",
        default=None,
        metavar="ID,ID,...",
        help="ROSCO: ZMQ_ID of each turbine in the case's order (default 1..N)",
    )
    parser.add_argument(
        "--lost-after-steps",
        type=int,
        default=3,
        metavar="K",
        help="ROSCO: a turbine missing from K newer steps is taken as stopped (default 3)",
    )
    parser.add_argument(
        "--controller",
        choices=CONTROLLERS,
        default="greedy",
        help="greedy: yaw 0, pitch 0; hold: the fixed --yaw/--pitch; open-loop, closed-loop, "
        "robust, lut: the tutorial's wind farm controller from the --case (lut: its robust yaw "
        "table, controller.lut_file or built from the case; default greedy)",
    )
    parser.add_argument(
        "--estimator",
        choices=("batch", "ukf"),
        default="batch",
        help="estimator of the closed-loop controllers (default batch)",
    )
    parser.add_argument(
        "--yaw",
        type=float,
        default=0.0,
        metavar="DEG",
        help="yaw setpoint of every turbine for --controller hold [deg, surrogate sign]",
    )
    parser.add_argument(
        "--pitch",
        type=float,
        default=0.0,
        metavar="DEG",
        help="pitch setpoint for --controller hold [deg]",
    )
    parser.add_argument(
        "--generator-torque",
        type=float,
        default=None,
        metavar="NM",
        help="generator torque setpoint [N m], needed by layouts that send it (2020)",
    )
    parser.add_argument(
        "--wind-direction",
        type=float,
        default=None,
        metavar="DEG",
        help="reference wind direction of the compass conversion [deg] "
        "(default: the case's, else 270)",
    )
    parser.add_argument(
        "--record",
        default=None,
        metavar="FILE.nc",
        help="record every exchange to this NetCDF file (refused if it exists, unless "
        "--overwrite or --append)",
    )
    existing = parser.add_mutually_exclusive_group()
    existing.add_argument(
        "--overwrite",
        action="store_const",
        const="overwrite",
        dest="record_mode",
        help="replace an existing --record file",
    )
    existing.add_argument(
        "--append",
        action="store_const",
        const="append",
        dest="record_mode",
        help="continue an existing --record file (same layout and farm)",
    )
    parser.add_argument(
        "--flush-interval",
        type=float,
        default=2.0,
        metavar="S",
        help="seconds between appends to the recording (default 2)",
    )
    parser.add_argument(
        "--idle-timeout",
        type=float,
        default=600.0,
        metavar="S",
        help="end of run after this many seconds without a request (default 600)",
    )
    parser.add_argument(
        "--first-request-timeout",
        type=float,
        default=None,
        metavar="S",
        help="wait this long for the first request (default: --idle-timeout)",
    )
    parser.add_argument(
        "--budget",
        type=float,
        default=0.1,
        metavar="S",
        help="longest wait for the controller per request [s] (default 0.1)",
    )
    parser.add_argument(
        "--allow",
        action="append",
        default=[],
        metavar="IP",
        help="client address allowed to connect (repeat; required for a non-loopback --bind)",
    )
    parser.add_argument(
        "--curve-cert",
        default=None,
        metavar="FILE",
        help="server CURVE secret certificate (zmq.auth format): clients must use CURVE",
    )
    parser.add_argument(
        "--curve-clients",
        default=None,
        metavar="DIR",
        help="folder of allowed CURVE client public certificates (default: "
        "any client that knows the server key)",
    )
    parser.add_argument(
        "--max-message-bytes",
        type=int,
        default=_DefaultMaxBytes(DEFAULT_MAX_MESSAGE_BYTES),
        metavar="B",
        help="ZMQ_MAXMSGSIZE: longer messages drop the connection "
        f"(default {DEFAULT_MAX_MESSAGE_BYTES}, with --protocol rosco "
        f"{DEFAULT_ROSCO_MAX_MESSAGE_BYTES})",
    )
    parser.add_argument(
        "--log-level",
        default="INFO",
        choices=("DEBUG", "INFO", "WARNING", "ERROR"),
        help="default INFO",
    )
    parser.set_defaults(func=serve_command)
    return parser


def _load_layout(value: str | None) -> str | FieldLayout:
    if value is None:
        return "2019"
    if value in LAYOUTS:
        return value
    path = Path(value)
    if not path.is_file():
        raise ConfigError("--layout", f"one of {sorted(LAYOUTS)} or a YAML/JSON file", value)
    import yaml

    try:
        mapping = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError("--layout", "a readable YAML/JSON file", f"{value}: {err}") from err
    return FieldLayout.from_mapping(mapping)


def _farm(args: argparse.Namespace) -> tuple[int, float]:
    if args.case is None:
        wind = 270.0 if args.wind_direction is None else args.wind_direction
        return args.n_turbines, wind
    try:
        from robustwf.cases import load_case
    except ImportError as err:
        raise ConfigError("--case", "robustwf.cases to be installed", str(err)) from err
    case = load_case(args.case)
    n_turbines = int(case.farm.n_turbines)
    wind = float(case.wind_direction) if args.wind_direction is None else args.wind_direction
    return n_turbines, wind


def _security(args: argparse.Namespace) -> SecurityConfig:
    import zmq.auth

    secret = public = None
    client_keys = None
    if args.curve_cert is not None:
        try:
            public, secret = zmq.auth.load_certificate(args.curve_cert)
        except (OSError, ValueError) as err:
            raise ConfigError(
                "--curve-cert", "a zmq secret certificate file", args.curve_cert
            ) from err
        if secret is None:
            raise ConfigError(
                "--curve-cert", "a certificate holding the secret key", args.curve_cert
            )
    if args.curve_clients is not None:
        folder = Path(args.curve_clients)
        if not folder.is_dir():
            raise ConfigError("--curve-clients", "a folder of public certificates", str(folder))
        client_keys = tuple(zmq.auth.load_certificates(folder))
    return SecurityConfig(
        allow=tuple(args.allow),
        curve_secret_key=secret,
        curve_public_key=public,
        curve_client_keys=client_keys,
    )


def _controller(args: argparse.Namespace, n_turbines: int, wind: float) -> Any:
    torque = args.generator_torque
    if args.controller not in ("greedy", "hold"):
        if args.case is None:
            raise ConfigError("--controller", f"--case with --controller {args.controller}",
                              "--n-turbines")
        from robustwf.cases import load_case
        from robustwf.control import ControllerSettings, WindFarmController

        case = load_case(args.case)
        settings = ControllerSettings.from_case(case, variant=args.controller,
                                                estimator=args.estimator)
        return WindFarmController(case, settings)
    if args.controller == "greedy":
        return GreedyController(n_turbines, wind_direction_deg=wind, generator_torque_Nm=torque)
    return HoldController(
        Setpoints.uniform(
            n_turbines,
            yaw_deg=args.yaw,
            pitch_deg=args.pitch,
            generator_torque_Nm=torque,
            wind_direction_deg=wind,
        )
    )


def serve_command(args: argparse.Namespace) -> int:
    """Run ``robustwf serve``; returns the exit code (0 after a clean end of run).

    Parameters
    ----------
    args
        The parsed command-line arguments.
    """
    level = getattr(logging, args.log_level)
    if not logging.getLogger().handlers:
        logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    logging.getLogger("robustwf").setLevel(level)
    _check_args(args)
    n_turbines, wind = _farm(args)
    server = _server(args, n_turbines, _controller(args, n_turbines, wind))
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, lambda signum, frame: server.stop())
    print(f"robustwf serve: listening on {server.endpoint}", flush=True)
    try:
        reason = server.serve_forever()
    except KeyboardInterrupt:
        _summary(server, "interrupted")
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    _summary(server, reason)
    return 0


def _zmq_ids(value: str | None, n_turbines: int) -> tuple[int, ...] | None:
    if value is None:
        return None
    try:
        ids = tuple(int(item) for item in value.split(","))
    except ValueError:
        raise ConfigError("--zmq-ids", "comma-separated integers", value) from None
    if len(ids) != n_turbines or len(set(ids)) != len(ids):
        raise ConfigError("--zmq-ids", f"{n_turbines} distinct ZMQ_IDs", value)
    return ids


def _server(args: argparse.Namespace, n_turbines: int, controller: Any) -> LinkServer:
    """The link server of ``args.protocol`` (default ``sowfa`` if the namespace lacks it)."""
    protocol = getattr(args, "protocol", "sowfa")
    bind, max_bytes = _DEFAULTS[protocol]
    record_mode = getattr(args, "record_mode", None)
    if record_mode is not None and args.record is None:
        raise ConfigError(f"--{record_mode}", "--record FILE.nc as well", "no --record")
    common = dict(
        bind=bind if isinstance(args.bind, _DefaultBind) else args.bind,
        budget_s=args.budget,
        idle_timeout_s=args.idle_timeout,
        first_request_timeout_s=args.first_request_timeout,
        record=args.record,
        record_mode=record_mode or "new",
        flush_interval_s=args.flush_interval,
        security=_security(args),
        max_message_bytes=max_bytes
        if isinstance(args.max_message_bytes, _DefaultMaxBytes)
        else args.max_message_bytes,
    )
    if protocol == "sowfa":
        for option in ("zmq_ids", "replies", "yaw_reference"):
            if getattr(args, option, None) is not None:
                raise ConfigError(f"--{option.replace('_', '-')}", "--protocol rosco",
                                  "--protocol sowfa")
        return LinkServer(controller, n_turbines, layout=_load_layout(args.layout), **common)
    if args.layout is not None:
        raise ConfigError("--layout", "no --layout with --protocol rosco", args.layout)
    return RoscoServer(
        controller,
        n_turbines,
        turbine_ids=_zmq_ids(args.zmq_ids, n_turbines),
        lost_after_steps=args.lost_after_steps,
        replies=getattr(args, "replies", None),
        yaw_reference=getattr(args, "yaw_reference", None),
        **common,
    )


def _summary(server: LinkServer, reason: str) -> None:
    stats = server.statistics()
    rejected = ", ".join(f"{k} {v}" for k, v in sorted(stats.n_rejected.items())) or "none"
    print(
        f"robustwf serve: {reason}: {stats.n_requests} requests, {stats.n_replies} replies, "
        f"{stats.n_held} held, rejected: {rejected}, controller errors: "
        f"{stats.n_controller_errors}, late: {stats.n_controller_late}"
        + _rosco_summary(server),
        flush=True,
    )


def _rosco_summary(server: LinkServer) -> str:
    if not isinstance(server, RoscoServer):
        return ""
    return (
        f", steps: {server.n_steps}, turbines finished: {int(server.finished.sum())}"
        f"/{server.n_turbines}"
    )


def main(argv: list[str] | None = None) -> int:
    """A command line with only the ``serve`` subcommand (``robustwf serve`` in-process).

    Parameters
    ----------
    argv
        The arguments after the program name; ``None`` reads ``sys.argv``.
    """
    parser = argparse.ArgumentParser(prog="robustwf")
    sub = parser.add_subparsers(dest="command", required=True)
    register(sub)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (RobustWFError, InputError) as err:
        print(f"robustwf {args.command}: error: {err}", file=sys.stderr)
        return 2

