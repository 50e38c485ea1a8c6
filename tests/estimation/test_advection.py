"""Each turbine's own inflow over a window (robustwf.estimation.advection) and the batch
estimator's ``inflow="advected"`` fit that uses it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import trapezoid

from robustwf.cases import load_case
from robustwf.conventions import heading_from_yaw
from robustwf.errors import InputError
from robustwf.estimation import make_estimator
from robustwf.estimation.advection import (
    advected_directions,
    advected_speed_ratios,
    advection_lags_s,
    delayed_setpoints,
    front_row,
    wake_delays_s,
    window_mean_std,
)
from robustwf.estimation.base import PowerModel

X = np.array([868.0, 868.0, 868.0, 1500.0, 1500.0, 1500.0, 2132.0, 2132.0, 2132.0])
Y = np.array([1120.8, 1500.0, 1879.2] * 3)


def test_lags_follow_the_rows_downstream_for_either_direction():
    lags = advection_lags_s(X, Y, 270.0, 8.0)
    np.testing.assert_allclose(lags, np.repeat([0.0, 632.0 / 8.0, 1264.0 / 8.0], 3), atol=1e-9)
    np.testing.assert_allclose(advection_lags_s(X, Y, 90.0, 8.0), lags[::-1], atol=1e-9)
    # wind from the north: the row at the largest y is upstream
    np.testing.assert_allclose(advection_lags_s(X, Y, 0.0, 4.0)[:3],
                               [(1879.2 - 1120.8) / 4.0, (1879.2 - 1500.0) / 4.0, 0.0], atol=1e-9)
    assert front_row(X, Y, 270.0, 126.4).tolist() == [True] * 3 + [False] * 6
    assert front_row(X, Y, 90.0, 126.4).tolist() == [False] * 6 + [True] * 3
    with pytest.raises(InputError, match="wind_speed_m_s"):
        advection_lags_s(X, Y, 270.0, 0.0)


def _series(duration_s: float = 900.0, dt: float = 0.5):
    t = np.arange(0.0, duration_s, dt)
    u = 8.0 + 0.8 * np.sin(2 * np.pi * t / 410.0)  # front-row speed, any unit
    return t, u


def test_speed_ratios_read_the_front_row_back_by_each_lag():
    t, u = _series()
    lags = advection_lags_s(X, Y, 270.0, 8.0)
    front = front_row(X, Y, 270.0, 126.4)
    yaw = np.zeros((t.size, 9))
    yaw[:, 0] = 20.0  # a yawed front turbine: its power is corrected by cos(gamma)**pP
    powers = np.outer(u**3, np.ones(9)) * 1.0e3
    powers[:, 0] *= np.cos(np.deg2rad(20.0)) ** 1.88
    powers[:, 3:] = np.nan  # the waked turbines' own powers are not read
    ratios = advected_speed_ratios(t, powers, yaw, lags, front, 300.0, 1.88)
    window = t > t[-1] - 300.0
    expected = [np.interp(t[window] - lag, t, u).mean() / u[window].mean() for lag in lags]
    np.testing.assert_allclose(ratios, expected, rtol=1e-12)
    assert ratios[6] != pytest.approx(1.0, abs=1e-3)  # the test has a speed change to find


@pytest.mark.parametrize("mean", [270.0, 359.0])
def test_directions_align_every_turbines_readings_into_one_upstream_series(mean):
    t, _ = _series()
    lags = advection_lags_s(X, Y, 270.0, 8.0)

    def upstream(tau):
        return mean + 6.0 * np.sin(2 * np.pi * tau / 500.0)

    readings = np.column_stack([upstream(t - lag) for lag in lags]) % 360.0
    got = advected_directions(t, readings, lags, 300.0)
    window = t > t[-1] - 300.0
    expected = np.array([upstream(t[window] - lag).mean() for lag in lags]) % 360.0
    np.testing.assert_allclose((got - expected + 180.0) % 360.0 - 180.0, 0.0, atol=1e-9)
    # independent reading errors average over the turbines: the aligned estimate of a
    # downstream turbine is closer to the truth than its own readings' window mean
    rng = np.random.default_rng(0)
    noisy = readings + rng.normal(0.0, 3.0, size=(1, 9))  # a fixed bias per turbine
    got = advected_directions(t, noisy, lags, 300.0)
    own = noisy[window].mean(axis=0)
    err_aligned = np.abs((got - expected + 180.0) % 360.0 - 180.0)
    err_own = np.abs((own - expected + 180.0) % 360.0 - 180.0)
    assert np.sqrt(np.mean(err_aligned[3:] ** 2)) < np.sqrt(np.mean(err_own[3:] ** 2))


def test_window_mean_std_of_an_ou_error_equals_the_double_integral():
    tau, window = 60.0, 300.0
    s = np.linspace(0.0, window, 1201)
    kernel = np.exp(-np.abs(s[:, None] - s[None, :]) / tau)
    variance = trapezoid(trapezoid(kernel, s, axis=1), s) / window**2
    assert window_mean_std(6.0, tau, window) == pytest.approx(6.0 * np.sqrt(variance), rel=1e-4)
    assert window_mean_std(6.0, None, window) == 6.0
    assert window_mean_std(6.0, 1e-3, window) < 0.02
    with pytest.raises(InputError, match="tau_s"):
        window_mean_std(6.0, 0.0, window)


def test_local_powers_under_a_uniform_inflow_equal_the_farm_solve(acc2019):
    model = PowerModel(acc2019, "heading")
    headings = heading_from_yaw(np.array([[20.0] * 3 + [10.0] * 3 + [0.0] * 3]), 272.0)
    states = np.array([[8.0, 0.07, 272.0]])
    expected = model.powers(states, headings)
    got = model.local_powers([8.0], [0.07], np.full((1, 9), 272.0), np.ones(9), headings)
    np.testing.assert_allclose(got, expected, rtol=1e-12)


def _advected_case(fit_direction: bool):
    case = load_case("acc2019")
    return dataclasses.replace(case, sections={
        **case.sections,
        "estimator": {"batch": {"inflow": "advected", "fit_direction": fit_direction,
                                "direction_error_tau_s": 60.0}}})


@pytest.mark.parametrize("fit_direction", [False, True])
def test_advected_fit_recovers_the_inflow_its_own_surrogate_made(fit_direction):
    """Powers from the surrogate itself under a steady inflow (true I = 0.08, U = 7.6, 272 deg):
    the fit returns them; with the readings 1 deg off, only the direction fit corrects it."""
    case = _advected_case(fit_direction)
    est = make_estimator("batch", case)
    assert est.wants_direction_series and est.history_s > est.window_s
    yaw = np.array([20.0] * 3 + [12.0] * 3 + [0.0] * 3)  # relative to the nominal 270 deg
    heading = heading_from_yaw(yaw, 270.0)
    truth = PowerModel(case, "heading").local_powers([7.6], [0.08], np.full((1, 9), 272.0),
                                                     np.ones(9), heading[None, :])[0]
    rng = np.random.default_rng(1)
    bias = 1.0
    for t in np.arange(0.0, 600.0, 1.0):
        est.update(t, truth * (1.0 + 0.002 * rng.standard_normal(9)), yaw,
                   wind_directions_deg=np.full(9, 272.0 + bias))
    e = est.estimate()
    assert e.diagnostics["direction_source"] == "advected readings"
    if fit_direction:
        assert e.turbulence_intensity == pytest.approx(0.08, abs=0.004)
        assert e.wind_speed_m_s == pytest.approx(7.6, abs=0.02)
        assert e.wind_direction_deg == pytest.approx(272.0, abs=0.3)
        assert e.diagnostics["direction_offset_deg"] == pytest.approx(-bias, abs=0.3)
    else:
        assert e.wind_direction_deg == pytest.approx(272.0 + bias, abs=1e-6)
        assert abs(e.turbulence_intensity - 0.08) > 0.004  # the 1-deg error moves the fit
    assert np.all(np.isfinite(e.covariance))


def test_the_controller_feeds_an_advected_estimator_every_sample_s_readings():
    from robustwf.control import ControllerSettings, WindFarmController
    from robustwf.link.controller import Measurements
    from robustwf.link.protocol import DIRECTION_READING_FIELD, get_layout

    layout = get_layout("2019+direction")
    values = np.full((9, layout.n_inputs), 1.0e6)
    values[:, layout.inputs.index(DIRECTION_READING_FIELD)] = 271.0
    counts = {}
    for name, case in (("paper", load_case("acc2019")), ("advected", _advected_case(True))):
        ctl = WindFarmController(case, ControllerSettings.from_case(case, variant="closed-loop"))
        for k in range(20):
            ctl.update(float(k), Measurements(float(k), layout, values))
        samples = ctl._estimator._buffer if name == "advected" else ctl._estimator.window
        counts[name] = sum(m.wind_directions_deg is not None for m in samples)
    assert counts == {"paper": 0, "advected": 20}


def test_a_setpoint_change_reaches_each_turbine_with_its_upstream_wake():
    delays = wake_delays_s(X, Y, 270.0, 8.0, 0.7)
    assert delays[3, 0] == pytest.approx(632.0 / 5.6)
    assert delays[6, 0] == pytest.approx(1264.0 / 5.6)
    assert delays[0, 3] == 0.0 and delays[4, 3] == 0.0
    t = np.arange(0.0, 600.0, 1.0)
    yaw = np.where(t[:, None] >= 300.0, 20.0, 0.0) * np.ones((1, 9))
    window = t > 599.0 - 300.0
    got = delayed_setpoints(t, yaw, delays, window)
    assert got.shape == (window.sum(), 9, 9)
    # at 450 s: turbine 3 answers to turbine 0's new yaw (113 s after 300 s), turbine 6 not yet
    k = np.nonzero(t[window] == 450.0)[0][0]
    assert got[k, 3, 0] == 20.0 and got[k, 6, 0] == 0.0 and got[k, 6, 6] == 20.0
    with pytest.raises(InputError, match="convection_factor"):
        wake_delays_s(X, Y, 270.0, 8.0, 0.0)


def test_the_ti_prior_carries_the_previous_fit_over_its_random_walk():
    """Powers made at I = 0.08 for 600 s, then at I = 0.05: without the prior the second fit
    follows the new TI; with a nearly constant TI assumed it is pulled towards the first."""
    case = _advected_case(True)
    yaw = np.zeros(9)
    heading = heading_from_yaw(yaw, 270.0)[None, :]
    make = PowerModel(case, "heading").local_powers
    p08 = make([8.0], [0.08], np.full((1, 9), 270.0), np.ones(9), heading)[0]
    p05 = make([8.0], [0.05], np.full((1, 9), 270.0), np.ones(9), heading)[0]
    result = {}
    for drift in (None, 1e-4):
        est = make_estimator("batch", case, refit_interval_s=float("inf"), window_s=300.0,
                             ti_drift_std=drift)
        rng = np.random.default_rng(2)
        for t in np.arange(0.0, 1200.0, 2.0):
            if t == 600.0:
                first = est.estimate()
            p = p08 if t < 600.0 else p05
            est.update(t, p * (1.0 + 0.002 * rng.standard_normal(9)), yaw,
                       wind_directions_deg=np.full(9, 270.0))
        result[drift] = (first.turbulence_intensity, est.estimate().turbulence_intensity)
    assert result[None][0] == pytest.approx(0.08, abs=0.004)
    assert result[None][1] == pytest.approx(0.05, abs=0.004)
    assert result[1e-4][0] == result[None][0]  # the first full window has no prior
    assert result[None][1] + 0.001 < result[1e-4][1] < result[1e-4][0]


def test_advected_settings_are_checked_naming_the_field():
    from robustwf.estimation.settings import BatchSettings

    for kwargs, field in ((dict(inflow="rows"), "inflow"),
                          (dict(fit_direction=True), "fit_direction"),
                          (dict(inflow="advected", window_samples=300), "window_samples"),
                          (dict(rotor_grid="square5r1.0"), "rotor_grid"),
                          (dict(wake_convection_factor=0.0), "wake_convection_factor"),
                          (dict(ti_drift_std=-0.1), "ti_drift_std")):
        with pytest.raises(InputError, match=field):
            BatchSettings(**kwargs)
