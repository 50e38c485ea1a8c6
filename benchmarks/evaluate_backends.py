"""``robustwf evaluate`` with the NumPy sweep and with numba's, side by side (issue 17).

Two measurements, each in fresh processes, the backends ALTERNATELY in one loop:

1. phases in-process (CPU seconds by ``time.process_time`` and wall seconds): importing what
   ``robustwf evaluate`` imports (``robustwf.cli``, the command, ``robustwf.solver``,
   ``robustwf.cases``), loading the acc2019 case, the first evaluation (numba: its import,
   first-dispatch set-up and kernel cache load; NumPy: the sweep) and a second one;
2. the whole command ``robustwf evaluate --case acc2019 --json --backend B`` (wall, and CPU of
   the process), with the printed JSON of the two backends compared field by field.

Run::

    python benchmarks/evaluate_backends.py --runs 9
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CWD = tempfile.mkdtemp(prefix="evaluate-backends-")  # nothing importable there

PHASES = """\
import sys, time
def now():
    return time.process_time(), time.perf_counter()
t0 = now()
import numpy as np
from robustwf.cli import build_parser
from robustwf.commands import evaluate as _command
from robustwf.cases import load_case
from robustwf.solver import Controls, evaluate
t1 = now()
case = load_case("acc2019")
t2 = now()
controls = Controls(yaw=np.zeros(1), pitch=np.zeros(1))
evaluate(case.farm, case.inflow, controls, case.model, backend=sys.argv[1])
t3 = now()
evaluate(case.farm, case.inflow, controls, case.model, backend=sys.argv[1])
t4 = now()
ts = [t0, t1, t2, t3, t4]
print(" ".join(f"{b[0] - a[0]:.6f},{b[1] - a[1]:.6f}" for a, b in zip(ts, ts[1:])),
      "numba" in sys.modules)
"""

BACKENDS = ("numpy", "numba")
NAMES = ("imports", "load case", "first evaluate", "second evaluate")


def env() -> dict[str, str]:
    """The environment that imports this checkout's robustwf."""
    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT)
    return e


def cli() -> list[str]:
    """The ``robustwf`` console script beside this interpreter, else ``python -m robustwf``."""
    script = Path(sys.executable).with_name("robustwf")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "robustwf"]


def whole(backend: str) -> tuple[float, float, dict]:
    """Wall [s], CPU [s] and the printed JSON of one ``robustwf evaluate`` process."""
    with tempfile.TemporaryFile() as out:
        start = time.perf_counter()
        proc = subprocess.Popen(cli() + ["evaluate", "--case", "acc2019", "--json", "--backend",
                                         backend], env=env(), stdout=out, cwd=CWD)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - start
        if os.waitstatus_to_exitcode(status) != 0:
            raise RuntimeError(f"robustwf evaluate --backend {backend} failed")
        out.seek(0)
        return wall, usage.ru_utime + usage.ru_stime, json.loads(out.read())


def main() -> None:
    """Alternate the backends, print the two tables and the JSON comparison."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=9)
    args = parser.parse_args()
    phases = {b: [] for b in BACKENDS}
    procs = {b: [] for b in BACKENDS}
    outputs = {}
    loads = [os.getloadavg()[0]]
    for b in BACKENDS:  # untimed: numba's cache and the file cache warm
        whole(b)
    for _ in range(args.runs):
        for b in BACKENDS:
            text = subprocess.run([sys.executable, "-c", PHASES, b], env=env(), cwd=CWD,
                                  capture_output=True, text=True, check=True).stdout.split()
            phases[b].append(([tuple(map(float, t.split(","))) for t in text[:4]], text[4]))
            wall, cpu, outputs[b] = whole(b)
            procs[b].append((wall, cpu))
    loads.append(os.getloadavg()[0])
    print(f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} cores, "
          f"1-minute load {loads[0]:.2f} at the start, {loads[1]:.2f} at the end; {args.runs} "
          "runs per backend, alternately\n")
    print("| phase (in-process, fresh process) | backend | CPU median [ms] | wall median [ms] |")
    print("|---|---|---|---|")
    for i, name in enumerate(NAMES):
        for b in BACKENDS:
            cpu = statistics.median(p[0][i][0] for p in phases[b]) * 1e3
            wall = statistics.median(p[0][i][1] for p in phases[b]) * 1e3
            print(f"| {name} | {b} | {cpu:.1f} | {wall:.1f} |")
    for b in BACKENDS:
        print(f"\nnumba imported ({b}): {sorted({p[1] for p in phases[b]})}")
    print("\n| `robustwf evaluate --case acc2019 --json --backend B` | wall min [s] | median [s] "
          "| max [s] | CPU median [s] |")
    print("|---|---|---|---|---|")
    for b in BACKENDS:
        w = [p[0] for p in procs[b]]
        c = [p[1] for p in procs[b]]
        print(f"| {b} | {min(w):.3f} | {statistics.median(w):.3f} | {max(w):.3f} | "
              f"{statistics.median(c):.3f} |")
    a, n = outputs["numpy"], outputs["numba"]
    print(f"\nprinted JSON identical: {a == n}")
    for key in n:
        if isinstance(n[key], str):
            continue
        x, y = np.asarray(a[key], dtype=float), np.asarray(n[key], dtype=float)
        rel = float(np.max(np.abs(x - y) / np.maximum(np.abs(y), 1e-300)))
        print(f"  {key}: max relative difference {rel:.1e}")


if __name__ == "__main__":
    main()
