"""Wire format: layouts, request decoding, reply encoding, SOWFA's way of reading replies."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robustwf.errors import ConfigError, InputError, ProtocolError
from robustwf.link.protocol import (
    LAYOUTS,
    MAX_MESSAGE_BYTES,
    FieldLayout,
    RejectReason,
    RequestError,
    decode_request,
    encode_reply,
    encode_request,
    max_reply_bytes,
)
from robustwf.link.sowfa_standin import SowfaStandIn, stream_extract_floats


def sowfa_bytes(text: str, size: int = MAX_MESSAGE_BYTES, garbage: bytes = b"7 1e5 xyz") -> bytes:
    """``text``, a NUL, then ``garbage`` repeated up to ``size`` bytes, as SOWFA pads."""
    raw = text.encode() + b"\x00"
    tail = (garbage * (size // max(1, len(garbage)) + 1))[: size - len(raw)]
    return raw + tail


# ---------------------------------------------------------------- layouts
def test_registered_layouts_have_the_documented_sizes():
    assert (LAYOUTS["2019"].n_inputs, LAYOUTS["2019"].n_outputs) == (3, 2)
    assert (LAYOUTS["2020"].n_inputs, LAYOUTS["2020"].n_outputs) == (8, 3)
    assert LAYOUTS["2019"].outputs == ("yaw_compass_deg", "pitch_deg")
    assert LAYOUTS["2020"].outputs == ("generator_torque_Nm", "yaw_compass_deg", "pitch_deg")
    assert LAYOUTS["2019"].unit_of("generator_power_W") == "W"


def test_user_layout_from_mapping():
    layout = FieldLayout.from_mapping(
        {"name": "mine", "inputs": ["power_W", "wind_speed_m_s"], "outputs": ["yaw_compass_deg"]}
    )
    assert layout.inputs == ("power_W", "wind_speed_m_s")
    assert layout.n_outputs == 1
    assert layout.unit_of("power_W") == ""


@pytest.mark.parametrize(
    "mapping",
    [
        {"name": "x", "inputs": ["a"], "outputs": ["yaw_compass_deg"], "colour": "red"},
        {"name": "x", "inputs": ["a"]},
        {"name": "x", "inputs": "a", "outputs": ["pitch_deg"]},
        {"name": "x", "inputs": ["a"], "outputs": ["thrust"]},
        {"name": "x", "inputs": ["a", "a"], "outputs": ["pitch_deg"]},
        {"name": "x", "inputs": ["not an identifier"], "outputs": ["pitch_deg"]},
        {"name": "x", "inputs": ["time_s"], "outputs": ["pitch_deg"]},
        {"name": "x", "inputs": ["a"], "outputs": ["pitch_deg", "pitch_deg"]},
        {"name": "x", "inputs": ["a"], "outputs": ["pitch_deg"], "input_units": ["W", "m"]},
        {"name": "", "inputs": ["a"], "outputs": ["pitch_deg"]},
    ],
)
def test_bad_user_layouts_are_rejected_with_the_field_named(mapping):
    with pytest.raises(ConfigError) as info:
        FieldLayout.from_mapping(mapping)
    assert info.value.field.startswith("layout")


# ---------------------------------------------------------------- decoding
def test_decode_2019_request_as_sowfa_sends_it():
    text = "20000.2 " + " ".join(["6.41776e+06 1.5e+06 250000"] * 9)
    time_s, values = decode_request(sowfa_bytes(text), "2019", 9)
    assert time_s == pytest.approx(20000.2)
    assert values.shape == (9, 3)
    np.testing.assert_allclose(values[:, 0], 6.41776e6)
    np.testing.assert_allclose(values[:, 2], 2.5e5)


def test_decode_2020_request():
    row = [1.2e6, 1.1, 45.0, 3e5, 2e6, 4.0e4, 0.0, 0.5]
    text = encode_request(100.5, np.array([row, row]))
    time_s, values = decode_request(sowfa_bytes(text), LAYOUTS["2020"], 2)
    assert time_s == 100.5
    np.testing.assert_allclose(values[1], np.float32(row), rtol=1e-6)


def test_decode_without_nul_and_with_exotic_but_valid_numbers():
    buf = b"  1E+01\t-2.5e-3 +.5 3. \n"
    layout = FieldLayout(name="t", inputs=("a",), outputs=("pitch_deg",))
    time_s, values = decode_request(buf, layout, 3)
    assert time_s == 10.0
    np.testing.assert_allclose(values[:, 0], [-2.5e-3, 0.5, 3.0])


def test_garbage_after_the_nul_is_ignored_whatever_it_holds():
    text = encode_request(1.0, np.ones((2, 3)))
    for garbage in (b"\xff\xfe\x00 9 9 9", b"1 2 3 4 5 6 7", b"nan inf", b"\x00" * 5):
        decoded = decode_request(sowfa_bytes(text, garbage=garbage), "2019", 2)
        assert decoded[0] == 1.0


@pytest.mark.parametrize(
    ("payload", "reason", "field"),
    [
        (b"1 2 3", RejectReason.WRONG_COUNT, "request"),
        (b"1 2 3 4 5 6 7 8", RejectReason.WRONG_COUNT, "request"),
        (b"1 2 3 abc 5 6 7", RejectReason.NOT_A_NUMBER, "request"),
        (b"1 2 3 4,0 5 6 7", RejectReason.NOT_A_NUMBER, "request"),
        (b"1 2 3 1_000 5 6 7", RejectReason.NOT_A_NUMBER, "request"),
        (b"1 2 3 0x10 5 6 7", RejectReason.NOT_A_NUMBER, "request"),
        (b"nan 2 3 4 5 6 7", RejectReason.NOT_FINITE, "time"),
        (b"1 2 3 4 5 inf 7", RejectReason.NOT_FINITE, "rotor_torque_per_rho[turbine 1]"),
        (b"1 2 3 4 5 6 -nan", RejectReason.NOT_FINITE, "rotor_thrust_per_rho[turbine 1]"),
        (b"", RejectReason.NOT_TEXT, "request"),
        (b"\x00 1 2 3 4 5 6 7", RejectReason.NOT_TEXT, "request"),
        (b"   \n ", RejectReason.NOT_TEXT, "request"),
        (b"1 2 3 \xe9 5 6 7", RejectReason.NOT_TEXT, "request"),
        (b"1 2 3 4 5 6 7" + b" " * MAX_MESSAGE_BYTES, RejectReason.OVERSIZE, "request"),
    ],
)
def test_malformed_requests_raise_protocol_errors_naming_the_problem(payload, reason, field):
    with pytest.raises(RequestError) as info:
        decode_request(payload, "2019", 2)
    err = info.value
    assert isinstance(err, ProtocolError)
    assert err.reason is reason
    assert err.field == field
    assert err.expected
    assert str(err).startswith(field)


def test_wrong_count_error_states_expected_and_received_counts():
    with pytest.raises(RequestError) as info:
        decode_request(b"1 2 3", "2019", 9)
    assert "28 numbers" in info.value.expected
    assert info.value.received == 3


def test_decode_rejects_bad_arguments():
    with pytest.raises(InputError):
        decode_request(b"1 2 3 4", "2019", 0)
    with pytest.raises(InputError):
        decode_request(b"1 2 3 4", "2021", 1)


# ---------------------------------------------------------------- encoding
def test_encode_reply_is_turbine_major_and_terminated():
    reply = encode_reply(np.array([[250.0, 0.0], [270.0, 1.25]]))
    assert reply == b"250.000000 0.000000 270.000000 1.250000 \x00"


def test_encode_reply_refuses_non_finite_huge_and_oversize():
    with pytest.raises(ProtocolError):
        encode_reply([1.0, np.nan])
    with pytest.raises(ProtocolError):
        encode_reply([1.0e8])
    with pytest.raises(ProtocolError):
        encode_reply([])
    with pytest.raises(ProtocolError):
        encode_reply(np.full(1000, 359.5))


def test_worst_case_reply_fits_the_bound():
    n = 300
    worst = np.full((n, 2), -9999999.999999)
    assert len(encode_reply(worst, max_bytes=10**6)) <= max_reply_bytes("2019", n)


def test_encode_request_prints_like_cpp_default_float_stream():
    text = encode_request(20000.25, [6417760.0, 0.1, 1.0e-5, -3.0, 123456.7])
    assert text == "20000.2 6.41776e+06 0.1 1e-05 -3 123457"


def test_stale_bytes_would_merge_without_terminator():
    """Why the reply ends in ' \\0': SOWFA's receive buffer keeps the previous reply."""
    layout = FieldLayout(name="t", inputs=("a",), outputs=("yaw_compass_deg", "pitch_deg"))
    with SowfaStandIn("inproc://nobody-listens", 1, layout) as client:
        client.read_reply(b"250.123456 10.654321\x00")
        merged = client.read_reply(b"270 5")
        assert merged[0, 1] == 523456.0
        good = client.read_reply(encode_reply([[270.0, 5.0]]))
    np.testing.assert_array_equal(good, [[270.0, 5.0]])


def test_stream_extract_floats_fails_where_the_cpp_stream_fails():
    np.testing.assert_array_equal(stream_extract_floats(b" 1 2.5e1 ", 2), [1.0, 25.0])
    with pytest.raises(ProtocolError):
        stream_extract_floats(b"1", 2)
    with pytest.raises(ProtocolError):
        stream_extract_floats(b"1 x", 2)


def test_reply_round_trips_through_sowfa_parsing_at_float32_precision(rng):
    values = np.column_stack([rng.uniform(0, 360, 50), rng.uniform(-5, 30, 50)])
    parsed = stream_extract_floats(encode_reply(values).split(b"\x00")[0], values.size)
    np.testing.assert_allclose(parsed.reshape(values.shape), values, rtol=1e-6, atol=1e-6)


# ---------------------------------------------------------------- fuzzing
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(payload=st.binary(max_size=MAX_MESSAGE_BYTES + 50), n_turbines=st.integers(1, 12))
def test_fuzz_arbitrary_bytes_decode_or_raise_request_error(payload, n_turbines):
    try:
        time_s, values = decode_request(payload, "2019", n_turbines)
    except RequestError:
        return
    assert np.isfinite(time_s)
    assert values.shape == (n_turbines, 3)
    assert np.isfinite(values).all()


_token = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32).map(lambda v: format(v, "g")),
    st.sampled_from(["nan", "-nan", "inf", "1e", "--1", ".", "e5", "1.2.3", "0x1p3", "1_0", ""]),
    st.text(alphabet="0123456789.eE+- \t\x00\xff", max_size=8),
)


@settings(max_examples=400, deadline=None)
@given(tokens=st.lists(_token, min_size=0, max_size=30), garbage=st.binary(max_size=40))
def test_fuzz_near_valid_text_decode_or_raise_request_error(tokens, garbage):
    buf = " ".join(tokens).encode("utf-8", "surrogatepass") + b"\x00" + garbage
    try:
        decode_request(buf, "2019", 3)
    except RequestError as err:
        assert err.reason in RejectReason


@settings(max_examples=200, deadline=None)
@given(
    time_s=st.floats(0, 1e6, width=32),
    values=st.lists(st.floats(-1e9, 1e9, width=32), min_size=6, max_size=6),
    garbage=st.binary(max_size=200),
)
def test_fuzz_valid_requests_decode_to_the_float32_values(time_s, values, garbage):
    text = encode_request(time_s, values)
    buf = text.encode() + b"\x00" + garbage
    got_time, got = decode_request(buf, "2019", 2)
    np.testing.assert_allclose(got_time, time_s, rtol=1e-5)
    np.testing.assert_allclose(got.ravel(), values, rtol=1e-5, atol=1e-30)
