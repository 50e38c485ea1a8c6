"""A compiled ``"%.6f"`` formatter for SOWFA replies, byte for byte what Python's ``%`` writes.

:func:`format_fixed6` writes ``"%.6f " % v`` for every value of a float array into a byte
buffer in one compiled pass. Python (like C's ``printf``) prints the **exact** binary value
rounded to 6 decimals, ties to even. Here that rounding is exact too: for ``|v| < 1e7`` the
product ``v * 10**6`` is split into two doubles whose sum is exactly the product (Veltkamp's
split of ``v`` into two 26-bit halves, each times the 14-bit ``10**6`` exact), and the rounding
decision compares exact quantities only. Values of magnitude ``1e7`` or more, NaN and inf
are not formatted (the function returns -1 and :func:`~robustwf.link.protocol.encode_reply`
raises its usual error).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["format_fixed6"]

_SPLIT = 134217729.0  # 2**27 + 1
_MAX_ABS = 1.0e7


@numba.njit(cache=True, nogil=True)
def _rounded_millionths(a: float) -> int:
    """``round(a * 10**6)`` of the exact value ``a`` (``0 <= a < 1e7``), ties to even."""
    c = _SPLIT * a
    hi = c - (c - a)
    lo = a - hi
    p1 = hi * 1.0e6  # exact: 26 bits times 14 bits
    p2 = lo * 1.0e6  # exact: 27 bits times 14 bits
    s = p1 + p2  # the exact product is s + e (Knuth's two-sum)
    bb = s - p1
    e = (p1 - (s - bb)) + (p2 - bb)
    f = math.floor(s)
    d = (s - f) - 0.5  # the fraction of s, minus one half (exact where it matters)
    q = np.int64(f)
    if d > -e:
        q += 1
    elif d == -e and q % 2 == 1:
        q += 1
    return q


@numba.njit(cache=True, nogil=True)
def format_fixed6(values: np.ndarray, out: np.ndarray) -> int:
    """Write ``"%.6f " % v`` of every value into ``out``; the bytes written, or -1.

    Parameters
    ----------
    values
        The numbers, ``float64``, 1-D.
    out
        ``uint8`` buffer; 17 bytes per value are enough (``"-10000000.000000 "``: a value
        just below 1e7 in magnitude rounds up to eight digits).

    Returns
    -------
    int
        Bytes written (the last is the space after the last number), or -1 if a value is not
        finite or not below 1e7 in magnitude, or ``out`` is too small.
    """
    pos = 0
    digits = np.empty(8, np.uint8)
    for i in range(values.size):
        v = values[i]
        if not abs(v) < _MAX_ABS:
            return -1
        if pos + 17 > out.size:
            return -1
        if v < 0.0 or (v == 0.0 and math.copysign(1.0, v) < 0.0):
            out[pos] = 45  # "-"
            pos += 1
        q = _rounded_millionths(abs(v))
        whole = q // 1000000
        frac = q - whole * 1000000
        n = 0
        while True:
            digits[n] = 48 + whole % 10
            whole //= 10
            n += 1
            if whole == 0:
                break
        for k in range(n - 1, -1, -1):
            out[pos] = digits[k]
            pos += 1
        out[pos] = 46  # "."
        for k in range(5, -1, -1):
            out[pos + 1 + k] = 48 + frac % 10
            frac //= 10
        out[pos + 7] = 32  # " "
        pos += 8
    return pos
