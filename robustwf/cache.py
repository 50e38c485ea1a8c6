"""A cache on disk for results that take seconds to compute and depend only on their inputs and
on the code that computes them: the ``lut`` controller's yaw table
(:func:`robustwf.control.controller_table`), which ``robustwf run`` and the studies would
otherwise build again in every process.

Where: ``$ROBUSTWF_CACHE_DIR`` when set (``off``, ``0``, ``none`` or empty: no cache), else
``$XDG_CACHE_HOME/robustwf``, else ``~/.cache/robustwf``. An entry's name is a digest of its
inputs and of :func:`code_digest`: the package version, the versions of NumPy and numba, and the
bytes of every source file of the modules that compute it, so that an entry of other code is
never read (it is left behind; delete the folder to reclaim it). Entries are written atomically
(:func:`robustwf.io.write_netcdf`); one that cannot be read is treated as missing and written
again.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
from functools import lru_cache
from pathlib import Path

__all__ = ["CACHE_ENV", "cache_dir", "code_digest", "entry_path"]

#: the environment variable naming the cache folder (or switching the cache off)
CACHE_ENV = "ROBUSTWF_CACHE_DIR"

_OFF = ("", "0", "off", "none")


def cache_dir() -> Path | None:
    """The cache folder, or ``None`` when the cache is off (see the module docstring)."""
    value = os.environ.get(CACHE_ENV)
    if value is not None:
        return None if value.strip().lower() in _OFF else Path(value).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "robustwf"


@lru_cache(maxsize=None)
def code_digest(*modules: str) -> str:
    """A digest of the package version, NumPy's and numba's versions and every source file of
    ``modules`` (a package: all its ``.py`` files).

    Parameters
    ----------
    *modules
        Dotted module or package names (``"robustwf.wake"``).

    Returns
    -------
    str
        Hexadecimal SHA-256.
    """
    from importlib.metadata import PackageNotFoundError, version

    digest = hashlib.sha256()
    for dist in ("robustwf", "numpy", "numba"):
        try:
            digest.update(f"{dist}={version(dist)};".encode())
        except PackageNotFoundError:
            digest.update(f"{dist}=?;".encode())
    for name in modules:
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None:
            digest.update(f"{name}:missing;".encode())
            continue
        origin = Path(spec.origin)
        files = sorted(origin.parent.rglob("*.py")) if origin.name == "__init__.py" else [origin]
        for path in files:
            digest.update(str(path.relative_to(origin.parent)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def entry_path(kind: str, key: str, suffix: str = ".nc") -> Path | None:
    """The file of a cache entry, or ``None`` when the cache is off.

    Parameters
    ----------
    kind
        The kind of entry, a sub-folder (``"lut"``).
    key
        The entry's digest (inputs and code).
    suffix
        File name suffix.
    """
    root = cache_dir()
    return None if root is None else root / kind / f"{key}{suffix}"
