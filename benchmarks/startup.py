"""What a user waits for: whole-process wall times of the ``robustwf`` command line beside FLORIS.

Every timing is one whole process (interpreter start, imports, kernel cache load, the work,
exit), repeated ``--runs`` times and reported as min / median / max. All jobs run ALTERNATELY
in one loop (round 1: every job once, round 2: every job once, ...), so a change in machine load
hits every job alike and the ratios stay fair on a shared machine. Before the timed rounds every
job runs once untimed (it compiles numba's on-disk kernel cache in each tree and warms the OS
file cache).

Jobs
----
``evaluate``      ``robustwf evaluate --case acc2019 --json``
``floris-run``    a Python script: import FLORIS 4.7, set the acc2019 layout and inflow, ``run()``
``optimize``      ``robustwf optimize --case acc2019 --sigma 2 --json``
``floris-sr``     a Python script: FLORIS's ``YawOptimizationSR`` on an ``UncertainFlorisModel``
                  (``wd_std`` = 2 deg) of the same layout, yaw bounds of the case
``help``          ``robustwf --help``
``run``           ``robustwf run acc2019 --out DIR --no-figures`` (``--with-run``; ~50 s each)

Each row gives the wall time and, beside it, the CPU time (user + system) of the process and the
children it waited for: on a loaded machine the wall time grows with the load, the CPU time far
less.

The ``robustwf`` jobs run once per source tree (``--tree LABEL=PATH``, imported through
``PYTHONPATH``), so a base commit and a branch sit side by side::

    git archive 3ab542b | tar -x -C /tmp/base_speed
    python benchmarks/startup.py --tree base=/tmp/base_speed --tree branch=. --runs 7

The table replaces the block between the ``timings`` markers of ``--out`` (default
``benchmarks/RESULTS_startup.md``), leaving the rest of that file as it is.

Profiling helpers (the numbers behind the findings in RESULTS_startup.md)::

    python benchmarks/startup.py imports robustwf.cli robustwf.commands.evaluate
    python benchmarks/startup.py kernels

One plant step of the acc2019 emulator (no link), trees alternately, with a digest of the
outputs (equal digests: equal outputs)::

    python benchmarks/startup.py plant-step --tree base=/tmp/base --tree new=. --runs 5

The main job alone, trees and ``--jobs`` settings alternately, each run's table checked against
a reference ``--json`` output (``--figures``: with the figures, as a user runs it)::

    python benchmarks/startup.py main-job --variant base=/tmp/base --variant new=. \
        --variant new-cold=.==cold --variant new-warm=.==warm \
        --variant new-seq=.=1 --runs 3 --reference /work/baseline/acc2019.json

A study, trees alternately, outputs compared between the trees::

    python benchmarks/startup.py study --variant old=/tmp/ss_old --variant new=. --size medium
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
#: the disk cache's variable (robustwf.cache): ``off`` for trees that have none, or a folder
CACHE_ENV = "ROBUSTWF_CACHE_DIR"
RESULTS = ROOT / "benchmarks" / "RESULTS_startup.md"
START, END = "<!-- timings:start -->", "<!-- timings:end -->"
#: working directory of every timed process: ``python -c`` and ``python -m`` (the plant and
#: pool processes of ``robustwf run``) put the working directory first on ``sys.path``, so run
#: from a checkout they would import that checkout instead of the tree on ``PYTHONPATH``
NEUTRAL_CWD = tempfile.mkdtemp(prefix="startup-cwd-")  # empty: nothing to import there

FLORIS_RUN = """\
from floris import FlorisModel

fmodel = FlorisModel("defaults")
fmodel.set(layout_x={x}, layout_y={y}, wind_directions=[{wd}], wind_speeds=[{ws}],
           turbulence_intensities=[{ti}])
fmodel.run()
print(fmodel.get_farm_power()[0])
"""

FLORIS_SR = """\
from floris import FlorisModel, UncertainFlorisModel
from floris.optimization.yaw_optimization.yaw_optimizer_sr import YawOptimizationSR

fmodel = FlorisModel("defaults")
fmodel.set(layout_x={x}, layout_y={y}, wind_directions=[{wd}], wind_speeds=[{ws}],
           turbulence_intensities=[{ti}])
umodel = UncertainFlorisModel(fmodel, wd_std={sigma})
df = YawOptimizationSR(umodel, minimum_yaw_angle={lo}, maximum_yaw_angle={hi}).optimize(
    print_progress=False)
print(list(df["yaw_angles_opt"].iloc[0]), df["farm_power_opt"].iloc[0])
"""


@dataclass
class Job:
    """One command timed as a whole process."""

    name: str
    tree: str
    argv: list[str]
    env: dict[str, str]
    times: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)

    def once(self) -> tuple[float, float]:
        """Run the command once: its wall time [s] and its CPU time [s] (user + system of the
        process and the children it waited for; far less sensitive to machine load)."""
        with tempfile.TemporaryFile() as err:
            start = time.perf_counter()
            proc = subprocess.Popen(self.argv, env=self.env, stdout=subprocess.DEVNULL,
                                    stderr=err, cwd=NEUTRAL_CWD)
            _, status, usage = os.wait4(proc.pid, 0)
            wall = time.perf_counter() - start
            proc.returncode = os.waitstatus_to_exitcode(status)
            if proc.returncode != 0:
                err.seek(0)
                text = err.read().decode(errors="replace")[-2000:]
                raise RuntimeError(f"{self.name} ({self.tree}) failed:\n{text}")
        return wall, usage.ru_utime + usage.ru_stime


def robustwf_argv() -> list[str]:
    """The ``robustwf`` console script next to this interpreter, else ``python -m robustwf``."""
    script = Path(sys.executable).with_name("robustwf")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "robustwf"]


def tree_env(path: Path) -> dict[str, str]:
    """The environment that imports ``robustwf`` from the source tree at ``path``."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(path)
    return env


def case_values() -> dict[str, object]:
    """Layout, inflow and yaw bounds of the shipped acc2019 case."""
    case = yaml.safe_load((ROOT / "data" / "cases" / "acc2019.yaml").read_text())
    lo, hi = case["controller"]["yaw_bounds"]
    return {
        "x": case["farm"]["x"],
        "y": case["farm"]["y"],
        "wd": case["inflow"]["wind_direction"],
        "ws": case["inflow"]["wind_speed"],
        "ti": case["inflow"]["turbulence_intensity"],
        "lo": lo,
        "hi": hi,
        "sigma": 2.0,
    }


def build_jobs(trees: dict[str, Path], work: Path, run_trees: list[str]) -> list[Job]:
    """Every job in the order one round runs them."""
    values = case_values()
    scripts = {}
    for name, text in (("floris-run", FLORIS_RUN), ("floris-sr", FLORIS_SR)):
        path = work / f"{name.replace('-', '_')}.py"
        path.write_text(text.format(**values))
        scripts[name] = path
    plain = dict(os.environ)
    plain.pop("PYTHONPATH", None)
    cli = robustwf_argv()
    jobs: list[Job] = [Job("floris-run", "FLORIS 4.7", [sys.executable, str(scripts["floris-run"])],
                           plain)]
    jobs += [Job("evaluate", label, cli + ["evaluate", "--case", "acc2019", "--json"],
                 tree_env(path)) for label, path in trees.items()]
    jobs.append(Job("floris-sr", "FLORIS 4.7", [sys.executable, str(scripts["floris-sr"])], plain))
    jobs += [Job("optimize", label, cli + ["optimize", "--case", "acc2019", "--sigma", "2",
                                           "--json"], tree_env(path))
             for label, path in trees.items()]
    jobs += [Job("help", label, cli + ["--help"], tree_env(path)) for label, path in trees.items()]
    jobs += [Job("run", label, cli + ["run", "acc2019", "--out", str(work / f"run-{label}"),
                                      "--no-figures"], tree_env(trees[label]))
             for label in run_trees]
    return jobs


def load_average() -> str:
    """The 1-minute load average, or '?' where the platform has none."""
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:
        return "?"


def table(jobs: list[Job], trees: dict[str, Path], command: str, loads: tuple[str, str],
          runs_of_run: int) -> str:
    """The markdown block: timings, the goals of issue 17, and how they were measured."""
    lines = [
        START,
        f"Command: `{command}`",
        "",
        f"Machine: {platform.node()} ({os.cpu_count()} cores, Python {platform.python_version()})"
        f", {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; 1-minute load average "
        f"{loads[0]} at the start, {loads[1]} at the end (the machine is shared, so absolute "
        "times vary; the jobs ran alternately, so their ratios are comparable).",
        "",
        "Trees: " + ", ".join(f"`{label}` = {path}" for label, path in trees.items()),
        "",
        "| job | source | runs | min [s] | median [s] | max [s] | CPU median [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    for job in jobs:
        t = job.times
        lines.append(f"| {job.name} | {job.tree} | {len(t)} | {min(t):.3f} | "
                     f"{statistics.median(t):.3f} | {max(t):.3f} | "
                     f"{statistics.median(job.cpu):.3f} |")
    med = {(j.name, j.tree): statistics.median(j.times) for j in jobs}
    cpu = {(j.name, j.tree): statistics.median(j.cpu) for j in jobs}
    lines += ["", "Goals of issue 17 (wall medians; CPU medians beside them, less load-sensitive):",
              "", "| goal | source | wall | CPU | met (wall) |", "|---|---|---|---|---|"]
    floris = ("FLORIS 4.7",)
    for label in trees:
        rows = [("evaluate <= 0.5 x FLORIS script", ("evaluate", label), ("floris-run", *floris)),
                ("optimize <= 0.5 x FLORIS SR script", ("optimize", label),
                 ("floris-sr", *floris))]
        for goal, ours, theirs in rows:
            ratio = med[ours] / med[theirs]
            lines.append(f"| {goal} | {label} | {ratio:.2f} x | {cpu[ours] / cpu[theirs]:.2f} x | "
                         f"{'yes' if ratio <= 0.5 else 'no'} |")
        hp = med[("help", label)]
        lines.append(f"| --help <= 0.3 s | {label} | {hp:.3f} s | {cpu[('help', label)]:.3f} s | "
                     f"{'yes' if hp <= 0.3 else 'no'} |")
    if runs_of_run:
        lines += ["", f"`run` jobs: {runs_of_run} timed run(s) each (issue goal: <= 15 s)."]
    lines.append(END)
    return "\n".join(lines)


def write_results(block: str, out: Path) -> None:
    """Put ``block`` between the timing markers of ``out`` (the rest of the file is kept)."""
    if out.is_file():
        text = out.read_text()
        if START in text and END in text:
            head, rest = text.split(START, 1)
            out.write_text(head + block + rest.split(END, 1)[1])
            return
        out.write_text(text.rstrip() + "\n\n" + block + "\n")
        return
    out.write_text("# Start-up and wall time where users wait (issue 17)\n\n" + block + "\n")


def time_jobs(args: argparse.Namespace) -> None:
    """The ``time`` command: alternate the jobs, print and write the table."""
    trees = {}
    for spec in args.tree or [f"branch={ROOT}"]:
        label, _, path = spec.partition("=")
        trees[label] = Path(path).resolve()
    command = "python benchmarks/startup.py " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    loads = [load_average()]
    with tempfile.TemporaryDirectory() as tmp:
        run_trees = (args.run_tree or list(trees)) if args.with_run else []
        jobs = build_jobs(trees, Path(tmp), run_trees)
        for job in jobs:  # untimed: kernel caches compiled, files cached
            job.once()
        for r in range(args.runs):
            for job in jobs:
                if job.name == "run" and r >= args.run_repeats:
                    continue
                wall, cpu = job.once()
                job.times.append(wall)
                job.cpu.append(cpu)
            print(f"round {r + 1}/{args.runs} done (load {load_average()})", file=sys.stderr)
    loads.append(load_average())
    block = table(jobs, trees, command, (loads[0], loads[1]),
                  args.run_repeats if args.with_run else 0)
    print(block)
    if not args.no_write:
        write_results(block, args.out)


LINE = re.compile(r"import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)")


def import_tree(module: str, pythonpath: Path) -> list[tuple[int, int, int, str]]:
    """``python -X importtime -c 'import MODULE'`` parsed: (depth, self [us], cumulative [us],
    name), in the order Python reports them (children before their parent)."""
    out = subprocess.run([sys.executable, "-X", "importtime", "-c", f"import {module}"],
                         env=tree_env(pythonpath), capture_output=True, text=True, check=True,
                         cwd=NEUTRAL_CWD)
    rows = []
    for line in out.stderr.splitlines():
        m = LINE.match(line)
        if m:
            rows.append((len(m.group(3)) // 2, int(m.group(1)), int(m.group(2)), m.group(4)))
    return rows


def imports(args: argparse.Namespace) -> None:
    """The ``imports`` command: per module, its cumulative import time and the largest
    third-party modules it imports directly from a first-party module (or at top level)."""
    for module in args.modules:
        rows = import_tree(module, Path(args.pythonpath).resolve())
        total = sum(r[2] for r in rows if r[0] == 0 and r[3] not in ("site", "encodings"))
        print(f"{module}: {total / 1e3:.0f} ms (all top-level imports but site)")
        parents: list[str | None] = [None] * len(rows)
        for i, (depth, *_rest) in enumerate(rows):
            for j in range(i + 1, len(rows)):
                if rows[j][0] < depth:
                    parents[i] = rows[j][3]
                    break
        for i, (_depth, _own, cum, name) in enumerate(rows):
            owner = parents[i] or "(top level)"
            if name.startswith("robustwf") or not owner.startswith(("robustwf", "(top")):
                continue
            if cum >= args.threshold * 1e3 and name not in ("site", "encodings"):
                print(f"  {cum / 1e3:7.0f} ms  {name:<22} imported by {owner}")


KERNELS = """\
import time
t0 = time.perf_counter()
from robustwf.cases import load_case
from robustwf.solver import Controls, evaluate
import numpy as np
t1 = time.perf_counter()
case = load_case("acc2019")
from robustwf.cases import build_model
model = build_model({"name": case.model.name, "params": case.model.params})
t2 = time.perf_counter()
evaluate(case.farm, case.inflow, Controls(yaw=np.zeros(1), pitch=np.zeros(1)), model)
t3 = time.perf_counter()
evaluate(case.farm, case.inflow, Controls(yaw=np.zeros(1), pitch=np.zeros(1)), model)
t4 = time.perf_counter()
print(f"import {t1 - t0:.3f} s; case and model {t2 - t1:.3f} s; first evaluate (kernel cache "
      f"load) {t3 - t2:.3f} s; second evaluate {1e3 * (t4 - t3):.2f} ms")
"""


def kernels(args: argparse.Namespace) -> None:
    """The ``kernels`` command: import, first-call (numba cache load) and warm-call times of one
    evaluation in fresh processes."""
    for _ in range(args.runs):
        out = subprocess.run([sys.executable, "-c", KERNELS], env=tree_env(Path(args.pythonpath)),
                             capture_output=True, text=True, check=True, cwd=NEUTRAL_CWD)
        print(out.stdout.strip())


PLANT_STEP = """\
import hashlib, sys, time
import numpy as np
from robustwf.cases import load_case
from robustwf.plant.emulator import PlantEmulator
farm = load_case("acc2019").farm
n = int(sys.argv[1])
plant = PlantEmulator(farm)
plant.step()  # numba's set-up and the kernel cache load, not timed
plant = PlantEmulator(farm)
headings = np.full(farm.n_turbines, 270.0)
headings[:3] = 250.0  # the front row yawed from step 100 on: wakes steered, delays at work
rows = []
c0, w0 = time.process_time(), time.perf_counter()
for k in range(n):
    rows.append(plant.step())
    if k == 100:
        plant.apply(headings, np.zeros(farm.n_turbines))
cpu, wall = time.process_time() - c0, time.perf_counter() - w0
digest = hashlib.sha256(np.array([[r[key] for key in ("power_W", "true_power_W",
    "torque_per_rho", "thrust_per_rho", "rotor_speed", "direction_reading")]
    for r in rows]).tobytes()).hexdigest()[:16]
print(f"{1e6 * cpu / n:.1f} {1e6 * wall / n:.1f} {digest}")
"""


def plant_step(args: argparse.Namespace) -> None:
    """The ``plant-step`` command: CPU and wall time per step of the acc2019 emulator without
    the link (``--steps`` steps, front row yawed at step 100), each tree in its own process,
    trees alternately; and a digest of the outputs, equal between trees when the steps are."""
    trees = dict(spec.split("=", 1) for spec in args.tree)
    cpu: dict[str, list[float]] = {t: [] for t in trees}
    wall: dict[str, list[float]] = {t: [] for t in trees}
    digests: dict[str, set[str]] = {t: set() for t in trees}
    load0 = load_average()
    for _ in range(args.runs):
        for label, path in trees.items():
            out = subprocess.run([sys.executable, "-c", PLANT_STEP, str(args.steps)],
                                 env=tree_env(Path(path).resolve()), capture_output=True,
                                 text=True, check=True, cwd=NEUTRAL_CWD)
            c, w, digest = out.stdout.split()
            cpu[label].append(float(c))
            wall[label].append(float(w))
            digests[label].add(digest)
    print(f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} cores, "
          f"1-minute load {load0} at the start, {load_average()} at the end; "
          f"{args.steps} steps per run\n")
    print("| tree | runs | CPU min [us/step] | CPU median [us/step] | wall median [us/step] | "
          "outputs digest |")
    print("|---|---|---|---|---|---|")
    for label in trees:
        print(f"| {label} | {args.runs} | {min(cpu[label]):.0f} | "
              f"{statistics.median(cpu[label]):.0f} | {statistics.median(wall[label]):.0f} | "
              f"{' '.join(sorted(digests[label]))} |")


def run_table(result: object) -> object:
    """A ``robustwf run --json`` output without what differs between equal runs: the wall
    time and the output paths (``wall_s``, ``paths`` and ``figures`` at any depth)."""
    if isinstance(result, dict):
        return {k: run_table(v) for k, v in result.items()
                if k not in ("wall_s", "paths", "figures")}
    if isinstance(result, list):
        return [run_table(v) for v in result]
    return result


def main_job(args: argparse.Namespace) -> None:
    """The ``main-job`` command: ``robustwf run acc2019 --out DIR --no-figures --json`` per
    variant (``LABEL=PATH`` tree, plus ``--jobs N`` where given as ``LABEL=PATH=N``), run
    alternately; prints wall and CPU min / median / max and whether each run's whole table
    (every number of the ``--json`` output but the wall time and the paths, :func:`run_table`)
    equals ``--reference`` (a ``--json`` output) digit for digit."""
    import json

    reference = json.loads(Path(args.reference).read_text()) if args.reference else None
    variants = []
    for spec in args.variant:
        label, path, *more = spec.split("=")
        jobs, cache = (more + ["", "off"])[:2]
        if cache not in ("off", "cold", "warm"):
            raise SystemExit(f"variant {spec!r}: the cache is off, cold or warm, not {cache!r}")
        extra = ["--jobs", jobs] if jobs else []
        variants.append((label, Path(path).resolve(), extra, [], [], [], cache))
    loads = [load_average()]
    figures = [] if args.figures else ["--no-figures"]
    with tempfile.TemporaryDirectory() as tmp:
        for label, path, extra, *_, cache in variants:
            if cache == "warm":  # one untimed run fills the variant's cache
                env = {**tree_env(path), CACHE_ENV: str(Path(tmp) / f"cache-{label}")}
                subprocess.run(robustwf_argv() + ["run", "acc2019", "--out",
                               str(Path(tmp) / "prime"), "--no-figures", "--json", *extra],
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               cwd=NEUTRAL_CWD, check=True)
        for r in range(args.runs):
            for label, path, extra, walls, cpus, same, cache in variants:
                out = Path(tmp) / f"run-{label}"
                argv = robustwf_argv() + ["run", "acc2019", "--out", str(out), *figures,
                                          "--json", *extra]
                env = tree_env(path)
                env[CACHE_ENV] = {"off": "off", "warm": str(Path(tmp) / f"cache-{label}"),
                                  "cold": tempfile.mkdtemp(dir=tmp)}[cache]
                with tempfile.TemporaryFile() as stdout:
                    start = time.perf_counter()
                    proc = subprocess.Popen(argv, env=env, stdout=stdout,
                                            stderr=subprocess.DEVNULL, cwd=NEUTRAL_CWD)
                    _, status, usage = os.wait4(proc.pid, 0)
                    walls.append(time.perf_counter() - start)
                    cpus.append(usage.ru_utime + usage.ru_stime)
                    if os.waitstatus_to_exitcode(status) != 0:
                        raise RuntimeError(f"robustwf run ({label}) failed")
                    stdout.seek(0)
                    result = json.loads(stdout.read())
                if reference is not None:
                    same.append(run_table(result) == run_table(reference))
            print(f"round {r + 1}/{args.runs} done (load {load_average()})", file=sys.stderr)
    loads.append(load_average())
    print(f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} cores, "
          f"1-minute load {loads[0]} at the start, {loads[1]} at the end\n")
    print("| variant | runs | wall min [s] | median [s] | max [s] | CPU median [s] | "
          "= reference |")
    print("|---|---|---|---|---|---|---|")
    for label, _path, extra, walls, cpus, same, cache in variants:
        equal = ("-" if reference is None else "yes" if all(same) else "NO")
        print(f"| {label} {' '.join(extra)} (cache {cache}) | {len(walls)} | {min(walls):.1f} | "
              f"{statistics.median(walls):.1f} | {max(walls):.1f} | "
              f"{statistics.median(cpus):.1f} | {equal} |")


def study_outputs(path: Path) -> dict[str, object]:
    """The gathered sigma sweep's variables but the wall times, as lists (for equality)."""
    import xarray as xr

    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return {name: ds[name].values.tolist() for name in sorted(ds.data_vars)
                if "wall" not in name}


def study_job(args: argparse.Namespace) -> None:
    """The ``study`` command: ``robustwf study sigma-sweep --size SIZE --no-figures --quiet``
    per tree (``LABEL=PATH``), run alternately from an empty folder; prints wall and CPU (user
    + system of the study and every process it waited for: its dask workers, their plant
    pools and plants) per run, the load before and after each, and whether every tree's
    outputs (all variables but the wall times, NaN = NaN) equal the first tree's."""
    import math

    variants = []
    for spec in args.variant:
        label, path, *threads = spec.split("=")
        variants.append((label, Path(path).resolve(), ["--threads", threads[0]] if threads
                         else []))
    rows, outputs = [], {}
    with tempfile.TemporaryDirectory() as scratch:
        tmp = args.keep or scratch
        for r in range(args.runs):
            for label, path, extra in variants:
                out = Path(tmp) / f"{label}-{r}"
                argv = robustwf_argv() + ["study", "sigma-sweep", "--size", args.size, "--out",
                                          str(out), "--no-figures", "--quiet", *extra]
                load0, started = load_average(), time.strftime("%H:%M:%S", time.gmtime())
                start = time.perf_counter()
                proc = subprocess.Popen(argv, env=tree_env(path), stdout=subprocess.DEVNULL,
                                        stderr=subprocess.DEVNULL, cwd=NEUTRAL_CWD)
                _, status, usage = os.wait4(proc.pid, 0)
                wall = time.perf_counter() - start
                if os.waitstatus_to_exitcode(status) != 0:
                    raise RuntimeError(f"robustwf study ({label}) failed")
                outputs.setdefault(label, study_outputs(out / "sigma-sweep.nc"))
                rows.append((label, started, load0, load_average(), wall,
                             usage.ru_utime + usage.ru_stime))
                print(f"{label}: {wall:.1f} s", file=sys.stderr)

    def same(a: object, b: object) -> bool:
        if isinstance(a, list) and isinstance(b, list):
            return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
        if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
            return True
        return a == b

    first = variants[0][0]
    # variable by variable: a dict's == would call two NaN of different runs unequal
    differ = {label: [name for name in outputs[first]
                      if not same(outputs[label].get(name), outputs[first][name])]
              for label in outputs}
    for label, names in differ.items():
        if names:
            print(f"{label}: outputs differing from {first}'s: {', '.join(names)}",
                  file=sys.stderr)
    print(f"{time.strftime('%Y-%m-%d', time.gmtime())}, {os.cpu_count()} cores; "
          f"`sigma-sweep --size {args.size}`\n")
    print("| tree | started (UTC) | load at start / end | wall [s] | CPU (user + sys) [s] | "
          f"outputs = {first}'s |")
    print("|---|---|---|---|---|---|")
    for label, started, l0, l1, wall, cpu in rows:
        equal = "NO" if differ[label] else "yes"
        print(f"| {label} | {started} | {l0} / {l1} | {wall:.1f} | {cpu:.1f} | {equal} |")


def main() -> None:
    """Parse the arguments and run the chosen command (``time`` by default)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what")
    t = sub.add_parser("time", help="alternate whole-process timings (default)")
    t.add_argument("--tree", action="append", help="LABEL=PATH of a source tree (repeatable)")
    t.add_argument("--runs", type=int, default=5, help="timed runs per job")
    t.add_argument("--with-run", action="store_true", help="also time `robustwf run acc2019`")
    t.add_argument("--run-repeats", type=int, default=1, help="timed runs of `robustwf run`")
    t.add_argument("--run-tree", action="append",
                   help="LABEL of a tree whose `robustwf run` is timed (default: every tree)")
    t.add_argument("--out", type=Path, default=RESULTS, help="markdown file to update")
    t.add_argument("--no-write", action="store_true", help="print only")
    t.set_defaults(func=time_jobs)
    i = sub.add_parser("imports", help="import-time tree of modules, heaviest packages")
    i.add_argument("modules", nargs="+")
    i.add_argument("--pythonpath", default=str(ROOT))
    i.add_argument("--threshold", type=float, default=20.0, help="smallest package shown [ms]")
    i.set_defaults(func=imports)
    k = sub.add_parser("kernels", help="first-call (kernel cache load) time of evaluate")
    k.add_argument("--pythonpath", default=str(ROOT))
    k.add_argument("--runs", type=int, default=3)
    k.set_defaults(func=kernels)
    m = sub.add_parser("main-job", help="alternate timings of `robustwf run acc2019`")
    m.add_argument("--variant", action="append", required=True,
                   help="LABEL=PATH, LABEL=PATH=JOBS or LABEL=PATH=JOBS=CACHE (JOBS may be "
                        "empty; CACHE: off (default), cold: an empty disk cache per run, "
                        "warm: one filled by an untimed run first) (repeatable)")
    m.add_argument("--runs", type=int, default=3)
    m.add_argument("--reference", help="a `robustwf run acc2019 --json` output to compare with")
    m.add_argument("--figures", action="store_true",
                   help="with the figures (the command as a user types it; default --no-figures)")
    m.set_defaults(func=main_job)
    st = sub.add_parser("study", help="alternate timings of `robustwf study sigma-sweep`")
    st.add_argument("--variant", action="append", required=True,
                    help="LABEL=PATH of a source tree, or LABEL=PATH=THREADS (threads per "
                         "worker) (repeatable)")
    st.add_argument("--size", default="medium")
    st.add_argument("--keep", help="a folder to keep the studies' outputs in")
    st.add_argument("--runs", type=int, default=1)
    st.set_defaults(func=study_job)
    ps = sub.add_parser("plant-step", help="alternate per-step times of the emulator")
    ps.add_argument("--tree", action="append", required=True,
                    help="LABEL=PATH of a source tree (repeatable)")
    ps.add_argument("--runs", type=int, default=5)
    ps.add_argument("--steps", type=int, default=2000)
    ps.set_defaults(func=plant_step)
    argv = sys.argv[1:]
    if not argv or argv[0] not in ("time", "imports", "kernels", "main-job", "plant-step",
                                   "study", "-h", "--help"):
        argv = ["time", *argv]
    args = parser.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
