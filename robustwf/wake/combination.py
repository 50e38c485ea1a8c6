"""Combination of the velocity deficits of several wakes.

Katic et al. (1986): the root sum of squares of the speed deficits ``v_i = deficit_i u_initial``
[m/s]. Written once for scalars and compiled as NumPy ufuncs and kernel functions
(:mod:`robustwf.wake._jit`): the kernels accumulate with :func:`add_square` and finish with
:func:`root_of_sum`.

References
----------
Katic, Hojstrup & Jensen (1986), A simple model for cluster efficiency, EWEC'86.
"""

from __future__ import annotations

import math

from robustwf.wake._jit import elementwise

__all__ = ["add_square", "root_of_sum"]


@elementwise
def add_square(total, deficit):
    """The running sum after one more wake: ``total + v^2`` [m^2/s^2].

    Parameters
    ----------
    total
        Sum of the squared speed deficits so far [m^2/s^2].
    deficit
        The new wake's speed deficit v [m/s].
    """
    return total + deficit * deficit


@elementwise
def root_of_sum(total):
    """The combined speed deficit ``sqrt(total)`` [m/s].

    Parameters
    ----------
    total
        Sum of the squared speed deficits [m^2/s^2].
    """
    return math.sqrt(total)
