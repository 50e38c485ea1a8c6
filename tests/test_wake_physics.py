"""Single-wake physics: the pure functions of ``robustwf.wake`` and the parameter sets.

Contract: every function accepts scalars and broadcast arrays and returns, element by element,
what the scalar call returns. Analytic checks: no thrust, no deficit; the wake recovers far
downstream; zero yaw gives a wake symmetric in y and z; positive yaw deflects the wake towards
-y (wind from 270 deg); the bastankhah2016 potential core joins the far wake continuously at x0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robustwf.errors import ConfigError
from robustwf.wake import deficit, deflection, turbulence
from robustwf.wake.params import PAPER_BOUNDS, PARAMETER_SETS, WakeParams, parameter_set

D = 125.88  # [m]
FG = parameter_set("floris-gauss", "floris_v4")
BP = parameter_set("bastankhah2016", "paper")
HYP = settings(max_examples=60, deadline=None)


def x0_b16(ct, ti, yaw=0.0, p=BP):
    return deficit.near_wake_length_bastankhah2016(D, yaw, ct, ti, p.alpha, p.beta)


def k_b16(ti, p=BP):
    return p.ka * ti + p.kb


def def_b16(dx, dy, dz, ct=0.7, ti=0.06, yaw=0.0):
    return deficit.deficit_bastankhah2016(dx, dy, dz, x0_b16(ct, ti, yaw), yaw, ct, D, k_b16(ti))


def def_fg(dx, dy, dz, ct=0.7, ti=0.06, yaw=0.0):
    return deficit.deficit_floris(dx, dy, dz, yaw, ct, ti, D, FG.alpha, FG.beta, FG.ka, FG.kb)


def defl_b16(dx, ct=0.7, ti=0.06, yaw=20.0, ad=0.0, bd=0.0):
    return deflection.deflection_bastankhah2016(dx, x0_b16(ct, ti, yaw), yaw, ct, D, k_b16(ti),
                                                ad, bd)


def defl_fg(dx, ct=0.7, ti=0.06, yaw=20.0, ad=0.0, bd=0.0):
    return deflection.deflection_floris(dx, yaw, ct, ti, D, FG.alpha, FG.beta, FG.ka, FG.kb, ad,
                                        bd)


# --- contract: scalars and broadcast arrays ------------------------------------------------------

# (function, scalar arguments, {index: values} of the two arguments to vectorise)
DXS, DYS = np.array([-50.0, 0.05, 300.0, 600.0, 2500.0]), np.array([-150.0, 0.0, 40.0, 300.0])
YAWS, CTS, TIS = np.array([-25.0, 0.0, 15.0, 30.0]), np.array([0.2, 0.7, 0.95]), np.array(
    [0.02, 0.06, 0.2])
CONTRACT = [
    (deficit.near_wake_length_bastankhah2016, (D, 10.0, 0.7, 0.06, 3.16, 0.328), {2: CTS, 3: TIS}),
    (deficit.near_wake_length_floris, (D, 10.0, 0.7, 0.06, 0.58, 0.077), {1: YAWS, 2: CTS}),
    (deficit.deficit_bastankhah2016, (500.0, 20.0, 5.0, 600.0, 10.0, 0.7, D, 0.02),
     {0: DXS, 1: DYS}),
    (deficit.deficit_floris, (500.0, 20.0, 5.0, 10.0, 0.7, 0.06, D, 0.58, 0.077, 0.38, 0.004),
     {0: DXS, 4: CTS}),
    (deflection.initial_skew_angle, (0.3, 0.7), {0: np.array([-0.4, 0.0, 0.2, 0.5]), 1: CTS}),
    (deflection.deflection_bastankhah2016, (900.0, 600.0, 20.0, 0.7, D, 0.02, 0.0, -0.01),
     {0: DXS, 2: YAWS}),
    (deflection.deflection_floris, (900.0, 20.0, 0.7, 0.06, D, 0.58, 0.077, 0.38, 0.004, 0.0, 0.0),
     {0: DXS, 3: TIS}),
    (turbulence.crespo_hernandez, (0.25, 0.06, 5.0, 0.5, 0.8, 0.1, -0.32),
     {0: np.array([0.05, 0.2, 0.3]), 2: np.array([-1.0, 0.0, 2.0, 10.0])}),
]


@pytest.mark.parametrize("fn, args, vec", CONTRACT, ids=[c[0].__name__ for c in CONTRACT])
def test_scalar_and_broadcast_inputs(fn, args, vec):
    scalar = fn(*args)
    assert np.ndim(scalar) == 0 and np.isfinite(scalar)
    (i, a), (j, b) = vec.items()
    arr_args = list(args)
    arr_args[i], arr_args[j] = a[:, None], b[None, :]
    out = np.asarray(fn(*arr_args))
    assert out.shape == (a.size, b.size)
    expected = np.empty(out.shape)
    for m in range(a.size):
        for n in range(b.size):
            one = list(args)
            one[i], one[j] = float(a[m]), float(b[n])
            expected[m, n] = fn(*one)
    np.testing.assert_array_equal(out, expected)


def test_inputs_are_not_modified():
    dx = np.linspace(0.0, 2000.0, 7)
    yaw = np.full(7, 20.0)
    before = dx.copy(), yaw.copy()
    defl_fg(dx, yaw=yaw)
    def_b16(dx, 0.0, 0.0, yaw=yaw)
    np.testing.assert_array_equal(dx, before[0])
    np.testing.assert_array_equal(yaw, before[1])


# --- deficit -------------------------------------------------------------------------------------

DX = np.linspace(-2 * D, 30 * D, 321)[:, None, None]
DY = np.linspace(-2 * D, 2 * D, 17)[None, :, None]
DZ = np.linspace(-D, D, 9)[None, None, :]


def test_zero_thrust_gives_no_deficit():
    assert np.all(def_b16(DX, DY, DZ, ct=0.0) == 0.0)
    # floris-gauss's width ramps from 0.501 D sqrt(Ct/2) at the rotor, so its deficit only
    # vanishes in the limit; at Ct = 1e-12 it is below 1e-7 everywhere.
    assert np.max(def_fg(DX, DY, DZ, ct=1e-12)) < 1e-7


def test_no_deficit_upstream_of_the_rotor():
    up = DX[DX[:, 0, 0] <= 0.0]
    assert np.all(def_b16(up, DY, DZ) == 0.0)
    assert np.all(def_fg(up, DY, DZ) == 0.0)


@pytest.mark.parametrize("fn", [def_b16, def_fg], ids=["bastankhah2016", "floris-gauss"])
def test_far_field_recovery(fn):
    dx = np.array([20.0, 50.0, 200.0, 1000.0]) * D
    centre = fn(dx, 0.0, 0.0)
    assert np.all(np.diff(centre) < 0.0)
    assert centre[-1] < 1e-3


@pytest.mark.parametrize("fn", [def_b16, def_fg], ids=["bastankhah2016", "floris-gauss"])
def test_zero_yaw_deficit_is_symmetric_in_y_and_z(fn):
    ref = fn(DX, DY, DZ)
    np.testing.assert_array_equal(fn(DX, -DY, DZ), ref)
    np.testing.assert_array_equal(fn(DX, DY, -DZ), ref)


@HYP
@given(ct=st.floats(0.05, 0.95), ti=st.floats(0.01, 0.3), yaw=st.floats(-30.0, 30.0),
       dx=st.just(0.0) | st.floats(1e-6, 40 * D), dy=st.floats(-3 * D, 3 * D),
       dz=st.floats(-D, D))
def test_deficit_is_a_fraction_of_the_free_stream(ct, ti, yaw, dx, dy, dz):
    for fn in (def_b16, def_fg):
        value = fn(dx, dy, dz, ct=ct, ti=ti, yaw=yaw)
        assert 0.0 <= value < 1.0
        assert fn(dx, -dy, -dz, ct=ct, ti=ti, yaw=yaw) == value


@HYP
@given(ct=st.floats(0.05, 0.95), ti=st.floats(0.01, 0.3), yaw=st.floats(-30.0, 30.0),
       a=st.floats(0.0, 40.0), b=st.floats(0.0, 40.0))
def test_centre_line_deficit_decays_in_the_far_wake(ct, ti, yaw, a, b):
    x0 = x0_b16(ct, ti, yaw)
    near, far = sorted((x0 + a * D, x0 + b * D))
    assert def_b16(far, 0.0, 0.0, ct, ti, yaw) <= def_b16(near, 0.0, 0.0, ct, ti, yaw)
    x0 = deficit.near_wake_length_floris(D, yaw, ct, ti, FG.alpha, FG.beta)
    near, far = sorted((x0 + a * D, x0 + b * D))
    assert def_fg(far, 0.0, 0.0, ct, ti, yaw) <= def_fg(near, 0.0, 0.0, ct, ti, yaw)


@pytest.mark.parametrize("yaw", [0.0, 25.0])
def test_potential_core_is_continuous_with_the_far_wake_at_x0(yaw):
    ct, ti = 0.7, 0.06
    x0 = x0_b16(ct, ti, yaw)
    dy = np.linspace(-1.5 * D, 1.5 * D, 31)[:, None]
    dz = np.linspace(-D, D, 21)[None, :]
    at = def_b16(x0, dy, dz, ct, ti, yaw)
    before = def_b16(x0 * (1 - 1e-9), dy, dz, ct, ti, yaw)
    np.testing.assert_allclose(before, at, atol=1e-7)
    # ... and holds C0 = 1 - sqrt(1 - Ct) on the axis throughout the core
    core = def_b16(np.linspace(0.05, 0.95, 10) * x0, 0.0, 0.0, ct, ti, yaw)
    np.testing.assert_allclose(core, 1.0 - math.sqrt(1.0 - ct), rtol=1e-12)


def test_potential_core_just_behind_the_rotor_is_finite():
    ct, ti = 0.7, 0.06
    on_axis = def_b16(1e-200, 0.0, 0.0, ct, ti)
    assert on_axis == pytest.approx(1.0 - math.sqrt(1.0 - ct), rel=1e-12)


def test_floris_deficit_is_continuous_at_x0():
    ct, ti, yaw = 0.7, 0.06, 15.0
    x0 = deficit.near_wake_length_floris(D, yaw, ct, ti, FG.alpha, FG.beta)
    dy = np.linspace(-1.5 * D, 1.5 * D, 31)[:, None]
    np.testing.assert_allclose(def_fg(x0 * (1 - 1e-9), dy, 0.0, ct, ti, yaw),
                               def_fg(x0, dy, 0.0, ct, ti, yaw), atol=1e-7)


def test_near_wake_lengths():
    """floris-gauss's x0 is the paper's with 4 alpha and 2 beta; x0 shrinks with TI and thrust."""
    np.testing.assert_allclose(
        deficit.near_wake_length_floris(D, 10.0, 0.7, 0.06, 0.58, 0.077),
        deficit.near_wake_length_bastankhah2016(D, 10.0, 0.7, 0.06, 4 * 0.58, 2 * 0.077),
        rtol=1e-15)
    s = math.sqrt(1 - 0.7)
    paper = D * (1 + s) / (math.sqrt(2) * (3.16 * 0.06 + 0.328 * (1 - s)))
    assert x0_b16(0.7, 0.06) == pytest.approx(paper, rel=1e-14)
    assert x0_b16(0.7, 0.12) < x0_b16(0.7, 0.06)
    assert x0_b16(0.9, 0.06) < x0_b16(0.5, 0.06)


# --- deflection ----------------------------------------------------------------------------------

DXD = np.linspace(0.5, 20.0, 40) * D


@pytest.mark.parametrize("fn", [defl_b16, defl_fg], ids=["bastankhah2016", "floris-gauss"])
def test_positive_yaw_deflects_the_wake_towards_minus_y(fn):
    assert np.all(fn(DXD, yaw=20.0) < 0.0)
    assert np.all(fn(DXD, yaw=-20.0) > 0.0)
    np.testing.assert_allclose(fn(DXD, yaw=-20.0), -fn(DXD, yaw=20.0), rtol=1e-12)
    assert np.all(fn(DXD, yaw=0.0) == 0.0)
    # the deflection grows downstream and levels off
    assert np.all(np.diff(-fn(DXD, yaw=20.0)) > 0.0)


@pytest.mark.parametrize("fn", [defl_b16, defl_fg], ids=["bastankhah2016", "floris-gauss"])
def test_no_deflection_upstream(fn):
    assert np.all(fn(np.linspace(-10 * D, -0.01, 20), yaw=25.0, ad=0.5, bd=-0.01) == 0.0)


def test_lateral_offset_terms():
    """bastankhah2016: ``ad D + bd x`` (ad in D); floris-gauss: ``ad + bd x`` (ad in m)."""
    dx = DXD
    np.testing.assert_allclose(defl_b16(dx, yaw=0.0, ad=0.1, bd=-0.02), 0.1 * D - 0.02 * dx,
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(defl_fg(dx, yaw=0.0, ad=3.0, bd=-0.02), 3.0 - 0.02 * dx,
                               rtol=1e-12, atol=1e-12)
    # the offset adds to the yaw deflection
    np.testing.assert_allclose(defl_b16(dx, ad=0.1, bd=-0.02) - defl_b16(dx),
                               0.1 * D - 0.02 * dx, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("yaw", [-25.0, 10.0])
def test_deflection_is_continuous_at_x0(yaw):
    ct, ti = 0.7, 0.06
    x0 = x0_b16(ct, ti, yaw)
    assert defl_b16(x0 * (1 - 1e-12), ct, ti, yaw) == pytest.approx(defl_b16(x0, ct, ti, yaw),
                                                                   rel=1e-9)
    # floris-gauss's deflection has its own x0, with Ct cos(gamma) in the numerator
    c = math.cos(math.radians(yaw))
    x0 = D * c * (1 + math.sqrt(1 - ct * c)) / (
        math.sqrt(2) * (4 * FG.alpha * ti + 2 * FG.beta * (1 - math.sqrt(1 - ct))))
    assert defl_fg(x0 * (1 + 1e-12), ct, ti, yaw) == pytest.approx(defl_fg(x0, ct, ti, yaw),
                                                                  rel=1e-9)


def test_initial_skew_angle_and_log_term():
    gamma, ct = np.deg2rad(20.0), 0.7
    theta = deflection.initial_skew_angle(gamma, ct)
    expected = 0.3 * gamma / math.cos(gamma) * (1 - math.sqrt(1 - ct * math.cos(gamma)))
    assert theta == pytest.approx(expected, rel=1e-14)
    assert deflection.initial_skew_angle(-gamma, ct) == pytest.approx(-theta, rel=1e-14)
    # the logarithmic term is zero where the wake has its initial width (S = 1)
    assert deflection.log_deflection(theta, 0.4, math.sqrt(ct), 1000.0, 0.01, 1.0) == 0.0


# --- added turbulence ----------------------------------------------------------------------------

def test_crespo_hernandez():
    c, ai, ini, dn = FG.ti_constant, FG.ti_ai, FG.ti_initial, FG.ti_downstream
    assert turbulence.crespo_hernandez(0.25, 0.06, 5.0, c, ai, ini, dn) == pytest.approx(
        0.5 * 0.25**0.8 * 0.06**0.1 * 5.0**-0.32, rel=1e-14)
    x = np.array([-3.0, 0.0, 1.0, 5.0, 15.0])
    added = turbulence.crespo_hernandez(0.25, 0.06, x, c, ai, ini, dn)
    assert np.all(added[:2] == 0.0)
    assert np.all(np.diff(added[2:]) < 0.0)


@HYP
@given(ti=st.floats(0.0, 0.5), added=st.floats(0.0, 0.5), ambient=st.floats(0.0, 0.3))
def test_ti_combination_rules(ti, added, ambient):
    ti = max(ti, ambient)  # a turbine's TI is never below the ambient
    m = turbulence.combine_max(ti, added, ambient)
    assert m == pytest.approx(max(ti, math.hypot(ambient, added)), rel=1e-15)
    s = turbulence.combine_sum_of_squares(ti, added, ambient)
    assert s == pytest.approx(math.hypot(ti, added), rel=1e-14)
    assert s >= m - 1e-15


def test_ti_combinations_accumulate_as_documented():
    """Applied source by source: max gives sqrt(I0^2 + max dI^2); sum of squares gives
    sqrt(I0^2 + sum dI^2)."""
    ambient, added = 0.06, np.array([0.05, 0.09, 0.02])
    m = s = ambient
    for a in added:
        m = turbulence.combine_max(m, a, ambient)
        s = turbulence.combine_sum_of_squares(s, a, ambient)
    assert m == pytest.approx(math.sqrt(ambient**2 + added.max() ** 2), rel=1e-14)
    assert s == pytest.approx(math.sqrt(ambient**2 + np.sum(added**2)), rel=1e-14)


# --- parameter sets ------------------------------------------------------------------------------

def test_parameter_sets_hold_their_sources_values():
    assert (BP.alpha, BP.beta, BP.ka, BP.kb, BP.ad, BP.bd) == (3.16, 0.328, 0.174, 9.69e-4,
                                                               -1.34e-3, -2.68e-3)
    assert (FG.alpha, FG.beta, FG.ka, FG.kb, FG.ad, FG.bd) == (0.58, 0.077, 0.38, 0.004, 0.0, 0.0)
    # FLORIS's alpha, beta in the paper's form are 4 alpha and 2 beta
    fv4 = parameter_set("bastankhah2016", "floris_v4")
    assert (fv4.alpha, fv4.beta) == pytest.approx((4 * 0.58, 2 * 0.077))
    for name, (lo, hi) in PAPER_BOUNDS.items():
        assert lo <= getattr(BP, name) <= hi, name
    for sets in PARAMETER_SETS.values():
        for p in sets.values():
            assert type(p).from_dict(p.to_dict()) == p


def test_with_overrides_replaces_and_rejects_unknown_keys():
    p = BP.with_overrides({"ad": 0.0, "bd": 0.0})
    assert (p.ad, p.bd, p.alpha) == (0.0, 0.0, BP.alpha)
    assert (BP.ad, BP.bd) == (-1.34e-3, -2.68e-3)  # the original is untouched
    with pytest.raises(ConfigError) as err:
        BP.with_overrides({"alpah": 3.0})
    assert err.value.field == "params"
    assert "alpah" in str(err.value)


def test_from_dict_names_missing_and_unknown_keys():
    with pytest.raises(ConfigError) as err:
        WakeParams.from_dict({"alpha": 1.0, "beta": 0.1, "ka": 0.3})
    assert err.value.field == "params" and "kb" in str(err.value)
    with pytest.raises(ConfigError) as err:
        WakeParams.from_dict({**FG.to_dict(), "gamma": 1.0})
    assert err.value.field == "params" and "gamma" in str(err.value)


@pytest.mark.parametrize("name, value", [("alpha", -1.0), ("ka", 0.0), ("kb", -0.1),
                                         ("beta", float("nan")), ("ad", float("inf"))])
def test_parameter_ranges_are_checked(name, value):
    with pytest.raises(ConfigError) as err:
        BP.with_overrides({name: value})
    assert err.value.field == f"params.{name}"


def test_unknown_parameter_set_names():
    with pytest.raises(ConfigError) as err:
        parameter_set("bastankhah2016", "calibrated")
    assert err.value.field == "params"
    with pytest.raises(ConfigError) as err:
        parameter_set("jensen", "paper")
    assert err.value.field == "model"
