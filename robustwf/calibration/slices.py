"""High-fidelity slices flattened for the surrogate: :class:`SliceProblem`.

The surrogate's inflow
    As in the paper (which fed the LES inflow profile to the surrogate), the surrogate's
    velocity deficit is applied to the high-fidelity turbine-free velocity at the same point:
    ``u_model = f * u_background * u_surrogate / U_inf`` with the surrogate run on uniform
    inflow. ``f`` is the data's ``blockage_factor`` (the confinement speed-up measured beside
    the wake; 1 when absent or with ``blockage=False``). Without ``u_background``
    (``reference="uniform"``) the surrogate's uniform-inflow speed is compared directly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr

from robustwf.errors import DataError, InputError
from robustwf.farm import Farm
from robustwf.wake.models import WakeModel

__all__ = ["SliceProblem"]


@dataclass(frozen=True)
class SliceProblem:
    """Slice data flattened for the surrogate: C cases x N points.

    Build it with :meth:`from_dataset`. Attributes ending in ``_c`` are per case, ``_cn`` per
    case and point, ``_n`` per point.

    Parameters
    ----------
    farm
        One turbine at the origin with the data's rotor diameter and hub height.
    x_n, y_n, z_n
        Point coordinates [m] (rotor at x = y = 0).
    x_D_n
        Slice distance of each point [D].
    u_cn
        High-fidelity streamwise velocity [m/s] (NaN where not sampled).
    background_cn
        Turbine-free velocity at the points [m/s], or ``None``.
    wind_speed_c, ti_c, yaw_c, pitch_c
        Case conditions [m/s], [-], [deg], [deg].
    labels_c
        Case labels.
    """

    farm: Farm
    x_n: np.ndarray
    y_n: np.ndarray
    z_n: np.ndarray
    x_D_n: np.ndarray
    u_cn: np.ndarray
    background_cn: np.ndarray | None
    wind_speed_c: np.ndarray
    ti_c: np.ndarray
    yaw_c: np.ndarray
    pitch_c: np.ndarray
    labels_c: tuple[str, ...]

    @classmethod
    def from_dataset(cls, ds: xr.Dataset, reference: str = "background",
                     cases: Sequence[str] | None = None,
                     x_D: Sequence[float] | None = None, blockage: bool = True
                     ) -> SliceProblem:
        """Flatten a :data:`~robustwf.hifi.schema.SLICES` dataset.

        Parameters
        ----------
        ds
            The slices.
        reference
            ``"background"`` (needs ``u_background``) or ``"uniform"`` (module
            docstring).
        blockage
            Scale the background by the data's ``blockage_factor`` (case, x_D) if present.
        cases
            Case labels to keep (default all).
        x_D
            Slice distances to keep [D] (default all).
        """
        from robustwf.hifi.schema import SLICES, validate
        from robustwf.turbine import nrel5mw

        validate(ds, SLICES)
        if reference not in ("background", "uniform"):
            raise InputError("reference", "'background' or 'uniform'", reference)
        if cases is not None:
            ds = ds.sel(case=list(cases))
        if x_D is not None:
            ds = ds.sel(x_D=list(x_D))
        if ds.sizes["case"] == 0:
            raise InputError("cases", "at least one case", cases)
        d = np.unique(ds["rotor_diameter"].values)
        hub = np.unique(ds["hub_height"].values)
        if d.size != 1 or hub.size != 1:
            raise DataError("rotor_diameter/hub_height", "one value for every case",
                            (d.tolist(), hub.tolist()))
        if reference == "background" and "u_background" not in ds:
            raise DataError("u_background", "the turbine-free velocity for "
                            "reference='background'", "missing")
        diameter = float(d[0])
        xg, yg, zg = np.meshgrid(ds["x_D"].values * diameter, ds["y"].values, ds["z"].values,
                                 indexing="ij")
        xd = np.broadcast_to(ds["x_D"].values[:, None, None], xg.shape)
        n_c = ds.sizes["case"]
        u = ds["u"].transpose("case", "x_D", "y", "z").values.reshape(n_c, -1).astype(float)
        bg = None
        if reference == "background":
            bg4 = ds["u_background"].transpose("case", "x_D", "y", "z").values.astype(float)
            if blockage and "blockage_factor" in ds:
                f = ds["blockage_factor"].transpose("case", "x_D").values.astype(float)
                bg4 = bg4 * f[:, :, None, None]
            bg = bg4.reshape(n_c, -1)
        return cls(
            farm=Farm([0.0], [0.0], nrel5mw(rotor_diameter=diameter,
                                            hub_height=float(hub[0])), name="single"),
            x_n=xg.ravel(), y_n=yg.ravel(), z_n=zg.ravel(), x_D_n=xd.ravel().copy(),
            u_cn=u, background_cn=bg,
            wind_speed_c=ds["wind_speed"].values.astype(float),
            ti_c=ds["turbulence_intensity"].values.astype(float),
            yaw_c=ds["yaw"].values.astype(float), pitch_c=ds["pitch"].values.astype(float),
            labels_c=tuple(str(c) for c in ds["case"].values),
        )

    @property
    def n_cases(self) -> int:
        """Number of cases C."""
        return int(self.u_cn.shape[0])

    @property
    def n_points(self) -> int:
        """Number of points N per case."""
        return int(self.u_cn.shape[1])

    def predict(self, model: WakeModel, params_sk: np.ndarray) -> np.ndarray:
        """Surrogate velocity [m/s] for K parameter vectors, shape (K, C, N), in ONE call.

        Parameters
        ----------
        model
            The wake formulation.
        params_sk
            Parameter vectors, (K, 10) in the kernel's order
            (:func:`robustwf.wake.models.param_vector`).
        """
        from robustwf.flowfield import sample_points
        from robustwf.solver import Controls, Inflow

        params_sk = np.atleast_2d(np.asarray(params_sk, dtype=float))
        n_k, n_c = params_sk.shape[0], self.n_cases
        inflow = Inflow(wind_speed=np.tile(self.wind_speed_c, n_k), wind_direction=270.0,
                        turbulence_intensity=np.tile(self.ti_c, n_k), shear_exponent=0.0)
        controls = Controls(yaw=np.tile(self.yaw_c, n_k)[:, None],
                            pitch=np.tile(self.pitch_c, n_k)[:, None])
        params = np.repeat(params_sk, n_c, axis=0)
        u = sample_points(self.farm, self.x_n, self.y_n, self.z_n, inflow, controls, model,
                          params).reshape(n_k, n_c, self.n_points)
        if self.background_cn is not None:
            u = u / self.wind_speed_c[None, :, None] * self.background_cn[None]
        return u

    def residuals(self, model: WakeModel, params_sk: np.ndarray) -> np.ndarray:
        """Model minus data [m/s], (K, C, N); NaN where the data are NaN.

        Parameters
        ----------
        model, params_sk
            As for :meth:`predict`.
        """
        return self.predict(model, params_sk) - self.u_cn[None]

    def rmse_by_distance(self, residual_cn: np.ndarray) -> dict[float, float]:
        """RMS error [m/s] per slice distance [D] over every case.

        Parameters
        ----------
        residual_cn
            Residuals [m/s], (C, N); NaN values are left out.
        """
        out = {}
        for xd in np.unique(self.x_D_n):
            r = residual_cn[:, self.x_D_n == xd]
            out[float(xd)] = float(np.sqrt(np.nanmean(r**2)))
        return out

