"""The link's per-exchange fast paths give the same bytes as the straightforward code.

* the compiled reply formatter writes what ``"%.6f " % v`` writes, ties and signs included;
* a reply whose numbers equal the held ones reuses the held bytes (and only then);
* the recorder (h5netcdf, xarray) is imported only by a server that records;
* the SOWFA stand-in's padding is one buffer for the run, as SOWFA's memory.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robustwf.errors import ProtocolError
from robustwf.link import HoldController, LinkServer, Setpoints, SowfaStandIn
from robustwf.link._fastformat import format_fixed6
from robustwf.link.controller import wire_values_from_setpoints
from robustwf.link.protocol import encode_reply
from robustwf.link.server import _same_wire_values


def python_reply(values: np.ndarray) -> bytes:
    """The reply as the plain ``%`` formatting writes it."""
    flat = np.asarray(values, dtype=float).ravel()
    return ((("%.6f " * flat.size) % tuple(flat.tolist()))[:-1] + " \x00").encode("ascii")


def formatted(values: np.ndarray) -> str:
    values = np.ascontiguousarray(values, dtype=np.float64)
    out = np.empty(17 * values.size, np.uint8)
    n = format_fixed6(values, out)
    assert n >= 0
    return out[:n].tobytes().decode("ascii")


@settings(max_examples=400, deadline=None)
@given(st.lists(st.floats(min_value=-9999999.999999998, max_value=9999999.999999998,
                          allow_nan=False), min_size=1, max_size=50))
def test_compiled_formatter_equals_percent_format(values):
    assert formatted(np.array(values)) == ("%.6f " * len(values)) % tuple(values)


def test_compiled_formatter_on_ties_signs_and_extremes():
    rng = np.random.default_rng(5)
    special = [0.0, -0.0, 1e-9, -1e-9, 5e-7, -5e-7, 1.5e-6, 2.5e-6, 0.0078125, -0.0234375,
               9999999.999999, 9999999.9999996, -9999999.9999996, 5e-324, 359.99999999999994,
               270.0, 1.0 / 3.0]
    ties = rng.integers(-2**30, 2**30, 5000) / 128.0  # half a millionth, exactly
    ties = ties[np.abs(ties) < 1e7]
    near = np.nextafter(rng.integers(0, 10**13, 5000) / 1e6 + 5e-7, [[0.0], [1e9]]).ravel()
    bits = rng.integers(-2**63, 2**63 - 1, 20000, dtype=np.int64).view(np.float64)
    wide = rng.uniform(-1, 1, 20000) * 10.0 ** rng.uniform(-30, 7, 20000)
    for values in (np.array(special), ties, near, bits[np.abs(bits) < 1e7], wide):
        assert formatted(values) == ("%.6f " * values.size) % tuple(values.tolist())


@pytest.mark.parametrize("bad", [[np.nan], [1e7], [-1e7], [np.inf], [1.0, -np.inf]])
def test_compiled_formatter_refuses_what_encode_reply_refuses(bad):
    assert format_fixed6(np.array(bad), np.empty(64, np.uint8)) == -1
    with pytest.raises(ProtocolError):
        encode_reply(np.array(bad))


def test_compiled_formatter_refuses_a_buffer_too_small():
    assert format_fixed6(np.array([1.0, 2.0]), np.empty(20, np.uint8)) == -1


@pytest.mark.parametrize("shape", [(9, 2), (100, 2), (7, 3), (1, 1)])
def test_encode_reply_equals_the_percent_format(shape):
    values = np.random.default_rng(1).uniform(-400.0, 400.0, shape)
    assert encode_reply(values) == python_reply(values)
    assert encode_reply(values[:, ::-1]) == python_reply(values[:, ::-1])  # not contiguous


def test_equal_setpoints_reuse_the_held_reply_and_different_ones_do_not():
    yaw = np.linspace(-20.0, 20.0, 4)
    initial = Setpoints(yaw_deg=yaw, pitch_deg=np.zeros(4), wind_direction_deg=265.0)
    server = LinkServer(HoldController(initial), 4, bind="tcp://127.0.0.1:0")
    try:
        held = server._held
        assert held.reply == python_reply(wire_values_from_setpoints(initial, "2019"))
        same = Setpoints(yaw_deg=yaw.copy(), pitch_deg=np.zeros(4), wind_direction_deg=265.0)
        again = server._make_held(same)
        assert again.setpoints is same and again.reply is held.reply
        tiny = Setpoints(yaw_deg=yaw + 1e-12, pitch_deg=np.zeros(4), wind_direction_deg=265.0)
        recomputed = server._make_held(tiny)  # other bits: encoded again (same text here)
        assert recomputed.reply is not held.reply and recomputed.reply == held.reply
        for other in (
            Setpoints(yaw_deg=yaw, pitch_deg=np.full(4, 0.5), wind_direction_deg=265.0),
            Setpoints(yaw_deg=yaw, pitch_deg=np.zeros(4), wind_direction_deg=265.5),
        ):
            new = server._make_held(other)
            assert new.reply != held.reply
            assert new.reply == python_reply(wire_values_from_setpoints(other, "2019"))
    finally:
        server.close()


def test_same_wire_values_tells_signed_zeros_and_torques_apart():
    zeros = np.zeros(2)
    a = Setpoints(yaw_deg=zeros, pitch_deg=zeros, wind_direction_deg=0.0)
    assert _same_wire_values(a, Setpoints(yaw_deg=zeros, pitch_deg=zeros, wind_direction_deg=0.0))
    assert not _same_wire_values(a, Setpoints(yaw_deg=-zeros, pitch_deg=zeros,
                                              wind_direction_deg=0.0))
    assert not _same_wire_values(a, Setpoints(yaw_deg=zeros, pitch_deg=zeros,
                                              wind_direction_deg=-0.0))
    assert not _same_wire_values(a, Setpoints(yaw_deg=zeros, pitch_deg=zeros,
                                              generator_torque_Nm=zeros, wind_direction_deg=0.0))


def _modules_after(code: str) -> set[str]:
    code += "\nimport sys; print(' '.join(sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         timeout=120)
    return set(out.stdout.split())


def test_a_link_process_that_does_not_record_imports_neither_h5netcdf_nor_xarray(tmp_path):
    modules = _modules_after(
        "import robustwf.link, robustwf.link.server, robustwf.link.rosco_server\n"
        "import robustwf.link.sowfa_standin, robustwf.control\n"
        "from robustwf.link import GreedyController, LinkServer\n"
        "LinkServer(GreedyController(3), 3, bind='tcp://127.0.0.1:0').close()"
    )
    assert "robustwf.link.server" in modules
    assert not {"xarray", "h5netcdf", "h5py", "robustwf.link.recorder"} & modules
    recording = _modules_after(
        "from robustwf.link import GreedyController, LinkServer\n"
        f"LinkServer(GreedyController(3), 3, bind='tcp://127.0.0.1:0', "
        f"record={str(tmp_path / 'l.nc')!r}).close()"
    )
    assert {"h5netcdf", "robustwf.link.recorder"} <= recording
    assert "xarray" not in recording  # writing needs h5netcdf alone; open_record reads


def test_recorder_names_stay_importable_from_the_package():
    import robustwf.link
    from robustwf.link import ExchangeRecorder, open_record
    from robustwf.link.recorder import ExchangeRecorder as direct

    assert ExchangeRecorder is direct and callable(open_record)
    with pytest.raises(AttributeError):
        robustwf.link.no_such_name  # noqa: B018


def test_standin_padding_is_the_runs_buffer():
    with SowfaStandIn("inproc://nowhere", 2, seed=3) as sowfa:
        long = sowfa.format_request(1000.0, np.full((2, 3), 123456.0))
        short = sowfa.format_request(1000.5, np.zeros((2, 3)))
        assert len(long) == len(short) == 9900
        cut = short.index(0)
        assert short[:cut] == b"1000.5 0 0 0 0 0 0"
        # behind the NUL: the stale tail of the longer request, then the start-up garbage
        assert short[cut + 1 : long.index(0)] == long[cut + 1 : long.index(0)]
        assert short[long.index(0) :] == long[long.index(0) :]
    with SowfaStandIn("inproc://nowhere", 2, seed=3) as again:
        assert again.format_request(1000.0, np.full((2, 3), 123456.0)) == long  # seeded
