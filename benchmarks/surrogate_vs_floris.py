"""Speed of the surrogate against FLORIS 4.7 on the same problems (project issue 2).

The benchmark runs for every registered formulation that names a FLORIS peer
(``Formulation.floris_peer``; today ``floris-gauss`` and ``floris-gch``, FLORIS's Gauss-Curl
hybrid with secondary steering, yaw-added recovery and transverse velocities on), or for those
named with ``--model``. Both sides solve the same steady-state
problem: the robustwf formulation and a FLORIS 4.7 ``FlorisModel`` whose ``wake`` section is the
peer's (for ``floris-gauss``: ``gauss`` velocity and deflection, ``crespo_hernandez``
turbulence and ``sosfs`` combination; secondary steering, yaw-added recovery, transverse
velocities and active wake mixing off), FLORIS's nrel_5MW turbine (D = 125.88 m for both), its
3 x 3 rotor grid, shear 0.12, reference height = hub height, air density 1.225. The benchmark
checks that they give the same turbine powers before it times them.

Cases
-----
a. one evaluation of the acc2019 layout (9 turbines), 8 m/s, 270 deg, TI 0.06;
b. 1000 scenarios in one batch: wind directions uniform in 260-280 deg, yaw uniform in +-25 deg
   per turbine (seeded), same layout and inflow; compared per scenario;
c. one evaluation of a 10 x 10 grid at 5 D spacing (100 turbines), 8 m/s, 270 deg, TI 0.06.

What is timed. FLORIS: ``fm.set(yaw_angles=...)``, ``fm.run()`` and ``fm.get_turbine_powers()``
on a model whose layout and inflow are already set -- what a yaw optimiser pays per new
set-point (``set`` rebuilds FLORIS's core; ``run()`` alone is reported too). robustwf:
``evaluate(farm, inflow, Controls(yaw), model=...).power``, input checks included. Each call is
repeated with :func:`timeit.Timer.repeat` (``number`` from ``autorange``, ``--repeat`` times) and
the median per-call time is reported. robustwf runs first once to load its compiled kernels.

Run (from the repository root)::

    python benchmarks/surrogate_vs_floris.py              # writes benchmarks/RESULTS_surrogate.md
    python benchmarks/surrogate_vs_floris.py --no-write   # only prints
    python benchmarks/surrogate_vs_floris.py --model floris-gch --output benchmarks/RESULTS_gch.md
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import shlex
import statistics
import sys
import timeit
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from robustwf.cases import load_case
from robustwf.farm import Farm
from robustwf.solver import Controls, Inflow, evaluate
from robustwf.turbine import nrel5mw
from robustwf.wake.registry import formulations

RESULTS = Path(__file__).with_name("RESULTS_surrogate.md")
GOALS = {"a": 30.0, "b": 3.0, "c": 5.0}  # required speed-up of robustwf over FLORIS [-]


def floris_model(peer):
    """A FLORIS 4.7 model whose ``wake`` section is a formulation's ``floris_peer``."""
    from floris import FlorisModel

    d = FlorisModel("defaults").core.as_dict()
    d["logging"]["console"]["enable"] = False
    for key, value in peer.items():
        d["wake"][key] = dict(value) if hasattr(value, "keys") else value
    return FlorisModel(d)


@dataclass
class Case:
    key: str
    title: str
    farm: Farm
    wind_direction: np.ndarray  # (S,) [deg]
    yaw: np.ndarray  # (S, T) [deg]
    wind_speed: float = 8.0
    ti: float = 0.06

    @property
    def n_scenarios(self) -> int:
        return int(self.wind_direction.size)


def cases() -> list[Case]:
    turbine = nrel5mw()  # D = 125.88 m on both sides: the same problem
    acc = load_case("acc2019").farm
    nine = Farm(acc.x, acc.y, turbine, name="acc2019")
    rng = np.random.default_rng(2019)
    n_s = 1000
    d = turbine.rotor_diameter
    return [
        Case("a", "9 turbines (acc2019 layout), 1 scenario", nine, np.array([270.0]),
             np.zeros((1, 9))),
        Case("b", "9 turbines, 1000 scenarios in one batch", nine,
             rng.uniform(260.0, 280.0, n_s), rng.uniform(-25.0, 25.0, (n_s, 9))),
        Case("c", "100 turbines (10 x 10, 5 D), 1 scenario", Farm.grid(10, 10, 5 * d, 5 * d,
                                                                        turbine),
             np.array([270.0]), np.zeros((1, 100))),
    ]


def median_time(fn: Callable[[], object], repeat: int) -> float:
    """Median wall-clock time of one call [s]."""
    timer = timeit.Timer(fn)
    number, _ = timer.autorange()
    return statistics.median(t / number for t in timer.repeat(repeat=repeat, number=number))


@dataclass
class Timing:
    case: Case
    floris: float  # set + run + get powers [s per call]
    floris_run: float  # run() only [s per call]
    ours: float  # the formulation with the FLORIS peer [s per call]
    ours_b16: float  # bastankhah2016 [s per call]
    max_rel_diff: float  # powers, the formulation vs FLORIS [-]
    name: str = "floris-gauss"  # the formulation

    @property
    def ratio(self) -> float:
        return self.floris / self.ours

    @property
    def met(self) -> bool:
        return self.ratio >= GOALS[self.case.key]


def time_case(case: Case, fm, repeat: int, name: str = "floris-gauss") -> Timing:
    n_s = case.n_scenarios
    inflow = Inflow(np.full(n_s, case.wind_speed), case.wind_direction, np.full(n_s, case.ti))
    controls = Controls(case.yaw)

    def ours() -> np.ndarray:
        return evaluate(case.farm, inflow, controls, model=name).power

    def ours_b16() -> np.ndarray:
        return evaluate(case.farm, inflow, controls, model="bastankhah2016").power

    ours()  # load the compiled kernels before anything is timed
    ours_b16()
    fm.set(layout_x=case.farm.x, layout_y=case.farm.y, wind_speeds=np.full(n_s, case.wind_speed),
           wind_directions=case.wind_direction, turbulence_intensities=np.full(n_s, case.ti),
           yaw_angles=case.yaw)

    def floris() -> np.ndarray:
        fm.set(yaw_angles=case.yaw)
        fm.run()
        return fm.get_turbine_powers()

    ref = floris()
    mine = ours()
    max_rel = float(np.max(np.abs(mine - ref) / np.maximum(np.abs(ref), 1.0)))
    return Timing(case, floris=median_time(floris, repeat), floris_run=median_time(fm.run, repeat),
                  ours=median_time(ours, repeat), ours_b16=median_time(ours_b16, repeat),
                  max_rel_diff=max_rel, name=name)


def fmt(seconds: float) -> str:
    if seconds >= 1.0:
        return f"{seconds:.2f} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds * 1e6:.1f} us"


def machine() -> dict[str, str]:
    from importlib.metadata import version

    import numba
    import numexpr

    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "date": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "nproc": str(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                     else os.cpu_count()),
        "cpu": cpu,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "floris": version("floris"),
        "numexpr threads (FLORIS)": str(numexpr.get_num_threads()),
        "load average at the end (1, 5, 15 min)": _loadavg(),
    }


def _loadavg() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "unknown"


def report(timings: list[Timing], info: dict[str, str], command: str) -> str:
    lines = ["# Surrogate speed: robustwf against FLORIS 4.7", ""]
    lines += [f"- {k}: {v}" for k, v in info.items()]
    lines += [f"- command: `{command}`", ""]
    names = list(dict.fromkeys(t.name for t in timings))
    for name in names:
        if len(names) > 1:
            lines += [f"## {name}", ""]
        lines += section([t for t in timings if t.name == name], name)
    return "\n".join(lines) + "\n"


def section(timings: list[Timing], name: str) -> list[str]:
    lines = ["Times are medians per call (per scenario for b) on the machine above; ratio = "
             "FLORIS time / robustwf time. FLORIS: `set(yaw_angles)` + `run()` + "
             f"`get_turbine_powers()`; robustwf: `evaluate(..., model=\"{name}\")`. "
             "Both are configured identically (see the script's docstring).", ""]
    lines += ["| case | FLORIS time | robustwf time | ratio | goal | met? |",
              "|---|---:|---:|---:|---:|:---:|"]
    for t in timings:
        per = t.case.n_scenarios
        unit = " / scenario" if per > 1 else ""
        lines.append(f"| {t.case.key}. {t.case.title} | {fmt(t.floris / per)}{unit} | "
                     f"{fmt(t.ours / per)}{unit} | {t.ratio:.1f}x | "
                     f">= {GOALS[t.case.key]:.0f}x | {'yes' if t.met else 'no'} |")
    conservative = all(t.floris_run / t.ours >= GOALS[t.case.key] for t in timings)
    lines += ["", "Against FLORIS's `run()` alone (its model already set up, the most favourable "
              f"measure for FLORIS) every goal is met too: {'yes' if conservative else 'no'}."]
    lines += ["", "Other timings, same runs:", "",
              "| case | FLORIS `run()` only | ratio to it | robustwf bastankhah2016 | "
              f"max rel. power difference, {name} vs FLORIS |",
              "|---|---:|---:|---:|---:|"]
    for t in timings:
        per = t.case.n_scenarios
        lines.append(f"| {t.case.key} | {fmt(t.floris_run / per)} | "
                     f"{t.floris_run / t.ours:.1f}x | {fmt(t.ours_b16 / per)} | "
                     f"{t.max_rel_diff:.1e} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="timeit repeats per measurement")
    parser.add_argument("--no-write", action="store_true", help="do not write the results file")
    parser.add_argument("--output", type=Path, default=RESULTS, help="results file to write")
    parser.add_argument("--model", action="append", default=None,
                        help="only this formulation (repeatable; default: every FLORIS peer)")
    args = parser.parse_args(argv)
    command = " ".join(["python", "benchmarks/surrogate_vs_floris.py",
                        *map(shlex.quote, sys.argv[1:] if argv is None else argv)])

    timings = []
    for formulation in formulations():
        if formulation.floris_peer is None or (args.model and formulation.name not in args.model):
            continue
        fm = floris_model(formulation.floris_peer)
        for case in cases():
            t = time_case(case, fm, args.repeat, formulation.name)
            print(f"case {case.key}: max rel. power difference {formulation.name} vs FLORIS "
                  f"{t.max_rel_diff:.1e}", file=sys.stderr)
            timings.append(t)
    text = report(timings, machine(), command)
    print(text)
    if not args.no_write:
        args.output.write_text(text)
    return 0 if all(t.max_rel_diff < 1e-4 for t in timings) else 1


if __name__ == "__main__":
    raise SystemExit(main())
