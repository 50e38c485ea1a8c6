"""Wake-added turbulence (Crespo & Hernandez 1996) and its combination rules.

References
----------
Crespo & Hernandez (1996), J. Wind Eng. Ind. Aerodyn. 61, 71-85,
doi:10.1016/0167-6105(95)00033-X; Niayifar & Porte-Agel (2016), Energies 9, 741,
doi:10.3390/en9090741; FLORIS v4.7 ``wake_turbulence/crespo_hernandez.py`` and
``core/solver.py`` (overlap rule).
"""

from __future__ import annotations

import numpy as np

__all__ = ["crespo_hernandez", "combine_max", "combine_sum_of_squares"]


def crespo_hernandez(axial_induction, ti_upstream, dx_over_d, constant, ai, initial, downstream):
    """Added turbulence intensity [-] at ``dx_over_d`` rotor diameters downstream.

    ``dI = constant * a**ai * I**initial * (x/D)**downstream``, zero where ``dx_over_d <= 0``.
    FLORIS input-file constants 0.5, 0.8, 0.1, -0.32; FLORISSE_M 0.73, 0.8325, 0.0325, -0.32.
    """
    x = np.where(dx_over_d > 0.0, dx_over_d, 1.0)
    ti = constant * axial_induction**ai * ti_upstream**initial * x**downstream
    return np.where(dx_over_d > 0.0, ti, 0.0)


def combine_max(ambient_ti, added_ti_j):
    """Niayifar & Porte-Agel (2016): ``sqrt(I0^2 + max_j(dI_j)^2)`` over sources axis -1."""
    return np.sqrt(ambient_ti**2 + np.max(added_ti_j, axis=-1) ** 2)


def combine_sum_of_squares(ambient_ti, added_ti_j):
    """FLORISSE_M: ``sqrt(I0^2 + sum_j dI_j^2)`` over sources axis -1."""
    return np.sqrt(ambient_ti**2 + np.sum(added_ti_j**2, axis=-1))
