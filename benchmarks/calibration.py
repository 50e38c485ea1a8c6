"""Calibration speed: the full calibration set, and the batched population call against a loop.

Run from the repository root::

    python benchmarks/calibration.py [--data data/hifi/calibration_rans.nc] [--repeat 3]

Prints a Markdown report (paste into ``benchmarks/RESULTS_calibration.md``). CPU time is
``time.process_time()`` of this process (numba runs in it; no worker processes).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from robustwf.calibration import CALIBRATED_NAMES, SliceProblem, calibrate
from robustwf.datafiles import data_path
from robustwf.hifi.schema import SLICES, load
from robustwf.wake.models import get_model, param_vector
from robustwf.wake.params import PAPER_BOUNDS, parameter_set


def _population(n: int, rng: np.random.Generator) -> np.ndarray:
    base = param_vector(parameter_set("bastankhah2016", "florisse_m"))
    pop = np.tile(base, (n, 1))
    for j, name in enumerate(CALIBRATED_NAMES):
        lo, hi = PAPER_BOUNDS[name]
        pop[:, j] = rng.uniform(lo, hi, n)
    return pop


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", type=Path, default=data_path("hifi/calibration_rans.nc"))
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    ds = load(args.data, SLICES)
    problem = SliceProblem.from_dataset(ds)
    model = get_model("bastankhah2016")
    rng = np.random.default_rng(0)
    pop = _population(12 * len(CALIBRATED_NAMES), rng)
    problem.predict(model, pop[:2])  # compile / warm up
    batched, looped = [], []
    for _ in range(args.repeat):
        c0 = time.process_time()
        problem.predict(model, pop)
        batched.append(time.process_time() - c0)
        c0 = time.process_time()
        for row in pop:
            problem.predict(model, row[None])
        looped.append(time.process_time() - c0)
    runs = []
    for seed in range(args.repeat):
        r = calibrate(problem, CALIBRATED_NAMES, model, initial="florisse_m", seed=seed)
        runs.append(r)
    load_avg = os.getloadavg()
    print("# Calibration speed\n")
    print(f"- date: {datetime.now(UTC).strftime('%Y-%m-%d %H:%M UTC')}")
    print(f"- machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load average {load_avg[0]:.1f} (shared with other jobs)")
    print(f"- data: {args.data} ({problem.n_cases} cases x {problem.n_points} points, "
          f"source: {ds.attrs.get('source')})\n")
    print("## One generation: a population of "
          f"{pop.shape[0]} parameter sets over every case\n")
    print(f"| evaluation | CPU [s] (best of {args.repeat}) |")
    print("|---|---:|")
    print(f"| one batched call (population x cases scenarios) | {min(batched):.3f} |")
    print(f"| one call per parameter set | {min(looped):.3f} |")
    print(f"| speed-up | {min(looped) / min(batched):.1f}x |\n")
    print("## Full calibration (differential evolution + least-squares polish)\n")
    print("| seed | generations | parameter sets | batched calls | CPU [s] | wall [s] | "
          "RMSE [m/s] |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for seed, r in enumerate(runs):
        print(f"| {seed} | {r.generations} | {r.n_parameter_sets} | {r.n_batched_calls} | "
              f"{r.cpu_time:.1f} | {r.wall_time:.1f} | {r.rmse:.4f} |")
    print("\nFitted parameters (seed 0 ... n): " + "; ".join(
        ", ".join(f"{n}={v:.4g}" for n, v in zip(r.names, r.x, strict=False)) for r in runs))


if __name__ == "__main__":
    main()
