"""Atomic file writes (a partial file never appears under its final name) and output folders
locked for one run.

Everything robustwf writes for others to read (NetCDF time series, study results, datasets)
goes through :func:`atomic_path`: the data are written to a temporary file in the target folder,
flushed to disk, and moved into place with ``os.replace``; if writing fails the temporary file
is removed and the old file, if any, is untouched.

:func:`locked_folder` holds ``<folder>/.robustwf.lock`` for the duration of a ``with`` block
(``robustwf run --out`` refuses a folder that another live run is writing to). The file holds
the owner's pid, host and start time (for the error message). On POSIX the lock is an advisory
``flock`` on that file, which the kernel drops when its process dies, so the file a killed run
leaves behind is taken over by the next run; without ``fcntl`` (Windows) the file is created
exclusively and a file whose pid no longer runs on this host is taken over.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from robustwf.errors import InputError

__all__ = ["atomic_path", "write_netcdf", "write_bytes", "NETCDF_ENGINE", "LOCK_NAME",
           "locked_folder"]

#: the NetCDF engine used throughout (needs h5py)
NETCDF_ENGINE = "h5netcdf"


def _fsync(path: str | Path, directory: bool = False) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path: str | Path, make_parents: bool = True) -> Iterator[Path]:
    """A temporary path in ``path``'s folder that replaces ``path`` when the block succeeds.

    The temporary file is removed when the block fails. It is synced before the rename and gets
    the usual permissions (``0o666`` less the umask), not ``mkstemp``'s ``0o600``.

    Parameters
    ----------
    path
        The final file name.
    make_parents
        Create missing parent folders; with ``False`` a missing folder is an error
        (``FileNotFoundError``).

    Yields
    ------
    pathlib.Path
        The temporary file to write.
    """
    path = Path(path)
    if make_parents:
        path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        _fsync(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
        _fsync(path.parent, directory=True)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_netcdf(
    dataset: Any, path: str | Path, make_parents: bool = True, **to_netcdf: Any
) -> Path:
    """Write an :class:`xarray.Dataset` to NetCDF atomically.

    Parameters
    ----------
    dataset
        The :class:`xarray.Dataset` to write.
    path
        The file name.
    make_parents
        Create missing parent folders.
    **to_netcdf
        Passed to ``Dataset.to_netcdf`` (the engine is :data:`NETCDF_ENGINE`).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    with atomic_path(path, make_parents) as tmp:
        dataset.to_netcdf(tmp, engine=NETCDF_ENGINE, **to_netcdf)
    return Path(path)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically.

    Parameters
    ----------
    path
        The file name; missing parent folders are created.
    data
        The bytes to write.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


#: name of the lock file inside the locked folder
LOCK_NAME = ".robustwf.lock"


def _owner_text() -> str:
    return json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                       "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")})


def _describe(path: Path) -> str:
    try:
        owner = json.loads(path.read_text())
        return f"pid {owner['pid']} on {owner['host']} since {owner['since']}"
    except (OSError, ValueError, KeyError, TypeError):
        return "another run"


def _refuse(field: str, folder: Path, path: Path) -> InputError:
    return InputError(field, "an output folder that no other run is writing to",
                      f"{folder} (locked by {_describe(path)}; wait for it, or choose another "
                      "folder)")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by someone else
        return True
    except OSError:
        return False
    return True


@contextlib.contextmanager
def _flock(folder: Path, path: Path, field: str) -> Iterator[Path]:
    import fcntl

    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise _refuse(field, folder, path) from None
        try:  # the holder before us may have removed the file after we opened it: retry
            if os.stat(path).st_ino == os.fstat(fd).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, _owner_text().encode())
        try:
            yield folder
        finally:
            with contextlib.suppress(OSError):
                path.unlink()
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


@contextlib.contextmanager
def _pidfile(folder: Path, path: Path, field: str) -> Iterator[Path]:
    for _ in range(2):
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            break
        except FileExistsError:
            try:
                owner = json.loads(path.read_text())
                stale = (owner.get("host") == socket.gethostname()
                         and not _pid_alive(int(owner["pid"])))
            except (OSError, ValueError, KeyError, TypeError):
                stale = False
            if not stale:
                raise _refuse(field, folder, path) from None
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
    else:
        raise _refuse(field, folder, path)
    with os.fdopen(fd, "w") as f:
        f.write(_owner_text())
    try:
        yield folder
    finally:
        with contextlib.suppress(OSError):
            path.unlink()


@contextlib.contextmanager
def locked_folder(folder: str | Path, field: str = "--out") -> Iterator[Path]:
    """Create ``folder`` if needed and hold its lock for the ``with`` block.

    Parameters
    ----------
    folder
        The output folder.
    field
        The option named in the error.

    Yields
    ------
    pathlib.Path
        The folder.

    Raises
    ------
    InputError
        Another live process holds the folder's lock (its pid, host and start time are named).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_NAME
    try:
        import fcntl  # noqa: F401  (POSIX only)
    except ImportError:
        hold = _pidfile(folder, path, field)
    else:
        hold = _flock(folder, path, field)
    with hold as locked:
        yield locked
