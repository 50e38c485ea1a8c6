"""A compiled parser for the numbers of a SOWFA request, exact where it answers at all.

:func:`parse_numbers` reads whitespace-separated decimal numbers from ASCII bytes into a
preallocated array in one compiled pass. It answers only where the result is provably the same
as Python's ``float`` (correctly rounded): at most 15 significant digits and a decimal exponent
within +-22, so that the value is one IEEE operation on two exact operands, ``M * 10**e`` or
``M / 10**-e`` (Clinger's fast path). For anything else (other characters, more digits, ``nan``,
``1_0``, too many or too few numbers) it returns -1 and the caller takes the pure-Python path,
which also produces the errors.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["parse_numbers"]

_POW10 = np.array([10.0**k for k in range(23)])


@numba.njit(cache=True, nogil=True)
def _is_space(c: int) -> bool:
    return c == 32 or (c >= 9 and c <= 13)


@numba.njit(cache=True, nogil=True)
def parse_numbers(buf: np.ndarray, out: np.ndarray) -> int:
    """Parse the numbers of ``buf`` into ``out``; their count, or -1 for "use the slow path".

    Parameters
    ----------
    buf
        The request text (before its NUL) as a ``uint8`` array.
    out
        Array to fill, ``float64``; its size is the number of numbers expected.

    Returns
    -------
    int
        How many numbers were read (all of ``buf``), or -1 if ``buf`` holds anything the fast
        path does not read exactly, or more numbers than ``out`` holds.
    """
    return _scan_numbers(buf, buf.size, out)


@numba.njit(cache=True, nogil=True)
def parse_request(buf: bytes, values: np.ndarray) -> float:
    """Parse a whole SOWFA request: the time, returned, and the values, written to ``values``.

    Parameters
    ----------
    buf
        The raw request (``bytes``): the text, a NUL and the padding; only the text is read.
    values
        ``float64`` array, C order, whose size is the number of values after the time.

    Returns
    -------
    float
        The time, or NaN where :func:`parse_numbers` would refuse the text (not exactly
        ``1 + values.size`` numbers it reads exactly): then ``values`` holds nothing useful
        and the caller takes the pure-Python path.
    """
    end = len(buf)
    for j in range(len(buf)):
        if buf[j] == 0:
            end = j
            break
    numbers = np.empty(1 + values.size)
    if _scan_numbers(buf, end, numbers) != numbers.size:
        return np.nan
    flat = values.reshape(values.size)
    flat[:] = numbers[1:]
    return numbers[0]


@numba.njit(cache=True, nogil=True)
def _scan_decimal(buf: np.ndarray, i: int, end: int) -> tuple[int, bool, int, int, bool]:
    """Read ``[+-]digits[.digits]`` from ``buf[i:end]``: the index after it, the sign, the
    significant digits as an integer, how many of them follow the dot, and whether it is a
    number the fast paths read exactly (at least one digit, at most 15 significant ones)."""
    negative = False
    c = buf[i]
    if c == 43 or c == 45:
        negative = c == 45
        i += 1
    mantissa = 0
    n_digits = 0
    n_fraction = 0
    seen_digit = False
    seen_dot = False
    while i < end:
        c = buf[i]
        if c >= 48 and c <= 57:
            seen_digit = True
            if mantissa == 0 and c == 48:
                if seen_dot:
                    n_fraction += 1
            else:
                if n_digits >= 15:
                    return i, negative, mantissa, n_fraction, False
                mantissa = mantissa * 10 + (c - 48)
                n_digits += 1
                if seen_dot:
                    n_fraction += 1
            i += 1
        elif c == 46 and not seen_dot:
            seen_dot = True
            i += 1
        else:
            break
    return i, negative, mantissa, n_fraction, seen_digit


@numba.njit(cache=True, nogil=True)
def _scan_numbers(buf: np.ndarray, n: int, out: np.ndarray) -> int:  # noqa: C901 - one scanner
    """:func:`parse_numbers` of ``buf[:n]``."""
    pow10 = _POW10
    cap = out.size
    i = 0
    k = 0
    while True:
        while i < n and _is_space(buf[i]):
            i += 1
        if i >= n:
            return k
        if k >= cap:
            return -1
        i, negative, mantissa, n_fraction, ok = _scan_decimal(buf, i, n)
        if not ok:
            return -1
        exponent = 0
        if i < n and (buf[i] == 101 or buf[i] == 69):
            i += 1
            exp_negative = False
            if i < n and (buf[i] == 43 or buf[i] == 45):
                exp_negative = buf[i] == 45
                i += 1
            n_exp = 0
            while i < n and buf[i] >= 48 and buf[i] <= 57:
                if n_exp < 5:
                    exponent = exponent * 10 + (buf[i] - 48)
                n_exp += 1
                i += 1
            if n_exp == 0 or n_exp >= 5:
                return -1
            if exp_negative:
                exponent = -exponent
        if i < n and not _is_space(buf[i]):
            return -1
        e10 = exponent - n_fraction
        if mantissa == 0:
            value = 0.0
        elif e10 >= 0 and e10 <= 22:
            value = float(mantissa) * pow10[e10]
        elif e10 < 0 and e10 >= -22:
            value = float(mantissa) / pow10[-e10]
        else:
            return -1
        out[k] = -value if negative else value
        k += 1


@numba.njit(cache=True, nogil=True)
def read_reply_floats(reply: np.ndarray, buf: np.ndarray, out: np.ndarray) -> int:  # noqa: C901
    """Copy ``reply`` into SOWFA's receive buffer ``buf`` and read ``out.size`` numbers from it.

    What SOWFA does with a reply: at most ``buf.size`` bytes are copied over the buffer (never
    cleared), the buffer is read as a C string (up to its first NUL), and ``out.size`` numbers
    are extracted as ``stringstream >> float`` does; each is rounded to ``float32`` (from the
    correctly rounded double, as ``numpy.float32(float(token))``).

    Parameters
    ----------
    reply
        The reply bytes, ``uint8``.
    buf
        The receive buffer, ``uint8``; updated in place.
    out
        Where the numbers go, ``float64``; its size is how many to read.

    Returns
    -------
    int
        ``out.size``, or -1 where the fast path does not read the text exactly as the stream
        would (a token other than plain ``[+-]digits[.digits]`` of at most 15 significant
        digits, a number followed by other than whitespace, too few numbers): the caller then
        reads the buffer (already updated) in Python, which also names the error.
    """
    n = min(reply.size, buf.size)
    buf[:n] = reply[:n]
    end = buf.size
    for j in range(buf.size):
        if buf[j] == 0:
            end = j
            break
    pow10 = _POW10
    i = 0
    for k in range(out.size):
        while i < end and _is_space(buf[i]):
            i += 1
        if i >= end:
            return -1
        i, negative, mantissa, n_fraction, ok = _scan_decimal(buf, i, end)
        if not ok or n_fraction > 22:
            return -1
        if i < end and not _is_space(buf[i]):
            return -1
        value = float(mantissa) / pow10[n_fraction]
        if negative:
            value = -value
        out[k] = np.float64(np.float32(value))
    return out.size
