"""``floris-gauss``: FLORIS v4.7's ``gauss`` velocity and deflection, ``crespo_hernandez``
turbulence and ``sosfs`` combination, with secondary steering, yaw-added recovery and transverse
velocities (the GCH features) off.

Reproduced from FLORIS's code: the thrust coefficient in the wake is the projected
``Ct(u) cos(gamma)``, the induction ``(1 - sqrt(1 - Ct cos(gamma)))/(2 cos(gamma))``; TI is kept
per rotor point; the added TI uses the ambient TI, acts for ``x <= 15 D`` on rotor points with
``|dy| < 2 D`` and is weighted by the fraction of rotor points with a deficit above 0.05 m/s.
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
    """FLORIS keeps the projected Ct; induction ``(1 - sqrt(1 - Ct cos))/(2 cos)`` [-]."""
    cg = math.cos(math.radians(yaw_deg))
    return ct, 0.5 / cg * (1.0 - math.sqrt(1.0 - ct * cg))


@inline
def _source(prm, yaw_deg, ct, ti, diameter):
    """The deficit's per-source terms (:func:`~robustwf.wake.deficit.floris_source_terms`),
    computed once per source instead of at every rotor point (FLORIS computes them inside its
    deficit; the same arithmetic, so the same bits)."""
    return _d.floris_source_terms(diameter, yaw_deg, ct, ti, prm[_ALPHA], prm[_BETA], prm[_KA],
                                  prm[_KB])


@inline
def _deflection(prm, src, dx, yaw_deg, ct, ti, diameter):
    """Wake-centre offset [m] (:func:`~robustwf.wake.deflection.deflection_floris`)."""
    return _f.deflection_floris(dx, yaw_deg, ct, ti, diameter, prm[_ALPHA], prm[_BETA],
                                prm[_KA], prm[_KB], prm[_AD], prm[_BD])


@inline
def _deficit(prm, src, dx, dy, dz, yaw_deg, ct, ti, diameter):
    """Velocity deficit [-] (:func:`~robustwf.wake.deficit.deficit_floris`, from the source's
    terms)."""
    if dx <= 0.1:
        return 0.0
    return _d.floris_deficit_from_terms(dx, dy, dz, ct, src, diameter)


@inline
def _rotor_fraction(src, dx, dyc, delta, yaw_deg, diameter, hits, n_p):
    """Fraction of rotor points with a speed deficit above 0.05 m/s [-]."""
    return hits / n_p


@inline
def _added_ti(prm, ai, ti_ambient, ti_source, dx, diameter, reach):
    """Crespo-Hernandez added TI [-] from the ambient TI, for ``dx <= reach D``."""
    if dx <= reach * diameter:
        return _t.crespo_hernandez(ai, ti_ambient, dx / diameter, prm[_TI_C], prm[_TI_A],
                                   prm[_TI_I], prm[_TI_D])
    return 0.0


# NumPy twins of the pieces (robustwf.wake.sweep_numpy): the same formulas on arrays


@twin(_thrust)
def _thrust_np(ct, yaw_deg):
    cg = np.cos(np.radians(yaw_deg))
    return ct, 0.5 / cg * (1.0 - np.sqrt(1.0 - ct * cg))


@twin(_source)
def _source_np(prm, yaw_deg, ct, ti, diameter):
    return _v.floris_source_terms(diameter, yaw_deg, ct, ti, prm[_ALPHA], prm[_BETA], prm[_KA],
                                  prm[_KB])


@twin(_deflection)
def _deflection_np(prm, src, dx, yaw_deg, ct, ti, diameter):
    return _v.deflection_floris(dx, yaw_deg, ct, ti, diameter, prm[_ALPHA], prm[_BETA],
                                prm[_KA], prm[_KB], prm[_AD], prm[_BD])


@twin(_deficit)
def _deficit_np(prm, src, dx, dy, dz, yaw_deg, ct, ti, diameter):
    return np.where(dx <= 0.1, 0.0, _v.floris_deficit_from_terms(dx, dy, dz, ct, src, diameter))


@twin(_rotor_fraction)
def _rotor_fraction_np(src, dx, dyc, delta, yaw_deg, diameter, hits, n_p):
    return hits / n_p


@twin(_added_ti)
def _added_ti_np(prm, ai, ti_ambient, ti_source, dx, diameter, reach):
    added = _v.crespo_hernandez(ai, ti_ambient, dx / diameter, prm[_TI_C], prm[_TI_A],
                                prm[_TI_I], prm[_TI_D])
    return np.where(dx <= reach * diameter, added, 0.0)


FORMULATION = Formulation(
    name="floris-gauss",
    summary="FLORIS v4.7 gauss + gauss + crespo_hernandez + sosfs, GCH features off",
    pieces=Pieces(
        label="floris-gauss",
        thrust=_thrust,
        source=_source,
        deflection=_deflection,
        deficit=_deficit,
        add_deficit=_c.add_square,
        combined_deficit=_c.root_of_sum,
        rotor_fraction=_rotor_fraction,
        added_ti=_added_ti,
        combine_ti=_t.combine_max,
        per_point_ti=True,
        ti_lateral_reach=2.0,
        in_wake_deficit=0.05,
    ),
    params_type=WakeParams,
    parameter_sets={
        "floris_v4": WakeParams(alpha=0.58, beta=0.077, ka=0.38, kb=0.004,
                                **CRESPO_HERNANDEZ_FLORIS),
    },
    default_set="floris_v4",
    # the paper's bounds in FLORIS's form: 4 alpha, 2 beta, ad in m
    bounds={
        **PAPER_BOUNDS,
        "alpha": tuple(b / 4.0 for b in PAPER_BOUNDS["alpha"]),
        "beta": tuple(b / 2.0 for b in PAPER_BOUNDS["beta"]),
    },
    bounds_per_metre=frozenset({"ad"}),
    ti_range=15.0,
    floris_peer={
        "model_strings": {
            "velocity_model": "gauss",
            "deflection_model": "gauss",
            "turbulence_model": "crespo_hernandez",
            "combination_model": "sosfs",
        },
        "enable_secondary_steering": False,
        "enable_yaw_added_recovery": False,
        "enable_transverse_velocities": False,
        "enable_active_wake_mixing": False,
    },
)
