"""The one driver that runs any :class:`~robustwf.plant.base.Plant` against the controller.

Each link step it calls :meth:`Plant.step`, sends the measured power, torque and thrust to the
controller through a wire client and applies the reply's yaw and pitch setpoints from the next
step on (as SOWFA does); it records the outputs into the plant time series and reports
progress. The wire client is pluggable: anything with ``exchange(time_s, values_tm) ->
setpoints_to`` that is a context manager, made by a ``connect(address, n_turbines, *,
timeout_s, seed)`` callable (default :func:`sowfa_client`, the SOWFA stand-in of
:mod:`robustwf.link.sowfa_standin` with the 2019 field layout; ``functools.partial(sowfa_client,
layout="2019+direction")`` also sends each turbine's wind-direction reading, as the closed loop
does by default).
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from robustwf.errors import InputError
from robustwf.farm import Farm
from robustwf.io import write_netcdf
from robustwf.plant.base import Plant, RunSettings
from robustwf.plant.outputs import plant_time_series
from robustwf.plant.registry import PlantEntry, get_plant
from robustwf.plant.wire_clients import plant_wire

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["WireClient", "drive", "run_plant", "sowfa_client", "split_settings"]


class WireClient(Protocol):
    """A wire client of the controller's server, as the driver uses it."""

    def exchange(self, time_s: float, values_tm: np.ndarray) -> np.ndarray:
        """Send one step's measurements and return the setpoints.

        Parameters
        ----------
        time_s
            Simulation time [s].
        values_tm
            Per turbine the fields of the client's layout (``layout`` attribute, default 2019):
            generator power [W], torque / density, thrust / density, (T, 3), and with
            ``"2019+direction"`` the direction reading [deg], (T, 4); the driver reuses the
            array for the next step, so keep a copy, not the array.
        """

    def __enter__(self) -> WireClient:
        """Connect."""

    def __exit__(self, *exc: object) -> None:
        """Disconnect."""


def sowfa_client(address: str, n_turbines: int, *, timeout_s: float, seed: int,
                 layout: str = "2019") -> WireClient:
    """The SOWFA stand-in REQ client (default: the 2019 field layout).

    Parameters
    ----------
    address
        The server's endpoint.
    n_turbines
        Number of turbines.
    timeout_s
        Longest wait for one reply [s].
    seed
        Seed of the stand-in's padding garbage.
    layout
        The field layout (``"2019"``, or ``"2019+direction"`` with each turbine's
        wind-direction reading; see :class:`~robustwf.plant.wire_clients.ValuesWire`).
    """
    from robustwf.link.sowfa_standin import SowfaStandIn

    return SowfaStandIn(address, n_turbines, layout, timeout_s=timeout_s, seed=seed)


def drive(
    plant: Plant,
    client: WireClient,
    settings: RunSettings,
    progress: Callable[[float], None] | None = None,
) -> list[dict[str, np.ndarray]]:
    """Step an entered plant against a connected client for ``settings.n_steps`` steps.

    Parameters
    ----------
    plant
        The plant (entered).
    client
        The wire client (connected): a :class:`~robustwf.plant.wire_clients.PlantWire`
        (plant outputs out, headings and pitch back), or one with ``exchange(time_s,
        values_tm)``, sent the SOWFA values (:class:`~robustwf.plant.wire_clients.ValuesWire`;
        it must use them before it returns: they are written into one array, step after step).
    settings
        The run settings (number of steps, first time stamp).
    progress
        Called with the fraction done, about every 5 % of the run.

    Returns
    -------
    list of dict
        What :meth:`Plant.step` returned at each step.
    """
    rows: list[dict[str, np.ndarray]] = []
    n = settings.n_steps
    every = max(n // 20, 1)
    wire = plant_wire(client)
    for k in range(n):
        m = plant.step()
        rows.append(m)
        t = settings.start_time_s + float(m["time_s"])
        plant.apply(*wire.exchange_outputs(t, m, last=k == n - 1))
        if progress is not None and (k + 1) % every == 0:
            progress((k + 1) / n)
    return rows


def run_plant(
    address: str,
    farm: Farm,
    plant: str | PlantEntry = "emulator",
    settings: RunSettings | None = None,
    plant_settings: Any = None,
    *,
    out: str | Path | None = None,
    timeout_s: float = 120.0,
    progress: Callable[[float], None] | None = None,
    connect: Callable[..., WireClient] = sowfa_client,
) -> xr.Dataset:
    """Run a registered plant against the controller server at ``address`` for the whole
    duration.

    The plant is built and entered first (a spin-up, if it has one, runs before the link
    connects); its console output goes to stderr, so that a ``--json`` run's stdout stays
    clean.

    Parameters
    ----------
    address
        The server's endpoint (``tcp://127.0.0.1:PORT``).
    farm
        Layout and turbine.
    plant
        The plant's registry name or entry.
    settings
        The run settings (default: the defaults). An
        :class:`~robustwf.plant.emulator.EmulatorSettings` also gives the emulator's physics
        when ``plant_settings`` is ``None``; for other plants only its run fields count.
    plant_settings
        The plant's own settings (an instance of its entry's settings class; default: the
        defaults).
    out
        NetCDF file for the plant's time series (written atomically at the end; ``complete``
        attribute 1), or ``None``.
    timeout_s
        Longest wait for one reply [s] (SOWFA would wait forever).
    progress
        Called with the fraction done, about every 5 % of the run.
    connect
        Makes the wire client (:func:`sowfa_client`; the ``connect`` of a
        :data:`~robustwf.plant.wires.WIRES` entry, e.g.
        :func:`~robustwf.plant.wire_clients.rosco_client`).

    Returns
    -------
    xarray.Dataset
        The time series (dims time, turbine): the variables of
        :func:`~robustwf.plant.outputs.plant_time_series`, the run settings as ``emulator_*``
        attributes and the plant's own (:meth:`Plant.time_series_attrs`).
    """
    entry = get_plant(plant)
    run, own = split_settings(entry, settings, plant_settings)
    with contextlib.redirect_stdout(sys.stderr):
        with (
            entry.build(farm, run, own) as p,
            connect(address, farm.n_turbines, timeout_s=timeout_s, seed=run.seed) as client,
        ):
            rows = drive(p, client, run, progress)
        ds = plant_time_series(rows, run, complete=True, attrs=p.time_series_attrs())
    if out is not None:
        write_netcdf(ds, out)
    return ds


def split_settings(entry: PlantEntry, settings: RunSettings | None, plant_settings: Any
                   ) -> tuple[RunSettings, Any]:
    """The plain run settings and the plant's own settings.

    An :class:`~robustwf.plant.emulator.EmulatorSettings` (run settings and emulator physics in
    one) gives its physics to a plant whose settings class is
    :class:`~robustwf.plant.emulator.EmulatorPhysics` when ``plant_settings`` is ``None``.

    Parameters
    ----------
    entry
        The plant's entry.
    settings
        Run settings (or a subclass) or ``None`` for the defaults.
    plant_settings
        The plant's own settings or ``None``.

    Raises
    ------
    InputError
        ``plant_settings`` is not of the plant's settings class (field ``plant_options``).
    """
    from robustwf.plant.emulator import EmulatorSettings

    settings = settings or RunSettings()
    if not isinstance(settings, RunSettings):
        raise InputError("settings", "a RunSettings (or EmulatorSettings) or None", settings)
    if plant_settings is None and isinstance(settings, EmulatorSettings):
        physics = settings.physics()
        if isinstance(physics, entry.settings_class()):
            plant_settings = physics
    return settings.run_settings(), entry.plant_settings(plant_settings)
