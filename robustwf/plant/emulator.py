"""A plant emulator that plays SOWFA's part on a laptop.

It connects to the controller's ZeroMQ server as SOWFA does (a REQ client, 2019 field layout,
one request per time step of dt = 0.5 s, setpoints applied one step later) and adds the
dynamics the steady surrogate lacks:

- **yaw actuator**: the nacelle heading moves towards the compass setpoint at a limited rate
  (1 deg/s default);
- **time-varying inflow**: the farm-wide wind speed and direction follow Ornstein-Uhlenbeck
  processes (slow, mesoscale-like variability), frozen and advected through the farm at the
  mean speed (Taylor's hypothesis); each turbine also feels rotor-effective turbulence, an
  OU process of std ``rotor_turbulence * I * U`` and time scale ``rotor_turbulence_tau_s``;
- **spatial heterogeneity**: a fixed per-turbine speed factor and direction offset;
- **wake propagation delay**: the wake of turbine i reaches turbine j after
  ``(x_j - x_i) / (convection_factor * U)`` (wind frame); turbine j's power is evaluated with
  the upstream turbines' yaw angles of that retarded time (one scenario per turbine, all in one
  batched surrogate call per step);
- **measurement noise** on the reported generator power;
- rotor torque and thrust reported as SOWFA does, divided by the air density.

The steady wake physics (:class:`EmulatorPhysics`) is FLORIS 4.7's Gauss-Curl hybrid
(``floris-gch``: gauss deficit and deflection, secondary steering, yaw-added recovery) averaged
over the rotor disc (FLORIS's cubature rule of order 3, 9 points inside the disc, area
weights), in the LES's sheared inflow (neutral, z0 = 0.0002 m: power-law exponent
``1/ln(90/0.0002) = 0.077`` at hub height, :class:`~robustwf.plant.base.RunSettings`), with the
parameter set ``sowfa_acc2019`` and the plant turbine's yaw-loss exponent 1.99 fitted to the
SOWFA LES powers of the acc2019 case (``studies/fit_plant.py``, ``data/acc2019_les_powers.csv``).
Held at the LES's yaw settings its expected mean powers (the many-seed limit) meet the LES
within the gate's tolerances (:mod:`robustwf.plant.gate`, ``studies/plant_gate.py``). It is a
different model from the acc2019 controller's surrogate (``bastankhah2016`` with the paper's
calibrated parameters: potential core, other x0 form, other turbulence model and combination, no
transverse velocities, a 3 x 3 grid within +-D/4, uniform inflow, pP 1.88). Until issue 15 the
emulator ran ``floris-gauss`` on a 5 x 5 square spanning +-R, 12 of whose 25 points lie outside
the disc: a waked rotor saw half free stream, so steering a wake hardly changed the downstream
power (setting A's gain -2 %, LES +9 %) and the controllers could gain nothing; the gap was the
plant's rotor averaging, not the difference between the two formulations. See
:class:`EmulatorPhysics` (the emulator's own physics) and
:class:`~robustwf.plant.base.RunSettings` (what every plant shares).

A seed fixes the whole inflow realisation and the noise, so every controller faces the same
inflow (a one-to-one comparison, as the paper's identical LES inflows).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, ClassVar

import numpy as np

from robustwf.conventions import yaw_from_heading
from robustwf.errors import InputError, all_finite
from robustwf.farm import Farm
from robustwf.plant.base import PlantBase, RunSettings
from robustwf.plant.inflow import InflowRealisation
from robustwf.plant.outputs import plant_time_series, rotor_loads, turbine_outputs, yaw_actuator
from robustwf.solver import (
    MAX_PITCH_DEG,
    CubatureGrid,
    FarmEvaluator,
    Inflow,
    PolarGrid,
    RotorGrid,
)
from robustwf.wake.models import WakeModel, get_model
from robustwf.wake.rotor_grids import rotor_grid_from_spec

if TYPE_CHECKING:
    import xarray as xr

__all__ = [
    "EmulatorPhysics",
    "EmulatorSettings",
    "InflowRealisation",
    "PlantEmulator",
    "RETIRED_KEYS",
    "emulator_settings_from_case",
    "plant_farm",
    "rotor_grid_from_spec",
    "run_emulator",
    "plant_time_series",
    "rotor_loads",
    "turbine_outputs",
    "yaw_actuator",
]


#: retired ``plant:`` keys of the emulator and what replaces them (refused with a
#: :class:`~robustwf.errors.ConfigError` naming the replacement)
RETIRED_KEYS: dict[str, str] = {
    "rotor_points": "rotor_grid (a disc grid spec such as 'cubature3', 'polar3x8' or 'square3')",
    "rotor_radius_ratio": "rotor_grid (e.g. 'square3r0.5'; points outside the disc need the "
                          "suffix '+outside')",
}

@dataclass(frozen=True)
class EmulatorPhysics:
    """The emulator's own physics, beyond the :class:`~robustwf.plant.base.RunSettings` every
    plant shares (units in brackets).

    The defaults are the plant fitted to the acc2019 SOWFA LES (``studies/fit_plant.py``):
    FLORIS 4.7's Gauss-Curl hybrid with the ``sowfa_acc2019`` parameter set, averaged over the
    rotor disc by FLORIS's cubature rule of order 3.

    Parameters
    ----------
    convection_factor
        Wake convection speed as a fraction of the wind speed [-]. 0.7: a yaw change reaches
        the next row (5 D = 632 m) after 632 / (0.7 * 8) = 113 s, the about 110 s per row of the
        SOWFA LES: in the paper (Doekemeijer et al. 2019, Section "Simulation results") the
        turbines yawed at 600 s weaken their wakes and the gain reaches turbine 7, two rows
        downstream, around 800 s (the case notes, ``shared/reference/acc2019_case.md``).
    model, params
        The emulator's steady wake model and its parameter set (:func:`robustwf.wake.models.
        get_model`).
    rotor_grid
        Where the rotor is averaged: a spec of :func:`rotor_grid_from_spec` (default
        ``"cubature3"``, 9 points inside the disc with area weights).
    cosine_loss_exponent
        The plant turbine's yaw power-loss exponent pP [-] (``cos(gamma)**pP``), fitted to the
        LES's front-row power loss in setting A (``studies/fit_plant.py``: 1.99); ``None``: the
        farm's turbine's own (1.88 for the NREL 5-MW). The controller keeps its turbine's.
    """

    convection_factor: float = 0.7
    model: str = "floris-gch"
    params: str = "sowfa_acc2019"
    rotor_grid: str = "cubature3"
    cosine_loss_exponent: float | None = 1.99
    #: keys the settings no longer take, with their replacement (read by the registry)
    retired_keys: ClassVar[dict[str, str]] = RETIRED_KEYS

    def __post_init__(self) -> None:
        if not (np.isfinite(self.convection_factor) and self.convection_factor > 0):
            raise InputError("emulator.convection_factor", "a positive number",
                             self.convection_factor)
        self.grid()
        pp = self.cosine_loss_exponent
        if pp is not None and not (isinstance(pp, (int, float)) and np.isfinite(pp) and pp > 0):
            raise InputError("emulator.cosine_loss_exponent", "a positive number or None", pp)

    def grid(self) -> RotorGrid | CubatureGrid | PolarGrid:
        """The rotor grid (:func:`rotor_grid_from_spec`)."""
        return rotor_grid_from_spec(self.rotor_grid)

    def wake_model(self) -> WakeModel:
        """The steady wake model with its parameters."""
        return get_model(self.model, self.params)


def plant_farm(farm: Farm, physics: EmulatorPhysics) -> Farm:
    """The farm as the plant sees it: the turbine with the plant's yaw power-loss exponent.

    Parameters
    ----------
    farm
        The controller's farm.
    physics
        The emulator physics.
    """
    pp = physics.cosine_loss_exponent
    if pp is None or pp == farm.turbine.cosine_loss_exponent:
        return farm
    return replace(farm, turbine=replace(farm.turbine, cosine_loss_exponent=float(pp)))


@dataclass(frozen=True)
class EmulatorSettings(RunSettings):
    """Run settings and emulator physics in one (the form a case's ``plant`` section and older
    code use); :meth:`split` separates them.

    Parameters
    ----------
    duration_s, dt_s, start_time_s, wind_speed, wind_direction, turbulence_intensity
        See :class:`~robustwf.plant.base.RunSettings`.
    speed_std, speed_tau_s, direction_std, direction_tau_s
        See :class:`~robustwf.plant.base.RunSettings`.
    rotor_turbulence, rotor_turbulence_tau_s, speed_heterogeneity, direction_heterogeneity
        See :class:`~robustwf.plant.base.RunSettings`.
    power_noise, yaw_rate_deg_s, shear_exponent, air_density, seed
        See :class:`~robustwf.plant.base.RunSettings`.
    direction_reading_std, direction_reading_tau_s
        See :class:`~robustwf.plant.base.RunSettings`.
    convection_factor, model, params, rotor_grid, cosine_loss_exponent
        See :class:`EmulatorPhysics`.
    """

    convection_factor: float = 0.7
    model: str = "floris-gch"
    params: str = "sowfa_acc2019"
    rotor_grid: str = "cubature3"
    cosine_loss_exponent: float | None = 1.99

    def __post_init__(self) -> None:
        super().__post_init__()
        self.physics()

    def physics(self) -> EmulatorPhysics:
        """The emulator physics part."""
        names = [f.name for f in fields(EmulatorPhysics)]
        return EmulatorPhysics(**{n: getattr(self, n) for n in names})

    def split(self) -> tuple[RunSettings, EmulatorPhysics]:
        """The run settings and the emulator physics."""
        return self.run_settings(), self.physics()

    @classmethod
    def join(cls, run: RunSettings, physics: EmulatorPhysics | None = None) -> EmulatorSettings:
        """Run settings and emulator physics in one.

        Parameters
        ----------
        run
            The run settings.
        physics
            The emulator physics (default: its defaults).
        """
        return cls(**asdict(run.run_settings()), **asdict(physics or EmulatorPhysics()))


class PlantEmulator(PlantBase):
    """The emulated wind farm, stepped one time step at a time (a
    :class:`~robustwf.plant.base.Plant`).

    Parameters
    ----------
    farm
        Layout and turbine (the emulator uses the same geometry as the controller).
    settings
        :class:`~robustwf.plant.base.RunSettings`; an :class:`EmulatorSettings` also gives the
        physics.
    physics
        :class:`EmulatorPhysics`; default that of ``settings`` or the defaults.
    """

    name = "emulator"

    def __init__(
        self,
        farm: Farm,
        settings: RunSettings | None = None,
        physics: EmulatorPhysics | None = None,
    ):
        settings = settings or EmulatorSettings()
        if physics is None:
            physics = settings.physics() if isinstance(settings, EmulatorSettings) else (
                EmulatorPhysics())
        if not isinstance(physics, EmulatorPhysics):
            raise InputError("physics", "an EmulatorPhysics or None", physics)
        super().__init__(plant_farm(farm, physics), settings)
        self.physics = physics
        s, ph = settings, physics
        self.model = ph.wake_model()
        self.rotor_grid = ph.grid()
        n_t = farm.n_turbines
        xw_t = self.wind_frame_x_t
        dx_ij = xw_t[None, :] - xw_t[:, None]  # x_j - x_i
        speed = ph.convection_factor * s.wind_speed
        self.delay_steps_ij = np.rint(np.maximum(dx_ij, 0.0) / speed / s.dt_s).astype(int)
        self.history = int(self.delay_steps_ij.max()) + 1
        self._yaw_hist = np.zeros((self.history, n_t))
        # per-step constants, built once
        self._diag = np.arange(n_t)
        self._pitch_tt = np.zeros((n_t, n_t))  # every scenario's pitch, refilled each step
        self._ti_t = np.full(n_t, s.turbulence_intensity)
        self._ti_t.flags.writeable = False
        # the farm, model and grid set up once; scenario j is solved as far as turbine j
        self._evaluator = FarmEvaluator(self.farm, self.model, self.rotor_grid,
                                        air_density=s.air_density,
                                        shear_exponent=s.shear_exponent)
        # the whole inflow realisation checked once, so that each step solves unchecked
        Inflow(np.outer(self.inflow.wind_speed, self.inflow.speed_factor_t).ravel(),
               np.add.outer(self.inflow.wind_direction, self.inflow.direction_offset_t).ravel(),
               self._ti_t[0]).arrays()

    def apply(self, heading_deg: np.ndarray, pitch_deg: np.ndarray) -> None:
        """Set new targets (:meth:`PlantBase.apply`), checked here once instead of at every
        step's solve.

        Parameters
        ----------
        heading_deg
            Target nacelle headings [deg, compass], (T,), finite.
        pitch_deg
            Blade pitch [deg], (T,), ``|pitch| <= 90``.

        Raises
        ------
        InputError
            Headings that are not finite (field ``heading_deg``) or pitch outside +-90 deg or
            not finite (field ``pitch_deg``).
        """
        heading = np.asarray(heading_deg, dtype=float)
        pitch = np.asarray(pitch_deg, dtype=float)
        # checked every step: on lists, cheaper than NumPy's reductions (NaN fails both)
        if not all_finite(heading):
            raise InputError("heading_deg", "finite nacelle headings [deg]", heading_deg)
        if not all(abs(p) <= MAX_PITCH_DEG for p in pitch.ravel().tolist()):
            raise InputError("pitch_deg", f"blade pitch angles with |pitch| <= {MAX_PITCH_DEG:g} "
                             "[deg]", pitch_deg)
        super().apply(heading, pitch)

    def time_series_attrs(self) -> dict[str, Any]:
        """``plant`` and the physics as ``emulator_<field>`` attributes."""
        return {**super().time_series_attrs(),
                **{f"emulator_{k}": v for k, v in asdict(self.physics).items()}}

    def step(self) -> dict[str, np.ndarray]:
        """Advance one time step and return what the turbines measure and the truth.

        Returns
        -------
        dict
            ``time_s``, ``power_W`` (measured, noisy), ``true_power_W``, ``torque_per_rho``,
            ``thrust_per_rho``, ``yaw_deg`` (misalignment), ``heading_deg``,
            ``wind_speed``/``wind_direction`` (farm-wide at the upstream edge), ``rotor_speed``.
        """
        k = self._k
        self._turn_nacelles()
        ws_t, wd_t = self._ambient_t(k)
        wind_t = ws_t * self.inflow.speed_factor_t
        dir_t = wd_t + self.inflow.direction_offset_t
        yaw_t = yaw_from_heading(self.heading_t, dir_t)
        self._yaw_hist[k % self.history] = yaw_t
        lag = np.minimum(self.delay_steps_ij, k)  # (i, j): steps turbine i's wake takes to j
        rows = (k - lag) % self.history
        diag = self._diag
        yaw_ji = self._yaw_hist[rows.T, diag[None, :]]  # scenario j sees yaw_i(t - lag)
        yaw_ji[diag, diag] = yaw_t
        # np.clip's values, without its Python wrapper's cost (a few us each step)
        np.minimum(np.maximum(yaw_ji, -89.0, out=yaw_ji), 89.0, out=yaw_ji)

        pitch_tt = self._pitch_tt
        pitch_tt[...] = self.pitch_t
        result = self._evaluator.solve(
            wind_t, dir_t, self._ti_t, yaw_ji, pitch_tt,
            targets=diag, check=False, power=False,
        )
        u_rot = result.rotor_speed[diag, diag] * (
            1.0 + self.inflow.rotor_factor_kt[k + self._n_extra]
        )
        return self._outputs(k, u_rot, yaw_t, result.thrust_coefficient[diag, diag])


def run_emulator(
    address: str,
    farm: Farm,
    settings: EmulatorSettings | RunSettings | None = None,
    out: str | Path | None = None,
    timeout_s: float = 120.0,
    progress: Callable[[float], None] | None = None,
    physics: EmulatorPhysics | None = None,
) -> xr.Dataset:
    """Run the emulator against the controller server at ``address`` for the whole duration
    (:func:`robustwf.plant.driver.run_plant` with the ``emulator`` plant).

    Parameters
    ----------
    address
        The server's endpoint (``tcp://127.0.0.1:PORT``).
    farm, settings
        The plant; an :class:`EmulatorSettings` also gives the physics.
    out
        NetCDF file for the plant's time series (written atomically at the end; ``complete``
        attribute 1), or ``None``.
    timeout_s
        Longest wait for one reply [s] (SOWFA would wait forever).
    progress
        Called with the fraction done, about every 5 % of the run.
    physics
        The emulator physics; default that of ``settings`` or the defaults.

    Returns
    -------
    xarray.Dataset
        The time series (dims time, turbine).
    """
    from robustwf.plant.driver import run_plant

    return run_plant(address, farm, "emulator", settings, physics, out=out, timeout_s=timeout_s,
                     progress=progress)


def emulator_settings_from_case(sections: dict, **overrides: Any) -> EmulatorSettings:
    """Emulator settings from a case's ``plant`` and ``simulation`` sections plus overrides.

    Parameters
    ----------
    sections
        The case's sections (``plant``: fields of :class:`EmulatorSettings`; ``simulation``:
        ``duration`` [s], ``dt`` [s]).
    **overrides
        Fields of :class:`EmulatorSettings`; ``None`` values are left out.

    Raises
    ------
    ConfigError
        A ``plant`` key that is not a field (field ``case.plant``).
    InputError
        An override that is not a field (field ``overrides``).
    """
    from robustwf.plant.registry import plant_settings_from_case

    return EmulatorSettings.join(*plant_settings_from_case(sections, "emulator", **overrides))
