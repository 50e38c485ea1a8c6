"""Access to the files shipped in ``data/`` (installed as the ``robustwf.data`` package)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["data_path"]


def data_path(name: str) -> Path:
    """Path of a shipped data file, e.g. ``data_path("cases/acc2019.yaml")``.

    Installed wheels carry ``data/`` as ``robustwf.data``; an editable install reads the
    repository's ``data/`` folder directly.
    """
    try:
        root = Path(str(resources.files("robustwf.data")))
    except ModuleNotFoundError:
        root = Path(__file__).resolve().parent.parent / "data"
    return root / name
