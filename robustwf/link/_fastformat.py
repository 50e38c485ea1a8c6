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
    return _round_sum(s, e)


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


# ---------------------------------------------------------------------------- requests: %g
# What SOWFA's stand-in writes per number: C++ ``float`` in the default stream format, i.e.
# ``"%g" % float32(v)``: 6 significant digits of the exact binary value, ties to even.
_POW10 = np.array([10.0**k for k in range(23)])
# Magnitudes whose six significant digits are found exactly here (else: the Python path).
_G_MIN = 1.0e-17
_G_MAX = 1.0e27


@numba.njit(cache=True, nogil=True)
def _two_product(a: float, b: float) -> tuple[float, float]:
    """``(p, e)`` with ``p + e == a * b`` exactly (Dekker; no overflow or underflow)."""
    p = a * b
    c = _SPLIT * a
    a_hi = c - (c - a)
    a_lo = a - a_hi
    c = _SPLIT * b
    b_hi = c - (c - b)
    b_lo = b - b_hi
    e = ((a_hi * b_hi - p) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo
    return p, e


@numba.njit(cache=True, nogil=True)
def _round_sum(s: float, e: float) -> int:
    """``round(s + e)`` of the exact sum, ties to even (``0 <= s < 2**52``, ``|e| <= ulp(s)``)."""
    f = math.floor(s)
    d = (s - f) - 0.5  # the fraction of s, minus one half (exact where it matters)
    q = np.int64(f)
    if d > -e:
        q += 1
    elif d == -e and q % 2 == 1:
        q += 1
    return q


@numba.njit(cache=True, nogil=True)
def _sign_of_difference(x: float, s: float, e: float) -> int:
    """The sign of ``x - (s + e)``, exactly (``x`` and ``s`` within a factor 2 of each other)."""
    d = x - s  # exact (Sterbenz) where the sign is in doubt
    if d > e:
        return 1
    if d < e:
        return -1
    return 0


@numba.njit(cache=True, nogil=True)
def _six_digits(a: float) -> tuple[int, int]:
    """``(q, x)``: ``a`` (``_G_MIN <= a < _G_MAX``) rounded to ``q * 10**(x - 5)`` exactly,
    ties to even, ``100000 <= q <= 999999``; ``(-1, 0)`` if not found."""
    x = np.int64(math.floor(math.log10(a)))
    for _ in range(3):
        k = 5 - x
        if k >= 0:
            if k > 22:
                return -1, 0
            s, e = _two_product(a, _POW10[k])
            q = _round_sum(s, e)
        else:
            if -k > 22:
                return -1, 0
            scale = _POW10[-k]
            q = np.int64(math.floor(a / scale + 0.5))  # within one of the exact rounding
            s, e = _two_product(float(2 * q + 1), scale)
            above = _sign_of_difference(2.0 * a, s, e)
            if above > 0 or (above == 0 and q % 2 == 1):
                q += 1
            else:
                s, e = _two_product(float(2 * q - 1), scale)
                below = _sign_of_difference(2.0 * a, s, e)
                if below < 0 or (below == 0 and q % 2 == 1):
                    q -= 1
        if q < 100000:
            x -= 1
        elif q >= 1000000:
            x += 1
        else:
            return q, x
    return -1, 0


@numba.njit(cache=True, nogil=True)
def _write_general6(v: float, out: np.ndarray, pos: int, digits: np.ndarray) -> int:
    """Write ``"%g" % v`` at ``out[pos:]``; the position after it, or -1 (not handled).

    ``digits`` is a work array of six ``uint8``."""
    if pos + 16 > out.size:
        return -1
    negative = v < 0.0 or (v == 0.0 and math.copysign(1.0, v) < 0.0)
    if negative:
        out[pos] = 45  # "-"
        pos += 1
    a = abs(v)
    if a == 0.0:
        out[pos] = 48
        return pos + 1
    if not (a >= _G_MIN and a < _G_MAX):
        return -1
    q, x = _six_digits(a)
    if q < 0:
        return -1
    for k in range(5, -1, -1):
        digits[k] = 48 + q % 10
        q //= 10
    nd = 6
    while nd > 1 and digits[nd - 1] == 48:
        nd -= 1
    if -4 <= x < 6:
        if x >= 0:
            for k in range(x + 1):
                out[pos] = digits[k]
                pos += 1
            if nd > x + 1:
                out[pos] = 46  # "."
                pos += 1
                for k in range(x + 1, nd):
                    out[pos] = digits[k]
                    pos += 1
        else:
            out[pos] = 48
            out[pos + 1] = 46
            pos += 2
            for _ in range(-x - 1):
                out[pos] = 48
                pos += 1
            for k in range(nd):
                out[pos] = digits[k]
                pos += 1
        return pos
    out[pos] = digits[0]
    pos += 1
    if nd > 1:
        out[pos] = 46
        pos += 1
        for k in range(1, nd):
            out[pos] = digits[k]
            pos += 1
    out[pos] = 101  # "e"
    out[pos + 1] = 45 if x < 0 else 43
    ax = abs(x)
    out[pos + 2] = 48 + ax // 10
    out[pos + 3] = 48 + ax % 10
    return pos + 4


@numba.njit(cache=True, nogil=True)
def format_request_text(time_s: float, values: np.ndarray, scratch: np.ndarray,
                        out: np.ndarray) -> int:
    """Write SOWFA's request text, ``"%g"`` of ``float32`` of every number, and a NUL into ``out``.

    The text is written into ``scratch`` first and copied into ``out`` only when every number
    was handled, so that ``out`` is left as it was otherwise.

    Parameters
    ----------
    time_s
        Simulation time [s], the first number.
    values
        The request values, ``float64``, 1-D (turbine-major).
    scratch
        ``uint8`` work buffer (16 bytes per number are enough).
    out
        ``uint8`` buffer the text and its NUL go to (the request buffer).

    Returns
    -------
    int
        Bytes of text written (the NUL follows), or -1 where a number is not handled here
        (zero, or a magnitude from 1e-17 to 1e27 after rounding to ``float32``, are; NaN, inf
        and the rest are not) or the text and NUL do not fit ``scratch`` or ``out``: the
        caller then formats in Python.
    """
    digits = np.empty(6, np.uint8)
    pos = _write_general6(np.float64(np.float32(time_s)), scratch, 0, digits)
    for i in range(values.size):
        if pos < 0 or pos >= scratch.size:
            return -1
        scratch[pos] = 32
        pos = _write_general6(np.float64(np.float32(values[i])), scratch, pos + 1, digits)
    if pos < 0 or pos >= out.size:
        return -1
    out[:pos] = scratch[:pos]
    out[pos] = 0
    return pos
