"""The advected batch fit's per-turbine directions (issue 15, the TI estimate on the emulator):
each turbine's own readings (``turbine_directions="own"``) keep its fixed direction offset that
the fused farm direction loses."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robustwf.cases import load_case
from robustwf.conventions import heading_from_yaw
from robustwf.errors import InputError
from robustwf.estimation import make_estimator
from robustwf.estimation.advection import advected_directions, own_directions
from robustwf.estimation.base import PowerModel
from robustwf.estimation.settings import BatchSettings


@pytest.fixture(scope="module")
def advected_case():
    case = load_case("acc2019")
    return dataclasses.replace(case, sections={
        **case.sections,
        "estimator": {"batch": {"inflow": "advected", "fit_direction": True,
                                "direction_error_tau_s": 60.0}}})


def test_own_directions_keep_each_turbines_offset_that_the_advected_ones_lose():
    t = np.arange(0.0, 600.0, 1.0)
    offsets = np.array([0.0, 0.8, -0.6, 0.3, -1.0, 0.5, 1.2, -0.4, 0.1])
    wander = 1.5 * np.sin(2 * np.pi * t / 400.0)
    readings = 270.0 + wander[:, None] + offsets[None, :]
    own = own_directions(t, readings, 300.0)
    window = t > t[-1] - 300.0
    np.testing.assert_allclose(own, 270.0 + wander[window].mean() + offsets, atol=1e-9)
    lags = np.repeat([0.0, 79.0, 158.0], 3)
    fused = advected_directions(t, readings, lags, 300.0)
    assert np.ptp(fused - own) > 1.5  # the offsets are averaged away
    # a turbine without readings, and the wrap at north
    readings[:, 4] = np.nan
    assert np.isnan(own_directions(t, readings, 300.0)[4])
    north = own_directions(t[:2], np.array([[359.0, 1.0], [1.0, 359.0]]), 10.0)
    np.testing.assert_allclose(np.cos(np.deg2rad(north)), 1.0, atol=1e-12)


def _surrogate_powers(case, directions_kt, ti, speed=8.0, yaw=None):
    """Powers [W] (K, T) of the surrogate, sample k under the directions of row k."""
    n = directions_kt.shape[0]
    yaw = np.zeros(9) if yaw is None else yaw
    heading = np.tile(heading_from_yaw(yaw, 270.0), (n, 1))
    return PowerModel(case, "heading").local_powers(np.full(n, speed), np.full(n, ti),
                                                    directions_kt, np.ones(9), heading)


def test_own_directions_recover_the_ti_under_fixed_turbine_offsets(advected_case):
    """Powers of the surrogate with each turbine's scenario turned by its own fixed offset
    and exact readings: the fused farm direction loses the offsets and moves the fit, each
    turbine's own readings return I = 0.07."""
    offsets = np.array([0.2, -0.3, 0.1, 0.9, -0.7, 0.6, -0.8, 0.7, 1.0])
    t = np.arange(0.0, 600.0, 2.0)
    directions_kt = np.tile(272.0 + offsets, (t.size, 1))
    yaw = np.array([15.0] * 3 + [8.0] * 3 + [0.0] * 3)
    powers = _surrogate_powers(advected_case, directions_kt[:1], 0.07, yaw=yaw)[0]
    fitted = {}
    for where in ("advected", "own"):
        est = make_estimator("batch", advected_case, refit_interval_s=float("inf"),
                             window_s=600.0, turbine_directions=where)
        for k, tk in enumerate(t):
            est.update(tk, powers, yaw, wind_directions_deg=directions_kt[k])
        fitted[where] = est.estimate().turbulence_intensity
    assert fitted["own"] == pytest.approx(0.07, abs=0.002)
    assert abs(fitted["advected"] - 0.07) > 0.004


def test_direction_settings_are_checked_naming_the_field():
    advected = dict(inflow="advected", window_s=600.0)
    for kwargs in (dict(**advected, turbine_directions="vane"),
                   dict(**advected, turbine_directions=None),
                   dict(turbine_directions="own")):
        with pytest.raises(InputError, match="turbine_directions"):
            BatchSettings(**kwargs)
    assert BatchSettings(**advected, turbine_directions="own").turbine_directions == "own"
    assert BatchSettings().turbine_directions == "advected"
