"""Access to the files shipped in ``data/`` (installed as ``robustwf/data``)."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robustwf.errors import InputError

__all__ = ["LES_POWERS", "LesSetting", "data_path", "les_powers"]

_PACKAGE = Path(__file__).resolve().parent

#: the SOWFA LES turbine powers of the acc2019 case (two yaw settings; see the file's header)
LES_POWERS = "acc2019_les_powers.csv"


def data_path(name: str) -> Path:
    """Path of a shipped data file, e.g. ``data_path("cases/acc2019.yaml")``.

    An installed wheel carries ``data/`` as ``robustwf/data`` next to this module; a source
    checkout (editable install, or tests run from the repository) has it at the top level.

    Parameters
    ----------
    name
        Path relative to ``data/``.
    """
    installed = _PACKAGE / "data"
    root = installed if installed.is_dir() else _PACKAGE.parent / "data"
    return root / name


@dataclass(frozen=True)
class LesSetting:
    """One yaw setting of an LES power table (units in brackets).

    Parameters
    ----------
    name
        The setting's name in the file (``"greedy"``, ``"yawA"``).
    x_m, y_m
        Turbine positions [m], (T,), in the file's (= the case's) turbine order.
    yaw_deg
        Yaw misalignment [deg], robustwf's (= FLORIS's) sign, (T,).
    power_W
        Time-averaged generator power [W], (T,).
    """

    name: str
    x_m: np.ndarray
    y_m: np.ndarray
    yaw_deg: np.ndarray
    power_W: np.ndarray


def les_powers(name: str = LES_POWERS) -> dict[str, LesSetting]:
    """The yaw settings of an LES power table in ``data/``, by setting name, in file order.

    The file is a CSV with ``#`` comment lines (its header explains the data) and the columns
    ``setting, turbine, x_m, y_m, yaw_deg, power_W``.

    Parameters
    ----------
    name
        Path relative to ``data/`` (default: the acc2019 SOWFA powers).

    Raises
    ------
    InputError
        The file lacks one of the columns (field ``les_powers``).
    """
    with data_path(name).open(newline="") as fh:
        rows = list(csv.DictReader(line for line in fh if not line.lstrip().startswith("#")))
    columns = ("setting", "turbine", "x_m", "y_m", "yaw_deg", "power_W")
    if not rows or any(c not in rows[0] for c in columns):
        raise InputError("les_powers", f"a CSV with columns {columns}", name)
    out: dict[str, LesSetting] = {}
    for setting in dict.fromkeys(r["setting"] for r in rows):
        sel = sorted((r for r in rows if r["setting"] == setting), key=lambda r: int(r["turbine"]))
        col = {c: np.array([float(r[c]) for r in sel]) for c in columns[2:]}
        for a in col.values():
            a.flags.writeable = False
        out[setting] = LesSetting(setting, col["x_m"], col["y_m"], col["yaw_deg"], col["power_W"])
    return out
