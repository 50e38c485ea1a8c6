"""Compilation helper: physics is written once, as scalar functions, and compiled once.

:func:`elementwise` turns a scalar function into a NumPy ufunc with numba (cached on disk). From
Python it accepts scalars and broadcast arrays; the compiled solver kernels call the same ufunc
with scalars, which numba inlines.
"""

from __future__ import annotations

from typing import Callable

import numba

__all__ = ["elementwise"]


def elementwise(fn: Callable) -> Callable:
    """A broadcasting ufunc of the scalar function ``fn``, callable from numba kernels too."""
    return numba.vectorize(cache=True)(fn)
