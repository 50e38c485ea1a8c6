"""The Estimate result type and the history recorder."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robustwf.conventions import wrap_360
from robustwf.errors import InputError
from robustwf.estimation import STATE_NAMES, Estimate, HistoryRecorder


def _estimate(**changes):
    args = {"wind_speed_m_s": 8.0, "turbulence_intensity": 0.06, "wind_direction_deg": 270.0,
            "covariance": np.diag([0.04, 1e-4, 4.0]), "diagnostics": {"iterations": 3},
            "wall_s": 0.001, "time_s": 10.0, "estimator": "test"}
    args.update(changes)
    return Estimate(**args)


def test_mean_covariance_order_and_std():
    e = _estimate()
    np.testing.assert_array_equal(e.mean, [8.0, 0.06, 270.0])
    assert STATE_NAMES == ("wind_speed", "turbulence_intensity", "wind_direction")
    assert e.wind_speed_m_s_std == pytest.approx(0.2)
    assert e.turbulence_intensity_std == pytest.approx(0.01)
    assert e.wind_direction_deg_std == pytest.approx(2.0)


def test_estimate_is_frozen_and_copies_arrays():
    cov = np.diag([0.04, 1e-4, 4.0])
    innovation = np.ones(3)
    e = _estimate(covariance=cov, diagnostics={"innovation": innovation})
    cov[0, 0] = 99.0
    innovation[0] = 99.0
    assert e.covariance[0, 0] == 0.04
    with pytest.raises(ValueError):
        e.covariance[0, 0] = 1.0
    with pytest.raises(AttributeError):
        e.wind_speed_m_s = 1.0  # type: ignore[misc]


def test_direction_is_wrapped_exactly():
    assert _estimate(wind_direction_deg=-90.0).wind_direction_deg == 270.0
    assert _estimate(wind_direction_deg=-1e-14).wind_direction_deg == 0.0
    assert float(wrap_360(-1e-14)) == 0.0 and float(wrap_360(720.5)) == 0.5


@pytest.mark.parametrize("changes, field", [
    ({"covariance": np.eye(2)}, "covariance"),
    ({"covariance": np.array([[1.0, 0.5, 0], [0.0, 1.0, 0], [0, 0, 1.0]])}, "covariance"),
    ({"covariance": -np.eye(3)}, "covariance"),
    ({"covariance": np.full((3, 3), np.nan)}, "covariance"),
    ({"wind_speed_m_s": float("nan")}, "wind_speed_m_s"),
    ({"turbulence_intensity": "x"}, "turbulence_intensity"),
])
def test_invalid_estimates_raise(changes, field):
    with pytest.raises(InputError) as info:
        _estimate(**changes)
    assert info.value.field == field


def test_to_dict_is_json_ready():
    e = _estimate(diagnostics={"nis": np.nan, "used": np.array([True, False]), "n": np.int64(3)})
    d = json.loads(json.dumps(e.to_dict()))
    assert d["wind_speed_m_s_std"] == pytest.approx(0.2)
    assert d["diagnostics"]["nis"] is None and d["diagnostics"]["used"] == [1.0, 0.0]
    assert d["state_order"] == list(STATE_NAMES)


def test_history_grows_and_carries_units():
    rec = HistoryRecorder("test")
    n = 2500  # beyond the first allocation
    for k in range(n):
        rec.append(_estimate(time_s=float(k), wind_speed_m_s=8.0 + k * 1e-3,
                             diagnostics={"nis": float(k), "n_used": 9}))
    ds = rec.to_dataset()
    assert ds.sizes["time"] == n and len(rec) == n
    np.testing.assert_allclose(ds["wind_speed"].values, 8.0 + np.arange(n) * 1e-3)
    np.testing.assert_allclose(ds["nis"].values, np.arange(n))
    assert np.all(np.isnan(ds["iterations"].values))
    assert ds["wind_speed"].attrs["units"] == "m/s" and ds["time"].attrs["units"] == "s"
    assert ds["wind_direction_std"].values[0] == pytest.approx(2.0)
    rec.append(_estimate(time_s=None), time_s=5.0)
    with pytest.raises(InputError):
        rec.append(_estimate(time_s=None))
