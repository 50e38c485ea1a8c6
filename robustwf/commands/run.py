"""``robustwf run``: the closed-loop benchmark (greedy, open-loop, closed-loop, robust, lut)."""

from __future__ import annotations

import argparse
import contextlib
import os
import threading
import time
from pathlib import Path

from robustwf.commands.common import print_json

#: longest simulated run [s]: the plant and the controllers keep every step in memory, and
#: 10^6 s (11.6 days, 2 million steps of 0.5 s) is far beyond the paper's 2000 s
MAX_DURATION_S = 1.0e6


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``run`` subcommand to an ``argparse`` subparsers object.

    Parameters
    ----------
    sub
        What ``ArgumentParser.add_subparsers`` returned.
    """
    p = sub.add_parser(
        "run",
        help="run the closed-loop benchmark on a plant over the ZeroMQ link",
        description="Run the paper's four controllers (greedy, open-loop, closed-loop "
        "deterministic, closed-loop robust) and the lookup-table baseline (lut: the yaw of a "
        "robust wake-steering table for the estimated inflow) against the plant over the real "
        "ZeroMQ link (SOWFA's wire, or ROSCO's with --link rosco), on the same seeded inflow, "
        "and print the paper's comparison table.",
    )
    p.add_argument("case", nargs="?", default="acc2019", help="case name or YAML file")
    p.add_argument("--out", type=Path, default=Path("out"), help="output folder (default out/)")
    p.add_argument("--duration", type=float, default=None, help="simulated time [s] (2000)")
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seeds everything: the plant's inflow, power noise and direction-reading errors "
        "and the controllers' own noise (their synthetic readings)",
    )
    p.add_argument(
        "--controllers",
        default="greedy,open-loop,closed-loop,robust,lut",
        help="comma-separated subset of greedy,open-loop,closed-loop,robust,lut",
    )
    p.add_argument(
        "--lut",
        type=Path,
        default=None,
        metavar="FILE",
        help="the lut controller's yaw table, a NetCDF file written by 'robustwf lut' for "
        "the case's farm (default: the case's controller.lut_file, else a robust table built "
        "from the case at the start)",
    )
    from robustwf.control import LUT_INFLOWS

    p.add_argument(
        "--lut-inflow",
        choices=list(LUT_INFLOWS),
        default=None,
        help="the inflow the lut controller looks its yaw up for: estimated (the closed "
        "loop's estimate; default unless the case sets controller.lut_inflow) or nominal (the "
        "case's inflow)",
    )
    p.add_argument(
        "--estimator",
        choices=["batch", "ukf"],
        default="batch",
        help="estimator of the closed-loop controllers",
    )
    from robustwf.plant.registry import PLANTS

    p.add_argument(
        "--plant",
        choices=sorted(PLANTS),
        default="emulator",
        help="the plant (default: the built-in emulator): "
        + "; ".join(f"{name}: {entry.summary}" for name, entry in sorted(PLANTS.items())),
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="controllers run at the same time (default: all of them, at most 2 x cores + 1); "
        "1 runs them one after another (same results)",
    )
    from robustwf.plant.wires import WIRES

    p.add_argument(
        "--link",
        choices=sorted(WIRES),
        default="sowfa",
        help="the wire between plant and controller (default: SOWFA's): "
        + "; ".join(f"{name}: {entry.summary}" for name, entry in sorted(WIRES.items())),
    )
    p.add_argument("--params", type=Path, default=None,
                   help="the controller's wake parameters from a file written by 'robustwf "
                        "calibrate' (e.g. --from-plant) instead of the case's")
    p.add_argument(
        "--layout",
        choices=["2019+direction", "2019"],
        default=None,
        help="SOWFA field layout the plant sends (--link sowfa only; default 2019+direction: "
        "the 2019 fields plus each turbine's wind-direction reading; 2019: the paper's wire, "
        "without readings)",
    )
    from robustwf.control import DIRECTION_READINGS

    p.add_argument(
        "--readings",
        choices=list(DIRECTION_READINGS),
        default=None,
        help="the controllers' per-turbine wind-direction readings: measured (from the "
        "plant, over the link), synthetic (the paper's: nominal direction + 6 deg noise) or "
        "auto (measured when the link carries them; the default unless the case sets "
        "controller.direction_readings)",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(func=run)


def _table(runs, names) -> str:
    from robustwf.closed_loop import PAPER_TABLE_MW, WINDOWS

    means = {n: runs[n].window_means_W() / 1e6 for n in names}
    greedy = means.get("greedy")
    head = f"{'window [s]':>12}" + "".join(f"{n:>22}" for n in names)
    lines = [head, f"{'':>12}" + "".join(f"{'ours / paper [MW]':>22}" for _ in names)]
    for w, (a, b) in enumerate(WINDOWS):
        row = f"{f'{a:.0f}-{b:.0f}':>12}"
        for n in names:
            ours = means[n][w]
            gain = (
                ""
                if greedy is None or n == "greedy"
                else f" ({100 * (ours / greedy[w] - 1):+.1f}%)"
            )
            paper = f"{PAPER_TABLE_MW[n][w]:.2f}" if n in PAPER_TABLE_MW else "-"
            row += f"{f'{ours:.2f}{gain} / {paper}':>22}"
        lines.append(row)
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run ``robustwf run``; returns the exit code. The ``--out`` folder is locked for the run
    (:func:`robustwf.io.locked_folder`): a second run into it is refused while this one
    lives.

    Parameters
    ----------
    args
        The parsed command-line arguments.
    """
    from robustwf.errors import check_count, check_range
    from robustwf.io import locked_folder

    # the numbers checked before the folder is made or locked: a refused run leaves nothing
    if args.duration is not None:
        check_range("--duration", args.duration, 0.0, MAX_DURATION_S, closed="right", unit="s")
    check_count("--seed", args.seed, 0)
    with locked_folder(args.out):
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    import numpy as np

    from robustwf.cases import load_case
    from robustwf.closed_loop import WINDOWS, _plant_env, run_benchmark
    from robustwf.control import VARIANTS
    from robustwf.conventions import paper_wind_direction
    from robustwf.errors import InputError
    from robustwf.plant.emulator import EmulatorPhysics
    from robustwf.plant.pool import PlantPool, pool_supported
    from robustwf.plant.registry import plant_settings_from_case

    names = tuple(n.strip() for n in args.controllers.split(",") if n.strip())
    if args.jobs is not None and args.jobs < 1:
        raise InputError("--jobs", "a positive integer", args.jobs)
    unknown = set(names) - set(VARIANTS)
    if unknown or not names:
        raise InputError(
            "--controllers", f"a comma-separated subset of {VARIANTS}", args.controllers
        )
    case = load_case(args.case)
    if getattr(args, "params", None) is not None:
        from robustwf.cases import with_params_file

        case = with_params_file(case, args.params)
    case = _with_lut_options(case, getattr(args, "lut", None), getattr(args, "lut_inflow", None))
    emulator, physics = plant_settings_from_case(
        case.sections, args.plant, duration_s=args.duration, seed=args.seed
    )
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    lut_settings = None
    if "lut" in names:
        from robustwf.control import ControllerSettings

        lut_settings = ControllerSettings.from_case(case, variant="lut")
    if lut_settings is not None and lut_settings.lut_file is not None:
        # a table file is read and checked against the farm before any run starts; a built
        # table is built by the lut run itself, beside the other runs
        from robustwf.control import controller_table

        controller_table(case, lut_settings)
    with contextlib.ExitStack() as stack:
        pool = stack.enter_context(PlantPool(_plant_env())) if pool_supported() else None
        work = None
        if not args.no_figures:
            flow_physics = physics if isinstance(physics, EmulatorPhysics) else None
            work = _FigureWork(case, names, emulator, out, flow_physics, pool)
        runs = run_benchmark(
            case,
            names,
            emulator,
            out,
            args.estimator,
            args.plant,
            show_progress=not args.json,
            plant_options=physics,
            jobs=_jobs(args.jobs, len(names)),
            link=args.link,
            layout=args.layout,
            direction_readings=args.readings,
            on_run=None if work is None else work.run_ended,
            pool=pool,
        )
        wall = time.perf_counter() - start
        figures = {} if work is None else work.finish(runs)
    means = {n: runs[n].window_means_W() for n in names}
    if args.json:
        payload = {
            "case": case.name,
            "plant": args.plant,
            "link": args.link,
            "layout": args.layout,
            "seed": emulator.seed,
            "wall_s": wall,
            "windows_s": [list(w) for w in WINDOWS],
            "controllers": {
                n: {
                    "mean_farm_power_W": means[n],
                    "gain_over_greedy_pct": (
                        100 * (means[n] / means["greedy"] - 1) if "greedy" in means else None
                    ),
                    "updates": [
                        {
                            "time_s": u.time_s,
                            "wind_speed_m_s": u.wind_speed_m_s,
                            "turbulence_intensity": u.turbulence_intensity,
                            "wind_direction_deg": u.wind_direction_deg,
                            "yaw_deg": u.yaw_deg,
                            "pitch_deg": u.pitch_deg,
                            "wall_s": u.wall_s,
                            "direction_readings_deg": u.direction_readings_deg,
                            "direction_readings_source": u.direction_readings_source,
                            **_true_directions(runs[n].plant, u.time_s),
                            **_lut_fields(u),
                        }
                        for u in runs[n].updates
                    ],
                    "exchanges": runs[n].n_exchanges,
                    "paths": runs[n].paths,
                }
                for n in names
            },
            "figures": figures,
        }
        print_json(payload)
        return 0
    print(
        f"\nClosed-loop benchmark '{case.name}' on the {args.plant} plant over the "
        f"{args.link} wire{'' if args.layout is None else f' ({args.layout} layout)'} "
        f"({emulator.duration_s:.0f} s, dt {emulator.dt_s} s, seed {emulator.seed}); "
        f"wall time {wall:.1f} s"
    )
    print(
        "Mean farm power per window; in brackets the gain over greedy; after the slash the "
        "paper's LES value. Xi in the paper's frame: phi counter-clockwise from the nominal "
        "direction, yaw in FLORIS's (= the paper's) sign."
    )
    print(_table(runs, names))
    for n in names:
        for u in runs[n].updates:
            phi = float(paper_wind_direction(u.wind_direction_deg, case.wind_direction))
            true = _true_directions(runs[n].plant, u.time_s).get(
                "plant_local_wind_direction_deg")
            plant_phi = ("" if true is None or not u.direction_readings_source else
                         f" (plant {float(paper_wind_direction(true, case.wind_direction)):+5.1f}"
                         f", {u.direction_readings_source} readings)")
            print(
                f"  {n:>11} t={u.time_s:6.0f} s  Xi=[{phi:+5.1f} deg{plant_phi}, "
                f"{100 * u.turbulence_intensity:4.1f} %, {u.wind_speed_m_s:5.2f} m/s]  "
                f"yaw={np.round(u.yaw_deg, 1).tolist()}"
                + (f"  pitch={np.round(u.pitch_deg, 1).tolist()}" if np.any(u.pitch_deg) else "")
                + (f"  (table, {u.lut_inflow} inflow)" if u.lut_inflow else "")
                + f"  ({u.wall_s:.2f} s)"
            )
    print(f"Time series and figures in {out}/")
    return 0


def _with_lut_options(case, lut_file, lut_inflow):
    """The case with ``--lut`` and ``--lut-inflow`` in its ``controller`` section (where
    given), so that the ``lut`` controller reads them as it reads the case's."""
    from dataclasses import replace

    extra = {k: v for k, v in (("lut_file", None if lut_file is None else str(lut_file)),
                               ("lut_inflow", lut_inflow)) if v is not None}
    if not extra:
        return case
    controller = dict(case.sections.get("controller", {}) or {})
    return replace(case, sections={**case.sections, "controller": {**controller, **extra}})


def _lut_fields(update) -> dict[str, object]:
    """The ``lut`` controller's fields of an update for the JSON (none for the others)."""
    if not update.lut_inflow:
        return {}
    return {"lut_inflow": update.lut_inflow, "table_yaw_deg": update.table_yaw_deg,
            "lookup_direction_deg": update.lookup_direction_deg,
            "expected_power_W": update.expected_power_W, "sigma_deg": update.sigma_deg}


def _true_directions(plant, time_s: float) -> dict[str, float]:
    """The plant's true wind direction at the step of an update [deg]: farm-wide at the
    upstream edge and the turbines' mean local direction (what their readings measure)."""
    import numpy as np

    from robustwf.estimation.wind_direction import circular_mean

    t = plant["time"].values
    k = int(np.argmin(np.abs(t - time_s)))
    out = {"plant_wind_direction_deg": float(plant["wind_direction"].values[k])}
    if "local_wind_direction" in plant:
        local = plant["local_wind_direction"].values[k]
        out["plant_local_wind_direction_deg"] = float(circular_mean(local))
    return out


def _jobs(jobs: int | None, n_runs: int) -> int:
    """The runs at the same time: ``--jobs``, by default all of them up to ``2 x cores + 1``
    (a closed loop in lockstep keeps a core about half busy; with all five at once the lut
    run, whose table is built beside them, does not start last)."""
    if jobs is not None:
        return jobs
    return max(1, min(n_runs, 2 * (os.cpu_count() or 1) + 1))


class _FigureWork:
    """The figures of ``robustwf run``, each drawn as soon as the runs it shows have ended, in a
    child of the plant pool (beside the runs still going); without a pool all are drawn here
    at the end, one after another.

    Parameters
    ----------
    case, names, emulator, out, physics
        As for the figures: the case, the controllers in order, the run settings, the output
        folder, the emulator's physics (``None``: no flow figure).
    pool
        The plant pool, or ``None``.
    """

    def __init__(self, case, names, emulator, out: Path, physics, pool):
        self.case, self.names, self.emulator, self.out = case, names, emulator, out
        self.physics, self.pool = physics, pool
        self.show = "robust" if "robust" in names else names[-1]  # the paper's flow figure
        self._runs: dict[str, object] = {}
        self._jobs: dict[str, object] = {}  # figure key -> PoolCall (or path)
        self._lock = threading.Lock()
        if pool is not None:
            pool.prepare("robustwf.plotting.common:warm_up")

    def _submit(self, key: str, fn, *args) -> None:
        self._jobs[key] = fn(*args) if self.pool is None else self.pool.call(fn, *args)

    def _timeseries(self, name: str) -> None:
        from robustwf.plotting import plot_closed_loop

        greedy = self._runs.get("greedy")
        self._submit(f"{name}_timeseries", plot_closed_loop, self._runs[name],
                     self.out / f"{name}_timeseries.png", greedy)

    def _ready(self, name: str) -> None:
        """Submit what the ended run ``name`` completes (with the lock held)."""
        if "greedy" not in self.names or "greedy" in self._runs:  # drawn beside greedy's
            for n in self._runs:
                if f"{n}_timeseries" not in self._jobs:
                    self._timeseries(n)
        if name == self.show and "flow_field" not in self._jobs:
            flow = _flow_inputs(self.case, self._runs[name], self.emulator, self.physics)
            if flow is not None:
                self._submit("flow_field", _flow_figure, *flow,
                             self.out / f"{name}_flow_900-1200s.png",
                             f"{name}: plant model, mean yaw and inflow of 900-1200 s")

    def run_ended(self, name: str, run) -> None:
        """Take an ended run (from the thread that ran it); its figures start at once.

        Parameters
        ----------
        name
            The controller.
        run
            Its :class:`~robustwf.closed_loop.ClosedLoopRun`.
        """
        with self._lock:
            self._runs[name] = run
            if self.pool is not None:
                self._ready(name)

    def finish(self, runs) -> dict[str, str]:
        """Draw what is left, wait for every figure; their paths, in the figures' order.

        Parameters
        ----------
        runs
            Every run by controller.
        """
        from robustwf.plotting import plot_farm_power

        with self._lock:
            if self.pool is None:  # drawn here, one after another, in the figures' order
                self._runs = {}
                for n in self.names:
                    self._runs[n] = runs[n]
                self._submit("farm_power", plot_farm_power, {n: runs[n] for n in self.names},
                             self.out / "farm_power.png")
                for n in self.names:
                    self._ready(n)
            else:
                for n in self.names:
                    if n not in self._runs:
                        self._runs[n] = runs[n]
                        self._ready(n)
                self._submit("farm_power", plot_farm_power, {n: runs[n] for n in self.names},
                             self.out / "farm_power.png")
            jobs = dict(self._jobs)
        order = ["farm_power", *(f"{n}_timeseries" for n in self.names), "flow_field"]
        return {key: str(_figure_path(jobs[key])) for key in order if key in jobs}


def _figure_path(job) -> Path:
    """A figure's path: drawn here already, or when its pool child has drawn it."""
    return job if isinstance(job, Path) else job.result(_FIGURE_TIMEOUT_S)


#: longest wait for one figure drawn in a pool child [s]
_FIGURE_TIMEOUT_S = 600.0


def _flow_inputs(case, run, emulator, physics):
    """The flow figure's farm, inflow, mean yaw and physics (mean inflow and yaw of 900-1200
    s), or ``None`` (not the emulator, or no samples there)."""
    from robustwf.solver import Inflow

    ds = run.plant.sel(time=slice(900.0, 1200.0))
    if physics is None or ds.sizes.get("time", 0) == 0:
        return None
    inflow = Inflow(
        wind_speed=float(ds["wind_speed"].mean()),
        wind_direction=float(ds["wind_direction"].mean()),
        turbulence_intensity=emulator.turbulence_intensity,
        shear_exponent=emulator.shear_exponent,
    )
    return case.farm, inflow, ds["yaw_deg"].mean("time").values, physics


def _flow_figure(farm, inflow, yaw, physics, path: Path, title: str) -> Path:
    """The hub-height flow of the plant's own wake model at ``inflow`` and ``yaw``, drawn to
    ``path`` (module level: it runs in a pool child)."""
    from robustwf.flowfield import hub_plane
    from robustwf.plotting import plot_flow_field
    from robustwf.solver import Controls

    plane = hub_plane(farm, inflow, Controls(yaw=yaw), model=_plant_model(physics))
    return plot_flow_field(plane, path, farm, title)


def _plant_model(physics):
    from robustwf.wake.models import get_model

    return get_model(physics.model, physics.params)
