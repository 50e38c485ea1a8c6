"""A plant pool: one fresh interpreter that imports the plant side once and forks a child per
plant run, so that several closed loops do not each pay the imports and numba's kernel set-up.

:func:`serve_pool` is the pool process (``python -m robustwf.plant --pool``, started with
:mod:`subprocess` like a single plant, so it also starts from a daemonic dask worker). It reads
one request a line on standard input (``ID<TAB>ARGS_FILE<TAB>LOG_FILE``; ``ARGS_FILE`` as for
``python -m robustwf.plant ARGS_FILE``), forks a child that runs
:func:`robustwf.plant.driver.run_plant` on it with its console output in ``LOG_FILE``, and
writes ``started ID PID`` and, when the child ends, ``exit ID CODE`` (a negative code: killed by
that signal) on standard output. It ends when standard input closes and its children have
ended. Before its first fork it imports the driver and the SOWFA stand-in, steps a throwaway
copy of the first emulator plant once and writes its one-step time series to a scratch file, so
that the children inherit the loaded modules, numba's compiled kernels, xarray (and the dask
module xarray probes for) and the NetCDF writer.

Two more requests use the same fork: ``call<TAB>ID<TAB>TASK_FILE<TAB>LOG_FILE`` runs a pickled
``(function, args, kwargs)`` in a child and pickles its outcome to ``TASK_FILE + ".out"``
(:meth:`PlantPool.call`: a table build, figures, beside the plants; a call that comes before
the first plant is unpickled in the pool before the fork, so that the modules it imports are
imported once, for it and every later child), and
``prepare<TAB>MODULE:FUNCTION`` calls that function in the pool process itself (no fork), so
that later children inherit what it imported (:meth:`PlantPool.prepare`: matplotlib for the
figure children). A preparation waits until the pool has forked its first plant and then for a
moment without requests, or for the next ``call`` (whichever is first), so that it does not
delay the plants of a benchmark.

:class:`PlantPool` is the controller's side; :meth:`PlantPool.start` returns a
:class:`PlantHandle` with the part of :class:`subprocess.Popen`'s interface that
:func:`robustwf.closed_loop.run_closed_loop` uses. Where :func:`os.fork` does not exist
(Windows) :func:`pool_supported` is false and the closed loop starts one process per plant.

The child runs exactly the code a single plant process runs, on the same pickled keywords, so
results are the same.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import select
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import IO, Any, Callable

__all__ = ["PlantHandle", "PlantPool", "PoolCall", "pool_supported", "serve_pool",
           "shared_pool"]

#: a preparation runs once the pool has had no request for this long [s] (the plants of a
#: benchmark are requested within a moment: they start first) or before the next ``call``
_PREPARE_IDLE_S = 0.5

_shared: PlantPool | None = None
_shared_lock = threading.Lock()


def pool_supported() -> bool:
    """Whether this platform can run a :class:`PlantPool` (it needs :func:`os.fork`)."""
    return hasattr(os, "fork")


def _warm(kwargs: dict[str, Any]) -> None:
    """Import the plant side and, for the built-in emulator, step a throwaway copy of the plant
    once (loads numba's kernels); errors are left to the real run to report."""
    import robustwf.link.sowfa_standin  # noqa: F401  (imported for the children)
    from robustwf.plant.driver import split_settings
    from robustwf.plant.registry import get_plant

    with contextlib.suppress(Exception), contextlib.redirect_stdout(sys.stderr):
        entry = get_plant(kwargs.get("plant", "emulator"))
        if entry.name != "emulator":
            return
        run, own = split_settings(entry, kwargs.get("settings"), kwargs.get("plant_settings"))
        with entry.build(kwargs["farm"], run, own) as plant:
            rows = [plant.step()]
            attrs = plant.time_series_attrs()
        _warm_outputs(rows, run, attrs)


def _warm_outputs(rows: list[dict[str, Any]], run: Any, attrs: dict[str, Any]) -> None:
    """Build a plant time series of ``rows`` and write it to a scratch file: imports xarray, the
    dask module xarray probes for when it wraps arrays, and the NetCDF writer (~1.5 s of a
    plant child's CPU when each child paid them)."""
    from robustwf.io import write_netcdf
    from robustwf.plant.outputs import plant_time_series

    ds = plant_time_series(rows, run, complete=True, attrs=attrs)
    with tempfile.TemporaryDirectory(prefix="robustwf-pool-") as tmp:
        write_netcdf(ds, Path(tmp) / "warm.nc")


def _run_child(args_path: str, log_path: str) -> int:
    """The child's work: its console output to ``log_path``, then the plant run."""
    fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    code = 1
    try:
        from robustwf.plant.__main__ import main

        code = main([args_path])
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:  # the traceback goes to the log, as from a plant process
        import traceback

        traceback.print_exc()
        code = 1
    finally:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
    return code


def _run_call(task_path: str, log_path: str) -> int:
    """A ``call`` child's work: its console output to ``log_path``, the pickled ``(function,
    args, kwargs)`` of ``task_path`` called, ``("ok", value)`` or ``("error", exception)``
    pickled to ``task_path + ".out"`` (written atomically)."""
    fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    try:
        fn, args, kwargs = pickle.loads(Path(task_path).read_bytes())
        outcome: tuple[str, Any] = ("ok", fn(*args, **kwargs))
    except BaseException as exc:  # noqa: BLE001  (handed to the caller, who raises it)
        import traceback

        traceback.print_exc()
        outcome = ("error", exc)
    try:
        data = pickle.dumps(outcome)
    except Exception as exc:  # an unpicklable value or exception: its text instead
        data = pickle.dumps(("error", RuntimeError(f"{type(exc).__name__}: {exc}")))
    tmp = f"{task_path}.out.tmp"
    Path(tmp).write_bytes(data)
    os.replace(tmp, f"{task_path}.out")
    with contextlib.suppress(Exception):
        sys.stdout.flush()
        sys.stderr.flush()
    return 0 if outcome[0] == "ok" else 1


def _prepare(target: str) -> None:
    """Call ``MODULE:FUNCTION`` in the pool process (errors go to its stderr; the children
    then pay what it would have imported)."""
    import importlib

    try:
        module, _, name = target.partition(":")
        getattr(importlib.import_module(module), name)()
    except Exception as exc:  # noqa: BLE001  (a failed preparation costs time, not results)
        sys.stderr.write(f"robustwf plant pool: prepare {target!r} failed: {exc}\n")


def _fork(line: str, warmed: bool, children: dict[int, str]) -> str:
    """Fork the child of one request line (warming up first if not ``warmed``); returns
    ``"ID PID"``."""
    fields = line.rstrip("\n").split("\t")
    call = fields[0] == "call"
    job, args_path, log_path = fields[1:] if call else fields
    if not warmed:
        with contextlib.suppress(Exception):
            task = pickle.loads(Path(args_path).read_bytes())
            if not call:
                _warm(task)
            # a call's unpickling imported its function's modules here, in the pool: the
            # call's child and every later child inherit them instead of importing them again
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the child never returns into the loop
        code = 1
        try:
            code = (_run_call if call else _run_child)(args_path, log_path)
        finally:
            os._exit(code)
    children[pid] = job
    return f"{job} {pid}"


def serve_pool(stdin: IO[str] | None = None, stdout: IO[str] | None = None) -> int:
    """Run the pool process's loop (see the module docstring); returns the exit code.

    Parameters
    ----------
    stdin
        Where the requests come from (default ``sys.stdin``).
    stdout
        Where ``started``/``exit`` lines go (default ``sys.stdout``).
    """
    stdin = sys.stdin if stdin is None else stdin
    stdout = sys.stdout if stdout is None else stdout
    children: dict[int, str] = {}  # pid -> request id
    warmed = False
    open_input = True

    def say(line: str) -> None:
        stdout.write(line + "\n")
        stdout.flush()

    fd = stdin.fileno()
    pending = b""
    prepares: list[str] = []  # run once warmed, when no request came for _PREPARE_IDLE_S
    last_request = time.monotonic()
    while open_input or children:
        if open_input:
            ready, _, _ = select.select([fd], [], [], 0.05)
            if ready:
                data = os.read(fd, 65536)
                open_input = bool(data)
                pending += data
                *lines, pending = pending.split(b"\n")
                last_request = time.monotonic()
                for line in lines:
                    text = line.decode()
                    if text.startswith("prepare\t"):
                        prepares.append(text.rstrip("\n").split("\t", 1)[1])
                        continue
                    if not text.strip():
                        continue
                    call = text.startswith("call\t")
                    if call and warmed:  # a call forked after a preparation inherits it
                        while prepares:
                            _prepare(prepares.pop(0))
                    job = _fork(text, warmed=warmed, children=children)
                    warmed = warmed or not call
                    say(f"started {job}")
        else:
            select.select([], [], [], 0.05)
        if prepares and warmed and time.monotonic() - last_request > _PREPARE_IDLE_S:
            _prepare(prepares.pop(0))
        while children:
            pid, status = os.waitpid(-1, os.WNOHANG)
            if pid == 0:
                break
            job = children.pop(pid, None)
            if job is not None:
                say(f"exit {job} {os.waitstatus_to_exitcode(status)}")
    return 0


class PlantHandle:
    """One plant run of a :class:`PlantPool`, with the part of :class:`subprocess.Popen`'s
    interface the closed loop uses (``poll``, ``wait``, ``returncode``, ``terminate``,
    ``kill``).

    Parameters
    ----------
    job
        The request's id.
    """

    def __init__(self, job: str):
        self.job = job
        self.pid: int | None = None
        self.returncode: int | None = None
        self._started = threading.Event()
        self._done = threading.Event()

    def _finish(self, code: int) -> None:
        self.returncode = code
        self._started.set()
        self._done.set()

    def poll(self) -> int | None:
        """The exit code, or ``None`` while the plant runs."""
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        """Wait for the plant to end; its exit code.

        Parameters
        ----------
        timeout
            Longest wait [s]; ``None`` waits for ever.

        Raises
        ------
        subprocess.TimeoutExpired
            The plant still runs after ``timeout``.
        """
        if not self._done.wait(timeout):
            raise subprocess.TimeoutExpired(f"plant {self.job}", timeout)
        return self.returncode  # type: ignore[return-value]

    def _signal(self, sig: int) -> None:
        self._started.wait(10.0)
        if self.pid is not None and self.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, sig)

    def terminate(self) -> None:
        """Send SIGTERM to the plant."""
        self._signal(signal.SIGTERM)

    def kill(self) -> None:
        """Send SIGKILL to the plant."""
        self._signal(signal.SIGKILL)


class PoolCall:
    """A function running in a child of a :class:`PlantPool` (:meth:`PlantPool.call`).

    Parameters
    ----------
    handle
        The child's handle.
    task_path
        The pickled ``(function, args, kwargs)``; the outcome comes back in ``task_path +
        ".out"``.
    log_path
        The child's console output.
    name
        The function's name, for errors.
    """

    def __init__(self, handle: PlantHandle, task_path: Path, log_path: Path, name: str):
        self.handle = handle
        self._task = task_path
        self._log = log_path
        self._name = name

    def done(self) -> bool:
        """Whether the child has ended."""
        return self.handle.poll() is not None

    def result(self, timeout: float | None = None) -> Any:
        """The function's return value (its exception raised here, as if called here).

        Parameters
        ----------
        timeout
            Longest wait [s]; ``None`` waits for ever.

        Raises
        ------
        subprocess.TimeoutExpired
            The child still runs after ``timeout``.
        RobustWFError
            The child ended without an outcome (killed, or the pool died); the message holds
            its exit code and last output.
        """
        code = self.handle.wait(timeout)
        out = Path(f"{self._task}.out")
        try:
            status, value = pickle.loads(out.read_bytes())
        except (OSError, pickle.UnpicklingError, EOFError, ValueError):
            from robustwf.errors import RobustWFError

            try:
                tail = "\n".join(self._log.read_text(errors="replace").splitlines()[-8:])
            except OSError:
                tail = ""
            raise RobustWFError(f"{self._name} in a plant-pool child ended with code {code} "
                                "and no result" + (f"; its last output:\n{tail}" if tail
                                                   else "")) from None
        if status == "error":
            raise value
        return value


class PlantPool:
    """The controller's side of a pool process (see the module docstring); a context manager
    that ends the pool on exit.

    Parameters
    ----------
    env
        Environment of the pool process (default this one's).
    """

    def __init__(self, env: dict[str, str] | None = None):
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "robustwf.plant", "--pool"],
            env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1,
        )
        self._handles: dict[str, PlantHandle] = {}
        self._lock = threading.Lock()
        self._count = 0
        self._scratch: tempfile.TemporaryDirectory | None = None
        self._calls = 0
        self._reader = threading.Thread(target=self._read, name="plant-pool", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self._proc.stdout:  # type: ignore[union-attr]
            parts = line.split()
            if len(parts) != 3:
                continue
            kind, job, value = parts
            with self._lock:
                handle = self._handles.get(job)
            if handle is None:
                continue
            if kind == "started":
                handle.pid = int(value)
                handle._started.set()
            elif kind == "exit":
                handle._finish(int(value))
        self._proc.wait()
        code = self._proc.returncode if self._proc.returncode else -1
        with self._lock:
            pending = [h for h in self._handles.values() if h.returncode is None]
        for handle in pending:  # the pool died: so did (or will) its plants
            handle._finish(code)

    def start(self, args_path: str | Path, log_path: str | Path) -> PlantHandle:
        """Start a plant run on the pickled keywords in ``args_path``.

        Parameters
        ----------
        args_path
            Pickle of the keywords of :func:`robustwf.plant.driver.run_plant`.
        log_path
            File for the plant's console output.
        """
        return self._request("", args_path, log_path)

    def _request(self, kind: str, path: str | Path, log_path: str | Path) -> PlantHandle:
        with self._lock:
            self._count += 1
            handle = PlantHandle(str(self._count))
            self._handles[handle.job] = handle
            line = f"{handle.job}\t{path}\t{log_path}\n"
            if not self._send(f"{kind}\t{line}" if kind else line):
                handle._finish(self._proc.poll() or -1)
        return handle

    def _send(self, line: str) -> bool:
        try:
            self._proc.stdin.write(line)  # type: ignore[union-attr]
            self._proc.stdin.flush()  # type: ignore[union-attr]
        except (BrokenPipeError, OSError, ValueError):
            return False
        return True

    def call(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> PoolCall:
        """Run ``fn(*args, **kwargs)`` in a child of the pool, beside the plants.

        The child inherits the pool's imports (the plant side, numba's kernels, and whatever
        :meth:`prepare` loaded); ``fn``, the arguments and the return value travel as pickles
        (``fn`` by reference: a module-level function), so the value is the one a call here
        would return, bit for bit, when ``fn`` is deterministic.

        Parameters
        ----------
        fn
            A module-level function.
        *args, **kwargs
            Its arguments.
        """
        with self._lock:
            if self._scratch is None:
                self._scratch = tempfile.TemporaryDirectory(prefix="robustwf-pool-calls-")
            self._calls += 1
            task = Path(self._scratch.name) / f"call{self._calls}.pkl"
        task.write_bytes(pickle.dumps((fn, args, kwargs)))
        log = task.with_suffix(".log")
        return PoolCall(self._request("call", task, log), task, log,
                        getattr(fn, "__qualname__", repr(fn)))

    def prepare(self, target: str) -> None:
        """Have the pool process call ``target`` (``"MODULE:FUNCTION"``) itself, so that the
        children forked after it inherit what it imports: once the pool has forked a plant,
        at the first moment without requests or before the next :meth:`call`, whichever is
        first (see the module docstring); errors are reported on the pool's standard error and
        otherwise ignored.

        Parameters
        ----------
        target
            ``"module:function"`` of a function without arguments.
        """
        with self._lock:
            self._send(f"prepare\t{target}\n")

    @property
    def alive(self) -> bool:
        """Whether the pool process still runs and takes requests."""
        return self._proc.poll() is None and not self._proc.stdin.closed  # type: ignore

    def close(self) -> None:
        """Close the pool's input and wait for it to end (killed after 30 s)."""
        with contextlib.suppress(OSError):
            self._proc.stdin.close()  # type: ignore[union-attr]
        try:
            self._proc.wait(30.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._reader.join(5.0)
        if self._scratch is not None:
            self._scratch.cleanup()

    def __enter__(self) -> PlantPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def shared_pool(env: dict[str, str] | None = None) -> PlantPool:
    """This process's long-lived pool (started on first use, restarted if it died, closed at
    exit): a study's worker runs case after case through it, paying the plant side's imports
    once.

    Parameters
    ----------
    env
        Environment of the pool process when one is started.
    """
    global _shared
    with _shared_lock:
        if _shared is None or not _shared.alive:
            import atexit

            if _shared is None:
                atexit.register(_close_shared)
            _shared = PlantPool(env)
        return _shared


def _close_shared() -> None:
    with contextlib.suppress(Exception):
        if _shared is not None:
            _shared.close()
