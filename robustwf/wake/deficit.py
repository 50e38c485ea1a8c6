"""Gaussian wake velocity deficit, as pure vectorised functions.

The deficit is the fraction ``1 - u/u_inf`` [-] of the local free-stream speed a single wake
removes. Source quantities broadcast as ``(S, 1, 1)`` or ``(S, 1, P)`` against target points
``(S, T, P)``; ``dx`` is the distance downstream of the source [m], ``dy = y - y_src - delta``
and ``dz = z - z_hub`` the offsets from the wake centre [m].

References
----------
Bastankhah & Porte-Agel (2016), J. Fluid Mech. 806, Eqs. 6.13 (near-wake potential core),
7.1-7.3 (far wake, x0); Doekemeijer et al. (2019), ACC, Eqs. for x0 and U/U_inf;
FLORIS v4.7 ``floris/core/wake_velocity/gauss.py`` (the ``floris-gauss`` formulation).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "near_wake_length_bastankhah2016",
    "near_wake_length_floris",
    "deficit_bastankhah2016",
    "deficit_floris",
]

_SQRT2 = np.sqrt(2.0)


def near_wake_length_bastankhah2016(diameter, yaw_deg, ct, ti, alpha, beta):
    """Length x0 [m] of the near wake (the paper's Eq.):
    ``x0/D = cos(gamma) (1 + sqrt(1-Ct)) / (sqrt(2) (alpha I + beta (1 - sqrt(1-Ct))))``."""
    s = np.sqrt(1.0 - ct)
    return diameter * np.cos(np.deg2rad(yaw_deg)) * (1.0 + s) / (
        _SQRT2 * (alpha * ti + beta * (1.0 - s))
    )


def near_wake_length_floris(diameter, yaw_deg, ct, ti, alpha, beta):
    """FLORIS v4.7's near-wake length [m]: as the paper's with ``4 alpha`` and ``2 beta``."""
    return near_wake_length_bastankhah2016(diameter, yaw_deg, ct, ti, 4.0 * alpha, 2.0 * beta)


def deficit_bastankhah2016(dx, dy, dz, x0, yaw_deg, ct, diameter, k):
    """Velocity deficit [-] of the paper's single-wake model.

    Far wake (dx >= x0): ``C exp(-dy^2/(2 sy^2) - dz^2/(2 sz^2))`` with
    ``C = 1 - sqrt(1 - Ct sy0 sz0/(sy sz))``, ``sy = sy0 + k (dx - x0)``,
    ``sz = sz0 + k (dx - x0)``, ``sy0 = D cos(gamma)/(2 sqrt 2)``, ``sz0 = D/(2 sqrt 2)``.

    Near wake (0 < dx < x0): the linearly converging potential core of B&PA 2016 Eq. 6.13. In
    the elliptic radius ``rho = sqrt((dy/(R cos gamma))^2 + (dz/R)^2)`` the core has radius
    ``1 - dx/x0``, holds the deficit ``C0 = 1 - sqrt(1 - Ct)`` (equal to C at x0, so the field is
    continuous), and is surrounded by a Gaussian shell of width ``sigma_0 dx/x0``.

    Returns
    -------
    deficit, sigma_y, sigma_z
        The deficit [-] and the far-wake widths [m] used by the deflection model.
    """
    gamma = np.deg2rad(yaw_deg)
    cg = np.cos(gamma)
    sigma_z0 = diameter / (2.0 * _SQRT2)
    sigma_y0 = sigma_z0 * cg
    beyond = np.maximum(dx - x0, 0.0)
    sigma_y = sigma_y0 + k * beyond
    sigma_z = sigma_z0 + k * beyond
    ratio = sigma_y0 * sigma_z0 / (sigma_y * sigma_z)
    c = 1.0 - np.sqrt(np.clip(1.0 - ct * ratio, 0.0, 1.0))
    far = c * np.exp(-0.5 * (dy * dy / (sigma_y * sigma_y) + dz * dz / (sigma_z * sigma_z)))
    radius = 0.5 * diameter
    rho = np.sqrt((dy / (radius * cg)) ** 2 + (dz / radius) ** 2)
    frac = np.clip(dx / x0, 1e-9, 1.0)
    shell = np.maximum(rho - (1.0 - frac), 0.0)
    near = (1.0 - np.sqrt(1.0 - ct)) * np.exp(-shell * shell / (frac * frac))
    deficit = np.where(dx >= x0, far, np.where(dx > 0.0, near, 0.0))
    return deficit, sigma_y, sigma_z


def deficit_floris(dx, dy, dz, yaw_deg, ct, ti, diameter, alpha, beta, ka, kb):
    """Velocity deficit [-] of FLORIS v4.7's ``gauss`` model, reproduced from its code.

    Differences from :func:`deficit_bastankhah2016`: ``4 alpha``/``2 beta`` in x0; no potential
    core: between the rotor (dx > 0.1 m) and x0 the widths ramp linearly from
    ``0.501 D sqrt(Ct/2)`` to ``sigma_0``; ``C = 1 - sqrt(1 - Ct cos(gamma) D^2/(8 sy sz))``
    everywhere; ``ct`` is FLORIS's projected thrust coefficient ``Ct(u) cos(gamma)``.
    ``dy`` already includes the deflection.
    """
    cg = np.cos(np.deg2rad(yaw_deg))
    s = np.sqrt(1.0 - ct)
    ur = ct / (2.0 * (1.0 - s))
    sigma_z0 = diameter * 0.5 * np.sqrt(ur / (1.0 + s))
    sigma_y0 = sigma_z0 * cg
    x0 = near_wake_length_floris(diameter, yaw_deg, ct, ti, alpha, beta)
    k = ka * ti + kb
    near = (dx > 0.1) & (dx < x0)
    ramp_up = np.clip(dx / x0, 0.0, 1.0)
    sigma_rotor = 0.501 * diameter * np.sqrt(ct / 2.0)
    beyond = np.maximum(dx - x0, 0.0)
    sigma_y = np.where(near, (1.0 - ramp_up) * sigma_rotor + ramp_up * sigma_y0, k * beyond + sigma_y0)
    sigma_z = np.where(near, (1.0 - ramp_up) * sigma_rotor + ramp_up * sigma_z0, k * beyond + sigma_z0)
    d = np.clip(1.0 - ct * cg / (8.0 * sigma_y * sigma_z / (diameter * diameter)), 0.0, 1.0)
    c = 1.0 - np.sqrt(d)
    r2 = dy * dy / (2.0 * sigma_y * sigma_y) + dz * dz / (2.0 * sigma_z * sigma_z)
    return np.where(near | (dx >= x0), c * np.exp(-r2), 0.0)
