"""The registry of wake formulations: names to the modules that define them.

Adding a formulation is one module in :mod:`robustwf.wake.formulations` that defines
``FORMULATION`` and one line here. The names are known without importing the modules (the
command line's choices come from :func:`names` and stay cheap); a formulation is imported the
first time it is asked for.
"""

from __future__ import annotations

import importlib
from functools import lru_cache

from robustwf.errors import ConfigError

__all__ = ["FORMULATION_MODULES", "names", "get_formulation", "formulations"]

#: Module of every registered formulation, by name; the first is the default.
FORMULATION_MODULES: dict[str, str] = {
    "bastankhah2016": "robustwf.wake.formulations.bastankhah2016",
    "floris-gauss": "robustwf.wake.formulations.floris_gauss",
    "floris-gch": "robustwf.wake.formulations.floris_gch",
}


def names() -> list[str]:
    """Names of the registered formulations, the default first."""
    return list(FORMULATION_MODULES)


@lru_cache(maxsize=None)
def get_formulation(name: str):
    """The registered formulation of this name.

    Parameters
    ----------
    name
        One of :func:`names`.

    Returns
    -------
    robustwf.wake.formulation.Formulation
        The module's ``FORMULATION``.
    """
    if name not in FORMULATION_MODULES:
        raise ConfigError("model", f"one of {sorted(FORMULATION_MODULES)}", name)
    formulation = importlib.import_module(FORMULATION_MODULES[name]).FORMULATION
    if formulation.name != name:
        raise ConfigError(f"{FORMULATION_MODULES[name]}.FORMULATION.name", repr(name),
                          formulation.name)
    return formulation


def formulations() -> list:
    """Every registered formulation, in the order of :func:`names`."""
    return [get_formulation(n) for n in FORMULATION_MODULES]
