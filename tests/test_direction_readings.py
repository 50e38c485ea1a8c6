"""Per-turbine wind-direction readings from the plant (issue 15, item 4): the reading error's
statistics, the reading following the plant's local true direction, seeding, the SOWFA layout
that carries the readings over a real socket, the controller's measured and synthetic readings
and ``robustwf run --seed``."""

import functools
import json
import threading

import numpy as np
import pytest
import yaml

from robustwf.cases import load_case
from robustwf.cli import main
from robustwf.closed_loop import run_closed_loop
from robustwf.control import ControllerSettings, WindFarmController
from robustwf.conventions import angle_difference, wrap_360
from robustwf.errors import ConfigError, InputError
from robustwf.farm import Farm
from robustwf.link.controller import Setpoints, measurements_from_values
from robustwf.link.protocol import DIRECTION_READING_FIELD, LAYOUTS, encode_request
from robustwf.link.server import LinkServer
from robustwf.plant.base import RunSettings
from robustwf.plant.driver import run_plant, sowfa_client
from robustwf.plant.inflow import InflowRealisation, _ou
from robustwf.plant.registry import PLANTS
from robustwf.plant.wire_clients import ValuesWire
from robustwf.turbine import nrel5mw

QUICK = {"foxes": {"spinup_s": 0.0}}


@pytest.fixture(scope="module")
def row3() -> Farm:
    t = nrel5mw()
    return Farm(np.arange(3) * 5 * t.rotor_diameter, np.zeros(3), t, name="row3")


@pytest.fixture(params=sorted(PLANTS))
def entry(request):
    entry = PLANTS[request.param]
    try:
        entry.check_available()
    except ConfigError as err:
        pytest.skip(f"plant {entry.name!r} cannot run here: {err}")
    return entry


def _own(entry):
    return entry.settings_class()(**QUICK.get(entry.name, {}))


# ---------------------------------------------------------------- the reading error


def test_the_reading_error_is_an_ou_process_of_the_set_std_and_time_scale():
    s = RunSettings(duration_s=100000.0, dt_s=2.0, direction_reading_std=6.0,
                    direction_reading_tau_s=60.0, seed=3)
    err = InflowRealisation.generate(s, 9).direction_reading_error_kt
    assert err.shape == (s.n_steps + 1, 9)
    # std of the mean of an OU record: std sqrt(2 tau / T) = 6 sqrt(120 / 1e5) = 0.21 deg
    # per turbine, 0.07 deg over 9 independent turbines; relative std error of the std
    # sqrt(tau / T) = 2.4 % per turbine, 0.8 % over 9
    assert abs(err.mean()) < 0.25
    assert err.std() == pytest.approx(6.0, rel=0.03)
    np.testing.assert_allclose(err.std(axis=0), 6.0, rtol=0.08)
    for lag_s in (2.0, 30.0, 60.0, 120.0):
        m = int(lag_s / s.dt_s)
        rho = np.mean([np.corrcoef(err[:-m, j], err[m:, j])[0, 1] for j in range(9)])
        assert rho == pytest.approx(np.exp(-lag_s / 60.0), abs=0.03), lag_s
    # independent between turbines
    corr = np.corrcoef(err.T)
    assert np.max(np.abs(corr[~np.eye(9, dtype=bool)])) < 0.05


def test_the_readings_stream_leaves_the_other_streams_unchanged():
    base = RunSettings(duration_s=200.0, seed=11)
    a = InflowRealisation.generate(base, 3, n_extra=5)
    b = InflowRealisation.generate(RunSettings(duration_s=200.0, seed=11,
                                               direction_reading_std=1.0,
                                               direction_reading_tau_s=5.0), 3, n_extra=5)
    for name in ("wind_speed", "wind_direction", "rotor_factor_kt", "speed_factor_t",
                 "direction_offset_t"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert not np.allclose(a.direction_reading_error_kt, b.direction_reading_error_kt)
    # the first four streams are those of SeedSequence(seed).spawn(4), as before the readings
    speed_rng = np.random.default_rng(np.random.SeedSequence(11).spawn(4)[0])
    n = base.n_steps + 5 + 1
    speed = base.wind_speed + _ou(speed_rng, n, base.dt_s, base.speed_std, base.speed_tau_s)
    np.testing.assert_array_equal(a.wind_speed, np.maximum(speed, 0.5))


def test_a_shorter_run_is_the_start_of_a_longer_one_in_the_readings_too():
    short = InflowRealisation.generate(RunSettings(duration_s=50.0, seed=2), 3)
    long = InflowRealisation.generate(RunSettings(duration_s=500.0, seed=2), 3)
    k = short.time_s.size
    np.testing.assert_array_equal(short.direction_reading_error_kt,
                                  long.direction_reading_error_kt[:k])


def test_a_realisation_built_without_reading_errors_reads_the_truth():
    r = InflowRealisation(time_s=np.arange(4.0), wind_speed=np.full(4, 8.0),
                          wind_direction=np.full(4, 270.0), rotor_factor_kt=np.zeros((4, 2)),
                          speed_factor_t=np.ones(2), direction_offset_t=np.zeros(2))
    np.testing.assert_array_equal(r.direction_reading_error_kt, np.zeros((4, 2)))


@pytest.mark.parametrize("field", ["direction_reading_std", "direction_reading_tau_s"])
def test_bad_reading_settings_are_clear_errors(field):
    with pytest.raises(InputError) as err:
        RunSettings(**{field: -1.0})
    assert err.value.field == f"emulator.{field}"


# ---------------------------------------------------------------- the plants' readings


def test_every_plant_reads_its_local_true_direction_plus_the_error(entry, row3):
    run = RunSettings(duration_s=30.0, seed=8, direction_std=4.0, direction_tau_s=20.0,
                      direction_heterogeneity=2.0)
    with entry.build(row3, run, _own(entry)) as plant:
        plant.apply(np.array([280.0, 265.0, 270.0]), np.zeros(3))
        rows = [plant.step() for _ in range(run.n_steps)]
        inflow, extra, adv = plant.inflow, plant._n_extra, plant.advection_steps_t
    local = np.array([r["local_wind_direction"] for r in rows])
    reading = np.array([r["direction_reading"] for r in rows])
    heading = np.array([r["heading_deg"] for r in rows])
    yaw = np.array([r["yaw_deg"] for r in rows])
    k = np.arange(run.n_steps)[:, None]
    # the direction the plant yaws each turbine against: farm-wide, advected, plus its offset
    truth = inflow.wind_direction[k + extra - adv[None, :]] + inflow.direction_offset_t
    np.testing.assert_allclose(angle_difference(local, truth), 0.0, atol=1e-9)
    np.testing.assert_allclose(angle_difference(local, heading + yaw), 0.0, atol=1e-9)
    err = inflow.direction_reading_error_kt[k[:, 0] + extra]
    np.testing.assert_allclose(angle_difference(reading, local), err, atol=1e-9)
    assert np.all((reading >= 0.0) & (reading < 360.0))


def test_without_reading_error_the_reading_is_the_truth_and_follows_the_wandering_wind(row3):
    entry = PLANTS["emulator"]
    run = RunSettings(duration_s=600.0, seed=1, direction_std=5.0, direction_tau_s=60.0,
                      direction_reading_std=0.0)
    with entry.build(row3, run) as plant:
        rows = [plant.step() for _ in range(run.n_steps)]
    reading = np.array([r["direction_reading"] for r in rows])
    farm = np.array([r["wind_direction"] for r in rows])
    np.testing.assert_array_equal(reading, np.array([r["local_wind_direction"] for r in rows]))
    # turbine 0 is at the upstream edge: its reading is the farm-wide direction plus its offset
    offset = angle_difference(reading[:, 0], farm)
    np.testing.assert_allclose(offset, offset[0], atol=1e-9)
    assert np.ptp(reading[:, 0]) > 5.0  # it wanders with the wind


def test_two_seeds_give_different_readings_and_one_seed_the_same(row3):
    entry = PLANTS["emulator"]

    def readings(seed):
        with entry.build(row3, RunSettings(duration_s=5.0, seed=seed)) as plant:
            return np.array([plant.step()["direction_reading"] for _ in range(10)])

    a, b, c = readings(4), readings(4), readings(5)
    np.testing.assert_array_equal(a, b)
    assert np.min(np.abs(angle_difference(a, c))) > 1e-6


def test_the_time_series_records_the_readings_beside_the_truth(row3, tmp_path):
    client = _Fixed(3)
    ds = run_plant("tcp://unused", row3, "emulator", RunSettings(duration_s=3.0, seed=3),
                   out=tmp_path / "plant.nc", connect=lambda *a, **k: client)
    for name in ("direction_reading", "local_wind_direction"):
        assert ds[name].dims == ("time", "turbine") and ds[name].attrs["units"] == "deg"
    assert ds.attrs["emulator_direction_reading_std"] == 6.0
    assert ds.attrs["emulator_direction_reading_tau_s"] == 60.0


class _Fixed:
    """A plain wire client answering greedy headings."""

    def __init__(self, n, layout="2019"):
        self.n, self.layout, self.values = n, layout, []

    def exchange(self, time_s, values_tm):
        self.values.append(np.array(values_tm))
        return np.column_stack([np.full(self.n, 270.0), np.zeros(self.n)])

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None


# ---------------------------------------------------------------- the wire


def test_the_2019_direction_layout_is_2019_plus_the_reading():
    lay = LAYOUTS["2019+direction"]
    assert lay.inputs == (*LAYOUTS["2019"].inputs, DIRECTION_READING_FIELD)
    assert lay.outputs == LAYOUTS["2019"].outputs
    assert lay.unit_of(DIRECTION_READING_FIELD) == "deg"
    from robustwf.link.rosco_protocol import ROSCO_LAYOUT

    assert DIRECTION_READING_FIELD in ROSCO_LAYOUT.inputs  # both wires feed the controller alike


def test_the_values_wire_sends_the_fields_of_its_clients_layout(row3):
    outputs = {"power_W": np.array([1.0, 2.0, 3.0]), "torque_per_rho": np.array([4.0, 5, 6]),
               "thrust_per_rho": np.array([7.0, 8, 9]),
               "direction_reading": np.array([268.0, 271.0, 272.5])}
    for layout, width in (("2019", 3), ("2019+direction", 4)):
        client = _Fixed(3, layout)
        ValuesWire(client).exchange_outputs(20000.0, outputs)
        assert client.values[0].shape == (3, width)
    np.testing.assert_array_equal(client.values[0][:, 3], outputs["direction_reading"])
    with pytest.raises(InputError) as err:
        ValuesWire(_Fixed(3, "2020"))
    assert err.value.field == "layout"


class _Recorder:
    """A controller that holds greedy setpoints and keeps every request's readings."""

    runs_inline = True

    def __init__(self, n):
        self.n = n
        self.readings = []

    def initial_setpoints(self):
        return Setpoints.uniform(self.n)

    def update(self, time_s, measurements):
        self.readings.append(np.array(measurements.wind_direction_reading_deg))
        return None


def test_the_plants_readings_reach_the_controller_over_a_real_socket(row3):
    ctrl = _Recorder(3)
    server = LinkServer(ctrl, 3, bind="tcp://127.0.0.1:0", layout="2019+direction",
                        budget_s=30.0, idle_timeout_s=60.0)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        ds = run_plant(server.endpoint, row3, "emulator", RunSettings(duration_s=10.0, seed=9),
                       connect=functools.partial(sowfa_client, layout="2019+direction"),
                       timeout_s=30.0)
    finally:
        server.stop()
        thread.join(30.0)
    sent = ds["direction_reading"].values
    got = np.array(ctrl.readings)
    assert got.shape == sent.shape == (20, 3)
    # exactly the plant's readings, as SOWFA prints them (C++ float, 6 significant digits)
    expected = np.array([[float(v) for v in encode_request(0.0, row).split()[1:]]
                         for row in sent])
    np.testing.assert_array_equal(got, expected)
    assert np.max(np.abs(got - sent)) < 5e-4 + 3e-5  # half a digit of 6, plus float32


# ---------------------------------------------------------------- the controller


def _measurements(t, readings=None):
    values = np.column_stack([np.full(3, 1.5e6), np.full(3, 1e5), np.full(3, 1e5)])
    if readings is None:
        return measurements_from_values(t, values, "2019")
    return measurements_from_values(t, np.column_stack([values, readings]), "2019+direction")


def _first_update(case, settings, readings=None):
    ctrl = WindFarmController(case, settings)
    for k in range(int(100.0 / 0.5) + 1):
        ctrl.update(0.5 * k, _measurements(0.5 * k, readings))
    assert len(ctrl.updates) == 1
    return ctrl.updates[0]


def test_the_controller_uses_the_latest_measured_readings_at_an_update(row3_spec):
    case = load_case(row3_spec)
    readings = np.array([272.0, 273.0, 274.0])
    u = _first_update(case, ControllerSettings.from_case(case, variant="closed-loop"), readings)
    assert u.direction_readings_source == "measured"
    np.testing.assert_array_equal(u.direction_readings_deg, readings)
    assert u.wind_direction_deg == pytest.approx(273.0, abs=0.1)


def test_the_synthetic_readings_stay_available(row3_spec):
    case = load_case(row3_spec)
    readings = np.array([272.0, 273.0, 274.0])
    for given in (None, readings):  # 2019 layout (auto), or synthetic asked for explicitly
        settings = ControllerSettings.from_case(case, variant="closed-loop", seed=3,
                                                direction_readings="synthetic"
                                                if given is not None else None)
        u = _first_update(case, settings, given)
        assert u.direction_readings_source == "synthetic"
        expected = 270.0 + 6.0 * np.random.default_rng(3).standard_normal(3)
        np.testing.assert_array_equal(u.direction_readings_deg, expected)


def test_measured_readings_on_a_layout_without_them_is_a_clear_error(row3_spec):
    case = load_case(row3_spec)
    settings = ControllerSettings.from_case(case, variant="closed-loop",
                                            direction_readings="measured")
    with pytest.raises(InputError) as err:
        _first_update(case, settings)
    assert err.value.field == "direction_readings"
    with pytest.raises(InputError) as err:
        run_closed_loop(case, "closed-loop", RunSettings(duration_s=5.0), settings,
                        layout="2019")
    assert err.value.field == "direction_readings"
    with pytest.raises(InputError) as err:
        ControllerSettings(direction_readings="psychic")
    assert err.value.field == "direction_readings"


def test_the_case_can_choose_the_readings(row3_spec):
    case = load_case({**row3_spec, "controller": {**row3_spec["controller"],
                                                  "direction_readings": "synthetic"}})
    assert ControllerSettings.from_case(case).direction_readings == "synthetic"


def test_a_layout_for_the_rosco_link_is_a_clear_error(row3_spec):
    case = load_case(row3_spec)
    with pytest.raises(InputError) as err:
        run_closed_loop(case, "greedy", RunSettings(duration_s=5.0), link="rosco",
                        layout="2019")
    assert err.value.field == "layout"


# ---------------------------------------------------------------- closed loop and run --seed


def test_a_closed_loop_feeds_the_plants_readings_to_the_controller(row3_spec):
    case = load_case(row3_spec)
    run = run_closed_loop(case, "closed-loop", RunSettings(duration_s=110.0, seed=2))
    (u,) = run.updates
    assert u.direction_readings_source == "measured"
    k = int(np.argmin(np.abs(run.plant["time"].values - u.time_s)))
    sent = run.plant["direction_reading"].values
    # the reading of the update's request (float32, 6 digits on the wire)
    np.testing.assert_allclose(u.direction_readings_deg, sent[k], atol=5.3e-4)
    assert u.wind_direction_deg == pytest.approx(
        float(wrap_360(np.mean(u.direction_readings_deg))), abs=1.0)


def test_the_paper_wire_and_synthetic_readings_still_run(row3_spec):
    case = load_case(row3_spec)
    run = run_closed_loop(case, "robust", RunSettings(duration_s=110.0, seed=2), layout="2019")
    (u,) = run.updates
    assert u.direction_readings_source == "synthetic"
    expected = 270.0 + 6.0 * np.random.default_rng(2).standard_normal(3)  # the run's seed
    np.testing.assert_array_equal(u.direction_readings_deg, expected)


def _cli_run(tmp_path, case_file, *extra):
    out = tmp_path / "_".join(["out", *extra]).replace("-", "")
    args = ["run", str(case_file), "--duration", "110", "--controllers", "closed-loop",
            "--out", str(out), "--json", "--no-figures", "--jobs", "1", *extra]
    return args


def test_run_seed_seeds_the_controllers_readings(tmp_path, capsys, row3_spec):
    case_file = tmp_path / "row3.yaml"
    case_file.write_text(yaml.safe_dump(row3_spec))
    got = {}
    for extra in (("--seed", "0"), ("--seed", "1"),
                  ("--seed", "1", "--layout", "2019", "--readings", "synthetic")):
        assert main(_cli_run(tmp_path, case_file, *extra)) == 0
        payload = json.loads(capsys.readouterr().out)
        (u,) = payload["controllers"]["closed-loop"]["updates"]
        got[extra] = u
    m0, m1, s1 = got.values()
    assert m0["direction_readings_source"] == m1["direction_readings_source"] == "measured"
    assert np.min(np.abs(np.subtract(m0["direction_readings_deg"],
                                     m1["direction_readings_deg"]))) > 1e-3
    assert s1["direction_readings_source"] == "synthetic"
    np.testing.assert_allclose(s1["direction_readings_deg"],
                               270.0 + 6.0 * np.random.default_rng(1).standard_normal(3))
    for u in (m0, m1):
        assert abs(u["plant_local_wind_direction_deg"] - 270.0) < 20.0
