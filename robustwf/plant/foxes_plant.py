"""A second, independent plant: a foxes sequential dynamic-wake simulation behind the SOWFA link.

A controller tested only against a plant written by the authors of its surrogate proves little.
This adapter lets the wake physics come from `foxes <https://github.com/FraunhoferIWES/foxes>`_
(Fraunhofer IWES, MIT licence), an independent wake-modelling framework, while it plays SOWFA's
part on the ZeroMQ link exactly like :mod:`robustwf.plant.emulator`: the same
:class:`~robustwf.link.sowfa_standin.SowfaStandIn` REQ client, the 2019 field layout, one
request per time step ``dt_s``, setpoints applied one step later, the nacelle heading moving
towards the compass setpoint at ``yaw_rate_deg_s``, the same seeded inflow realisation, rotor
turbulence, heterogeneity, measurement noise and output file.

How foxes is driven
-------------------
foxes' :class:`foxes.algorithms.Sequential` algorithm is a Python iterator over the states of a
time series: each ``next()`` computes one state, and its :class:`SeqDynamicWakes` wake frame
carries every turbine's wake downstream as a trace of points, each moved with the local wind
over the states' time steps, so that a yaw change reaches the next row only after the
convection time. The plant keeps one such iterator open for the whole run and advances it by
one state every ``step_s`` seconds of simulated time; the yaw of that state is read by a small
turbine model from an array the plant updates from the replies (the nacelle headings of the
current step), so the state computed at step k uses the yaw the controller set at step k - 1,
as SOWFA does. Nothing is re-run or computed ahead. Only the inflow is known in advance (it is
exogenous); it forms foxes' state table.

Two foxes 1.9.8 behaviours are worked around, each in one small subclass (see their
docstrings): the turbine type's yaw and density corrections scale ``REWS`` in place, and the
rotor models project the wind onto the nacelle direction ``YAW`` before the turbine type
applies the cosine-law loss again. The plant therefore sets the misalignment ``YAWM`` and lets
``YAW`` follow the wind; with both fixes a 20-deg rotor loses cos(20 deg)^1.88 of its power,
and foxes' iteration confirms its first wake sweep with its second in every state. The plant
therefore computes the first sweep only (``OneSweepSequential``: one wake sweep per state, the
run's results kept in numpy arrays rather than written through xarray; foxes' own results at
about a third of its CPU time per state).

What each part comes from
-------------------------
- **foxes** (its own models): the waked rotor-effective wind speed ``REWS`` and thrust
  coefficient of every turbine; deficit ``bastankhah2016`` (foxes' Bastankhah & Porte-Agel 2016
  with foxes' alpha, beta and ``k = ka I + kb``), ``bastankhah2014`` (foxes' model-book
  ``Bastankhah2014_quadratic_k004``) or ``turbopark`` (foxes' model-book ``TurbOPark``),
  Crespo-Hernandez (or IEC 2019) added turbulence, quadratic superposition,
  Jimenez yaw deflection along the dynamic wake path, an ``n x n`` rotor grid (foxes'
  ``GridRotor`` with ``reduce=True``: the cells of an n x n square over +-R that overlap the
  disc, each weighted by its overlap area, points at the cell centres; for n = 3 all 9 points
  lie inside the disc, the corner ones at 0.94 R, so it has not the fault the emulator's old
  5 x 5 square over +-R had, issue 15).
- **the turbine**: NREL 5-MW built from the case's :class:`~robustwf.turbine.Turbine` tables
  (``robustwf.turbine.nrel5mw()``: wind speed, power [W], Ct), with foxes' own cosine-law yaw
  corrections (power exponent = the turbine's ``cosine_loss_exponent``).
- **the inflow**: the emulator's :class:`~robustwf.plant.emulator.InflowRealisation` for the
  same seed (farm-wide speed and direction series at the upstream edge), given to foxes as a
  frozen field advected at the mean speed (Taylor's hypothesis, as the emulator does), with the
  emulator's power-law shear; constant turbulence intensity and air density.
- **this adapter**, at every step of ``dt_s`` (between foxes states): the turbine's measured
  rotor speed is foxes' ``REWS`` of the latest state scaled by the ratio of the ambient speed
  now to that of the state, by the fixed heterogeneity factor and by the rotor turbulence
  factor; power follows from the same turbine table and cosine law (at the foxes state times,
  and without turbulence, heterogeneity and noise, this equals foxes' own power ``P``); the
  yaw misalignment for power uses the heading of this step and the local direction with its
  fixed offset. Torque, thrust per density and noise are computed as in the emulator.

Differences from the emulator that remain, on purpose or by foxes' design: wakes are
convected with the local ambient wind speed (foxes' trace points), not ``convection_factor``
times it; the per-turbine heterogeneity and the blade pitch act on the turbine's own power
only, not on the wake it sheds; foxes states are ``step_s`` apart (whole seconds; foxes'
sequential wake frame counts time in whole seconds), so wake effects are held for ``step_s``.

foxes is an optional dependency: ``pip install robustwf[foxes]``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any, Self

import numpy as np

from robustwf.conventions import yaw_from_heading
from robustwf.errors import ConfigError, InputError
from robustwf.farm import Farm
from robustwf.plant.base import PlantBase, RunSettings
from robustwf.plant.outputs import plant_time_series
from robustwf.turbine import Turbine

if TYPE_CHECKING:
    import xarray as xr

__all__ = [
    "INSTALL_HINT",
    "TURBULENCE_MODELS",
    "WAKE_MODELS",
    "FoxesPlant",
    "FoxesSettings",
    "check_available",
    "plant_dataset",
    "run_foxes_plant",
]

INSTALL_HINT = "pip install robustwf[foxes]"

#: the state index of the foxes time series starts here (foxes' sequential wake frame needs
#: datetime states); time t [s] of the run is ``_EPOCH + t``
_EPOCH = np.datetime64("2000-01-01T00:00:00", "ms")


def check_available() -> None:
    """Raise :class:`ConfigError` naming ``pip install robustwf[foxes]`` unless foxes imports
    (for callers that want the message before they start a plant process)."""
    _import_foxes()


def _import_foxes() -> Any:
    """Import foxes or raise :class:`ConfigError` naming the install command."""
    try:
        import foxes
    except ImportError as err:
        raise ConfigError(
            "plant 'foxes'",
            f"the optional dependency foxes (install it with `{INSTALL_HINT}`)",
            f"foxes is not importable: {err}",
        ) from err
    return foxes


def _bastankhah2016(api: SimpleNamespace, s: FoxesSettings) -> Any:
    return api.foxes.models.wake_models.wind.Bastankhah2016(
        superposition="ws_quadratic", ka=s.wake_ka, kb=s.wake_kb, induction="Madsen"
    )


def _bastankhah2014(api: SimpleNamespace, s: FoxesSettings) -> Any:
    return api.foxes.ModelBook().wake_models["Bastankhah2014_quadratic_k004"]


def _turbopark(api: SimpleNamespace, s: FoxesSettings) -> Any:
    return api.foxes.ModelBook().wake_models["TurbOPark"]


def _crespo_hernandez(api: SimpleNamespace, s: FoxesSettings) -> Any:
    return api.foxes.models.wake_models.ti.CrespoHernandezTIWake(
        superposition="ti_quadratic", ka=s.wake_ka, kb=s.wake_kb
    )


def _iec2019(api: SimpleNamespace, s: FoxesSettings) -> Any:
    return api.foxes.models.wake_models.ti.IECTIWake(superposition="ti_quadratic", iec_type="2019")


#: wake deficit name -> builder of the foxes wake model
WAKE_MODELS: dict[str, Callable[[SimpleNamespace, Any], Any]] = {
    "bastankhah2016": _bastankhah2016,
    "bastankhah2014": _bastankhah2014,
    "turbopark": _turbopark,
}

#: added-turbulence name -> builder of the foxes TI wake model
TURBULENCE_MODELS: dict[str, Callable[[SimpleNamespace, Any], Any]] = {
    "crespo_hernandez": _crespo_hernandez,
    "iec2019": _iec2019,
}


@dataclass(frozen=True)
class FoxesSettings:
    """Settings of the foxes plant beyond the :class:`~robustwf.plant.base.RunSettings` every
    plant shares (units in brackets).

    Parameters
    ----------
    step_s
        Time between foxes states [s]: a whole number of seconds (foxes' sequential wake frame
        counts whole seconds) and a whole multiple of the link's ``dt_s``. Wake trace points are
        then ``step_s U`` apart (40 m at 5 s). 5 s and 10 s give the same 100-s mean farm power
        on acc2019 within 1 %; at 1-2 s the trace points lie closer than the lateral scatter a
        rough (Ornstein-Uhlenbeck) direction series gives them, and foxes' nearest-trace-point
        projection then misses rotors intermittently (wakes drop out for single states), so do
        not go below 5 s with the default inflow.
    spinup_s
        foxes states computed before t = 0 with the initial headings and the first inflow
        sample [s], so that the wakes fill the farm before the link starts (the emulator starts
        with steady wakes).
    wake_model
        Key of :data:`WAKE_MODELS`: ``bastankhah2016`` (default), ``bastankhah2014`` (k = 0.04,
        no TI dependence) or ``turbopark``.
    turbulence_model
        Key of :data:`TURBULENCE_MODELS`.
    wake_ka, wake_kb
        Wake expansion ``k = ka I + kb`` [-] of ``bastankhah2016`` and of the Crespo-Hernandez
        wake radius (Niayifar & Porte-Agel 2016: 0.38, 0.004).
    deflection_beta
        beta of foxes' Jimenez yaw deflection along the wake path [-].
    rotor_points
        n of foxes' n x n rotor grid [-].
    max_iterations
        ``None`` (default): one wake sweep per state (the plant's ``OneSweepSequential``;
        foxes' own iteration returns the same first-pass results, since the wakes that reach a
        rotor were shed in earlier, finished states and its criterion is met by the second
        sweep). An integer: foxes' own ``Iterative`` loop, at most that many sweeps per state
        after its first pass.
    """

    step_s: float = 5.0
    spinup_s: float = 300.0
    wake_model: str = "bastankhah2016"
    turbulence_model: str = "crespo_hernandez"
    wake_ka: float = 0.38
    wake_kb: float = 0.004
    deflection_beta: float = 0.1
    rotor_points: int = 3
    max_iterations: int | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.step_s) and self.step_s >= 1 and float(self.step_s).is_integer()):
            raise InputError("foxes.step_s", "a whole number of seconds >= 1", self.step_s)
        if not (np.isfinite(self.spinup_s) and self.spinup_s >= 0):
            raise InputError("foxes.spinup_s", "a non-negative number of seconds", self.spinup_s)
        if self.wake_model not in WAKE_MODELS:
            raise InputError("foxes.wake_model", f"one of {sorted(WAKE_MODELS)}", self.wake_model)
        if self.turbulence_model not in TURBULENCE_MODELS:
            raise InputError(
                "foxes.turbulence_model",
                f"one of {sorted(TURBULENCE_MODELS)}",
                self.turbulence_model,
            )
        for name in ("wake_ka", "wake_kb", "deflection_beta"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"foxes.{name}", "a non-negative number", value)
        if self.wake_ka == 0:
            raise InputError("foxes.wake_ka", "a positive number", self.wake_ka)
        if (
            isinstance(self.rotor_points, bool)
            or not isinstance(self.rotor_points, int)
            or self.rotor_points < 1
        ):
            raise InputError("foxes.rotor_points", "a positive integer", self.rotor_points)
        if self.max_iterations is not None and (
            isinstance(self.max_iterations, bool)
            or not isinstance(self.max_iterations, int)
            or self.max_iterations < 0
        ):
            raise InputError(
                "foxes.max_iterations", "a non-negative integer or None", self.max_iterations
            )

    def steps_per_state(self, dt_s: float) -> int:
        """Link steps per foxes state [-]; raises :class:`InputError` unless whole.

        Parameters
        ----------
        dt_s
            The link's time step [s].
        """
        ratio = self.step_s / dt_s
        m = round(ratio)
        if m < 1 or abs(ratio - m) > 1e-9 * max(ratio, 1.0):
            raise InputError(
                "foxes.step_s", f"a whole multiple of the link step dt_s = {dt_s} s", self.step_s
            )
        return m


@functools.lru_cache(maxsize=1)
def _api() -> SimpleNamespace:
    """foxes and the small foxes subclasses this plant needs (built on first use, so that
    this module imports without foxes)."""
    foxes = _import_foxes()
    import foxes.constants as FC
    import foxes.variables as FV
    from foxes.algorithms import Downwind, Sequential
    from foxes.config import config
    from foxes.core import TurbineModel
    from foxes.input.states import Timeseries
    from foxes.models.turbine_types import PCtFile
    from xarray import Dataset

    class MisalignmentFromHeading(TurbineModel):
        """Sets the yaw misalignment ``YAWM`` [deg, foxes' sign: heading minus wind direction]
        of the current state from the nacelle headings [deg, compass] in an array the plant
        updates between states (shape (n_turbines,)) and the rotor's local wind direction.

        It sets ``YAWM`` and not foxes' nacelle direction ``YAW``: foxes' rotor models project
        the wind onto the direction ``YAW`` (so that ``REWS`` would carry a ``cos(YAWM)``) and
        its turbine types then apply the cosine-law yaw loss on top, which counts the
        projection twice (P ~ cos^4.88 instead of cos^1.88). Left to the rotor model, ``YAW``
        follows the wind and ``REWS`` is the unprojected rotor-effective speed.
        """

        def __init__(self, heading_t: np.ndarray):
            super().__init__()
            self.heading_t = heading_t

        def output_farm_vars(self, algo: Any) -> list[str]:
            return [FV.YAWM]

        def calculate(
            self, algo: Any, mdata: Any, fdata: Any, st_sel: Any = np.s_[:, :]
        ) -> dict[str, np.ndarray]:
            self.ensure_output_vars(algo, fdata)
            yawm = fdata[FV.YAWM]
            heading = np.broadcast_to(self.heading_t[None, :], yawm.shape)
            yawm[st_sel] = np.mod(heading[st_sel] - fdata[FV.WD][st_sel] + 180.0, 360.0) - 180.0
            return {FV.YAWM: yawm}

    class TurbineTable(PCtFile):
        """foxes' power/Ct-curve turbine type, with the yaw and density corrections applied to
        copies of the wind speeds.

        foxes 1.9.8's ``TurbineType.get_rho_yawm_corrections`` scales its ``rews_P`` and
        ``rews_ct`` arguments in place; when one turbine type covers the whole farm these are
        views of the farm's ``REWS``, so each call shrinks ``REWS`` itself and the yaw loss
        compounds (a single 20-deg rotor loses 18 % of its power instead of cos^1.88 = 11 %, and
        more in the iterative algorithms). Copying restores foxes' documented model.
        """

        def get_rho_yawm_corrections(
            self, rews_P: np.ndarray, rews_ct: np.ndarray, **kwargs: Any
        ) -> Any:
            return super().get_rho_yawm_corrections(
                np.array(rews_P, dtype=float), np.array(rews_ct, dtype=float), **kwargs
            )

    class AdvectedTimeseries(Timeseries):
        """foxes time-series states whose wind speed and direction at any point are the
        upstream-edge series at the retarded time ``t - x_w / U`` (a frozen field advected at
        the mean speed ``U`` along the mean direction), with power-law shear.

        Parameters
        ----------
        data
            pandas DataFrame of WS, WD, TI, RHO at the states' times (datetime index).
        series_t, series_ws, series_wd
            The upstream-edge series: time [s], speed [m/s], direction [deg].
        advection
            ``(cx, cy, theta_rad, x_ref, speed)``: wind-frame rotation centre [m], angle of the
            mean direction from 270 deg [rad], upstream-edge wind-frame x [m], mean speed [m/s].
        hub_height, shear
            Reference height [m] and power-law exponent [-] of the shear profile.
        """

        def __init__(
            self,
            data: Any,
            series_t: np.ndarray,
            series_ws: np.ndarray,
            series_wd: np.ndarray,
            advection: tuple[float, float, float, float, float],
            hub_height: float,
            shear: float,
        ):
            super().__init__(data, output_vars=[FV.WS, FV.WD, FV.TI, FV.RHO])
            self.series_t = series_t
            self.series_ws = series_ws
            self.series_wd = series_wd
            self.advection = advection
            self.hub_height = hub_height
            self.shear = shear

        def calculate(
            self,
            algo: Any,
            mdata: Any = None,
            fdata: Any = None,
            tdata: Any = None,
            *args: Any,
            **parameters: Any,
        ) -> dict[str, np.ndarray]:
            out = super().calculate(algo, mdata, fdata, tdata, *args, **parameters)
            t_s = (np.asarray(mdata[FC.STATE]).astype("datetime64[ms]") - _EPOCH) / np.timedelta64(
                1, "s"
            )
            pts = tdata[FC.TARGETS]
            cx, cy, theta, x_ref, speed = self.advection
            x_w = (pts[..., 0] - cx) * math.cos(theta) - (pts[..., 1] - cy) * math.sin(theta) + cx
            tau = t_s.reshape((-1,) + (1,) * (x_w.ndim - 1)) - (x_w - x_ref) / speed
            profile = (np.maximum(pts[..., 2], 1e-3) / self.hub_height) ** self.shear
            out[FV.WS][...] = np.interp(tau, self.series_t, self.series_ws) * profile
            out[FV.WD][...] = np.interp(tau, self.series_t, self.series_wd)
            return out

    class _Columns:
        """``results[variable].to_numpy()`` for a dict of numpy arrays: what foxes' wake
        frame, deflection and ``Model.get_data`` read from ``algo.farm_results_downwind``."""

        def __init__(self, arrays: dict[str, np.ndarray]):
            self._arrays = arrays

        def __getitem__(self, variable: str) -> SimpleNamespace:
            array = self._arrays[variable]
            return SimpleNamespace(to_numpy=lambda: array)

    class OneSweepSequential(Sequential):
        """foxes' :class:`~foxes.algorithms.Sequential` with one wake sweep per state and the
        run's results kept as numpy arrays.

        For each state foxes' ``Iterative.calc_farm`` runs a first pass (ambient, rotor,
        turbine and wake models, results in downwind order), a second wake sweep that starts
        from the first pass's results, compares the two with its convergence criterion, and a
        last pass that reorders the first pass's results into farm order; ``Sequential`` then
        copies both into the run's results with xarray's label-based ``.loc`` (44 assignments
        per state). With ``SeqDynamicWakes`` the second sweep repeats the first: a wake that
        reaches a rotor was shed by its source in an earlier, finished state (trace points lie
        ``step_s U`` apart), so the source's data come from the stored results and the
        criterion is met at once. This class runs the first pass only, reorders its results
        with numpy as foxes' ``ReorderFarmOutput`` does, writes them into the run's arrays
        with numpy and hands the wake models those arrays directly (the same results as
        foxes' own iteration, tested in ``tests/test_foxes_one_sweep.py``). It falls back to
        foxes' own path for what this plant does not use (points, plugins, under-relaxation,
        verbose output).
        """

        def __iter__(self) -> Any:
            super().__iter__()
            self._np_results = {
                v: self._farm_results[v].to_numpy()
                for v in self._farm_results.data_vars
                if FC.STATE in self._farm_results[v].dims
            }
            self._np_downwind = {v: self._farm_results_dwnd[v].to_numpy() for v in self._np_results}
            return self

        @property
        def farm_results_downwind(self) -> Any:
            arrays = getattr(self, "_np_downwind", None)
            if arrays is None or not self.iterating:
                return super().farm_results_downwind
            return _Columns(arrays)

        def _plain(self) -> bool:
            return (
                self.points is None
                and not self.plugins
                and self._urelax is None
                and self._verbo0 <= 0
                and getattr(self, "_np_results", None) is not None
            )

        def __next__(self) -> Any:
            if self._i is None or self._i >= len(self._inds) or not self._plain():
                return super().__next__()
            i = self._i
            sstate = self._seq_state()
            self._counter = i
            sstate._counter = i
            sstate._size = 1
            sstate._indx = self._inds[i]
            self.reset_chunk_store()
            self._it = 0
            self._final_run = False
            self._Iterative__prev_farm_results = None
            fres_dwnd = Downwind.calc_farm(
                self, outputs=None, finalize=False, clear_mem=False, ambient_keep=True,
                **self.calc_pars,
            )
            self._Iterative__prev_farm_results = fres_dwnd
            self._it = 1
            self._final_run = True
            dwnd = {v: fres_dwnd.variables[v].values for v in self._np_results}
            if np.any(np.isnan(dwnd[FV.REWS])):
                raise ValueError("foxes: NaN encountered in REWS")
            order = dwnd[FV.ORDER].astype(config.dtype_int)
            ssel = np.broadcast_to(np.arange(order.shape[0])[:, None], order.shape)
            order_inv = np.empty_like(order)
            order_inv[ssel, order] = np.arange(order.shape[1])[None, :]
            farm = {}
            for v, d in dwnd.items():
                if (
                    v != FV.ORDER
                    and d.ndim == 2
                    and d.shape[1] > 1
                    and np.any(d != d[0, 0, None, None])
                ):
                    farm[v] = d[ssel, order_inv]
                else:
                    farm[v] = d
                self._np_results[v][i] = farm[v][0]
                self._np_downwind[v][i] = d[0]
            self._i = i + 1
            return Dataset(
                coords={FC.STATE: [sstate._indx]},
                data_vars={
                    **{v: (fres_dwnd.variables[v].dims, d) for v, d in farm.items()},
                    FC.TNAME: ((FC.TURBINE,), self.farm.turbine_names),
                },
            )

    return SimpleNamespace(
        foxes=foxes,
        FV=FV,
        FC=FC,
        MisalignmentFromHeading=MisalignmentFromHeading,
        TurbineTable=TurbineTable,
        AdvectedTimeseries=AdvectedTimeseries,
        OneSweepSequential=OneSweepSequential,
    )


def _turbine_type(api: SimpleNamespace, turbine: Turbine, name: str) -> Any:
    import pandas as pd

    table = pd.DataFrame({"ws": turbine.wind_speed, "P": turbine.power, "ct": turbine.ct})
    return api.TurbineTable(
        table,
        rho=turbine.ref_air_density,
        D=turbine.rotor_diameter,
        H=turbine.hub_height,
        P_unit="W",
        name=name,
        yawm_corr_p_P=turbine.cosine_loss_exponent,
    )


class FoxesPlant(PlantBase):
    """The foxes wind farm, stepped one link time step at a time (a
    :class:`~robustwf.plant.base.Plant`).

    Use it as a context manager (it holds foxes' calculation engine and the open sequential
    iterator); entering runs the spin-up states.

    Parameters
    ----------
    farm
        Layout and turbine (the plant uses the controller's geometry and turbine tables).
    settings
        Link step, inflow, noise, yaw rate and seed (:class:`~robustwf.plant.base.RunSettings`;
        of an :class:`~robustwf.plant.emulator.EmulatorSettings` only these fields count).
    foxes_settings
        :class:`FoxesSettings`.
    one_sweep
        With ``max_iterations=None`` (the default), compute each state with one wake sweep
        and numpy bookkeeping (``OneSweepSequential``: foxes' own results, at about a third of
        the CPU time per state, ``benchmarks/RESULTS_foxes.md``); ``False`` runs foxes'
        ``Sequential`` unchanged (the reference the fast path is tested against). An explicit
        ``max_iterations`` always runs foxes' own iteration.

    Raises
    ------
    ConfigError
        foxes is not installed.
    InputError
        ``step_s`` is not a whole multiple of ``dt_s``.
    """

    name = "foxes"

    def __init__(
        self,
        farm: Farm,
        settings: RunSettings | None = None,
        foxes_settings: FoxesSettings | None = None,
        one_sweep: bool = True,
    ):
        super().__init__(farm, settings or RunSettings())
        self.one_sweep = bool(one_sweep)
        self.foxes_settings = foxes_settings or FoxesSettings()
        if not isinstance(self.foxes_settings, FoxesSettings):
            raise InputError("foxes_settings", "a FoxesSettings or None", foxes_settings)
        s, fs = self.settings, self.foxes_settings
        self._m = fs.steps_per_state(s.dt_s)
        self._api = _api()
        n_t = farm.n_turbines
        xw_t = self.wind_frame_x_t
        self._heading_foxes_t = self.heading_t.copy()
        self._n_spin = round(fs.spinup_s / fs.step_s)
        self._n_run = (s.n_steps - 1) // self._m + 1
        self._center = ((farm.x.min() + farm.x.max()) / 2.0, (farm.y.min() + farm.y.max()) / 2.0)
        self._xw_ref = float(xw_t.min())
        self.algorithm = self._build_algorithm()
        self._engine: Any = None
        self._iter: Any = None
        self._state: dict[str, np.ndarray] | None = None
        self._u_state_t = np.full(n_t, s.wind_speed)
        self.foxes_states_computed = 0

    def _build_algorithm(self) -> Any:
        import pandas as pd

        api, s, fs = self._api, self.settings, self.foxes_settings
        FV = api.FV
        foxes = api.foxes
        turbine = self.farm.turbine
        # foxes' dynamic wake frame reads its time step from the state index, so the table
        # holds at least two states (a state beyond the run is never computed)
        n_states = max(self._n_spin + self._n_run, 2)
        t_s = (np.arange(n_states) - self._n_spin) * fs.step_s
        index = pd.DatetimeIndex(_EPOCH + (t_s * 1000).astype("timedelta64[ms]"), name="time")
        ws0 = np.interp(t_s, self.inflow.time_s, self.inflow.wind_speed)
        wd0 = np.interp(t_s, self.inflow.time_s, self.inflow.wind_direction)
        data = pd.DataFrame(
            {FV.WS: ws0, FV.WD: wd0, FV.TI: s.turbulence_intensity, FV.RHO: s.air_density},
            index=index,
        )
        theta = math.radians(s.wind_direction - 270.0)
        states = api.AdvectedTimeseries(
            data,
            self.inflow.time_s,
            self.inflow.wind_speed,
            self.inflow.wind_direction,
            (self._center[0], self._center[1], theta, self._xw_ref, s.wind_speed),
            turbine.hub_height,
            s.shear_exponent,
        )

        mbook = foxes.ModelBook()
        mbook.turbine_types["rwf_turbine"] = _turbine_type(api, turbine, "rwf_turbine")
        mbook.turbine_models["rwf_yawm"] = api.MisalignmentFromHeading(self._heading_foxes_t)
        mbook.wake_models["rwf_deficit"] = WAKE_MODELS[fs.wake_model](api, fs)
        mbook.wake_models["rwf_turbulence"] = TURBULENCE_MODELS[fs.turbulence_model](api, fs)
        mbook.wake_frames["rwf_dynamic"] = foxes.models.wake_frames.SeqDynamicWakes()
        mbook.wake_deflections["rwf_jimenez"] = foxes.models.wake_deflections.JimenezDeflection(
            rotate=None, beta=fs.deflection_beta
        )

        farm = foxes.WindFarm(name="robustwf")
        for i in range(self.n_turbines):
            farm.add_turbine(
                foxes.Turbine(
                    xy=np.array([self.farm.x[i], self.farm.y[i]], dtype=float),
                    name=f"T{i}",
                    turbine_models=["rwf_yawm", "rwf_turbine"],
                    D=turbine.rotor_diameter,
                    H=turbine.hub_height,
                ),
                verbosity=0,
            )
        one_sweep = self.one_sweep and fs.max_iterations is None
        algorithm = api.OneSweepSequential if one_sweep else foxes.algorithms.Sequential
        return algorithm(
            farm,
            states,
            wake_models=["rwf_deficit", "rwf_turbulence"],
            rotor_model=f"grid{fs.rotor_points**2}",
            wake_frame="rwf_dynamic",
            wake_deflection="rwf_jimenez",
            partial_wakes="rotor_points",
            mbook=mbook,
            max_it=fs.max_iterations,
            verbosity=0,
        )

    def __enter__(self) -> Self:
        self._engine = self._api.foxes.Engine.new("single", verbosity=0)
        self._engine.__enter__()
        try:
            self._iter = iter(self.algorithm)
            for _ in range(self._n_spin):
                self._advance()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Release foxes' engine (idempotent)."""
        if self._engine is not None:
            engine, self._engine = self._engine, None
            engine.__exit__(None, None, None)
        self._iter = None

    def _advance(self) -> None:
        """Compute the next foxes state with the current headings."""
        if self._iter is None:
            raise InputError("FoxesPlant", "to be entered (use `with FoxesPlant(...)`)", self)
        FV = self._api.FV
        self._heading_foxes_t[:] = self.heading_t
        fres = next(self._iter)
        self.foxes_states_computed += 1
        self._state = {
            "rews": fres[FV.REWS].values[0].astype(float),
            "ct": fres[FV.CT].values[0].astype(float),
            "power_W": fres[FV.P].values[0].astype(float),
            "yawm": fres[FV.YAWM].values[0].astype(float),
        }

    @property
    def foxes_state(self) -> dict[str, np.ndarray] | None:
        """foxes' results of the latest state: ``rews`` [m/s], ``ct`` [-], ``power_W`` [W],
        ``yawm`` [deg, foxes' sign: heading minus wind direction]."""
        return None if self._state is None else dict(self._state)

    def time_series_attrs(self) -> dict[str, Any]:
        """``plant = "foxes"``, the foxes version and the settings as ``foxes_<field>``."""
        attrs = {**super().time_series_attrs(), "foxes_version": _foxes_version()}
        for key, value in asdict(self.foxes_settings).items():
            attrs[f"foxes_{key}"] = "none" if value is None else value
        return attrs

    def step(self) -> dict[str, np.ndarray]:
        """Advance one link time step and return what the turbines measure and the truth
        (the keys of :meth:`PlantEmulator.step`)."""
        k = self._k
        self._turn_nacelles()
        if k % self._m == 0:
            self._advance()
            self._u_state_t = self._ambient_t(k)[0]
        ws_t, wd_t = self._ambient_t(k)
        dir_t = wd_t + self.inflow.direction_offset_t
        yaw_t = yaw_from_heading(self.heading_t, dir_t)
        state = self._state
        u_rot = (
            state["rews"]
            * (ws_t / self._u_state_t)
            * self.inflow.speed_factor_t
            * (1.0 + self.inflow.rotor_factor_kt[k + self._n_extra])
        )
        return self._outputs(k, u_rot, yaw_t, state["ct"])


def _foxes_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("foxes")
    except PackageNotFoundError:
        return "unknown"


def plant_dataset(
    rows: list[dict[str, np.ndarray]],
    settings: RunSettings,
    foxes_settings: FoxesSettings,
    complete: bool,
) -> xr.Dataset:
    """The plant's time series with the emulator's variables and foxes' attributes.

    The attributes add ``plant = "foxes"``, the foxes version and the foxes settings.

    Parameters
    ----------
    rows
        What :func:`robustwf.plant.outputs.turbine_outputs` returned for each step.
    settings
        The run settings the plant shares.
    foxes_settings
        The foxes plant's own settings.
    complete
        Whether the run ended normally.
    """
    attrs = {"plant": "foxes", "foxes_version": _foxes_version()}
    for key, value in asdict(foxes_settings).items():
        attrs[f"foxes_{key}"] = "none" if value is None else value
    return plant_time_series(rows, settings, complete, attrs=attrs)


def run_foxes_plant(
    address: str,
    farm: Farm,
    settings: RunSettings | None = None,
    out: str | Path | None = None,
    timeout_s: float = 120.0,
    progress: Callable[[float], None] | None = None,
    foxes_settings: FoxesSettings | None = None,
) -> xr.Dataset:
    """Run the foxes plant against the controller server at ``address`` for the whole duration
    (:func:`robustwf.plant.driver.run_plant` with the ``foxes`` plant).

    The same entry point as :func:`~robustwf.plant.emulator.run_emulator`: a SOWFA stand-in
    (REQ client, 2019 field layout) sends one request per step of ``settings.dt_s``; the
    reply's compass yaw setpoints and pitch are applied from the next step on. foxes'
    console output goes to stderr, so that a ``--json`` run's stdout stays clean.

    Parameters
    ----------
    address
        The server's endpoint (``tcp://127.0.0.1:PORT``).
    farm, settings
        The plant (:class:`~robustwf.plant.base.RunSettings`: duration, dt, inflow, noise, yaw
        rate, seed).
    out
        NetCDF file for the plant's time series (written atomically at the end; ``complete``
        attribute 1), or ``None``.
    timeout_s
        Longest wait for one reply [s] (SOWFA would wait forever).
    progress
        Called with the fraction done, about every 5 % of the run.
    foxes_settings
        :class:`FoxesSettings` (default: Bastankhah 2016, Crespo-Hernandez, 5-s states).

    Returns
    -------
    xarray.Dataset
        The time series (dims time, turbine), the emulator's variables.

    Raises
    ------
    ConfigError
        foxes is not installed (``pip install robustwf[foxes]``).
    """
    from robustwf.plant.driver import run_plant

    return run_plant(address, farm, "foxes", settings, foxes_settings, out=out,
                     timeout_s=timeout_s, progress=progress)


def steady_flow(
    turbine: Turbine,
    foxes_settings: FoxesSettings,
    wind_speed: float,
    turbulence_intensity_c: np.ndarray,
    yaw_c: np.ndarray,
    points_n3: np.ndarray,
    shear_exponent: float = 0.0,
    air_density: float = 1.225,
) -> np.ndarray:
    """foxes' steady streamwise speed [m/s] behind one turbine with this plant's models, (C, N).

    One foxes ``Downwind`` calculation: one state per case (wind from 270 deg), the plant's
    turbine type, wake, turbulence, Jimenez deflection and rotor models of
    :class:`FoxesSettings`, wakes along the rotor's wind direction (``rotor_wd``: the steady
    limit of the plant's dynamic wakes), a power-law shear profile; the flow at the points from
    ``calc_points``. The turbine's ``Ct(U)`` table carries no pitch, so the blade pitch does not
    act on the wake (as in the dynamic plant). Used by
    :func:`robustwf.plant.calibration_set.foxes_slices`.

    Parameters
    ----------
    turbine
        The turbine, at the origin.
    foxes_settings
        The plant's foxes settings.
    wind_speed
        Free-stream speed at hub height [m/s].
    turbulence_intensity_c
        Ambient turbulence intensity per case [-], (C,).
    yaw_c
        Yaw misalignment per case [deg, surrogate sign], (C,).
    points_n3
        Points (x, y, z) [m], (N, 3), rotor at x = y = 0.
    shear_exponent
        Power-law exponent of the inflow [-].
    air_density
        [kg/m^3].
    """
    import pandas as pd

    api, fs = _api(), foxes_settings
    foxes, FV = api.foxes, api.FV
    ti_c = np.atleast_1d(np.asarray(turbulence_intensity_c, float))
    yaw_c = np.broadcast_to(np.asarray(yaw_c, float), ti_c.shape)
    pts = np.asarray(points_n3, float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError("points_n3", "an (N, 3) array of points [m]", pts.shape)
    n_c = ti_c.size
    data = pd.DataFrame({FV.WS: np.full(n_c, float(wind_speed)), FV.WD: np.full(n_c, 270.0),
                         FV.TI: ti_c, FV.RHO: np.full(n_c, float(air_density))})
    states = foxes.input.states.StatesTable(
        data, output_vars=[FV.WS, FV.WD, FV.TI, FV.RHO],
        fixed_vars={FV.SHEAR: float(shear_exponent), FV.H: float(turbine.hub_height)},
        profiles={FV.WS: "ShearedProfile"})
    mbook = foxes.ModelBook()
    mbook.turbine_types["rwf_turbine"] = _turbine_type(api, turbine, "rwf_turbine")
    yawm = foxes.models.turbine_models.SetFarmVars()
    yawm.add_var(FV.YAWM, -yaw_c[:, None])  # foxes: heading minus wind direction
    mbook.turbine_models["rwf_yawm"] = yawm
    mbook.wake_models["rwf_deficit"] = WAKE_MODELS[fs.wake_model](api, fs)
    mbook.wake_models["rwf_turbulence"] = TURBULENCE_MODELS[fs.turbulence_model](api, fs)
    mbook.wake_deflections["rwf_jimenez"] = foxes.models.wake_deflections.JimenezDeflection(
        rotate=None, beta=fs.deflection_beta)
    farm = foxes.WindFarm(name="single")
    farm.add_turbine(foxes.Turbine(xy=np.zeros(2), name="T0",
                                   turbine_models=["rwf_yawm", "rwf_turbine"],
                                   D=turbine.rotor_diameter, H=turbine.hub_height), verbosity=0)
    algo = foxes.algorithms.Downwind(
        farm, states, wake_models=["rwf_deficit", "rwf_turbulence"],
        rotor_model=f"grid{fs.rotor_points**2}", wake_frame="rotor_wd",
        wake_deflection="rwf_jimenez", partial_wakes="rotor_points", mbook=mbook, verbosity=0)
    with foxes.Engine.new("single", verbosity=0):
        farm_results = algo.calc_farm()
        point_results = algo.calc_points(farm_results, np.broadcast_to(pts, (n_c, *pts.shape)))
    return np.asarray(point_results[FV.WS].values, float).reshape(n_c, -1)
