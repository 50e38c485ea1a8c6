"""ROSCO's wire format (pure functions), the stand-in's bytes, and the yaw-offset sign."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robustwf.conventions import (
    ROSCO_YAW_OFFSET_SIGN,
    heading_from_rosco,
    heading_from_yaw,
    rosco_readings_from_heading,
    rosco_yaw_offset_from_yaw,
    wind_direction_from_rosco,
    yaw_from_heading,
    yaw_from_rosco_yaw_offset,
)
from robustwf.errors import ProtocolError
from robustwf.link.protocol import RejectReason, RequestError
from robustwf.link.rosco_protocol import (
    ROSCO_DEFAULT_SETPOINTS,
    ROSCO_LAYOUT,
    ROSCO_MEASUREMENT_FIELDS,
    ROSCO_MESSAGE_BYTES,
    ROSCO_REQUEST_FIELDS,
    ROSCO_SETPOINT_FIELDS,
    decode_rosco_request,
    encode_rosco_reply,
    format_rosco_request,
    parse_rosco_reply,
)
from robustwf.link.rosco_standin import RoscoTurbineClient


def c_request(values) -> bytes:
    """zmq_client.c's text, written out independently: sprintf("%.6e") joined by ','."""
    return ",".join("%.6e" % v for v in values).encode()


def request17(zmq_id=1, status=1, time_s=10.0, rng=None):
    rng = rng or np.random.default_rng(0)
    return np.concatenate(([zmq_id, status, time_s], rng.normal(0, 1e6, 14)))


def test_field_tables_match_rosco():
    assert len(ROSCO_REQUEST_FIELDS) == 17 and len(ROSCO_SETPOINT_FIELDS) == 8
    assert ROSCO_MESSAGE_BYTES == 17 * (20 + 1)
    assert ROSCO_MEASUREMENT_FIELDS[5:7] == ("nacelle_heading_deg", "nacelle_vane_deg")
    assert ROSCO_MEASUREMENT_FIELDS[7] == "wind_speed_m_s"
    assert list(ROSCO_SETPOINT_FIELDS)[1] == "ZMQ_YawOffset"
    assert ROSCO_DEFAULT_SETPOINTS == (0, 0, 0, 0, 0, 1, 1, 1)
    assert ROSCO_LAYOUT.inputs[-1] == "wind_direction_reading_deg"


def test_standin_request_is_357_bytes_of_c_text_then_nuls():
    client = RoscoTurbineClient("tcp://127.0.0.1:1", 7)
    m = request17(7, 0, 12.5)
    payload = client.format_request(0, 12.5, m[3:])
    text = c_request(m)
    assert len(payload) == ROSCO_MESSAGE_BYTES
    assert payload[: len(text)] == text and set(payload[len(text) :]) == {0}
    assert text.startswith(b"7.000000e+00,0.000000e+00,1.250000e+01,")
    assert format_rosco_request(m) == text


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.floats(allow_nan=False, allow_infinity=False, min_value=-1e300, max_value=1e300),
        min_size=15,
        max_size=15,
    ),
    st.integers(-(2**20), 2**20),
    st.sampled_from([0, 1, -1]),
)
def test_decode_reads_what_rosco_prints(values, zmq_id, status):
    m = np.array([zmq_id, status, *values])
    req = decode_rosco_request(c_request(m) + b"\x00" + b"9,9,9" * 10)
    printed = np.array([float("%.6e" % v) for v in m])
    assert req.zmq_id == zmq_id and req.status == status
    assert req.time_s == printed[2]
    np.testing.assert_array_equal(req.values, printed[3:])
    assert not req.values.flags.writeable


@pytest.mark.parametrize(
    "payload, reason, field",
    [
        (b"1,1,0", RejectReason.WRONG_COUNT, "request"),
        (b",".join([b"1"] * 18), RejectReason.WRONG_COUNT, "request"),
        (b"1,1,0," + b",".join([b"abc"] * 14), RejectReason.NOT_A_NUMBER, "request"),
        (b"1,1,0," + b",".join([b"1_0"] * 14), RejectReason.NOT_A_NUMBER, "request"),
        (b"1,1,0," + b",".join([b" 1"] * 14), RejectReason.NOT_A_NUMBER, "request"),
        (b"1,1,0," + b",".join([b"1e5e5"] * 14), RejectReason.NOT_A_NUMBER, "request"),
        (b"1,1,0,,".ljust(40, b"1"), RejectReason.WRONG_COUNT, "request"),
        (b"1,1,0," + b",".join([b"\xff"] * 14), RejectReason.NOT_TEXT, "request"),
        (b"1,1,nan," + b",".join([b"1"] * 14), RejectReason.NOT_FINITE, "time"),
        (b"1,1,0," + b",".join([b"-inf"] * 14), RejectReason.NOT_FINITE, "mech_power_W"),
        (b"1,2,0," + b",".join([b"1"] * 14), RejectReason.BAD_STATUS, "i_status"),
        (b"1.5,1,0," + b",".join([b"1"] * 14), RejectReason.UNKNOWN_ID, "zmq_id"),
    ],
)
def test_bad_requests_name_their_rule(payload, reason, field):
    with pytest.raises(RequestError) as err:
        decode_rosco_request(payload)
    assert err.value.reason == reason
    assert err.value.field == field


def test_oversize_and_the_id_of_an_undecodable_request():
    with pytest.raises(RequestError) as err:
        decode_rosco_request(b"1" * (ROSCO_MESSAGE_BYTES + 1))
    assert err.value.reason == RejectReason.OVERSIZE
    with pytest.raises(RequestError) as err:
        decode_rosco_request(b"4.000000e+00,1,0," + b",".join([b"nan"] * 14))
    assert err.value.zmq_id == 4


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=ROSCO_MESSAGE_BYTES))
def test_fuzzed_bytes_decode_or_raise_a_request_error(payload):
    try:
        req = decode_rosco_request(payload)
    except RequestError as err:
        assert isinstance(err.reason, RejectReason)
    else:
        assert req.values.shape == (14,) and np.isfinite(req.values).all()


def test_reply_is_eight_numbers_and_a_nul_within_rosco_buffer():
    values = [1.5e6, -25.0, 0.01, 0.02, -0.03, 1.0, 0.9, 1.1]
    reply = encode_rosco_reply(values)
    assert reply.endswith(b"\x00") and reply.count(b"\x00") == 1
    assert len(reply) <= ROSCO_MESSAGE_BYTES and reply.count(b",") == 7
    np.testing.assert_allclose(parse_rosco_reply(reply[:-1]), values, atol=1e-6)
    worst = encode_rosco_reply([-9999999.999999] * 8)
    assert len(worst) <= 128
    for bad in ([0.0] * 9, [0.0] * 7, [np.nan] + [0.0] * 7, [1e7] + [0.0] * 7):
        with pytest.raises(ProtocolError):
            encode_rosco_reply(bad)


def test_parse_reply_is_strtok_and_atof():
    toolbox = ", ".join(f"{s:016.5f}" for s in [0, -12.5, 0, 0, 0, 1, 1, 1]).encode()
    np.testing.assert_array_equal(parse_rosco_reply(toolbox), [0, -12.5, 0, 0, 0, 1, 1, 1])
    # atof: leading blanks skipped, longest number prefix, 0 when none; strtok skips ",,"
    odd = b" 2.5xyz,,abc,1e3e3,-.5,inf,+7,8,\t9"
    out = parse_rosco_reply(odd)
    assert out[:3].tolist() == [2.5, 0.0, 1000.0] and out[3] == -0.5 and np.isinf(out[4])
    assert out[5:].tolist() == [7.0, 8.0, 9.0]
    with pytest.raises(ProtocolError):
        parse_rosco_reply(b",".join([b"1"] * 9))
    with pytest.raises(ProtocolError):
        parse_rosco_reply(b"1,2,3")


def test_stale_receive_buffer_needs_the_nul():
    long = encode_rosco_reply([1234567.0] * 8)
    short = encode_rosco_reply([0.0] * 8)
    client = RoscoTurbineClient("tcp://127.0.0.1:1", 1, seed=3)
    client.read_reply(long)
    np.testing.assert_array_equal(client.read_reply(short), np.zeros(8))
    # the same reply without its NUL merges with the stale bytes of the longer one
    client = RoscoTurbineClient("tcp://127.0.0.1:1", 1, seed=3)
    client.read_reply(long)
    with pytest.raises(ProtocolError):
        client.read_reply(short[:-1])


def test_yaw_offset_sign_from_openfast_frame():
    """ROSCO's steady state, worked in OpenFAST's frame, gives FLORIS's yaw with sign +1."""
    rng = np.random.default_rng(1)
    wind = rng.uniform(0, 360, 50)  # meteorological
    gamma = rng.uniform(-30, 30, 50)  # FLORIS yaw
    offset = rosco_yaw_offset_from_yaw(gamma)
    flow = 270.0 - wind  # flow angle, counter-clockwise from X (X east)
    nac_heading = flow + offset  # ROSCO: NacHeading -> NacHeading + NacVane + offset
    nac_vane = flow - nac_heading  # measured yaw error = flow angle - nacelle yaw
    np.testing.assert_allclose(
        np.cos(np.radians(wind_direction_from_rosco(nac_heading, nac_vane) - wind)), 1.0
    )
    heading = heading_from_rosco(nac_heading)
    np.testing.assert_allclose(
        np.cos(np.radians(heading - heading_from_yaw(gamma, wind))), 1.0, atol=1e-12
    )
    np.testing.assert_allclose(yaw_from_heading(heading, wind), gamma, atol=1e-9)
    np.testing.assert_allclose(yaw_from_rosco_yaw_offset(offset), gamma)
    assert ROSCO_YAW_OFFSET_SIGN == 1.0


def test_positive_offset_deflects_the_wake_like_floris_positive_yaw():
    """Wind from 270 along +X: the rotor's force on the flow is -T n (n the downwind shaft at
    NacHeading); FLORIS's positive yaw deflects the wake towards -y."""
    offset = rosco_yaw_offset_from_yaw(np.array([20.0]))
    nac_heading = 0.0 + offset  # flow angle 0 for wind from 270
    lateral_force_on_flow = -np.sin(np.radians(nac_heading))
    assert lateral_force_on_flow[0] < 0


def test_plant_readings_round_trip():
    rng = np.random.default_rng(2)
    wind = rng.uniform(0, 360, 40)
    gamma = rng.uniform(-40, 40, 40)
    heading = heading_from_yaw(gamma, wind)
    nac_heading, nac_vane = rosco_readings_from_heading(heading, wind)
    np.testing.assert_allclose(nac_vane, -gamma, atol=1e-9)
    np.testing.assert_allclose(
        np.cos(np.radians(heading_from_rosco(nac_heading) - heading)), 1.0, atol=1e-12
    )
    np.testing.assert_allclose(
        np.cos(np.radians(wind_direction_from_rosco(nac_heading, nac_vane) - wind)), 1.0,
        atol=1e-12,
    )
