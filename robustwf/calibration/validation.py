"""Validation of the surrogate against a high-fidelity farm flow: :func:`validate_farm`.

It compares a farm-flow dataset (hub-height plane and turbine powers) with the surrogate under
several parameter sets: per-turbine power, hub-height wake profiles at given distances behind the
turbine rows, and the plane's RMS error.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from robustwf.calibration.common import Progress, no_progress
from robustwf.errors import DataError, InputError, check_positive
from robustwf.farm import Farm
from robustwf.wake.models import get_model, param_vector
from robustwf.wake.params import WakeParams

__all__ = ["ValidationResult", "validate_farm"]


@dataclass
class ValidationResult:
    """The outcome of :func:`validate_farm`.

    Parameters
    ----------
    dataset
        ``power`` (param_set, turbine) [W] with the high-fidelity ``power_hifi`` (turbine);
        hub-height profiles ``u_profile`` (param_set, station, y) and ``u_profile_hifi``
        (station, y) [m/s]; the surrogate plane ``u_plane`` (param_set, y, x).
    summary
        Per parameter set: power errors [W] and relative errors [-], plane and profile RMS
        errors [m/s].
    """

    dataset: xr.Dataset
    summary: dict[str, dict[str, Any]]


def validate_farm(farm_flow: xr.Dataset, param_sets: Mapping[str, WakeParams],
                  model: str = "bastankhah2016",
                  stations_D: Sequence[float] = (2.0, 4.0),
                  reference: str = "background", blockage: bool = True,
                  progress: Progress = no_progress) -> ValidationResult:
    """Compare the surrogate with a high-fidelity farm flow (:data:`FARM_FLOW`).

    Parameters
    ----------
    farm_flow
        Hub-height plane with turbine positions, yaw, pitch and power.
    param_sets
        Named parameter sets to compare (e.g. nominal and calibrated).
    model
        Formulation.
    stations_D
        Distances behind each turbine column [D] where lateral hub-height profiles are
        compared (the paper's validation figure); between the 5 D spaced columns, clear of
        the next rotors' induction zone.
    reference
        ``"background"``: apply the surrogate's deficit to ``u_background`` (as in the
        calibration); ``"uniform"``: compare the uniform-inflow surrogate directly.
    blockage
        Scale the background by the data's ``blockage_factor`` (x) if present.
    progress
        Called with a line of text per parameter set.

    Returns
    -------
    ValidationResult
    """
    from robustwf.flowfield import sample_points
    from robustwf.hifi.schema import FARM_FLOW, validate
    from robustwf.solver import Controls, Inflow, evaluate
    from robustwf.turbine import nrel5mw

    validate(farm_flow, FARM_FLOW)
    stations_D = np.atleast_1d(check_positive("stations_D", list(stations_D), unit="D"))
    for name in ("turbine_x", "turbine_y", "yaw", "power"):
        if name not in farm_flow:
            raise DataError(name, "a per-turbine variable of the farm flow", "missing")
    if not param_sets:
        raise InputError("param_sets", "at least one named parameter set", param_sets)
    if reference == "background" and "u_background" not in farm_flow:
        raise DataError("u_background", "the turbine-free plane for reference='background'",
                        "missing")
    attrs = farm_flow.attrs
    d = float(attrs.get("rotor_diameter", 126.0))
    hub = float(attrs.get("hub_height", 90.0))
    u_inf = float(attrs.get("wind_speed", 8.0))
    ti = float(attrs.get("turbulence_intensity", 0.06))
    wd = float(attrs.get("wind_direction", 270.0))
    farm = Farm(farm_flow["turbine_x"].values, farm_flow["turbine_y"].values,
                nrel5mw(rotor_diameter=d, hub_height=hub), name="validation")
    yaw = farm_flow["yaw"].values
    pitch = farm_flow["pitch"].values if "pitch" in farm_flow else np.zeros_like(yaw)
    names = list(param_sets)
    k = len(names)
    m = get_model(model)
    params = np.stack([param_vector(param_sets[n]) for n in names])
    inflow = Inflow(np.full(k, u_inf), wd, ti, shear_exponent=0.0)
    controls = Controls(yaw=np.tile(yaw, (k, 1)), pitch=np.tile(pitch, (k, 1)))
    res = evaluate(farm, inflow, controls, m, params=params)
    xs, ys = farm_flow["x"].values, farm_flow["y"].values
    gx, gy = np.meshgrid(xs, ys)
    u_plane = sample_points(farm, gx, gy, hub, inflow, controls, m, params, result=res)
    u_plane = u_plane.reshape(k, ys.size, xs.size)
    if reference == "background":
        bg = farm_flow["u_background"].values
        if blockage and "blockage_factor" in farm_flow:
            bg = bg * farm_flow["blockage_factor"].values[None, :]
        u_plane = u_plane / u_inf * bg[None]
    hifi = farm_flow["u"].values
    columns = np.unique(np.round(farm.x, 6))
    st_x = np.array([c + s * d for c in columns for s in stations_D])
    st_label = [f"col{i}_{s:g}D" for i, _ in enumerate(columns) for s in stations_D]
    keep = (st_x >= xs.min()) & (st_x <= xs.max())
    st_x = st_x[keep]
    st_label = [lab for lab, kp in zip(st_label, keep, strict=False) if kp]
    if st_x.size == 0:
        raise InputError("stations_D", f"distances [D] that put a profile inside the plane "
                         f"(x in [{xs.min():g}, {xs.max():g}] m)", stations_D.tolist())
    ix = [int(np.argmin(np.abs(xs - x))) for x in st_x]
    prof_model = u_plane[:, :, ix].transpose(0, 2, 1)
    prof_hifi = hifi[:, ix].T
    p_hifi = farm_flow["power"].values
    summary = {}
    for i, n in enumerate(names):
        err = res.power[i] - p_hifi
        r_plane = u_plane[i] - hifi
        summary[n] = {
            "power_error_W": err.tolist(),
            "power_relative_error": (err / p_hifi).tolist(),
            "farm_power_W": float(res.power[i].sum()),
            "farm_power_hifi_W": float(p_hifi.sum()),
            "farm_power_relative_error": float(err.sum() / p_hifi.sum()),
            "power_rmse_W": float(np.sqrt(np.mean(err**2))),
            "plane_rmse_m_s": float(np.sqrt(np.nanmean(r_plane**2))),
            "profile_rmse_m_s": float(np.sqrt(np.nanmean((prof_model[i] - prof_hifi) ** 2))),
        }
        for key, value in summary[n].items():
            if not np.all(np.isfinite(value)):
                raise DataError(f"{n}: {key}", "a finite error (finite high-fidelity samples "
                                "and powers)", value)
        progress(f"{n}: farm power {res.power[i].sum() / 1e6:.3f} MW vs high-fidelity "
                 f"{p_hifi.sum() / 1e6:.3f} MW, plane RMSE "
                 f"{summary[n]['plane_rmse_m_s']:.3f} m/s")
    ds = xr.Dataset(
        {
            "power": (("param_set", "turbine"), res.power,
                      {"units": "W", "long_name": "surrogate power"}),
            "power_hifi": (("turbine",), p_hifi, {"units": "W",
                                                   "long_name": "high-fidelity power"}),
            "u_profile": (("param_set", "station", "y"), prof_model,
                          {"units": "m/s", "long_name": "surrogate hub-height velocity"}),
            "u_profile_hifi": (("station", "y"), prof_hifi,
                               {"units": "m/s", "long_name": "high-fidelity hub-height "
                                "velocity"}),
            "u_plane": (("param_set", "y", "x"), u_plane,
                        {"units": "m/s", "long_name": "surrogate hub-height velocity"}),
            "u_plane_hifi": (("y", "x"), hifi, {"units": "m/s",
                                                "long_name": "high-fidelity hub-height "
                                                "velocity"}),
        },
        coords={"param_set": names, "turbine": np.arange(farm.n_turbines),
                "station": st_label, "station_x": ("station", st_x, {"units": "m"}),
                "x": ("x", xs, {"units": "m"}), "y": ("y", ys, {"units": "m"}),
                "turbine_x": ("turbine", farm.x, {"units": "m"}),
                "turbine_y": ("turbine", farm.y, {"units": "m"}),
                "yaw": ("turbine", yaw, {"units": "deg"})},
        attrs={"model": m.name, "reference": reference, "blockage": int(blockage),
               "hifi_source": str(attrs.get("source", ""))},
    )
    return ValidationResult(ds, summary)

