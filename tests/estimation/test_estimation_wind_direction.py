"""Wind-direction fusion: sigma/sqrt(N_t) by Monte Carlo, the wrap at 0/360 deg, faulty sensors,
and the sequential tracker on a drifting direction."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robustwf.conventions import angle_difference, wrap_360
from robustwf.errors import InputError
from robustwf.estimation import (
    WindDirectionEstimator,
    WindDirectionFuser,
    circular_mean,
    circular_median,
    fuse_wind_directions,
    random_walk,
)

N_MC = 20000


def _monte_carlo(truth, rng, std=6.0, n_t=9, offset=None, gate_sigma=3.5, stuck=None):
    """Fused-direction errors [deg] of N_MC independent draws, vectorised over draws."""
    phi = truth + std * rng.standard_normal((N_MC, n_t))
    if offset is not None:
        phi = phi + offset
    if stuck is not None:
        phi[:, stuck[0]] = stuck[1]
    fused = fuse_wind_directions(wrap_360(phi), std, gate_sigma).wind_direction_deg
    return angle_difference(fused, truth)


def test_circular_mean_and_median_across_north():
    assert circular_mean([350.0, 10.0]) == 0.0  # exactly, not 360
    assert abs(angle_difference(circular_mean([359.0, 1.0, np.nan]), 0.0)) < 1e-9
    weighted = circular_mean([350.0, 20.0], weights=[2.0, 1.0])
    assert 359.0 < weighted < 360.0  # the weighted mean of -10 and 20 deg is near -0.1 deg
    assert np.isnan(circular_mean([np.nan, np.nan]))
    assert circular_median([350.0, 358.0, 3.0, 5.0, 170.0]) == 3.0
    means = circular_mean(np.array([[350.0, 10.0], [90.0, 100.0]]), axis=-1)
    np.testing.assert_allclose(means, [0.0, 95.0], atol=1e-9)


@pytest.mark.parametrize("gate_sigma", [None, 3.5])
def test_fused_std_is_sigma_over_sqrt_n_monte_carlo(gate_sigma):
    rng = np.random.default_rng(1)
    errors = _monte_carlo(270.0, rng, gate_sigma=gate_sigma)
    assert abs(errors.mean()) < 0.05  # 3.5 standard errors of the mean (2/sqrt(N_MC) = 0.014)
    assert errors.std() == pytest.approx(6.0 / 3.0, rel=0.02)
    assert fuse_wind_directions(np.full(9, 270.0), 6.0).std_deg == pytest.approx(2.0)


@pytest.mark.parametrize("truth", [0.0, 359.0, 1.5, 180.0])
def test_fusion_survives_the_wrap(truth):
    rng = np.random.default_rng(2)
    errors = _monte_carlo(truth, rng)
    assert abs(errors.mean()) < 0.05
    assert errors.std() == pytest.approx(2.0, rel=0.03)


def test_weighted_form_for_unequal_sensors():
    std = np.array([2.0, 4.0, 8.0])
    fused = fuse_wind_directions([10.0, 20.0, 30.0], std, gate_sigma=None)
    w = std**-2
    assert fused.std_deg == pytest.approx(w.sum() ** -0.5)
    assert fused.wind_direction_deg == pytest.approx(
        float(circular_mean([10.0, 20.0, 30.0], w)), abs=1e-9)
    rng = np.random.default_rng(3)
    phi = 100.0 + std * rng.standard_normal((N_MC, 3))
    est = fuse_wind_directions(phi, std, None).wind_direction_deg
    assert (est - 100.0).std() == pytest.approx(w.sum() ** -0.5, rel=0.03)


@pytest.mark.parametrize("fault", ["offset", "stuck"])
def test_one_faulty_turbine_does_not_drag_the_estimate(fault):
    rng = np.random.default_rng(4)
    truth = 358.0
    if fault == "offset":
        offset = np.zeros(9)
        offset[4] = 40.0
        errors = _monte_carlo(truth, rng, offset=offset)
    else:
        errors = _monte_carlo(truth, rng, stuck=(2, 300.0))
    assert abs(errors.mean()) < 0.1
    assert errors.std() == pytest.approx(6.0 / np.sqrt(8.0), rel=0.05)
    without_gate = _monte_carlo(truth, rng, offset=np.r_[np.zeros(4), 40.0, np.zeros(4)],
                                gate_sigma=None)
    pull = np.rad2deg(np.arctan2(np.sin(np.deg2rad(40.0)), 8.0 + np.cos(np.deg2rad(40.0))))
    assert without_gate.mean() == pytest.approx(pull, abs=0.1)  # what the gate prevents


def test_stacked_fusion_equals_row_by_row():
    rng = np.random.default_rng(8)
    phi = wrap_360(5.0 + 8.0 * rng.standard_normal((50, 9)))
    phi[::7, 3] += 60.0
    phi[::5, 1] = np.nan
    stacked = fuse_wind_directions(phi)
    for i in range(phi.shape[0]):
        one = fuse_wind_directions(phi[i])
        assert one.wind_direction_deg == pytest.approx(stacked.wind_direction_deg[i], abs=1e-12)
        assert one.std_deg == pytest.approx(stacked.std_deg[i])
        np.testing.assert_array_equal(one.inliers, stacked.inliers[i])
        assert one.iterations == stacked.iterations[i]


def test_fusion_reports_rejected_sensor_and_handles_missing():
    phi = np.array([270.0, 271.0, 269.0, np.nan, 310.0, 270.5, 268.0, 272.0, 270.0])
    fused = fuse_wind_directions(phi, 6.0)
    assert fused.rejected.tolist() == [False] * 4 + [True] + [False] * 4
    assert not fused.inliers[3] and np.isnan(fused.residuals_deg[3])
    assert fused.n_used == 7
    assert fused.std_deg == pytest.approx(6.0 / np.sqrt(7.0))


def test_fusion_input_errors():
    with pytest.raises(InputError, match="directions_deg"):
        fuse_wind_directions([np.nan, np.nan])
    with pytest.raises(InputError, match="std_deg"):
        fuse_wind_directions([1.0, 2.0], std_deg=[1.0, -1.0])
    with pytest.raises(InputError, match="gate_sigma"):
        fuse_wind_directions([1.0, 2.0], gate_sigma=0.0)


@settings(max_examples=50, deadline=None)
@given(st.floats(0.0, 360.0, exclude_max=True), st.integers(0, 2**32 - 1))
def test_fusion_is_rotation_equivariant(shift, seed):
    rng = np.random.default_rng(seed)
    phi = wrap_360(200.0 + 6.0 * rng.standard_normal(9))
    a = fuse_wind_directions(phi).wind_direction_deg
    b = fuse_wind_directions(wrap_360(phi + shift)).wind_direction_deg
    assert abs(angle_difference(b, wrap_360(a + shift))) < 1e-6


def test_fuser_flags_a_persistent_small_offset():
    """A 12 deg offset is below the per-sample gate (3.5 x 6 = 21 deg) but is found over time."""
    rng = np.random.default_rng(5)
    fuser = WindDirectionFuser(9, 6.0)
    errors = []
    for k in range(3000):
        truth = 270.0 + 5.0 * np.sin(k / 300.0)
        phi = truth + 6.0 * rng.standard_normal(9)
        phi[6] += 12.0
        errors.append(angle_difference(fuser.fuse(phi).wind_direction_deg, truth))
    assert fuser.faulty_.tolist() == [False] * 6 + [True] + [False] * 2
    assert abs(np.mean(errors[200:])) < 0.15


def test_sequential_estimator_tracks_a_drifting_direction_across_north(case):
    rng = np.random.default_rng(6)
    n, dt, q = 2000, 1.0, 0.1
    truth = wrap_360(random_walk(rng, n, 355.0, q, dt) + np.linspace(0.0, 20.0, n))
    est = WindDirectionEstimator(case, random_walk_deg_per_sqrt_s=0.15)
    errors, stds = [], []
    for k in range(n):
        phi = truth[k] + 6.0 * rng.standard_normal(9)
        if k % 7 == 0:
            phi[rng.integers(9)] = np.nan
        phi[1] = 180.0  # one vane stuck
        e = est.update(k * dt, wind_directions_deg=wrap_360(phi))
        errors.append(angle_difference(e.wind_direction_deg, truth[k]))
        stds.append(e.wind_direction_deg_std)
    errors, stds = np.array(errors[100:]), np.array(stds[100:])
    steady = np.sqrt(np.sqrt(0.15**2 * dt * (6.0**2 / 8)))  # random-walk KF steady state
    assert np.sqrt(np.mean(errors**2)) < 1.5 * steady
    assert np.sqrt(np.mean(errors**2)) < 6.0 / np.sqrt(8.0)  # better than one fused sample
    assert np.mean(errors**2 / stds**2) == pytest.approx(1.0, abs=0.35)  # consistent
    assert est.estimate().diagnostics["estimated"] == ["wind_direction"]
    hist = est.history()
    assert hist.sizes["time"] == n and hist["wind_direction"].attrs["units"] == "deg"


def test_sequential_estimator_restarts_after_a_jump(case):
    rng = np.random.default_rng(7)
    est = WindDirectionEstimator(case, max_consecutive_rejections=3)
    for k in range(200):
        truth = 270.0 if k < 100 else 320.0
        e = est.update(float(k), wind_directions_deg=truth + 6.0 * rng.standard_normal(9))
    assert abs(angle_difference(e.wind_direction_deg, 320.0)) < 2.0
    hist = est.history()
    assert hist["n_used"].min() >= 8


def test_sequential_estimator_predicts_without_measurement(case):
    est = WindDirectionEstimator(case, initial_direction_deg=10.0, initial_std_deg=2.0,
                                 random_walk_deg_per_sqrt_s=0.5)
    e0 = est.update(0.0)
    e1 = est.update(100.0, wind_directions_deg=np.full(9, np.nan))
    assert e1.wind_direction_deg == pytest.approx(10.0)
    expected = e0.wind_direction_deg_std**2 + 0.5**2 * 100
    assert e1.wind_direction_deg_std**2 == pytest.approx(expected)
    with pytest.raises(InputError, match="time_s"):
        est.update(50.0)
