"""The link layer imports nothing above it (control < link < plant < closed_loop < studies <
commands); ``robustwf.link.cli`` is the one alias of ``robustwf.commands.serve``, kept until
``robustwf.cli`` registers the command from there."""

from __future__ import annotations

import ast
from pathlib import Path

import robustwf.link

ABOVE = ("robustwf.control", "robustwf.plant", "robustwf.closed_loop", "robustwf.studies",
         "robustwf.commands", "robustwf.cli")


def imported_modules(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_link_modules_import_nothing_above_the_link():
    folder = Path(robustwf.link.__file__).parent
    offending = {
        path.name: sorted(m for m in imported_modules(path) if m.startswith(ABOVE))
        for path in folder.glob("*.py")
        if path.name != "cli.py"
    }
    assert not {k: v for k, v in offending.items() if v}
    assert not (folder / "__main__.py").exists()
