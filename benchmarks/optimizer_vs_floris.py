"""Robust yaw optimisation: robustwf's fast solver against FLORIS 4.7's serial refine.

Both optimisers work on the same objective: robustwf with the ``floris-gauss`` formulation (FLORIS
4.7 gauss velocity and deflection, crespo_hernandez, sosfs; secondary steering, yaw-added
recovery and transverse velocities off) on FLORIS's nrel_5MW turbine (D = 125.88 m), its 3 x 3
rotor grid, shear 0.12 and reference height 90 m; FLORIS's ``YawOptimizationSR`` on a
``FlorisModel`` configured identically (deterministic) or on an ``UncertainFlorisModel`` with
``wd_std`` (robust). Every solution is then evaluated by FLORIS itself.

How ``UncertainFlorisModel`` discretises ``wd_std`` (floris/uncertain_floris_model.py): sample
points ``[-2, -1, 0, 1, 2] * wd_std`` with weights ``exp(-d**2 / (2 wd_std**2))`` normalised to
one -- exactly the 2019 tutorial's 5-point rule, which robustwf's
``wind_direction_scenarios(method="paper")`` reproduces. It holds the yaw misalignment fixed
across the sampled directions unless ``fix_yaw_to_nominal_direction=True`` (robustwf's
``yaw_frame="wind"`` and ``"heading"``), and it rounds wind direction to 1 deg, TI to 0.01 and
**yaw to 1 deg** before evaluating. So FLORIS's optimiser only ever sees integer yaw angles, and
evaluating robustwf's continuous solution with the default model rounds it too; the solutions are
therefore also evaluated with a model of yaw resolution 1e-3 deg.

Run (from the repository root)::

    python benchmarks/optimizer_vs_floris.py            # 9-turbine cases and the 10 x 10 farm
    python benchmarks/optimizer_vs_floris.py --skip-large
    python benchmarks/optimizer_vs_floris.py --floris-large-recorded 91.35,77809930

Timings are wall-clock on whatever machine runs this; robustwf's is the median of ``--repeats``
warm runs (the first call JIT-compiles the solver kernels and is excluded), FLORIS's the median
of ``--floris-repeats`` runs (one for the 10 x 10 farm).
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from dataclasses import dataclass

import numpy as np

from robustwf.farm import Farm
from robustwf.optimization import optimize_yaw, wind_direction_scenarios
from robustwf.solver import Inflow
from robustwf.turbine import nrel5mw

ACC2019_X = [868.0, 868.0, 868.0, 1500.0, 1500.0, 1500.0, 2132.0, 2132.0, 2132.0]
ACC2019_Y = [1120.8, 1500.0, 1879.2, 1120.8, 1500.0, 1879.2, 1120.8, 1500.0, 1879.2]


def floris_model(x, y, wind_direction: float, wind_speed: float, ti: float):
    """A FLORIS 4.7 ``FlorisModel`` configured like robustwf's ``floris-gauss``."""
    from floris import FlorisModel

    cfg = FlorisModel.get_defaults()
    cfg["logging"]["console"]["enable"] = False
    cfg["wake"]["model_strings"].update(
        velocity_model="gauss",
        deflection_model="gauss",
        turbulence_model="crespo_hernandez",
        combination_model="sosfs",
    )
    cfg["wake"]["enable_secondary_steering"] = False
    cfg["wake"]["enable_yaw_added_recovery"] = False
    cfg["wake"]["enable_transverse_velocities"] = False
    cfg["farm"].update(
        layout_x=list(map(float, x)), layout_y=list(map(float, y)), turbine_type=["nrel_5MW"]
    )
    cfg["flow_field"].update(
        wind_directions=[wind_direction],
        wind_speeds=[wind_speed],
        turbulence_intensities=[ti],
        wind_shear=0.12,
        reference_wind_height=-1,
        air_density=1.225,
    )
    return FlorisModel(cfg)


def uncertain(fmodel, wd_std: float, heading: bool, yaw_resolution: float = 1.0):
    from floris import UncertainFlorisModel

    return UncertainFlorisModel(
        fmodel, wd_std=wd_std, yaw_resolution=yaw_resolution, fix_yaw_to_nominal_direction=heading
    )


def floris_power(model, yaw: np.ndarray) -> float:
    """Farm power [W] (expected over the wind-direction samples for an uncertain model)."""
    model.set(yaw_angles=np.asarray(yaw, dtype=float)[None, :])
    model.run()
    return float(model.get_farm_power()[0])


def floris_sr(model, bounds: float) -> tuple[np.ndarray, float]:
    from floris.optimization.yaw_optimization.yaw_optimizer_sr import YawOptimizationSR

    start = time.perf_counter()
    df = YawOptimizationSR(model, minimum_yaw_angle=-bounds, maximum_yaw_angle=bounds).optimize(
        print_progress=False
    )
    wall = time.perf_counter() - start
    return np.asarray(df["yaw_angles_opt"].iloc[0], dtype=float), wall


@dataclass
class Row:
    case: str
    solver: str
    wall_s: float
    power_default: float
    power_fine: float
    predicted: float
    yaw: np.ndarray


def run_case(
    name: str,
    x,
    y,
    sigma: float,
    frame: str,
    repeats: int,
    floris_repeats: int,
    wd: float = 270.0,
    ws: float = 8.0,
    ti: float = 0.06,
    bounds: float = 25.0,
    recorded: tuple[float, float] | None = None,
) -> list[Row]:
    """FLORIS SR and robustwf on one case; ``recorded`` = (wall [s], power [W]) of an earlier
    FLORIS SR run replaces running it again (its yaw is then unknown)."""
    fmodel = floris_model(x, y, wd, ws, ti)
    heading = frame == "heading"
    if sigma > 0:
        opt_model = uncertain(fmodel, sigma, heading)
        eval_default = uncertain(fmodel, sigma, heading)
        eval_fine = uncertain(fmodel, sigma, heading, yaw_resolution=1e-3)
    else:
        opt_model = fmodel.copy()
        eval_default = fmodel.copy()
        eval_fine = fmodel.copy()
    if recorded is None:
        sr_runs = [floris_sr(opt_model, bounds) for _ in range(floris_repeats)]
        sr_yaw = sr_runs[0][0]
        sr_wall = statistics.median(w for _, w in sr_runs)
        sr_default = floris_power(eval_default, sr_yaw)
        sr_fine = floris_power(eval_fine, sr_yaw)
        sr_name = "FLORIS SR"
    else:
        sr_wall, sr_default = recorded
        sr_fine, sr_yaw, sr_name = sr_default, np.full(len(x), np.nan), "FLORIS SR (recorded)"

    farm = Farm(x, y, nrel5mw())
    inflow = Inflow(ws, wd, ti, air_density=1.225, shear_exponent=0.12, reference_height=90.0)
    scenarios = wind_direction_scenarios(inflow, sigma)
    optimize_yaw(farm, "floris-gauss", scenarios, bounds=(-bounds, bounds), yaw_frame=frame)
    results = [
        optimize_yaw(farm, "floris-gauss", scenarios, bounds=(-bounds, bounds), yaw_frame=frame)
        for _ in range(repeats)
    ]
    ours = results[0]
    ours_wall = statistics.median(r.wall_time for r in results)
    rows = [
        Row(
            name,
            sr_name,
            sr_wall,
            sr_default,
            sr_fine,
            float("nan"),
            sr_yaw,
        ),
        Row(
            name,
            "robustwf fast",
            ours_wall,
            floris_power(eval_default, ours.yaw),
            floris_power(eval_fine, ours.yaw),
            ours.expected_farm_power,
            ours.yaw,
        ),
    ]
    return rows


def report(rows: list[Row]) -> str:
    header = (
        "| case | solver | wall [s] | speed-up | P (FLORIS, yaw res. 1 deg) [MW] | "
        "vs SR [%] | P (FLORIS, yaw res. 1e-3 deg) [MW] | vs SR [%] | "
        "robustwf's own prediction [MW] |"
    )
    lines = [header, "|---|---|---|---|---|---|---|---|---|"]
    for i in range(0, len(rows), 2):
        sr, ours = rows[i], rows[i + 1]
        for r in (sr, ours):
            speed = sr.wall_s / r.wall_s
            d1 = 100 * (r.power_default / sr.power_default - 1)
            d2 = 100 * (r.power_fine / sr.power_fine - 1)
            pred = "" if np.isnan(r.predicted) else f"{r.predicted / 1e6:.6f}"
            lines.append(
                f"| {r.case} | {r.solver} | {r.wall_s:.4f} | {speed:.1f}x | "
                f"{r.power_default / 1e6:.6f} | {d1:+.4f} | {r.power_fine / 1e6:.6f} | "
                f"{d2:+.4f} | {pred} |"
            )
    lines.append("")
    for r in rows:
        if r.yaw.size <= 9:
            lines.append(f"- {r.case}, {r.solver}: yaw [deg] = {np.round(r.yaw, 2).tolist()}")
    return "\n".join(lines)


def robustwf_only(repeats: int) -> str:
    """Wall time of the other objectives, scenario sets and the SCP on the acc2019 case
    (bastankhah2016, paper parameters): what the closed-loop controller pays per update."""
    from robustwf.cases import load_case
    from robustwf.optimization import posterior_scenarios

    case = load_case("acc2019")
    wd = wind_direction_scenarios(case.inflow, 2.0)
    posterior = posterior_scenarios([8.0, 0.06, 270.0], np.diag([0.04, 1e-4, 4.0]))
    samples = posterior_scenarios(
        [8.0, 0.06, 270.0], np.diag([0.04, 1e-4, 4.0]), "samples", n_samples=64, rng=1
    )
    runs = [
        ("5-point wd, expected, fast", wd, "expected", "fast"),
        ("5-point wd, CVaR 0.8, fast", wd, "cvar", "fast"),
        ("5-point wd, worst, fast", wd, "worst", "fast"),
        ("5-point wd, expected, scp", wd, "expected", "scp"),
        ("5-point wd, CVaR 0.8, scp", wd, "cvar", "scp"),
        ("sigma points (U, I, phi), expected, fast", posterior, "expected", "fast"),
        ("64 samples (U, I, phi), CVaR 0.8, fast", samples, "cvar", "fast"),
    ]
    optimize_yaw(case.farm, case.model, wd)
    header = (
        "| problem | scenarios | objective value [MW] | gain in objective [%] | "
        "solver calls | candidates | wall [s] |"
    )
    lines = [header, "|---|---|---|---|---|---|---|"]
    for name, sc, objective, solver in runs:
        results = [
            optimize_yaw(case.farm, case.model, sc, objective, alpha=0.8, solver=solver)
            for _ in range(repeats)
        ]
        r = results[0]
        wall = statistics.median(x.wall_time for x in results)
        lines.append(
            f"| {name} | {sc.n_scenarios} | {r.objective_value / 1e6:.4f} | "
            f"{100 * r.objective_gain:+.2f} | {r.solver_calls} | {r.evaluations} | {wall:.4f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--floris-repeats", type=int, default=3)
    parser.add_argument("--skip-large", action="store_true", help="skip the 10 x 10 farm")
    parser.add_argument(
        "--floris-large-recorded",
        metavar="WALL_S,POWER_W",
        help="compare the 10 x 10 farm against an earlier FLORIS SR run (wall time and farm "
        "power) instead of running it again (it takes minutes)",
    )
    parser.add_argument(
        "--large-robust",
        action="store_true",
        help="also run the 10 x 10 farm with wd_std 2 deg (slow in FLORIS)",
    )
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore", FutureWarning)
    rows: list[Row] = []
    for sigma in (2.0, 0.0):
        rows += run_case(
            f"acc2019 9 WT, sigma {sigma:g}, frame wind",
            ACC2019_X,
            ACC2019_Y,
            sigma,
            "wind",
            args.repeats,
            args.floris_repeats,
        )
    rows += run_case(
        "acc2019 9 WT, sigma 2, frame heading",
        ACC2019_X,
        ACC2019_Y,
        2.0,
        "heading",
        args.repeats,
        args.floris_repeats,
    )
    if not args.skip_large:
        d = nrel5mw().rotor_diameter
        grid = Farm.grid(10, 10, 5 * d, 5 * d)
        recorded = None
        if args.floris_large_recorded is not None:
            recorded = tuple(float(v) for v in args.floris_large_recorded.split(","))
        rows += run_case(
            "10 x 10, 5D, sigma 0",
            grid.x,
            grid.y,
            0.0,
            "wind",
            max(1, args.repeats // 3),
            1,
            recorded=recorded,
        )
        if args.large_robust:
            rows += run_case("10 x 10, 5D, sigma 2, frame wind", grid.x, grid.y, 2.0, "wind", 1, 1)
    print(report(rows))
    print()
    print(robustwf_only(max(1, args.repeats // 2)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
