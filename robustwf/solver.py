"""The steady-state farm solver: many scenarios, all turbines, one vectorised sweep.

:func:`evaluate` takes a :class:`~robustwf.farm.Farm`, an :class:`Inflow` and
:class:`Controls` broadcast over S scenarios, and returns a :class:`FarmResult` whose turbine
arrays are shaped (S, T) in the farm's turbine order.

Algorithm (FLORIS's sequential solver, vectorised over scenarios): the layout is rotated into
each scenario's wind frame (flow along +x) and the turbines sorted from upstream to downstream
per scenario; then for k = 0 .. T-1 the k-th most upstream turbine's rotor speed (weighted
cubic mean over its rotor points, :mod:`robustwf.wake.rotor_grids`) is final, its thrust and
induction follow, and its wake (deficit and added turbulence, and transverse velocities for
``floris-gch``) is applied to the rotor points of every turbine after it. Deficits combine as
the root sum of squares of ``deficit * u_initial`` (Katic et al. 1986).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from robustwf.conventions import yaw_from_heading
from robustwf.errors import InputError
from robustwf.farm import Farm
from robustwf.turbine import power as turbine_power
from robustwf.wake.models import WakeModel, get_model
from robustwf.wake.rotor_grids import CubatureGrid, PolarGrid, RotorGrid

__all__ = [
    "Inflow",
    "Controls",
    "RotorGrid",
    "CubatureGrid",
    "PolarGrid",
    "FarmResult",
    "evaluate",
    "rotate_to_wind_frame",
]


#: largest |wind direction| accepted [deg]: ten turns. A compass direction beyond that is no
#: reading (1e20 deg keeps no digit of its angle); within it, directions are wrapped to [0, 360)
MAX_WIND_DIRECTION_DEG = 3600.0

#: largest free-stream wind speed [m/s]: the strongest surface gust ever measured (113 m/s,
#: Barrow Island, 1996); a faster mean inflow is a typo or a unit error
MAX_WIND_SPEED = 113.0

#: largest |blade pitch| [deg]: a blade is feathered at 90 deg, so a larger angle is no pitch
MAX_PITCH_DEG = 90.0


def _as_1d(name: str, value: ArrayLike) -> np.ndarray:
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError) as err:
        raise InputError(name, "numbers", value) from err
    if arr.ndim != 1:
        raise InputError(name, "a scalar or a 1-D array over scenarios", np.shape(value))
    if not np.all(np.isfinite(arr)):
        raise InputError(name, "finite numbers (no NaN or inf)", value)
    return arr


@dataclass(frozen=True)
class Inflow:
    """Ambient conditions per scenario; scalars broadcast.

    Parameters
    ----------
    wind_speed
        Free-stream speed at the reference height [m/s], shape (S,) or scalar.
    wind_direction
        Meteorological wind direction [deg] (270 = from the west), (S,) or scalar; within
        +-:data:`MAX_WIND_DIRECTION_DEG`, wrapped to [0, 360) by :meth:`arrays`.
    turbulence_intensity
        Ambient turbulence intensity [-] in [0, 1], (S,) or scalar.
    air_density
        [kg/m^3].
    shear_exponent
        Power-law shear exponent [-]: ``u(z) = U (z / z_ref)**shear_exponent``.
    reference_height
        z_ref [m]; ``None`` means the turbine hub height.
    """

    wind_speed: ArrayLike = 8.0
    wind_direction: ArrayLike = 270.0
    turbulence_intensity: ArrayLike = 0.06
    air_density: float = 1.225
    shear_exponent: float = 0.12
    reference_height: float | None = None

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Validated, broadcast (S,) arrays of speed [m/s], direction [deg] (wrapped to
        [0, 360)) and TI [-]."""
        u = _as_1d("wind_speed", self.wind_speed)
        wd = _as_1d("wind_direction", self.wind_direction)
        ti = _as_1d("turbulence_intensity", self.turbulence_intensity)
        if np.any((u < 0) | (u > MAX_WIND_SPEED)):
            raise InputError("wind_speed", f"speeds in [0, {MAX_WIND_SPEED:g}] [m/s]",
                             self.wind_speed)
        if np.any((ti < 0) | (ti > 1)):
            raise InputError("turbulence_intensity", "values in [0, 1]", self.turbulence_intensity)
        if np.any(np.abs(wd) > MAX_WIND_DIRECTION_DEG):
            raise InputError(
                "wind_direction",
                f"compass directions in [-{MAX_WIND_DIRECTION_DEG:g}, {MAX_WIND_DIRECTION_DEG:g}] "
                "[deg] (wrapped to [0, 360))",
                self.wind_direction,
            )
        outside = (wd < 0.0) | (wd >= 360.0)
        if np.any(outside):
            wd = np.where(outside, np.mod(wd, 360.0), wd)
        if not (np.isfinite(self.air_density) and self.air_density > 0):
            raise InputError("air_density", "a positive number [kg/m^3]", self.air_density)
        if not np.isfinite(self.shear_exponent):
            raise InputError("shear_exponent", "a finite number [-]", self.shear_exponent)
        if self.reference_height is not None and not (
            np.isfinite(self.reference_height) and self.reference_height > 0
        ):
            raise InputError(
                "reference_height", "a positive height [m] or None", self.reference_height
            )
        try:
            u, wd, ti = np.broadcast_arrays(u, wd, ti)
        except ValueError as err:
            raise InputError(
                "inflow",
                "wind_speed, wind_direction and turbulence_intensity of equal length or scalars",
                (u.shape, wd.shape, ti.shape),
            ) from err
        return np.array(u), np.array(wd), np.array(ti)


@dataclass(frozen=True)
class Controls:
    """Turbine set-points per scenario and turbine; scalars and (T,) rows broadcast to (S, T).

    Parameters
    ----------
    yaw
        Yaw [deg]: the misalignment relative to the wind (FLORIS sign) when
        ``yaw_frame == "wind"``, or the nacelle heading [deg, compass] when ``"heading"``.
    pitch
        Collective blade pitch above the optimal schedule [deg], at most 90 in magnitude.
    yaw_frame
        ``"wind"`` (default) or ``"heading"``.
    """

    yaw: ArrayLike = 0.0
    pitch: ArrayLike = 0.0
    yaw_frame: str = "wind"


@dataclass(frozen=True)
class FarmResult:
    """Result of :func:`evaluate`; turbine arrays are (S, T) in the farm's turbine order.

    Parameters
    ----------
    rotor_speed
        Rotor-averaged speed of the power [m/s]: the cubic mean over the rotor grid with its
        power weights (:meth:`robustwf.wake.rotor_grids.RotorGrid.averaging`).
    turbulence_intensity
        Turbine (rotor) turbulence intensity [-].
    thrust_coefficient
        Thrust coefficient used by the wake model [-].
    axial_induction
        Axial induction [-].
    power
        Electrical power [W].
    yaw, pitch
        Yaw relative to the wind [deg] and pitch [deg] that were evaluated.
    wind_speed, wind_direction, ambient_ti
        The scenarios' inflow, (S,).
    model
        The wake model's name.
    extra
        Further outputs by name: ``thrust_speed`` (S, T) [m/s], the rotor average the thrust
        table was read at, where the grid's thrust average differs from its power average
        (``CubatureGrid(average="floris")``); for a formulation with transverse velocities
        (``floris-gch``) ``effective_yaw`` [deg] and ``deflection_ti`` [-], (S, T), the steered
        yaw and the TI before yaw-added mixing its deflection used; otherwise empty unless a
        caller adds some.
    """

    rotor_speed: np.ndarray
    turbulence_intensity: np.ndarray
    thrust_coefficient: np.ndarray
    axial_induction: np.ndarray
    power: np.ndarray
    yaw: np.ndarray
    pitch: np.ndarray
    wind_speed: np.ndarray
    wind_direction: np.ndarray
    ambient_ti: np.ndarray
    model: str = ""
    extra: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def farm_power(self) -> np.ndarray:
        """Total power per scenario [W], (S,)."""
        return self.power.sum(axis=-1)

    @property
    def n_scenarios(self) -> int:
        """Number of scenarios S."""
        return int(self.power.shape[0])

    def to_xarray(self):
        """The result as an :class:`xarray.Dataset` over (scenario, turbine) with units."""
        import xarray as xr

        dims = ("scenario", "turbine")
        units = {
            "rotor_speed": ("m/s", "rotor-averaged wind speed"),
            "turbulence_intensity": ("1", "turbine turbulence intensity"),
            "thrust_coefficient": ("1", "thrust coefficient"),
            "axial_induction": ("1", "axial induction"),
            "power": ("W", "electrical power"),
            "yaw": ("deg", "yaw misalignment (FLORIS sign)"),
            "pitch": ("deg", "blade pitch"),
        }
        data = {
            k: (dims, getattr(self, k), {"units": u, "long_name": n}) for k, (u, n) in units.items()
        }
        data["farm_power"] = (
            ("scenario",),
            self.farm_power,
            {"units": "W", "long_name": "farm power"},
        )
        coords = {
            "wind_speed": ("scenario", self.wind_speed, {"units": "m/s"}),
            "wind_direction": ("scenario", self.wind_direction, {"units": "deg"}),
            "ambient_ti": ("scenario", self.ambient_ti, {"units": "1"}),
        }
        return xr.Dataset(data, coords=coords, attrs={"model": self.model})


def rotate_to_wind_frame(
    x: np.ndarray,
    y: np.ndarray,
    wind_direction: np.ndarray,
    center: tuple[float, float] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Rotate farm coordinates [m] into each scenario's wind frame (flow along +x).

    Parameters
    ----------
    x, y
        Coordinates of N points in the farm frame [m], shape (N,).
    wind_direction
        Wind direction of each scenario [deg, meteorological], shape (S,).
    center
        Centre of the rotation [m]; ``None`` is the middle of the points' bounding box, as
        FLORIS does.

    Returns
    -------
    tuple of numpy.ndarray
        The rotated x and y, each shape (S, N).
    """
    if center is None:
        center = ((x.min() + x.max()) / 2.0, (y.min() + y.max()) / 2.0)
    theta = np.deg2rad(wind_direction - 270.0)[:, None]
    c, s = np.cos(theta), np.sin(theta)
    dx, dy = x[None, :] - center[0], y[None, :] - center[1]
    return dx * c - dy * s + center[0], dx * s + dy * c + center[1]


def _scenario_count(n_inflow: int, controls: Controls | None, params: ArrayLike | None) -> int:
    """The number of scenarios S: the inflow's, or the leading dimension of (S, T) set-points or
    (S, N) parameters when the inflow is a single one."""
    counts = []
    for name in ("yaw", "pitch"):
        value = np.asarray(getattr(controls or Controls(), name))
        if value.ndim == 2:
            counts.append((name, value.shape[0]))
    if params is not None and np.ndim(params) == 2:
        counts.append(("params", np.shape(params)[0]))
    n_s = n_inflow
    for name, n in counts:
        if n != 1 and n_s not in (1, n):
            raise InputError(name, f"{n_s} rows, one per scenario (or 1)", n)
        n_s = max(n_s, n)
    return n_s


def _controls(
    controls: Controls | None, n_s: int, n_t: int, wind_direction: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    controls = controls or Controls()
    out = []
    for name in ("yaw", "pitch"):
        value = np.asarray(getattr(controls, name), dtype=float)
        try:
            arr = np.broadcast_to(value, (n_s, n_t))
        except ValueError as err:
            raise InputError(
                name, f"a scalar, ({n_t},) or ({n_s}, {n_t}) array", value.shape
            ) from err
        if not np.all(np.isfinite(arr)):
            raise InputError(name, "finite numbers (no NaN or inf)", value)
        out.append(arr)
    yaw, pitch = out
    if controls.yaw_frame == "heading":
        yaw = yaw_from_heading(yaw, wind_direction[:, None])
    elif controls.yaw_frame != "wind":
        raise InputError("yaw_frame", "'wind' or 'heading'", controls.yaw_frame)
    if np.any(np.abs(yaw) >= 90.0):
        raise InputError("yaw", "misalignments with |yaw| < 90 deg", yaw)
    if np.any(np.abs(pitch) > MAX_PITCH_DEG):
        raise InputError("pitch", f"blade pitch angles with |pitch| <= {MAX_PITCH_DEG:g} [deg]",
                         controls.pitch)
    return yaw, pitch


def _param_matrix(model: WakeModel, n_s: int, params: ArrayLike | None) -> np.ndarray:
    n_par = model.formulation.n_params
    if params is None:
        return np.broadcast_to(model.param_vector(), (n_s, n_par))
    arr = np.asarray(params, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != n_par or arr.shape[0] not in (1, n_s):
        raise InputError(
            "params",
            f"an array of shape ({n_par},), (1, {n_par}) or ({n_s}, {n_par})",
            arr.shape,
        )
    if not np.all(np.isfinite(arr)):
        raise InputError("params", "finite numbers", arr)
    return np.broadcast_to(arr, (n_s, n_par))


def _floris_hub_x(farm: Farm, wind_direction: np.ndarray, n_p: int) -> tuple[np.ndarray, ...]:
    """Wind-frame x [m] of the rotors as FLORIS 4.7 computes them, (S, T) each: rotated by
    ``(wd - 270) % 360`` deg, and as the mean of the P equal x of a rotor's points (which may
    round differently); the transverse velocities' ``dx >= 0`` test depends on those bits."""
    theta = np.radians((wind_direction - 270.0) % 360.0)[:, None]
    xc, yc = (farm.x.min() + farm.x.max()) / 2.0, (farm.y.min() + farm.y.max()) / 2.0
    xf = (farm.x[None, :] - xc) * np.cos(theta) - (farm.y[None, :] - yc) * np.sin(theta) + xc
    return xf, np.repeat(xf[:, :, None], n_p, axis=2).mean(axis=2)


def evaluate(
    farm: Farm,
    inflow: Inflow | None = None,
    controls: Controls | None = None,
    model: str | WakeModel | None = None,
    rotor_grid: RotorGrid | CubatureGrid | PolarGrid | None = None,
    params: ArrayLike | None = None,
) -> FarmResult:
    """Evaluate the steady-state surrogate for every scenario.

    Parameters
    ----------
    farm
        Layout and turbine type.
    inflow
        Ambient conditions; arrays of length S define S scenarios (one inflow is repeated for
        every scenario that ``controls`` or ``params`` define).
    controls
        Yaw and pitch, broadcast to (S, T); (S, T) set-points with a single inflow evaluate S
        scenarios.
    model
        A wake model or the name of a registered formulation (``"bastankhah2016"``, default;
        ``"floris-gauss"``; :func:`robustwf.wake.registry.names`).
    rotor_grid
        Rotor points and weights for rotor averaging (:mod:`robustwf.wake.rotor_grids`;
        default the 3 x 3 square within +-D/4).
    params
        Optional wake parameters per scenario, shape (S, N) with N the formulation's
        ``n_params`` (10 for both shipped ones), in the order of
        :func:`robustwf.wake.models.param_vector` (used to evaluate many parameter sets in one
        call, e.g. in calibration); default: the model's own parameters.

    Returns
    -------
    FarmResult
        Turbine quantities (S, T) and the farm power (S,).
    """
    model = get_model(model)
    inflow = inflow or Inflow()
    rotor_grid = rotor_grid or RotorGrid()
    u_s, wd_s, ti_s = inflow.arrays()
    n_s, n_t = _scenario_count(u_s.size, controls, params), farm.n_turbines
    if n_s != u_s.size:
        u_s, wd_s, ti_s = (np.broadcast_to(a, (n_s,)).copy() for a in (u_s, wd_s, ti_s))
    yaw_st, pitch_st = _controls(controls, n_s, n_t, wd_s)
    params_sn = _param_matrix(model, n_s, params)
    turbine = farm.turbine
    diameter, hub = turbine.rotor_diameter, turbine.hub_height

    xr_st, yr_st = rotate_to_wind_frame(farm.x, farm.y, wd_s)
    dy_p, dz_p = rotor_grid.offsets(diameter)
    if model.formulation.pieces.transverse:
        xf_st, xm_st = _floris_hub_x(farm, wd_s, dy_p.size)
        # turbines side by side see each other's transverse field in FLORIS's order only
        order = np.argsort(xf_st, axis=1)
    else:
        xf_st = xm_st = xr_st  # unused by the plain sweep
        order = np.argsort(xr_st, axis=1, kind="stable")
    w_ct_p, ct_cubic, w_pw_p = rotor_grid.averaging()
    z_ref = hub if inflow.reference_height is None else inflow.reference_height
    shear = float(inflow.shear_exponent)
    profile_p = ((hub + dz_p) / z_ref) ** inflow.shear_exponent
    u_init_sp = u_s[:, None] * profile_p[None, :]
    # FLORIS's dudz_initial: U alpha (1/z_ref)**alpha z**(alpha - 1)
    dudz_sp = u_s[:, None] * (shear * (1.0 / z_ref) ** shear * (hub + dz_p) ** (shear - 1.0))

    pt = turbine.pitch_table
    if pt is None:
        pitch_grid, pws_grid, ct_ratio = np.zeros(1), np.zeros(1), np.ones((1, 1))
    else:
        pitch_grid, pws_grid, ct_ratio = pt.pitch_deg, pt.wind_speed, pt.ct_ratio
    out = [np.empty((n_s, n_t)) for _ in range(7)]
    formulation = model.formulation
    formulation.pieces.sweep(
        np.array(params_sn, order="C"),
        order,
        xr_st,
        yr_st,
        np.ascontiguousarray(yaw_st),
        np.ascontiguousarray(pitch_st),
        u_init_sp,
        dy_p,
        dz_p,
        w_ct_p,
        bool(ct_cubic),
        w_pw_p,
        ti_s,
        float(diameter),
        float(formulation.ti_range),
        turbine.wind_speed,
        turbine.ct,
        pitch_grid,
        pws_grid,
        np.ascontiguousarray(ct_ratio),
        dudz_sp,
        float(hub),
        shear,
        xf_st,
        xm_st,
        *out,
    )
    rotor_speed, thrust_speed, ct_st, ai_st, ti_st, yaw_eff_st, ti_pre_st = out
    extra = {} if ct_cubic and w_ct_p is w_pw_p else {"thrust_speed": thrust_speed}
    if formulation.pieces.transverse:
        extra.update(effective_yaw=yaw_eff_st, deflection_ti=ti_pre_st)
    power_st = turbine_power(turbine, rotor_speed, yaw_st, pitch_st, inflow.air_density)

    return FarmResult(
        rotor_speed=rotor_speed,
        turbulence_intensity=ti_st,
        thrust_coefficient=ct_st,
        axial_induction=ai_st,
        power=power_st,
        yaw=np.array(yaw_st),
        pitch=np.array(pitch_st),
        wind_speed=u_s,
        wind_direction=wd_s,
        ambient_ti=ti_s,
        model=model.name,
        extra=extra,
    )
