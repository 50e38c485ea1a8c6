"""NumPy twins of the scalar wake physics, for the sweep of :mod:`robustwf.wake.sweep_numpy`.

Each function here is the formula of the scalar function of the same name in
:mod:`robustwf.wake.deficit`, :mod:`~robustwf.wake.deflection`,
:mod:`~robustwf.wake.turbulence`, :mod:`~robustwf.wake.combination` or
:mod:`~robustwf.wake.gch`, written for broadcast arrays: a branch of the scalar function is an
``np.where`` over both sides (computed with floating-point warnings off; the side not taken may
be NaN). Same units and arguments as the scalar functions. They are registered as the scalar
functions' twins (:func:`robustwf.wake._jit.twin`) where the scalar function is a piece itself
(the deficit combination, the TI combinations, the GCH pieces); the formulations register the
twins of their own pieces.

The results equal the compiled scalar functions' to rounding: NumPy's ``exp``, ``log``,
``cos``, ... may differ from the C library's that numba calls by an ulp
(``tests/test_sweep_numpy.py`` holds whole sweeps to 1e-12 relative).
"""

from __future__ import annotations

import math

import numpy as np

from robustwf.wake import combination as _c
from robustwf.wake import gch as _g
from robustwf.wake import turbulence as _t
from robustwf.wake._jit import twin
from robustwf.wake.deficit import _EXP_EXACT_ZERO
from robustwf.wake.gch import _CORE_EXACT_ONE, _KAPPA, NUM_EPS

__all__ = [
    "near_wake_length_bastankhah2016",
    "near_wake_length_floris",
    "deficit_bastankhah2016",
    "wake_overlap_fraction",
    "wake_radius_bastankhah2016",
    "floris_source_terms",
    "floris_deficit_from_terms",
    "initial_skew_angle",
    "log_deflection",
    "deflection_bastankhah2016",
    "deflection_floris",
    "crespo_hernandez",
    "combine_max",
    "combine_sum_of_squares",
    "add_square",
    "root_of_sum",
    "vortex_strengths",
    "transverse_velocity",
    "steering_velocity",
    "added_yaw",
    "mixing_ti",
]

_SQRT2 = math.sqrt(2.0)
_E1 = 3.0 * math.exp(1.0 / 12.0)
_E2 = 3.0 * math.exp(1.0 / 3.0)


def near_wake_length_bastankhah2016(diameter, yaw_deg, ct, ti, alpha, beta):
    """Near-wake length x0 [m] (:func:`robustwf.wake.deficit.near_wake_length_bastankhah2016`).

    Parameters
    ----------
    diameter, yaw_deg, ct, ti, alpha, beta
        Rotor diameter [m], yaw [deg], thrust coefficient [-], TI [-], near-wake
        parameters [-].
    """
    s = np.sqrt(1.0 - ct)
    return diameter * np.cos(np.radians(yaw_deg)) * (1.0 + s) / (
        _SQRT2 * (alpha * ti + beta * (1.0 - s)))


def near_wake_length_floris(diameter, yaw_deg, ct, ti, alpha, beta):
    """FLORIS's near-wake length [m] (:func:`robustwf.wake.deficit.near_wake_length_floris`).

    Parameters
    ----------
    diameter, yaw_deg, ct, ti, alpha, beta
        As for :func:`near_wake_length_bastankhah2016`.
    """
    return near_wake_length_bastankhah2016(diameter, yaw_deg, ct, ti, 4.0 * alpha, 2.0 * beta)


def deficit_bastankhah2016(dx, dy, dz, x0, yaw_deg, ct, diameter, k):
    """Velocity deficit [-] (:func:`robustwf.wake.deficit.deficit_bastankhah2016`).

    Parameters
    ----------
    dx, dy, dz
        Offsets from the source [m] (lateral and vertical from the wake centre).
    x0
        Near-wake length [m].
    yaw_deg, ct, diameter, k
        Yaw [deg], thrust coefficient [-], rotor diameter [m], expansion rate [-].
    """
    with np.errstate(all="ignore"):
        cg = np.cos(np.radians(yaw_deg))
        sigma_z0 = diameter / (2.0 * _SQRT2)
        sigma_y0 = sigma_z0 * cg
        grow = k * (dx - x0)
        sigma_y = sigma_y0 + grow
        sigma_z = sigma_z0 + grow
        r2 = 0.5 * (dy * dy / (sigma_y * sigma_y) + dz * dz / (sigma_z * sigma_z))
        c = 1.0 - np.sqrt(np.maximum(1.0 - ct * sigma_y0 * sigma_z0 / (sigma_y * sigma_z), 0.0))
        far = np.where(r2 > _EXP_EXACT_ZERO, 0.0, c * np.exp(-r2))
        radius = 0.5 * diameter
        rho = np.sqrt((dy / (radius * cg)) ** 2 + (dz / radius) ** 2)
        frac = np.maximum(dx / x0, 1e-9)
        shell = np.maximum(rho - (1.0 - frac), 0.0)
        near = (1.0 - np.sqrt(1.0 - ct)) * np.exp(-shell * shell / (frac * frac))
        return np.where(dx <= 0.0, 0.0, np.where(dx >= x0, far, near))


def wake_overlap_fraction(distance, rotor_radius, wake_radius):
    """Fraction [-] of a rotor disk inside a circular wake
    (:func:`robustwf.wake.deficit.wake_overlap_fraction`).

    Parameters
    ----------
    distance, rotor_radius, wake_radius
        Distance of the wake centre from the hub, radius of the rotor and of the wake [m].
    """
    with np.errstate(all="ignore"):
        d = np.abs(distance)
        r1, r2 = rotor_radius, wake_radius
        c1 = np.clip((d * d + r1 * r1 - r2 * r2) / (2.0 * d * r1), -1.0, 1.0)
        c2 = np.clip((d * d + r2 * r2 - r1 * r1) / (2.0 * d * r2), -1.0, 1.0)
        kite = (-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2)
        area = r1 * r1 * np.arccos(c1) + r2 * r2 * np.arccos(c2) - 0.5 * np.sqrt(
            np.maximum(kite, 0.0))
        partial = np.minimum(area / (math.pi * r1 * r1), 1.0)
        inside = np.minimum(r1, r2) ** 2 / (r1 * r1)
        return np.where(d >= r1 + r2, 0.0, np.where(d <= np.abs(r1 - r2), inside, partial))


def wake_radius_bastankhah2016(dx, x0, yaw_deg, diameter, k):
    """Radius [m] of the wake boundary (:func:`robustwf.wake.deficit.wake_radius_bastankhah2016`).

    Parameters
    ----------
    dx, x0
        Distance downstream and near-wake length [m].
    yaw_deg, diameter, k
        Yaw [deg], rotor diameter [m], expansion rate [-].
    """
    grow = k * np.maximum(dx - x0, 0.0)
    sigma_z = diameter / (2.0 * _SQRT2) + grow
    sigma_y = diameter / (2.0 * _SQRT2) * np.cos(np.radians(yaw_deg)) + grow
    return 2.0 * np.sqrt(sigma_y * sigma_z)


def floris_source_terms(diameter, yaw_deg, ct, ti, alpha, beta, ka, kb):
    """The source's terms of FLORIS's deficit (:func:`robustwf.wake.deficit.floris_source_terms`).

    Parameters
    ----------
    diameter, yaw_deg, ct, ti
        Rotor diameter [m], yaw [deg], projected thrust coefficient [-], TI [-].
    alpha, beta, ka, kb
        Near-wake parameters and expansion ``k = ka I + kb`` [-].

    Returns
    -------
    tuple
        As the scalar function's.
    """
    with np.errstate(all="ignore"):
        cg = np.cos(np.radians(yaw_deg))
        s = np.sqrt(1.0 - ct)
        sigma_z0 = diameter * 0.5 * np.sqrt(ct / (2.0 * (1.0 - s)) / (1.0 + s))
        x0 = near_wake_length_floris(diameter, yaw_deg, ct, ti, alpha, beta)
        return (cg, sigma_z0 * cg, sigma_z0, x0, 0.501 * diameter * np.sqrt(ct / 2.0),
                ka * ti + kb)


def floris_deficit_from_terms(dx, dy, dz, ct, terms, diameter):
    """FLORIS's deficit [-] at ``dx > 0.1`` m from its source's :func:`floris_source_terms`
    (:func:`robustwf.wake.deficit.floris_deficit_from_terms`).

    Parameters
    ----------
    dx, dy, dz
        Offsets from the source [m] (lateral and vertical from the wake centre).
    ct
        Projected thrust coefficient [-].
    terms
        :func:`floris_source_terms` of the source.
    diameter
        Rotor diameter D [m].
    """
    cg, sigma_y0, sigma_z0, x0, sigma_rotor, k = terms
    with np.errstate(all="ignore"):
        near = dx < x0
        up = dx / x0
        sigma_y = np.where(near, (1.0 - up) * sigma_rotor + up * sigma_y0,
                           k * (dx - x0) + sigma_y0)
        sigma_z = np.where(near, (1.0 - up) * sigma_rotor + up * sigma_z0,
                           k * (dx - x0) + sigma_z0)
        r2 = dy * dy / (2.0 * sigma_y * sigma_y) + dz * dz / (2.0 * sigma_z * sigma_z)
        d = np.clip(1.0 - ct * cg / (8.0 * sigma_y * sigma_z / (diameter * diameter)), 0.0, 1.0)
        return np.where(r2 > _EXP_EXACT_ZERO, 0.0, (1.0 - np.sqrt(d)) * np.exp(-r2))


def initial_skew_angle(gamma, ct):
    """Initial wake skew angle [rad] (:func:`robustwf.wake.deflection.initial_skew_angle`).

    Parameters
    ----------
    gamma
        The deflecting angle [rad].
    ct
        Thrust coefficient [-].
    """
    c = np.cos(gamma)
    return 0.3 * gamma / c * (1.0 - np.sqrt(1.0 - ct * c))


def log_deflection(theta, c0, ct_root, sig0_prod, k_prod, s_sigma):
    """The far-wake logarithmic term [m] (:func:`robustwf.wake.deflection.log_deflection`).

    Parameters
    ----------
    theta, c0, ct_root, sig0_prod, k_prod, s_sigma
        As for the scalar function ([rad], [-], [-], [m^2], [-], [-]).
    """
    e0 = c0 * c0 - _E1 * c0 + _E2
    num = (1.6 + ct_root) * (1.6 * s_sigma - ct_root)
    den = (1.6 - ct_root) * (1.6 * s_sigma + ct_root)
    return theta / 5.2 * e0 * np.sqrt(sig0_prod / k_prod) * np.log(num / den)


def deflection_bastankhah2016(dx, x0, yaw_deg, ct, diameter, k, ad, bd):
    """Wake-centre offset [m] (:func:`robustwf.wake.deflection.deflection_bastankhah2016`).

    Parameters
    ----------
    dx, x0
        Distance downstream and near-wake length [m].
    yaw_deg, ct, diameter, k
        Yaw [deg], thrust coefficient [-], rotor diameter [m], expansion rate [-].
    ad, bd
        Offset [D] and offset per metre downstream [-].
    """
    with np.errstate(all="ignore"):
        gamma = -np.radians(yaw_deg)
        theta = initial_skew_angle(gamma, ct)
        offset = ad * diameter + bd * dx
        sigma_z0 = diameter / (2.0 * _SQRT2)
        sigma_y0 = sigma_z0 * np.cos(gamma)
        grow = k * (dx - x0)
        s_sigma = np.sqrt((sigma_y0 + grow) * (sigma_z0 + grow) / (sigma_y0 * sigma_z0))
        c0 = 1.0 - np.sqrt(1.0 - ct)
        log_term = log_deflection(theta, c0, np.sqrt(ct), sigma_y0 * sigma_z0, k * k * ct,
                                  s_sigma)
        tan = np.tan(theta)
        return np.where(dx <= 0.0, 0.0,
                        np.where(dx < x0, tan * dx + offset, tan * x0 + log_term + offset))


def deflection_floris(dx, yaw_deg, ct, ti, diameter, alpha, beta, ka, kb, ad, bd):
    """FLORIS's wake-centre offset [m] (:func:`robustwf.wake.deflection.deflection_floris`).

    Parameters
    ----------
    dx, yaw_deg, ct, ti, diameter
        Distance downstream [m], yaw [deg], projected thrust coefficient [-], TI [-], rotor
        diameter [m].
    alpha, beta, ka, kb
        Near-wake parameters and expansion ``k = ka I + kb`` [-].
    ad, bd
        Offset [m] and offset per metre downstream [-].
    """
    with np.errstate(all="ignore"):
        gamma = -np.radians(yaw_deg)
        cg = np.cos(gamma)
        ctc = ct * cg
        s1 = np.sqrt(1.0 - ct)
        s2 = np.sqrt(1.0 - ctc)
        x0 = diameter * (cg * (1.0 + s2)) / (_SQRT2 * (4.0 * alpha * ti + 2.0 * beta * (1.0 - s1)))
        theta = 0.3 * gamma / cg * (1.0 - s2)
        delta0 = np.tan(theta) * x0
        offset = ad + bd * dx
        k = ka * ti + kb
        c0 = 1.0 - s1
        m0 = c0 * (2.0 - c0)
        sigma_z0 = diameter * 0.5 * np.sqrt(ctc / (2.0 * (1.0 - s2)) / (1.0 + s1))
        sigma_y0 = sigma_z0 * cg
        grow = k * (dx - x0)
        s_sigma = np.sqrt((grow + sigma_y0) * (grow + sigma_z0) / (sigma_y0 * sigma_z0))
        far = delta0 + log_deflection(theta, c0, np.sqrt(m0), sigma_y0 * sigma_z0, k * k * m0,
                                      s_sigma) + offset
        return np.where(dx < 0.0, 0.0, np.where(dx <= x0, dx / x0 * delta0 + offset, far))


@twin(_t.crespo_hernandez)
def crespo_hernandez(axial_induction, ti_upstream, dx_over_d, constant, ai, initial, downstream):
    """Added turbulence intensity [-] (:func:`robustwf.wake.turbulence.crespo_hernandez`).

    Parameters
    ----------
    axial_induction, ti_upstream, dx_over_d
        Axial induction [-], upstream TI [-], distance downstream [D].
    constant, ai, initial, downstream
        The model's constant and exponents.
    """
    with np.errstate(all="ignore"):
        value = constant * axial_induction**ai * ti_upstream**initial * dx_over_d**downstream
        return np.where(dx_over_d <= 0.0, 0.0, value)


@twin(_t.combine_max)
def combine_max(ti, added, ambient):
    """``max(ti, sqrt(I0^2 + dI^2))`` [-] (:func:`robustwf.wake.turbulence.combine_max`).

    Parameters
    ----------
    ti, added, ambient
        The target's TI so far, the added TI and the ambient TI [-].
    """
    return np.maximum(ti, np.sqrt(ambient * ambient + added * added))


@twin(_t.combine_sum_of_squares)
def combine_sum_of_squares(ti, added, ambient):
    """``sqrt(ti^2 + dI^2)`` [-] (:func:`robustwf.wake.turbulence.combine_sum_of_squares`).

    Parameters
    ----------
    ti, added, ambient
        The target's TI so far, the added TI and the (unused) ambient TI [-].
    """
    return np.sqrt(ti * ti + added * added)


@twin(_c.add_square)
def add_square(total, deficit):
    """``total + v^2`` [m^2/s^2] (:func:`robustwf.wake.combination.add_square`).

    Parameters
    ----------
    total, deficit
        Sum of squared speed deficits so far [m^2/s^2] and one more deficit [m/s].
    """
    return total + deficit * deficit


@twin(_c.root_of_sum)
def root_of_sum(total):
    """``sqrt(total)`` [m/s] (:func:`robustwf.wake.combination.root_of_sum`).

    Parameters
    ----------
    total
        Sum of the squared speed deficits [m^2/s^2].
    """
    return np.sqrt(total)


def vortex_strengths(yaw_deg, ct, ai, u_rotor, u_inf, diameter, hub, shear, tsr, eps_gain):
    """Vortex strengths [m^2/s] and core [m] (:func:`robustwf.wake.gch.vortex_strengths`).

    Parameters
    ----------
    yaw_deg, ct, ai
        Yaw [deg], projected thrust coefficient [-], axial induction [-].
    u_rotor, u_inf
        Cubic mean rotor speed and mean free stream [m/s].
    diameter, hub, shear
        Rotor diameter and hub height [m], shear exponent [-].
    tsr, eps_gain
        Tip-speed ratio [-] and core radius over D [-].

    Returns
    -------
    tuple
        As the scalar function's.
    """
    g = math.pi / 8.0 * diameter * u_inf * ct
    top = g * ((hub + diameter / 2.0) / hub) ** shear
    bottom = -g * ((hub - diameter / 2.0) / hub) ** shear
    yr = np.radians(yaw_deg)
    sc = np.sin(yr) * np.cos(yr)
    rotation = 0.25 * 2.0 * math.pi * diameter * (ai - ai * ai) * u_rotor / tsr
    return sc * top, sc * bottom, rotation, top, bottom, eps_gain * diameter


def _vortex(gamma, yl, zc, eps, decay):
    """(v, w) of one vortex [m/s] (:func:`robustwf.wake.gch._vortex`)."""
    r2 = yl * yl + zc * zc
    q = r2 / (eps * eps)
    core = np.where(q > _CORE_EXACT_ONE, 1.0, 1.0 - np.exp(-np.minimum(q, _CORE_EXACT_ONE)))
    f = gamma / (2.0 * math.pi * r2) * core * decay
    return f * zc, -f * yl


@twin(_g.transverse_velocity)
def transverse_velocity(src, dx, dy, z, hub, diameter, u_inf, dudz):
    """Lateral and vertical velocity [m/s] (:func:`robustwf.wake.gch.transverse_velocity`).

    Parameters
    ----------
    src
        :func:`vortex_strengths` of the source.
    dx, dy, z
        Distance downstream, lateral offset from the source hub and height [m].
    hub, diameter
        Hub height and rotor diameter [m].
    u_inf, dudz
        Mean free stream [m/s] and free-stream shear at the point [1/s].
    """
    top, bottom, rotation, _, _, eps = src
    with np.errstate(all="ignore"):
        lm = _KAPPA * z / (1.0 + _KAPPA * z / (diameter / 8.0))
        nu = lm * lm * np.abs(dudz)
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
        v = v1 + v2 + v3 + v4 + v5 + v6
        upstream = dx < 0.0
        return np.where(upstream, 0.0, v), np.where(upstream | ~(w >= 0.0), 0.0, w)


@twin(_g.steering_velocity)
def steering_velocity(src, dy, z, hub, diameter):
    """Lateral velocities [m/s] for the secondary steering
    (:func:`robustwf.wake.gch.steering_velocity`).

    Parameters
    ----------
    src
        :func:`vortex_strengths` of the source.
    dy, z
        Lateral offset of the rotor point from the hub and its height [m].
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


@twin(_g.added_yaw)
def added_yaw(v_mean, v_top, v_bottom, v_core):
    """Secondary steering [deg] (:func:`robustwf.wake.gch.added_yaw`).

    Parameters
    ----------
    v_mean, v_top, v_bottom, v_core
        Rotor means of the lateral velocities [m/s].
    """
    val = np.clip(2.0 * (v_mean - v_core) / (v_top + v_bottom), -1.0, 1.0)
    return np.degrees(0.5 * np.arcsin(val))


def mixing_ti(u_rotor, ti, v_mean, w_mean):
    """Yaw-added turbulence [-] (:func:`robustwf.wake.gch.mixing_ti`).

    Parameters
    ----------
    u_rotor, ti
        Cubic mean rotor speed [m/s] and its TI [-].
    v_mean, w_mean
        Rotor means of the lateral and vertical velocities [m/s].
    """
    k = (u_rotor * ti) ** 2 / (2.0 / 3.0)
    u_term = np.sqrt(2.0 * k)
    k_total = 0.5 * (u_term**2 + v_mean**2 + w_mean**2)
    return np.sqrt((2.0 / 3.0) * k_total) / u_rotor - ti
