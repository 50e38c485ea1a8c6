"""Every subpackage is listed in pyproject.toml, and the shipped data files are found."""

import tomllib
from pathlib import Path

import robustwf
from robustwf.datafiles import data_path

ROOT = Path(__file__).resolve().parent.parent


def test_every_subpackage_is_listed():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    pkg_root = Path(robustwf.__file__).parent
    found = {"robustwf"} | {
        "robustwf." + ".".join(p.parent.relative_to(pkg_root).parts)
        for p in pkg_root.rglob("__init__.py") if p.parent != pkg_root
    }
    assert found <= listed, sorted(found - listed)


def test_shipped_data_is_found():
    for name in ("nrel5mw_power_thrust.csv", "nrel5mw_cpct_pitch.csv", "LICENSES.md",
                 "cases/acc2019.yaml"):
        assert data_path(name).is_file(), name
