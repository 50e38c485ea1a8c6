"""The contract every registered plant keeps: the Plant protocol, seeded reproducibility, the
setpoints' timing and one short closed loop over the real ZeroMQ link, all through the one
driver. A new plant in :data:`robustwf.plant.registry.PLANTS` is tested here without a line
added (``QUICK`` may give it cheaper own settings)."""

import numpy as np
import pytest

from robustwf.cases import load_case
from robustwf.cli import build_parser
from robustwf.closed_loop import run_closed_loop
from robustwf.errors import ConfigError, InputError
from robustwf.farm import Farm
from robustwf.plant.base import Plant, RunSettings
from robustwf.plant.driver import drive, run_plant
from robustwf.plant.outputs import OUTPUT_KEYS
from robustwf.plant.registry import PLANTS, get_plant, plant_settings_from_case
from robustwf.turbine import nrel5mw

PER_TURBINE = ("power_W", "true_power_W", "torque_per_rho", "thrust_per_rho", "yaw_deg",
               "heading_deg", "pitch_deg", "rotor_speed")
SCALAR = ("time_s", "wind_speed", "wind_direction")

#: cheaper own settings for the plants whose defaults take long to start (foxes' spin-up)
QUICK = {"foxes": {"spinup_s": 0.0}}

@pytest.fixture(params=sorted(PLANTS))
def entry(request):
    entry = PLANTS[request.param]
    try:
        entry.check_available()
    except ConfigError as err:
        pytest.skip(f"plant {entry.name!r} cannot run here: {err}")
    return entry


@pytest.fixture(scope="module")
def row3() -> Farm:
    t = nrel5mw()
    return Farm(np.arange(3) * 5 * t.rotor_diameter, np.zeros(3), t, name="row3")


def _own(entry):
    return entry.settings_class()(**QUICK.get(entry.name, {}))


def _steps(entry, farm, run, n):
    with entry.build(farm, run, _own(entry)) as plant:
        return [plant.step() for _ in range(n)]


def test_a_built_plant_keeps_the_protocol_and_returns_every_output(entry, row3):
    run = RunSettings(duration_s=10.0, seed=1)
    with entry.build(row3, run, _own(entry)) as plant:
        assert isinstance(plant, Plant)
        assert plant.n_turbines == 3
        m = plant.step()
        assert plant.time_series_attrs()["plant"] == entry.name
    assert tuple(sorted(m)) == tuple(sorted(OUTPUT_KEYS))
    for key in PER_TURBINE:
        assert np.shape(m[key]) == (3,), key
        assert np.all(np.isfinite(m[key])), key
    for key in SCALAR:
        assert np.ndim(m[key]) == 0, key
    assert float(m["time_s"]) == 0.0
    assert np.all(m["true_power_W"] > 0)


def test_the_seed_fixes_inflow_and_noise(entry, row3):
    a = _steps(entry, row3, RunSettings(duration_s=5.0, seed=4), 6)
    b = _steps(entry, row3, RunSettings(duration_s=5.0, seed=4), 6)
    c = _steps(entry, row3, RunSettings(duration_s=5.0, seed=5), 6)
    for key in OUTPUT_KEYS:
        np.testing.assert_array_equal([r[key] for r in a], [r[key] for r in b])
    assert not np.allclose([r["power_W"] for r in a], [r["power_W"] for r in c])


def test_setpoints_act_from_the_next_step_at_the_yaw_rate(entry, row3):
    run = RunSettings(duration_s=10.0, seed=2, yaw_rate_deg_s=2.0)
    with entry.build(row3, run, _own(entry)) as plant:
        first = plant.step()
        plant.apply(np.array([280.0, 270.0, 260.0]), np.zeros(3))
        second = plant.step()
        third = plant.step()
    np.testing.assert_allclose(first["heading_deg"], 270.0)
    np.testing.assert_allclose(second["heading_deg"], [271.0, 270.0, 269.0])
    np.testing.assert_allclose(third["heading_deg"], [272.0, 270.0, 268.0])


class _FixedSetpoints:
    """A wire client that answers every request with the same headings and records the times."""

    def __init__(self, heading_t):
        self.heading_t = np.asarray(heading_t, dtype=float)
        self.times: list[float] = []

    def exchange(self, time_s, values_tm):
        assert np.shape(values_tm) == (self.heading_t.size, 3)
        self.times.append(time_s)
        return np.column_stack([self.heading_t, np.zeros(self.heading_t.size)])

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None


def test_the_driver_steps_any_plant_against_a_pluggable_client(entry, row3):
    run = RunSettings(duration_s=4.0, seed=3, start_time_s=100.0)
    client = _FixedSetpoints([275.0, 270.0, 270.0])
    with entry.build(row3, run, _own(entry)) as plant:
        rows = drive(plant, client, run)
    assert len(rows) == run.n_steps == 8
    np.testing.assert_allclose(client.times, 100.0 + 0.5 * np.arange(8))
    heading0 = np.array([r["heading_deg"][0] for r in rows])
    np.testing.assert_allclose(heading0, np.minimum(270.0 + 0.5 * np.arange(8), 275.0))


def test_run_plant_connects_through_the_given_client(entry, row3, tmp_path):
    client = _FixedSetpoints([270.0, 270.0, 270.0])
    ds = run_plant("tcp://unused", row3, entry, RunSettings(duration_s=3.0, seed=3), _own(entry),
                   out=tmp_path / "plant.nc", connect=lambda *a, **k: client)
    assert ds.sizes == {"time": 6, "turbine": 3}
    assert ds.attrs["plant"] == entry.name and int(ds.attrs["complete"]) == 1
    assert ds.attrs["emulator_seed"] == 3
    assert (tmp_path / "plant.nc").exists()


def test_a_short_closed_loop_over_the_link(entry, row3_spec):
    case = load_case(row3_spec)
    run = RunSettings(duration_s=20.0, seed=6)
    result = run_closed_loop(case, "greedy", run, plant=entry.name, plant_options=_own(entry),
                             timeout_s=300.0)
    assert result.n_exchanges == run.n_steps
    ds = result.plant
    assert ds.sizes == {"time": run.n_steps, "turbine": 3}
    assert ds.attrs["plant"] == entry.name and int(ds.attrs["complete"]) == 1
    for key in PER_TURBINE:
        assert ds[key].dims == ("time", "turbine") and "units" in ds[key].attrs, key
    np.testing.assert_allclose(np.diff(ds["time"].values), run.dt_s)
    np.testing.assert_allclose(ds["heading_deg"].values, 270.0)  # greedy: no setpoint change
    assert np.all(ds["true_power_W"].values > 0)


def test_unknown_plants_and_settings_of_another_plant_are_clear_errors():
    with pytest.raises(InputError) as err:
        get_plant("sowfa")
    assert err.value.field == "plant"
    other = {name: PLANTS[name].settings_class()() for name in PLANTS}
    for name in PLANTS:
        for other_name, value in other.items():
            if other_name != name:
                with pytest.raises(InputError) as err:
                    PLANTS[name].plant_settings(value)
                assert err.value.field == "plant_options"


def test_the_cli_offers_every_registered_plant():
    parser = build_parser()
    for name in PLANTS:
        args = parser.parse_args(["run", "acc2019", "--plant", name])
        assert args.plant == name
    with pytest.raises(SystemExit):
        parser.parse_args(["run", "acc2019", "--plant", "no-such-plant"])


def test_case_plant_section_splits_into_run_and_own_settings():
    sections = {"simulation": {"duration": 100.0, "dt": 1.0},
                "plant": {"direction_std": 1.0, "model": "bastankhah2016"}}
    run, physics = plant_settings_from_case(sections, "emulator", seed=7, duration_s=None)
    assert (run.duration_s, run.dt_s, run.direction_std, run.seed) == (100.0, 1.0, 1.0, 7)
    assert physics.model == "bastankhah2016"
    with pytest.raises(ConfigError) as err:
        plant_settings_from_case({"plant": {"no_such_field": 1.0}}, "emulator")
    assert err.value.field == "case.plant"
