"""Closed-loop runs over the real ZeroMQ link: controller server here, plant in its own process.

:func:`run_closed_loop` runs one controller variant against a registered plant
(:data:`robustwf.plant.registry.PLANTS`: the emulator, foxes), stepped by the one driver
:func:`robustwf.plant.driver.run_plant`; :func:`run_benchmark` runs the paper's four (greedy,
open-loop, closed-loop deterministic, closed-loop robust) and the lookup-table baseline
(``lut``) on the same seeded inflow and gathers the paper's comparison table.

Over SOWFA's wire the plant sends by default the field layout ``"2019+direction"``
(:data:`DEFAULT_SOWFA_LAYOUT`): the 2019 fields plus each turbine's wind-direction reading, which
the controller uses (``direction_readings="auto"``); ``layout="2019"`` gives the paper's wire,
on which the controller synthesises the readings. The run's seed seeds the plant (inflow,
power noise, reading errors) and the controller (its synthetic readings), see
:mod:`robustwf.control`.

The plant runs in a fresh interpreter (``python -m robustwf.plant``, started with
:mod:`subprocess`), so a closed loop also runs inside a daemonic process such as a
``dask worker``, where :mod:`multiprocessing` may not start children.
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import os
import pickle
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from robustwf.cases import Case
from robustwf.control import VARIANTS, ControllerSettings, UpdateRecord, WindFarmController
from robustwf.errors import InputError, LinkError
from robustwf.plant.base import RunSettings
from robustwf.plant.registry import PLANTS, PlantEntry, get_plant
from robustwf.plant.wires import WireEntry, get_wire

if TYPE_CHECKING:
    import xarray as xr

    from robustwf.plant.pool import PlantPool

__all__ = [
    "DEFAULT_SOWFA_LAYOUT",
    "WINDOWS",
    "PAPER_TABLE_MW",
    "ClosedLoopRun",
    "run_closed_loop",
    "run_benchmark",
    "window_means",
    "default_jobs",
    "PLANTS",
]

#: the SOWFA field layout a closed loop's plant sends unless told otherwise: the 2019 fields
#: and each turbine's wind-direction reading
DEFAULT_SOWFA_LAYOUT = "2019+direction"

#: the paper's comparison windows [s]
WINDOWS = (
    (0.0, 600.0),
    (600.0, 900.0),
    (900.0, 1200.0),
    (1200.0, 1500.0),
    (1500.0, 1800.0),
    (0.0, 2000.0),
)

#: Doekemeijer et al. (2019) Table "Comparison": farm power [MW] per window, per controller
#: (the paper had no ``lut`` controller)
PAPER_TABLE_MW = {
    "greedy": (10.71, 9.78, 9.49, 9.54, 9.64, 10.07),
    "open-loop": (10.71, 9.71, 9.80, 9.78, 9.92, 10.21),
    "closed-loop": (10.71, 9.29, 10.44, 10.50, 10.32, 10.40),
    "robust": (10.71, 9.40, 10.49, 10.45, 10.34, 10.45),
}


def _plant_env() -> dict[str, str]:
    """The environment of a plant process: this one's, with this robustwf's folder leading
    ``PYTHONPATH``."""
    import robustwf

    env = dict(os.environ)
    root = str(Path(robustwf.__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
    return env


def _start_plant(args_path: Path, log_path: Path, pool: PlantPool | None = None,
                 **kwargs: Any) -> Any:
    """Start ``python -m robustwf.plant`` on the keywords of
    :func:`robustwf.plant.driver.run_plant`, pickled to ``args_path``.

    A fresh interpreter (not :mod:`multiprocessing`), so that a closed loop also runs inside a
    daemonic process such as a dask worker; it imports this robustwf (its folder leads
    ``PYTHONPATH``) and writes its console output to ``log_path``. With a ``pool`` the plant
    is a child forked by the pool's process instead (:mod:`robustwf.plant.pool`), which has
    already imported the plant side.
    """
    args_path.write_bytes(pickle.dumps(kwargs))
    if pool is not None:
        return pool.start(args_path, log_path)
    with open(log_path, "wb") as log:
        return subprocess.Popen([sys.executable, "-m", "robustwf.plant", str(args_path)],
                                env=_plant_env(), stdin=subprocess.DEVNULL, stdout=log,
                                stderr=subprocess.STDOUT)


def _stop(proc: Any) -> None:
    """Terminate the plant process if it still runs (killed after 10 s)."""
    if proc is not None and proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(10.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _log_tail(log_path: Path, n_lines: int = 8) -> str:
    """The last lines of the plant's console output ("" if none)."""
    try:
        text = log_path.read_text(errors="replace")
    except OSError:
        return ""
    return "\n".join(text.strip().splitlines()[-n_lines:])


@dataclass(frozen=True)
class ClosedLoopRun:
    """One controller's run.

    Parameters
    ----------
    variant
        Controller variant.
    plant
        The plant's time series (dims time, turbine): true and measured power, yaw, inflow.
    updates
        The controller's updates (estimate, yaw, wall time).
    n_exchanges
        Requests answered by the server.
    statistics
        The server's counters (held, rejected ...).
    wall_s
        Wall time of the run [s].
    paths
        Output files written.
    """

    variant: str
    plant: xr.Dataset
    updates: list[UpdateRecord]
    n_exchanges: int
    statistics: dict[str, Any]
    wall_s: float
    paths: dict[str, str] = field(default_factory=dict)

    def window_means_W(self) -> np.ndarray:
        """Mean true farm power [W] in each of :data:`WINDOWS`."""
        return window_means(self.plant)


def window_means(plant: xr.Dataset, windows=WINDOWS) -> np.ndarray:
    """Mean true farm power [W] over each window of a plant time series.

    Parameters
    ----------
    plant
        The plant time series (``true_power_W`` over time and turbine).
    windows
        ``(start, end)`` times [s]; a window without samples gives NaN.
    """
    farm = plant["true_power_W"].sum("turbine").values
    t = plant["time"].values
    out = np.full(len(windows), np.nan)
    for w, (a, b) in enumerate(windows):
        inside = (t >= a) & (t < b)
        if inside.any():
            out[w] = farm[inside].mean()
    return out


def _wire_layout(wire: WireEntry, layout: str | None) -> str | None:
    """The SOWFA field layout of a run over ``wire`` (``None`` for a wire of fixed layout)."""
    takes_layout = "layout" in inspect.signature(wire.server_class()).parameters
    if not takes_layout:
        if layout is not None:
            raise InputError("layout", f"no layout for the {wire.name!r} link (its layout is "
                             "fixed)", layout)
        return None
    from robustwf.link.protocol import get_layout

    return get_layout(DEFAULT_SOWFA_LAYOUT if layout is None else layout).name


def _check_readings(settings: ControllerSettings, wire: WireEntry, layout: str | None) -> None:
    """Refuse ``direction_readings="measured"`` on a wire whose measurements carry none."""
    from robustwf.link.protocol import DIRECTION_READING_FIELD, get_layout

    if settings.direction_readings != "measured" or layout is None:
        return
    if DIRECTION_READING_FIELD not in get_layout(layout).inputs:
        raise InputError("direction_readings", f"'synthetic' or 'auto' on the {layout!r} layout "
                         f"(it carries no {DIRECTION_READING_FIELD!r}; "
                         f"{DEFAULT_SOWFA_LAYOUT!r} does)", "measured")


def run_closed_loop(
    case: Case,
    variant: str = "robust",
    emulator: RunSettings | None = None,
    controller: ControllerSettings | None = None,
    out_dir: str | Path | None = None,
    plant: str | PlantEntry = "emulator",
    progress: Callable[[str, float], None] | None = None,
    timeout_s: float = 600.0,
    plant_options: Any = None,
    pool: PlantPool | None = None,
    link: str | WireEntry = "sowfa",
    layout: str | None = None,
) -> ClosedLoopRun:
    """Run one controller variant in closed loop over a loopback ZeroMQ link.

    The server answers in lockstep (its reply waits for the controller's update), so a run is
    reproducible: the seed of ``emulator`` fixes the inflow, the noise and the direction
    readings, and (with ``controller=None``) the controller's seed is that seed too.

    Parameters
    ----------
    case
        Farm, surrogate and controller settings.
    variant
        One of :data:`robustwf.control.VARIANTS`.
    emulator
        Run settings of the plant (:class:`~robustwf.plant.base.RunSettings`: duration, inflow,
        seed ...); an :class:`~robustwf.plant.emulator.EmulatorSettings` also gives the
        emulator's physics.
    controller
        Controller settings; default from the case with ``variant`` and the run's seed.
    out_dir
        Folder for ``<variant>_plant.nc`` and ``<variant>_link.nc``; ``None`` writes nothing
        but a temporary plant file.
    plant
        A key of :data:`robustwf.plant.registry.PLANTS` (``"emulator"``, ``"foxes"``) or an
        entry.
    progress
        Called with (variant, fraction done) about twice a second.
    timeout_s
        Longest wall time of the run [s].
    plant_options
        The plant's own settings, an instance of its entry's settings class
        (:class:`~robustwf.plant.emulator.EmulatorPhysics`,
        :class:`~robustwf.plant.foxes_plant.FoxesSettings`); default its defaults (or the
        physics of an ``EmulatorSettings``).
    pool
        A :class:`~robustwf.plant.pool.PlantPool` to fork the plant from (its imports are paid
        once for many runs); ``None`` starts a plant process of its own.
    link
        The wire, a key of :data:`robustwf.plant.wires.WIRES` (``"sowfa"``, ``"rosco"``) or an
        entry: the server class and the plant's client. ``statistics["end_of_run"]`` says how
        the server's run ended (``"all_finished"`` for ROSCO's last calls, else
        ``"stopped"``).
    layout
        The SOWFA field layout the plant sends (a key of
        :data:`robustwf.link.protocol.LAYOUTS` the plant can fill: ``"2019+direction"``, the
        default :data:`DEFAULT_SOWFA_LAYOUT`, or ``"2019"``); ``None`` for the default. Wires of
        a fixed layout (ROSCO) take none.

    Raises
    ------
    InputError
        An unknown variant; a layout for a wire of fixed layout (field ``layout``);
        ``direction_readings="measured"`` on a layout without readings (field
        ``direction_readings``).
    """
    import tempfile

    if variant not in VARIANTS:
        raise InputError("variant", f"one of {VARIANTS}", variant)
    from robustwf.plant.driver import split_settings

    entry = get_plant(plant)
    wire = get_wire(link)
    entry.check_available()  # a clear message here, not a traceback from the plant process
    run_settings, own = split_settings(entry, emulator, plant_options)
    layout = _wire_layout(wire, layout)
    settings = controller or ControllerSettings.from_case(case, variant=variant,
                                                          seed=run_settings.seed)
    if settings.variant != variant:
        settings = replace(settings, variant=variant)
    _check_readings(settings, wire, layout)
    ctrl = WindFarmController(case, settings)
    connect = wire.connect_function()
    wire_options: dict[str, Any] = {}
    if layout is not None:
        connect = functools.partial(connect, layout=layout)
        wire_options["layout"] = layout
    tmp = None
    if out_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="robustwf_")
        folder = Path(tmp.name)
    else:
        folder = Path(out_dir)
        folder.mkdir(parents=True, exist_ok=True)
    plant_path = folder / f"{variant}_plant.nc"
    # the plant writes to a name of this run alone; read from there, then published
    own_path = folder / f".{variant}_plant.{os.getpid()}-{threading.get_ident():x}.nc"
    link_path = folder / f"{variant}_link.nc" if out_dir is not None else None
    server = wire.server_class()(
        ctrl,
        case.n_turbines,
        bind="tcp://127.0.0.1:0",
        budget_s=timeout_s,
        idle_timeout_s=timeout_s,
        record=link_path,
        record_mode="overwrite",  # a run's outputs replace those of an earlier run
        flush_interval_s=5.0,
        **wire_options,
    )
    thread = threading.Thread(target=server.serve_forever, name=f"link-{variant}", daemon=True)
    start = time.perf_counter()
    thread.start()
    args_path = folder / f".{variant}_plant_args.pkl"
    log_path = folder / f".{variant}_plant.log"
    proc = None
    try:
        proc = _start_plant(args_path, log_path, pool, plant=entry, address=server.endpoint,
                            farm=case.farm, settings=run_settings, plant_settings=own,
                            out=str(own_path), connect=connect)
        n_total = run_settings.n_steps * wire.requests_per_step(case.n_turbines)
        while proc.poll() is None:
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(0.5)
            if progress is not None:
                progress(variant, min(server.statistics().n_requests / n_total, 1.0))
            if proc.poll() is None and time.perf_counter() - start > timeout_s:
                raise LinkError(f"{variant}: the plant did not finish within {timeout_s:g} s")
        if proc.returncode != 0:
            tail = _log_tail(log_path)
            raise LinkError(f"{variant}: the plant process exited with code {proc.returncode}"
                            + (f"; its last output:\n{tail}" if tail else ""))
        tail = _log_tail(log_path, 1000)
        if tail:
            sys.stderr.write(tail + "\n")
    except BaseException:
        _stop(proc)
        own_path.unlink(missing_ok=True)
        if tmp is not None:
            tmp.cleanup()
        raise
    finally:
        _stop(proc)
        args_path.unlink(missing_ok=True)
        log_path.unlink(missing_ok=True)
        server.stop()
        thread.join(30.0)
    import xarray as xr

    stats = server.statistics()
    with xr.open_dataset(own_path, engine="h5netcdf") as ds:
        plant_ds = ds.load()
    os.replace(own_path, plant_path)
    if tmp is not None:
        tmp.cleanup()
    paths = {"plant": str(plant_path)} if out_dir is not None else {}
    if link_path is not None:
        paths["link"] = str(link_path)
    return ClosedLoopRun(
        variant=variant,
        plant=plant_ds,
        updates=list(ctrl.updates),
        n_exchanges=int(stats.n_replies),
        statistics={**{k: v for k, v in vars(stats).items() if not k.startswith("_")},
                    "end_of_run": server.end_reason},
        wall_s=time.perf_counter() - start,
        paths=paths,
    )


_last_reported: dict[str, int] = {}


def _print_progress(variant: str, fraction: float) -> None:
    """A progress bar on a terminal; a line every 25 % otherwise (logs, CI)."""
    if not sys.stderr.isatty():
        quarter = int(fraction * 4)
        if _last_reported.get(variant) != quarter:
            _last_reported[variant] = quarter
            sys.stderr.write(f"{variant:>12}: {100 * fraction:5.1f} %\n")
        return
    width = 30
    filled = int(round(width * fraction))
    sys.stderr.write(
        f"\r{variant:>12} [{'#' * filled}{'.' * (width - filled)}] {100 * fraction:5.1f} %"
    )
    if fraction >= 1.0:
        sys.stderr.write("\n")
    sys.stderr.flush()


class _JointProgress:
    """Progress of runs that go on at the same time: on a terminal one line with every run's
    percentage, rewritten in place; otherwise a line per run every 25 % (logs, CI).

    Parameters
    ----------
    variants
        The runs, in the order shown.
    """

    def __init__(self, variants: tuple[str, ...]):
        self._fractions = dict.fromkeys(variants, 0.0)
        self._quarters = dict.fromkeys(variants, 0)
        self._lock = threading.Lock()
        self._tty = sys.stderr.isatty()

    def __call__(self, variant: str, fraction: float) -> None:
        """Report one run's fraction done.

        Parameters
        ----------
        variant
            The run.
        fraction
            Its fraction done [-].
        """
        with self._lock:
            self._fractions[variant] = fraction
            if not self._tty:
                quarter = int(fraction * 4)
                if self._quarters[variant] != quarter:
                    self._quarters[variant] = quarter
                    sys.stderr.write(f"{variant:>12}: {100 * fraction:5.1f} %\n")
                return
            line = "  ".join(f"{v} {100 * f:5.1f} %" for v, f in self._fractions.items())
            done = all(f >= 1.0 for f in self._fractions.values())
            sys.stderr.write(f"\r{line}" + ("\n" if done else ""))
            sys.stderr.flush()


def default_jobs() -> int:
    """Runs of :func:`run_benchmark` at the same time by default: ``min(4, 2 x cores)``.

    A closed loop in lockstep keeps about one core half busy (the plant waits for the
    controller's reply, the controller for the next request), so two runs per core fill the
    cores: on 2 cores the four controllers of ``robustwf run acc2019`` took 32 s with 2 at a
    time and 21 s with 4 (benchmarks/RESULTS_startup.md).
    """
    return max(1, min(4, 2 * (os.cpu_count() or 1)))


def run_benchmark(
    case: Case,
    variants: tuple[str, ...] = VARIANTS,
    emulator: RunSettings | None = None,
    out_dir: str | Path | None = None,
    estimator: str = "batch",
    plant: str | PlantEntry = "emulator",
    show_progress: bool = True,
    plant_options: Any = None,
    jobs: int | None = None,
    link: str | WireEntry = "sowfa",
    layout: str | None = None,
    direction_readings: str | None = None,
    on_run: Callable[[str, ClosedLoopRun], None] | None = None,
    pool: PlantPool | None = None,
) -> dict[str, ClosedLoopRun]:
    """Run several controller variants on the same seeded inflow.

    With ``jobs`` > 1 up to ``jobs`` variants run at the same time, each with its own link
    server (a thread of this process) and plant process; every run is seeded alike and
    answered in lockstep, so the results equal those of ``jobs=1`` (one after another). The
    plants are forked from one :class:`~robustwf.plant.pool.PlantPool` where the platform
    allows, so the plant side's imports are paid once. A ``lut`` run's table (when built, not
    read from a file, and not yet in this process's cache) is built in a child of that pool
    from the start, beside the other runs, and handed to the lut controller (the same table
    bit for bit: :func:`robustwf.control.keep_table`); a lut run waiting for it starts after
    the others. Every controller gets the run's seed (``emulator.seed``) as its own.

    Parameters
    ----------
    case
        Farm, surrogate and controller settings.
    variants
        Controller variants to run, each one of :data:`robustwf.control.VARIANTS`.
    emulator
        Run settings of the plant (duration, inflow, seed ...), the same for every variant.
    out_dir
        Folder for the time series of each run, as for :func:`run_closed_loop`.
    estimator
        ``"batch"`` or ``"ukf"``, the closed-loop variants' estimator.
    plant
        A key of :data:`robustwf.plant.registry.PLANTS` or an entry.
    show_progress
        Show each run's progress on standard error.
    plant_options
        The plant's own settings, as for :func:`run_closed_loop`.
    jobs
        Variants run at the same time (default :func:`default_jobs`: ``min(4, 2 x cores)``);
        1 runs them one after another.
    link
        The wire (``"sowfa"``, ``"rosco"``), as for :func:`run_closed_loop`.
    layout
        The SOWFA field layout, as for :func:`run_closed_loop` (default
        :data:`DEFAULT_SOWFA_LAYOUT`).
    direction_readings
        The controllers' readings (:data:`robustwf.control.DIRECTION_READINGS`); ``None``:
        the case's, or ``"auto"``.
    on_run
        Called with (variant, run) as each run ends (from the thread that ran it), e.g. to
        start its figure while the other runs go on.
    pool
        The :class:`~robustwf.plant.pool.PlantPool` to fork the plants (and the lut table's
        build) from, left open; default a pool of this call's own where the platform allows.

    Returns
    -------
    dict
        The run of each variant, in the order of ``variants``.

    Raises
    ------
    InputError
        ``jobs`` is not a positive integer.
    """
    jobs = default_jobs() if jobs is None else jobs
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise InputError("jobs", "a positive integer", jobs)
    variants = tuple(variants)
    concurrent = jobs > 1 and len(variants) > 1
    if not show_progress:
        progress = None
    else:
        progress = _JointProgress(variants) if concurrent else _print_progress

    from robustwf.plant.pool import PlantPool, pool_supported

    with contextlib.ExitStack() as stack:
        if pool is None and pool_supported():
            pool = stack.enter_context(PlantPool(_plant_env()))

        seed = (emulator or RunSettings()).seed

        def settings_of(variant: str) -> ControllerSettings:
            return ControllerSettings.from_case(case, variant=variant, estimator=estimator,
                                                seed=seed, direction_readings=direction_readings)

        # the lut table is built in a pool child from the start, beside the other runs
        table = _table_in_pool(pool, case, settings_of("lut")) if "lut" in variants else None

        def one(variant: str) -> ClosedLoopRun:
            settings = settings_of(variant)
            if variant == "lut" and table is not None:
                _keep_pool_table(case, settings, table)
            run = run_closed_loop(case, variant, emulator, settings, out_dir, plant, progress,
                                  plant_options=plant_options, pool=pool, link=link,
                                  layout=layout)
            if on_run is not None:
                on_run(variant, run)
            return run

        if not concurrent:
            return {variant: one(variant) for variant in variants}
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=min(jobs, len(variants)),
                                thread_name_prefix="closed-loop") as executor:
            # a lut run whose table is still being built starts last, else first (it builds
            # its table before its run), so that no run waits for a slot behind it
            first = sorted(variants, key=lambda v: (v == "lut") == (table is not None))
            futures = {variant: executor.submit(one, variant) for variant in first}
            return {variant: futures[variant].result() for variant in variants}


def _table_in_pool(pool: PlantPool | None, case: Case, settings: ControllerSettings) -> Any:
    """The ``lut`` table's build started in a child of ``pool`` (a
    :class:`~robustwf.plant.pool.PoolCall`), or ``None`` where it is read from a file, is
    already in this process's cache or there is no pool (the lut controller builds it)."""
    from robustwf.control import build_controller_table, cached_table, table_build_args

    if pool is None or settings.lut_file is not None or cached_table(case, settings):
        return None
    return pool.call(build_controller_table, *table_build_args(case, settings))


def _keep_pool_table(case: Case, settings: ControllerSettings, call: Any) -> None:
    """Wait for the pool child's table and put it in this process's cache (same bits as a
    build here); a child that ended without one leaves the build to the controller."""
    from robustwf.control import keep_table
    from robustwf.errors import RobustWFError

    try:
        table = call.result()
    except RobustWFError as exc:
        if isinstance(exc, InputError):  # the build's own error, as a build here raises it
            raise
        sys.stderr.write(f"lut: the table's build in the plant pool failed ({exc}); "
                         "building it here\n")
        return
    keep_table(case, settings, table)
