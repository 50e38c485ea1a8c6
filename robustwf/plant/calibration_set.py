"""The paper's calibration set generated from a plant's own steady flow (issue 15, item 5).

The paper calibrated its surrogate's Psi to single-turbine LES slices; here the "high-fidelity"
data are the plant the controller is run against, so that the whole cycle (calibrate, then
control) closes on any plant. :func:`plant_slices` builds the set as a
:data:`~robustwf.hifi.schema.SLICES` dataset, the schema :mod:`robustwf.hifi` writes and
:mod:`robustwf.calibration` reads:

- **cases** (:class:`CalibrationSetSpec`): one turbine (the case's turbine), free stream
  ``wind_speed`` (8 m/s), yaw -30 ... 30 deg at pitch 0 and pitch 1 ... 4 deg at yaw 0, at each
  of the turbulence intensities (the case's 6 % and 10 %), labelled as the OpenFOAM set
  (:func:`robustwf.hifi.openfoam.calibration_cases`);
- **points**: cross-stream planes at ``x_D`` = 3, 5, 7, 10 D on the rectangular grid of the
  shipped RANS set (y -2 ... 2 D in 41 points, z from hub - D/2 to hub + D in 16);
- **the steady flow**: for the ``emulator`` plant its own wake model, parameters and rotor
  grid (those of the :class:`~robustwf.plant.emulator.PlantEmulator` built from the plant's
  :class:`~robustwf.plant.emulator.EmulatorPhysics`) on the run settings' sheared inflow,
  sampled with :func:`robustwf.flowfield.sample_points`; for the ``foxes`` plant foxes' own
  steady flow at the points (:func:`robustwf.plant.foxes_plant.steady_flow`). The time
  average of a plant whose inflow does not vary is this steady flow;
- ``u_background``: the plant's turbine-free inflow at the points (the power-law shear
  profile), so that the calibration applies the surrogate's deficit to it as the paper did
  with the LES inflow (:mod:`robustwf.calibration.slices`).

The module sits in the plant layer (it builds plants; :mod:`robustwf.calibration` may not
import :mod:`robustwf.plant`, tests/test_layering.py); ``robustwf calibrate --from-plant`` and
the ``psi-plant`` study call it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any

import numpy as np

from robustwf.errors import InputError
from robustwf.farm import Farm
from robustwf.turbine import Turbine

if TYPE_CHECKING:
    import xarray as xr

    from robustwf.cases import Case
    from robustwf.plant.base import RunSettings
    from robustwf.wake.models import WakeModel

__all__ = [
    "CalibrationSetSpec",
    "emulator_slices",
    "foxes_slices",
    "model_slices",
    "plant_slices",
]


def _no_progress(_: str) -> None:
    return None


def _span(name: str, value: Sequence[float]) -> tuple[float, float, int]:
    try:
        a, b, n = value
        a, b, n = float(a), float(b), int(n)
    except (TypeError, ValueError) as err:
        raise InputError(name, "(first, last, count) [D, D, -]", value) from err
    if not (np.isfinite(a) and np.isfinite(b) and a <= b and n >= 1):
        raise InputError(name, "first <= last and a count >= 1", value)
    return a, b, n


@dataclass(frozen=True)
class CalibrationSetSpec:
    """Cases and sampling grid of a plant calibration set (defaults: the paper's cases on the
    grid of the shipped RANS set ``data/hifi/calibration_rans.nc``).

    Parameters
    ----------
    yaws
        Yaw angles at pitch 0 [deg, surrogate sign].
    pitches
        Pitch angles at yaw 0 [deg]; 0 is already among the yaw cases.
    turbulence_intensities
        Ambient turbulence intensities [-]; every case is generated at each.
    wind_speed
        Free-stream wind speed at hub height [m/s].
    x_D
        Downstream distances of the slices [D].
    y_D
        ``(first, last, count)`` of the lateral offsets [D, D, -].
    z_D
        ``(first, last, count)`` of the heights relative to the hub [D, D, -].
    """

    yaws: tuple[float, ...] = (-30.0, -20.0, -10.0, 0.0, 10.0, 20.0, 30.0)
    pitches: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0)
    turbulence_intensities: tuple[float, ...] = (0.06, 0.10)
    wind_speed: float = 8.0
    x_D: tuple[float, ...] = (3.0, 5.0, 7.0, 10.0)
    y_D: tuple[float, float, int] = (-2.0, 2.0, 41)
    z_D: tuple[float, float, int] = (-0.5, 1.0, 16)

    def __post_init__(self) -> None:
        for name in ("yaws", "pitches", "turbulence_intensities", "x_D"):
            values = tuple(float(v) for v in getattr(self, name))
            if not all(np.isfinite(values)):
                raise InputError(f"calibration_set.{name}", "finite numbers", values)
            object.__setattr__(self, name, values)
        if not self.yaws:
            raise InputError("calibration_set.yaws", "at least one yaw angle [deg]", self.yaws)
        if any(abs(v) >= 90 for v in self.yaws):
            raise InputError("calibration_set.yaws", "angles in (-90, 90) [deg]", self.yaws)
        if not self.turbulence_intensities or not all(
                0 < v < 1 for v in self.turbulence_intensities):
            raise InputError("calibration_set.turbulence_intensities",
                             "at least one value in (0, 1) [-]", self.turbulence_intensities)
        if not self.x_D or not all(v > 0 for v in self.x_D):
            raise InputError("calibration_set.x_D", "at least one positive distance [D]",
                             self.x_D)
        if not (np.isfinite(self.wind_speed) and self.wind_speed > 0):
            raise InputError("calibration_set.wind_speed", "a positive speed [m/s]",
                             self.wind_speed)
        object.__setattr__(self, "y_D", _span("calibration_set.y_D", self.y_D))
        object.__setattr__(self, "z_D", _span("calibration_set.z_D", self.z_D))

    def cases(self) -> list[Any]:
        """The single-turbine cases (:class:`robustwf.hifi.openfoam.SingleCase`), in the order
        of the shipped set."""
        from robustwf.hifi.openfoam import calibration_cases

        return calibration_cases(self.yaws, self.pitches, self.turbulence_intensities)

    def grid(self, turbine: Turbine) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The slice axes: ``x_D`` [D], ``y`` [m] (from the rotor centre), ``z`` [m] (above
        ground).

        Parameters
        ----------
        turbine
            The turbine (rotor diameter and hub height).
        """
        d, hub = float(turbine.rotor_diameter), float(turbine.hub_height)
        y = np.linspace(self.y_D[0], self.y_D[1], self.y_D[2]) * d
        z = hub + np.linspace(self.z_D[0], self.z_D[1], self.z_D[2]) * d
        if z.min() <= 0:
            raise InputError("calibration_set.z_D", "heights above ground (hub + z_D D > 0)",
                             self.z_D)
        return np.asarray(self.x_D, float), y, z

    def points(self, turbine: Turbine) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every slice point (x, y, z) [m], rotor at x = y = 0, flattened in (x_D, y, z) order.

        Parameters
        ----------
        turbine
            The turbine (rotor diameter and hub height).
        """
        xd, y, z = self.grid(turbine)
        gx, gy, gz = np.meshgrid(xd * float(turbine.rotor_diameter), y, z, indexing="ij")
        return gx.ravel(), gy.ravel(), gz.ravel()


def _dataset(spec: CalibrationSetSpec, turbine: Turbine, u_cn: np.ndarray,
             background_n: np.ndarray, source: str, attrs: dict[str, Any]) -> xr.Dataset:
    """The :data:`~robustwf.hifi.schema.SLICES` dataset of a generated set."""
    import xarray as xr

    from robustwf.hifi.schema import SLICES, apply_schema, validate

    cases = spec.cases()
    xd, y, z = spec.grid(turbine)
    shape = (len(cases), xd.size, y.size, z.size)
    dims = ("case", "x_D", "y", "z")
    n_c = len(cases)
    ds = xr.Dataset(
        {"u": (dims, np.asarray(u_cn, float).reshape(shape)),
         "u_background": (dims, np.broadcast_to(np.asarray(background_n, float).reshape(
             shape[1:]), shape).copy())},
        coords={
            "case": [c.label for c in cases], "x_D": xd, "y": y, "z": z,
            "yaw": ("case", [c.yaw for c in cases]),
            "pitch": ("case", [c.pitch for c in cases]),
            "inflow": ("case", [c.inflow_label for c in cases]),
            "wind_speed": ("case", np.full(n_c, spec.wind_speed)),
            "turbulence_intensity": ("case", [c.turbulence_intensity for c in cases]),
            "rotor_diameter": ("case", np.full(n_c, float(turbine.rotor_diameter))),
            "hub_height": ("case", np.full(n_c, float(turbine.hub_height))),
        },
        attrs={
            "title": "Single-turbine wake slices of a plant's steady flow (calibration set)",
            "source": source,
            "history": f"{datetime.now(UTC).isoformat(timespec='seconds')} "
                       "robustwf.plant.calibration_set",
            "generator": "robustwf.plant.calibration_set",
            "case_set": "calibration",
            "yaw_convention": "surrogate/FLORIS sign: positive yaw turns the rotor normal "
                              "counter-clockwise seen from above and deflects the wake to -y",
            **attrs,
        },
    )
    ds = apply_schema(ds, SLICES)
    validate(ds, SLICES)
    return ds


def _case_arrays(spec: CalibrationSetSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    cases = spec.cases()
    return (np.array([c.turbulence_intensity for c in cases]),
            np.array([c.yaw for c in cases]), np.array([c.pitch for c in cases]))


def _background(spec: CalibrationSetSpec, turbine: Turbine, shear_exponent: float
                ) -> np.ndarray:
    """The turbine-free power-law profile [m/s] at every point, (N,)."""
    z = spec.points(turbine)[2]
    return spec.wind_speed * (z / float(turbine.hub_height)) ** float(shear_exponent)


def model_slices(turbine: Turbine, model: str | WakeModel,
                 spec: CalibrationSetSpec | None = None, rotor_grid: Any = None,
                 shear_exponent: float = 0.0, air_density: float = 1.225,
                 source: str | None = None) -> xr.Dataset:
    """The calibration set of a steady wake model: its flow sampled at the slice points.

    Parameters
    ----------
    turbine
        The turbine at the origin.
    model
        The wake model (formulation and parameters) or its name.
    spec
        Cases and grid (default :class:`CalibrationSetSpec`).
    rotor_grid
        Rotor grid of the solve (:func:`robustwf.solver.evaluate`; ``None`` its default).
    shear_exponent
        Power-law exponent of the inflow profile [-] (0: uniform).
    air_density
        [kg/m^3].
    source
        The ``source`` attribute (default names the model).

    Returns
    -------
    xarray.Dataset
        A :data:`~robustwf.hifi.schema.SLICES` dataset with ``u`` and ``u_background``.
    """
    from robustwf.flowfield import sample_points
    from robustwf.solver import Controls, Inflow
    from robustwf.wake.models import get_model

    spec = spec or CalibrationSetSpec()
    m = get_model(model)
    ti_c, yaw_c, pitch_c = _case_arrays(spec)
    n_c = ti_c.size
    inflow = Inflow(wind_speed=np.full(n_c, spec.wind_speed), wind_direction=270.0,
                    turbulence_intensity=ti_c, air_density=air_density,
                    shear_exponent=float(shear_exponent))
    controls = Controls(yaw=yaw_c[:, None], pitch=pitch_c[:, None])
    x, y, z = spec.points(turbine)
    farm = Farm([0.0], [0.0], turbine, name="single")
    u = sample_points(farm, x, y, z, inflow, controls, m, rotor_grid=rotor_grid)
    text = source or (f"robustwf steady wake model {m.name} "
                      f"({type(m.params).__name__} {m.params.to_dict()}), shear "
                      f"{float(shear_exponent):g}")
    return _dataset(spec, turbine, u, _background(spec, turbine, shear_exponent), text,
                    {"plant_model": m.name,
                     "plant_params": str({k: float(v) for k, v in m.params.to_dict().items()}),
                     "shear_exponent": float(shear_exponent)})


def emulator_slices(turbine: Turbine, run: RunSettings | None = None, physics: Any = None,
                    spec: CalibrationSetSpec | None = None) -> xr.Dataset:
    """The calibration set of the ``emulator`` plant: its steady wake model (the model,
    parameters and rotor grid of the :class:`~robustwf.plant.emulator.PlantEmulator` its
    physics builds) on the run's sheared inflow.

    Parameters
    ----------
    turbine
        The turbine.
    run
        Run settings (shear exponent, air density; default
        :class:`~robustwf.plant.base.RunSettings`).
    physics
        The emulator's own settings (default: the plant registry's defaults).
    spec
        Cases and grid.
    """
    from robustwf.plant.base import RunSettings
    from robustwf.plant.registry import get_plant

    run = (run or RunSettings()).run_settings()
    entry = get_plant("emulator")
    physics = entry.plant_settings(physics)
    # a short run: only the plant's steady model and rotor grid are used
    plant = entry.build(Farm([0.0], [0.0], turbine, name="single"),
                        replace(run, duration_s=2 * run.dt_s), physics)
    source = (f"robustwf emulator plant's steady flow: {plant.model.name} "
              f"({physics}), shear {run.shear_exponent:g}")
    ds = model_slices(turbine, plant.model, spec, rotor_grid=getattr(plant, "rotor_grid", None),
                      shear_exponent=run.shear_exponent, air_density=run.air_density,
                      source=source)
    ds.attrs["plant"] = "emulator"
    return ds


def foxes_slices(turbine: Turbine, run: RunSettings | None = None, settings: Any = None,
                 spec: CalibrationSetSpec | None = None) -> xr.Dataset:
    """The calibration set of the ``foxes`` plant: foxes' steady flow with the plant's wake,
    turbulence, deflection and rotor models (:func:`robustwf.plant.foxes_plant.steady_flow`).

    foxes' plant takes its thrust from the turbine's ``Ct(U)`` table, so the blade pitch does
    not act on its wakes (as in the dynamic plant): the pitch cases have the pitch-0 wake.

    Parameters
    ----------
    turbine
        The turbine.
    run
        Run settings (shear exponent, air density).
    settings
        The foxes plant's :class:`~robustwf.plant.foxes_plant.FoxesSettings` (default its
        defaults).
    spec
        Cases and grid.
    """
    from robustwf.plant.base import RunSettings
    from robustwf.plant.foxes_plant import steady_flow
    from robustwf.plant.registry import get_plant

    run = (run or RunSettings()).run_settings()
    spec = spec or CalibrationSetSpec()
    entry = get_plant("foxes")
    entry.check_available()
    settings = entry.plant_settings(settings)
    ti_c, yaw_c, _ = _case_arrays(spec)
    x, y, z = spec.points(turbine)
    u = steady_flow(turbine, settings, spec.wind_speed, ti_c, yaw_c, np.stack([x, y, z], -1),
                    shear_exponent=run.shear_exponent, air_density=run.air_density)
    ds = _dataset(spec, turbine, u, _background(spec, turbine, run.shear_exponent),
                  f"foxes plant's steady flow ({settings}), shear {run.shear_exponent:g}",
                  {"shear_exponent": float(run.shear_exponent)})
    ds.attrs["plant"] = "foxes"
    return ds


#: plant name -> generator ``(turbine, run, plant settings, spec) -> dataset``
_GENERATORS: dict[str, Callable[..., xr.Dataset]] = {
    "emulator": emulator_slices,
    "foxes": foxes_slices,
}


def plant_slices(plant: str, case: str | Case = "acc2019",
                 spec: CalibrationSetSpec | None = None,
                 progress: Callable[[str], None] = _no_progress,
                 **overrides: Any) -> xr.Dataset:
    """The calibration set of a registered plant for a case: the case's turbine and the
    plant's settings from its ``plant`` section
    (:func:`~robustwf.plant.registry.plant_settings_from_case`).

    Parameters
    ----------
    plant
        ``"emulator"`` or ``"foxes"``.
    case
        A case name, file or :class:`~robustwf.cases.Case`.
    spec
        Cases and grid (default :class:`CalibrationSetSpec` with the case's turbulence
        intensity first and 10 %, or 6 % and 10 % when the case's is one of them).
    progress
        Called with a line of text per step.
    **overrides
        Fields of the run settings or of the plant's own settings.

    Raises
    ------
    InputError
        An unknown plant (field ``plant``).
    """
    from robustwf.cases import load_case
    from robustwf.plant.registry import plant_settings_from_case

    if plant not in _GENERATORS:
        raise InputError("plant", f"one of {sorted(_GENERATORS)}", plant)
    c = load_case(case) if isinstance(case, str) else case
    run, own = plant_settings_from_case(c.sections, plant, **overrides)
    if spec is None:
        ti = float(c.inflow.arrays()[2][0])
        second = 0.10 if abs(ti - 0.10) > 1e-9 else 0.06
        spec = CalibrationSetSpec(turbulence_intensities=tuple(sorted({round(ti, 6), second})))
    n_cases = len(spec.cases())
    progress(f"generating {n_cases} single-turbine cases from the {plant} plant's steady flow "
             f"({c.name}: D = {c.farm.turbine.rotor_diameter:g} m, slices at "
             f"{', '.join(f'{v:g}' for v in spec.x_D)} D)")
    ds = _GENERATORS[plant](c.farm.turbine, run, own, spec)
    ds.attrs["plant_case"] = c.name
    progress(f"generated {n_cases} cases x {ds.sizes['x_D'] * ds.sizes['y'] * ds.sizes['z']} "
             "points")
    return ds
