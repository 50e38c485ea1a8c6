"""Faults the estimators must survive (issue 19): farm-wide power spikes, a state stuck at a
bound, a real jump of the wind speed (defect 1); and an honest "no estimate" when no usable
measurement arrived (defect 6)."""

from __future__ import annotations

import numpy as np
import pytest

from robustwf.errors import InputError
from robustwf.estimation import (
    BatchEstimator,
    Estimate,
    UKFEstimator,
    make_estimator,
    synthetic_series,
)
from robustwf.estimation.base import PowerModel
from robustwf.estimation.result import at_bound_reason
from robustwf.estimation.robust_ukf import RobustUKF

TRUE_U = 8.0
TRUE_TI = 0.06


def _series(case, duration_s: float, wind_speed=TRUE_U, seed: int = 0):
    t = np.arange(float(duration_s))
    return synthetic_series(case, t, wind_speed, TRUE_TI, case.wind_direction,
                            rng=np.random.default_rng(seed))


def _feed(case, ds, powers, pin_at: int | None = None, **settings):
    """Wind-speed estimates (K,) of a UKF fed ``powers`` (K, T) with the series' directions;
    at step ``pin_at`` its mean is forced to the upper bounds (30 m/s, TI 0.5)."""
    est = UKFEstimator(case, **settings)
    out = np.empty(ds.sizes["time"])
    for k, t in enumerate(ds["time"].values):
        if k == pin_at:
            est.filter.x = np.array([30.0, 0.5, est.filter.x[2]])
        e = est.update(float(t), powers[k], ds["yaw"].values[k], None,
                       ds["wind_direction"].values[k])
        out[k] = e.wind_speed_m_s
    return out, est


@pytest.fixture(scope="module")
def long_series(case):
    """A 1000-s series at 8 m/s, TI 6 % (the issue's was 2000 s long: the slow test)."""
    return _series(case, 1000.0)


def test_one_farm_wide_spike_without_the_farm_gate_pins_the_state(case, long_series):
    """The defect, reproduced: one step of 1e8 W on all nine turbines at 500 s pins the
    ungated filter at its bound for good."""
    powers = long_series["power"].values.copy()
    powers[500] = 1e8
    u, _ = _feed(case, long_series, powers, farm_gate_sigma=None, recovery_steps=None)
    assert u[-1] == pytest.approx(30.0, abs=1e-3)


def test_one_farm_wide_spike_is_survived(case, long_series):
    powers = long_series["power"].values.copy()
    powers[500] = 1e8
    u, est = _feed(case, long_series, powers)
    assert np.max(np.abs(u[100:] - TRUE_U)) < 0.15
    assert est.estimate().turbulence_intensity == pytest.approx(TRUE_TI, abs=0.01)


def _check_spikes(case, series, fraction):
    powers = series["power"].values.copy()
    spikes = np.flatnonzero(np.random.default_rng(1).random(powers.shape[0]) < fraction)
    assert spikes.size > 0.5 * fraction * powers.shape[0]
    powers[spikes] = 1e8
    u, _ = _feed(case, series, powers)
    err = np.abs(u - TRUE_U)
    for k in spikes[spikes > 100]:
        assert np.min(err[k + 1:k + 61]) <= 0.3, k
    assert np.max(err[100:]) <= 0.3


@pytest.mark.parametrize("fraction", [0.01, 0.05])
def test_random_farm_wide_spikes_back_within_0p3_m_s_in_60_s(case, long_series, fraction):
    """Spikes of 1e8 W on every turbine at a seeded random 1 % / 5 % of the steps: within 60 s
    after each spike the estimate is back within 0.3 m/s of the truth (measured: it never
    leaves 0.07 m/s after the 100-s burn-in)."""
    _check_spikes(case, long_series, fraction)


@pytest.mark.slow
@pytest.mark.parametrize("fraction", [0.01, 0.05])
def test_random_farm_wide_spikes_over_the_issues_2000_s(case, fraction):
    _check_spikes(case, _series(case, 2000.0), fraction)


def test_a_state_pinned_at_a_bound_is_recovered(case):
    ds = _series(case, 300.0)
    powers = ds["power"].values
    u, est = _feed(case, ds, powers, pin_at=200)
    assert est.n_recoveries_ >= 1
    assert np.max(np.abs(u[210:] - TRUE_U)) < 0.3
    stuck, _ = _feed(case, ds, powers, pin_at=200, recovery_steps=None)
    assert stuck[-1] == pytest.approx(30.0, abs=1e-3)


def test_a_real_jump_is_followed_through_the_recovery(case):
    t = np.arange(300.0)
    truth = np.where(t >= 200, 12.0, TRUE_U)
    ds = _series(case, 300.0, truth)
    u, est = _feed(case, ds, ds["power"].values)
    assert est.n_recoveries_ == 1
    assert np.max(np.abs(u[210:] - truth[210:])) < 0.3


def test_farm_gate_weight_is_threshold_over_nis():
    ukf = RobustUKF(1, 4, farm_gate_sigma=2.0)
    assert ukf.farm_weight(10.0, 4) == 1.0
    assert ukf.farm_weight(64.0, 4) == pytest.approx(16.0 / 64.0)
    assert ukf.farm_weight(np.inf, 4) == 0.0
    assert RobustUKF(1, 4).farm_weight(1e9, 4) == 1.0


def test_farm_gate_down_weights_a_linear_update_to_the_threshold():
    """On a linear problem the down-weighted update is the Kalman update with ``S / w``."""
    def hx(s):
        return np.repeat(s[:, :1], 4, axis=1)

    ukf = RobustUKF(1, 4, hx, farm_gate_sigma=1.0)
    ukf.x, ukf.P = np.zeros(1), np.eye(1)
    z = np.full(4, 100.0)
    info = ukf.update(z, np.eye(4))
    S = np.ones((4, 4)) + np.eye(4)
    nis = z @ np.linalg.solve(S, z)
    w = 4.0 / nis
    assert info.weight == pytest.approx(w)
    assert info.nis == pytest.approx(nis)
    gain = w * np.linalg.solve(S, np.ones(4))
    assert ukf.x[0] == pytest.approx(gain @ z)
    assert ukf.P[0, 0] == pytest.approx(1.0 - w * np.ones(4) @ np.linalg.solve(S, np.ones(4)))


@pytest.mark.parametrize("kwargs, field", [
    ({"farm_gate_sigma": -1.0}, "farm_gate_sigma"),
    ({"farm_gate_sigma": 0.0}, "farm_gate_sigma"),
    ({"recovery_steps": 0}, "recovery_steps"),
    ({"recovery_steps": 2.5}, "recovery_steps"),
    ({"recovery_steps": True}, "recovery_steps"),
])
def test_bad_fault_settings_raise_input_error(case, kwargs, field):
    with pytest.raises(InputError) as info:
        UKFEstimator(case, **kwargs)
    assert info.value.field.endswith(field)


# ---------------------------------------------------------------- "no estimate" (defect 6)
UNUSABLE = {"all NaN": np.full(9, np.nan), "all zero": np.zeros(9),
            "all negative": np.full(9, -5.0e5), "zero and NaN": np.r_[np.zeros(5), [np.nan] * 4]}


@pytest.mark.parametrize("name", ["batch", "ukf"])
@pytest.mark.parametrize("powers", list(UNUSABLE.values()), ids=list(UNUSABLE))
def test_unusable_powers_give_no_estimate_not_a_certain_prior(case, name, powers):
    est = make_estimator(name, case)
    for k in range(5):
        est.update(float(k), powers, np.zeros(9), None, np.full(9, 270.0))
    e = est.estimate()
    assert e.status == "no-estimate" and not e.credible and e.reason
    assert e.wind_speed_m_s_std >= 0.5 and e.turbulence_intensity_std > 0.01
    assert e.to_dict()["status"] == "no-estimate"


def test_batch_fit_of_unusable_powers_raises(case):
    est = BatchEstimator(case, refit_interval_s=np.inf)
    est.update(0.0, np.zeros(9), np.zeros(9))
    with pytest.raises(InputError) as info:
        est.fit()
    assert info.value.field == "powers_W"


def test_one_stopped_turbine_among_producing_ones_is_still_used(case):
    """Only a farm with no positive power at all is "no usable measurement"."""
    truth = np.array([[8.2, 0.07, 270.0]])
    powers = PowerModel(case).powers(truth, np.zeros(9))[0]
    powers[0] = 0.0
    est = BatchEstimator(case, refit_interval_s=0.0)
    e = est.update(0.0, powers, np.zeros(9))
    assert e.status == "ok" and e.diagnostics["fitted"] is True


def test_usable_data_after_none_gives_an_estimate(case):
    truth = np.array([[8.2, 0.07, 270.0]])
    powers = PowerModel(case).powers(truth, np.zeros(9))[0]
    est = UKFEstimator(case)
    assert est.update(0.0, np.zeros(9), np.zeros(9)).status == "no-estimate"
    assert est.update(1.0, powers, np.zeros(9)).status == "ok"


def test_batch_window_that_slides_past_its_usable_samples_is_no_estimate(case):
    truth = np.array([[8.2, 0.07, 270.0]])
    powers = PowerModel(case).powers(truth, np.zeros(9))[0]
    est = BatchEstimator(case, window_samples=3, refit_interval_s=np.inf)
    est.update(0.0, powers, np.zeros(9))
    assert est.estimate().status == "ok"
    for k in range(1, 4):
        est.update(float(k), np.full(9, np.nan), np.zeros(9))
    assert est.estimate().status == "no-estimate"


def test_wind_direction_estimator_without_readings_is_no_estimate(case):
    est = make_estimator("wind-direction", case)
    assert est.update(0.0, wind_directions_deg=np.full(9, np.nan)).status == "no-estimate"
    assert est.update(1.0, wind_directions_deg=np.full(9, 272.0)).status == "ok"


def test_at_bound_with_a_large_std_is_not_credible():
    """At a bound with a std above that of a uniform distribution over the range (span /
    sqrt(12)), or while the measurements contradict it."""
    bounds = ((0.5, 30.0), (0.001, 0.5))
    assert at_bound_reason([30.0, 0.06], [9.0, 0.01], *bounds)
    assert not at_bound_reason([30.0, 0.06], [8.0, 0.01], *bounds)
    assert at_bound_reason([30.0, 0.06], [0.1, 0.01], *bounds, misfit=True)
    assert not at_bound_reason([29.0, 0.06], [9.0, 0.01], *bounds, misfit=True)
    assert "turbulence" in at_bound_reason([8.0, 0.5], [0.1, 0.15], *bounds)
    # the batch fit at the TI bound of the ROSCO test (std 0.078 of a 0.4 range) stays credible
    assert not at_bound_reason([8.3, 0.4], [0.1, 0.078], (6.0, 10.0), (0.0, 0.4))
    with pytest.raises(InputError):
        Estimate(8.0, 0.06, 270.0, np.eye(3), status="maybe")


def test_ukf_pinned_at_its_bound_is_at_bound(case):
    est = UKFEstimator(case, recovery_steps=None, farm_gate_sigma=None)
    truth = np.array([[8.0, 0.06, 270.0]])
    powers = PowerModel(case).powers(truth, np.zeros(9))[0]
    for k in range(20):
        e = est.update(float(k), np.full(9, 1e8) if k == 10 else powers, np.zeros(9))
    assert e.wind_speed_m_s == pytest.approx(30.0, abs=1e-3)
    assert e.status == "at-bound" and not e.credible
