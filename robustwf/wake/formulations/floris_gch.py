"""``floris-gch``: FLORIS v4.7's Gauss-Curl hybrid (its default model): ``gauss`` velocity and
deflection, ``crespo_hernandez`` turbulence and ``sosfs`` combination with secondary steering,
yaw-added recovery and transverse velocities on.

Reproduced from FLORIS's code (``core/solver.py::sequential_solver`` and
``core/wake_deflection/gauss.py``); the scalar functions are in :mod:`robustwf.wake.gch`, the
sweep in :mod:`robustwf.wake.kernel_transverse`. Deficit, deflection, thrust and added TI are
those of ``floris-gauss``. Hard-coded as in FLORIS: the vortex core ``0.2 D``, the mixing gain 2
and the mixing-length constants. The tip-speed ratio (8, FLORIS's NREL 5-MW) is a parameter.
Options: ``secondary_steering`` and ``yaw_added_recovery``, each ``"on"`` (default) or ``"off"``
(FLORIS's ``enable_secondary_steering`` and ``enable_yaw_added_recovery``).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from robustwf.errors import ConfigError
from robustwf.wake import combination as _c
from robustwf.wake import gch as _g
from robustwf.wake import turbulence as _t
from robustwf.wake import vectorised as _v
from robustwf.wake._jit import inline, twin
from robustwf.wake.formulation import Formulation, Pieces
from robustwf.wake.formulations import floris_gauss as _fg
from robustwf.wake.params import CRESPO_HERNANDEZ_FLORIS, WakeParams

__all__ = ["FORMULATION", "GchParams"]

_TSR = len(fields(WakeParams))  # position of tip_speed_ratio in the parameter vector
_EPS_GAIN = 0.2  # vortex core radius over D (FLORIS hard-codes it)
_GCH_GAIN = 2.0  # gain of the yaw-added mixing (FLORIS's solver hard-codes it)


@dataclass(frozen=True)
class GchParams(WakeParams):
    """The parameters of ``floris-gauss`` and the turbine's tip-speed ratio.

    Parameters
    ----------
    alpha, beta, ka, kb, ad, bd, ti_constant, ti_ai, ti_initial, ti_downstream
        As for :class:`~robustwf.wake.params.WakeParams` (FLORIS's form).
    tip_speed_ratio
        Tip-speed ratio [-] of the wake-rotation vortex strength.
    """

    tip_speed_ratio: float = 8.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.tip_speed_ratio <= 0:
            raise ConfigError("params.tip_speed_ratio", "a positive number", self.tip_speed_ratio)


@inline
def _transverse_source(prm, yaw_deg, ct, ai, u_rotor, u_inf, diameter, hub, shear):
    """Vortex strengths [m^2/s] and core [m] (:func:`~robustwf.wake.gch.vortex_strengths`)."""
    return _g.vortex_strengths(yaw_deg, ct, ai, u_rotor, u_inf, diameter, hub, shear,
                               prm[_TSR], _EPS_GAIN)


@inline
def _mixing(u_rotor, ti_point0, v_mean, w_mean):
    """FLORIS's gain 2 times the yaw-added TI [-] (:func:`~robustwf.wake.gch.mixing_ti`)."""
    return _GCH_GAIN * _g.mixing_ti(u_rotor, ti_point0, v_mean, w_mean)


@inline
def _no_added_yaw(v_mean, v_top, v_bottom, v_core):
    """No secondary steering [deg]."""
    return 0.0


@inline
def _no_mixing(u_rotor, ti_point0, v_mean, w_mean):
    """No yaw-added recovery [-]."""
    return 0.0


# NumPy twins of the pieces (robustwf.wake.sweep_numpy): the same formulas on arrays


@twin(_transverse_source)
def _transverse_source_np(prm, yaw_deg, ct, ai, u_rotor, u_inf, diameter, hub, shear):
    return _v.vortex_strengths(yaw_deg, ct, ai, u_rotor, u_inf, diameter, hub, shear,
                               prm[_TSR], _EPS_GAIN)


@twin(_mixing)
def _mixing_np(u_rotor, ti_point0, v_mean, w_mean):
    return _GCH_GAIN * _v.mixing_ti(u_rotor, ti_point0, v_mean, w_mean)


@twin(_no_added_yaw)
def _no_added_yaw_np(v_mean, v_top, v_bottom, v_core):
    return 0.0


@twin(_no_mixing)
def _no_mixing_np(u_rotor, ti_point0, v_mean, w_mean):
    return 0.0


FORMULATION = Formulation(
    name="floris-gch",
    summary="FLORIS v4.7 Gauss-Curl hybrid: gauss + gauss + crespo_hernandez + sosfs with "
            "secondary steering, yaw-added recovery and transverse velocities",
    pieces=Pieces(
        label="floris-gch",
        thrust=_fg._thrust,
        source=_fg._source,
        deflection=_fg._deflection,
        deficit=_fg._deficit,
        add_deficit=_c.add_square,
        combined_deficit=_c.root_of_sum,
        rotor_fraction=_fg._rotor_fraction,
        added_ti=_fg._added_ti,
        combine_ti=_t.combine_max,
        per_point_ti=True,
        ti_lateral_reach=2.0,
        in_wake_deficit=0.05,
        transverse=True,
        transverse_source=_transverse_source,
        transverse_velocity=_g.transverse_velocity,
        steering_velocity=_g.steering_velocity,
        added_yaw=_g.added_yaw,
        mixing=_mixing,
    ),
    params_type=GchParams,
    parameter_sets={
        "floris_v4": GchParams(alpha=0.58, beta=0.077, ka=0.38, kb=0.004,
                               **CRESPO_HERNANDEZ_FLORIS, tip_speed_ratio=8.0),
        # the plant's physics (issue 15): FLORIS's set with ka fitted to the acc2019 SOWFA LES
        # powers (data/acc2019_les_powers.csv, greedy and yaw setting A) by studies/fit_plant.py
        "sowfa_acc2019": GchParams(alpha=0.58, beta=0.077, ka=0.28, kb=0.004,
                                   **CRESPO_HERNANDEZ_FLORIS, tip_speed_ratio=8.0),
    },
    default_set="floris_v4",
    bounds=dict(_fg.FORMULATION.bounds),
    bounds_per_metre=_fg.FORMULATION.bounds_per_metre,
    options={
        "secondary_steering": {"on": {"added_yaw": _g.added_yaw},
                               "off": {"added_yaw": _no_added_yaw}},
        "yaw_added_recovery": {"on": {"mixing": _mixing}, "off": {"mixing": _no_mixing}},
    },
    ti_range=15.0,
    # floris-gauss's FLORIS configuration with the three GCH features on
    floris_peer={
        **_fg.FORMULATION.floris_peer,
        "enable_secondary_steering": True,
        "enable_yaw_added_recovery": True,
        "enable_transverse_velocities": True,
    },
)
