"""End to end over the real ZeroMQ link: controller server here, plant emulator in its own
process."""

import json

import numpy as np
import pytest
import xarray as xr

from robustwf.cases import load_case
from robustwf.cli import main
from robustwf.closed_loop import run_closed_loop, window_means
from robustwf.control import ControllerSettings, WindFarmController
from robustwf.errors import ConfigError, InputError
from robustwf.link.controller import measurements_from_values
from robustwf.plant.emulator import EmulatorSettings


@pytest.fixture(scope="module")
def small_run(tmp_path_factory, row3_spec):
    case = load_case(row3_spec)
    out = tmp_path_factory.mktemp("loop")
    run = run_closed_loop(case, "robust", EmulatorSettings(duration_s=250.0, seed=5), out_dir=out)
    return case, run, out


def test_every_step_is_exchanged_and_recorded(small_run):
    case, run, out = small_run
    n_steps = 500
    assert run.n_exchanges == n_steps
    assert run.plant.sizes == {"time": n_steps, "turbine": 3}
    with xr.open_dataset(run.paths["link"], engine="h5netcdf") as link:
        assert int(link.attrs["complete"]) == 1
        assert link.sizes["step"] == n_steps
        assert int(link["held"].sum()) == 0 and int(link["rejected"].sum()) == 0


def test_setpoints_move_after_the_first_control_update(small_run):
    case, run, out = small_run
    assert [u.time_s for u in run.updates] == [100.0, 200.0]
    first = run.updates[0]
    assert np.abs(first.yaw_deg[0]) > 5.0  # the upstream turbine is yawed
    heading = run.plant["heading_deg"].values
    t = run.plant["time"].values
    before = heading[t < 100.0]
    np.testing.assert_allclose(before, 270.0)  # greedy until the first update
    after = heading[(t > 140.0) & (t < 200.0), 0]
    assert np.all(np.abs(after - 270.0) > 5.0)
    # the actuator's rate limit: at most 1 deg/s x 0.5 s per step
    assert np.max(np.abs(np.diff(heading[:, 0]))) <= 0.5 + 1e-9


def test_window_means_cover_the_run(small_run):
    _, run, _ = small_run
    means = window_means(run.plant, ((0.0, 100.0), (100.0, 250.0), (300.0, 400.0)))
    assert np.all(np.isfinite(means[:2])) and np.isnan(means[2])
    assert 1e6 < means[0] < 3 * 5e6


def test_greedy_controller_never_yaws(row3_spec):
    case = load_case(row3_spec)
    ctrl = WindFarmController(case, ControllerSettings.from_case(case, variant="greedy"))
    values = np.column_stack([np.full(3, 1.5e6), np.full(3, 1e5), np.full(3, 1e5)])
    for k in range(400):
        sp = ctrl.update(20000.0 + 0.5 * k, measurements_from_values(20000.0 + 0.5 * k, values,
                                                                     "2019"))
        assert np.all(sp.yaw_deg == 0.0)
    assert ctrl.updates == []


def test_unknown_variant_is_a_clear_error():
    with pytest.raises(InputError) as err:
        ControllerSettings(variant="clairvoyant")
    assert err.value.field == "variant"


@pytest.mark.slow
def test_cli_run_json(tmp_path, capsys):
    assert main(["run", "acc2019", "--duration", "700", "--controllers", "greedy,robust",
                 "--out", str(tmp_path), "--json", "--no-figures"]) == 0
    out = json.loads(capsys.readouterr().out)
    robust = out["controllers"]["robust"]
    assert len(robust["mean_farm_power_W"]) == 6
    assert robust["exchanges"] == 1400
    assert (tmp_path / "robust_plant.nc").exists()


def test_serve_builds_the_tutorial_controller_from_a_case():
    import argparse

    from robustwf.commands import serve as link_cli
    from robustwf.errors import ConfigError

    parser = argparse.ArgumentParser()
    link_cli.register(parser.add_subparsers())
    args = parser.parse_args(["serve", "--case", "acc2019", "--controller", "robust"])
    ctrl = link_cli._controller(args, 9, 270.0)
    assert isinstance(ctrl, WindFarmController) and ctrl.settings.variant == "robust"
    args = parser.parse_args(["serve", "--case", "acc2019", "--controller", "lut"])
    ctrl = link_cli._controller(args, 9, 270.0)
    assert isinstance(ctrl, WindFarmController) and ctrl.settings.variant == "lut"
    args = parser.parse_args(["serve", "--n-turbines", "9", "--controller", "closed-loop"])
    with pytest.raises(ConfigError) as err:
        link_cli._controller(args, 9, 270.0)
    assert err.value.field == "--controller"


def test_pitch_is_optimised_and_applied_when_the_case_bounds_it(tmp_path, row3_spec):
    spec = {**row3_spec, "controller": {**row3_spec["controller"], "pitch_bounds": [0.0, 5.0]}}
    case = load_case(spec)
    assert ControllerSettings.from_case(case).pitch_bounds == (0.0, 5.0)
    run = run_closed_loop(case, "robust", EmulatorSettings(duration_s=150.0, seed=5),
                          out_dir=tmp_path)
    (update,) = run.updates
    assert np.all((update.pitch_deg >= 0.0) & (update.pitch_deg <= 5.0))
    pitch = run.plant["pitch_deg"].values
    t = run.plant["time"].values
    np.testing.assert_allclose(pitch[t < 100.0], 0.0)
    after = pitch[t > 100.0]
    # the link carries set-points as text with 6 decimals ("%.6f")
    np.testing.assert_allclose(after, np.broadcast_to(update.pitch_deg, after.shape), atol=1e-5)


def test_without_pitch_bounds_pitch_stays_zero(small_run):
    _, run, _ = small_run
    assert all(np.all(u.pitch_deg == 0.0) for u in run.updates)
    np.testing.assert_allclose(run.plant["pitch_deg"].values, 0.0)


@pytest.mark.parametrize("key, value, field", [
    ("pitch_bound", [0.0, 5.0], "case.controller"),
    ("pitch_bounds", [5.0, 0.0], "case.controller.pitch_bounds"),
    ("yaw_bounds", "wide", "case.controller.yaw_bounds"),
])
def test_bad_controller_section_is_a_clear_error(key, value, field, row3_spec):
    spec = {**row3_spec, "controller": {**row3_spec["controller"], key: value}}
    with pytest.raises(ConfigError) as err:
        ControllerSettings.from_case(load_case(spec))
    assert err.value.field == field


def test_a_failing_plant_process_is_a_link_error_with_its_last_output(tmp_path, row3_spec):
    from robustwf.errors import LinkError
    from robustwf.plant.registry import PlantEntry

    broken = PlantEntry("broken", "robustwf.plant.emulator:NoSuchPlant",
                        "robustwf.plant.emulator:EmulatorPhysics")
    case = load_case(row3_spec)
    with pytest.raises(LinkError) as err:
        run_closed_loop(case, "greedy", EmulatorSettings(duration_s=5.0), out_dir=tmp_path,
                        plant=broken)
    assert "exited with code 1" in str(err.value)
    assert "NoSuchPlant" in str(err.value)  # the plant's own traceback, not just an exit code
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def test_the_plant_process_starts_from_a_daemonic_process(tmp_path, row3_spec):
    """As inside a `dask worker`: multiprocessing may not start children there."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_closed_loop_in_child, args=(str(tmp_path), queue, row3_spec),
                       daemon=True)
    proc.start()
    result = queue.get(timeout=300)
    proc.join(60)
    assert result == ("ok", 20), result


def _closed_loop_in_child(folder, queue, row3_spec):
    import multiprocessing as mp

    try:
        assert mp.current_process().daemon
        run = run_closed_loop(load_case(row3_spec), "greedy",
                              EmulatorSettings(duration_s=10.0, seed=2), out_dir=folder)
        queue.put(("ok", run.n_exchanges))
    except Exception as err:  # reported to the parent, which asserts on it
        queue.put(("failed", f"{type(err).__name__}: {err}"))


def test_a_second_run_into_the_same_folder_replaces_the_first(small_run):
    case, first, out = small_run
    again = run_closed_loop(case, "robust", EmulatorSettings(duration_s=250.0, seed=5),
                            out_dir=out)
    np.testing.assert_array_equal(again.window_means_W(), first.window_means_W())
    record = xr.open_dataset(out / "robust_link.nc")
    try:
        assert record.sizes["step"] == again.n_exchanges
    finally:
        record.close()
