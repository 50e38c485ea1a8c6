"""The foxes plant: foxes' sequential dynamic-wake simulation playing SOWFA's part over the real
ZeroMQ link (project issue 8).

foxes is optional (``pip install robustwf[foxes]``): the tests that run it skip with a reason
where it is missing; CI installs it.
"""

import json
import sys

import numpy as np
import pytest
import xarray as xr
import yaml

from robustwf.cases import load_case
from robustwf.closed_loop import run_closed_loop
from robustwf.errors import ConfigError, InputError
from robustwf.farm import Farm
from robustwf.plant import foxes_plant
from robustwf.plant.base import RunSettings
from robustwf.plant.emulator import EmulatorSettings, PlantEmulator
from robustwf.plant.foxes_plant import FoxesPlant, FoxesSettings
from robustwf.turbine import nrel5mw
from robustwf.turbine import power as turbine_power

SKIP_REASON = (
    "foxes is an optional dependency (pip install robustwf[foxes]); "
    "CI installs it to run these tests"
)

D = 126.4

SMALL_CASE = {
    "name": "row3",
    "farm": {"x": [0.0, 5 * D, 10 * D], "y": [0.0, 0.0, 0.0]},
    "turbine": {"type": "nrel5mw", "rotor_diameter": D},
    "model": {"name": "bastankhah2016", "params": "paper"},
    "inflow": {
        "wind_speed": 8.0,
        "wind_direction": 270.0,
        "turbulence_intensity": 0.06,
        "shear_exponent": 0.0,
    },
    "controller": {
        "control_period": 100.0,
        "first_update": 100.0,
        "estimation_window": 60.0,
        "estimator_weights": [3, 2, 1],
    },
}

#: steady inflow, no turbulence, heterogeneity or noise: the plant's numbers are foxes' own
CALM = {
    "speed_std": 0.0,
    "direction_std": 0.0,
    "rotor_turbulence": 0.0,
    "speed_heterogeneity": 0.0,
    "direction_heterogeneity": 0.0,
    "power_noise": 0.0,
}


@pytest.fixture(scope="module")
def foxes_installed():
    return pytest.importorskip("foxes", reason=SKIP_REASON)


@pytest.fixture(scope="module")
def row3() -> Farm:
    return Farm(x=np.array([0.0, 5 * D, 10 * D]), y=np.zeros(3), turbine=nrel5mw(D), name="row3")


# ---------------------------------------------------------------- settings and missing foxes


def test_missing_foxes_is_a_config_error_naming_the_extra(monkeypatch, row3):
    monkeypatch.setitem(sys.modules, "foxes", None)
    foxes_plant._api.cache_clear()
    try:
        with pytest.raises(ConfigError) as err:
            FoxesPlant(row3, EmulatorSettings(duration_s=10.0))
        with pytest.raises(ConfigError) as err_check:
            foxes_plant.check_available()
    finally:
        foxes_plant._api.cache_clear()
    assert "pip install robustwf[foxes]" in str(err.value)
    assert "pip install robustwf[foxes]" in str(err_check.value)


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"step_s": 2.5}, "foxes.step_s"),
        ({"step_s": 0.0}, "foxes.step_s"),
        ({"spinup_s": -1.0}, "foxes.spinup_s"),
        ({"wake_model": "jensen-ish"}, "foxes.wake_model"),
        ({"turbulence_model": "none"}, "foxes.turbulence_model"),
        ({"wake_ka": 0.0}, "foxes.wake_ka"),
        ({"rotor_points": 0}, "foxes.rotor_points"),
        ({"max_iterations": -1}, "foxes.max_iterations"),
    ],
)
def test_bad_settings_name_the_field(changes, field):
    with pytest.raises(InputError) as err:
        FoxesSettings(**changes)
    assert err.value.field == field


def test_state_step_must_be_a_whole_multiple_of_the_link_step():
    assert FoxesSettings(step_s=5.0).steps_per_state(0.5) == 10
    assert FoxesSettings(step_s=1.0).steps_per_state(1.0) == 1
    with pytest.raises(InputError) as err:
        FoxesSettings(step_s=2.0).steps_per_state(0.3)
    assert err.value.field == "foxes.step_s"


# ---------------------------------------------------------------- the plant, stepped directly


@pytest.fixture(scope="module")
def yaw_step(foxes_installed, row3):
    """Upstream turbine yawed by 20 deg at t = 60 s (instant actuator), steady inflow."""
    settings = EmulatorSettings(duration_s=200.0, seed=1, yaw_rate_deg_s=100.0, **CALM)
    rows, states = [], {}
    with FoxesPlant(row3, settings, FoxesSettings(spinup_s=150.0)) as plant:
        for k in range(settings.n_steps):
            if k == 120:
                plant.apply(np.array([250.0, 270.0, 270.0]), np.zeros(3))
            rows.append(plant.step())
            if k % 10 == 0:
                states[k] = plant.foxes_state
    return rows, states


def test_power_is_foxes_own_at_its_states(yaw_step):
    rows, states = yaw_step
    for k, state in states.items():
        np.testing.assert_allclose(rows[k]["true_power_W"], state["power_W"], rtol=1e-9)
        np.testing.assert_allclose(rows[k]["rotor_speed"], state["rews"], rtol=1e-12)


def test_yaw_loss_follows_the_cosine_law_once(yaw_step, row3):
    """The upstream rotor at 20 deg keeps its unprojected REWS and loses cos(20)^1.88 of its
    power (foxes' rotor projection and its in-place correction are not counted on top)."""
    _, states = yaw_step
    before, after = states[110], states[130]
    np.testing.assert_allclose(after["rews"][0], before["rews"][0], rtol=1e-12)
    np.testing.assert_allclose(after["yawm"][0], -20.0, atol=1e-9)
    u = before["rews"][0]
    expected = turbine_power(row3.turbine, u, 20.0) / turbine_power(row3.turbine, u, 0.0)
    np.testing.assert_allclose(after["power_W"][0] / before["power_W"][0], expected, rtol=1e-9)
    assert 0.85 < expected < 0.92


def test_yawed_wake_reaches_the_next_row_after_the_convection_time(yaw_step):
    """foxes' dynamic wakes: the second turbine sees the yawed wake only after about
    5 D / U = 79 s; until then its inflow is exactly that of the aligned wake."""
    rows, _ = yaw_step
    t = np.array([float(r["time_s"]) for r in rows])
    u1 = np.array([r["rotor_speed"][1] for r in rows])
    u_before = u1[t == 55.0][0]
    np.testing.assert_array_equal(u1[(t >= 60.0) & (t < 100.0)], u_before)
    assert np.all(u1[t >= 170.0] > u_before + 0.2)  # the deflected wake has passed the rotor
    assert np.all(u1 < 8.0) and u_before < 6.5  # waked throughout


def test_heading_is_rate_limited_and_applied_from_the_next_step(foxes_installed, row3):
    settings = EmulatorSettings(duration_s=20.0, seed=2, yaw_rate_deg_s=1.0)
    with FoxesPlant(row3, settings, FoxesSettings(spinup_s=0.0)) as plant:
        first = plant.step()
        plant.apply(np.array([260.0, 270.0, 280.0]), np.zeros(3))
        rows = [plant.step() for _ in range(30)]
    np.testing.assert_allclose(first["heading_deg"], 270.0)
    heading = np.array([r["heading_deg"] for r in rows])
    np.testing.assert_allclose(heading[0], [269.5, 270.0, 270.5])
    np.testing.assert_allclose(heading[-1], [260.0, 270.0, 280.0])
    assert np.max(np.abs(np.diff(heading, axis=0))) <= 0.5 + 1e-12


def test_inflow_and_noise_are_the_emulators_for_the_same_seed(foxes_installed, row3):
    settings = EmulatorSettings(duration_s=30.0, seed=11)
    emulator = PlantEmulator(row3, settings)
    with FoxesPlant(row3, settings, FoxesSettings(spinup_s=0.0)) as plant:
        for _ in range(settings.n_steps):
            a, b = plant.step(), emulator.step()
            assert a["wind_speed"] == b["wind_speed"]
            assert a["wind_direction"] == b["wind_direction"]
            np.testing.assert_array_equal(a["yaw_deg"], b["yaw_deg"])
            np.testing.assert_allclose(
                a["power_W"] / a["true_power_W"], b["power_W"] / b["true_power_W"], rtol=1e-12
            )


def test_a_run_shorter_than_one_foxes_state_starts(foxes_installed, row3):
    # one state in foxes' table gave foxes no time step ("Expecting state index of type
    # np.datetime64"); the table now holds at least two
    settings = RunSettings(duration_s=5.0, seed=3)
    with FoxesPlant(row3, settings, FoxesSettings(spinup_s=0.0)) as plant:
        rows = [plant.step() for _ in range(settings.n_steps)]
    assert plant.foxes_states_computed == 1
    assert np.all(np.array([r["true_power_W"] for r in rows]) > 0)


def test_foxes_prints_nothing_to_stdout(foxes_installed, row3, capfd):
    settings = EmulatorSettings(duration_s=10.0)
    with FoxesPlant(row3, settings, FoxesSettings(spinup_s=10.0)) as plant:
        for _ in range(settings.n_steps):
            plant.step()
    assert capfd.readouterr().out == ""


@pytest.mark.parametrize(
    "wake_model, turbulence_model",
    [(w, "crespo_hernandez") for w in sorted(foxes_plant.WAKE_MODELS)]
    + [("bastankhah2016", t) for t in sorted(foxes_plant.TURBULENCE_MODELS)],
)
def test_every_registered_model_runs_and_wakes_the_row(
    foxes_installed, row3, wake_model, turbulence_model
):
    settings = EmulatorSettings(duration_s=10.0, **CALM)
    fs = FoxesSettings(wake_model=wake_model, turbulence_model=turbulence_model, spinup_s=200.0)
    with FoxesPlant(row3, settings, fs) as plant:
        rows = [plant.step() for _ in range(settings.n_steps)]
    u = rows[-1]["rotor_speed"]
    assert np.all(np.isfinite(u))
    assert u[1] < 0.9 * u[0] and u[2] < 0.95 * u[0]


def test_stepping_outside_the_context_is_a_clear_error(foxes_installed, row3):
    plant = FoxesPlant(row3, EmulatorSettings(duration_s=10.0))
    with pytest.raises(InputError) as err:
        plant.step()
    assert err.value.field == "FoxesPlant"


# ---------------------------------------------------------------- end to end over the socket


@pytest.fixture(scope="module")
def socket_run(foxes_installed, tmp_path_factory):
    case = load_case(SMALL_CASE)
    out = tmp_path_factory.mktemp("foxes_loop")
    settings = EmulatorSettings(duration_s=200.0, seed=5)
    run = run_closed_loop(case, "robust", settings, out_dir=out, plant="foxes")
    return case, settings, run, out


def test_every_step_is_exchanged_and_recorded(socket_run):
    _, settings, run, _ = socket_run
    n_steps = settings.n_steps
    assert run.n_exchanges == n_steps
    assert run.plant.sizes == {"time": n_steps, "turbine": 3}
    assert int(run.plant.attrs["complete"]) == 1
    assert run.plant.attrs["plant"] == "foxes"
    assert run.plant.attrs["foxes_wake_model"] == "bastankhah2016"
    with xr.open_dataset(run.paths["link"], engine="h5netcdf") as link:
        assert int(link.attrs["complete"]) == 1
        assert link.sizes["step"] == n_steps
        assert int(link["held"].sum()) == 0 and int(link["rejected"].sum()) == 0


def test_output_has_the_emulators_variables(socket_run):
    _, settings, run, _ = socket_run
    tt = ("time", "turbine")
    for name in (
        "power_W",
        "true_power_W",
        "torque_per_rho",
        "thrust_per_rho",
        "yaw_deg",
        "heading_deg",
        "rotor_speed",
    ):
        assert run.plant[name].dims == tt
        assert np.all(np.isfinite(run.plant[name].values))
    for name in ("wind_speed", "wind_direction"):
        assert run.plant[name].dims == ("time",)
    np.testing.assert_allclose(run.plant["time"].values, np.arange(settings.n_steps) * 0.5)


def test_controller_yaws_after_its_first_update(socket_run):
    _, _, run, _ = socket_run
    assert [u.time_s for u in run.updates] == [100.0]
    assert np.abs(run.updates[0].yaw_deg[0]) > 5.0
    heading = run.plant["heading_deg"].values
    t = run.plant["time"].values
    np.testing.assert_allclose(heading[t < 100.0], 270.0)
    assert np.all(np.abs(heading[(t > 140.0), 0] - 270.0) > 5.0)
    assert np.max(np.abs(np.diff(heading[:, 0]))) <= 0.5 + 1e-9


def test_downstream_turbines_are_waked(socket_run):
    _, _, run, _ = socket_run
    p = run.plant["true_power_W"].sel(time=slice(0.0, 99.5)).mean("time").values
    assert 1.3e6 < p[0] < 2.2e6
    assert p[1] < 0.8 * p[0] and p[2] < 0.8 * p[0]


@pytest.mark.slow
def test_cli_run_on_the_foxes_plant_prints_clean_json(tmp_path, capfd):
    from robustwf.cli import main

    case_file = tmp_path / "row3.yaml"
    case_file.write_text(yaml.safe_dump(SMALL_CASE))
    pytest.importorskip("foxes", reason=SKIP_REASON)
    assert (
        main(
            [
                "run",
                str(case_file),
                "--plant",
                "foxes",
                "--duration",
                "200",
                "--controllers",
                "greedy",
                "--out",
                str(tmp_path / "out"),
                "--json",
                "--no-figures",
            ]
        )
        == 0
    )
    payload = json.loads(capfd.readouterr().out)
    assert payload["plant"] == "foxes"
    assert payload["controllers"]["greedy"]["exchanges"] == 400


def test_foxes_settings_reach_the_plant_process(foxes_installed, tmp_path):
    case = load_case(SMALL_CASE)
    fs = FoxesSettings(step_s=10.0, spinup_s=20.0, wake_model="bastankhah2014")
    run = run_closed_loop(case, "greedy", EmulatorSettings(duration_s=30.0, seed=5),
                          plant="foxes", plant_options=fs)
    assert run.plant.attrs["foxes_wake_model"] == "bastankhah2014"
    assert float(run.plant.attrs["foxes_step_s"]) == 10.0


def test_plant_options_of_the_wrong_kind_are_a_clear_error(foxes_installed):
    case = load_case(SMALL_CASE)
    with pytest.raises(InputError) as err:
        run_closed_loop(case, "greedy", plant="emulator", plant_options=FoxesSettings())
    assert err.value.field == "plant_options"
    with pytest.raises(InputError) as err:
        run_closed_loop(case, "greedy", plant="foxes", plant_options={"step_s": 10.0})
    assert err.value.field == "plant_options"
