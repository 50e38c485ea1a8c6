"""Recording a long run: server memory and the cost of one flush against the run length.

Run from the repository root::

    python benchmarks/recording.py [--exchanges 1000000] [--flush-every 10000] [--turbines 9]

Feeds ``--exchanges`` SOWFA requests (layout 2019, a greedy controller called inline) through
:meth:`robustwf.link.server.LinkServer.handle_request` with recording on, and appends the
pending rows to the file every ``--flush-every`` exchanges (the periodic writer thread does
the same every ``flush_interval_s``). Reports the process's peak resident memory
(``ru_maxrss``), the resident memory at a few points of the run, and the wall time of the
first and last flushes: with an appended recording both stay flat as the run grows. Prints a
Markdown report (paste into ``benchmarks/RESULTS_recording.md``).
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import h5netcdf
import numpy as np

from robustwf.link import LinkServer
from robustwf.link.controller import GreedyController
from robustwf.link.protocol import encode_request, get_layout


def _rss_mib() -> float:
    """Resident memory of this process now [MiB]."""
    with open("/proc/self/statm") as statm:
        pages = int(statm.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def _peak_rss_mib() -> float:
    """Peak resident memory of this process so far [MiB] (``ru_maxrss`` is in KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def run(n_exchanges: int, flush_every: int, n_turbines: int, folder: Path) -> dict:
    """Record ``n_exchanges`` exchanges; returns the measurements.

    Parameters
    ----------
    n_exchanges
        Requests to feed.
    flush_every
        Exchanges between flushes.
    n_turbines
        Farm size.
    folder
        Where the recording goes.

    Returns
    -------
    dict
        ``rss_mib`` (exchanges -> resident memory [MiB]), ``peak_rss_mib``, ``flush_s``
        (wall time of every flush [s]), ``file_mib``, ``n_recorded``, ``complete``,
        ``n_write_errors`` and ``n_rejected``.
    """
    rng = np.random.default_rng(0)
    path = folder / "recording.nc"
    server = LinkServer(
        GreedyController(n_turbines),
        n_turbines,
        bind="tcp://127.0.0.1:0",
        record=path,
        flush_interval_s=3600.0,
    )
    assert server.statistics().n_rejected_total == 0
    recorder = server.recorder
    assert recorder is not None
    # a few distinct payloads; the time field is rewritten per request
    shape = (n_turbines, get_layout("2019").n_inputs)
    bodies = [
        encode_request(0.0, rng.uniform(0.0, 1e6, shape)).split(" ", 1)[1] for _ in range(16)
    ]
    rss: dict[int, float] = {0: _rss_mib()}
    flush_s: list[float] = []
    marks = {n_exchanges * k // 10 for k in range(1, 11)}
    for k in range(1, n_exchanges + 1):
        frame = f"{0.5 * k:.6f} {bodies[k % 16]}".encode() + b"\x00"
        server.handle_request([frame])
        if k % flush_every == 0:
            start = time.perf_counter()
            recorder.flush()
            flush_s.append(time.perf_counter() - start)
        if k in marks:
            rss[k] = _rss_mib()
    stats = server.statistics()
    server.close()
    peak = _peak_rss_mib()  # before reading the file back, which loads it whole
    with h5netcdf.File(path, "r") as f:
        n_recorded = f.dimensions["step"].size
        complete = int(f.attrs["complete"])
    return {
        "rss_mib": rss,
        "peak_rss_mib": peak,
        "complete": complete,
        "flush_s": flush_s,
        "file_mib": path.stat().st_size / 2**20,
        "n_recorded": n_recorded,
        "n_write_errors": recorder.n_write_errors,
        "n_rejected": stats.n_rejected_total,
    }


def main() -> None:
    """Run the benchmark and print the report."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--exchanges", type=int, default=1_000_000)
    ap.add_argument("--flush-every", type=int, default=10_000)
    ap.add_argument("--turbines", type=int, default=9)
    args = ap.parse_args()
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        out = run(args.exchanges, args.flush_every, args.turbines, Path(tmp))
    wall = time.perf_counter() - start
    flush_ms = 1e3 * np.asarray(out["flush_s"])
    tenth = max(1, flush_ms.size // 10)
    print(f"## Recording {args.exchanges:,} exchanges ({datetime.now(UTC):%Y-%m-%d %H:%M} UTC)")
    print()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"{args.turbines} turbines, layout 2019, flush every {args.flush_every:,} exchanges; "
          f"wall time {wall:.0f} s")
    print()
    print("| exchanges | resident memory [MiB] |")
    print("|---:|---:|")
    for k, mib in out["rss_mib"].items():
        print(f"| {k:,} | {mib:.0f} |")
    print()
    print(f"Peak resident memory (ru_maxrss, before reading the file back): "
          f"**{out['peak_rss_mib']:.0f} MiB**; recorded {out['n_recorded']:,} exchanges "
          f"(complete = {out['complete']}), file {out['file_mib']:.0f} MiB, "
          f"{out['n_write_errors']} write errors, {out['n_rejected']} rejected requests.")
    print()
    print(f"Flush of {args.flush_every:,} rows [ms]: first {tenth} flushes median "
          f"{np.median(flush_ms[:tenth]):.1f} (max {flush_ms[:tenth].max():.1f}); last {tenth} "
          f"median {np.median(flush_ms[-tenth:]):.1f} (max {flush_ms[-tenth:].max():.1f}); "
          f"all {flush_ms.size} flushes median {np.median(flush_ms):.1f}.")
    print()
    print("| part of the run | median flush [ms] |")
    print("|---|---:|")
    for j, part in enumerate(np.array_split(flush_ms, 10)):
        print(f"| {10 * j}-{10 * (j + 1)} % | {np.median(part):.1f} |")


if __name__ == "__main__":
    main()
