"""Wake-steering lookup table: robustwf against FLORIS 4.7's ``YawOptimizationSR`` (issue 18,
item 3).

Both sides optimise the yaw of the acc2019 layout (9 NREL 5-MW, FLORIS's D = 125.88 m) at every
node of the same grid of wind directions x speeds (TI 0.06): FLORIS 4.7's serial refine
(``YawOptimizationSR``, its defaults: ``Ny_passes=[5, 4]``, downstream turbines excluded) on a
``FlorisModel`` configured like ``tests/conftest.FlorisOracle`` (``floris-gauss``), and
robustwf's :func:`robustwf.lut.build_table` with ``model="floris-gauss"``:

- ``serial-refine (5, 4)``: robustwf's batched serial refine with FLORIS's passes (its
  default);
- ``serial-refine (5, 5, 5)``: a third, finer pass;
- ``fast``: the fast solver of ``robustwf optimize``, one problem per node.

Every table is scored by FLORIS itself: the AEP over a rose on the grid's nodes (direction
weights peaked at 260 deg, Weibull-like speed weights) with the table's yaw, against the AEP at
zero yaw; the gain is ``AEP_yaw / AEP_0 - 1``. Goals: robustwf's gain at least FLORIS's minus
0.05 percentage points, and its wall time at least 30 times shorter. Wall times after a
warm-up of both codes on one node: FLORIS and the fast solver one run each, the serial refines
the median of ``--repeat`` runs (the machine is shared: see the load average).

Run (from the repository root)::

    python benchmarks/lut.py                      # appends to benchmarks/RESULTS_aep.md
    python benchmarks/lut.py --no-write --step 10 # a coarser grid, only printed
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from aep import RESULTS, floris_model, rose_table  # noqa: E402

from robustwf.cases import load_case  # noqa: E402
from robustwf.farm import Farm  # noqa: E402
from robustwf.lut import build_table  # noqa: E402
from robustwf.turbine import nrel5mw  # noqa: E402

GAIN_MARGIN = 0.05  # percentage points robustwf may fall short of FLORIS's gain
SPEED_GOAL = 30.0


def floris_sr(fm, wd: np.ndarray, ws: np.ndarray) -> tuple[np.ndarray, float]:
    """FLORIS's serial-refine yaw (D*U, T) on the grid and its wall time [s]."""
    from floris.optimization.yaw_optimization.yaw_optimizer_sr import YawOptimizationSR

    g_wd, g_ws = np.meshgrid(wd, ws, indexing="ij")
    fm.set(wind_directions=g_wd.ravel(), wind_speeds=g_ws.ravel(),
           turbulence_intensities=np.full(g_wd.size, 0.06))
    start = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        opt = YawOptimizationSR(fm, minimum_yaw_angle=-25.0, maximum_yaw_angle=25.0)
        df = opt.optimize()
    return np.vstack(df.yaw_angles_opt.values), time.perf_counter() - start


def floris_gain(fm, wd, ws, freq, yaw) -> float:
    """AEP gain [-] of ``yaw`` (D*U, T) over zero yaw, computed by FLORIS."""
    from floris import WindRose

    fm.set(wind_data=WindRose(wd, ws, 0.06, freq, compute_zero_freq_occurrence=True))
    fm.set(yaw_angles=np.zeros_like(yaw))
    fm.run()
    base = fm.get_farm_AEP()
    fm.set(yaw_angles=yaw)
    fm.run()
    return fm.get_farm_AEP() / base - 1.0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--step", type=float, default=5.0, help="direction step [deg]")
    parser.add_argument("--speeds", default="8,10", help="grid speeds [m/s], comma-separated")
    parser.add_argument("--repeat", type=int, default=3,
                        help="runs of each serial refine, the median reported (default 3)")
    parser.add_argument("--no-write", action="store_true", help="only print")
    parser.add_argument("--output", type=Path, default=RESULTS, help="results file (appended)")
    args = parser.parse_args(argv)
    acc = load_case("acc2019").farm
    farm = Farm(acc.x, acc.y, nrel5mw(), name="acc2019")
    wd = np.arange(0.0, 360.0, args.step)
    ws = np.array([float(v) for v in args.speeds.split(",")])
    _, _, _, freq = rose_table(wd.size, ws)
    fm = floris_model(farm, "nrel_5MW")
    floris_sr(fm, np.array([270.0]), ws[:1])
    build_table(farm, "floris-gauss", [270.0], ws[:1], 0.06, method="serial-refine")
    build_table(farm, "floris-gauss", [270.0], ws[:1], 0.06, method="fast")
    yaw_f, t_f = floris_sr(fm, wd, ws)
    rows = [("FLORIS 4.7 YawOptimizationSR [5, 4]", t_f, floris_gain(fm, wd, ws, freq, yaw_f))]
    for label, method, options in [
        ("robustwf serial-refine (5, 4), default", "serial-refine", None),
        ("robustwf serial-refine (5, 5, 5)", "serial-refine", {"passes": (5, 5, 5)}),
        ("robustwf fast", "fast", None),
    ]:
        walls = []
        for _ in range(1 if method == "fast" else args.repeat):
            start = time.perf_counter()
            table = build_table(farm, "floris-gauss", wd, ws, 0.06, method=method,
                                options=options)
            walls.append(time.perf_counter() - start)
        wall = float(np.median(walls))
        yaw = table.values[:, :, 0, :].reshape(-1, farm.n_turbines)
        rows.append((label, wall, floris_gain(fm, wd, ws, freq, yaw)))
    g_f = rows[0][2]
    load = " ".join(f"{v:.2f}" for v in os.getloadavg())
    given = " ".join(sys.argv[1:] if argv is None else argv)
    lines = [
        "",
        "## Wake-steering lookup table: robustwf against FLORIS 4.7's YawOptimizationSR",
        "",
        f"- command: `{f'python benchmarks/lut.py {given}'.strip()}`",
        f"- grid: {wd.size} directions ({args.step:g} deg) x speeds {ws.tolist()} m/s x TI 0.06 "
        f"= {wd.size * ws.size} nodes; acc2019 layout, 9 x NREL 5 MW, floris-gauss",
        f"- load average at the end (1, 5, 15 min): {load}",
        "",
        "AEP gains are computed by FLORIS for every table (rose on the grid's nodes); ratio = "
        "FLORIS wall time / robustwf wall time (FLORIS and fast: one run; serial refines: "
        f"median of {args.repeat}). Goals: gain >= FLORIS's - "
        f"{GAIN_MARGIN} points, ratio >= {SPEED_GOAL:.0f}x.",
        "",
        "| optimiser | wall time | AEP gain | ratio | gain goal met? | speed goal met? |",
        "|---|---:|---:|---:|:---:|:---:|",
    ]
    for i, (label, wall, gain) in enumerate(rows):
        ratio = t_f / wall
        gain_ok = "" if i == 0 else ("yes" if 100 * gain >= 100 * g_f - GAIN_MARGIN else "no")
        speed_ok = "" if i == 0 else ("yes" if ratio >= SPEED_GOAL else "no")
        lines.append(f"| {label} | {wall:.2f} s | {100 * gain:.3f} % | {ratio:.1f}x | "
                     f"{gain_ok} | {speed_ok} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if not args.no_write:
        with args.output.open("a") as fh:
            fh.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
