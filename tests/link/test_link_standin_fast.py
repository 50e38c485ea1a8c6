"""The SOWFA stand-in's compiled request formatter and reply reader give what the Python does.

* ``format_request_text`` writes ``"%g"`` of ``float32`` of every number, byte for byte
  :func:`~robustwf.link.protocol.encode_request`'s text (ties, signs, both notations), and
  leaves the request buffer untouched where it hands over to Python;
* the stand-in's requests are byte for byte the plain Python construction (text, NUL, the run's
  buffer behind it), for numbers the compiled path formats and for ones it hands over;
* ``read_reply_floats`` reads what :func:`~robustwf.link.sowfa_standin.stream_extract_floats`
  reads from the never-cleared buffer, bit for bit, or hands over (the Python path then gives
  the same values or the same error).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robustwf.errors import ProtocolError
from robustwf.link import SowfaStandIn
from robustwf.link._fastformat import format_request_text
from robustwf.link._fastparse import read_reply_floats
from robustwf.link.protocol import MAX_MESSAGE_BYTES, encode_reply, encode_request
from robustwf.link.sowfa_standin import stream_extract_floats


def compiled_text(time_s: float, values: np.ndarray) -> bytes | None:
    values = np.ascontiguousarray(values, dtype=np.float64).ravel()
    scratch = np.empty(16 * (values.size + 1), np.uint8)
    out = np.full(16 * (values.size + 1) + 1, 7, np.uint8)
    n = format_request_text(float(time_s), values, scratch, out)
    if n < 0:
        assert (out == 7).all()  # left as it was
        return None
    assert out[n] == 0
    return out[:n].tobytes()


def float32_values(rng: np.random.Generator, n: int) -> np.ndarray:
    bits = rng.integers(0, 2**32, n, dtype=np.uint64).astype(np.uint32).view(np.float32)
    return bits[np.isfinite(bits)].astype(np.float64)


def test_compiled_request_text_equals_encode_request_on_many_numbers():
    rng = np.random.default_rng(7)
    special = [0.0, -0.0, 1.0, -1.0, 0.5, 20000.25, 20000.75, 1234565.0, 1234575.0, 999999.5,
               9999995.0, 99999.95, 0.0001, 0.00001, 0.000099999, 1e-17, 9.99999e26, 1e6,
               -1e6, 6417760.0, 3.0e5, 16777216.0, 16777217.0, 123456789.0, 0.1, 1.0 / 3.0]
    halves = (rng.integers(100000, 999999, 4000) + 0.5) * 10.0 ** rng.integers(-8, 20, 4000)
    dyadic = rng.integers(-(2**24), 2**24, 4000) / 2.0 ** rng.integers(0, 14, 4000)
    wide = rng.uniform(-1, 1, 4000) * 10.0 ** rng.uniform(-17, 27, 4000)
    plant = rng.uniform(1e4, 5e6, 4000)
    bits = float32_values(rng, 20000)
    handled = 0
    for values in (np.array(special), halves, dyadic, wide, plant, bits):
        for value in values:
            text = compiled_text(value, np.array([value]))
            expected = encode_request(value, [value]).encode("ascii")
            if text is None:
                a = abs(float(np.float32(value)))
                assert not (a == 0.0 or 1e-17 <= a < 1e27)  # only the documented hand-overs
            else:
                handled += 1
                assert text == expected, value
    assert handled > 25000


@settings(max_examples=300, deadline=None)
@given(st.floats(min_value=-1e9, max_value=1e9, allow_nan=False),
       st.lists(st.floats(min_value=-1e26, max_value=1e26, allow_nan=False), max_size=40))
def test_compiled_request_text_equals_encode_request(time_s, values):
    text = compiled_text(time_s, np.array(values))
    if text is not None:
        assert text == encode_request(time_s, np.array(values)).encode("ascii")


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 1e39, 1e30, 1e-30, 1e-40])
def test_compiled_request_text_hands_over_what_it_does_not_format(bad):
    assert compiled_text(1.0, np.array([1.0, bad])) is None


def python_request(time_s: float, values: np.ndarray, buffer: bytearray) -> bytes:
    """The stand-in's request built the plain way, in a copy of its send buffer."""
    text = encode_request(time_s, values).encode("ascii")
    buffer[: len(text)] = text
    buffer[len(text)] = 0
    return bytes(buffer)


@pytest.mark.parametrize("layout, n_turbines", [("2019", 9), ("2019", 100), ("2020", 7),
                                                ("2019+direction", 9)])
def test_standin_requests_are_the_python_bytes(layout, n_turbines):
    rng = np.random.default_rng(n_turbines)
    with SowfaStandIn("inproc://nowhere", n_turbines, layout, seed=4, compiled=True) as sowfa:
        shadow = bytearray(sowfa._send_buffer)
        n_in = sowfa.layout.n_inputs
        for k in range(60):
            values = rng.uniform(-1, 1, (n_turbines, n_in)) * 10.0 ** rng.uniform(-6, 8)
            if k % 7 == 3:
                values[k % n_turbines, 0] = [np.nan, np.inf, 1e-30, 0.0, -0.0][k % 5]
            time_s = 20000.0 + 0.25 * k
            assert sowfa.format_request(time_s, values) == python_request(time_s, values, shadow)
        # an integer time goes the Python way; the bytes are the same
        assert sowfa.format_request(3, values) == python_request(3, values, shadow)


def test_standin_refuses_a_request_too_long_for_its_buffer():
    from robustwf.errors import InputError

    with SowfaStandIn("inproc://nowhere", 3, request_bytes=30, compiled=True) as sowfa:
        before = bytes(sowfa._send_buffer)
        with pytest.raises(InputError, match="values_tm"):
            sowfa.format_request(20000.0, np.full((3, 3), 123456.0))
        assert bytes(sowfa._send_buffer) == before


def python_read(buffer: bytearray, reply: bytes, count: int) -> np.ndarray:
    n = min(len(reply), len(buffer))
    buffer[:n] = reply[:n]
    end = buffer.find(0)
    return stream_extract_floats(bytes(buffer if end < 0 else buffer[:end]), count)


REPLIES = [
    b"1.5 2.5 \x00",
    b"  -0.000000\t+3.25\n7. .5 \x00",
    b"1e3 2 \x00",  # an exponent: handed over
    b"1.5abc 2 \x00",  # a number glued to text: handed over
    b"1 2 3 4 5 6 7 8 \x00",  # more numbers than read: the rest ignored
    b"1 \x00",  # too few: the stale bytes behind the NUL do not count
    b"- 1 \x00",
    b"1234567890123456 2 \x00",  # 16 digits: handed over
    b"0.00000000000000000000000001 2 \x00",
    b"3.4028236e38 1 \x00",
    b"",
]


@pytest.mark.filterwarnings("ignore:overflow encountered in cast")
@pytest.mark.parametrize("reply", REPLIES)
def test_reply_reader_equals_the_stream_reading(reply):
    rng = np.random.default_rng(3)
    buf = bytearray(rng.integers(1, 256, 64, np.uint8))
    shadow = bytearray(buf)
    out = np.empty(2)
    n = read_reply_floats(np.frombuffer(reply, np.uint8), np.frombuffer(buf, np.uint8), out)
    try:
        expected = python_read(shadow, reply, 2)
    except ProtocolError:
        assert n == -1
        expected = None
    assert buf == shadow  # the buffer is updated the same way either way
    if n == 2:
        assert out.tobytes() == expected.tobytes()


def test_reply_reader_equals_the_stream_reading_on_replies():
    rng = np.random.default_rng(11)
    with SowfaStandIn("inproc://nowhere", 100, seed=1, compiled=True) as sowfa:
        shadow = bytearray(sowfa._recv_buffer)
        for k in range(200):
            n_t = int(rng.integers(1, 101))
            values = rng.uniform(-1, 1, (n_t, 2)) * 10.0 ** rng.uniform(-7, 6.9)
            reply = encode_reply(values)
            if k % 5 == 0:
                reply = reply[: int(rng.integers(0, len(reply)))]  # cut: stale bytes count
            out = np.empty(200)
            n = read_reply_floats(np.frombuffer(reply, np.uint8), sowfa._recv_view, out)
            try:
                expected = python_read(shadow, reply, 200)
            except ProtocolError:
                expected = None
            assert sowfa._recv_buffer == shadow
            if n >= 0:
                assert out.tobytes() == expected.tobytes()
            if n_t == 100 and k % 5:
                assert n == 200  # the everyday reply is read by the compiled path
                assert (sowfa.read_reply(reply).ravel() == expected).all()


def test_standin_exchange_round_trip_and_time(serve):
    server = serve(n_turbines=3)
    with SowfaStandIn(server.endpoint, 3, timeout_s=10.0, compiled=True) as sowfa:
        assert np.isnan(sowfa.last_round_trip_s)
        got = sowfa.exchange(20000.0, np.full((3, 3), 1e6))
        assert got.shape == (3, 2) and (got[:, 0] == 270.0).all()
        assert sowfa.last_round_trip_s > 0.0
        assert len(sowfa.last_reply) <= MAX_MESSAGE_BYTES


def test_compiled_and_python_standins_exchange_the_same(serve):
    from robustwf.link import LinkServer

    class Echo:
        """Yaw = the first power reading / 1e4 (so every reply differs)."""

        def initial_setpoints(self):
            from robustwf.link import Setpoints

            return Setpoints.uniform(4)

        def update(self, time_s, m):
            from robustwf.link import Setpoints

            return Setpoints(yaw_deg=m.generator_power_W / 1e4, pitch_deg=np.zeros(4))

    rng = np.random.default_rng(2)
    values = rng.uniform(1e3, 5e6, (30, 4, 3))
    seen = {}
    for compiled in (True, False):
        server: LinkServer = serve(Echo(), n_turbines=4, budget_s=5.0)
        requests, replies = [], []
        with SowfaStandIn(server.endpoint, 4, timeout_s=10.0, compiled=compiled) as sowfa:
            assert (sowfa._fast is not None) == compiled
            for k in range(30):
                replies.append(sowfa.exchange(100.0 + 0.5 * k, values[k]).tobytes())
                requests.append(bytes(sowfa._send_buffer))
            assert (sowfa._fast is not None) == compiled
        seen[compiled] = (requests, replies)
    assert seen[True] == seen[False]


def test_compiled_must_be_a_flag():
    from robustwf.errors import InputError

    with pytest.raises(InputError, match="compiled"):
        SowfaStandIn("inproc://nowhere", 3, compiled="yes")


def test_default_standin_takes_the_compiled_path_once_numba_runs():
    from robustwf.link.protocol import warm_up
    from robustwf.link.sowfa_standin import _numba_started

    warm_up()  # the server's compiled code: numba is running in this process
    assert _numba_started()
    with SowfaStandIn("inproc://nowhere", 3) as sowfa:
        sowfa.format_request(1.0, np.ones((3, 3)))
        assert sowfa._fast is not None
