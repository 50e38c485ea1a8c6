"""Gaussian wake velocity deficit.

Each function is written once for scalars and compiled twice (see :mod:`robustwf.wake._jit`):
from Python it is a NumPy ufunc that broadcasts; ``fn.scalar`` is the kernel version. The
deficit is the fraction ``1 - u/u_inf`` [-] of the local free-stream speed one wake removes.
``dx`` is the distance downstream of the source [m]; ``dy`` and ``dz`` the lateral and vertical
offsets from the (deflected) wake centre [m].

References
----------
Bastankhah & Porte-Agel (2016), J. Fluid Mech. 806, Eqs. 6.13 (near-wake potential core),
7.1-7.3 (far wake, x0); Doekemeijer et al. (2019), ACC, Eqs. for x0 and U/U_inf;
FLORIS v4.7 ``floris/core/wake_velocity/gauss.py`` (the ``floris-gauss`` formulation).
"""

from __future__ import annotations

import math

from robustwf.wake._jit import elementwise, inline

__all__ = [
    "near_wake_length_bastankhah2016",
    "near_wake_length_floris",
    "deficit_bastankhah2016",
    "wake_overlap_fraction",
    "wake_radius_bastankhah2016",
    "deficit_floris",
    "floris_deficit_from_terms",
    "floris_source_terms",
]

_SQRT2 = math.sqrt(2.0)


#: beyond this argument [-] ``exp(-x)`` is 0.0 exactly in double precision (below half the
#: smallest subnormal, ``exp(-745.1332) = 2**-1075``), so a Gaussian deficit that far outside
#: its wake is returned as 0.0 without calling ``exp`` (whose underflow path is slow): same bits
_EXP_EXACT_ZERO = 745.2


@elementwise
def near_wake_length_bastankhah2016(diameter, yaw_deg, ct, ti, alpha, beta):
    """Near-wake length x0 [m] (the paper's Eq.).

    ``x0/D = cos(gamma) (1 + sqrt(1-Ct)) / (sqrt(2) (alpha I + beta (1 - sqrt(1-Ct))))``.

    Parameters
    ----------
    diameter
        Rotor diameter D [m].
    yaw_deg
        Yaw misalignment gamma [deg].
    ct
        Thrust coefficient Ct in the wake [-] (see :mod:`robustwf.wake.models` for what each
        formulation passes).
    ti
        Turbulence intensity I at the rotor [-].
    alpha, beta
        Near-wake parameters [-].
    """
    s = math.sqrt(1.0 - ct)
    return (
        diameter
        * math.cos(math.radians(yaw_deg))
        * (1.0 + s)
        / (_SQRT2 * (alpha * ti + beta * (1.0 - s)))
    )


@elementwise
def near_wake_length_floris(diameter, yaw_deg, ct, ti, alpha, beta):
    """FLORIS v4.7's near-wake length [m]: the paper's form with ``4 alpha`` and ``2 beta``.

    Parameters
    ----------
    diameter, yaw_deg, ct, ti, alpha, beta
        As for :func:`near_wake_length_bastankhah2016`.
    """
    return near_wake_length_bastankhah2016(diameter, yaw_deg, ct, ti, 4.0 * alpha, 2.0 * beta)


@elementwise
def deficit_bastankhah2016(dx, dy, dz, x0, yaw_deg, ct, diameter, k):
    """Velocity deficit [-] of the paper's single-wake model.

    Far wake (dx >= x0): ``C exp(-dy^2/(2 sy^2) - dz^2/(2 sz^2))`` with
    ``C = 1 - sqrt(1 - Ct sy0 sz0/(sy sz))``, ``sy = sy0 + k (dx - x0)``,
    ``sz = sz0 + k (dx - x0)``, ``sy0 = D cos(gamma)/(2 sqrt 2)``, ``sz0 = D/(2 sqrt 2)``.

    Near wake (0 < dx < x0): the linearly converging potential core of B&PA 2016 Eq. 6.13. In
    the elliptic radius ``rho = sqrt((dy/(R cos gamma))^2 + (dz/R)^2)`` the core has radius
    ``1 - dx/x0`` and holds the deficit ``C0 = 1 - sqrt(1 - Ct)`` (equal to C at x0, so the
    field is continuous); around it a Gaussian shell of width ``sigma_0 dx/x0``.

    Parameters
    ----------
    dx
        Distance downstream of the source [m]; the deficit is zero for ``dx <= 0``.
    dy, dz
        Lateral and vertical offsets from the deflected wake centre [m].
    x0
        Near-wake length [m] (:func:`near_wake_length_bastankhah2016`).
    yaw_deg
        Yaw misalignment gamma of the source [deg].
    ct
        Thrust coefficient Ct of the source [-].
    diameter
        Rotor diameter D [m].
    k
        Wake expansion rate [-].
    """
    if dx <= 0.0:
        return 0.0
    cg = math.cos(math.radians(yaw_deg))
    if dx >= x0:
        sigma_z0 = diameter / (2.0 * _SQRT2)
        sigma_y0 = sigma_z0 * cg
        grow = k * (dx - x0)
        sigma_y = sigma_y0 + grow
        sigma_z = sigma_z0 + grow
        r2 = 0.5 * (dy * dy / (sigma_y * sigma_y) + dz * dz / (sigma_z * sigma_z))
        if r2 > _EXP_EXACT_ZERO:
            return 0.0
        c = 1.0 - math.sqrt(max(1.0 - ct * sigma_y0 * sigma_z0 / (sigma_y * sigma_z), 0.0))
        return c * math.exp(-r2)
    radius = 0.5 * diameter
    rho = math.sqrt((dy / (radius * cg)) ** 2 + (dz / radius) ** 2)
    frac = max(dx / x0, 1e-9)
    shell = max(rho - (1.0 - frac), 0.0)
    return (1.0 - math.sqrt(1.0 - ct)) * math.exp(-shell * shell / (frac * frac))


@elementwise
def wake_overlap_fraction(distance, rotor_radius, wake_radius):
    """Fraction [-] of a rotor disk inside a circular wake.

    The area of the intersection of the two circles over the rotor area. Continuous in every
    argument, so the added turbulence it weights (Niayifar & Porte-Agel 2016, wake boundary at
    2 sigma) has no jumps for an optimiser to stall on.

    Parameters
    ----------
    distance
        Distance of the wake centre from the hub [m].
    rotor_radius
        Radius of the rotor [m].
    wake_radius
        Radius of the wake [m] (:func:`wake_radius_bastankhah2016`).
    """
    d = abs(distance)
    r1, r2 = rotor_radius, wake_radius
    if d >= r1 + r2:
        return 0.0
    if d <= abs(r1 - r2):
        return min(r1, r2) ** 2 / (r1 * r1)
    c1 = min(max((d * d + r1 * r1 - r2 * r2) / (2.0 * d * r1), -1.0), 1.0)
    c2 = min(max((d * d + r2 * r2 - r1 * r1) / (2.0 * d * r2), -1.0), 1.0)
    kite = (-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2)
    area = r1 * r1 * math.acos(c1) + r2 * r2 * math.acos(c2) - 0.5 * math.sqrt(max(kite, 0.0))
    return min(area / (math.pi * r1 * r1), 1.0)  # rounding may exceed 1 for concentric circles


@elementwise
def wake_radius_bastankhah2016(dx, x0, yaw_deg, diameter, k):
    """Radius [m] of the paper's wake boundary, two standard deviations.

    ``2 sqrt(sigma_y sigma_z)``, with the widths frozen at their x0 values in the near wake.

    Parameters
    ----------
    dx
        Distance downstream of the source [m].
    x0
        Near-wake length [m].
    yaw_deg
        Yaw misalignment gamma of the source [deg].
    diameter
        Rotor diameter D [m].
    k
        Wake expansion rate [-].
    """
    grow = k * max(dx - x0, 0.0)
    sigma_z = diameter / (2.0 * _SQRT2) + grow
    sigma_y = diameter / (2.0 * _SQRT2) * math.cos(math.radians(yaw_deg)) + grow
    return 2.0 * math.sqrt(sigma_y * sigma_z)


@elementwise
def deficit_floris(dx, dy, dz, yaw_deg, ct, ti, diameter, alpha, beta, ka, kb):
    """Velocity deficit [-] of FLORIS v4.7's ``gauss`` model, reproduced from its code.

    Differences from :func:`deficit_bastankhah2016`: ``4 alpha``/``2 beta`` in x0; no potential
    core: between the rotor (dx > 0.1 m) and x0 the widths ramp linearly from
    ``0.501 D sqrt(Ct/2)`` to ``sigma_0``; ``C = 1 - sqrt(1 - Ct cos(gamma) D^2/(8 sy sz))``
    everywhere; ``ct`` is FLORIS's projected thrust coefficient ``Ct(u) cos(gamma)``.

    Parameters
    ----------
    dx
        Distance downstream of the source [m]; the deficit is zero for ``dx <= 0.1``.
    dy, dz
        Lateral and vertical offsets from the deflected wake centre [m].
    yaw_deg
        Yaw misalignment gamma of the source [deg].
    ct
        Projected thrust coefficient of the source [-].
    ti
        Turbulence intensity at the source [-].
    diameter
        Rotor diameter D [m].
    alpha, beta
        Near-wake parameters [-].
    ka, kb
        Wake expansion ``k = ka I + kb`` [-].
    """
    if dx <= 0.1:
        return 0.0
    return floris_deficit_from_terms(
        dx, dy, dz, ct, floris_source_terms(diameter, yaw_deg, ct, ti, alpha, beta, ka, kb),
        diameter)


@inline
def floris_source_terms(diameter, yaw_deg, ct, ti, alpha, beta, ka, kb):
    """The source's part of :func:`deficit_floris`, the same at every point of its wake.

    The wake sweeps compute it once per source (``floris-gauss``'s ``source`` piece).

    Parameters
    ----------
    diameter
        Rotor diameter D [m].
    yaw_deg
        Yaw misalignment gamma of the source [deg].
    ct
        Projected thrust coefficient of the source [-].
    ti
        Turbulence intensity at the source [-].
    alpha, beta
        Near-wake parameters [-].
    ka, kb
        Wake expansion ``k = ka I + kb`` [-].

    Returns
    -------
    tuple
        ``(cos(gamma) [-], sigma_y0 [m], sigma_z0 [m], x0 [m], the rotor width
        0.501 D sqrt(Ct/2) [m], k [-])``.
    """
    cg = math.cos(math.radians(yaw_deg))
    s = math.sqrt(1.0 - ct)
    sigma_z0 = diameter * 0.5 * math.sqrt(ct / (2.0 * (1.0 - s)) / (1.0 + s))
    x0 = near_wake_length_floris(diameter, yaw_deg, ct, ti, alpha, beta)
    return (cg, sigma_z0 * cg, sigma_z0, x0, 0.501 * diameter * math.sqrt(ct / 2.0),
            ka * ti + kb)


@inline
def floris_deficit_from_terms(dx, dy, dz, ct, terms, diameter):
    """:func:`deficit_floris` at ``dx > 0.1`` m from its source's :func:`floris_source_terms`
    (the same arithmetic, so the same bits).

    Parameters
    ----------
    dx
        Distance downstream of the source [m], above 0.1.
    dy, dz
        Lateral and vertical offsets from the deflected wake centre [m].
    ct
        Projected thrust coefficient of the source [-].
    terms
        The source's :func:`floris_source_terms`.
    diameter
        Rotor diameter D [m].
    """
    cg, sigma_y0, sigma_z0, x0, sigma_rotor, k = terms
    if dx < x0:
        up = dx / x0
        sigma_y = (1.0 - up) * sigma_rotor + up * sigma_y0
        sigma_z = (1.0 - up) * sigma_rotor + up * sigma_z0
    else:
        sigma_y = k * (dx - x0) + sigma_y0
        sigma_z = k * (dx - x0) + sigma_z0
    r2 = dy * dy / (2.0 * sigma_y * sigma_y) + dz * dz / (2.0 * sigma_z * sigma_z)
    if r2 > _EXP_EXACT_ZERO:
        return 0.0
    d = min(max(1.0 - ct * cg / (8.0 * sigma_y * sigma_z / (diameter * diameter)), 0.0), 1.0)
    return (1.0 - math.sqrt(d)) * math.exp(-r2)
