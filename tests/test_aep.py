"""Wind roses and AEP: the readers, the arithmetic, FLORIS 4.7's get_farm_AEP as the oracle,
and wake steering per condition."""

from __future__ import annotations

import copy
import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import yaml

from robustwf.aep import HOURS_PER_YEAR, WindRose, annual_energy, load_wind_rose
from robustwf.cli import main
from robustwf.errors import ConfigError, InputError
from robustwf.farm import Farm
from robustwf.lut import steering_yaw
from robustwf.solver import Inflow
from robustwf.turbine import nrel5mw, power
from robustwf.turbine_library import library_turbine

WD = np.arange(0.0, 360.0, 30.0)
WS = np.array([6.0, 8.0, 10.0, 12.0])


def table(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.5, 1.5, (WD.size, WS.size))


# --- the rose ------------------------------------------------------------------------------------

def test_a_table_flattens_direction_major_and_normalises():
    f = table()
    rose = WindRose.from_table(WD, WS, f, 0.07)
    assert rose.n_conditions == WD.size * WS.size
    np.testing.assert_array_equal(rose.wind_direction[:WS.size], WD[0])
    np.testing.assert_array_equal(rose.wind_speed[:WS.size], WS)
    np.testing.assert_allclose(rose.frequency, (f / f.sum()).ravel())
    np.testing.assert_array_equal(rose.turbulence_intensity, 0.07)


def test_zero_frequencies_are_dropped_unless_asked():
    f = table()
    f[2, 1] = 0.0
    assert WindRose.from_table(WD, WS, f).n_conditions == f.size - 1
    assert WindRose.from_table(WD, WS, f, drop_zero=False).n_conditions == f.size


def test_the_rose_order_is_floriss():
    floris = pytest.importorskip("floris")
    f = table()
    f[0, 0] = 0.0
    ti = np.full(f.shape, 0.06) + np.arange(WS.size) * 0.01
    ref = floris.WindRose(WD, WS, ti, f)
    ours = WindRose.from_floris(ref)
    wd, ws, ti_u, freq, _, _ = ref.unpack()
    np.testing.assert_array_equal(ours.wind_direction, wd)
    np.testing.assert_array_equal(ours.wind_speed, ws)
    np.testing.assert_array_equal(ours.turbulence_intensity, ti_u)
    np.testing.assert_allclose(ours.frequency, freq, rtol=1e-15)


def test_directions_wrap_and_bad_inputs_are_config_errors():
    rose = WindRose([370.0, -10.0], [8.0, 8.0], 0.06, [1.0, 1.0])
    np.testing.assert_array_equal(rose.wind_direction, [10.0, 350.0])
    for kwargs, field in [
        (dict(frequency=[-1.0, 2.0]), "frequency"),
        (dict(frequency=[0.0, 0.0]), "frequency"),
        (dict(wind_speed=[-1.0, 8.0]), "wind_speed"),
        (dict(turbulence_intensity=[0.1, 1.5]), "turbulence_intensity"),
        (dict(wind_speed=[8.0, 8.0, 8.0]), "wind rose"),
    ]:
        args = dict(wind_direction=[0.0, 90.0], wind_speed=[8.0, 8.0],
                    turbulence_intensity=0.06, frequency=[1.0, 1.0]) | kwargs
        with pytest.raises(ConfigError) as err:
            WindRose(**args)
        assert err.value.field == field
    with pytest.raises(ConfigError, match="freq_table"):
        WindRose.from_table(WD, WS, np.ones((3, 3)))


# windIO energy resources, written like windIO's examples (plant_energy_resource/*.yaml)
DISCRETE = {"name": "IEA37 case study 1", "wind_resource": {
    "wind_direction": [0.0, 90.0, 180.0, 270.0], "wind_speed": [9.8],
    "probability": {"data": [0.1, 0.2, 0.3, 0.4], "dims": ["wind_direction"]},
    "turbulence_intensity": {"data": 0.075, "dims": []}}}
GRID = {"energy_resource": {"wind_resource": {
    "wind_direction": [0.0, 180.0], "wind_speed": [6.0, 10.0],
    "probability": {"data": [[1.0, 2.0], [3.0, 4.0]], "dims": ["wind_direction", "wind_speed"]},
    "turbulence_intensity": {"data": [[0.1, 0.08], [0.09, 0.07]],
                             "dims": ["wind_direction", "wind_speed"]}}}}
WEIBULL = {"wind_resource": {
    "wind_direction": [0.0, 120.0, 240.0], "wind_speed": [4.0, 6.0, 8.0, 10.0, 12.0],
    "sector_probability": {"data": [0.2, 0.3, 0.5], "dims": ["wind_direction"]},
    "weibull_a": {"data": [9.0, 10.0, 11.0], "dims": ["wind_direction"]},
    "weibull_k": {"data": [2.0, 2.2, 2.4], "dims": ["wind_direction"]},
    "turbulence_intensity": {"data": 0.06, "dims": []}}}
SERIES = {"wind_resource": {"time": ["t0", "t1", "t2"], "wind_speed": [5.0, 6.0, 3.0],
                            "wind_direction": [0.0, 350.0, 30.0]}}


def test_windio_discrete_probability_over_directions():
    rose = WindRose.from_windio(DISCRETE)
    np.testing.assert_allclose(rose.frequency, [0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(rose.wind_speed, 9.8)
    np.testing.assert_array_equal(rose.turbulence_intensity, 0.075)


def test_windio_probability_and_ti_over_direction_and_speed():
    rose = WindRose.from_windio(GRID)
    np.testing.assert_allclose(rose.frequency, np.array([1.0, 2.0, 3.0, 4.0]) / 10.0)
    np.testing.assert_array_equal(rose.turbulence_intensity, [0.1, 0.08, 0.09, 0.07])
    np.testing.assert_array_equal(rose.wind_speed, [6.0, 10.0, 6.0, 10.0])


def test_windio_weibull_sectors_are_binned_between_midpoints():
    rose = WindRose.from_windio(WEIBULL)
    a, k, p = 10.0, 2.2, 0.3
    edges = np.array([3.0, 5.0, 7.0, 9.0, 11.0, 13.0])
    mass = np.diff(1.0 - np.exp(-((edges / a) ** k)))
    sector = rose.wind_direction == 120.0
    all_mass = sum(
        s * np.diff(1.0 - np.exp(-((edges / aa) ** kk))).sum()
        for s, aa, kk in [(0.2, 9.0, 2.0), (0.3, 10.0, 2.2), (0.5, 11.0, 2.4)])
    np.testing.assert_allclose(rose.frequency[sector], p * mass / all_mass)


def test_windio_time_series_weighs_every_sample_the_same():
    rose = WindRose.from_windio(SERIES, ti=0.05)
    np.testing.assert_allclose(rose.frequency, 1.0 / 3.0)
    np.testing.assert_array_equal(rose.wind_direction, [0.0, 350.0, 30.0])


def test_windio_errors_name_the_field():
    bad = copy.deepcopy(GRID)
    bad["energy_resource"]["wind_resource"]["probability"]["dims"] = ["wind_direction"]
    with pytest.raises(ConfigError) as err:
        WindRose.from_windio(bad)
    assert err.value.field == "wind_resource.probability"
    with pytest.raises(ConfigError, match="wind_direction"):
        WindRose.from_windio({"wind_resource": {"wind_speed": [8.0]}})


def test_csv_with_and_without_frequency(tmp_path):
    path = tmp_path / "rose.csv"
    path.write_text("# a comment\nwind_direction,wind_speed,turbulence_intensity,frequency\n"
                    "270,8,0.06,3\n90,10,0.1,1\n")
    rose = WindRose.from_csv(path)
    np.testing.assert_allclose(rose.frequency, [0.75, 0.25])
    np.testing.assert_array_equal(rose.turbulence_intensity, [0.06, 0.1])
    path.write_text("wind_direction,wind_speed\n270,8\n90,10\n180,4\n")
    rose = WindRose.from_csv(path, ti=0.08)
    np.testing.assert_allclose(rose.frequency, 1.0 / 3.0)
    np.testing.assert_array_equal(rose.turbulence_intensity, 0.08)
    path.write_text("direction,speed\n270,8\n")
    with pytest.raises(ConfigError, match="wind_direction"):
        WindRose.from_csv(path)


def test_load_wind_rose_tells_the_format(tmp_path):
    (tmp_path / "a.csv").write_text("wind_direction,wind_speed,frequency\n270,8,1\n")
    (tmp_path / "b.yaml").write_text(yaml.safe_dump(GRID))
    (tmp_path / "c.yaml").write_text(yaml.safe_dump({
        "wind_directions": [0.0, 180.0], "wind_speeds": [6.0, 10.0],
        "freq_table": [[1.0, 2.0], [3.0, 4.0]], "ti_table": 0.06}))
    assert load_wind_rose(tmp_path / "a.csv").n_conditions == 1
    b, c = load_wind_rose(tmp_path / "b.yaml"), load_wind_rose(tmp_path / "c.yaml")
    np.testing.assert_allclose(b.frequency, c.frequency)
    assert c.name == "c"
    with pytest.raises(ConfigError) as err:
        load_wind_rose(tmp_path / "missing.yaml")
    assert err.value.field == "rose"


# --- AEP -----------------------------------------------------------------------------------------

def test_one_turbine_aep_is_the_power_curve_weighted_by_the_rose():
    t = nrel5mw()
    rose = WindRose.from_table(WD, WS, table())
    r = annual_energy(Farm([0.0], [0.0], t), "floris-gauss", rose, base=Inflow(shear_exponent=0))
    expected = HOURS_PER_YEAR * np.sum(rose.frequency * power(t, rose.wind_speed))
    assert r.aep == pytest.approx(expected, rel=1e-12)
    assert r.gain == 0.0 and not r.steering


def test_by_direction_sums_to_the_total(acc2019):
    rose = WindRose.from_table(WD, WS, table())
    r = annual_energy(acc2019.farm, acc2019.model, rose)
    per = r.by_direction()
    np.testing.assert_array_equal(per["wind_direction"], WD)
    assert per["energy"].sum() == pytest.approx(r.aep, rel=1e-12)


def floris_aep(floris_factory, farm, turbine_type, rose_args, yaw=None):
    import floris

    base = floris_factory()
    fm = base.model.copy()
    fm.set(layout_x=farm.x, layout_y=farm.y, turbine_type=[turbine_type],
           reference_wind_height=farm.turbine.hub_height,
           wind_data=floris.WindRose(*rose_args))
    if yaw is not None:
        fm.set(yaw_angles=yaw)
    fm.run()
    return fm.get_farm_AEP()


@pytest.mark.parametrize("name, floris_name", [("nrel_5mw", "nrel_5MW"),
                                               ("iea_15mw", "iea_15MW")])
def test_aep_equals_floris_get_farm_aep(floris_factory, acc2019, name, floris_name):
    t = library_turbine(name)
    k = t.rotor_diameter / acc2019.farm.turbine.rotor_diameter
    farm = Farm(acc2019.farm.x * k, acc2019.farm.y * k, t)
    f = table(1)
    f[3, 2] = 0.0
    ti = 0.05 + 0.1 * table(2) / 1.5
    rose = WindRose.from_table(WD, WS, f, ti)
    ours = annual_energy(farm, "floris-gauss", rose)
    ref = floris_aep(floris_factory, farm, floris_name, (WD, WS, ti, f))
    assert ours.aep == pytest.approx(ref, rel=1e-4)
    rng = np.random.default_rng(3)
    yaw = rng.uniform(-25.0, 25.0, (rose.n_conditions, farm.n_turbines))
    ours = annual_energy(farm, "floris-gauss", rose, yaw=yaw)
    ref = floris_aep(floris_factory, farm, floris_name, (WD, WS, ti, f), yaw)
    assert ours.aep == pytest.approx(ref, rel=1e-4)


def row(n: int = 3) -> Farm:
    return Farm(np.arange(n) * 5 * 126.0, np.zeros(n), nrel5mw())


def test_steering_gains_on_an_aligned_row_and_never_loses():
    rose = WindRose([270.0, 270.0, 0.0, 90.0], [8.0, 10.0, 8.0, 8.0], 0.06, [2, 1, 1, 1])
    r = annual_energy(row(), "floris-gauss", rose, steering=True)
    assert r.steering
    assert r.gain > 0.01
    assert np.all(r.farm_power >= r.baseline_farm_power * (1 - 1e-12))
    # wind from the north: no turbine waked, nothing to steer
    np.testing.assert_array_equal(r.yaw[2], 0.0)
    assert np.any(r.yaw[0] != 0)
    assert r.summary()["gain_percent"] == pytest.approx(100 * r.gain)


def test_robust_steering_yaws_less_and_executor_matches_serial():
    ws, wd, ti = [8.0, 8.0], [270.0, 273.0], [0.06, 0.06]
    farm = row()
    det = steering_yaw(farm, "floris-gauss", ws, wd, ti)
    rob = steering_yaw(farm, "floris-gauss", ws, wd, ti, sigma=4.0)
    assert det.shape == (2, 3)
    assert np.abs(rob[0, 0]) <= np.abs(det[0, 0]) + 1e-9
    with ThreadPoolExecutor(2) as pool:
        par = steering_yaw(farm, "floris-gauss", ws, wd, ti, executor=pool, chunk=1)
    np.testing.assert_array_equal(par, det)


def test_aep_input_errors():
    rose = WindRose([270.0], [8.0], 0.06, [1.0])
    with pytest.raises(InputError, match="yaw"):
        annual_energy(row(), "floris-gauss", rose, steering=True, yaw=np.zeros(3))
    with pytest.raises(InputError) as err:
        annual_energy(row(), "floris-gauss", rose, yaw=np.zeros(4))
    assert err.value.field == "yaw"
    with pytest.raises(InputError, match="steering_options"):
        annual_energy(row(), "floris-gauss", rose, sigma=2.0)


# --- the command ---------------------------------------------------------------------------------

def test_the_command_prints_json_and_writes_netcdf(tmp_path, capsys):
    import xarray as xr

    (tmp_path / "rose.csv").write_text("wind_direction,wind_speed,frequency\n"
                                       "270,8,2\n280,8,1\n0,8,1\n")
    out = tmp_path / "aep.nc"
    code = main(["aep", "acc2019", "--rose", str(tmp_path / "rose.csv"), "--steering",
                 "--json", "--out", str(out)])
    assert code == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["conditions"] == 3 and payload["gain_percent"] > 0
    assert payload["by_direction"]["wind_direction_deg"] == [0.0, 270.0, 280.0]
    ds = xr.load_dataset(out)
    assert ds.attrs["aep_Wh"] == pytest.approx(payload["aep_GWh"] * 1e9)
    assert ds["yaw"].shape == (3, 9)


def test_the_command_reports_a_table(tmp_path, capsys):
    (tmp_path / "rose.csv").write_text("wind_direction,wind_speed\n270,8\n90,9\n")
    assert main(["aep", "--case", "acc2019", "--turbine", "dtu_10mw",
                 "--rose", str(tmp_path / "rose.csv")]) == 0
    out = capsys.readouterr().out
    assert "DTU10MW" in out and "AEP" in out
    assert main(["aep", "acc2019", "--case", "acc2019",
                 "--rose", str(tmp_path / "rose.csv")]) == 2


# --- distinct and calm conditions ----------------------------------------------------------------

def calm_rose(near: float = 2.91) -> WindRose:
    """Calm speeds (0.5, 2.5 m/s), one near the power curve's last zero at 2.9 m/s, and
    repeated conditions (270 deg at 8 m/s three times)."""
    wd = [270.0, 270.0, 0.0, 270.0, 270.0, 270.0, 275.0, 270.0, 90.0]
    ws = [0.5, 2.5, 2.5, near, 8.0, 8.0, 8.0, 8.0, 12.0]
    ti = [0.06, 0.06, 0.06, 0.06, 0.06, 0.06, 0.06, 0.06, 0.08]
    return WindRose(wd, ws, ti, [1.0, 2.0, 1.0, 3.0, 1.0, 2.0, 1.0, 1.0, 1.0])


@pytest.mark.parametrize("model", ["floris-gauss", "bastankhah2016"])
@pytest.mark.parametrize("base, near", [
    (Inflow(), 2.91),
    # denser air and more shear make power at 2.85 m/s: a bound on the speed alone would drop it
    (Inflow(air_density=1.4, shear_exponent=0.2), 2.85),
])
def test_distinct_and_calm_conditions_give_the_full_solve_bit_for_bit(acc2019, model, base,
                                                                      near):
    from robustwf.solver import Controls, evaluate

    rose = calm_rose(near)
    farm = acc2019.farm
    rng = np.random.default_rng(4)
    yaw = rng.uniform(-20.0, 20.0, (rose.n_conditions, farm.n_turbines))
    yaw[5] = yaw[4]  # the repeat of condition 4 has its yaw too; 7 differs
    zero = np.zeros_like(yaw)
    r = annual_energy(farm, model, rose, yaw=yaw, base=base)
    for ours, controls in ((r.baseline_turbine_power, zero), (r.turbine_power, yaw)):
        full = evaluate(farm, rose.inflow(base), Controls(controls), model).power
        np.testing.assert_array_equal(ours, full)
    # not vacuous: calm rows are 0, the row near 2.9 m/s is not, repeats equal
    np.testing.assert_array_equal(r.baseline_turbine_power[:3], 0.0)
    assert r.baseline_turbine_power[3].max() > 0.0
    np.testing.assert_array_equal(r.baseline_turbine_power[5], r.baseline_turbine_power[7])


def test_repeated_and_calm_conditions_are_solved_once_or_not_at_all(acc2019, monkeypatch):
    import robustwf.aep as aep

    solved = []

    def counting(farm, inflow, controls, model, rotor_grid):
        solved.append(np.asarray(inflow.wind_speed).size)
        return evaluate(farm, inflow, controls, model, rotor_grid)

    evaluate = aep.evaluate
    monkeypatch.setattr(aep, "evaluate", counting)
    rose = calm_rose()
    r = annual_energy(acc2019.farm, "floris-gauss", rose)
    # 9 conditions: 3 calm, 270 deg at 8 m/s three times -> 4 distinct ones to solve
    assert solved == [4]
    yaw = np.zeros((rose.n_conditions, acc2019.farm.n_turbines))
    yaw[7, 0] = 10.0
    solved.clear()
    annual_energy(acc2019.farm, "floris-gauss", rose, yaw=yaw)
    assert solved == [4, 5]
    all_calm = WindRose([270.0, 0.0], [1.0, 2.0], 0.06, [1.0, 1.0])
    solved.clear()
    assert annual_energy(acc2019.farm, "floris-gauss", all_calm).aep == 0.0
    assert solved == []
    assert r.aep > 0.0
