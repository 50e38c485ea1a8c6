"""Oracle tests of the batched, robust UKF core: on linear problems it equals the linear Kalman
filter (filterpy's KalmanFilter), also with an angle state that crosses 0/360 deg."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from robustwf.conventions import angle_difference, wrap_360
from robustwf.errors import InputError
from robustwf.estimation.robust_ukf import RobustUKF, condition_covariance, robust_sqrt


def _linear_problem(rng: np.random.Generator, n: int, m: int):
    F = np.eye(n) + 0.1 * rng.standard_normal((n, n))
    H = rng.standard_normal((m, n))
    a = rng.standard_normal((n, n))
    Q = 0.01 * (a @ a.T + np.eye(n))
    b = rng.standard_normal((m, m))
    R = 0.1 * (b @ b.T + np.eye(m))
    return F, H, Q, R


@pytest.mark.parametrize("reversed_sqrt", [False, True])
@pytest.mark.parametrize("alpha, beta, kappa", [(1.0, 2.0, 0.0), (0.5, 2.0, 1.0), (1e-2, 2.0, 0.0)])
@pytest.mark.parametrize("n, m", [(2, 1), (3, 4)])
def test_ukf_equals_kalman_filter_on_linear_problem(n, m, alpha, beta, kappa, reversed_sqrt):
    rng = np.random.default_rng(7)
    F, H, Q, R = _linear_problem(rng, n, m)
    kf = KalmanFilter(dim_x=n, dim_z=m)
    kf.F, kf.H, kf.Q, kf.R = F, H, Q, R
    kf.x = rng.standard_normal(n)
    kf.P = np.eye(n)
    ukf = RobustUKF(n, m, hx_batch=lambda s: s @ H.T, fx=lambda x, dt: F @ x,
                    alpha=alpha, beta=beta, kappa=kappa,
                    sqrt_order=np.arange(n)[::-1] if reversed_sqrt else None)
    ukf.Q, ukf.R = Q, R
    ukf.x, ukf.P = kf.x.copy(), kf.P.copy()
    x_true = rng.standard_normal(n)
    for _ in range(30):
        x_true = F @ x_true + rng.multivariate_normal(np.zeros(n), Q)
        z = H @ x_true + rng.multivariate_normal(np.zeros(m), R)
        kf.predict()
        ukf.predict()
        np.testing.assert_allclose(ukf.x, kf.x, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(ukf.P, kf.P, rtol=1e-8, atol=1e-10)
        kf.update(z)
        info = ukf.update(z)
        np.testing.assert_allclose(ukf.x, kf.x, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(ukf.P, kf.P, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(info.innovation, kf.y, rtol=1e-8, atol=1e-10)
        assert info.used.all() and not info.gated.any()


def test_missing_component_equals_kalman_filter_without_it():
    rng = np.random.default_rng(3)
    n, m = 3, 4
    F, H, Q, R = _linear_problem(rng, n, m)
    R = np.diag(np.diag(R))
    keep = np.array([0, 2, 3])
    kf = KalmanFilter(dim_x=n, dim_z=keep.size)
    kf.F, kf.H, kf.Q, kf.R = F, H[keep], Q, R[np.ix_(keep, keep)]
    kf.x, kf.P = np.zeros(n), np.eye(n)
    ukf = RobustUKF(n, m, hx_batch=lambda s: s @ H.T, fx=lambda x, dt: F @ x)
    ukf.Q, ukf.R, ukf.x, ukf.P = Q, R, np.zeros(n), np.eye(n)
    for _ in range(10):
        z = rng.standard_normal(m)
        kf.predict()
        ukf.predict()
        kf.update(z[keep])
        z_missing = z.copy()
        z_missing[1] = np.nan
        info = ukf.update(z_missing)
        np.testing.assert_allclose(ukf.x, kf.x, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(ukf.P, kf.P, rtol=1e-8, atol=1e-10)
        assert info.used.tolist() == [True, False, True, True]
        assert np.isnan(info.innovation[1])


def test_all_missing_leaves_the_prediction_unchanged():
    ukf = RobustUKF(2, 2, hx_batch=lambda s: s)
    ukf.x, ukf.P = np.array([1.0, 2.0]), np.eye(2)
    ukf.predict()
    x, P = ukf.x.copy(), ukf.P.copy()
    info = ukf.update(np.array([np.nan, np.nan]))
    assert info.n_used == 0 and np.isnan(info.nis)
    np.testing.assert_array_equal(ukf.x, x)
    np.testing.assert_array_equal(ukf.P, P)


def test_angle_state_across_north_equals_unwrapped_kalman_filter():
    """A constant-rate direction that crosses 360 deg, measured directly (an angle) and through
    a linear combination: the UKF on the circle equals the KF on the unwrapped line."""
    rng = np.random.default_rng(11)
    dt = 1.0
    F = np.array([[1.0, dt], [0.0, 1.0]])
    H = np.array([[1.0, 0.0], [0.0, 1.0]])
    Q = np.diag([0.05, 0.01])
    R = np.diag([4.0, 0.5])
    kf = KalmanFilter(dim_x=2, dim_z=2)
    kf.F, kf.H, kf.Q, kf.R = F, H, Q, R
    kf.x, kf.P = np.array([350.0, 1.0]), np.diag([9.0, 1.0])

    def fx(x, dt):
        out = F @ x
        out[0] = wrap_360(out[0])
        return out

    ukf = RobustUKF(2, 2, hx_batch=lambda s: s.copy(), fx=fx, angle_states=(0,),
                    angle_measurements=(0,))
    ukf.Q, ukf.R, ukf.x, ukf.P = Q, R, kf.x.copy(), kf.P.copy()
    truth = np.array([350.0, 1.0])
    for _ in range(40):
        truth = F @ truth
        z = H @ truth + rng.multivariate_normal(np.zeros(2), R)
        kf.predict()
        ukf.predict()
        kf.update(z)
        ukf.update(np.array([wrap_360(z[0]), z[1]]))
        assert 0.0 <= ukf.x[0] < 360.0
        assert abs(angle_difference(ukf.x[0], kf.x[0])) < 1e-8
        np.testing.assert_allclose(ukf.x[1], kf.x[1], rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(ukf.P, kf.P, rtol=1e-8, atol=1e-10)
    assert kf.x[0] > 360.0  # the run did cross north


def test_gate_rejects_one_outlier_and_releases_for_a_common_change():
    ukf = RobustUKF(1, 5, hx_batch=lambda s: np.repeat(s, 5, axis=1), gate_sigma=4.0)
    ukf.x, ukf.P, ukf.R = np.array([0.0]), np.eye(1) * 0.01, np.eye(5) * 0.01
    info = ukf.update(np.array([0.0, 0.05, -0.05, 0.02, 5.0]))
    assert info.gated.tolist() == [False, False, False, False, True]
    assert abs(ukf.x[0]) < 0.05
    ukf.x, ukf.P = np.array([0.0]), np.eye(1) * 0.01
    info = ukf.update(np.full(5, 3.0))
    assert info.gate_released and not info.gated.any()
    assert ukf.x[0] > 2.0


def test_robust_sqrt_falls_back_for_semidefinite_and_indefinite_matrices():
    rng = np.random.default_rng(0)
    a = rng.standard_normal((3, 3))
    spd = a @ a.T + np.eye(3)
    u = robust_sqrt(spd)
    np.testing.assert_allclose(u.T @ u, spd, rtol=1e-12)
    v = rng.standard_normal(3)
    singular = np.outer(v, v)
    u = robust_sqrt(singular)
    np.testing.assert_allclose(u.T @ u, singular, atol=1e-12)
    indefinite = np.diag([1.0, -1e-9, 2.0])
    u = robust_sqrt(indefinite)
    np.testing.assert_allclose(u.T @ u, np.diag([1.0, 0.0, 2.0]), atol=1e-12)


def test_ordered_sqrt_puts_the_first_component_on_its_regression_line():
    rng = np.random.default_rng(3)
    a = rng.standard_normal((3, 3))
    cov = a @ a.T + np.eye(3)
    ukf = RobustUKF(3, 1, hx_batch=lambda s: s[:, :1], sqrt_order=(2, 0, 1))
    u = ukf.sqrt(cov)
    np.testing.assert_allclose(u.T @ u, cov, rtol=1e-12)
    np.testing.assert_allclose(u[0], cov[2] / np.sqrt(cov[2, 2]), rtol=1e-12)
    np.testing.assert_allclose(u[1:, 2], 0.0, atol=1e-12)
    sigmas = ukf.sigma_points(np.zeros(3), cov)
    spread = ukf.sigma_spread
    np.testing.assert_allclose(sigmas[1], spread * cov[2] / np.sqrt(cov[2, 2]), rtol=1e-12)
    with pytest.raises(InputError, match="sqrt_order"):
        RobustUKF(3, 1, hx_batch=lambda s: s[:, :1], sqrt_order=(0, 0, 1))


def test_condition_covariance_symmetrises_floors_and_caps():
    c = np.array([[1.0, 0.999999999], [1.0, 1.0]])
    out = condition_covariance(c, floor=1e-6)
    np.testing.assert_allclose(out, out.T)
    assert np.linalg.eigvalsh(out).min() >= 1e-6 * (1 - 1e-9)
    scale = np.array([2.0, 0.1])
    big = np.diag([100.0, 1.0])
    capped = condition_covariance(big, scale, ceiling=1.0)
    assert capped[0, 0] <= 4.0 * (1 + 1e-12) and capped[1, 1] <= 0.01 * (1 + 1e-12)
    ok = np.diag([1.0, 0.001])
    np.testing.assert_array_equal(condition_covariance(ok, scale, ceiling=1.0), ok)
    nan = condition_covariance(np.full((2, 2), np.nan), scale, ceiling=1.0)
    assert np.all(np.isfinite(nan)) and np.all(np.linalg.eigvalsh(nan) > 0)


def test_filter_composes_filterpy_and_validates_its_state():
    from filterpy.kalman import UnscentedKalmanFilter

    ukf = RobustUKF(2, 1)
    assert not isinstance(ukf, UnscentedKalmanFilter)
    for name, value in (("x", np.zeros(3)), ("P", np.eye(3)), ("Q", np.full((2, 2), np.nan)),
                        ("R", np.eye(2))):
        with pytest.raises(InputError) as info:
            setattr(ukf, name, value)
        assert info.value.field == name
    ukf.x = [1.0, 2.0]
    assert ukf.x.dtype == float
    with pytest.raises(InputError) as info:
        ukf.update(np.array([1.0]))
    assert info.value.field == "hx_batch"
    info = ukf.update(np.array([1.0]), hx_batch=lambda s: s[:, :1])
    assert info.n_used == 1


def test_sigma_points_of_an_angle_state_are_wrapped():
    ukf = RobustUKF(2, 1, angle_states=(0,))
    sigmas = ukf.sigma_points(np.array([359.0, 0.0]), np.diag([4.0, 1.0]))
    assert np.all((sigmas[:, 0] >= 0.0) & (sigmas[:, 0] < 360.0))
    np.testing.assert_allclose(angle_difference(sigmas[1:, 0], 359.0),
                               [2 * np.sqrt(2.0), 0.0, -2 * np.sqrt(2.0), 0.0], atol=1e-12)
