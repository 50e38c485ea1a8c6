"""The exchange recording: periodic, atomic, marked complete only at a clean close."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest
from link_helpers import wait_until

from robustwf.errors import InputError
from robustwf.link import Setpoints, open_record
from robustwf.link.protocol import RejectReason
from robustwf.link.recorder import ExchangeRecord, ExchangeRecorder


def row(k: int, n: int = 2, rejected: bool = False) -> ExchangeRecord:
    return ExchangeRecord(
        wall_time_s=1.7e9 + k,
        time_s=float("nan") if rejected else 0.5 * k,
        values_tm=None if rejected else np.full((n, 3), float(k)),
        setpoints=Setpoints.uniform(n, yaw_deg=float(k % 5)),
        rejected=int(RejectReason.WRONG_COUNT if rejected else RejectReason.ACCEPTED),
        held=rejected,
        controller_late=False,
        controller_error=False,
        latency_s=1e-4,
        request_bytes=9900,
    )


def steps_in(path) -> int:
    try:
        return int(open_record(path).attrs["n_exchanges"])
    except (OSError, ValueError, KeyError):
        return -1


def test_periodic_writes_are_readable_and_incomplete_until_close(tmp_path):
    path = tmp_path / "rec.nc"
    recorder = ExchangeRecorder(path, "2019", 2, flush_interval_s=0.05, attrs={"case": "t"})
    assert open_record(path).attrs["complete"] == 0
    for k in range(10):
        recorder.append(row(k))
    recorder.append(row(10, rejected=True))
    assert wait_until(lambda: steps_in(path) == 11)
    partial = open_record(path)
    assert partial.attrs["complete"] == 0
    assert partial.attrs["case"] == "t"
    recorder.close(end_reason="idle_timeout")
    ds = open_record(path)
    assert ds.attrs["complete"] == 1 and ds.attrs["end_reason"] == "idle_timeout"
    np.testing.assert_allclose(ds.time.values[:10], 0.5 * np.arange(10))
    assert np.isnan(ds.time.values[10])
    assert np.isnan(ds.measured_generator_power_W.values[10]).all()
    assert ds.rejected.values.tolist() == [0] * 10 + [int(RejectReason.WRONG_COUNT)]
    assert ds.rejected.attrs["flag_meanings"].split()[4] == "wrong_count"
    np.testing.assert_allclose(ds.setpoint_yaw_compass_deg.values[3], 267.0)
    assert ds.measured_rotor_torque_per_rho.attrs["units"] == "m^5/s^2"
    assert "setpoint_generator_torque_Nm" not in ds
    assert sorted(os.listdir(tmp_path)) == ["rec.nc"]
    with pytest.raises(InputError):
        recorder.append(row(11))


def test_recorder_needs_an_existing_folder(tmp_path):
    with pytest.raises(InputError, match="record"):
        ExchangeRecorder(tmp_path / "missing" / "x.nc", "2019", 2)


def test_a_failing_write_is_logged_not_raised(tmp_path, caplog):
    folder = tmp_path / "gone"
    folder.mkdir()
    recorder = ExchangeRecorder(folder / "x.nc", "2019", 2, flush_interval_s=60.0)
    shutil.rmtree(folder)
    recorder.append(row(0))
    recorder.flush()
    recorder.close()
    assert recorder.n_write_errors == 2
    assert "recording to" in caplog.text
