"""The ``lut`` controller (issue 18, item 4): the yaw looked up in a robust table for the
estimated (or nominal) inflow, the table built from the case once per process or read from a
``robustwf lut`` file checked against the farm, and the lut row of ``run_benchmark`` and
``robustwf run``."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest
import yaml

from robustwf.cases import load_case
from robustwf.cli import main
from robustwf.control import (
    ControllerSettings,
    WindFarmController,
    controller_table,
    lut_grid,
)
from robustwf.errors import ConfigError, InputError
from robustwf.link.controller import Measurements
from robustwf.link.protocol import get_layout
from robustwf.lut import YawTable, build_table
from robustwf.solver import Controls, evaluate


@pytest.fixture(scope="module")
def row3(row3_spec):
    return load_case(row3_spec)


def linear_table(case, *, x=None, y=None, turbine="nrel_5MW") -> YawTable:
    """yaw = (wd - 270) / 2 + (ws - 8) + 100 (ti - 0.06) at turbine 0, twice that at turbine 1,
    zero at turbine 2: every input moves the lookup, and each node differs."""
    wd = np.arange(0.0, 360.0, 2.0)
    ws = np.array([4.0, 8.0, 12.0])
    ti = np.array([0.0, 0.06, 0.5])
    rel = np.mod(wd - 270.0 + 180.0, 360.0) - 180.0
    g = rel[:, None, None] / 2 + (ws[None, :, None] - 8.0) + 100 * (ti[None, None, :] - 0.06)
    values = np.stack([g, 2 * g, 0 * g], axis=-1)
    return YawTable(wd, ws, ti, values, {"turbine": turbine, "sigma_deg": 1.5},
                    x=case.farm.x if x is None else x, y=case.farm.y if y is None else y)


def measurements(case, time_s: float) -> Measurements:
    """The 2019 layout's request: the surrogate's greedy powers at the nominal inflow, with a
    slow ripple so successive estimates differ."""
    layout = get_layout("2019")
    p = evaluate(case.farm, case.inflow, Controls(), case.model).power[0]
    values = np.zeros((case.n_turbines, layout.n_inputs))
    values[:, layout.inputs.index("generator_power_W")] = p * (1 + 0.05 * np.sin(time_s / 37))
    return Measurements(time_s=time_s, layout=layout, values_tm=values)


def drive(ctrl: WindFarmController, duration_s: float, dt: float = 1.0):
    """Feed requests every ``dt`` up to ``duration_s``; the set-points after each."""
    return [ctrl.update(t, measurements(ctrl.case, t))
            for t in np.arange(0.0, duration_s + 1e-9, dt)]


def test_setpoints_are_the_table_lookup_for_the_estimate_used(row3, tmp_path):
    table = linear_table(row3)
    path = table.save(tmp_path / "table.nc")
    settings = ControllerSettings.from_case(row3, variant="lut", lut_file=str(path), seed=4)
    ctrl = WindFarmController(row3, settings)
    out = drive(ctrl, 300.0)
    assert [u.time_s for u in ctrl.updates] == [100.0, 200.0, 300.0]
    for u in ctrl.updates:
        assert u.lut_inflow == "estimated" and not u.held
        expected = table.yaw(u.wind_direction_deg, u.wind_speed_m_s, u.turbulence_intensity)
        np.testing.assert_array_equal(u.table_yaw_deg, expected)
        np.testing.assert_allclose(u.yaw_deg, np.clip(expected, -25.0, 25.0), atol=1e-12)
        assert u.lookup_direction_deg == pytest.approx(u.wind_direction_deg % 360.0)
        assert u.sigma_deg == 1.5  # the table's, not the controller's
        np.testing.assert_array_equal(u.pitch_deg, 0.0)
        assert u.direction_readings_source == "synthetic"
    # the updates read different estimates, so different table values
    assert len({tuple(np.round(u.table_yaw_deg, 9)) for u in ctrl.updates}) == 3
    # at the yaw rate (1 deg/s) the set-points reach the last update's target, relative to
    # the direction the table was read for
    last, final = ctrl.updates[-1], drive_more(ctrl, 300.0, 60.0)
    assert final.wind_direction_deg == last.wind_direction_deg
    np.testing.assert_allclose(final.yaw_deg, last.yaw_deg, atol=1e-9)
    assert out[-1].wind_direction_deg == last.wind_direction_deg


def drive_more(ctrl: WindFarmController, start_s: float, duration_s: float):
    """Go on from ``start_s`` for ``duration_s`` (no update in between); the last set-points."""
    last = None
    for t in np.arange(start_s + 1.0, start_s + duration_s + 1e-9, 1.0):
        last = ctrl.update(t, measurements(ctrl.case, t))
    return last


def test_estimated_inflow_is_the_closed_loop_estimate_and_nominal_is_the_case(row3, tmp_path):
    table = linear_table(row3)
    path = str(table.save(tmp_path / "table.nc"))
    closed = WindFarmController(row3, ControllerSettings.from_case(row3, variant="closed-loop",
                                                                   seed=4))
    lut = WindFarmController(row3, ControllerSettings.from_case(row3, variant="lut",
                                                                lut_file=path, seed=4))
    nominal = WindFarmController(row3, ControllerSettings.from_case(
        row3, variant="lut", lut_file=path, seed=4, lut_inflow="nominal"))
    for ctrl in (closed, lut, nominal):
        drive(ctrl, 100.0)
    # until the first update both held greedy yaw and got the same requests and readings
    c, e, n = closed.updates[0], lut.updates[0], nominal.updates[0]
    assert (e.wind_speed_m_s, e.turbulence_intensity, e.wind_direction_deg) == (
        c.wind_speed_m_s, c.turbulence_intensity, c.wind_direction_deg)
    np.testing.assert_array_equal(e.direction_readings_deg, c.direction_readings_deg)
    assert nominal._estimator is None and lut._estimator is not None
    assert n.lut_inflow == "nominal" and n.direction_readings_deg is None
    assert (n.wind_speed_m_s, n.turbulence_intensity, n.wind_direction_deg) == (8.0, 0.06, 270.0)
    np.testing.assert_allclose(n.yaw_deg, table.yaw(270.0, 8.0, 0.06))
    assert not np.allclose(e.yaw_deg, n.yaw_deg)
    # the expected power is the surrogate's over the table's direction scenarios
    from robustwf.optimization.scenarios import wind_direction_points
    from robustwf.solver import Inflow

    off, w = wind_direction_points(1.5, 5)
    p = evaluate(row3.farm, Inflow(np.full(5, 8.0), 270.0 + off, np.full(5, 0.06),
                                   shear_exponent=0.0),
                 Controls(n.yaw_deg[None, :] + off[:, None]), row3.model).farm_power
    assert n.expected_power_W == pytest.approx(float(p @ w), rel=1e-12)


def test_hysteresis_dead_band_holds_the_yaw(row3, tmp_path):
    path = str(linear_table(row3).save(tmp_path / "table.nc"))
    ctrl = WindFarmController(row3, ControllerSettings.from_case(
        row3, variant="lut", lut_file=path, seed=4, lut_dead_band_deg=90.0))
    drive(ctrl, 300.0)
    first = ctrl.updates[0].yaw_deg
    for u in ctrl.updates[1:]:
        np.testing.assert_array_equal(u.yaw_deg, first)
    assert not np.allclose(ctrl.updates[1].table_yaw_deg, first)
    with pytest.raises(InputError) as err:
        ControllerSettings.from_case(row3, variant="lut", lut_direction_band_deg=-1.0)
    assert err.value.field == "lut_direction_band_deg"
    with pytest.raises(InputError) as err:
        ControllerSettings.from_case(row3, variant="lut", lut_inflow="measured")
    assert err.value.field == "lut_inflow"


def test_a_table_of_another_farm_is_refused(row3, tmp_path):
    cases = {
        "two.nc": (YawTable([270.0], [8.0], [0.06], np.zeros((1, 1, 1, 2)),
                            x=[0.0, 632.0], y=[0.0, 0.0]), ".turbine"),
        "moved.nc": (linear_table(row3, x=row3.farm.x + [0.0, 0.0, 50.0]), ".x, y"),
        "type.nc": (linear_table(row3, turbine="iea_15MW"), ".turbine_type"),
    }
    for name, (table, suffix) in cases.items():
        path = str(table.save(tmp_path / name))
        with pytest.raises(ConfigError) as err:
            WindFarmController(row3, ControllerSettings.from_case(row3, variant="lut",
                                                                  lut_file=path))
        assert err.value.field == name + suffix
    with pytest.raises(ConfigError) as err:
        controller_table(row3, ControllerSettings(variant="lut",
                                                  lut_file=str(tmp_path / "none.nc")))
    assert err.value.field == "table"
    # the command refuses it before any run starts
    spec = tmp_path / "row3.yaml"
    spec.write_text(yaml.safe_dump(_spec(row3)))
    err_out = io.StringIO()
    with contextlib.redirect_stderr(err_out):
        code = main(["run", str(spec), "--controllers", "greedy,lut", "--lut",
                     str(tmp_path / "moved.nc"), "--out", str(tmp_path / "out"),
                     "--no-figures", "--duration", "50"])
    assert code != 0
    assert "moved.nc.x, y" in err_out.getvalue()
    assert not list((tmp_path / "out").glob("*_plant.nc"))


def _spec(case) -> dict:
    return {"name": case.name,
            "farm": {"x": case.farm.x.tolist(), "y": case.farm.y.tolist()},
            "turbine": {"type": "nrel5mw", "rotor_diameter": 126.4},
            "model": {"name": "bastankhah2016", "params": "paper"},
            "inflow": {"wind_speed": 8.0, "wind_direction": 270.0,
                       "turbulence_intensity": 0.06, "shear_exponent": 0.0},
            "controller": dict(case.sections["controller"])}


def test_the_built_table_is_the_controllers_robust_yaw_and_is_built_once(row3):
    settings = ControllerSettings.from_case(row3, variant="lut")
    table = controller_table(row3, settings)
    assert controller_table(row3, ControllerSettings.from_case(row3, variant="lut",
                                                               seed=9)) is table
    wd, ws, ti = lut_grid(row3)
    # the estimator's bounds (defaults 6-10 m/s, 0-0.4) and +-30 deg around 270 at 2 deg
    assert (ws.min(), ws.max(), ti.min(), ti.max()) == (6.0, 10.0, 0.0, 0.4)
    assert 0.06 in ti and set(np.arange(240.0, 301.0, 2.0)) <= set(wd)
    assert table.shape == (wd.size, ws.size, ti.size)
    sigma = 6.0 / np.sqrt(3)
    assert table.attrs["sigma_deg"] == pytest.approx(sigma)
    node = build_table(row3.farm, row3.model, [270.0], [8.0], [0.06], sigma=sigma,
                       base=row3.inflow)
    np.testing.assert_array_equal(table.yaw(270.0, 8.0, 0.06), node.values[0, 0, 0])
    assert np.any(np.abs(node.values) > 1.0)
    other = controller_table(row3, ControllerSettings.from_case(row3, variant="lut",
                                                                yaw_bounds=(-10.0, 10.0)))
    assert other is not table and np.abs(other.values).max() <= 10.0


def test_run_benchmark_runs_lut_beside_the_closed_loop(row3):
    from robustwf.closed_loop import run_benchmark
    from robustwf.plant.emulator import EmulatorSettings

    runs = run_benchmark(row3, ("greedy", "closed-loop", "lut"),
                         EmulatorSettings(duration_s=230.0, seed=3), show_progress=False,
                         jobs=3)
    assert list(runs) == ["greedy", "closed-loop", "lut"]
    lut, closed = runs["lut"], runs["closed-loop"]
    table = controller_table(row3, ControllerSettings.from_case(row3, variant="lut"))
    assert [u.time_s for u in lut.updates] == [100.0, 200.0]
    for u in lut.updates:
        np.testing.assert_array_equal(
            u.yaw_deg, table.yaw(u.wind_direction_deg, u.wind_speed_m_s,
                                 u.turbulence_intensity))
        assert u.direction_readings_source == "measured"
    # the same plant and readings until the first update: the same estimate
    a, b = lut.updates[0], closed.updates[0]
    assert (a.wind_speed_m_s, a.turbulence_intensity, a.wind_direction_deg) == (
        b.wind_speed_m_s, b.turbulence_intensity, b.wind_direction_deg)
    from robustwf.closed_loop import window_means

    before, after = window_means(lut.plant, [(0.0, 100.0), (100.0, 230.0)])
    greedy = window_means(runs["greedy"].plant, [(0.0, 100.0), (100.0, 230.0)])
    assert before == greedy[0] and after != greedy[1]
    assert lut.n_exchanges == 460


def test_robustwf_run_takes_a_table_written_by_robustwf_lut(row3, tmp_path):
    spec = tmp_path / "row3.yaml"
    spec.write_text(yaml.safe_dump(_spec(row3)))
    table_path = tmp_path / "yaw.nc"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["lut", str(spec), "--directions", "250:292:4", "--speeds", "7,9",
                     "--tis", "0.04,0.1", "--sigma", "2", "--out", str(table_path)]) == 0
    table = YawTable.load(table_path)
    np.testing.assert_array_equal(table.x, row3.farm.x)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["run", str(spec), "--controllers", "greedy,lut", "--lut", str(table_path),
                     "--lut-inflow", "nominal", "--duration", "120", "--no-figures", "--json",
                     "--out", str(tmp_path / "out")]) == 0
    out = json.loads(buf.getvalue())
    (u,) = out["controllers"]["lut"]["updates"]
    assert u["lut_inflow"] == "nominal" and u["sigma_deg"] == 2.0
    np.testing.assert_allclose(u["table_yaw_deg"], table.yaw(270.0, 8.0, 0.06))
    np.testing.assert_allclose(u["yaw_deg"], table.yaw(270.0, 8.0, 0.06))
    assert "lut_inflow" not in out["controllers"]["greedy"]


@pytest.mark.parametrize("variant, estimator", [("closed-loop", "batch"), ("greedy", "batch"),
                                                ("closed-loop", "ukf")])
def test_runs_inline_at_is_false_exactly_at_the_control_updates(row3, variant, estimator):
    settings = ControllerSettings.from_case(row3, variant=variant, estimator=estimator, seed=1)
    ctrl = WindFarmController(row3, settings)
    quick, updated = [], []
    for t in np.arange(20.0, 20.0 + 250.0 + 1e-9, 1.0):  # the first request's time is t0
        quick.append(ctrl.runs_inline_at(t))
        before = len(ctrl.updates)
        ctrl.update(t, measurements(row3, t))
        updated.append(len(ctrl.updates) > before)
    if estimator == "ukf":  # each sample runs the filter: never called quick
        assert not any(quick)
    else:
        assert quick == [not u for u in updated]
    assert any(updated) == (variant != "greedy")
