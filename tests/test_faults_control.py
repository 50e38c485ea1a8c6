"""The controller holds its set-points when the estimate is not credible (issue 19, defect 6):
no usable measurement (all NaN, all zero, all negative powers) or a state at a bound."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from robustwf.cases import load_case
from robustwf.control import ControllerSettings, WindFarmController
from robustwf.estimation.base import PowerModel
from robustwf.link.protocol import get_layout


@pytest.fixture(scope="module")
def case():
    return load_case("acc2019")


def _controller(case, estimator, period_s=5.0):
    settings = ControllerSettings.from_case(case, variant="robust", estimator=estimator,
                                            first_update_s=5.0, control_period_s=period_s)
    return WindFarmController(case, settings)


def _feed(ctrl, powers, t0, n=5):
    out = None
    for k in range(n):
        out = ctrl.update(float(t0 + k), SimpleNamespace(generator_power_W=powers,
                                                      layout=get_layout("2019")))
    return out


@pytest.mark.parametrize("estimator", ["batch", "ukf"])
@pytest.mark.parametrize("bad", [np.full(9, np.nan), np.zeros(9), np.full(9, -2.0e5)],
                         ids=["nan", "zero", "negative"])
def test_no_usable_measurement_holds_the_setpoints(case, estimator, bad):
    ctrl = _controller(case, estimator)
    setpoints = _feed(ctrl, bad, 0.0, 12)
    assert len(ctrl.updates) == 2
    for u in ctrl.updates:
        assert u.held and u.hold_reason.startswith("no-estimate")
        assert np.isnan(u.expected_power_W)
    np.testing.assert_array_equal(setpoints.yaw_deg, np.zeros(9))
    np.testing.assert_array_equal(setpoints.pitch_deg, np.zeros(9))


@pytest.mark.parametrize("estimator", ["batch", "ukf"])
def test_credible_estimate_after_a_hold_is_acted_on(case, estimator):
    ctrl = _controller(case, estimator)
    _feed(ctrl, np.full(9, np.nan), 0.0, 6)
    assert ctrl.updates[-1].held
    powers = PowerModel(case).powers(np.array([[8.0, 0.06, case.wind_direction]]),
                                     np.zeros(9))[0]
    _feed(ctrl, powers, 6.0, 5)
    last = ctrl.updates[-1]
    assert not last.held and last.hold_reason == ""
    assert last.wind_speed_m_s == pytest.approx(8.0, abs=0.3)
    assert np.isfinite(last.expected_power_W) and np.any(last.yaw_deg != 0.0)


def test_a_hold_keeps_the_previous_optimum(case):
    ctrl = _controller(case, "batch", period_s=100.0)
    powers = PowerModel(case).powers(np.array([[8.0, 0.06, case.wind_direction]]),
                                     np.zeros(9))[0]
    _feed(ctrl, powers, 0.0, 6)
    assert not ctrl.updates[-1].held and np.any(ctrl.updates[-1].yaw_deg != 0.0)
    # the batch window (300 s) still holds good samples for a while: feed past it with zeros
    _feed(ctrl, np.zeros(9), 6.0, 500)
    first = next(i for i, u in enumerate(ctrl.updates) if u.held)
    assert all(u.held for u in ctrl.updates[first:])
    assert ctrl.updates[first].hold_reason.startswith("no-estimate")
    np.testing.assert_allclose(ctrl.updates[-1].yaw_deg, ctrl.updates[first - 1].yaw_deg)
    np.testing.assert_allclose(ctrl._target, ctrl.updates[first - 1].yaw_deg)
