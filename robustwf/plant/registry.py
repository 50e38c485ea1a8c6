"""The registry of plants: name -> how to build the plant and the class of its own settings.

The closed loop (:func:`robustwf.closed_loop.run_closed_loop`), the driver
(:func:`robustwf.plant.driver.run_plant`) and ``robustwf run --plant`` take their choices from
:data:`PLANTS`. Entries name their classes by import path (``"module:attribute"``), so that the
registry imports nothing heavy (foxes is optional) and an entry pickles into a plant process.

A new plant is one module with a :class:`~robustwf.plant.base.PlantBase` subclass (and its own
frozen settings dataclass) plus one :func:`register` line below.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

from robustwf.errors import ConfigError, InputError

if TYPE_CHECKING:
    from robustwf.plant.base import RunSettings

__all__ = ["PLANTS", "PlantEntry", "get_plant", "plant_settings_from_case", "register"]


def _resolve(path: str) -> Any:
    module, _, attribute = path.partition(":")
    return getattr(importlib.import_module(module), attribute)


@dataclass(frozen=True)
class PlantEntry:
    """One registered plant.

    Parameters
    ----------
    name
        The registry name (``--plant`` choice, ``plant`` attribute of the time series).
    plant
        ``"module:Class"`` of the plant, built as ``Class(farm, run_settings, settings)``.
    settings
        ``"module:Class"`` of the plant's own (physics) settings, a frozen dataclass whose
        defaults describe the default plant.
    check
        ``"module:function"`` that raises :class:`~robustwf.errors.ConfigError` when the plant
        cannot run here (an optional dependency missing), or ``None``.
    summary
        One line for help texts.
    """

    name: str
    plant: str
    settings: str
    check: str | None = None
    summary: str = ""

    def plant_class(self) -> type:
        """The plant's class."""
        return _resolve(self.plant)

    def settings_class(self) -> type:
        """The class of the plant's own settings."""
        return _resolve(self.settings)

    def check_available(self) -> None:
        """Raise :class:`~robustwf.errors.ConfigError` when the plant cannot run here."""
        if self.check is not None:
            _resolve(self.check)()

    def plant_settings(self, value: Any = None) -> Any:
        """The plant's own settings: ``value`` checked, or the defaults for ``None``.

        Parameters
        ----------
        value
            An instance of :meth:`settings_class` or ``None``.

        Raises
        ------
        InputError
            ``value`` is of another type (field ``plant_options``).
        """
        cls = self.settings_class()
        if value is None:
            return cls()
        if not isinstance(value, cls):
            raise InputError("plant_options", f"a {cls.__name__} or None for the {self.name!r} "
                             "plant", value)
        return value

    def build(self, farm: Any, run: RunSettings, settings: Any = None) -> Any:
        """A new plant (not yet entered).

        Parameters
        ----------
        farm
            Layout and turbine.
        run
            The run settings.
        settings
            The plant's own settings (default: its defaults).
        """
        return self.plant_class()(farm, run, self.plant_settings(settings))


#: plant name -> entry
PLANTS: dict[str, PlantEntry] = {}


def register(entry: PlantEntry) -> PlantEntry:
    """Add ``entry`` to :data:`PLANTS` (replacing one of the same name) and return it.

    Parameters
    ----------
    entry
        The plant's entry.
    """
    PLANTS[entry.name] = entry
    return entry


def get_plant(name: str | PlantEntry) -> PlantEntry:
    """The entry of a plant name (an entry is returned as it is).

    Parameters
    ----------
    name
        A key of :data:`PLANTS` or an entry.

    Raises
    ------
    InputError
        Unknown name (field ``plant``).
    """
    if isinstance(name, PlantEntry):
        return name
    if name not in PLANTS:
        raise InputError("plant", f"one of {sorted(PLANTS)}", name)
    return PLANTS[name]


def plant_settings_from_case(sections: dict, plant: str | PlantEntry = "emulator",
                             **overrides: Any) -> tuple[RunSettings, Any]:
    """Run settings and the plant's own settings from a case's ``plant`` and ``simulation``
    sections plus overrides.

    Parameters
    ----------
    sections
        The case's sections (``plant``: fields of :class:`~robustwf.plant.base.RunSettings` or
        of the plant's own settings class; ``simulation``: ``duration`` [s], ``dt`` [s]).
    plant
        The plant's name or entry.
    **overrides
        Fields of either class; ``None`` values are left out.

    Raises
    ------
    ConfigError
        A key of neither class (field ``case.plant``), or a key the plant's settings retired
        (their ``retired_keys``; field ``case.plant.<key>``, naming the replacement).
    """
    from robustwf.plant.base import RunSettings

    entry = get_plant(plant)
    cls = entry.settings_class()
    run_keys = {f.name for f in fields(RunSettings)}
    own_keys = {f.name for f in fields(cls)}
    spec: dict = {}
    sim = sections.get("simulation", {}) or {}
    if "duration" in sim:
        spec["duration_s"] = float(sim["duration"])
    if "dt" in sim:
        spec["dt_s"] = float(sim["dt"])
    section = dict(sections.get("plant", {}) or {})
    unknown = set(section) - run_keys - own_keys
    retired = getattr(cls, "retired_keys", {})
    for key in sorted(unknown & set(retired)):
        raise ConfigError(f"case.plant.{key}", f"no such key any more: use {retired[key]}",
                          section[key])
    if unknown:
        raise ConfigError("case.plant", f"keys among {sorted(run_keys | own_keys)} for the "
                          f"{entry.name!r} plant", sorted(unknown))
    spec.update(section)
    spec.update({k: v for k, v in overrides.items() if v is not None})
    unknown = set(spec) - run_keys - own_keys
    if unknown:
        raise InputError("overrides", f"fields among {sorted(run_keys | own_keys)}",
                         sorted(unknown))
    run = RunSettings(**{k: v for k, v in spec.items() if k in run_keys})
    own = cls(**{k: v for k, v in spec.items() if k in own_keys})
    return run, own


register(PlantEntry("emulator", "robustwf.plant.emulator:PlantEmulator",
                    "robustwf.plant.emulator:EmulatorPhysics",
                    summary="the built-in emulator (disc-averaged floris-gch fitted to the "
                            "SOWFA LES, wake delay, OU inflow)"))
register(PlantEntry("foxes", "robustwf.plant.foxes_plant:FoxesPlant",
                    "robustwf.plant.foxes_plant:FoxesSettings",
                    check="robustwf.plant.foxes_plant:check_available",
                    summary="foxes' sequential dynamic wakes (pip install robustwf[foxes])"))
