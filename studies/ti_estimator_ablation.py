"""What each part of the advected batch estimator buys for the TI estimate on the emulator plant
(issue 15: "the TI estimate within +-3 points of the truth at >= 80 % of updates").

Runs the robust controller of a case (default ``acc2019_plant_calibrated``: the surrogate
calibrated to the plant, the advected estimator) in closed loop on the emulator for each seed
(``robustwf run CASE --seed S --controllers robust``; kept in ``--out``/runs and reused), then
replays the plant's recorded measurements (powers, set-points in force, direction readings)
through :class:`robustwf.estimation.batch.BatchEstimator` variants and fits at the controller's
updates (600, 1200, 1800 s). The set-points are the recorded run's, so every variant sees the
same plant; only the estimator differs:

- ``uniform, 300 s``: the paper's fit (one farm-wide speed and direction: the readings' fused
  window mean) with the case's surrogate and rotor grid;
- ``advected, 300 s``: each turbine's own advected inflow, the set-points' wake delays, the
  direction offset fitted with the readings as prior (:mod:`robustwf.estimation.advection`);
- ``advected, 600 s``: the same over the whole control period;
- ``advected, 600 s, true directions``: the plant's true local directions instead of the
  readings (what better direction sensors would give);
- ``advected, 600 s, TI prior``: the previous update's TI carried as a prior (random walk of
  0.02 per sqrt(hour), ``ti_drift_std``);
- ``advected, 600 s, own readings``: each turbine's direction from its own readings alone
  (``turbine_directions="own"``: its fixed offset kept, with its own reading error);
- ``advected, 600 s, own true directions``: each turbine's own true local direction (offset
  and all): the estimator's noise floor on this plant, what exact per-turbine direction sensors
  would give.

Usage::

    python studies/ti_estimator_ablation.py --seeds 10

writes ``ti_estimator_ablation.md`` and ``.csv`` into ``--out`` (the runs are kept in
``--runs``, default ``--out``/runs).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

UPDATES_S = (600.0, 1200.0, 1800.0)
TOLERANCE = 0.03
#: (label, estimator overrides, use the plant's true directions)
VARIANTS = (
    ("uniform, 300 s", {"inflow": "uniform", "fit_direction": False, "window_s": 300.0}, False),
    ("advected, 300 s", {"window_s": 300.0}, False),
    ("advected, 600 s", {"window_s": 600.0}, False),
    ("advected, 600 s, true directions", {"window_s": 600.0}, True),
    ("advected, 600 s, TI prior", {"window_s": 600.0, "ti_drift_std": 0.02}, False),
    ("advected, 600 s, own readings", {"window_s": 600.0, "turbine_directions": "own"}, False),
    ("advected, 600 s, own true directions", {"window_s": 600.0, "turbine_directions": "own"},
     True),
)


def plant_run(case: str, seed: int, runs: Path) -> Path:
    """The robust controller's plant record of ``seed`` (run once, then reused)."""
    path = runs / f"seed{seed}" / "robust_plant.nc"
    if not path.exists():
        subprocess.run([sys.executable, "-m", "robustwf", "run", case, "--seed", str(seed),
                        "--controllers", "robust", "--out", str(path.parent), "--no-figures"],
                       check=True, stdout=subprocess.DEVNULL)
    return path


def replay(case, path: Path, overrides: dict, true_directions: bool
           ) -> list[tuple[float, float]]:
    """The TI [-] a batch estimator with ``overrides`` returns at each update, with the
    standard deviation [-] its fit gives it."""
    import xarray as xr

    from robustwf.conventions import yaw_from_heading
    from robustwf.estimation import make_estimator

    with xr.open_dataset(path) as ds:
        t = ds.time.values
        yaw = yaw_from_heading(ds.heading_deg.values, case.wind_direction)
        pitch = ds.pitch_deg.values
        powers = ds.power_W.values
        readings = (ds.local_wind_direction if true_directions else ds.direction_reading).values
    est = make_estimator("batch", case, refit_interval_s=float("inf"), **overrides)
    out = []
    for k, tk in enumerate(t):
        est.update(tk, powers[k], yaw[k], pitch[k], wind_directions_deg=readings[k])
        if any(abs(tk - u) < 1e-6 for u in UPDATES_S):
            e = est.estimate()
            out.append((e.turbulence_intensity, float(np.sqrt(e.covariance[1, 1]))))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="acc2019_plant_calibrated")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--out", type=Path, default=Path("studies/results/ti-estimator-ablation"))
    parser.add_argument("--runs", type=Path, default=None,
                        help="where the recorded runs are kept and reused (default OUT/runs)")
    args = parser.parse_args()
    from robustwf.cases import load_case
    from robustwf.plant.registry import plant_settings_from_case

    start = time.perf_counter()
    case = load_case(args.case)
    truth = plant_settings_from_case(case.sections, "emulator")[0].turbulence_intensity
    ti = np.full((len(VARIANTS), args.seeds, len(UPDATES_S)), np.nan)
    sigma = np.full_like(ti, np.nan)
    for seed in range(args.seeds):
        path = plant_run(args.case, seed, args.runs or args.out / "runs")
        for v, (_, overrides, true_dirs) in enumerate(VARIANTS):
            ti[v, seed], sigma[v, seed] = np.array(replay(case, path, overrides, true_dirs)).T
        print(f"seed {seed}: " + ", ".join(
            f"{label}: {np.round(100 * ti[v, seed], 1).tolist()}"
            for v, (label, _, _) in enumerate(VARIANTS)), flush=True)
    within = np.abs(ti - truth) <= TOLERANCE + 1e-12
    lines = [
        "# What each part of the advected estimator buys for the TI estimate",
        "",
        f"`python studies/ti_estimator_ablation.py --case {args.case} --seeds {args.seeds}`: "
        f"the robust controller's closed-loop runs on the emulator (seeds 0-{args.seeds - 1}), "
        "their recorded measurements replayed through each estimator variant, fits at "
        f"{', '.join(f'{u:.0f}' for u in UPDATES_S)} s. Truth TI {truth:.2f}. Wall time "
        f"{time.perf_counter() - start:.0f} s.",
        "",
        "The last two columns split the fits by the TI standard deviation the fit itself "
        f"reports: those at most {100 * TOLERANCE:.0f} points (their share of all fits) and how "
        "many of them are within the tolerance.",
        "",
        "| estimator | within +-3 points | mean error [points] | within, per update "
        "| fits with sigma <= 3 points | within among them |",
        "|---|---|---|---|---|---|",
    ]
    for v, (label, _, _) in enumerate(VARIANTS):
        per_update = " / ".join(f"{f:.0%}" for f in within[v].mean(axis=0))
        sure = sigma[v] <= TOLERANCE
        among = f"{within[v][sure].mean():.0%}" if np.any(sure) else "-"
        lines.append(f"| {label} | {within[v].mean():.0%} | "
                     f"{100 * np.nanmean(ti[v] - truth):+.2f} | {per_update} | "
                     f"{sure.mean():.0%} | {among} |")
    args.out.mkdir(parents=True, exist_ok=True)
    text = "\n".join(lines) + "\n"
    (args.out / "ti_estimator_ablation.md").write_text(text)
    with open(args.out / "ti_estimator_ablation.csv", "w") as f:
        f.write("estimator,seed,update_s,turbulence_intensity,turbulence_intensity_std\n")
        for v, seed, u in np.ndindex(ti.shape):
            f.write(f"{VARIANTS[v][0].replace(',', ';')},{seed},{UPDATES_S[u]:.0f},"
                    f"{ti[v, seed, u]:.6f},{sigma[v, seed, u]:.6f}\n")
    print(text)


if __name__ == "__main__":
    main()
