"""The study runner: a declared grid of cases, run on dask.distributed, gathered into xarray.

A :class:`Study` names a pure case function by its import path (``"package.module:function"``,
so that any dask worker with robustwf installed can import it), the grid of its coordinates
(``dims``, their cartesian product is the set of cases) and the fixed keyword settings passed to
every case. :func:`run_study` runs the cases that are not stored yet:

``out/cases/<key>.nc``
    One finished case (its outputs, coordinates and wall time), written atomically (temporary
    file, then :func:`os.replace`) by the client as soon as the case completes, so an
    interrupted study resumes where it stopped: a rerun skips every stored case. A stored
    case that cannot be read back (a corrupt or foreign file) is moved aside to
    ``<key>.nc.corrupt`` and run again.
``out/cases/<key>.error.json``
    One failed case: its coordinates, the exception's type and message and the traceback. A
    failure does not stop the study; a rerun tries the case again (``retry_failed``).
``out/<name>.nc``
    The gathered :class:`xarray.Dataset` over the study's dimensions (plus each array output's
    own dimensions); a failed or missing case is NaN, and the ``error`` variable holds its
    message (``""`` where the case succeeded). The study's configuration is in the attributes.

The key of a case is a hash of the study's name, case function, settings and the case's
coordinates, so changing a setting never reuses stale results.

Scheduler: ``None`` starts a :class:`distributed.LocalCluster` on this machine (one
single-threaded worker process per core by default); a ``tcp://HOST:PORT`` address, or the path
of a scheduler file (``dask scheduler --scheduler-file FILE``), sends the same study to an
existing cluster, whose workers need robustwf installed. The client writes every file, so the
workers need no shared file system.

Stopping a study: the LocalCluster's processes live and die with the study. SIGINT or SIGTERM
of the study process cancels its cases, closes the cluster and ends :func:`run_study` with a
:class:`StudyInterrupted` (one line on the command line; every case stored so far is kept and
a rerun resumes). Each worker process of the LocalCluster leads a process group of its own
(with the processes it starts, such as a closed loop's plant) watched by a small ``sh``
watchdog that kills the group within about a second of the study process or the worker being
gone (a SIGKILL or a crash of the study, the cluster closing). The workers of an existing
cluster are not touched.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import json
import math
import os
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from itertools import product
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from robustwf.errors import DataError, InputError, RobustWFError
from robustwf.io import write_bytes, write_netcdf

__all__ = [
    "CaseOutcome",
    "Study",
    "StudyProgress",
    "StudyInterrupted",
    "StudyResult",
    "case_key",
    "execute_case",
    "gather",
    "import_path",
    "open_study",
    "run_study",
]

#: version of the on-disk layout of case files and gathered datasets
LAYOUT_VERSION = 1


def _jsonable(name: str, value: Any) -> Any:
    """``value`` as plain JSON types (NumPy scalars and arrays converted); raise InputError if
    it cannot be written as JSON."""
    def convert(v: Any) -> Any:
        if isinstance(v, np.ndarray):
            return [convert(x) for x in v.tolist()]
        if isinstance(v, np.generic):
            return v.item()
        if isinstance(v, Mapping):
            return {str(k): convert(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [convert(x) for x in v]
        return v

    converted = convert(value)
    try:
        json.dumps(converted, allow_nan=True)
    except (TypeError, ValueError) as err:
        raise InputError(name, "JSON-serialisable values (numbers, strings, lists, mappings)",
                         value) from err
    return converted


def import_path(path: str) -> Callable[..., Any]:
    """The callable named by ``"package.module:function"``.

    Parameters
    ----------
    path
        ``"package.module:function"``.

    Raises
    ------
    InputError
        The path is malformed, the module cannot be imported or has no such attribute.
    """
    if not isinstance(path, str) or path.count(":") != 1:
        raise InputError("run_case", "an import path 'package.module:function'", path)
    module_name, attr = path.split(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise InputError("run_case", "an importable module", module_name) from err
    func = getattr(module, attr, None)
    if not callable(func):
        raise InputError("run_case", f"a callable '{attr}' in module {module_name}", path)
    return func


@dataclass(frozen=True)
class Study:
    """A declared grid of cases.

    Parameters
    ----------
    name
        Name of the study; the gathered file is ``<out>/<name>.nc``.
    run_case
        Import path of the case function, ``"package.module:function"``. It is called as
        ``run_case(**coords, **settings)`` and returns a mapping of output name to a number, a
        string or an array (whose dimensions ``output_dims`` names). It must be pure: the same
        arguments give the same outputs (random generators are seeded from the arguments).
    dims
        Dimension name -> coordinate values (numbers or strings), in the order of the gathered
        Dataset's dimensions; the cases are their cartesian product.
    settings
        Fixed keyword arguments of every case (JSON-serialisable).
    output_dims
        Output name -> the names of its own dimensions, for array outputs.
    output_coords
        Coordinate values of every dimension used in ``output_dims``.
    units
        Output name -> units, written as the variables' ``units`` attributes.
    size
        The size this study was built at (``"tiny"``, ``"medium"``, ``"full"`` or free text).
    description
        One paragraph, written into the Dataset's attributes.
    """

    name: str
    run_case: str
    dims: Mapping[str, Sequence[Any]]
    settings: Mapping[str, Any] = field(default_factory=dict)
    output_dims: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    output_coords: Mapping[str, Sequence[Any]] = field(default_factory=dict)
    units: Mapping[str, str] = field(default_factory=dict)
    size: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or os.sep in self.name:
            raise InputError("name", "a non-empty file-name-safe string", self.name)
        if not isinstance(self.run_case, str) or self.run_case.count(":") != 1:
            raise InputError("run_case", "an import path 'package.module:function'",
                             self.run_case)
        if not isinstance(self.dims, Mapping) or not self.dims:
            raise InputError("dims", "a non-empty mapping of dimension name to values",
                             self.dims)
        dims: dict[str, list[Any]] = {}
        for dim, values in self.dims.items():
            vals = _jsonable(f"dims.{dim}", list(values))
            if not vals:
                raise InputError(f"dims.{dim}", "at least one coordinate value", values)
            if not all(isinstance(v, (int, float, str)) and not isinstance(v, bool)
                       for v in vals):
                raise InputError(f"dims.{dim}", "numbers or strings", values)
            if len({json.dumps(v) for v in vals}) != len(vals):
                raise InputError(f"dims.{dim}", "distinct coordinate values", values)
            dims[str(dim)] = vals
        settings = _jsonable("settings", dict(self.settings))
        clash = set(settings) & set(dims)
        if clash:
            raise InputError("settings", "names distinct from the dimensions", sorted(clash))
        output_dims = {str(k): tuple(str(d) for d in v) for k, v in self.output_dims.items()}
        output_coords = {str(k): _jsonable(f"output_coords.{k}", list(v))
                         for k, v in self.output_coords.items()}
        for name, odims in output_dims.items():
            for d in odims:
                if d in dims:
                    raise InputError(f"output_dims.{name}", "dimensions distinct from the "
                                     "study's", d)
                if d not in output_coords:
                    raise InputError(f"output_coords.{d}", f"coordinate values of '{d}' "
                                     f"(used by output '{name}')", None)
        object.__setattr__(self, "dims", dims)
        object.__setattr__(self, "settings", settings)
        object.__setattr__(self, "output_dims", output_dims)
        object.__setattr__(self, "output_coords", output_coords)
        object.__setattr__(self, "units", {str(k): str(v) for k, v in self.units.items()})

    @property
    def shape(self) -> tuple[int, ...]:
        """Number of coordinate values per dimension."""
        return tuple(len(v) for v in self.dims.values())

    @property
    def n_cases(self) -> int:
        """Number of cases: the product of the dimensions' lengths."""
        return math.prod(self.shape)

    def cases(self) -> Iterator[dict[str, Any]]:
        """The coordinates of every case, in C order of ``dims``."""
        names = list(self.dims)
        for values in product(*self.dims.values()):
            yield dict(zip(names, values, strict=False))

    def key(self, coords: Mapping[str, Any]) -> str:
        """The key (file stem) of the case at ``coords``; see :func:`case_key`.

        Parameters
        ----------
        coords
            The case's coordinates, one value per study dimension.
        """
        return case_key(self, coords)

    def config(self) -> dict[str, Any]:
        """The study's configuration as a JSON-ready mapping."""
        return {"name": self.name, "run_case": self.run_case, "dims": dict(self.dims),
                "settings": dict(self.settings), "output_dims": dict(self.output_dims),
                "output_coords": dict(self.output_coords), "units": dict(self.units),
                "size": self.size, "description": self.description,
                "layout_version": LAYOUT_VERSION}


def case_key(study: Study, coords: Mapping[str, Any]) -> str:
    """A 20-hex-digit hash of the study's name, case function, settings and ``coords``.

    Parameters
    ----------
    study
        The study.
    coords
        The case's coordinates, one value per study dimension.
    """
    payload = json.dumps({"study": study.name, "run_case": study.run_case,
                          "settings": study.settings,
                          "coords": _jsonable("coords", dict(coords)),
                          "layout": LAYOUT_VERSION}, sort_keys=True, allow_nan=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:20]


@dataclass(frozen=True)
class CaseOutcome:
    """What one case returned (built on the worker, stored by the client).

    Parameters
    ----------
    coords
        The case's coordinates.
    outputs
        Output name -> float, string or float array; empty when the case failed.
    wall_s
        Wall time of the case function [s].
    error
        ``""`` on success, else ``"ExceptionType: message"``.
    traceback
        The formatted traceback of a failure.
    worker
        Host name and process id that ran the case.
    """

    coords: dict[str, Any]
    outputs: dict[str, Any]
    wall_s: float
    error: str = ""
    traceback: str = ""
    worker: str = ""

    @property
    def ok(self) -> bool:
        """Whether the case succeeded."""
        return not self.error


def _clean_outputs(raw: Any, output_dims: Mapping[str, tuple[str, ...]],
                   output_coords: Mapping[str, Sequence[Any]]) -> dict[str, Any]:
    if not isinstance(raw, Mapping):
        raise InputError("run_case result", "a mapping of output name to value",
                         type(raw).__name__)
    out: dict[str, Any] = {}
    for name, value in raw.items():
        name = str(name)
        if name in ("error", "wall_s"):
            raise InputError(f"output '{name}'", "a name other than 'error' and 'wall_s' "
                             "(reserved by the runner)", name)
        if isinstance(value, str):
            out[name] = value
            continue
        arr = np.asarray(value)
        if arr.dtype.kind not in "biuf":
            raise InputError(f"output '{name}'", "a number, a string or a numeric array",
                             type(value).__name__)
        arr = arr.astype(float)
        dims = output_dims.get(name, ())
        expected = tuple(len(output_coords[d]) for d in dims)
        if arr.shape != expected:
            raise InputError(f"output '{name}'", f"shape {expected} (dims {dims})", arr.shape)
        out[name] = float(arr) if arr.ndim == 0 else arr
    return out


def execute_case(run_case: str, coords: dict[str, Any], settings: dict[str, Any],
                 output_dims: Mapping[str, tuple[str, ...]] | None = None,
                 output_coords: Mapping[str, Sequence[Any]] | None = None) -> CaseOutcome:
    """Run one case and catch its failure (runs on a dask worker).

    Parameters
    ----------
    run_case
        Import path of the case function.
    coords, settings
        Its keyword arguments.
    output_dims, output_coords
        The study's declared array outputs, to check the outputs' shapes.

    Returns
    -------
    CaseOutcome
        With ``error`` set (and no outputs) if the function raised or returned malformed
        outputs.
    """
    import socket

    worker = f"{socket.gethostname()}:{os.getpid()}"
    start = time.perf_counter()
    try:
        func = import_path(run_case)
        raw = func(**coords, **settings)
        outputs = _clean_outputs(raw, output_dims or {}, output_coords or {})
    except Exception as err:  # noqa: BLE001 - a failed case is a result, not a crash of the study
        return CaseOutcome(dict(coords), {}, time.perf_counter() - start,
                           f"{type(err).__name__}: {err}", traceback.format_exc(), worker)
    return CaseOutcome(dict(coords), outputs, time.perf_counter() - start, "", "", worker)


# ----------------------------------------------------------------------------- storage
def _case_dataset(study: Study, key: str, outcome: CaseOutcome) -> xr.Dataset:
    data = {}
    for name, value in outcome.outputs.items():
        dims = study.output_dims.get(name, ())
        attrs = {"units": study.units[name]} if name in study.units else {}
        if isinstance(value, str):
            data[name] = ((), np.array(value, dtype=object), attrs)
        else:
            data[name] = (dims, np.asarray(value, dtype=float), attrs)
    attrs = {"study": study.name, "key": key, "coords": json.dumps(outcome.coords),
             "wall_s": float(outcome.wall_s), "worker": outcome.worker,
             "finished": datetime.now(UTC).isoformat(timespec="seconds")}
    return xr.Dataset(data, attrs=attrs)


def _store(study: Study, cases_dir: Path, key: str, outcome: CaseOutcome) -> None:
    error_path = cases_dir / f"{key}.error.json"
    if outcome.ok:
        write_netcdf(_case_dataset(study, key, outcome), cases_dir / f"{key}.nc")
        error_path.unlink(missing_ok=True)
    else:
        record = {"study": study.name, "key": key, "coords": outcome.coords,
                  "error": outcome.error, "traceback": outcome.traceback,
                  "wall_s": outcome.wall_s, "worker": outcome.worker,
                  "failed": datetime.now(UTC).isoformat(timespec="seconds")}
        write_bytes(error_path, json.dumps(record, indent=1).encode())


def gather(study: Study, out: str | Path) -> xr.Dataset:
    """Gather the stored cases of ``study`` under ``out`` into one Dataset (nothing is run).

    Parameters
    ----------
    study
        The study.
    out
        The study's output folder (cases under ``out/cases``).

    Returns
    -------
    xarray.Dataset
        Every output over ``(*study.dims, *its output dims)``, NaN (or ``""``) where a case
        failed or is missing; ``error`` (study dims) holds ``""`` for a finished case, the
        error message of a failed one and ``"missing"`` for one not run; ``wall_s`` (study
        dims) [s]. Attributes: ``study`` (the configuration as JSON), ``study_name``, ``size``,
        ``n_cases``, ``n_finished``, ``n_failed``, ``n_missing``.
    """
    cases_dir = Path(out) / "cases"
    shape = study.shape
    dim_names = list(study.dims)
    index = {d: {json.dumps(v): i for i, v in enumerate(vals)} for d, vals in study.dims.items()}
    error = np.full(shape, "missing", dtype=object)
    wall = np.full(shape, np.nan)
    arrays: dict[str, np.ndarray] = {}
    kinds: dict[str, str] = {}
    for coords in study.cases():
        key = study.key(coords)
        pos = tuple(index[d][json.dumps(coords[d])] for d in dim_names)
        path = cases_dir / f"{key}.nc"
        if path.is_file():
            with xr.open_dataset(path, engine="h5netcdf") as ds:
                ds = ds.load()
            for name, da in ds.data_vars.items():
                name = str(name)
                if name not in arrays:
                    if da.dtype.kind in "OUS":
                        arrays[name], kinds[name] = np.full(shape, "", dtype=object), "str"
                    else:
                        extra = tuple(len(study.output_coords[d]) for d in
                                      study.output_dims.get(name, ()))
                        arrays[name], kinds[name] = np.full(shape + extra, np.nan), "float"
                value = da.values
                if kinds[name] == "str":
                    arrays[name][pos] = str(value.item() if hasattr(value, "item") else value)
                else:
                    arrays[name][pos] = value
            error[pos] = ""
            wall[pos] = float(ds.attrs.get("wall_s", np.nan))
            continue
        err_path = cases_dir / f"{key}.error.json"
        if err_path.is_file():
            record = json.loads(err_path.read_text())
            error[pos] = str(record.get("error", "unknown error"))
            wall[pos] = float(record.get("wall_s", np.nan))
    data: dict[str, Any] = {}
    for name, arr in arrays.items():
        dims = tuple(dim_names) + tuple(study.output_dims.get(name, ()))
        attrs = {"units": study.units[name]} if name in study.units else {}
        data[name] = (dims, arr, attrs)
    data["error"] = (tuple(dim_names), error.astype(str).astype(object),
                     {"long_name": "error of the case ('' finished, 'missing' not run)"})
    data["wall_s"] = (tuple(dim_names), wall, {"units": "s", "long_name": "wall time of the case"})
    coords: dict[str, Any] = {d: list(v) for d, v in study.dims.items()}
    for name, odims in study.output_dims.items():
        if name in arrays:
            for d in odims:
                coords[d] = list(study.output_coords[d])
    n_failed = int(np.count_nonzero((error != "") & (error != "missing")))
    n_missing = int(np.count_nonzero(error == "missing"))
    from robustwf import __version__

    attrs = {"study": json.dumps(study.config()), "study_name": study.name, "size": study.size,
             "description": study.description, "n_cases": study.n_cases,
             "n_finished": study.n_cases - n_failed - n_missing, "n_failed": n_failed,
             "n_missing": n_missing, "robustwf_version": __version__,
             "created": datetime.now(UTC).isoformat(timespec="seconds")}
    return xr.Dataset(data, coords=coords, attrs=attrs)


# ----------------------------------------------------------------------------- progress
@dataclass(frozen=True)
class StudyProgress:
    """Where a running study stands: counts of cases and the elapsed wall time [s].

    Parameters
    ----------
    study
        The study's name.
    n_cases
        Cases in the study.
    n_cached
        Cases stored before this run.
    n_done
        Cases run so far.
    n_failed
        Of those, the failed ones.
    elapsed_s
        Wall time so far [s].
    """

    study: str
    n_cases: int
    n_cached: int
    n_done: int
    n_failed: int
    elapsed_s: float

    @property
    def n_to_run(self) -> int:
        """Cases this run has to run: those not stored before."""
        return self.n_cases - self.n_cached

    def line(self) -> str:
        """One line of text: ``study: done/to run (failed, cached), elapsed, remaining``."""
        run = self.n_done
        eta = ""
        if 0 < run < self.n_to_run:
            eta = f", ~{self.elapsed_s / run * (self.n_to_run - run):.0f} s left"
        return (f"{self.study}: {run}/{self.n_to_run} cases run ({self.n_failed} failed, "
                f"{self.n_cached} stored before), {self.elapsed_s:.0f} s{eta}")


def _print_progress(p: StudyProgress) -> None:
    """One line rewritten in place on a terminal; otherwise (logs, CI) a line per tenth of the
    cases and at the end."""
    done = p.n_done >= p.n_to_run
    if sys.stderr.isatty():
        sys.stderr.write("\r" + p.line() + " " * 4 + ("\n" if done else ""))
    elif done or p.n_to_run < 10 or p.n_done % max(p.n_to_run // 10, 1) == 0:
        sys.stderr.write(p.line() + "\n")
    sys.stderr.flush()


@dataclass(frozen=True)
class StudyResult:
    """The outcome of :func:`run_study`.

    Parameters
    ----------
    dataset
        The gathered Dataset (see :func:`gather`).
    path
        Where it was written (``<out>/<name>.nc``).
    n_cases, n_run, n_cached, n_failed
        Cases in the grid, run now, found stored, failed (now or stored as failed and not
        retried).
    wall_s
        Wall time of :func:`run_study` [s].
    scheduler
        Address of the scheduler used.
    """

    dataset: xr.Dataset
    path: Path
    n_cases: int
    n_run: int
    n_cached: int
    n_failed: int
    wall_s: float
    scheduler: str


class StudyInterrupted(RobustWFError):
    """A study stopped by SIGINT or SIGTERM; the cases stored until then are kept. Its message
    says, in one line, what happened and what was kept."""


def _readable_case(path: Path, key: str) -> bool:
    """Whether the stored case file opens as a NetCDF dataset of this case's key."""
    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            return ds.attrs.get("key") == key
    except Exception:  # noqa: BLE001 - any failure to read it back means: run it again
        return False


def _set_aside(path: Path) -> None:
    """Move an unreadable stored case out of the way (kept for inspection)."""
    with contextlib.suppress(OSError):
        os.replace(path, path.with_name(path.name + ".corrupt"))


# ----------------------------------------------------------------------------- scheduler
#: the watchdog of one worker: waits while the study and the worker live, then kills the
#: worker's process group (the worker and everything it started, e.g. closed-loop plants)
_WATCHDOG = ("while kill -0 {study} 2>/dev/null && kill -0 {worker} 2>/dev/null; do sleep 0.5; "
             "done; kill -KILL -{worker} 2>/dev/null")


def _guard_worker(study_pid: int) -> int:
    """Tie a worker of the study's own LocalCluster to the study (POSIX; runs on the worker).

    The worker becomes the leader of a process group of its own, which the processes it starts
    (a closed loop's plant, a plant pool) inherit, and starts a watchdog ``sh`` in a session of
    its own that kills that whole group as soon as the study process or the worker is gone:
    nothing of a study outlives it, whether it was stopped by SIGINT/SIGTERM (the cluster
    closes its workers) or killed.

    Parameters
    ----------
    study_pid
        Pid of the study process.

    Returns
    -------
    int
        The worker's pid (0 where the platform has no process groups).
    """
    if os.name != "posix":
        return 0
    import subprocess

    worker = os.getpid()
    with contextlib.suppress(OSError):
        os.setpgid(0, 0)
    subprocess.Popen(["sh", "-c", _WATCHDOG.format(study=int(study_pid), worker=worker)],
                     start_new_session=True, stdin=subprocess.DEVNULL,
                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return worker


@contextlib.contextmanager
def _stop_on_signals() -> Iterator[None]:
    """Within the block SIGTERM raises KeyboardInterrupt like SIGINT (main thread only), so
    both unwind through the cluster's shutdown; the previous handler is restored after."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt(signal.Signals(signum).name)

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _dask() -> Any:
    try:
        import distributed
    except ImportError as err:
        raise InputError("scheduler", "dask.distributed installed (pip install "
                         "'robustwf[dask]')", "distributed not importable") from err
    return distributed


@contextlib.contextmanager
def _client(scheduler: Any, n_workers: int | None, threads_per_worker: int,
            processes: bool) -> Iterator[Any]:
    """A :class:`distributed.Client`: the given one, one connected to an address or scheduler
    file, or one on a new LocalCluster (closed on exit)."""
    distributed = _dask()
    if isinstance(scheduler, distributed.Client):
        yield scheduler
        return
    if scheduler is None:
        n = n_workers if n_workers is not None else max(os.cpu_count() or 1, 1)
        if int(n) < 1 or int(threads_per_worker) < 1:
            raise InputError("n_workers/threads_per_worker", "positive integers",
                             (n_workers, threads_per_worker))
        # daemonic worker processes, as `dask worker` starts them: the closed loop starts its
        # plant with subprocess, which they allow
        cluster = distributed.LocalCluster(n_workers=int(n),
                                           threads_per_worker=int(threads_per_worker),
                                           processes=processes, dashboard_address=":0")
        try:
            with distributed.Client(cluster) as client:
                if processes:
                    client.run(_guard_worker, os.getpid())
                yield client
        finally:
            cluster.close()
        return
    text = str(scheduler)
    if "://" in text:
        with distributed.Client(text) as client:
            yield client
        return
    path = Path(text)
    if path.is_file():
        with distributed.Client(scheduler_file=str(path)) as client:
            yield client
        return
    raise InputError("scheduler", "a scheduler address (tcp://HOST:8786), an existing "
                     "scheduler file, a distributed.Client or None", scheduler)


def run_study(study: Study, out: str | Path, scheduler: Any = None,
              progress: bool | Callable[[StudyProgress], None] = True,
              retry_failed: bool = True, n_workers: int | None = None,
              threads_per_worker: int = 2, processes: bool = True) -> StudyResult:
    """Run the cases of ``study`` that are not stored yet, then gather every case.

    Parameters
    ----------
    study
        The study.
    out
        Output folder: ``cases/`` (one file per case) and ``<name>.nc``.
    scheduler
        ``None`` (a LocalCluster here), a scheduler address ``tcp://HOST:PORT``, a scheduler
        file, or a :class:`distributed.Client`.
    progress
        ``True`` prints a counter line on stderr, ``False`` nothing; a callable receives a
        :class:`StudyProgress` after each finished case.
    retry_failed
        Run again the cases stored as failed (default); ``False`` keeps their errors.
    n_workers, threads_per_worker, processes
        The LocalCluster's workers (default one per core), threads per worker (default 2: a
        closed-loop case keeps a core only about half busy, its plant and its controller
        waiting for each other in lockstep, so two cases per core keep the cores busy) and
        whether the workers are processes (``False``: threads of this process). Ignored for
        an existing cluster.

    Returns
    -------
    StudyResult
    """
    if not isinstance(study, Study):
        raise InputError("study", "a Study", type(study).__name__)
    start = time.perf_counter()
    out = Path(out)
    cases_dir = out / "cases"
    cases_dir.mkdir(parents=True, exist_ok=True)
    pending: list[tuple[str, dict[str, Any]]] = []
    n_cached = n_failed_kept = 0
    for coords in study.cases():
        key = study.key(coords)
        stored = cases_dir / f"{key}.nc"
        if stored.is_file() and not _readable_case(stored, key):
            _set_aside(stored)
        if stored.is_file():
            n_cached += 1
        elif (cases_dir / f"{key}.error.json").is_file() and not retry_failed:
            n_cached += 1
            n_failed_kept += 1
        else:
            pending.append((key, coords))
    report = _print_progress if progress is True else (progress or None)
    n_done = n_failed = 0
    address = "none"
    if pending:
        distributed = _dask()
        import_path(study.run_case)  # fail early, here, on a bad import path
        try:
            with _stop_on_signals(), _client(scheduler, n_workers, threads_per_worker,
                                             processes) as client:
                address = str(client.scheduler.address)
                futures = {}
                for key, coords in pending:
                    fut = client.submit(execute_case, study.run_case, coords, dict(study.settings),
                                        dict(study.output_dims), dict(study.output_coords),
                                        key=f"{study.name}-{key}", pure=False, retries=0)
                    futures[fut] = (key, coords)
                if report is not None:
                    report(StudyProgress(study.name, study.n_cases, n_cached, 0, 0,
                                         time.perf_counter() - start))
                try:
                    for fut in distributed.as_completed(list(futures)):
                        key, coords = futures[fut]
                        try:
                            outcome = fut.result()
                        except Exception as err:  # noqa: BLE001 - the worker died or the task was lost
                            outcome = CaseOutcome(coords, {}, float("nan"),
                                                  f"{type(err).__name__}: {err}",
                                                  traceback.format_exc(), "")
                        _store(study, cases_dir, key, outcome)
                        n_done += 1
                        n_failed += 0 if outcome.ok else 1
                        if report is not None:
                            report(StudyProgress(study.name, study.n_cases, n_cached, n_done,
                                                 n_failed, time.perf_counter() - start))
                        fut.release()
                except BaseException:
                    client.cancel(list(futures))
                    raise
        except KeyboardInterrupt as err:
            raise StudyInterrupted(
                f"{study.name}: interrupted ({err or 'SIGINT'}); {n_done} case(s) run and "
                f"stored in {cases_dir} ({n_cached} stored before), {len(pending) - n_done} "
                "not run: run it again to resume") from None
    dataset = gather(study, out)
    path = out / f"{study.name}.nc"
    write_netcdf(dataset, path)
    return StudyResult(dataset=dataset, path=path, n_cases=study.n_cases, n_run=n_done,
                       n_cached=n_cached, n_failed=n_failed + n_failed_kept,
                       wall_s=time.perf_counter() - start, scheduler=address)


def open_study(path: str | Path) -> xr.Dataset:
    """Load a gathered study Dataset written by :func:`run_study`.

    Parameters
    ----------
    path
        The study's NetCDF file.

    Raises
    ------
    DataError
        The file does not exist or has no study configuration.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError("study file", "an existing NetCDF file", str(path))
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        ds = ds.load()
    if "study" not in ds.attrs:
        raise DataError("study file", "a 'study' attribute (a file written by run_study)",
                        str(path))
    return ds
