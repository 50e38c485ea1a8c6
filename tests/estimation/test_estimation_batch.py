"""The 2019 tutorial's batch estimator: window mean, bounded weighted least squares of [I, U]
with a batched finite-difference Jacobian."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robustwf.errors import InputError
from robustwf.estimation import BatchEstimator, base, feed_series, synthetic_series

TRUTH = np.array([8.3, 0.08, 271.0])


def _series(case, rng, yaw=0.0, n=600, dt=0.5, truth=TRUTH, power_std_W=1.0e5, **kwargs):
    return synthetic_series(case, np.arange(n) * dt, *truth, yaw, rng=rng,
                            power_std_W=power_std_W, **kwargs)


def test_recovers_wind_speed_and_turbulence_at_a_known_direction(case, yaw):
    rng = np.random.default_rng(51)
    est = BatchEstimator(case, refit_interval_s=math.inf, prior_direction_deg=TRUTH[2])
    feed_series(est, _series(case, rng, yaw).drop_vars("wind_direction"))
    e = est.estimate()
    assert abs(e.wind_speed_m_s - TRUTH[0]) < 0.03  # [m/s]
    assert abs(e.turbulence_intensity - TRUTH[1]) < 0.005  # [-]
    assert e.diagnostics["success"] and e.diagnostics["n_samples"] == 600


def test_recovers_within_its_uncertainty_with_fused_directions(case, yaw):
    """The fit is conditional on the fused direction (2 deg, the paper's sigma / sqrt(N_t));
    downstream powers depend steeply on it, so the turbulence intensity inherits its error:
    at 271 deg a 0.2 deg direction error moves I by about 0.03 when yawed. The reported
    covariance includes that propagated uncertainty."""
    rng = np.random.default_rng(51)
    est = BatchEstimator(case, refit_interval_s=math.inf)
    feed_series(est, _series(case, rng, yaw))
    e = est.estimate()
    assert abs(e.wind_speed_m_s - TRUTH[0]) < 0.03
    assert abs(e.turbulence_intensity - TRUTH[1]) < 0.04
    assert abs(e.turbulence_intensity - TRUTH[1]) < 3.0 * e.turbulence_intensity_std
    assert abs(e.wind_direction_deg - TRUTH[2]) < 0.5  # 600 samples of 9 turbines
    assert e.wind_direction_deg_std == pytest.approx(2.0)
    assert e.diagnostics["direction_source"] == "fused"
    assert np.linalg.eigvalsh(e.covariance).min() >= -1e-12


def test_window_as_duration_or_sample_count(case):
    rng = np.random.default_rng(52)
    ds = _series(case, rng, n=1000)
    by_time = BatchEstimator(case, refit_interval_s=math.inf)  # the case's 300 s
    feed_series(by_time, ds)
    assert by_time.estimate().diagnostics["n_samples"] == 600  # 300 s at 0.5 s
    by_count = BatchEstimator(case, window_samples=300, refit_interval_s=math.inf)
    feed_series(by_count, ds)
    assert by_count.estimate().diagnostics["n_samples"] == 300  # the published code
    with pytest.raises(InputError, match="window_s/window_samples"):
        BatchEstimator(case, window_s=10.0, window_samples=5)


def test_bounds_of_the_case_are_respected(case):
    rng = np.random.default_rng(53)
    est = BatchEstimator(case, refit_interval_s=math.inf)
    feed_series(est, _series(case, rng, truth=(11.0, 0.08, 270.0), n=100))
    e = est.estimate()
    assert e.wind_speed_m_s == pytest.approx(10.0)  # the case's upper bound
    assert e.diagnostics["active_mask"][1] == 1


def test_jacobian_is_one_batched_evaluate_call(case, monkeypatch):
    calls = []
    solve = base.FarmEvaluator.solve

    def counting(self, wind_speed, *args, **kwargs):
        calls.append(np.size(wind_speed))
        return solve(self, wind_speed, *args, **kwargs)

    monkeypatch.setattr(base.FarmEvaluator, "solve", counting)
    rng = np.random.default_rng(54)
    ds = _series(case, rng, n=40)
    est = BatchEstimator(case, refit_interval_s=math.inf)
    feed_series(est, ds)
    calls.clear()
    e = est.fit()
    d = e.diagnostics
    # one call per residual (1 state), one per solver Jacobian (the state and 2 steps), one
    # for the final Jacobian (plus 2 direction steps) and one for the final residuals
    assert len(calls) == d["n_evaluations"] == d["iterations"] + d["njev"] + 2
    assert set(calls) == {1, 3, 5}


def test_window_with_two_setpoints(case):
    rng = np.random.default_rng(55)
    yaw = np.zeros((600, 9))
    yaw[300:, :3] = 20.0
    est = BatchEstimator(case, refit_interval_s=math.inf)
    feed_series(est, _series(case, rng, yaw))
    e = est.estimate()
    assert e.diagnostics["n_setpoints"] == 2
    assert abs(e.wind_speed_m_s - TRUTH[0]) < 0.03 and abs(e.turbulence_intensity - TRUTH[1]) < 0.01


def test_missing_turbine_and_missing_directions(case):
    rng = np.random.default_rng(56)
    ds = _series(case, rng, n=200, dropout_probability=0.2)
    ds["power"][:, 4] = np.nan
    ds = ds.drop_vars("wind_direction")
    est = BatchEstimator(case, refit_interval_s=math.inf, prior_direction_deg=271.0)
    feed_series(est, ds)
    e = est.estimate()
    assert e.diagnostics["n_used"] == 8 and np.isnan(e.diagnostics["residuals_W"][4])
    assert e.diagnostics["direction_source"] == "prior" and e.wind_direction_deg == 271.0
    assert abs(e.wind_speed_m_s - TRUTH[0]) < 0.05


def test_covariance_is_calibrated_with_known_noise(case):
    """With power_std_W known and white direction errors the reported standard deviations
    match the spread of the estimates over independent windows."""
    z = []
    for run in range(24):
        rng = np.random.default_rng(600 + run)
        est = BatchEstimator(case, window_samples=100, power_std_W=1.0e5, refit_interval_s=math.inf,
                             weights=np.ones(9), direction_errors_white=True)
        feed_series(est, _series(case, rng, np.r_[[20.0] * 3, [10.0] * 3, [0.0] * 3], n=100))
        e = est.estimate()
        z.append((e.mean[:2] - TRUTH[:2]) / e.std[:2])
    z = np.array(z)
    assert np.all(np.abs(z.mean(axis=0)) < 0.7)
    assert np.all((z.std(axis=0) > 0.6) & (z.std(axis=0) < 1.5))


def test_estimate_refits_lazily_and_update_on_schedule(case):
    rng = np.random.default_rng(57)
    ds = _series(case, rng, n=40, dt=1.0)
    est = BatchEstimator(case, refit_interval_s=10.0)
    fits = []
    for k in range(40):
        e = est.update(float(k), ds["power"].values[k], np.zeros(9))
        fits.append(e.time_s)
    assert sorted(set(fits)) == [0.0, 10.0, 20.0, 30.0]
    assert est.estimate().time_s == 39.0
    direction_only = est.update(39.0, None, np.zeros(9), wind_directions_deg=np.full(9, 275.0))
    assert direction_only.time_s == 39.0
    assert est.estimate().wind_direction_deg == pytest.approx(275.0)


def test_fit_without_data_raises(case):
    est = BatchEstimator(case)
    with pytest.raises(InputError, match="window"):
        est.fit()
    e = est.estimate()
    assert e.diagnostics["fitted"] is False and e.time_s is None


@pytest.mark.parametrize("kwargs, field", [
    ({"weights": np.ones(8)}, "weights"),
    ({"ti_bounds": (0.5, 0.1)}, "ti_bounds"),
    ({"power_std_W": 0.0}, "power_std_W"),
    ({"refit_interval_s": -1.0}, "refit_interval_s"),
    ({"relative_step": 0.5}, "relative_step"),
])
def test_bad_settings_raise_input_error(case, kwargs, field):
    with pytest.raises(InputError) as info:
        BatchEstimator(case, **kwargs)
    assert info.value.field == field
