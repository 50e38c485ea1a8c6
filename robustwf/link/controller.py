"""What the link hands a supervisory controller, what it expects back, and two trivial ones.

A controller plugged into :class:`~robustwf.link.server.LinkServer` is any object that satisfies
:class:`SupervisoryController`. Yaw angles it sees and returns are the surrogate's (FLORIS sign,
relative to the wind direction, see :mod:`robustwf.conventions`); the link converts them to and
from SOWFA's compass frame and nothing else does.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from robustwf.conventions import compass_from_standard, yaw_from_compass
from robustwf.errors import InputError, all_finite
from robustwf.link.protocol import YAW_INPUT_FIELDS, FieldLayout, get_layout

__all__ = [
    "GreedyController",
    "HoldController",
    "Measurements",
    "Setpoints",
    "SupervisoryController",
    "measurements_from_values",
    "wire_values_from_setpoints",
]


def _frozen_1d(name: str, value: ArrayLike, n: int | None = None) -> np.ndarray:
    arr = np.array(value, dtype=np.float64, copy=True)
    if arr.ndim != 1:
        raise InputError(name, "a 1-D array (one value per turbine)", value)
    if n is not None and arr.shape[0] != n:
        raise InputError(name, f"{n} values (one per turbine)", value)
    if not all_finite(arr):
        raise InputError(name, "finite numbers (no NaN or inf)", value)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Setpoints:
    """Setpoints for every turbine, in the surrogate's frame.

    The arrays are copied and made read-only. Instances compare by identity (they hold arrays).

    Parameters
    ----------
    yaw_deg
        Yaw misalignment per turbine [deg], FLORIS sign, relative to ``wind_direction_deg``;
        shape ``(n_turbines,)``.
    pitch_deg
        Blade pitch setpoint per turbine [deg] (the *minimum* pitch in the 2019 layout);
        shape ``(n_turbines,)``.
    generator_torque_Nm
        Generator torque setpoint per turbine [N m], shape ``(n_turbines,)``; needed only by
        layouts that send it (2020).
    wind_direction_deg
        Reference wind direction [deg, meteorological] for the compass conversion: a yaw of
        ``g`` is sent as compass ``wind_direction_deg - g``.
    """

    yaw_deg: np.ndarray
    pitch_deg: np.ndarray
    generator_torque_Nm: np.ndarray | None = None
    wind_direction_deg: float = 270.0

    def __post_init__(self) -> None:
        yaw = _frozen_1d("yaw_deg", self.yaw_deg)
        n = yaw.shape[0]
        if n < 1:
            raise InputError("yaw_deg", "at least one turbine", self.yaw_deg)
        object.__setattr__(self, "yaw_deg", yaw)
        object.__setattr__(self, "pitch_deg", _frozen_1d("pitch_deg", self.pitch_deg, n))
        if self.generator_torque_Nm is not None:
            torque = _frozen_1d("generator_torque_Nm", self.generator_torque_Nm, n)
            object.__setattr__(self, "generator_torque_Nm", torque)
        wd = self.wind_direction_deg
        if isinstance(wd, bool) or not isinstance(wd, (int, float, np.floating, np.integer)):
            raise InputError("wind_direction_deg", "a finite number [deg]", wd)
        try:
            wd_deg = float(wd)
        except OverflowError:  # an integer beyond float's range
            raise InputError("wind_direction_deg", "a finite number [deg]", wd) from None
        if not math.isfinite(wd_deg):
            raise InputError("wind_direction_deg", "a finite number [deg]", wd)
        object.__setattr__(self, "wind_direction_deg", wd_deg)

    @property
    def n_turbines(self) -> int:
        """Number of turbines."""
        return int(self.yaw_deg.shape[0])

    @classmethod
    def uniform(
        cls,
        n_turbines: int,
        *,
        yaw_deg: float = 0.0,
        pitch_deg: float = 0.0,
        generator_torque_Nm: float | None = None,
        wind_direction_deg: float = 270.0,
    ) -> Setpoints:
        """The same setpoints for every turbine.

        Parameters
        ----------
        n_turbines
            Number of turbines.
        yaw_deg, pitch_deg, generator_torque_Nm, wind_direction_deg
            The fields of :class:`Setpoints`, one value for all turbines [deg, deg, N m,
            deg].
        """
        if isinstance(n_turbines, bool) or not isinstance(n_turbines, (int, np.integer)):
            raise InputError("n_turbines", "a positive integer", n_turbines)
        if n_turbines < 1:
            raise InputError("n_turbines", "a positive integer", n_turbines)
        torque = None if generator_torque_Nm is None else np.full(n_turbines, generator_torque_Nm)
        return cls(
            yaw_deg=np.full(n_turbines, yaw_deg, dtype=float),
            pitch_deg=np.full(n_turbines, pitch_deg, dtype=float),
            generator_torque_Nm=torque,
            wind_direction_deg=wind_direction_deg,
        )


@dataclass(frozen=True, eq=False)
class Measurements:
    """One request's measurements, per turbine.

    Every input field of the layout is available as an attribute holding a read-only 1-D array
    of shape ``(n_turbines,)``: for the 2019 layout ``generator_power_W`` [W],
    ``rotor_torque_per_rho`` [m^5/s^2] and ``rotor_thrust_per_rho`` [m^4/s^2]; for 2020 also
    ``rotor_speed_filtered_rad_s`` [rad/s], ``azimuth_deg`` [deg], ``generator_torque_Nm``
    [N m], ``nacelle_yaw_standard_deg`` [deg, SOWFA standard frame] and ``pitch_deg`` [deg].
    :attr:`fields` maps every field name to its column.

    Parameters
    ----------
    time_s
        Simulation time [s] as SOWFA sent it (6 significant digits).
    layout
        The field layout of the request.
    values_tm
        The raw request values, shape ``(n_turbines, layout.n_inputs)``, read-only.
    yaw_deg
        Measured yaw misalignment [deg, surrogate frame] relative to ``wind_direction_deg``,
        converted from the nacelle orientation field if the layout has one, else ``None``.
    wind_direction_deg
        Reference wind direction [deg] used for ``yaw_deg`` (that of the held setpoints).
    """

    time_s: float
    layout: FieldLayout
    values_tm: np.ndarray
    yaw_deg: np.ndarray | None = None
    wind_direction_deg: float = 270.0

    def __getattr__(self, name: str) -> np.ndarray:
        if name.startswith("_") or name in ("layout", "values_tm"):
            raise AttributeError(name)
        inputs = self.layout.inputs
        if name not in inputs:
            raise AttributeError(
                f"{type(self).__name__} of layout {self.layout.name!r} has no field {name!r}; "
                f"fields: {list(inputs)}"
            )
        return self.values_tm[:, inputs.index(name)]

    @property
    def fields(self) -> Mapping[str, np.ndarray]:
        """Read-only mapping from each input field name to its ``(n_turbines,)`` column."""
        values = self.values_tm
        return MappingProxyType({name: values[:, j] for j, name in enumerate(self.layout.inputs)})

    @property
    def n_turbines(self) -> int:
        """Number of turbines."""
        return int(self.values_tm.shape[0])


def _wrap_measurements(
    time_s: float,
    layout: FieldLayout,
    values_tm: np.ndarray,
    yaw_deg: np.ndarray | None,
    wind_direction_deg: float,
) -> Measurements:
    """``Measurements(time_s, layout, values_tm, yaw_deg, wind_direction_deg)``, built without
    the frozen dataclass's per-field ``object.__setattr__`` (the server's per-request path).

    Parameters
    ----------
    time_s
        Simulation time [s], a ``float``.
    layout
        The request's field layout.
    values_tm
        The decoded values, shape ``(n_turbines, layout.n_inputs)``, already read-only.
    yaw_deg
        Measured yaw [deg, surrogate frame] or ``None``.
    wind_direction_deg
        Reference wind direction [deg], a ``float``.
    """
    m = object.__new__(Measurements)
    m.__dict__.update(time_s=time_s, layout=layout, values_tm=values_tm, yaw_deg=yaw_deg,
                      wind_direction_deg=wind_direction_deg)
    return m


def measurements_from_values(
    time_s: float,
    values_tm: np.ndarray,
    layout: str | FieldLayout,
    wind_direction_deg: float = 270.0,
) -> Measurements:
    """Wrap decoded request values in :class:`Measurements` (no copy; the array is frozen).

    Parameters
    ----------
    time_s
        Simulation time [s].
    values_tm
        Decoded values, shape ``(n_turbines, layout.n_inputs)``.
    layout
        Field layout of the request.
    wind_direction_deg
        Reference wind direction [deg] for converting a measured nacelle orientation to yaw.
    """
    lay = get_layout(layout)
    values = np.asarray(values_tm, dtype=np.float64)
    if values.ndim != 2 or values.shape[1] != lay.n_inputs:
        raise InputError("values_tm", f"shape (n_turbines, {lay.n_inputs})", values.shape)
    values.setflags(write=False)
    yaw = None
    for name, frame in YAW_INPUT_FIELDS.items():
        if name in lay.inputs:
            column = values[:, lay.inputs.index(name)]
            compass = column if frame == "compass" else compass_from_standard(column)
            yaw = yaw_from_compass(compass, wind_direction_deg)
            yaw.setflags(write=False)
            break
    return Measurements(
        time_s=float(time_s),
        layout=lay,
        values_tm=values,
        yaw_deg=yaw,
        wind_direction_deg=float(wind_direction_deg),
    )


def wire_values_from_setpoints(setpoints: Setpoints, layout: str | FieldLayout) -> np.ndarray:
    """Reply values for SOWFA, shape ``(n_turbines, layout.n_outputs)``, in wire units.

    Surrogate yaw becomes compass yaw [deg] here (:func:`robustwf.conventions.compass_from_yaw`
    with the setpoints' reference wind direction).

    Parameters
    ----------
    setpoints
        The setpoints to send.
    layout
        A :class:`~robustwf.link.protocol.FieldLayout` or the name of one.

    Raises
    ------
    InputError
        If the layout sends a field the setpoints do not carry (generator torque).
    """
    lay = get_layout(layout)
    out = np.empty((setpoints.n_turbines, lay.n_outputs))
    for j, name in enumerate(lay.outputs):
        column = out[:, j]
        if name == "yaw_compass_deg":
            # compass_from_yaw's operations, written into the reply array
            np.subtract(setpoints.wind_direction_deg, setpoints.yaw_deg, out=column)
            np.mod(column, 360.0, out=column)
            column[column >= 360.0] = 0.0
        elif name == "pitch_deg":
            column[:] = setpoints.pitch_deg
        elif name == "generator_torque_Nm":
            if setpoints.generator_torque_Nm is None:
                raise InputError(
                    "setpoints.generator_torque_Nm",
                    f"a torque per turbine [N m] (layout {lay.name!r} sends it)",
                    None,
                )
            column[:] = setpoints.generator_torque_Nm
    return out


@runtime_checkable
class SupervisoryController(Protocol):
    """What the link server needs from a wind farm controller.

    ``update`` runs in the server's single worker thread, never concurrently with itself; the
    server waits for it at most its time budget and otherwise replies the held setpoints.
    A controller whose ``update`` returns at once (a few microseconds, never blocking) may set
    the class attribute ``runs_inline = True``; the server then calls it in its own thread,
    which saves the hand-off to the worker. Its time is then not bounded by the budget. One
    whose updates are mostly quick may instead define ``runs_inline_at(time_s) -> bool``,
    asked before each update (never while one runs): ``True`` means that update returns at
    once and is called in the server's thread, anything else (or an exception) hands it to
    the worker.
    """

    def initial_setpoints(self) -> Setpoints:
        """Setpoints to send before the first update has produced any."""
        ...

    def update(self, time_s: float, measurements: Measurements) -> Setpoints | None:
        """New setpoints for one request's measurements, or ``None`` to hold.

        Parameters
        ----------
        time_s
            Simulation time of the request [s].
        measurements
            The request's measurements.
        """
        ...


class HoldController:
    """Sends fixed setpoints forever.

    Parameters
    ----------
    setpoints
        The setpoints to send.
    """

    #: ``update`` returns at once and never blocks, so the server may call it in its own
    #: thread instead of handing it to the worker (see :class:`SupervisoryController`).
    runs_inline = True

    def __init__(self, setpoints: Setpoints):
        if not isinstance(setpoints, Setpoints):
            raise InputError("setpoints", "a Setpoints instance", setpoints)
        self.setpoints = setpoints

    def initial_setpoints(self) -> Setpoints:
        """The fixed setpoints."""
        return self.setpoints

    def update(self, time_s: float, measurements: Measurements) -> Setpoints | None:
        """Always ``None``: hold.

        Parameters
        ----------
        time_s
            Simulation time of the request [s].
        measurements
            The request's measurements.
        """
        return None


class GreedyController(HoldController):
    """Greedy (baseline) control: every rotor faces the wind (yaw 0 deg), pitch 0 deg.

    Parameters
    ----------
    n_turbines
        Number of turbines.
    wind_direction_deg
        Reference wind direction [deg]; yaw 0 is sent as this compass heading.
    generator_torque_Nm
        Torque setpoint [N m] for layouts that send one (2020); ``None`` otherwise.
    """

    def __init__(
        self,
        n_turbines: int,
        wind_direction_deg: float = 270.0,
        generator_torque_Nm: float | None = None,
    ):
        super().__init__(
            Setpoints.uniform(
                n_turbines,
                generator_torque_Nm=generator_torque_Nm,
                wind_direction_deg=wind_direction_deg,
            )
        )
