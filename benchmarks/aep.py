"""AEP over a wind rose: robustwf against FLORIS 4.7's ``get_farm_AEP`` (issue 18, item 2).

Both sides compute the same AEP: robustwf's :func:`robustwf.aep.annual_energy` with
``model="floris-gauss"`` and FLORIS 4.7 configured like ``tests/conftest.FlorisOracle``
(``gauss`` velocity and deflection, ``crespo_hernandez`` turbulence, ``sosfs`` combination, GCH
extras off, 3 x 3 rotor grid, shear 0.12 with the hub as reference height, air density 1.225),
on the same :class:`floris.WindRose`. The script checks that the two AEPs agree to 1e-4 before
it times them.

Cases
-----
a. acc2019 layout (9 NREL 5-MW), a 12-sector x 4-speed rose (48 conditions);
b. acc2019 layout, a 72-direction x 20-speed rose (1440 conditions);
c. a 10 x 10 farm of IEA 15-MW turbines at 7 D, the 12 x 4 rose;
d. acc2019 layout, 12 sectors x 30 speeds 0.5 .. 29.5 m/s (windIO's default Weibull bins; the
   speeds below the power curve are calm conditions that robustwf does not solve).
e. acc2019 layout, a year of hourly samples binned to 5 deg x 1 m/s (FLORIS's ``TimeSeries``;
   robustwf solves each of the 1097 distinct samples of the 8760 once and skips the calm ones,
   the 498 samples at 0-2 m/s).

What is timed. FLORIS: ``fm.set(wind_data=rose)``, ``fm.run()``, ``fm.get_farm_AEP()`` on a
model whose layout is set. robustwf: ``annual_energy(farm, "floris-gauss", rose)`` from the
:class:`~robustwf.aep.WindRose`, input checks included. Medians of ``--repeat`` calls after one
warm-up call each, the two sides called alternately; wall and CPU time (``time.process_time``).

Run (from the repository root)::

    python benchmarks/aep.py              # writes benchmarks/RESULTS_aep.md
    python benchmarks/aep.py --no-write   # only prints
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import shlex
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from robustwf.aep import WindRose, annual_energy
from robustwf.cases import load_case
from robustwf.farm import Farm
from robustwf.turbine import nrel5mw
from robustwf.turbine_library import library_turbine

RESULTS = Path(__file__).with_name("RESULTS_aep.md")
GOAL = 30.0  # required speed-up of robustwf over FLORIS [-]


def rose_table(n_dir: int, speeds: np.ndarray, seed: int = 0):
    """A rose with a westerly prevailing sector and Weibull-like speeds (seeded)."""
    wd = np.arange(n_dir) * 360.0 / n_dir
    sector = 1.0 + 1.5 * np.exp(-0.5 * ((wd - 260.0) / 40.0) ** 2)
    weibull = (speeds / 9.0) ** 1.2 * np.exp(-((speeds / 9.0) ** 2.2))
    freq = np.outer(sector, weibull) * np.random.default_rng(seed).uniform(0.9, 1.1,
                                                                           (n_dir, speeds.size))
    ti = np.full(freq.shape, 0.07)
    return wd, speeds, ti, freq


def floris_model(farm: Farm, turbine_type: str):
    from floris import FlorisModel

    d = FlorisModel("defaults").core.as_dict()
    d["wake"]["model_strings"] = {"velocity_model": "gauss", "deflection_model": "gauss",
                                  "turbulence_model": "crespo_hernandez",
                                  "combination_model": "sosfs"}
    for key in ("enable_secondary_steering", "enable_yaw_added_recovery",
                "enable_transverse_velocities", "enable_active_wake_mixing"):
        d["wake"][key] = False
    d["solver"]["turbine_grid_points"] = 3
    fm = FlorisModel(d)
    fm.set(layout_x=farm.x, layout_y=farm.y, turbine_type=[turbine_type],
           reference_wind_height=farm.turbine.hub_height)
    return fm


def timed(fn) -> tuple[float, float]:
    """Wall time and CPU time (user + sys of this process) of one call [s]."""
    wall, cpu = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - wall, time.process_time() - cpu


def median_times(fns: dict, repeat: int) -> dict:
    """Median wall and CPU time [s] of each function, the functions called alternately (one
    warm-up call each), so that both sides see the same load."""
    for fn in fns.values():
        fn()
    times = {name: [] for name in fns}
    for _ in range(repeat):
        for name, fn in fns.items():
            times[name].append(timed(fn))
    return {name: tuple(statistics.median(t[i] for t in ts) for i in (0, 1))
            for name, ts in times.items()}


def hourly_series(n: int = 8760, seed: int = 0):
    """A year of hourly (direction, speed) samples binned to 5 deg x 1 m/s, TI 0.06 (seeded):
    FLORIS's ``TimeSeries`` and the same samples as a :class:`~robustwf.aep.WindRose` of equal
    weights."""
    from floris import TimeSeries

    rng = np.random.default_rng(seed)
    wd = np.mod(np.round(rng.normal(260.0, 60.0, n) / 5.0) * 5.0, 360.0)
    ws = np.round(rng.weibull(2.2, n) * 9.0)
    ti = np.full(n, 0.06)
    return TimeSeries(wd, ws, ti), WindRose(wd, ws, ti, np.ones(n), name="hourly")


def run_case(label: str, farm: Farm, turbine_type: str, table, repeat: int) -> dict:
    from floris import WindRose as FlorisRose

    fm = floris_model(farm, turbine_type)
    if isinstance(table, tuple) and len(table) == 2:
        f_rose, rose = table
    else:
        f_rose = FlorisRose(*table)
        rose = WindRose.from_floris(f_rose)

    def floris_aep() -> float:
        fm.set(wind_data=f_rose)
        fm.run()
        return fm.get_farm_AEP()

    def ours_aep() -> float:
        return annual_energy(farm, "floris-gauss", rose).aep

    ref, ours = floris_aep(), ours_aep()
    rel = abs(ours / ref - 1.0)
    if rel > 1e-4:
        raise SystemExit(f"{label}: AEP differs from FLORIS's by {rel:.2e} (> 1e-4)")
    t = median_times({"floris": floris_aep, "ours": ours_aep}, repeat)
    return {"label": label, "conditions": rose.n_conditions, "turbines": farm.n_turbines,
            "aep_GWh": ours / 1e9, "rel": rel, "floris": t["floris"][0], "ours": t["ours"][0],
            "ratio": t["floris"][0] / t["ours"][0], "floris_cpu": t["floris"][1],
            "ours_cpu": t["ours"][1], "cpu_ratio": t["floris"][1] / t["ours"][1]}


def fmt_time(seconds: float) -> str:
    return f"{seconds * 1e3:.2f} ms" if seconds >= 1e-3 else f"{seconds * 1e6:.1f} us"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="timed calls per side")
    parser.add_argument("--no-write", action="store_true", help="only print")
    parser.add_argument("--output", type=Path, default=RESULTS, help="results file")
    args = parser.parse_args(argv)
    import floris

    acc = load_case("acc2019").farm
    acc = Farm(acc.x, acc.y, nrel5mw())
    iea = library_turbine("iea_15mw")
    big = Farm.grid(10, 10, 7 * iea.rotor_diameter, 7 * iea.rotor_diameter, iea)
    small_rose = rose_table(12, np.array([6.0, 8.0, 10.0, 12.0]))
    large_rose = rose_table(72, np.arange(4.0, 24.0))
    full_rose = rose_table(12, np.arange(0.5, 30.0))  # windIO's default Weibull bins
    rows = [
        run_case("a. acc2019 (9 x NREL 5 MW), 12 x 4 rose", acc, "nrel_5MW", small_rose,
                 args.repeat),
        run_case("b. acc2019 (9 x NREL 5 MW), 72 x 20 rose", acc, "nrel_5MW", large_rose,
                 args.repeat),
        run_case("c. 10 x 10 IEA 15 MW at 7 D, 12 x 4 rose", big, "iea_15MW", small_rose,
                 args.repeat),
        run_case("d. acc2019 (9 x NREL 5 MW), 12 x 30 rose, 0.5-29.5 m/s", acc, "nrel_5MW",
                 full_rose, args.repeat),
        run_case("e. acc2019 (9 x NREL 5 MW), hourly time series, 5 deg x 1 m/s bins", acc,
                 "nrel_5MW", hourly_series(), args.repeat),
    ]
    given = shlex.join(sys.argv[1:] if argv is None else argv)
    command = f"python benchmarks/aep.py {given}".strip()
    load = " ".join(f"{v:.2f}" for v in os.getloadavg())
    lines = [
        "# AEP over a wind rose: robustwf against FLORIS 4.7",
        "",
        f"- date: {dt.datetime.now(dt.timezone.utc):%Y-%m-%d %H:%M} UTC",
        f"- nproc: {os.cpu_count()}",
        f"- cpu: {platform.processor() or platform.machine()}",
        f"- python: {platform.python_version()}",
        f"- numpy: {np.__version__}",
        f"- floris: {floris.__version__}",
        f"- load average at the end (1, 5, 15 min): {load}",
        f"- command: `{command}`",
        "",
        "Times are medians per AEP (all conditions of the rose) on the machine above, FLORIS and "
        "robustwf called alternately; wall time, and CPU time (user + sys of the process) that "
        "the other jobs on a shared machine disturb less. Ratio = FLORIS time / robustwf time. "
        "FLORIS: `set(wind_data)` + `run()` + `get_farm_AEP()`; robustwf: "
        "`annual_energy(farm, \"floris-gauss\", rose)`. The AEPs agree to the relative "
        "difference shown before anything is timed.",
        "",
        "| case | conditions | AEP [GWh] | rel. difference to FLORIS | FLORIS wall | robustwf wall "
        "| ratio (wall) | FLORIS CPU | robustwf CPU | ratio (CPU) | goal | met (wall, CPU)? |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|:---:|",
    ]
    for r in rows:
        met = ", ".join("yes" if r[k] >= GOAL else "no" for k in ("ratio", "cpu_ratio"))
        lines.append(f"| {r['label']} | {r['conditions']} | {r['aep_GWh']:.3f} | "
                     f"{r['rel']:.1e} | {fmt_time(r['floris'])} | {fmt_time(r['ours'])} | "
                     f"{r['ratio']:.1f}x | {fmt_time(r['floris_cpu'])} | "
                     f"{fmt_time(r['ours_cpu'])} | {r['cpu_ratio']:.1f}x | >= {GOAL:.0f}x | "
                     f"{met} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if not args.no_write:
        args.output.write_text(text + appended_sections(args.output))
    return 0


def appended_sections(path: Path) -> str:
    """The sections other scripts appended to the results file (from its first ``## ``
    heading on, e.g. ``benchmarks/lut.py``'s), kept when this script rewrites its own."""
    if not path.is_file():
        return ""
    old = path.read_text()
    start = old.find("\n## ")
    return "" if start < 0 else old[start:]


if __name__ == "__main__":
    sys.exit(main())
