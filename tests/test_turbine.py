"""The turbine model: shipped NREL 5-MW tables, the pure functions of ``robustwf.turbine``
(scalars and broadcast arrays), pitch derating, and the windIO turbine loader."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from robustwf.errors import ConfigError
from robustwf.turbine import (
    Turbine,
    axial_induction,
    load_windio_turbine,
    nrel5mw,
    power,
    read_table,
    thrust_coefficient,
)

T5 = nrel5mw()
HYP = settings(max_examples=60, deadline=None)


# --- shipped tables ------------------------------------------------------------------------------

def test_nrel5mw_tables_load(turbine):
    assert (turbine.rotor_diameter, turbine.hub_height) == (125.88, 90.0)
    assert turbine.rotor_area == pytest.approx(math.pi * 125.88**2 / 4)
    assert (turbine.ref_air_density, turbine.cosine_loss_exponent) == (1.225, 1.88)
    assert turbine.power.max() == pytest.approx(5e6)
    assert np.all(np.diff(turbine.wind_speed) > 0)
    assert np.all(turbine.ct >= 0)
    assert turbine.ct.max() == pytest.approx(1.132, abs=1e-3)  # FLORIS's table; clipped in use
    # cut-in at 3 m/s, rated about 11.4 m/s, cut-out at 25 m/s
    assert power(turbine, 2.9) == 0.0 and power(turbine, 3.5) > 0.0
    assert power(turbine, 11.0) < 5e6 <= power(turbine, 12.0) + 1e-6
    assert power(turbine, 25.0) == pytest.approx(5e6) and power(turbine, 25.2) == 0.0
    pt = turbine.pitch_table
    assert pt.cp.shape == pt.ct.shape == (pt.pitch_deg.size, pt.wind_speed.size)
    assert (pt.pitch_deg[0], pt.pitch_deg[-1]) == (0.0, 5.0)


def test_tables_carry_their_source():
    cols, comments = read_table("nrel5mw_power_thrust.csv")
    assert set(cols) == {"wind_speed_m_s", "power_kW", "thrust_coefficient"}
    assert any("FLORIS" in c for c in comments)
    _, comments = read_table("nrel5mw_cpct_pitch.csv")
    assert any("FLORISSE_M" in c for c in comments)


def test_rotor_diameter_override():
    t = nrel5mw(rotor_diameter=126.4, hub_height=100.0)
    assert (t.rotor_diameter, t.hub_height) == (126.4, 100.0)
    np.testing.assert_array_equal(t.power, T5.power)


# --- pure functions: scalars and broadcast arrays ------------------------------------------------

U = np.array([2.0, 5.0, 8.0, 11.4, 15.0, 26.0])[:, None]
YAW = np.array([-30.0, 0.0, 10.0, 25.0])[None, :]


@pytest.mark.parametrize("fn", [power, thrust_coefficient], ids=["power", "thrust_coefficient"])
def test_scalar_and_broadcast_inputs(fn):
    out = fn(T5, U, YAW)
    assert out.shape == (6, 4)
    for i in range(6):
        for j in range(4):
            assert out[i, j] == fn(T5, float(U[i, 0]), float(YAW[0, j]))
    assert np.ndim(fn(T5, 8.0, 0.0)) == 0


def test_axial_induction_broadcasts():
    ct = np.array([0.1, 0.5, 0.9])[:, None]
    out = axial_induction(ct, YAW)
    assert out.shape == (3, 4)
    assert out[1, 2] == axial_induction(0.5, 10.0)


@HYP
@given(ct=st.floats(1e-4, 0.9999), yaw=st.floats(-60.0, 60.0))
def test_axial_induction_inverts_the_momentum_relation(ct, yaw):
    """``a = (1 - sqrt(1 - Ct cos g)) / (2 cos g)`` solves ``Ct = 4 a (1 - a cos g)``."""
    a = axial_induction(ct, yaw)
    c = math.cos(math.radians(yaw))
    assert 4 * a * (1 - a * c) == pytest.approx(ct, rel=1e-9)
    assert 0.0 < a <= 0.5 / c


def test_thrust_coefficient_clipping_and_projection():
    assert thrust_coefficient(T5, 8.0, 30.0) == pytest.approx(
        thrust_coefficient(T5, 8.0) * math.cos(math.radians(30.0)), rel=1e-15)
    assert thrust_coefficient(T5, 60.0) == 1e-4  # beyond the table
    assert thrust_coefficient(T5, 1.0) >= 1e-4
    high = T5.replace(ct=np.full(T5.ct.size, 1.5))
    assert thrust_coefficient(high, 8.0) == 0.9999


def test_power_yaw_and_density_corrections():
    """``P = P_curve(u (rho/rho_ref)^(1/3) cos(g)^(pP/3))``: FLORIS's cosine-loss model."""
    u, rho, g = 7.3, 1.1, 17.0
    u_eff = u * (rho / 1.225) ** (1 / 3) * math.cos(math.radians(g)) ** (1.88 / 3)
    assert power(T5, u, g, air_density=rho) == pytest.approx(
        np.interp(u_eff, T5.wind_speed, T5.power), rel=1e-12)


def test_pitch_derating_reduces_power_and_thrust_below_rated():
    u = np.linspace(4.0, 11.0, 15)
    p0, c0 = power(T5, u), thrust_coefficient(T5, u)
    last_p, last_c = p0, c0
    for pitch in (1.0, 2.5, 5.0):
        p, c = power(T5, u, pitch=pitch), thrust_coefficient(T5, u, pitch=pitch)
        assert np.all(p < last_p) and np.all(c < last_c)
        last_p, last_c = p, c
    np.testing.assert_array_equal(power(T5, u, pitch=0.0), p0)
    # without a pitch table, pitch is ignored
    plain = T5.replace(pitch_table=None)
    np.testing.assert_array_equal(power(plain, u, pitch=3.0), power(plain, u))


def test_pitch_ratios_are_one_at_zero_pitch():
    rcp, rct = T5.pitch_table.ratios(0.0, np.linspace(3.0, 15.0, 25))
    np.testing.assert_allclose(rcp, 1.0, rtol=1e-14)
    np.testing.assert_allclose(rct, 1.0, rtol=1e-14)


@pytest.mark.parametrize("u", [13.0, 14.0, 15.0, 18.0])
def test_pitch_never_raises_power_above_rated(u):
    for pitch in (0.5, 1.0, 2.0):
        assert power(T5, u, pitch=pitch) <= power(T5, u)


# --- Turbine validation --------------------------------------------------------------------------

@pytest.mark.parametrize("change, field", [
    (dict(wind_speed=np.array([3.0, 2.0, 4.0])), "turbine.wind_speed"),
    (dict(power=np.array([0.0, np.nan, 1.0])), "turbine.power"),
    (dict(ct=np.array([0.8])), "turbine.ct"),
    (dict(power=np.zeros(4)), "turbine tables"),
    (dict(rotor_diameter=-1.0), "turbine.rotor_diameter"),
    (dict(hub_height=0.0), "turbine.hub_height"),
    (dict(ref_air_density=float("nan")), "turbine.ref_air_density"),
    (dict(ct=["0.8", "high", "0.1"]), "turbine.ct"),
    (dict(wind_speed=np.array([True, False, True])), "turbine.wind_speed"),
    (dict(hub_height=True), "turbine.hub_height"),
    (dict(rotor_diameter="wide"), "turbine.rotor_diameter"),
])
def test_turbine_checks_its_tables(change, field):
    base = dict(name="t", rotor_diameter=100.0, hub_height=80.0,
                wind_speed=np.array([3.0, 10.0, 25.0]), power=np.array([0.0, 2e6, 2e6]),
                ct=np.array([0.8, 0.7, 0.1]))
    with pytest.raises(ConfigError) as err:
        Turbine(**(base | change))
    assert err.value.field == field


# --- windIO turbine ------------------------------------------------------------------------------

WS = [3.0, 5.0, 8.0, 11.0, 12.0, 25.0]
CP = [0.2, 0.45, 0.47, 0.42, 0.35, 0.03]
CT = [0.85, 0.80, 0.78, 0.70, 0.50, 0.05]


def windio(kind: str = "power_curve", **extra) -> dict:
    perf: dict = {"Ct_curve": {"Ct_wind_speeds": WS, "Ct_values": CT}}
    if kind == "power_curve":
        perf["power_curve"] = {"power_wind_speeds": WS,
                               "power_values": [0.0, 5e5, 2e6, 4.5e6, 5e6, 5e6]}
    else:
        perf["Cp_curve"] = {"Cp_wind_speeds": WS, "Cp_values": CP}
    return {"name": "demo", "hub_height": 100.0, "rotor_diameter": 130.0, "performance": perf,
            **extra}


def write(tmp_path, data) -> str:
    path = tmp_path / "turbine.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_windio_power_curve(tmp_path):
    t = load_windio_turbine(write(tmp_path, windio("power_curve")))
    assert (t.name, t.hub_height, t.rotor_diameter) == ("demo", 100.0, 130.0)
    np.testing.assert_array_equal(t.wind_speed, WS)
    assert power(t, 8.0) == 2e6
    assert power(t, 6.5) == pytest.approx((5e5 + 2e6) / 2)
    assert thrust_coefficient(t, 11.0) == pytest.approx(0.70)
    assert t.pitch_table is None


def test_windio_cp_curve(tmp_path):
    t = load_windio_turbine(write(tmp_path, windio("Cp_curve")), ref_air_density=1.2)
    area = math.pi * 130.0**2 / 4
    np.testing.assert_allclose(t.power, 0.5 * 1.2 * area * np.array(CP) * np.array(WS) ** 3,
                               rtol=1e-14)
    assert t.ref_air_density == 1.2


def test_windio_file_and_mapping_agree(tmp_path):
    a = load_windio_turbine(write(tmp_path, windio()))
    b = load_windio_turbine(windio())
    np.testing.assert_array_equal(a.power, b.power)
    np.testing.assert_array_equal(a.ct, b.ct)


def test_windio_nrel5mw_equals_the_shipped_turbine():
    data = {"name": "nrel", "hub_height": 90.0, "rotor_diameter": 125.88, "performance": {
        "power_curve": {"power_wind_speeds": T5.wind_speed.tolist(),
                        "power_values": T5.power.tolist()},
        "Ct_curve": {"Ct_wind_speeds": T5.wind_speed.tolist(), "Ct_values": T5.ct.tolist()}}}
    t = load_windio_turbine(data)
    u = np.linspace(0.0, 30.0, 121)
    np.testing.assert_array_equal(power(t, u, 10.0), power(T5, u, 10.0))
    np.testing.assert_array_equal(thrust_coefficient(t, u), thrust_coefficient(T5, u))


def drop(data: dict, *path: str) -> dict:
    data = copy.deepcopy(data)
    node = data
    for key in path[:-1]:
        node = node[key]
    del node[path[-1]]
    return data


def add(data: dict, value, *path: str) -> dict:
    data = copy.deepcopy(data)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


@pytest.mark.parametrize("data, field, named", [
    (add(windio(), 1, "colour"), "turbine", "colour"),
    (add(windio(), {}, "performance", "Cq_curve"), "turbine.performance", "Cq_curve"),
    (add(windio(), [1], "performance", "Ct_curve", "Ct_pitch"), "turbine.performance.Ct_curve",
     "Ct_pitch"),
    (drop(windio(), "hub_height"), "turbine.hub_height", ""),
    (drop(windio(), "rotor_diameter"), "turbine.rotor_diameter", ""),
    (drop(windio(), "performance"), "turbine.performance", ""),
    (drop(windio(), "performance", "Ct_curve"), "turbine.performance.Ct_curve", ""),
    (drop(windio(), "performance", "power_curve"), "turbine.performance", "Cp_curve"),
    (drop(windio(), "performance", "Ct_curve", "Ct_values"),
     "turbine.performance.Ct_curve.Ct_values", ""),
    (drop(windio("Cp_curve"), "performance", "Cp_curve", "Cp_wind_speeds"),
     "turbine.performance.Cp_curve.Cp_wind_speeds", ""),
    (add(windio(), [0.8, 0.7], "performance", "Ct_curve", "Ct_values"),
     "turbine.performance.Ct_curve", ""),
    (add(windio(), ["a", "b"] * 3, "performance", "Ct_curve", "Ct_values"),
     "turbine.performance.Ct_curve", ""),
], ids=["unknown-top", "unknown-performance", "unknown-curve-key", "no-hub-height",
        "no-diameter", "no-performance", "no-ct-curve", "no-power-or-cp", "no-ct-values",
        "no-cp-speeds", "length-mismatch", "not-numbers"])
def test_windio_errors_name_the_field(tmp_path, data, field, named):
    with pytest.raises(ConfigError) as err:
        load_windio_turbine(write(tmp_path, data))
    assert err.value.field == field
    assert named in str(err.value)


def test_windio_top_level_must_be_a_mapping(tmp_path):
    with pytest.raises(ConfigError) as err:
        load_windio_turbine(write(tmp_path, [1, 2, 3]))
    assert err.value.field == "turbine"


def test_windio_non_numeric_geometry_names_the_field():
    with pytest.raises(ConfigError) as err:
        load_windio_turbine(add(windio(), "ninety", "hub_height"))
    assert err.value.field == "turbine.hub_height"


def test_windio_geometry_errors_name_the_unit():
    with pytest.raises(ConfigError) as err:
        load_windio_turbine(add(windio(), -90.0, "hub_height"))
    assert err.value.field == "turbine.hub_height"
    assert err.value.expected == "a positive number [m]"


def test_pitch_ratios_equal_scipys_regular_grid_interpolator_bit_for_bit():
    from scipy.interpolate import RegularGridInterpolator

    table = nrel5mw().pitch_table
    rng = np.random.default_rng(7)
    n_p, n_u = table.pitch_deg.size, table.wind_speed.size
    # random points (some outside the grid: clamped), every grid node, and nodes x speeds
    pitch = np.concatenate([rng.uniform(-1.0, table.pitch_deg[-1] + 1.0, 20000),
                            np.repeat(table.pitch_deg, n_u)])
    speed = np.concatenate([rng.uniform(0.0, 30.0, 20000), np.tile(table.wind_speed, n_p)])
    cp, ct = table.ratios(pitch, speed)
    pts = np.stack([np.clip(pitch, table.pitch_deg[0], table.pitch_deg[-1]),
                    np.clip(speed, table.wind_speed[0], table.wind_speed[-1])], axis=-1)
    grid = (table.pitch_deg, table.wind_speed)
    np.testing.assert_array_equal(cp, RegularGridInterpolator(grid, table.cp_ratio)(pts))
    np.testing.assert_array_equal(ct, RegularGridInterpolator(grid, table.ct_ratio)(pts))
    assert np.any((cp > 0) & (cp < 1)), "the points must reach the derated part of the table"


def test_pitch_ratios_broadcast_and_survive_pickling():
    import pickle

    table = nrel5mw().pitch_table
    cp, ct = table.ratios(np.array([[0.0], [2.0]]), np.array([6.0, 8.0, 11.0]))
    assert cp.shape == ct.shape == (2, 3)
    np.testing.assert_array_equal(cp[0], 1.0)
    copy = pickle.loads(pickle.dumps(table))
    assert "_ratio_tables" in table.__dict__ and "_ratio_tables" not in copy.__dict__
    np.testing.assert_array_equal(copy.ratios(2.0, 8.0)[0], table.ratios(2.0, 8.0)[0])
