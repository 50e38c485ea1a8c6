"""Wake-steering lookup tables: interpolation, smoothing, hysteresis, NetCDF, the batched
serial refine, FLORIS 4.7's YawOptimizationSR as the reference, and ``robustwf lut``."""

from __future__ import annotations

import contextlib
import io
import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from robustwf.aep import WindRose, annual_energy
from robustwf.cli import main
from robustwf.errors import ConfigError, InputError
from robustwf.farm import Farm
from robustwf.lut import Hysteresis, YawTable, build_table, serial_refine, steering_yaw
from robustwf.solver import Controls, Inflow, evaluate
from robustwf.turbine import nrel5mw

D = 125.88


def linear_table() -> YawTable:
    """yaw = direction/10 + speed + 100 ti at turbine 0, its negative at turbine 1 (exactly
    linear in speed and TI; in direction linear except across 350 -> 0)."""
    wd = np.arange(0.0, 360.0, 10.0)
    ws = np.array([6.0, 8.0, 10.0])
    ti = np.array([0.05, 0.10])
    g = wd[:, None, None] / 10 + ws[None, :, None] + 100 * ti[None, None, :]
    return YawTable(wd, ws, ti, np.stack([g, -g], axis=-1), {"note": "test"})


def test_the_table_is_exact_at_nodes_and_linear_between():
    t = linear_table()
    np.testing.assert_allclose(t.yaw(30.0, 8.0, 0.10), [3 + 8 + 10, -(3 + 8 + 10)])
    np.testing.assert_allclose(t.yaw(35.0, 7.0, 0.075)[0], 3.5 + 7 + 7.5)
    assert t(35.0, 7.0, 0.075)[1] == pytest.approx(-(3.5 + 7 + 7.5))


def test_directions_wrap_at_360_and_speed_and_ti_are_clamped():
    t = linear_table()
    # between 350 (35) and 360 == 0 (0): halfway is the mean of the two nodes
    assert t.yaw(355.0, 6.0, 0.05)[0] == pytest.approx(0.5 * (35 + 0) + 6 + 5)
    assert t.yaw(-5.0, 6.0, 0.05)[0] == pytest.approx(t.yaw(355.0, 6.0, 0.05)[0])
    assert t.yaw(725.0, 6.0, 0.05)[0] == pytest.approx(t.yaw(5.0, 6.0, 0.05)[0])
    np.testing.assert_allclose(t.yaw(30.0, 30.0, 0.5), t.yaw(30.0, 10.0, 0.10))
    np.testing.assert_allclose(t.yaw(30.0, 0.0, 0.0), t.yaw(30.0, 6.0, 0.05))


def test_lookup_broadcasts():
    t = linear_table()
    out = t.yaw(np.array([[10.0], [20.0]]), np.array([6.0, 8.0, 9.0]), 0.05)
    assert out.shape == (2, 3, 2)
    assert out[1, 2, 0] == pytest.approx(2 + 9 + 5)


def test_single_node_axes_and_bad_tables():
    t = YawTable([270.0], [8.0], [0.06], np.full((1, 1, 1, 2), 5.0))
    np.testing.assert_allclose(t.yaw([0.0, 200.0], 12.0, 0.2), 5.0)
    with pytest.raises(InputError) as err:
        YawTable([0.0, 10.0], [8.0], [0.06], np.zeros((3, 1, 1, 2)))
    assert err.value.field == "values"
    with pytest.raises(InputError, match="increasing"):
        YawTable([10.0, 0.0], [8.0], [0.06], np.zeros((2, 1, 1, 2)))
    with pytest.raises(InputError):
        t.yaw(np.nan, 8.0, 0.06)


def test_smoothing_keeps_constants_and_the_direction_mean():
    t = linear_table()
    flat = YawTable(t.wind_direction, t.wind_speed, t.turbulence_intensity,
                    np.full(t.values.shape, 7.0))
    np.testing.assert_allclose(flat.smoothed(15.0).values, 7.0)
    s = t.smoothed(15.0)
    np.testing.assert_allclose(s.values.mean(axis=0), t.values.mean(axis=0), rtol=1e-12)
    def largest_jump(v):  # periodic in direction
        return np.abs(np.diff(np.append(v, v[0]))).max()

    assert largest_jump(s.values[:, 0, 0, 0]) < 0.5 * largest_jump(t.values[:, 0, 0, 0])
    assert t.smoothed(0.0) is t
    assert s.attrs["smoothing_deg"] == 15.0
    with pytest.raises(InputError):
        t.smoothed(-1.0)


def test_netcdf_round_trip(tmp_path):
    t = linear_table()
    path = t.save(tmp_path / "sub" / "table.nc")
    back = YawTable.load(path)
    np.testing.assert_array_equal(back.values, t.values)
    np.testing.assert_array_equal(back.wind_direction, t.wind_direction)
    assert back.attrs["note"] == "test"
    assert [p.name for p in path.parent.iterdir()] == ["table.nc"]  # no temporary left
    with pytest.raises(ConfigError):
        YawTable.load(tmp_path / "missing.nc")


def test_hysteresis_holds_the_direction_and_the_yaw():
    t = linear_table()
    plain = Hysteresis(t).run([30.0, 33.0, 29.0], 6.0, 0.05)
    np.testing.assert_allclose(plain[:, 0], [3 + 11, 3.3 + 11, 2.9 + 11])
    held = Hysteresis(t, band=5.0).run([30.0, 33.0, 29.0, 36.0, 352.0], 6.0, 0.05)
    np.testing.assert_allclose(held[:, 0], [14, 14, 14, 3.6 + 11, 0.8 * 35 + 11])
    dead = Hysteresis(t, dead_band=0.5).run([30.0, 33.0, 34.0, 38.0], 6.0, 0.05)
    np.testing.assert_allclose(dead[:, 0], [14, 14, 14, 3.8 + 11])
    with pytest.raises(InputError):
        Hysteresis(t, band=-1.0)


def row(n: int = 3) -> Farm:
    return Farm(np.arange(n) * 5 * D, np.zeros(n), nrel5mw())


def farm_power(farm, ws, wd, ti, yaw):
    return evaluate(farm, Inflow(ws, wd, ti), Controls(yaw), "floris-gauss").farm_power


def test_serial_refine_steers_an_aligned_row_and_leaves_an_unwaked_one():
    farm = row()
    ws, wd, ti = np.array([8.0, 8.0]), np.array([270.0, 0.0]), np.array([0.06, 0.06])
    yaw = serial_refine(farm, "floris-gauss", ws, wd, ti)
    gain = farm_power(farm, ws, wd, ti, yaw) / farm_power(farm, ws, wd, ti, 0.0) - 1
    assert gain[0] > 0.02
    assert abs(yaw[0, 0]) > 10 and yaw[0, 2] == 0.0  # the last turbine wakes nobody
    np.testing.assert_array_equal(yaw[1], 0.0)


def test_serial_refine_batches_conditions_independently():
    farm = row()
    both = serial_refine(farm, "floris-gauss", [8.0, 10.0], [272.0, 266.0], 0.06)
    one = serial_refine(farm, "floris-gauss", 10.0, 266.0, 0.06)
    np.testing.assert_array_equal(both[1], one[0])


def test_serial_refine_is_close_to_the_fast_solver():
    farm = row(4)
    args = (farm, "floris-gauss", [8.0, 8.0], [270.0, 275.0], [0.06, 0.06])
    sr = steering_yaw(*args, method="serial-refine")
    fast = steering_yaw(*args, method="fast")
    p_sr, p_fast = (farm_power(farm, [8.0, 8.0], [270.0, 275.0], 0.06, y) for y in (sr, fast))
    np.testing.assert_allclose(p_sr, p_fast, rtol=5e-3)


def test_robust_refine_maximises_the_expected_power():
    farm = row()
    det = serial_refine(farm, "floris-gauss", 8.0, 270.0, 0.06)
    rob = serial_refine(farm, "floris-gauss", 8.0, 270.0, 0.06, sigma=5.0)
    from robustwf.optimization import wind_direction_points

    off, w = wind_direction_points(5.0, 5)

    def expected(yaw):
        return farm_power(farm, 8.0, 270.0 + off, 0.06, yaw + off[:, None]) @ w

    assert expected(rob[0]) >= expected(det[0])
    assert not np.array_equal(rob, det)


def test_steering_inputs_are_checked():
    with pytest.raises(InputError) as err:
        steering_yaw(row(), "floris-gauss", 8.0, 270.0, 0.06, method="grid")
    assert err.value.field == "method"
    with pytest.raises(InputError, match="bounds"):
        serial_refine(row(), "floris-gauss", 8.0, 270.0, 0.06, bounds=(5.0, 25.0))


def test_a_symmetric_row_gets_an_antisymmetric_table():
    table = build_table(row(), "floris-gauss", [262.0, 270.0, 278.0], [8.0], [0.06])
    assert table.shape == (3, 1, 1) and table.n_turbines == 3
    assert table.attrs["method"] == "serial-refine"
    np.testing.assert_allclose(table.values[0, 0, 0], -table.values[2, 0, 0], atol=1e-9)


def test_an_executor_gives_the_same_table():
    args = (row(), "floris-gauss", [266.0, 270.0, 274.0, 278.0], [8.0, 9.0], [0.06])
    serial = build_table(*args)
    with ThreadPoolExecutor(2) as pool:
        parallel = build_table(*args, executor=pool, chunk=3)
    np.testing.assert_array_equal(parallel.values, serial.values)


def test_the_table_gains_at_least_floriss_serial_refine(floris_factory):
    """FLORIS 4.7's YawOptimizationSR on the same grid: our batched refine's AEP gain (computed
    by our evaluator, which equals FLORIS's to 1e-14) is at least FLORIS's minus 0.05 points."""
    from floris.optimization.yaw_optimization.yaw_optimizer_sr import YawOptimizationSR

    farm = Farm([0.0, 5 * D, 10 * D, 0.0, 5 * D, 10 * D], [0.0, 0.0, 0.0, 3 * D, 3 * D, 3 * D],
                nrel5mw())
    wd = np.arange(255.0, 290.0, 5.0)
    fm = floris_factory().model
    # the fixture's model is shared: clear the yaw an earlier test left in it
    fm.set(layout_x=farm.x, layout_y=farm.y, wind_directions=wd,
           wind_speeds=np.full(wd.size, 8.0), turbulence_intensities=np.full(wd.size, 0.06),
           yaw_angles=np.zeros((wd.size, farm.n_turbines)))
    with contextlib.redirect_stdout(io.StringIO()):
        df = YawOptimizationSR(fm, minimum_yaw_angle=-25.0, maximum_yaw_angle=25.0).optimize()
    yaw_floris = np.vstack(df.yaw_angles_opt.values)
    table = build_table(farm, "floris-gauss", wd, [8.0], [0.06])
    rose = WindRose(wd, 8.0, 0.06, np.ones(wd.size))
    ours = annual_energy(farm, "floris-gauss", rose, yaw=table.values[:, 0, 0, :])
    theirs = annual_energy(farm, "floris-gauss", rose, yaw=yaw_floris)
    assert theirs.gain > 0.01
    assert 100 * ours.gain >= 100 * theirs.gain - 0.05


def test_the_command_writes_scores_and_draws(tmp_path, capsys):
    rose = tmp_path / "rose.csv"
    rose.write_text("wind_direction,wind_speed,frequency\n265,8,1\n270,8,2\n275,8,1\n")
    out = tmp_path / "t.nc"
    code = main(["lut", "--x", "0,630,1260", "--y", "0,0,0", "--model", "floris-gauss",
                 "--directions", "260:281:5", "--speeds", "8", "--out", str(out),
                 "--rose", str(rose), "--figures", str(tmp_path / "fig"), "--smooth", "2",
                 "--json"])
    assert code == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["shape"] == [5, 1, 1] and payload["gain_percent"] > 0
    assert sorted(p.name for p in (tmp_path / "fig").iterdir()) == ["lut_gain.png",
                                                                     "lut_yaw.png"]
    table = YawTable.load(out)
    np.testing.assert_array_equal(table.wind_direction, [260.0, 265.0, 270.0, 275.0, 280.0])
    assert table.attrs["smoothing_deg"] == 2.0


def test_the_command_prints_a_summary(tmp_path, capsys):
    out = tmp_path / "t.nc"
    assert main(["lut", "acc2019", "--directions", "270,280", "--method", "fast",
                 "--sigma", "2", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "2 directions x 1 speeds" in text and "fast" in text
    assert YawTable.load(out).attrs["sigma_deg"] == 2.0
