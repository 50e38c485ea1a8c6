"""Consistency of the UKF ambient-state estimator: NEES over Monte Carlo runs, with and without
the persistent-direction-error term, for precise and for the paper's 6 deg direction sensors.

Each run draws its initial truth from the filter's prior (8 m/s, 0.07, 270 deg; standard
deviations 0.5 m/s, 0.01, 3 deg) and drives it with the filter's own random walk (0.02 m/s,
5e-4, 0.1 deg per sqrt(s)); the measurements are the surrogate's powers of the acc2019 farm with
white noise (50 kW / sqrt(w_i), w_i the case's 3/2/1 weights) and every turbine's direction with
white noise of ``direction_std`` deg, at 1 s. Run ``r`` uses seed ``--seed + r`` (the tests of
tests/estimation/test_estimation_ukf.py use the same construction).

Reported per set-up: the pooled mean NEES (3 for a consistent filter), the fraction of steps
whose average NEES over the runs lies in the two-sided 99 % chi-square interval (0.99 for a
consistent filter), and the mean normalised squared error of each component (1 each).

Run (repository root)::

    python benchmarks/ukf_consistency.py                  # 192 runs x 50 steps (a few minutes)
    python benchmarks/ukf_consistency.py --runs 20 --steps 40
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy import stats

from robustwf.cases import load_case
from robustwf.conventions import angle_difference
from robustwf.estimation import UKFEstimator, UKFSettings, random_walk, synthetic_series

RANDOM_WALK = np.array([0.02, 5e-4, 0.1])  # [m/s, -, deg] per sqrt(s)
PRIOR = np.array([8.0, 0.07, 270.0])  # [m/s, -, deg]
PRIOR_STD = np.array([0.5, 0.01, 3.0])
POWER_STD_W = 5.0e4
SET_POINTS = {
    "greedy": np.zeros(9),
    "yawed": np.array([25.0, 25.0, 25.0, 20.0, 20.0, 20.0, 0.0, 0.0, 0.0]),
}


def nees_runs(case, yaw, n_runs, n_steps, seed, direction_std_deg, **options):
    """NEES (n_runs, n_steps) and normalised squared errors per component (n_runs, n_steps, 3)."""
    weights = np.asarray(case.sections["controller"]["estimator_weights"], dtype=float)
    nees = np.empty((n_runs, n_steps))
    parts = np.empty((n_runs, n_steps, 3))
    settings = UKFSettings(power_std_W=POWER_STD_W, initial_state=PRIOR, initial_std=PRIOR_STD,
                           random_walk_per_sqrt_s=RANDOM_WALK,
                           direction_std_deg=direction_std_deg, **options)
    for run in range(n_runs):
        rng = np.random.default_rng(seed + run)
        start = PRIOR + PRIOR_STD * rng.standard_normal(3)
        truth = np.column_stack([random_walk(rng, n_steps, start[j], RANDOM_WALK[j])
                                 for j in range(3)])
        ds = synthetic_series(case, np.arange(float(n_steps)), *truth.T, yaw, rng=rng,
                              power_std_W=POWER_STD_W / np.sqrt(weights),
                              direction_std_deg=direction_std_deg)
        est = UKFEstimator(case, settings)
        power, directions = ds["power"].values, ds["wind_direction"].values
        for k in range(n_steps):
            e = est.update(float(k), power[k], yaw, wind_directions_deg=directions[k])
            err = e.mean - truth[k]
            err[2] = angle_difference(e.mean[2], truth[k, 2])
            nees[run, k] = err @ np.linalg.solve(e.covariance, err)
            parts[run, k] = err**2 / np.diag(e.covariance)
    return nees, parts


def fraction_inside(nees: np.ndarray) -> float:
    """Fraction of steps whose run-averaged NEES lies in the two-sided 99 % interval."""
    n_runs = nees.shape[0]
    lo, hi = stats.chi2.ppf([0.005, 0.995], 3 * n_runs) / n_runs
    anees = nees.mean(axis=0)
    return float(np.mean((anees > lo) & (anees < hi)))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=192, help="Monte Carlo runs per set-up")
    parser.add_argument("--steps", type=int, default=50, help="steps of 1 s per run")
    parser.add_argument("--seed", type=int, default=10000, help="seed of the first run")
    args = parser.parse_args(argv)
    case = load_case("acc2019")
    lo, hi = stats.chi2.ppf([0.005, 0.995], 3 * args.runs) / args.runs
    print(f"{args.runs} runs x {args.steps} steps, seeds {args.seed}-{args.seed + args.runs - 1}; "
          f"99 % interval of the per-step average NEES: [{lo:.2f}, {hi:.2f}]\n")
    print("| sensors | set-points | persistent term | NEES | steps inside | U | I | phi "
          "| wall [s] |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    for direction_std, label in ((0.05, "0.05 deg"), (6.0, "6 deg")):
        for name, yaw in SET_POINTS.items():
            for persistent in (True, False):
                start = time.perf_counter()
                nees, parts = nees_runs(case, yaw, args.runs, args.steps, args.seed,
                                        direction_std, persistent_direction_error=persistent)
                u, i, phi = parts.mean(axis=(0, 1))
                print(f"| {label} | {name} | {'on' if persistent else 'off'} | "
                      f"{nees.mean():.2f} | {fraction_inside(nees):.2f} | {u:.2f} | {i:.2f} | "
                      f"{phi:.2f} | {time.perf_counter() - start:.0f} |", flush=True)


if __name__ == "__main__":
    main()
