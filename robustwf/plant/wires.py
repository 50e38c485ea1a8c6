"""The wires a plant talks to the controller over: SOWFA's and ROSCO's (one plant, two wires).

:data:`WIRES` maps a wire's name (``robustwf run --link``) to a :class:`WireEntry`: the server
class the closed loop serves the controller with and the ``connect(address, n_turbines, *,
timeout_s, seed)`` function the plant's driver (:func:`robustwf.plant.driver.run_plant`) makes
its client with. Entries name both by import path (``"module:attribute"``), so that the registry
imports nothing heavy (``robustwf run --help`` stays fast) and an entry pickles into a plant
process. The clients are in :mod:`robustwf.plant.wire_clients`.

``sowfa``
    The SOWFA stand-in (:func:`robustwf.plant.driver.sowfa_client`, the 2019 field layout)
    against :class:`~robustwf.link.server.LinkServer`: one request per step.
``rosco``
    One ROSCO per turbine (:func:`robustwf.plant.wire_clients.rosco_client`) against
    :class:`~robustwf.link.rosco_server.LockstepRoscoServer`: one call per turbine and step,
    answered when the step is complete, with absolute headings (SOWFA's set-points).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

from robustwf.errors import InputError

__all__ = ["WIRES", "WireEntry", "get_wire"]


@dataclass(frozen=True)
class WireEntry:
    """One registered wire.

    Parameters
    ----------
    name
        The registry name (``--link`` choice).
    server
        ``"module:Class"`` of the server, built as ``Class(controller, n_turbines, bind=...,
        budget_s=..., idle_timeout_s=..., record=..., flush_interval_s=...)``.
    connect
        ``"module:function"`` making the plant's client, ``f(address, n_turbines, *,
        timeout_s, seed)``.
    per_turbine_calls
        Whether the wire makes one request per turbine and step (ROSCO) rather than one per
        step (SOWFA).
    summary
        One line for help texts.
    """

    name: str
    server: str
    connect: str
    per_turbine_calls: bool = False
    summary: str = ""

    def server_class(self) -> type:
        """The server's class."""
        return _resolve(self.server)

    def connect_function(self) -> Any:
        """The function that makes the plant's client."""
        return _resolve(self.connect)

    def requests_per_step(self, n_turbines: int) -> int:
        """Requests the server answers per plant step.

        Parameters
        ----------
        n_turbines
            Number of turbines.
        """
        return int(n_turbines) if self.per_turbine_calls else 1


def _resolve(path: str) -> Any:
    module, _, attribute = path.partition(":")
    return getattr(importlib.import_module(module), attribute)


#: The wires by name.
WIRES: dict[str, WireEntry] = {
    "sowfa": WireEntry(
        "sowfa",
        server="robustwf.link.server:LinkServer",
        connect="robustwf.plant.driver:sowfa_client",
        summary="SOWFA's wire (2019 field layout, one request per step)",
    ),
    "rosco": WireEntry(
        "rosco",
        server="robustwf.link.rosco_server:LockstepRoscoServer",
        connect="robustwf.plant.wire_clients:rosco_client",
        per_turbine_calls=True,
        summary="ROSCO's wire (FAST.Farm, OpenFAST: one call per turbine and step)",
    ),
}


def get_wire(name: str | WireEntry) -> WireEntry:
    """The registered wire of ``name`` (an entry is returned as it is).

    Parameters
    ----------
    name
        A key of :data:`WIRES` or an entry.

    Raises
    ------
    InputError
        For an unknown name (field ``link``).
    """
    if isinstance(name, WireEntry):
        return name
    try:
        return WIRES[name]
    except (KeyError, TypeError):
        raise InputError("link", f"one of {sorted(WIRES)}", name) from None
