"""Scenario discretisations: the paper's 5-point rule, Gauss-Hermite, and posterior sigma points,
grids and samples."""

from __future__ import annotations

import numpy as np
import pytest

from robustwf.errors import InputError
from robustwf.optimization.scenarios import (
    Scenarios,
    posterior_scenarios,
    wind_direction_points,
    wind_direction_scenarios,
)
from robustwf.solver import Inflow


def test_paper_points_sigma_2():
    offsets, weights = wind_direction_points(2.0)
    np.testing.assert_allclose(offsets, [-4.0, -2.0, 0.0, 2.0, 4.0])
    np.testing.assert_allclose(weights, [0.0545, 0.2442, 0.4026, 0.2442, 0.0545], atol=5e-5)
    assert weights.sum() == pytest.approx(1.0)


def test_paper_points_equal_uncertain_floris_model_weights():
    floris = pytest.importorskip("floris")
    ufm = floris.UncertainFlorisModel.__new__(floris.UncertainFlorisModel)
    for sigma in (0.5, 2.0, 3.0):
        offsets, weights = wind_direction_points(sigma)
        points = [-2 * sigma, -sigma, 0.0, sigma, 2 * sigma]
        np.testing.assert_allclose(offsets, points)
        np.testing.assert_allclose(weights, ufm._get_weights(sigma, points), rtol=1e-14)


@pytest.mark.parametrize("method", ["paper", "gauss-hermite"])
def test_zero_sigma_is_one_scenario(method):
    offsets, weights = wind_direction_points(0.0, n=5, method=method)
    assert offsets.tolist() == [0.0] and weights.tolist() == [1.0]


@pytest.mark.parametrize("n", [3, 5, 7])
def test_gauss_hermite_matches_normal_moments(n):
    sigma = 3.0
    x, w = wind_direction_points(sigma, n=n, method="gauss-hermite")
    assert w.sum() == pytest.approx(1.0)
    assert w @ x == pytest.approx(0.0, abs=1e-12)
    assert w @ x**2 == pytest.approx(sigma**2)
    if 2 * n - 1 >= 4:
        assert w @ x**4 == pytest.approx(3 * sigma**4)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"sigma": -1.0}, "sigma"),
        ({"sigma": float("nan")}, "sigma"),
        ({"sigma": 2.0, "n": 0}, "n"),
        ({"sigma": 2.0, "method": "trapezoid"}, "method"),
        ({"sigma": 2.0, "width": 0.0}, "width"),
    ],
)
def test_wind_direction_points_bad_input(kwargs, field):
    with pytest.raises(InputError) as info:
        wind_direction_points(**kwargs)
    assert info.value.field == field


def test_wind_direction_scenarios_copy_the_inflow():
    inflow = Inflow(7.0, 355.0, 0.08, air_density=1.17, shear_exponent=0.1, reference_height=80.0)
    sc = wind_direction_scenarios(inflow, 4.0, n=3)
    np.testing.assert_allclose(sc.wind_direction, [347.0, 355.0, 3.0])
    np.testing.assert_allclose(sc.wind_direction_offset, [-8.0, 0.0, 8.0])
    assert sc.nominal_wind_direction == 355.0
    assert sc.air_density == 1.17 and sc.shear_exponent == 0.1 and sc.reference_height == 80.0
    u, wd, ti = sc.inflow(repeat=2).arrays()
    assert u.shape == (6,) and np.all(u == 7.0) and np.all(ti == 0.08)
    np.testing.assert_allclose(wd, [347.0, 355.0, 3.0] * 2)


def test_wind_direction_scenarios_need_one_nominal_condition():
    with pytest.raises(InputError):
        wind_direction_scenarios(Inflow(wind_speed=[7.0, 8.0]), 2.0)
    with pytest.raises(InputError):
        wind_direction_scenarios({"wind_speed": 8.0}, 2.0)


def test_scenarios_validate_and_normalise():
    sc = Scenarios([8.0, 9.0], [270.0, 275.0], [0.06, 0.06], [2.0, 2.0], 270.0)
    np.testing.assert_allclose(sc.weights, [0.5, 0.5])
    with pytest.raises(InputError):
        Scenarios([8.0, 9.0], [270.0, 275.0], [0.06, 0.06], [1.0, -0.5], 270.0)
    with pytest.raises(InputError):
        Scenarios([8.0, np.nan], [270.0, 275.0], [0.06, 0.06], [1.0, 1.0], 270.0)
    with pytest.raises(InputError):
        Scenarios([8.0], [270.0, 275.0], [0.06, 0.06], [1.0, 1.0], 270.0)
    with pytest.raises(InputError):
        Scenarios([8.0], [270.0], [1.5], [1.0], 270.0)


def _moments(sc: Scenarios) -> tuple[np.ndarray, np.ndarray]:
    pts = np.stack([sc.wind_speed, sc.turbulence_intensity, sc.wind_direction], axis=1)
    mean = sc.weights @ pts
    dev = pts - mean
    return mean, (sc.weights[:, None] * dev).T @ dev


MEAN = np.array([8.1, 0.07, 272.0])
COV = np.array([[0.09, 0.001, 0.3], [0.001, 1e-4, 0.0], [0.3, 0.0, 4.0]])


@pytest.mark.parametrize("method, size", [("sigma-points", 7), ("gauss-hermite", 27)])
def test_posterior_points_match_mean_and_covariance(method, size):
    sc = posterior_scenarios(MEAN, COV, method)
    assert sc.n_scenarios == size
    mean, cov = _moments(sc)
    np.testing.assert_allclose(mean, MEAN, rtol=1e-12)
    np.testing.assert_allclose(cov, COV, rtol=1e-9, atol=1e-12)
    assert sc.nominal_wind_direction == pytest.approx(272.0)


def test_sigma_points_kappa_sets_spread_and_weights():
    sc = posterior_scenarios([8.0, 0.06, 270.0], np.diag([0.0, 0.0, 4.0]), kappa=1.0)
    order = np.argsort(sc.wind_direction_offset)
    np.testing.assert_allclose(sc.wind_direction_offset[order], [-4.0, 0.0, 4.0])
    np.testing.assert_allclose(sc.weights[order], [0.125, 0.75, 0.125])
    with pytest.raises(InputError):
        posterior_scenarios([8.0, 0.06, 270.0], np.diag([0.0, 0.0, 4.0]), kappa=-0.5)


def test_posterior_accepts_an_estimate_object():
    class Estimate:
        mean = MEAN
        covariance = COV

    a = posterior_scenarios(Estimate())
    b = posterior_scenarios(MEAN, COV)
    np.testing.assert_array_equal(a.wind_direction, b.wind_direction)
    np.testing.assert_array_equal(a.weights, b.weights)


def test_posterior_samples_are_reproducible_without_global_state():
    a = posterior_scenarios(MEAN, COV, "samples", n_samples=50, rng=3)
    b = posterior_scenarios(MEAN, COV, "samples", n_samples=50, rng=np.random.default_rng(3))
    np.testing.assert_array_equal(np.sort(a.wind_speed), np.sort(b.wind_speed))
    assert a.n_scenarios == 50
    np.testing.assert_allclose(a.weights, 1 / 50)


def test_posterior_clips_to_physical_ranges():
    sc = posterior_scenarios([8.0, 0.01, 270.0], np.diag([1.0, 1e-4, 1.0]))
    assert np.all(sc.turbulence_intensity >= 0.0)
    assert sc.turbulence_intensity.min() == 0.0


@pytest.mark.parametrize(
    "mean, cov",
    [
        ([8.0, 0.06], np.eye(3)),
        ([8.0, 0.06, 270.0], np.eye(2)),
        ([8.0, 0.06, np.nan], np.eye(3)),
        ([8.0, 0.06, 270.0], [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]),
        ([8.0, 0.06, 270.0], np.diag([1.0, -1.0, 1.0])),
    ],
)
def test_posterior_bad_input(mean, cov):
    with pytest.raises(InputError):
        posterior_scenarios(mean, cov)


def test_posterior_needs_a_covariance():
    with pytest.raises(InputError):
        posterior_scenarios([8.0, 0.06, 270.0])
    with pytest.raises(InputError):
        posterior_scenarios(MEAN, COV, "unscented-ish")


def test_posterior_from_the_estimators_estimate():
    result = pytest.importorskip("robustwf.estimation.result")
    est = result.Estimate(
        wind_speed_m_s=8.1, turbulence_intensity=0.07, wind_direction_deg=272.0, covariance=COV
    )
    sc = posterior_scenarios(est)
    mean, cov = _moments(sc)
    np.testing.assert_allclose(mean, MEAN, rtol=1e-12)
    np.testing.assert_allclose(cov, COV, rtol=1e-9, atol=1e-12)


def test_posterior_across_north_wraps_directions():
    sc = posterior_scenarios([8.0, 0.06, 359.0], np.diag([0.0, 0.0, 4.0]))
    assert sc.nominal_wind_direction == 359.0
    np.testing.assert_allclose(np.sort(sc.wind_direction_offset), [-4.0, 0.0, 4.0])
    assert np.all((sc.wind_direction >= 0.0) & (sc.wind_direction < 360.0))
