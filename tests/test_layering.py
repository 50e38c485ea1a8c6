"""Layering: no module of robustwf imports a module of a higher layer (issue 14, item 6).

Every module of ``robustwf/`` is parsed with :mod:`ast`; its imports are the ``import`` and
``from ... import`` statements anywhere in the file (module level, inside functions, under
``if TYPE_CHECKING:``; relative ones resolved) and the string constants that name a robustwf
module exactly (``"robustwf.commands.run"``, ``"robustwf.studies.smoke:run_case"``), which are what
lazy command and study tables hand to :func:`importlib.import_module`. Each module belongs to the
layer of its longest listed prefix (the package root ``robustwf`` only to itself). A module may
import its own layer and the layers below; a lower layer importing a higher one fails, naming
``importer -> imported``. The table is explained in ``docs/architecture.md``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "robustwf"

#: Layers from the bottom up: (name, module prefixes). The order follows issue 14 ("conventions /
#: errors < wake / turbine < solver < estimation, optimization < control < link < plant <
#: closed_loop < studies < commands") except that link sits below control: the controller
#: implements the link's interface (robustwf.link.controller's Measurements and Setpoints), and
#: the issue itself calls link/cli.py importing robustwf.control "the link layer reaching up".
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("foundation", ("robustwf", "robustwf.cache", "robustwf.conventions", "robustwf.errors",
                    "robustwf.io", "robustwf.datafiles")),
    ("physics", ("robustwf.wake", "robustwf.turbine", "robustwf.turbine_library",
                 "robustwf.farm")),
    ("solver", ("robustwf.solver", "robustwf.flowfield")),
    ("cases and data", ("robustwf.cases", "robustwf.hifi")),
    ("estimation, optimization, calibration", ("robustwf.estimation", "robustwf.optimization",
                                               "robustwf.calibration", "robustwf.aep",
                                               "robustwf.lut")),
    ("link", ("robustwf.link",)),
    ("control", ("robustwf.control",)),
    ("plant", ("robustwf.plant",)),
    ("closed loop", ("robustwf.closed_loop",)),
    ("plotting", ("robustwf.plotting",)),
    ("studies", ("robustwf.studies",)),
    ("commands", ("robustwf.commands", "robustwf.cli", "robustwf.__main__")),
)



def module_name(path: Path) -> str:
    """Dotted name of a module file under the package root."""
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def layer_of(module: str) -> int | None:
    """Index of the layer of ``module`` in :data:`LAYERS`, or None if no prefix matches."""
    best, best_len = None, -1
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            exact_only = prefix == "robustwf"
            if module == prefix or (not exact_only and module.startswith(prefix + ".")):
                if len(prefix) > best_len:
                    best, best_len = i, len(prefix)
    return best


def imports_of(module: str, source: str, is_package: bool, known: set[str]
               ) -> list[tuple[str, int]]:
    """The robustwf modules that ``source`` (module ``module``) imports, with line numbers."""
    found = []
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.append((sub if sub in known else base, node.lineno))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            target = node.value.partition(":")[0]
            if target in known and target.startswith("robustwf"):
                found.append((target, node.lineno))
    return [(name, line) for name, line in found
            if name == "robustwf" or name.startswith("robustwf.")]


def all_imports() -> list[tuple[str, str, int]]:
    """(importer, imported, line) for every robustwf import inside robustwf/."""
    known = set(MODULES)
    edges = []
    for module, path in MODULES.items():
        for imported, line in imports_of(module, path.read_text(), path.name == "__init__.py",
                                         known):
            edges.append((module, imported, line))
    return edges


def violations() -> dict[tuple[str, str], list[str]]:
    """Upward imports: (importer, imported) -> ["path:line (layer < layer)", ...]."""
    out: dict[tuple[str, str], list[str]] = {}
    for importer, imported, line in all_imports():
        low, high = layer_of(importer), layer_of(imported)
        if low is not None and high is not None and low < high:
            where = (f"{MODULES[importer].relative_to(ROOT)}:{line} ({LAYERS[low][0]} < "
                     f"{LAYERS[high][0]})")
            seen = out.setdefault((importer, imported), [])
            if where not in seen:
                seen.append(where)
    return out


def test_every_module_has_a_layer():
    missing = [m for m in MODULES if layer_of(m) is None]
    assert not missing, f"modules without a layer in LAYERS (place them): {missing}"


def test_no_lower_layer_imports_a_higher_one():
    found = violations()
    lines = [f"{a} -> {b}: {', '.join(where)}" for (a, b), where in sorted(found.items())]
    assert not lines, "lower layer imports a higher one:\n" + "\n".join(lines)


def test_every_imported_module_exists():
    known = set(MODULES)
    unknown = sorted({(a, b) for a, b, _ in all_imports() if b not in known})
    assert not unknown, f"imports of modules that are not in robustwf/: {unknown}"


SAMPLE = '''
from __future__ import annotations
import robustwf.solver
from typing import TYPE_CHECKING
from robustwf.errors import InputError
from . import ukf
from .. import control
from robustwf import plotting
if TYPE_CHECKING:
    from robustwf.closed_loop import ClosedLoopRun

def f():
    from robustwf.studies.runner import Study
    return {"run": "robustwf.commands.run", "case": "robustwf.studies.smoke:run_case",
            "text": "see robustwf.plant for the plants"}
'''


def test_the_scanner_sees_every_kind_of_import():
    known = {"robustwf", "robustwf.solver", "robustwf.errors", "robustwf.estimation",
             "robustwf.estimation.ukf", "robustwf.control", "robustwf.plotting",
             "robustwf.closed_loop", "robustwf.studies.runner", "robustwf.commands.run",
             "robustwf.studies.smoke", "robustwf.plant"}
    got = {name for name, _ in imports_of("robustwf.estimation.batch", SAMPLE, False, known)}
    assert got == {"robustwf.solver", "robustwf.errors", "robustwf.estimation.ukf",
                   "robustwf.control", "robustwf.plotting", "robustwf.closed_loop",
                   "robustwf.studies.runner", "robustwf.commands.run", "robustwf.studies.smoke"}
    in_package = imports_of("robustwf.estimation", "from . import ukf\n", True, known)
    assert [name for name, _ in in_package] == ["robustwf.estimation.ukf"]


@pytest.mark.parametrize("module, layer", [
    ("robustwf", "foundation"), ("robustwf.wake.kernel", "physics"),
    ("robustwf.studies.runner", "studies"), ("robustwf.calibration.fit",
                                            "estimation, optimization, calibration"),
    ("robustwf.plotting.calibration", "plotting"), ("robustwf.commands.run", "commands"),
])
def test_a_module_takes_the_layer_of_its_longest_prefix(module, layer):
    assert LAYERS[layer_of(module)][0] == layer
    assert layer_of("robustwf.unknown") is None


def test_the_docs_describe_the_same_layers():
    text = (ROOT / "docs" / "architecture.md").read_text()
    for name, prefixes in LAYERS:
        assert name in text, name
        for prefix in prefixes:
            assert f"`{prefix}`" in text, prefix
