"""Wake-centre deflection delta [m] behind a yawed rotor, as pure vectorised functions.

Inputs broadcast: source quantities shaped ``(S, 1, 1)`` (or ``(S, 1, P)``) against target
points shaped ``(S, T, P)``. ``dx`` is the downstream distance from the source [m]. Yaw is in
FLORIS's sign [deg]; a positive yaw deflects the wake towards -y.

References
----------
Bastankhah & Porte-Agel (2016), J. Fluid Mech. 806, 506-541, doi:10.1017/jfm.2016.595,
Eqs. 6.12 and 7.4; Doekemeijer et al. (2019), ACC, Eq. for delta_f; FLORIS v4.7
``floris/core/wake_deflection/gauss.py``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["initial_skew_angle", "log_deflection", "deflection_bastankhah2016", "deflection_floris"]

_E1 = 3.0 * np.exp(1.0 / 12.0)
_E2 = 3.0 * np.exp(1.0 / 3.0)


def initial_skew_angle(gamma: np.ndarray, ct: np.ndarray) -> np.ndarray:
    """Initial wake skew angle theta [rad]: ``0.3*gamma/cos(gamma)*(1 - sqrt(1 - Ct cos(gamma)))``.

    ``gamma`` [rad] is the deflecting angle (positive deflects towards +y), ``ct`` [-].
    """
    c = np.cos(gamma)
    return 0.3 * gamma / c * (1.0 - np.sqrt(1.0 - ct * c))


def log_deflection(theta, c0, ct_root, sig0_prod, k_prod, s_sigma):
    """The far-wake logarithmic term of B&PA 2016 Eq. 7.4 [m].

    ``theta/5.2 * E0 * sqrt(sig0_prod/k_prod) * ln[(1.6+r)(1.6 S - r) / ((1.6-r)(1.6 S + r))]``
    with ``E0 = C0^2 - 3 e^(1/12) C0 + 3 e^(1/3)``, ``r = ct_root`` (sqrt of Ct or of M0) and
    ``S = s_sigma = sqrt(sigma_y sigma_z / (sigma_y0 sigma_z0))``.
    """
    e0 = c0 * c0 - _E1 * c0 + _E2
    num = (1.6 + ct_root) * (1.6 * s_sigma - ct_root)
    den = (1.6 - ct_root) * (1.6 * s_sigma + ct_root)
    return theta / 5.2 * e0 * np.sqrt(sig0_prod / k_prod) * np.log(num / den)


def deflection_bastankhah2016(dx, x0, yaw_deg, ct, diameter, k, sigma_y, sigma_z, sigma_y0,
                              sigma_z0, ad, bd):
    """Wake-centre offset of the paper's model [m].

    ``delta = ad*D + bd*dx + tan(theta)*dx`` in the near wake (dx < x0) and
    ``ad*D + bd*dx + tan(theta)*x0 + log term`` beyond, with ``theta`` from
    :func:`initial_skew_angle` (paper Eq. for theta) and ``C0 = 1 - sqrt(1 - Ct)``.
    Zero upstream of the rotor (dx <= 0).

    Parameters
    ----------
    dx, x0 : downstream distance and near-wake length [m]
    yaw_deg : yaw [deg], FLORIS sign
    ct : thrust coefficient [-]; diameter D [m]; k : expansion rate [-]
    sigma_y, sigma_z, sigma_y0, sigma_z0 : wake widths at dx and at x0 [m]
    ad : offset [D]; bd : offset per metre [-]
    """
    gamma = -np.deg2rad(yaw_deg)
    theta = initial_skew_angle(gamma, ct)
    c0 = 1.0 - np.sqrt(1.0 - ct)
    s_sigma = np.sqrt(sigma_y * sigma_z / (sigma_y0 * sigma_z0))
    far = np.tan(theta) * x0 + log_deflection(
        theta, c0, np.sqrt(ct), sigma_y0 * sigma_z0, k * k * ct, np.maximum(s_sigma, 1.0)
    )
    delta = np.where(dx < x0, np.tan(theta) * dx, far) + ad * diameter + bd * dx
    return np.where(dx > 0.0, delta, 0.0)


def deflection_floris(dx, yaw_deg, ct, ti, diameter, alpha, beta, ka, kb, ad, bd):
    """Wake-centre offset of FLORIS v4.7's ``gauss`` deflection model [m].

    Reproduces FLORIS's code, including its own x0 and initial widths (which use
    ``Ct*cos(gamma)`` where the velocity model uses ``Ct``), a linear near-wake ramp and the
    offset ``ad + bd*dx`` (``ad`` in m). ``ct`` is FLORIS's projected thrust coefficient.
    """
    gamma = -np.deg2rad(yaw_deg)
    cg = np.cos(gamma)
    ctc = ct * cg
    s1 = np.sqrt(1.0 - ct)
    s2 = np.sqrt(1.0 - ctc)
    ur = ctc / (2.0 * (1.0 - s2))
    x0 = diameter * (cg * (1.0 + s2)) / (np.sqrt(2.0) * (4.0 * alpha * ti + 2.0 * beta * (1.0 - s1)))
    k = ka * ti + kb
    c0 = 1.0 - s1
    m0 = c0 * (2.0 - c0)
    sigma_z0 = diameter * 0.5 * np.sqrt(ur / (1.0 + s1))
    sigma_y0 = sigma_z0 * cg
    theta = 0.3 * gamma / cg * (1.0 - s2)
    delta0 = np.tan(theta) * x0
    beyond = np.maximum(dx - x0, 0.0)
    sigma_y = k * beyond + sigma_y0
    sigma_z = k * beyond + sigma_z0
    s_sigma = np.sqrt(sigma_y * sigma_z / (sigma_y0 * sigma_z0))
    offset = ad + bd * dx
    near = dx / x0 * delta0 + offset
    far = delta0 + log_deflection(theta, c0, np.sqrt(m0), sigma_y0 * sigma_z0, k * k * m0,
                                  s_sigma) + offset
    return np.where(dx > x0, far, np.where(dx >= 0.0, near, 0.0))
