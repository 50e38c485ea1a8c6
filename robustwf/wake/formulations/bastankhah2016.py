"""``bastankhah2016``: the paper's surrogate.

Bastankhah & Porte-Agel (2016) with the potential core, yaw deflection, the rotor offset
``ad D + bd x``, Katic sum-of-squares combination of the deficits and Crespo-Hernandez added
turbulence weighted by the rotor area inside the 2-sigma wake circle, one TI per rotor, combined
after Niayifar & Porte-Agel (2016) (``ti_combination="max"``, default) or as a sum of squares
(FLORISSE_M, ``"sum-of-squares"``). The thrust coefficient in the wake is ``Ct(u) cos^2(gamma)``.
"""

from __future__ import annotations

import math

import numpy as np

from robustwf.wake import combination as _c
from robustwf.wake import deficit as _d
from robustwf.wake import deflection as _f
from robustwf.wake import turbulence as _t
from robustwf.wake import vectorised as _v
from robustwf.wake._jit import inline, twin
from robustwf.wake.formulation import Formulation, Pieces
from robustwf.wake.params import CRESPO_HERNANDEZ_FLORIS, PAPER_BOUNDS, WakeParams

__all__ = ["FORMULATION"]

# positions in the parameter vector (the fields of WakeParams)
_ALPHA, _BETA, _KA, _KB, _AD, _BD, _TI_C, _TI_A, _TI_I, _TI_D = range(10)


@inline
def _thrust(ct, yaw_deg):
    """Wake thrust ``Ct cos^2(gamma)`` and induction ``(1 - sqrt(1 - Ct cos^2))/2`` [-]."""
    ct = ct * math.cos(math.radians(yaw_deg))
    return ct, 0.5 * (1.0 - math.sqrt(1.0 - ct))


@inline
def _source(prm, yaw_deg, ct, ti, diameter):
    """Near-wake length x0 [m] and expansion ``k = ka I + kb`` [-] of one source."""
    x0 = _d.near_wake_length_bastankhah2016(diameter, yaw_deg, ct, ti, prm[_ALPHA], prm[_BETA])
    return x0, prm[_KA] * ti + prm[_KB]


@inline
def _deflection(prm, src, dx, yaw_deg, ct, ti, diameter):
    """Wake-centre offset [m] (:func:`~robustwf.wake.deflection.deflection_bastankhah2016`)."""
    return _f.deflection_bastankhah2016(dx, src[0], yaw_deg, ct, diameter, src[1], prm[_AD],
                                        prm[_BD])


@inline
def _deficit(prm, src, dx, dy, dz, yaw_deg, ct, ti, diameter):
    """Velocity deficit [-] (:func:`~robustwf.wake.deficit.deficit_bastankhah2016`)."""
    return _d.deficit_bastankhah2016(dx, dy, dz, src[0], yaw_deg, ct, diameter, src[1])


@inline
def _rotor_fraction(src, dx, dyc, delta, yaw_deg, diameter, hits, n_p):
    """Rotor area inside the 2-sigma wake circle [-] (continuous in every argument)."""
    radius = _d.wake_radius_bastankhah2016(dx, src[0], yaw_deg, diameter, src[1])
    return _d.wake_overlap_fraction(dyc - delta, 0.5 * diameter, radius)


@inline
def _added_ti(prm, ai, ti_ambient, ti_source, dx, diameter, reach):
    """Crespo-Hernandez added TI [-] from the source's rotor TI, for ``dx < reach D``."""
    if dx < reach * diameter:
        return _t.crespo_hernandez(ai, ti_source, dx / diameter, prm[_TI_C], prm[_TI_A],
                                   prm[_TI_I], prm[_TI_D])
    return 0.0


# NumPy twins of the pieces (robustwf.wake.sweep_numpy): the same formulas on arrays


@twin(_thrust)
def _thrust_np(ct, yaw_deg):
    ct = ct * np.cos(np.radians(yaw_deg))
    return ct, 0.5 * (1.0 - np.sqrt(1.0 - ct))


@twin(_source)
def _source_np(prm, yaw_deg, ct, ti, diameter):
    x0 = _v.near_wake_length_bastankhah2016(diameter, yaw_deg, ct, ti, prm[_ALPHA], prm[_BETA])
    return x0, prm[_KA] * ti + prm[_KB]


@twin(_deflection)
def _deflection_np(prm, src, dx, yaw_deg, ct, ti, diameter):
    return _v.deflection_bastankhah2016(dx, src[0], yaw_deg, ct, diameter, src[1], prm[_AD],
                                        prm[_BD])


@twin(_deficit)
def _deficit_np(prm, src, dx, dy, dz, yaw_deg, ct, ti, diameter):
    return _v.deficit_bastankhah2016(dx, dy, dz, src[0], yaw_deg, ct, diameter, src[1])


@twin(_rotor_fraction)
def _rotor_fraction_np(src, dx, dyc, delta, yaw_deg, diameter, hits, n_p):
    radius = _v.wake_radius_bastankhah2016(dx, src[0], yaw_deg, diameter, src[1])
    return _v.wake_overlap_fraction(dyc - delta, 0.5 * diameter, radius)


@twin(_added_ti)
def _added_ti_np(prm, ai, ti_ambient, ti_source, dx, diameter, reach):
    added = _v.crespo_hernandez(ai, ti_source, dx / diameter, prm[_TI_C], prm[_TI_A],
                                prm[_TI_I], prm[_TI_D])
    return np.where(dx < reach * diameter, added, 0.0)


FORMULATION = Formulation(
    name="bastankhah2016",
    summary="Bastankhah & Porte-Agel (2016) as in the paper (Doekemeijer et al. 2019)",
    pieces=Pieces(
        label="bastankhah2016",
        thrust=_thrust,
        source=_source,
        deflection=_deflection,
        deficit=_deficit,
        add_deficit=_c.add_square,
        combined_deficit=_c.root_of_sum,
        rotor_fraction=_rotor_fraction,
        added_ti=_added_ti,
        combine_ti=_t.combine_max,
        per_point_ti=False,
        ti_lateral_reach=math.inf,
    ),
    params_type=WakeParams,
    # Sources: the paper's Table (calibrated Psi_opt); FLORISSE_M ``model_definition.m``
    # defaults; FLORIS v4.7 ``gauss`` defaults written in the paper's form of alpha and beta.
    parameter_sets={
        "paper": WakeParams(alpha=3.16, beta=0.328, ka=0.174, kb=9.69e-4, ad=-1.34e-3, bd=-2.68e-3),
        "florisse_m": WakeParams(
            alpha=2.32, beta=0.154, ka=0.3837, kb=0.0037, ad=-4.5 / 126.4, bd=-0.01
        ),
        "floris_v4": WakeParams(
            alpha=4 * 0.58, beta=2 * 0.077, ka=0.38, kb=0.004, **CRESPO_HERNANDEZ_FLORIS
        ),
    },
    default_set="paper",
    bounds=PAPER_BOUNDS,
    options={
        "ti_combination": {
            "max": {"combine_ti": _t.combine_max},
            "sum-of-squares": {"combine_ti": _t.combine_sum_of_squares},
        }
    },
    ti_range=15.0,
)
