"""The compiled request parser gives float()'s values exactly, or hands over to the slow path."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robustwf.link._fastparse import parse_numbers
from robustwf.link.protocol import RequestError, _decode_slowly, decode_request, get_layout


def fast(text: bytes, count: int) -> tuple[int, np.ndarray]:
    out = np.full(count, np.nan)
    return parse_numbers(np.frombuffer(text, np.uint8), out), out


def slow_values(text: bytes) -> list[float]:
    return [float(tok) for tok in text.decode().split()]


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.floats(allow_nan=False, allow_infinity=False, width=32).map(float),
        min_size=1,
        max_size=40,
    ),
    st.sampled_from(["%g", "%.6g", "%.9g", "%.15g", "%.17g", "%.6e", "%f", "%r"]),
)
def test_fast_values_equal_float_bit_for_bit(values, fmt):
    text = " ".join((fmt % v) if fmt != "%r" else repr(v) for v in values).encode()
    k, out = fast(text, len(values))
    if k == -1:
        return  # outside the fast path: the slow path decides
    assert k == len(values)
    expected = np.array(slow_values(text))
    assert np.array_equal(out.view(np.int64), expected.view(np.int64))


@settings(max_examples=500, deadline=None)
@given(st.text(alphabet="0123456789+-.eE_ \t\n\x0b\x0c\r\x1cxn", max_size=60))
def test_fast_path_accepts_only_what_float_reads_the_same(text):
    raw = text.encode()
    k, out = fast(raw, 64)
    if k == -1:
        return
    tokens = text.split()
    assert k == len(tokens)
    expected = np.array([float(tok) for tok in tokens])  # would raise if fast was too lenient
    assert np.array_equal(out[:k].view(np.int64), expected.view(np.int64))


@pytest.mark.parametrize(
    "text",
    [b"1e", b".", b"+", b"1.2.3", b"e5", b"1e5.5", b"--1", b"1_000", b"nan", b"inf",
     b"1234567890123456", b"1e23456", b"1\x1c2", b"1e-400", b"\xff"],
)
def test_fast_path_hands_over(text):
    assert fast(text, 8)[0] == -1


def test_decode_is_the_same_either_way():
    lay = get_layout("2019")
    rng = np.random.default_rng(7)
    values = rng.uniform(-1e7, 1e7, 1 + 9 * 3).astype(np.float32)
    text = " ".join("%g" % v for v in values).encode()
    t_fast, v_fast = decode_request(text + b"\x00garbage 1 2 3", lay, 9)
    t_slow, v_slow = _decode_slowly(text, lay, 9)
    assert t_fast == t_slow and np.array_equal(v_fast, v_slow)
    with pytest.raises(RequestError):
        decode_request(text + b" 5", lay, 9)
