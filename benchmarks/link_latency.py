"""Round-trip latency of the SOWFA and ROSCO links on loopback.

The SOWFA stand-in runs in a separate process (as SOWFA does) and times each request/reply:
from handing the 9,900-byte request to ZeroMQ until the reply is back (the stand-in's own
``last_round_trip_s``: what SOWFA's ``zmq_send`` ... ``zmq_recv`` takes). That round trip covers
the server's work: receive, decode (parse), controller (inline, or handed to the worker thread
and back), encode, send. Every step is a whole ``exchange`` as in a run: the request formatted
into the run's send buffer and the reply read by the stand-in's compiled code (SOWFA's sprintf
and sscanf), outside the timed region; the measurements are drawn before the loop.

Controllers
-----------
``hold``   :class:`~robustwf.link.HoldController`: ``update`` returns ``None``, the held reply's
           bytes are reused (no encode per message).
``fresh``  a trivial controller returning new setpoints every step, so every reply is encoded.

A bare pyzmq REQ/REP echo with the same message sizes is measured as the transport floor,
twice: with a client that sends the next request at once, and with the stand-in client itself
(which formats a request and parses the reply between two timed round trips, so the server's
thread has gone to sleep when the request arrives: the floor the server rows compare with).

ROSCO wire
----------
Every ROSCO call is a connection of its own (``zmq_client.c``): a new context and REQ socket,
connect, send 357 bytes, receive, close, destroy. One step of an N-turbine farm is N such
calls, one turbine after another (as FAST.Farm calls its turbines' controllers). The timed
region of a call is all of it, **connect and close included**; the server is
:class:`~robustwf.link.rosco_server.RoscoServer` with the same two controllers (it updates
once per complete step). The floor is a bare REP echo answered by connection-per-call clients.
The last ROSCO row is the wire of ``robustwf run --link rosco``:
:class:`~robustwf.link.rosco_server.LockstepRoscoServer` (every call of a step held until the
step is complete, heading-referenced offsets) against N turbines calling at the same time
(:class:`~robustwf.link.rosco_standin.RoscoStandIn` with ``concurrent=True``); its timed region
is a whole step (N calls, connects and closes, and the formatting and parsing of the stand-in),
with a budget of 10 s so that no call of a step is answered before the step is complete.

CPU per exchange
----------------
``--cpu-steps N`` (0: skip) adds what an exchange costs the controller's process in
``robustwf run``: ``--cpu-jobs`` link servers in this process (four in the main job), each
recording to NetCDF, with a budget of 600 s and a controller that returns new set-points every
step from the worker thread (as the closed-loop controllers do), each answering a SOWFA
stand-in in a process of its own sending the ``2019+direction`` layout. The number is the
user + system CPU time of this process (the serving, worker, recorder and ZeroMQ I/O threads)
over the exchanges, beside a bare pyzmq REP echo in the same set-up (its floor).

Usage::

    python benchmarks/link_latency.py --steps 3000 --repeat 3 --turbines 9 100
    python benchmarks/link_latency.py --sowfa-only --cpu-steps 3000 --repeat 3
"""

from __future__ import annotations

import argparse
import inspect
import multiprocessing as mp
import os
import platform
import resource
import tempfile
import threading
import time
import timeit
from typing import Any

import numpy as np
import zmq

from robustwf.link import HoldController, LinkServer, Setpoints, SowfaStandIn
from robustwf.link.protocol import decode_request, encode_reply

try:  # the ROSCO wire (absent from older checkouts, which then measure SOWFA only)
    from robustwf.link.rosco_server import RoscoServer
    from robustwf.link.rosco_standin import RoscoStandIn, RoscoTurbineClient
except ImportError:
    RoscoServer = RoscoStandIn = RoscoTurbineClient = None
try:  # step replies (absent from older checkouts, which then skip that row)
    from robustwf.link.rosco_server import LockstepRoscoServer
except ImportError:
    LockstepRoscoServer = None


# the stand-in's compiled formatter and reader, loaded before the first exchange (older
# checkouts have no such option: their stand-in formats and reads in Python)
_COMPILED = {"compiled": True} if "compiled" in inspect.signature(SowfaStandIn).parameters else {}


class FreshController:
    """New setpoints every step (yaw follows time), so every reply is re-encoded."""

    def __init__(self, n_turbines: int):
        self.n = n_turbines
        self._pitch = np.zeros(n_turbines)

    def initial_setpoints(self) -> Setpoints:
        return Setpoints.uniform(self.n)

    def update(self, time_s: float, measurements: Any) -> Setpoints:
        return Setpoints(yaw_deg=np.full(self.n, time_s % 25.0), pitch_deg=self._pitch)


def _values(n_turbines: int, rng: np.random.Generator) -> np.ndarray:
    return np.column_stack(
        [
            rng.uniform(0.5e6, 5e6, n_turbines),
            rng.uniform(1e5, 4e6, n_turbines),
            rng.uniform(1e4, 6e5, n_turbines),
        ]
    )


def client_process(endpoint: str, n_turbines: int, steps: int, warmup: int, conn: Any) -> None:
    """Run in a child process: ``steps + warmup`` timed exchanges; send the RTTs back [s].

    Each step is what a SOWFA run does: ``exchange`` (format the request into the run's send
    buffer, send it, receive, read the reply); the time is the stand-in's own
    ``last_round_trip_s``, from the send until the reply is back. The measurements are drawn
    before the loop (they are the LES's work, not the link's). A package without
    ``last_round_trip_s`` (older checkouts) is timed around ``exchange_raw``.
    """
    rng = np.random.default_rng(1)
    values = np.stack([_values(n_turbines, rng) for _ in range(steps + warmup)])
    rtt = np.empty(steps + warmup)
    with SowfaStandIn(endpoint, n_turbines, timeout_s=10.0, seed=2, **_COMPILED) as sowfa:
        if hasattr(sowfa, "last_round_trip_s"):
            for k in range(steps + warmup):
                sowfa.exchange(20000.0 + 0.5 * k, values[k])
                rtt[k] = sowfa.last_round_trip_s
        else:
            for k in range(steps + warmup):
                payload = sowfa.format_request(20000.0 + 0.5 * k, values[k])
                start = time.perf_counter()
                reply = sowfa.exchange_raw(payload)
                rtt[k] = time.perf_counter() - start
                sowfa.read_reply(reply)
    conn.send(rtt[warmup:])
    conn.close()


def rosco_client_process(
    endpoint: str, n_turbines: int, steps: int, warmup: int, conn: Any
) -> None:
    """Child process: ``steps + warmup`` steps of one call per turbine; per-call RTTs [s]."""
    rng = np.random.default_rng(1)
    turbines = [
        RoscoTurbineClient(endpoint, k + 1, timeout_s=10.0, seed=k) for k in range(n_turbines)
    ]
    rtt = np.empty((steps + warmup, n_turbines))
    for k in range(steps + warmup):
        values = rng.uniform(0.0, 1e6, (n_turbines, 14))
        for i, turbine in enumerate(turbines):
            payload = turbine.format_request(0 if k == 0 else 1, 0.5 * k, values[i])
            start = time.perf_counter()
            reply = turbine.call_raw(payload)
            rtt[k, i] = time.perf_counter() - start
            turbine.read_reply(reply)
    conn.send(rtt[warmup:].ravel())
    conn.close()


def rosco_concurrent_client_process(
    endpoint: str, n_turbines: int, steps: int, warmup: int, conn: Any
) -> None:
    """Child process: ``steps + warmup`` steps of N concurrent calls; per-step times [s]."""
    rng = np.random.default_rng(1)
    farm = RoscoStandIn(endpoint, n_turbines, timeout_s=10.0, concurrent=True)
    rtt = np.empty(steps + warmup)
    for k in range(steps + warmup):
        values = rng.uniform(0.0, 1e6, (n_turbines, 14))
        start = time.perf_counter()
        farm.exchange(0.5 * k, values)
        rtt[k] = time.perf_counter() - start
    conn.send(rtt[warmup:])
    conn.close()


def rosco_echo_client(endpoint: str, steps: int, warmup: int, conn: Any) -> None:
    """Child process of the connection-per-call baseline: context, socket, connect, close."""
    payload = b"1" * 357
    rtt = np.empty(steps + warmup)
    for k in range(steps + warmup):
        start = time.perf_counter()
        context = zmq.Context()
        sock = context.socket(zmq.REQ)
        sock.linger = 0
        sock.rcvtimeo = 10000
        sock.connect(endpoint)
        sock.send(payload)
        sock.recv()
        sock.close(linger=0)
        context.term()
        rtt[k] = time.perf_counter() - start
    conn.send(rtt[warmup:])
    conn.close()


def _serve_and_time(server_class, client, n_turbines: int, controller_name: str, steps: int,
                    warmup: int, budget_s: float = 0.1):
    """Round trips [s] of ``client`` against a ``server_class`` serving a hold or fresh-set-point
    controller, and the closed server (for its statistics)."""
    controller = (
        HoldController(Setpoints.uniform(n_turbines))
        if controller_name == "hold"
        else FreshController(n_turbines)
    )
    server = server_class(
        controller,
        n_turbines,
        bind="tcp://127.0.0.1:0",
        budget_s=budget_s,
        idle_timeout_s=600.0,
        poll_interval_s=0.05,
    )
    server.start()
    try:
        rtt = _run_client(client, server.endpoint, n_turbines, steps, warmup)
    finally:
        server.close()
    return rtt, server


def bench_rosco(n_turbines: int, controller_name: str, steps: int, warmup: int,
                lockstep: bool = False) -> np.ndarray:
    if lockstep:
        # the budget must cover a step's N connects; run --link rosco gives it its whole run
        rtt, server = _serve_and_time(LockstepRoscoServer, rosco_concurrent_client_process,
                                      n_turbines, controller_name, steps, warmup, budget_s=10.0)
        held = server.statistics().n_held
        if held:
            raise RuntimeError(f"{held} lockstep replies held: the budget was too short")
    else:
        rtt, server = _serve_and_time(RoscoServer, rosco_client_process, n_turbines,
                                      controller_name, steps, warmup)
    stats = server.statistics()
    if stats.n_rejected_total or stats.n_replies != (steps + warmup) * n_turbines:
        raise RuntimeError(f"unexpected server statistics: {stats}")
    if server.n_steps != steps + warmup:
        raise RuntimeError(f"{server.n_steps} complete steps, expected {steps + warmup}")
    return rtt


def bench_rosco_echo(calls: int, warmup: int) -> np.ndarray:
    context = zmq.Context()
    sock = context.socket(zmq.REP)
    sock.linger = 0
    port = sock.bind_to_random_port("tcp://127.0.0.1")

    def serve() -> None:
        poller = zmq.Poller()
        poller.register(sock, zmq.POLLIN)
        for _ in range(calls + warmup):
            if not poller.poll(10000):
                return
            sock.recv()
            sock.send(b"0,0,0,0,0,1,1,1\x00")

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        rtt = _run_client(rosco_echo_client, f"tcp://127.0.0.1:{port}", calls, warmup)
    finally:
        thread.join(15)
        sock.close()
        context.term()
    return rtt


def echo_client(endpoint: str, size: int, steps: int, warmup: int, conn: Any) -> None:
    """Child process of the bare pyzmq baseline."""
    context = zmq.Context()
    sock = context.socket(zmq.REQ)
    sock.linger = 0
    sock.rcvtimeo = 10000
    sock.connect(endpoint)
    payload = b"1" * size
    rtt = np.empty(steps + warmup)
    for k in range(steps + warmup):
        start = time.perf_counter()
        sock.send(payload)
        sock.recv()
        rtt[k] = time.perf_counter() - start
    sock.close()
    context.term()
    conn.send(rtt[warmup:])
    conn.close()


def _run_client(target: Any, *args: Any) -> np.ndarray:
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=target, args=(*args, child))
    proc.start()
    child.close()
    if not parent.poll(600):
        proc.kill()
        raise RuntimeError("benchmark client did not finish within 600 s")
    result = parent.recv()
    proc.join(30)
    return result


def bench_server(n_turbines: int, controller_name: str, steps: int, warmup: int) -> np.ndarray:
    rtt, server = _serve_and_time(LinkServer, client_process, n_turbines, controller_name,
                                  steps, warmup)
    stats = server.statistics()
    if stats.n_held or stats.n_rejected_total or stats.n_replies != steps + warmup:
        raise RuntimeError(f"unexpected server statistics: {stats}")
    return rtt


def bench_echo(
    size: int, reply_size: int, steps: int, warmup: int, n_turbines: int | None = None
) -> np.ndarray:
    """REP echo in a thread; the stand-in client (``n_turbines`` given) or a bare one."""
    context = zmq.Context()
    sock = context.socket(zmq.REP)
    sock.linger = 0
    port = sock.bind_to_random_port("tcp://127.0.0.1")
    reply = b"2" * reply_size
    if n_turbines is not None:
        reply = encode_reply(np.zeros((n_turbines, 2)))

    def serve() -> None:
        poller = zmq.Poller()
        poller.register(sock, zmq.POLLIN)
        for _ in range(steps + warmup):
            if not poller.poll(10000):
                return
            sock.recv()
            sock.send(reply)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    endpoint = f"tcp://127.0.0.1:{port}"
    try:
        if n_turbines is None:
            rtt = _run_client(echo_client, endpoint, size, steps, warmup)
        else:
            rtt = _run_client(client_process, endpoint, n_turbines, steps, warmup)
    finally:
        thread.join(15)
        sock.close()
        context.term()
    return rtt


def bench_codec(n_turbines: int) -> dict:
    rng = np.random.default_rng(3)
    with SowfaStandIn("inproc://none", n_turbines) as sowfa:
        request = sowfa.format_request(20000.25, _values(n_turbines, rng))
    wire = np.column_stack([rng.uniform(250, 290, n_turbines), np.zeros(n_turbines)])
    n = 2000
    decode = (
        min(timeit.repeat(lambda: decode_request(request, "2019", n_turbines), number=n, repeat=5))
        / n
    )
    encode = min(timeit.repeat(lambda: encode_reply(wire), number=n, repeat=5)) / n
    return {
        "decode_us": decode * 1e6,
        "encode_us": encode * 1e6,
        "reply_bytes": len(encode_reply(wire)),
    }


class _Following(FreshController):
    """New set-points every step (as the closed-loop controllers), run in the worker thread."""

    def update(self, time_s: float, measurements: Any) -> Setpoints:
        power = measurements.generator_power_W
        return Setpoints(yaw_deg=np.full(self.n, time_s % 25.0) + 0.0 * power[0],
                         pitch_deg=self._pitch)


_CPU_LAYOUT = "2019+direction"


def cpu_client_process(endpoint: str, n_turbines: int, steps: int, start_at: float) -> None:
    """Child process: a SOWFA stand-in making ``steps`` exchanges, from ``start_at`` on."""
    rng = np.random.default_rng(1)
    values = np.column_stack([_values(n_turbines, rng), rng.uniform(260.0, 280.0, n_turbines)])
    with SowfaStandIn(endpoint, n_turbines, _CPU_LAYOUT, timeout_s=60.0, **_COMPILED) as sowfa:
        time.sleep(max(0.0, start_at - time.time()))
        for k in range(steps):
            sowfa.exchange(0.5 * k, values)


def _cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def bench_cpu(n_turbines: int, jobs: int, steps: int, echo: bool) -> float:
    """CPU [s] of this process per exchange: ``jobs`` servers (or bare echoes) at once."""
    ctx = mp.get_context("spawn")
    folder = tempfile.TemporaryDirectory(prefix="link_cpu_")
    servers: list[Any] = []
    serve: list[Any] = []
    contexts: list[Any] = []
    endpoints = []
    reply = encode_reply(np.zeros((n_turbines, 2)))
    for j in range(jobs):
        if echo:
            context = zmq.Context()
            sock = context.socket(zmq.REP)
            sock.linger = 0
            endpoints.append(f"tcp://127.0.0.1:{sock.bind_to_random_port('tcp://127.0.0.1')}")
            contexts.append((context, sock))

            def loop(sock: Any = sock) -> None:
                poller = zmq.Poller()
                poller.register(sock, zmq.POLLIN)
                for _ in range(steps):
                    if not poller.poll(60000):
                        return
                    sock.recv_multipart(copy=False)
                    sock.send(reply)

            serve.append(loop)
        else:
            server = LinkServer(_Following(n_turbines), n_turbines, bind="tcp://127.0.0.1:0",
                                layout=_CPU_LAYOUT, budget_s=600.0, idle_timeout_s=600.0,
                                record=os.path.join(folder.name, f"link{j}.nc"),
                                flush_interval_s=5.0)
            servers.append(server)
            endpoints.append(server.endpoint)
            serve.append(server.serve_forever)
    start_at = time.time() + 8.0  # the clients' imports are done by then
    procs = [ctx.Process(target=cpu_client_process, args=(e, n_turbines, steps, start_at))
             for e in endpoints]
    for proc in procs:
        proc.start()
    threads = [threading.Thread(target=f, daemon=True) for f in serve]
    for thread in threads:
        thread.start()
    time.sleep(max(0.0, start_at - time.time()))
    cpu0 = _cpu_s()
    for proc in procs:
        proc.join(600)
    cpu = _cpu_s() - cpu0
    for server in servers:
        server.stop()
    for thread in threads:
        thread.join(30)
    for context, sock in contexts:
        sock.close()
        context.term()
    folder.cleanup()
    if any(proc.exitcode != 0 for proc in procs):
        raise RuntimeError("a CPU benchmark client failed")
    for server in servers:
        stats = server.statistics()
        if stats.n_replies != steps or stats.n_rejected_total or stats.n_controller_errors:
            raise RuntimeError(f"unexpected server statistics: {stats}")
    return cpu / (steps * jobs)


def _summary(rtt_s: np.ndarray) -> dict:
    us = np.asarray(rtt_s) * 1e6
    return {
        "n": us.size,
        "median_us": float(np.median(us)),
        "p99_us": float(np.percentile(us, 99)),
        "mean_us": float(us.mean()),
        "max_us": float(us.max()),
    }


CASES = (
    "bare pyzmq echo (transport floor)",
    "server, hold controller",
    "server, fresh setpoints each step",
    "bare pyzmq echo, stand-in client (floor of the server rows)",
)


ROSCO_CASES = (
    "ROSCO: bare pyzmq echo, connection per call (floor)",
    "ROSCO: server, hold controller",
    "ROSCO: server, fresh setpoints each step",
    "ROSCO: lockstep server, fresh setpoints, N concurrent calls (per step)",
)


def _run_case(case: str, n_turbines: int, steps: int, warmup: int) -> np.ndarray:
    if case == CASES[0]:
        reply_bytes = bench_codec(n_turbines)["reply_bytes"]
        return bench_echo(9900, reply_bytes, steps, warmup)
    if case == CASES[3]:
        return bench_echo(9900, 0, steps, warmup, n_turbines=n_turbines)
    if case in CASES:
        return bench_server(n_turbines, "hold" if case == CASES[1] else "fresh", steps, warmup)
    if case == ROSCO_CASES[0]:
        return bench_rosco_echo(steps * n_turbines, warmup * n_turbines)
    controller = "hold" if case == ROSCO_CASES[1] else "fresh"
    return bench_rosco(n_turbines, controller, steps, warmup, lockstep=case == ROSCO_CASES[3])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="timed exchanges per run")
    parser.add_argument("--warmup", type=int, default=300, help="untimed exchanges first")
    parser.add_argument(
        "--repeat",
        type=int,
        default=3,
        help="runs of every case, interleaved so that machine load hits all alike",
    )
    parser.add_argument("--turbines", type=int, nargs="+", default=[9, 100])
    parser.add_argument(
        "--rosco-steps",
        type=int,
        default=60,
        help="timed ROSCO steps per run (each one call per turbine; 0: skip ROSCO)",
    )
    parser.add_argument("--rosco-warmup", type=int, default=5, help="untimed ROSCO steps first")
    parser.add_argument("--sowfa", action=argparse.BooleanOptionalAction, default=True,
                        help="measure the SOWFA wire (default yes)")
    parser.add_argument("--sowfa-only", action="store_true",
                        help="SOWFA's server rows and floors only (no ROSCO rows)")
    parser.add_argument("--cpu-steps", type=int, default=0,
                        help="exchanges per server of the CPU-per-exchange rows (0: skip)")
    parser.add_argument("--cpu-jobs", type=int, default=4,
                        help="servers at once in the CPU rows (robustwf run: 4)")
    args = parser.parse_args()
    if args.sowfa_only:
        args.rosco_steps = 0
    cases = [(case, args.steps, args.warmup) for case in CASES] if args.sowfa else []
    if args.rosco_steps > 0 and RoscoServer is not None:
        rosco = ROSCO_CASES if LockstepRoscoServer is not None else ROSCO_CASES[:3]
        cases += [(case, args.rosco_steps, args.rosco_warmup) for case in rosco]

    print("# SOWFA and ROSCO link latency, loopback, client in a separate process\n")
    print(
        f"python {platform.python_version()}, pyzmq {zmq.__version__}, libzmq "
        f"{zmq.zmq_version()}, {platform.machine()}, {os.cpu_count()} CPUs; "
        f"load average before: {os.getloadavg()[0]:.2f}"
    )
    rtts: dict[tuple[int, str], list[np.ndarray]] = {}
    for _ in range(args.repeat):
        for n_t in args.turbines:
            for case, steps, warmup in cases:
                rtts.setdefault((n_t, case), []).append(_run_case(case, n_t, steps, warmup))
    print(
        f"load average after: {os.getloadavg()[0]:.2f}; {args.repeat} runs x {args.steps} "
        f"timed SOWFA exchanges per case (after {args.warmup} warm-up), x {args.rosco_steps} "
        f"ROSCO steps of one call per turbine (after {args.rosco_warmup}); ROSCO rows are "
        "per call, connect and close included\n"
    )
    print(
        "| turbines | case | median [µs] | p99 [µs] | mean [µs] | max [µs] | "
        "best run's median [µs] |"
    )
    print("|---:|---|---:|---:|---:|---:|---:|")
    for (n_t, case), runs in rtts.items():
        r = _summary(np.concatenate(runs))
        best = min(float(np.median(run)) * 1e6 for run in runs)
        print(
            f"| {n_t} | {case} | {r['median_us']:.0f} | {r['p99_us']:.0f} | "
            f"{r['mean_us']:.0f} | {r['max_us']:.0f} | {best:.0f} |"
        )
    if args.cpu_steps > 0:
        cpu: dict[tuple[int, bool], list[float]] = {}
        for _ in range(args.repeat):
            for n_t in args.turbines:
                for echo in (True, False):
                    cpu.setdefault((n_t, echo), []).append(
                        bench_cpu(n_t, args.cpu_jobs, args.cpu_steps, echo) * 1e6)
        print(f"\nCPU of the controller's process per exchange [µs] (user + system; "
              f"{args.cpu_jobs} at once, {args.cpu_steps} exchanges each, {args.repeat} runs; "
              f"load average now {os.getloadavg()[0]:.2f})\n")
        print("| turbines | case | per run [µs] | median [µs] |")
        print("|---:|---|---|---:|")
        for (n_t, echo), runs in cpu.items():
            case = ("bare pyzmq echo (floor)" if echo else
                    "server, recording, new set-points each step (robustwf run)")
            print(f"| {n_t} | {case} | {', '.join(f'{r:.0f}' for r in runs)} | "
                  f"{float(np.median(runs)):.0f} |")
    if not args.sowfa:
        return
    print("\n| turbines | decode_request [µs] | encode_reply [µs] | reply [bytes] |")
    print("|---:|---:|---:|---:|")
    for n_t in args.turbines:
        c = bench_codec(n_t)
        print(f"| {n_t} | {c['decode_us']:.1f} | {c['encode_us']:.1f} | {c['reply_bytes']} |")


if __name__ == "__main__":
    main()
