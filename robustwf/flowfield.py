"""Flow sampling: the surrogate's streamwise speed at points, hub-height planes and slices.

Every function solves the farm with :func:`robustwf.solver.evaluate` and then superposes every
turbine's wake at the requested points with the same deficit, deflection and combination as
the solver. The source TI is the rotor mean: for a formulation with one TI per rotor
(``bastankhah2016``) the field is exact; for one with a TI per rotor point (``floris-gauss``)
it is an approximation. Outputs are xarray objects with ``units``.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike

from robustwf.errors import InputError
from robustwf.farm import Farm
from robustwf.solver import (
    Controls,
    CubatureGrid,
    FarmResult,
    Inflow,
    PolarGrid,
    RotorGrid,
    _param_matrix,
    evaluate,
    rotate_to_wind_frame,
)
from robustwf.wake.models import WakeModel, get_model

__all__ = ["sample_points", "hub_plane", "cross_slices"]


def sample_points(
    farm: Farm,
    x: ArrayLike,
    y: ArrayLike,
    z: ArrayLike,
    inflow: Inflow | None = None,
    controls: Controls | None = None,
    model: str | WakeModel | None = None,
    params: ArrayLike | None = None,
    rotor_grid: RotorGrid | CubatureGrid | PolarGrid | None = None,
    result: FarmResult | None = None,
) -> np.ndarray:
    """Streamwise wind speed [m/s] at points (x, y, z) [m] of the farm frame, shape (S, N).

    Parameters
    ----------
    farm
        Layout and turbine type.
    x, y, z
        Point coordinates [m], broadcast to one shape (N,).
    inflow, controls, model, params, rotor_grid
        As for :func:`robustwf.solver.evaluate`.
    result
        A result of that evaluation, to skip solving again.
    """
    model = get_model(model)
    inflow = inflow or Inflow()
    xp, yp, zp = (np.ravel(a).astype(float) for a in np.broadcast_arrays(x, y, z))
    if not (np.all(np.isfinite(xp)) and np.all(np.isfinite(yp)) and np.all(np.isfinite(zp))):
        raise InputError("points", "finite coordinates [m]", (x, y, z))
    if np.any(zp <= 0):
        raise InputError("z", "heights above ground (> 0 m)", z)
    if result is None:
        result = evaluate(farm, inflow, controls, model, rotor_grid, params)
    u_s, wd_s, _ = inflow.arrays()
    n_s = u_s.size
    center = ((farm.x.min() + farm.x.max()) / 2.0, (farm.y.min() + farm.y.max()) / 2.0)
    xt, yt = rotate_to_wind_frame(farm.x, farm.y, wd_s, center)
    xq, yq = rotate_to_wind_frame(xp, yp, wd_s, center)
    turbine = farm.turbine
    z_ref = turbine.hub_height if inflow.reference_height is None else inflow.reference_height
    u_init = u_s[:, None] * (zp[None, :] / z_ref) ** inflow.shear_exponent
    out = np.empty((n_s, xp.size))
    model.formulation.pieces.sample(
        np.array(_param_matrix(model, n_s, params), order="C"),
        xt,
        yt,
        np.ascontiguousarray(result.yaw),
        result.thrust_coefficient,
        result.turbulence_intensity,
        np.ascontiguousarray(result.extra.get("effective_yaw", result.yaw)),
        result.extra.get("deflection_ti", result.turbulence_intensity),
        xq,
        yq,
        zp,
        u_init,
        float(turbine.hub_height),
        float(turbine.rotor_diameter),
        out,
    )
    return out


def _attrs(da: xr.DataArray, units: str, name: str) -> xr.DataArray:
    da.attrs.update(units=units, long_name=name)
    return da


def hub_plane(
    farm: Farm,
    inflow: Inflow | None = None,
    controls: Controls | None = None,
    model: str | WakeModel | None = None,
    resolution: tuple[int, int] = (200, 100),
    margin: float = 3.0,
    height: float | None = None,
    params: ArrayLike | None = None,
) -> xr.DataArray:
    """Horizontal plane of streamwise speed at hub height (or ``height``) [m/s].

    Returns a DataArray with dims (scenario, y, x) [m] covering the layout plus ``margin``
    rotor diameters upstream and to each side and twice that downstream (along +x).

    Parameters
    ----------
    farm
        Layout and turbine type.
    inflow, controls, model, params
        As for :func:`robustwf.solver.evaluate`.
    resolution
        Number of points along x and along y.
    margin
        Margin around the layout [rotor diameters].
    height
        Height of the plane [m]; ``None`` is the hub height.
    """
    d = farm.turbine.rotor_diameter
    xs = np.linspace(farm.x.min() - margin * d, farm.x.max() + 2 * margin * d, resolution[0])
    ys = np.linspace(farm.y.min() - margin * d, farm.y.max() + margin * d, resolution[1])
    gx, gy = np.meshgrid(xs, ys)
    z = farm.turbine.hub_height if height is None else height
    u = sample_points(farm, gx, gy, z, inflow, controls, model, params)
    da = xr.DataArray(
        u.reshape(u.shape[0], ys.size, xs.size),
        dims=("scenario", "y", "x"),
        coords={"x": ("x", xs, {"units": "m"}), "y": ("y", ys, {"units": "m"})},
        name="u",
        attrs={"height_m": float(z)},
    )
    return _attrs(da, "m/s", "streamwise wind speed")


def cross_slices(
    farm: Farm,
    turbine: int = 0,
    x_over_d: ArrayLike = (3.0, 5.0, 7.0, 10.0),
    y_over_d: ArrayLike | None = None,
    z: ArrayLike | None = None,
    inflow: Inflow | None = None,
    controls: Controls | None = None,
    model: str | WakeModel | None = None,
    params: ArrayLike | None = None,
) -> xr.DataArray:
    """Cross-stream slices of streamwise speed [m/s] downstream of a turbine.

    The slices stand along the wind direction of the first scenario; the DataArray has dims
    (scenario, x_D, y_D, z).

    Parameters
    ----------
    farm
        Layout and turbine type.
    turbine
        Index of the turbine the slices follow.
    x_over_d
        Downstream distances of the slices [rotor diameters].
    y_over_d
        Lateral offsets from the turbine [rotor diameters] (default -2 .. 2 in 41 points).
    z
        Heights [m] (default hub height +- D in 21 points).
    inflow, controls, model, params
        As for :func:`robustwf.solver.evaluate`.
    """
    if not 0 <= turbine < farm.n_turbines:
        raise InputError("turbine", f"an index in [0, {farm.n_turbines})", turbine)
    inflow = inflow or Inflow()
    d, hub = farm.turbine.rotor_diameter, farm.turbine.hub_height
    xd = np.atleast_1d(np.asarray(x_over_d, dtype=float))
    yd = np.linspace(-2, 2, 41) if y_over_d is None else np.atleast_1d(np.asarray(y_over_d, float))
    zs = (
        np.linspace(max(hub - d, 1.0), hub + d, 21)
        if z is None
        else np.atleast_1d(np.asarray(z, dtype=float))
    )
    wd = float(inflow.arrays()[1][0])
    theta = np.deg2rad(wd - 270.0)
    ex = np.array([np.cos(theta), -np.sin(theta)])  # downstream unit vector (farm frame)
    ey = np.array([np.sin(theta), np.cos(theta)])  # wind-frame +y in the farm frame
    gx, gy, gz = np.meshgrid(xd * d, yd * d, zs, indexing="ij")
    px = farm.x[turbine] + gx * ex[0] + gy * ey[0]
    py = farm.y[turbine] + gx * ex[1] + gy * ey[1]
    u = sample_points(farm, px, py, gz, inflow, controls, model, params)
    da = xr.DataArray(
        u.reshape(u.shape[0], xd.size, yd.size, zs.size),
        dims=("scenario", "x_D", "y_D", "z"),
        coords={
            "x_D": ("x_D", xd, {"units": "1"}),
            "y_D": ("y_D", yd, {"units": "1"}),
            "z": ("z", zs, {"units": "m"}),
        },
        name="u",
        attrs={"turbine": turbine},
    )
    return _attrs(da, "m/s", "streamwise wind speed")
