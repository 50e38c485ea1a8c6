"""The three ambient-state estimators on the same synthetic runs: bias, RMSE, convergence after
a step in U, calibration and cost per update.

Synthetic runs (acc2019 farm, the paper's calibrated surrogate, ``robustwf.estimation.
synthetic_series``): ``--duration`` s at ``--dt`` s; the true free-stream speed steps from
8 to 9 m/s at half time; the turbulence intensity is 0.06; the direction drifts as a
sinusoid ``272 + 1.5 sin(2 pi t / duration)`` deg. Every turbine's power carries white noise of
``--power-std`` W (the same for every turbine) and every turbine's direction estimate white
noise of 6 deg. Set-points: greedy (all 0) and yawed (25, 20, 0 deg per column). Each scenario is
run with ``--seeds`` seeds; every estimator sees the same series.

Estimators, as a controller would build them from the case (``make_estimator``), with:

* ``wind-direction``: defaults (random walk 0.1 deg/sqrt(s)); it estimates the direction only,
  U and I are the case's nominal values (not scored).
* ``ukf``: its noise model matched to the data, ``power_std_W = --power-std`` with equal
  weights (the case's 3/2/1 weights would tell it that upstream powers are less noisy than
  they are here), other settings default (random walk 0.02 m/s, 5e-4, 0.1 deg per sqrt(s);
  prior: the case's nominal state, 1 m/s, 0.03, 6 deg).
* ``batch``: the case's 300 s window and 3/2/1 weights, refit every ``--refit`` s (its
  estimate is held in between, and scored as held).

Metrics, per estimator and scenario, pooled over seeds:

* bias and RMSE of U, I and phi over the settled parts: the second half of each constant-U
  segment (``[T/4, T/2)`` and ``[3T/4, T)``);
* convergence time after the step: the first time after which ``|U_hat - U| < 0.1 m/s`` for
  the rest of the run (median over seeds), and the same for I with ``0.01``;
* 2-sigma coverage of U and I over the settled parts (fraction of steps with
  ``|error| < 2 std``; 0.95 for a calibrated Gaussian);
* cost: wall time per ``update`` call (median and mean over all calls; the batch's mean
  includes its refits) and per refit for the batch, measured on this machine.

Run (repository root)::

    python benchmarks/estimators.py                       # the defaults of RESULTS_estimators.md
    python benchmarks/estimators.py --seeds 2 --duration 600
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from datetime import UTC, datetime

import numpy as np

from robustwf.cases import load_case
from robustwf.conventions import angle_difference
from robustwf.estimation import make_estimator, synthetic_series

YAWS = {
    "greedy": np.zeros(9),
    "yawed": np.array([25.0, 25.0, 25.0, 20.0, 20.0, 20.0, 0.0, 0.0, 0.0]),
}
NAMES = ("wind-direction", "ukf", "batch")


def truth(t: np.ndarray, duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """True U [m/s], I [-], phi [deg] at times ``t`` [s]."""
    u = np.where(t < duration / 2, 8.0, 9.0)
    ti = np.full_like(t, 0.06)
    phi = 272.0 + 1.5 * np.sin(2 * np.pi * t / duration)
    return u, ti, phi


def build(name: str, case, args: argparse.Namespace):
    if name == "ukf":
        return make_estimator(name, case, power_std_W=args.power_std, weights=np.ones(9))
    if name == "batch":
        return make_estimator(name, case, refit_interval_s=args.refit)
    return make_estimator(name, case)


def run_one(name: str, case, ds, args: argparse.Namespace) -> dict:
    """Feed a series to a fresh estimator; return its estimates, stds and per-call times."""
    est = build(name, case, args)
    power, yaw = ds["power"].values, ds["yaw"].values
    directions = ds["wind_direction"].values
    times = ds["time"].values
    n = times.size
    mean = np.empty((n, 3))
    std = np.empty((n, 3))
    wall = np.empty(n)
    fits = []
    for k in range(n):
        start = time.perf_counter()
        e = est.update(float(times[k]), power[k], yaw[k], wind_directions_deg=directions[k])
        wall[k] = time.perf_counter() - start
        mean[k], std[k] = e.mean, e.std
        if name == "batch" and e.time_s == float(times[k]):
            fits.append(e.wall_s)
    return {"mean": mean, "std": std, "wall": wall, "fits": fits}


def settle_time(err: np.ndarray, t: np.ndarray, t_step: float, tol: float) -> float:
    """First time after ``t_step`` from which ``|err| < tol`` until the end [s after the step];
    NaN if never."""
    after = t >= t_step
    bad = after & (np.abs(err) >= tol)
    if not np.any(bad):
        return 0.0
    last_bad = np.flatnonzero(bad)[-1]
    if last_bad == t.size - 1:
        return float("nan")
    return float(t[last_bad + 1] - t_step)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--duration", type=float, default=1200.0, help="[s]")
    parser.add_argument("--dt", type=float, default=1.0, help="[s]")
    parser.add_argument("--power-std", type=float, default=1.0e5, help="[W]")
    parser.add_argument("--refit", type=float, default=10.0, help="batch refit interval [s]")
    parser.add_argument("--output", help="also write the Markdown report to this file")
    args = parser.parse_args(argv)

    case = load_case("acc2019")
    t = np.arange(0.0, args.duration, args.dt)
    u, ti, phi = truth(t, args.duration)
    T = args.duration
    settled = ((t >= T / 4) & (t < T / 2)) | (t >= 3 * T / 4)
    rows = []
    started = time.perf_counter()
    for scenario, yaw in YAWS.items():
        results = {name: [] for name in NAMES}
        for seed in range(args.seeds):
            rng = np.random.default_rng(seed)
            ds = synthetic_series(case, t, u, ti, phi, yaw, rng=rng, power_std_W=args.power_std,
                                  direction_std_deg=6.0)
            for name in NAMES:
                results[name].append(run_one(name, case, ds, args))
        for name in NAMES:
            runs = results[name]
            err = np.stack([np.column_stack([r["mean"][:, 0] - u, r["mean"][:, 1] - ti,
                                             angle_difference(r["mean"][:, 2], phi)])
                            for r in runs])  # (seed, time, 3)
            std = np.stack([r["std"] for r in runs])
            e_s, s_s = err[:, settled], std[:, settled]
            walls = np.concatenate([r["wall"] for r in runs])
            fits = [f for r in runs for f in r["fits"]]
            row = {
                "scenario": scenario, "estimator": name,
                "bias": e_s.reshape(-1, 3).mean(axis=0),
                "rmse": np.sqrt((e_s.reshape(-1, 3) ** 2).mean(axis=0)),
                "coverage": (np.abs(e_s) < 2 * s_s).reshape(-1, 3).mean(axis=0),
                "settle_u": statistics.median(
                    settle_time(err[i, :, 0], t, T / 2, 0.1) for i in range(len(runs))),
                "settle_i": statistics.median(
                    settle_time(err[i, :, 1], t, T / 2, 0.01) for i in range(len(runs))),
                "wall_median": float(np.median(walls)), "wall_mean": float(np.mean(walls)),
                "fit_mean": float(np.mean(fits)) if fits else float("nan"),
                "n_fits": len(fits) / len(runs),
            }
            rows.append(row)
    elapsed = time.perf_counter() - started
    report = render(rows, args, elapsed)
    print(report)
    if args.output:
        with open(args.output, "w") as fh:
            fh.write(report + "\n")
    return 0


def _fmt(value: float, spec: str) -> str:
    return "n/a" if not np.isfinite(value) else format(value, spec)


def render(rows: list[dict], args: argparse.Namespace, elapsed: float) -> str:
    load = " ".join(f"{v:.2f}" for v in os.getloadavg())
    lines = [
        (f"- date: {datetime.now(UTC):%Y-%m-%d %H:%M} UTC; nproc {os.cpu_count()}; "
         f"python {platform.python_version()}; numpy {np.__version__}"),
        (f"- settings: seeds {args.seeds}, duration {args.duration:g} s, dt {args.dt:g} s, "
         f"power noise {args.power_std:g} W, direction noise 6 deg, batch refit every "
         f"{args.refit:g} s"),
        f"- load average at the end (1, 5, 15 min): {load}; benchmark wall time {elapsed:.0f} s",
        "",
        ("Accuracy over the settled parts (bias / RMSE; U [m/s], I [-], phi [deg]), "
         "2-sigma coverage of U and I, and convergence after the U step (8 -> 9 m/s):"),
        "",
        ("| scenario | estimator | U bias | U RMSE | I bias | I RMSE | phi bias | phi RMSE | "
         "U cov. | I cov. | U settle [s] | I settle [s] |"),
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        only_phi = r["estimator"] == "wind-direction"
        na = "(n/a)"
        b, m, c = r["bias"], r["rmse"], r["coverage"]
        lines.append(
            f"| {r['scenario']} | {r['estimator']} | "
            + (f"{na} | {na} | {na} | {na} | " if only_phi else
               f"{b[0]:+.4f} | {m[0]:.4f} | {b[1]:+.4f} | {m[1]:.4f} | ")
            + f"{b[2]:+.3f} | {m[2]:.3f} | "
            + (f"{na} | {na} | {na} | {na} |" if only_phi else
               f"{c[0]:.2f} | {c[1]:.2f} | {_fmt(r['settle_u'], '.0f')} | "
               f"{_fmt(r['settle_i'], '.0f')} |"))
    lines += [
        "",
        "Cost per `update` call on this machine (wall clock; the batch's mean includes the "
        "refits):",
        "",
        "| scenario | estimator | median [ms] | mean [ms] | per refit [ms] | refits per run |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(f"| {r['scenario']} | {r['estimator']} | {1e3 * r['wall_median']:.3f} | "
                     f"{1e3 * r['wall_mean']:.3f} | {_fmt(1e3 * r['fit_mean'], '.2f')} | "
                     f"{r['n_fits']:.0f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
