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

import contextlib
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
    "FarmEvaluator",
    "rotate_to_wind_frame",
    "BACKENDS",
    "NUMPY_MAX_WORK",
]


#: largest |wind direction| accepted [deg]: ten turns. A compass direction beyond that is no
#: reading (1e20 deg keeps no digit of its angle); within it, directions are wrapped to [0, 360)
MAX_WIND_DIRECTION_DEG = 3600.0

#: largest free-stream wind speed [m/s]: the strongest surface gust ever measured (113 m/s,
#: Barrow Island, 1996); a faster mean inflow is a typo or a unit error
MAX_WIND_SPEED = 113.0

#: largest |blade pitch| [deg]: a blade is feathered at 90 deg, so a larger angle is no pitch
MAX_PITCH_DEG = 90.0

#: the sweeps :func:`evaluate` and :class:`FarmEvaluator` may run: ``"numba"``, the compiled
#: kernels (:mod:`robustwf.wake.kernel`; fastest per call, but a fresh process pays ~0.5-1 s for
#: numba's import and first-call set-up); ``"numpy"``, the same algorithm in NumPy
#: (:mod:`robustwf.wake.sweep_numpy`; no numba, a few ms for one 9-turbine scenario, equal to
#: rounding); ``"auto"``, NumPy for problems of at most :data:`NUMPY_MAX_WORK` and a formulation
#: whose pieces all have NumPy twins, else numba
BACKENDS = ("numba", "numpy", "auto")

#: the largest ``S T^2 P`` (scenarios, turbines squared, rotor points) that ``backend="auto"``
#: gives the NumPy sweep: at most ~0.1-0.2 s of NumPy (100 turbines, one scenario), below
#: numba's ~0.9 s CPU of import and first-call set-up in a fresh process
NUMPY_MAX_WORK = 100_000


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
    backend: str = "numba",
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
    backend
        Which sweep runs (:data:`BACKENDS`): ``"numba"`` (default), ``"numpy"`` or ``"auto"``
        (NumPy for small problems, :data:`NUMPY_MAX_WORK`); the results agree to rounding.

    Returns
    -------
    FarmResult
        Turbine quantities (S, T) and the farm power (S,).

    Raises
    ------
    InputError
        Inflow, set-points or parameters out of range, or an unknown ``backend``.

    See Also
    --------
    FarmEvaluator : the same evaluation with its set-up done once, for repeated calls.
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
    prepared = FarmEvaluator._prepared(farm, model, rotor_grid, inflow, backend)
    return prepared._solve(u_s, wd_s, ti_s, yaw_st, pitch_st, params_sn)


class FarmEvaluator:
    """A farm, a wake model and a rotor grid prepared once for many evaluations.

    :func:`evaluate` sets up the rotor points, the shear profile, the tables and the parameter
    vector on every call; a caller that evaluates the same farm again and again (the plant
    emulator, once per time step) builds a ``FarmEvaluator`` once and calls :meth:`solve`.
    The arithmetic is that of :func:`evaluate`: the results are the same bit for bit.

    Parameters
    ----------
    farm
        Layout and turbine type.
    model
        A wake model or a registered formulation's name, as for :func:`evaluate`.
    rotor_grid
        Rotor points and weights, as for :func:`evaluate`.
    air_density
        [kg/m^3].
    shear_exponent
        Power-law shear exponent [-].
    reference_height
        Height of the wind speed [m]; ``None`` means the hub height.
    backend
        Which sweep :meth:`solve` runs, as for :func:`evaluate` (default ``"numba"``).
    """

    def __init__(
        self,
        farm: Farm,
        model: str | WakeModel | None = None,
        rotor_grid: RotorGrid | CubatureGrid | PolarGrid | None = None,
        air_density: float = 1.225,
        shear_exponent: float = 0.12,
        reference_height: float | None = None,
        backend: str = "numba",
    ):
        model = get_model(model)
        inflow = Inflow(air_density=air_density, shear_exponent=shear_exponent,
                        reference_height=reference_height)
        inflow.arrays()  # validates the density, the shear and the reference height
        self._setup(farm, model, rotor_grid or RotorGrid(), inflow, backend)

    @classmethod
    def _prepared(cls, farm: Farm, model: WakeModel, rotor_grid: RotorGrid | CubatureGrid |
                  PolarGrid, inflow: Inflow, backend: str = "numba") -> FarmEvaluator:
        """An evaluator of already validated arguments (:func:`evaluate`'s)."""
        self = cls.__new__(cls)
        self._setup(farm, model, rotor_grid, inflow, backend)
        return self

    def _setup(self, farm: Farm, model: WakeModel, rotor_grid: RotorGrid | CubatureGrid |
               PolarGrid, inflow: Inflow, backend: str) -> None:
        if backend not in BACKENDS:
            raise InputError("backend", f"one of {list(BACKENDS)}", backend)
        self.backend = backend
        self.farm, self.model, self.rotor_grid = farm, model, rotor_grid
        self.air_density = inflow.air_density
        self.shear_exponent = inflow.shear_exponent
        self.reference_height = inflow.reference_height
        turbine = farm.turbine
        diameter, hub = turbine.rotor_diameter, turbine.hub_height
        self._dy_p, self._dz_p = rotor_grid.offsets(diameter)
        self._w_ct_p, ct_cubic, self._w_pw_p = rotor_grid.averaging()
        self._ct_cubic = bool(ct_cubic)
        self._thrust_extra = not (ct_cubic and self._w_ct_p is self._w_pw_p)
        z_ref = hub if inflow.reference_height is None else inflow.reference_height
        shear = float(inflow.shear_exponent)
        self._shear = shear
        self._profile_p = ((hub + self._dz_p) / z_ref) ** inflow.shear_exponent
        # FLORIS's dudz_initial: U alpha (1/z_ref)**alpha z**(alpha - 1)
        self._dudz_p = shear * (1.0 / z_ref) ** shear * (hub + self._dz_p) ** (shear - 1.0)
        pt = turbine.pitch_table
        if pt is None:
            pitch_grid, pws_grid, ct_ratio = np.zeros(1), np.zeros(1), np.ones((1, 1))
        else:
            pitch_grid, pws_grid, ct_ratio = pt.pitch_deg, pt.wind_speed, pt.ct_ratio
        self._tables = (turbine.wind_speed, turbine.ct, pitch_grid, pws_grid,
                        np.ascontiguousarray(ct_ratio))
        self._diameter, self._hub = float(diameter), float(hub)
        self._transverse = model.formulation.pieces.transverse
        self._ti_range = float(model.formulation.ti_range)
        self._center = ((farm.x.min() + farm.x.max()) / 2.0, (farm.y.min() + farm.y.max()) / 2.0)
        # the layout relative to the centre of the rotation, (1, T) rows
        self._dx_t = farm.x[None, :] - self._center[0]
        self._dy_t = farm.y[None, :] - self._center[1]
        self._default_params: dict[int, np.ndarray] = {}

    def solve(
        self,
        wind_speed: ArrayLike,
        wind_direction: ArrayLike,
        turbulence_intensity: ArrayLike,
        yaw: ArrayLike = 0.0,
        pitch: ArrayLike = 0.0,
        targets: ArrayLike | None = None,
        *,
        check: bool = True,
        power: bool = True,
    ) -> FarmResult:
        """Evaluate S scenarios of the prepared farm.

        Parameters
        ----------
        wind_speed, wind_direction, turbulence_intensity
            The inflow per scenario, (S,) or scalars, as the fields of :class:`Inflow`
            ([m/s], [deg], [-]).
        yaw, pitch
            Yaw misalignment relative to the wind (FLORIS sign) [deg] and pitch [deg],
            broadcast to (S, T); (S, T) set-points with a single inflow evaluate S scenarios,
            as in :func:`evaluate`.
        targets
            ``None`` (default): solve every turbine. Otherwise one turbine index per scenario,
            (S,): scenario s is solved only as far downstream as turbine ``targets[s]`` (it and
            the turbines before it in the scenario's upstream-to-downstream order, all that its
            state depends on); the other turbines' entries are NaN. The solved entries equal
            those of a full solve bit for bit.
        check
            ``True`` (default): check and broadcast the arguments as :func:`evaluate` does.
            ``False``: for a caller that steps the same solve thousands of times with arrays
            valid by construction (the plant emulator): the inflow must be (S,) float arrays
            (wind speed in [0, 100] m/s, TI in [0, 1], finite directions), the set-points
            (S, T) float arrays with ``|yaw| < 90`` and ``|pitch| <= 90`` [deg], ``targets``
            ``None`` or (S,) integer indices; nothing is checked, and the results of other
            input are undefined. The results of valid input are those of ``check=True`` bit
            for bit.
        power
            ``False``: leave the power out (``power`` is NaN), for a caller that computes it
            itself.

        Returns
        -------
        FarmResult
            As :func:`evaluate` returns.

        Raises
        ------
        InputError
            Inflow or set-points :func:`evaluate` refuses, or ``targets`` that are not one
            turbine index per scenario (field ``targets``).
        """
        if not check:
            wd_s = np.asarray(wind_direction)
            outside = (wd_s < 0.0) | (wd_s >= 360.0)
            if outside.any():
                wd_s = np.where(outside, np.mod(wd_s, 360.0), wd_s)
            return self._solve(np.asarray(wind_speed), wd_s, np.asarray(turbulence_intensity),
                               np.asarray(yaw), np.asarray(pitch), self._params(wd_s.size),
                               None if targets is None else np.asarray(targets), power)
        u_s, wd_s, ti_s = self._inflow_arrays(wind_speed, wind_direction, turbulence_intensity)
        n_s, n_t = u_s.size, self.farm.n_turbines
        if n_s == 1 and (np.ndim(yaw) == 2 or np.ndim(pitch) == 2):  # as evaluate counts them
            n_s = _scenario_count(1, Controls(yaw=yaw, pitch=pitch), None)
            u_s, wd_s, ti_s = (np.broadcast_to(a, (n_s,)).copy() for a in (u_s, wd_s, ti_s))
        yaw_st = pitch_st = None
        with contextlib.suppress(TypeError, ValueError):
            yaw_st = np.broadcast_to(np.asarray(yaw, dtype=float), (n_s, n_t))
            pitch_st = np.broadcast_to(np.asarray(pitch, dtype=float), (n_s, n_t))
        # NaN fails both comparisons: then _controls reports what is wrong
        if pitch_st is None or not (
            (np.abs(yaw_st) < 90.0).all() and (np.abs(pitch_st) <= MAX_PITCH_DEG).all()
        ):
            yaw_st, pitch_st = _controls(Controls(yaw=yaw, pitch=pitch), n_s, n_t, wd_s)
        target_s = None
        if targets is not None:
            target_s = np.asarray(targets)
            if (target_s.shape != (n_s,) or target_s.dtype.kind not in "iu"
                    or np.any((target_s < 0) | (target_s >= n_t))):
                raise InputError("targets", f"({n_s},) turbine indices in [0, {n_t})", targets)
        return self._solve(u_s, wd_s, ti_s, yaw_st, pitch_st, self._params(n_s), target_s,
                           power)

    def _params(self, n_s: int) -> np.ndarray:
        """The model's parameters for S scenarios, (S, N), built once per S."""
        params_sn = self._default_params.get(n_s)
        if params_sn is None:
            params_sn = np.array(_param_matrix(self.model, n_s, None), order="C")
            self._default_params[n_s] = params_sn
        return params_sn

    def _inflow_arrays(self, wind_speed: ArrayLike, wind_direction: ArrayLike,
                       turbulence_intensity: ArrayLike) -> tuple[np.ndarray, ...]:
        """(S,) copies of the inflow, checked as :meth:`Inflow.arrays` checks them; (S,) arrays
        of valid values take one range test each (NaN and inf fail it too), anything else goes
        through :meth:`Inflow.arrays`, which broadcasts scalars and names what is wrong."""
        try:
            u_s = np.array(wind_speed, dtype=float)
            wd_s = np.array(wind_direction, dtype=float)
            ti_s = np.array(turbulence_intensity, dtype=float)
        except (TypeError, ValueError):
            u_s = wd_s = ti_s = np.zeros(0)
        if (
            u_s.ndim == 1
            and u_s.shape == wd_s.shape == ti_s.shape
            and ((u_s >= 0.0) & (u_s <= MAX_WIND_SPEED)).all()
            and ((ti_s >= 0.0) & (ti_s <= 1.0)).all()
            and (np.abs(wd_s) <= MAX_WIND_DIRECTION_DEG).all()
            and u_s.size > 0
        ):
            outside = (wd_s < 0.0) | (wd_s >= 360.0)
            if outside.any():
                wd_s = np.where(outside, np.mod(wd_s, 360.0), wd_s)
            return u_s, wd_s, ti_s
        return Inflow(wind_speed, wind_direction, turbulence_intensity, self.air_density,
                      self.shear_exponent, self.reference_height).arrays()

    def _sweep(self, n_s: int, n_t: int, n_p: int):
        """The sweep of :attr:`backend` for S scenarios, T turbines and P rotor points."""
        pieces = self.model.formulation.pieces
        if self.backend == "numba":
            return pieces.sweep
        from robustwf.wake import sweep_numpy

        if self.backend == "auto" and (n_s * n_t * n_t * n_p > NUMPY_MAX_WORK
                                       or not sweep_numpy.available(pieces)):
            return pieces.sweep
        return sweep_numpy.make_sweep(pieces)

    def _solve(
        self,
        u_s: np.ndarray,
        wd_s: np.ndarray,
        ti_s: np.ndarray,
        yaw_st: np.ndarray,
        pitch_st: np.ndarray,
        params_sn: np.ndarray,
        target_s: np.ndarray | None = None,
        power: bool = True,
    ) -> FarmResult:
        """The sweep on validated (S,) and (S, T) arrays (the power left NaN if not
        ``power``)."""
        farm, model = self.farm, self.model
        n_s, n_t = yaw_st.shape
        dy_p = self._dy_p
        # rotate_to_wind_frame and _floris_hub_x, term for term, with the centre set up once
        (xc, yc), dx_t, dy_t = self._center, self._dx_t, self._dy_t
        theta = np.deg2rad(wd_s - 270.0)[:, None]
        c, s = np.cos(theta), np.sin(theta)
        xr_st, yr_st = dx_t * c - dy_t * s + xc, dx_t * s + dy_t * c + yc
        if self._transverse:
            theta = np.radians((wd_s - 270.0) % 360.0)[:, None]
            xf_st = dx_t * np.cos(theta) - dy_t * np.sin(theta) + xc
            xm_st = np.add.reduce(np.repeat(xf_st[:, :, None], dy_p.size, axis=2), axis=2)
            xm_st /= dy_p.size  # the mean of the P equal x of a rotor's points, as numpy's
            # turbines side by side see each other's transverse field in FLORIS's order only
            order = np.argsort(xf_st, axis=1)
        else:
            xf_st = xm_st = xr_st  # unused by the plain sweep
            order = np.argsort(xr_st, axis=1, kind="stable")
        if target_s is None:
            n_solve_s = np.full(n_s, n_t, dtype=np.int64)
            out = np.empty((7, n_s, n_t))
        else:
            n_solve_s = np.argmax(order == target_s[:, None], axis=1).astype(np.int64) + 1
            out = np.full((7, n_s, n_t), np.nan)
        u_init_sp = u_s[:, None] * self._profile_p[None, :]
        dudz_sp = u_s[:, None] * self._dudz_p
        turbine = farm.turbine
        self._sweep(n_s, n_t, dy_p.size)(
            params_sn if params_sn.flags.c_contiguous and params_sn.flags.writeable
            else np.array(params_sn, order="C"),
            order,
            n_solve_s,
            xr_st,
            yr_st,
            np.ascontiguousarray(yaw_st),
            np.ascontiguousarray(pitch_st),
            u_init_sp,
            dy_p,
            self._dz_p,
            self._w_ct_p,
            self._ct_cubic,
            self._w_pw_p,
            ti_s,
            self._diameter,
            self._ti_range,
            *self._tables,
            dudz_sp,
            self._hub,
            self._shear,
            xf_st,
            xm_st,
            *out,
        )
        rotor_speed, thrust_speed, ct_st, ai_st, ti_st, yaw_eff_st, ti_pre_st = out
        extra = {"thrust_speed": thrust_speed} if self._thrust_extra else {}
        if self._transverse:
            extra.update(effective_yaw=yaw_eff_st, deflection_ti=ti_pre_st)
        if not power:
            power_st = np.full((n_s, n_t), np.nan)
        elif target_s is None:
            power_st = turbine_power(turbine, rotor_speed, yaw_st, pitch_st, self.air_density)
        else:
            solved = np.isfinite(rotor_speed)
            power_st = np.full((n_s, n_t), np.nan)
            power_st[solved] = turbine_power(turbine, rotor_speed[solved], yaw_st[solved],
                                             pitch_st[solved], self.air_density)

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
