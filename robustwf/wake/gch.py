"""FLORIS 4.7's Gauss-Curl hybrid extras as scalar functions: vortex strengths, transverse
velocities, secondary steering and yaw-added mixing (``floris/core/wake_deflection/gauss.py``).

All lengths in m, speeds in m/s, angles in deg. The source is a rotor of diameter D at hub height
HH; three vortices shed from its top (``HH + D/2``), bottom (``HH - D/2``) and hub (the wake
rotation), each with a mirror image below the ground, with a Lamb-Oseen core of radius
``eps = 0.2 D`` (Martinez-Tossas et al. 2019; King et al. 2021):

- strengths ``Gamma = (pi/8) D u_edge U_inf Ct`` at the edges (``u_edge`` the shear factor
  ``((HH +- D/2)/HH)**alpha``) and ``Gamma_wr = (pi/2) D (a - a^2) u_rotor / TSR`` for the
  rotation; the transverse field multiplies the edge strengths by ``sin(gamma) cos(gamma)``,
  the secondary steering does not;
- decay downstream ``eps^2 / (4 nu dx / U_inf + eps^2)`` with the mixing-length viscosity
  ``nu = l_m^2 |du/dz|``, ``l_m = kappa z / (1 + kappa z / (D/8))``, ``kappa = 0.41``;
- ``w < 0`` is discarded, as FLORIS does.
"""

from __future__ import annotations

import math

from robustwf.wake._jit import inline

__all__ = [
    "NUM_EPS",
    "vortex_strengths",
    "transverse_velocity",
    "steering_velocity",
    "added_yaw",
    "mixing_ti",
]

#: FLORIS's ``NUM_EPS`` [m], added to the lateral and vertical distances from a vortex.
NUM_EPS = 0.001
_KAPPA = 0.41


@inline
def vortex_strengths(yaw_deg, ct, ai, u_rotor, u_inf, diameter, hub, shear, tsr, eps_gain):
    """Strengths of a source's vortices [m^2/s] and their core radius [m].

    Parameters
    ----------
    yaw_deg
        Yaw [deg] (FLORIS sign).
    ct
        Projected thrust coefficient ``Ct cos(gamma)`` [-].
    ai
        Axial induction [-].
    u_rotor
        Unweighted cubic mean speed over the source's rotor points [m/s].
    u_inf
        Mean free-stream speed over the rotor points [m/s].
    diameter, hub
        Rotor diameter and hub height [m].
    shear
        Power-law shear exponent [-].
    tsr
        Tip-speed ratio [-].
    eps_gain
        Core radius over the rotor diameter [-].

    Returns
    -------
    tuple
        ``(top, bottom, rotation, top_steer, bottom_steer, eps)``: the transverse strengths,
        the wake rotation's, the secondary steering's edge strengths [m^2/s], the core [m].
    """
    g = math.pi / 8.0 * diameter * u_inf * ct
    top = g * ((hub + diameter / 2.0) / hub) ** shear
    bottom = -g * ((hub - diameter / 2.0) / hub) ** shear
    yr = math.radians(yaw_deg)
    sc = math.sin(yr) * math.cos(yr)
    rotation = 0.25 * 2.0 * math.pi * diameter * (ai - ai * ai) * u_rotor / tsr
    return sc * top, sc * bottom, rotation, top, bottom, eps_gain * diameter


#: beyond this ``r^2 / eps^2`` [-] the Lamb-Oseen core factor ``1 - exp(-r^2 / eps^2)`` is 1.0
#: exactly in double precision (``exp(-40) = 4.2e-18`` is below half the spacing of the
#: doubles just under 1, ``2**-54 = 5.6e-17``), so the exponential is skipped there
_CORE_EXACT_ONE = 40.0


@inline
def _vortex(gamma, yl, zc, eps, decay):
    """(v, w) of one vortex at lateral ``yl`` and vertical ``zc`` from its axis [m/s]."""
    r2 = yl * yl + zc * zc
    q = r2 / (eps * eps)
    core = 1.0 if q > _CORE_EXACT_ONE else 1.0 - math.exp(-q)
    f = gamma / (2.0 * math.pi * r2) * core * decay
    return f * zc, -f * yl


@inline
def transverse_velocity(src, dx, dy, z, hub, diameter, u_inf, dudz):
    """Lateral and vertical velocity [m/s] a source induces at a point ``dx >= 0`` downstream.

    Parameters
    ----------
    src
        :func:`vortex_strengths` of the source.
    dx, dy
        Distance downstream and lateral offset from the source hub [m]; ``dx < 0`` gives 0.
    z
        Height of the point above ground [m].
    hub, diameter
        The source's hub height and rotor diameter [m].
    u_inf
        Mean free-stream speed over the rotor points [m/s].
    dudz
        Free-stream shear ``du/dz`` at the point [1/s].
    """
    if dx < 0.0:
        return 0.0, 0.0
    top, bottom, rotation, _, _, eps = src
    lm = _KAPPA * z / (1.0 + _KAPPA * z / (diameter / 8.0))
    nu = lm * lm * abs(dudz)
    decay = eps * eps / (4.0 * nu * dx / u_inf + eps * eps)
    yl = dy + NUM_EPS
    zt = hub + diameter / 2.0
    zb = hub - diameter / 2.0
    v1, w1 = _vortex(top, yl, z - zt + NUM_EPS, eps, decay)
    v2, w2 = _vortex(bottom, yl, z - zb + NUM_EPS, eps, decay)
    v3, w3 = _vortex(-top, yl, z + zt + NUM_EPS, eps, decay)
    v4, w4 = _vortex(-bottom, yl, z + zb + NUM_EPS, eps, decay)
    v5, w5 = _vortex(rotation, yl, z - hub + NUM_EPS, eps, decay)
    v6, w6 = _vortex(-rotation, yl, z + hub + NUM_EPS, eps, decay)
    w = w1 + w2 + w3 + w4 + w5 + w6
    return v1 + v2 + v3 + v4 + v5 + v6, w if w >= 0.0 else 0.0


@inline
def steering_velocity(src, dy, z, hub, diameter):
    """Lateral velocities [m/s] of the source's own edge and rotation vortices (no decay, no
    ground images) at one point of its rotor, for the secondary steering.

    Parameters
    ----------
    src
        :func:`vortex_strengths` of the source.
    dy
        Lateral offset of the rotor point from the hub [m].
    z
        Height of the rotor point [m].
    hub, diameter
        Hub height and rotor diameter [m].

    Returns
    -------
    tuple
        ``(v_top, v_bottom, v_core)`` [m/s].
    """
    _, _, rotation, top, bottom, eps = src
    yl = dy + NUM_EPS
    v_top, _ = _vortex(top, yl, z - (hub + diameter / 2.0) + NUM_EPS, eps, 1.0)
    v_bottom, _ = _vortex(bottom, yl, z - (hub - diameter / 2.0) + NUM_EPS, eps, 1.0)
    v_core, _ = _vortex(rotation, yl, z - hub + NUM_EPS, eps, 1.0)
    return v_top, v_bottom, v_core


@inline
def added_yaw(v_mean, v_top, v_bottom, v_core):
    """Secondary steering [deg]: the yaw whose edge vortices give the rotor's mean lateral speed.

    ``0.5 asin(clip(2 (v_mean - v_core) / (v_top + v_bottom), -1, 1))``.

    Parameters
    ----------
    v_mean
        Mean lateral velocity at the rotor from the sources upstream [m/s].
    v_top, v_bottom, v_core
        Rotor means of :func:`steering_velocity` [m/s].
    """
    val = 2.0 * (v_mean - v_core) / (v_top + v_bottom)
    val = min(max(val, -1.0), 1.0)
    return math.degrees(0.5 * math.asin(val))


@inline
def mixing_ti(u_rotor, ti, v_mean, w_mean):
    """Yaw-added turbulence [-]: the TI of ``k = 3/2 (u I)^2 + (v^2 + w^2)/2`` less ``ti``.

    Parameters
    ----------
    u_rotor
        Unweighted cubic mean speed of the rotor [m/s].
    ti
        Its turbulence intensity [-] (FLORIS takes the first rotor point's).
    v_mean, w_mean
        Rotor means of the lateral and vertical velocities, its own field included [m/s].
    """
    k = (u_rotor * ti) ** 2 / (2.0 / 3.0)
    u_term = math.sqrt(2.0 * k)
    k_total = 0.5 * (u_term**2 + v_mean**2 + w_mean**2)
    return math.sqrt((2.0 / 3.0) * k_total) / u_rotor - ti
