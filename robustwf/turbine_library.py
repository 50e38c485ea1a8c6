"""The turbine library: reference turbines by name, and any windIO turbine file by path.

=============  ============================  ===========  =========  ==========================
name           turbine                       D [m]        hub [m]    source (licence)
=============  ============================  ===========  =========  ==========================
``nrel_5mw``   NREL 5 MW (with pitch table)  125.88       90         FLORIS 4.7 (BSD-3-Clause)
``iea_3.4mw``  IEA-3.4-130-RWT, land-based   130          110        IEA Task 37 (Apache-2.0)
``iea_10mw``   IEA-10.0-198-RWT, offshore    198          119        FLORIS 4.7 (BSD-3-Clause)
``iea_15mw``   IEA-15-240-RWT, offshore      242.24       150        FLORIS 4.7 (BSD-3-Clause)
``iea_22mw``   IEA-22-280-RWT, offshore      284          170        FLORIS 4.7 (BSD-3-Clause)
``dtu_10mw``   DTU 10 MW RWT                 178.3        119        PyWake (MIT)
=============  ============================  ===========  =========  ==========================

Each is a windIO turbine file in ``data/turbines/`` (power in W, thrust coefficient of the
aligned rotor, both versus hub-height wind speed); provenance and licences are in the files'
headers and ``data/LICENSES.md``. ``nrel_5mw`` (alias ``nrel5mw``) is
:func:`robustwf.turbine.nrel5mw`, whose curves equal the shipped file's and which adds the
FLORISSE_M pitch table for derating. All use FLORIS's cosine-loss operation model with
``pP = 1.88`` and the reference air density 1.225 kg/m^3 (as FLORIS's library files do).
"""

from __future__ import annotations

from pathlib import Path

from robustwf.datafiles import data_path
from robustwf.errors import ConfigError
from robustwf.turbine import Turbine, load_windio_turbine, nrel5mw

__all__ = ["LIBRARY", "turbine_names", "library_turbine", "load_turbine", "library_file"]

#: library name -> windIO turbine file in ``data/turbines/``
LIBRARY: dict[str, str] = {
    "nrel_5mw": "nrel_5mw.yaml",
    "iea_3.4mw": "iea_3.4mw.yaml",
    "iea_10mw": "iea_10mw.yaml",
    "iea_15mw": "iea_15mw.yaml",
    "iea_22mw": "iea_22mw.yaml",
    "dtu_10mw": "dtu_10mw.yaml",
}

#: other spellings of library names (FLORIS's ``turbine_type`` names and the historic one)
_ALIASES = {"nrel5mw": "nrel_5mw", "iea_3.4mw_130": "iea_3.4mw", "dtu10mw": "dtu_10mw"}


def turbine_names() -> list[str]:
    """The library's turbine names, in the order of :data:`LIBRARY`."""
    return list(LIBRARY)


def _canonical(name: str) -> str | None:
    key = name.strip().lower()
    key = _ALIASES.get(key, key)
    return key if key in LIBRARY else None


def library_file(name: str) -> Path:
    """The shipped windIO file of a library turbine.

    Parameters
    ----------
    name
        A library name (case-insensitive, FLORIS's spelling accepted: ``"iea_15MW"``).

    Raises
    ------
    ConfigError
        The name is not in the library.
    """
    key = _canonical(name)
    if key is None:
        raise ConfigError("turbine", f"a library turbine among {turbine_names()}", name)
    return data_path(f"turbines/{LIBRARY[key]}")


def library_turbine(name: str) -> Turbine:
    """A library turbine by name.

    Parameters
    ----------
    name
        A library name (case-insensitive): ``nrel_5mw`` (or ``nrel5mw``), ``iea_3.4mw``,
        ``iea_10mw``, ``iea_15mw``, ``iea_22mw``, ``dtu_10mw``.

    Raises
    ------
    ConfigError
        The name is not in the library.
    """
    path = library_file(name)
    if _canonical(name) == "nrel_5mw":
        return nrel5mw()
    return load_windio_turbine(path)


def load_turbine(spec: str | Path | Turbine, where: Path | None = None) -> Turbine:
    """A turbine from a library name or a windIO turbine YAML path.

    A string that names a library turbine is that turbine; anything else is read as a windIO
    turbine file (relative paths against ``where``'s folder when given).

    Parameters
    ----------
    spec
        Library name, path of a windIO turbine file, or a :class:`~robustwf.turbine.Turbine`
        (returned as is).
    where
        The file that named ``spec`` (a case file), for relative paths; ``None`` means the
        current directory.

    Raises
    ------
    ConfigError
        ``spec`` is neither a library name nor an existing file.
    """
    if isinstance(spec, Turbine):
        return spec
    if isinstance(spec, str) and _canonical(spec) is not None:
        return library_turbine(spec)
    path = Path(spec)
    if where is not None and not path.is_absolute():
        path = Path(where).parent / path
    if not path.is_file():
        raise ConfigError(
            "turbine", f"a library name among {turbine_names()} or a windIO turbine file",
            str(spec),
        )
    return load_windio_turbine(path)
