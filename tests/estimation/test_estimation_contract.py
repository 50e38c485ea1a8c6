"""Contract tests over every registered estimator: one interface, one result type, typed
errors, histories as xarray with units, every setting documented."""

from __future__ import annotations

import dataclasses
import inspect
import json

import numpy as np
import pytest

from robustwf.cases import load_case
from robustwf.errors import InputError
from robustwf.estimation import (
    ESTIMATORS,
    AmbientEstimator,
    Estimate,
    make_estimator,
    synthetic_series,
)

NAMES = sorted(ESTIMATORS)


@pytest.fixture(params=NAMES)
def estimator(request, case):
    return make_estimator(request.param, case)


@pytest.fixture(scope="module")
def series(case):
    return synthetic_series(case, np.arange(20.0), 8.0, 0.06, 270.0, 0.0,
                            rng=np.random.default_rng(0), power_std_W=5.0e4)


def _feed(est, ds, n=None):
    e = None
    for k in range(ds.sizes["time"] if n is None else n):
        e = est.update(float(ds["time"][k]), ds["power"].values[k], ds["yaw"].values[k],
                       ds["pitch"].values[k], ds["wind_direction"].values[k])
    return e


def test_protocol_and_prior(estimator):
    assert isinstance(estimator, AmbientEstimator)
    prior = estimator.estimate()
    assert isinstance(prior, Estimate) and prior.time_s is None
    assert prior.estimator == estimator.name
    assert prior.mean.shape == (3,) and prior.covariance.shape == (3, 3)


def test_update_returns_estimate_and_history(estimator, series):
    e = _feed(estimator, series)
    assert isinstance(e, Estimate) and e.time_s == 19.0
    assert e.wall_s >= 0.0 and "iterations" in e.diagnostics
    np.testing.assert_array_equal(e.mean, [e.wind_speed_m_s, e.turbulence_intensity,
                                           e.wind_direction_deg])
    np.testing.assert_allclose(e.std, np.sqrt(np.diag(e.covariance)))
    assert e.covariance.flags.writeable is False
    assert abs(e.wind_direction_deg - 270.0) < 5.0
    hist = estimator.history()
    assert hist.sizes["time"] == 20
    np.testing.assert_array_equal(hist["time"].values, np.arange(20.0))
    for name, var in hist.data_vars.items():
        assert "units" in var.attrs, name
    assert hist["covariance"].dims == ("time", "state", "state2")
    json.dumps(e.to_dict())


def test_reset_returns_to_the_prior(estimator, series):
    prior = estimator.estimate()
    _feed(estimator, series, 5)
    estimator.reset()
    assert estimator.history().sizes["time"] == 0
    np.testing.assert_array_equal(estimator.estimate().mean, prior.mean)


def test_time_must_not_go_back(estimator, series):
    _feed(estimator, series, 3)
    with pytest.raises(InputError) as info:
        estimator.update(0.5, series["power"].values[0], np.zeros(9))
    assert info.value.field == "time_s"


@pytest.mark.parametrize("bad, field", [
    ({"powers_W": np.ones(3)}, "powers_W"),
    ({"yaw_deg": np.ones(4)}, "yaw_deg"),
    ({"pitch_deg": np.full(9, np.nan)}, "pitch_deg"),
    ({"wind_directions_deg": np.ones(2)}, "wind_directions_deg"),
    ({"time_s": float("nan")}, "time_s"),
])
def test_bad_measurements_name_the_field(estimator, bad, field):
    args = {"time_s": 0.0, "powers_W": np.full(9, 1.0e6), "yaw_deg": np.zeros(9),
            "pitch_deg": None, "wind_directions_deg": None, **bad}
    with pytest.raises(InputError) as info:
        estimator.update(**args)
    assert info.value.field == field


@pytest.mark.parametrize("name", NAMES)
def test_every_setting_is_documented(name):
    cls = ESTIMATORS[name]
    doc = inspect.getdoc(cls) or ""
    for param in list(inspect.signature(cls.__init__).parameters)[1:]:
        assert param in doc, f"{cls.__name__}: argument {param!r} is not documented"
    assert cls.settings_class.__name__ in doc
    settings_doc = inspect.getdoc(cls.settings_class) or ""
    for field in dataclasses.fields(cls.settings_class):
        assert field.name in settings_doc, (
            f"{cls.settings_class.__name__}: setting {field.name!r} is not documented")
    for method in ("update", "estimate", "history", "reset"):
        assert inspect.getdoc(getattr(cls, method)), f"{cls.__name__}.{method}"


def test_make_estimator_errors_and_case_section(case):
    with pytest.raises(InputError) as info:
        make_estimator("kalman", case)
    assert info.value.field == "estimator"
    with pytest.raises(InputError) as info:
        make_estimator("ukf", case, power_std=1.0)
    assert info.value.field == "estimator.ukf"
    spec = {"name": "c", "farm": {"x": [0.0, 630.0], "y": [0.0, 0.0]},
            "estimator": {"ukf": {"power_std_W": 12345.0}}}
    small = load_case(spec)
    est = make_estimator("ukf", small)
    assert est.power_std_W.tolist() == [12345.0, 12345.0]
    assert make_estimator("ukf", small, power_std_W=1.0).power_std_W.tolist() == [1.0, 1.0]
