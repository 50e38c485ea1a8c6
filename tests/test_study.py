"""The study runner on a LocalCluster (threads, to stay light): dimensions and values of a tiny
study, resuming, recorded failures, the key, input checks, the named studies' contract and
analyses, the command line and the estimator notebook at the tiny size."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

distributed = pytest.importorskip("distributed")

from robustwf.errors import InputError  # noqa: E402 (after importorskip)
from robustwf.studies import (  # noqa: E402
    SIZES,
    STUDIES,
    Study,
    execute_case,
    gather,
    get_study,
    run_named,
    run_study,
    study_module,
)
from robustwf.studies.common import control_windows, mean_ci, n_updates  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def client():
    """One in-process LocalCluster for the module: one worker, two threads."""
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                       dashboard_address=":0")
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


def smoke_study(**changes) -> Study:
    spec = {"name": "smoke", "run_case": "robustwf.studies.smoke:run_case",
                "dims": {"wind_direction": [265.0, 270.0, 275.0], "wind_speed": [8.0, -1.0]},
                "settings": {"case": "acc2019", "yaw_deg": 5.0},
                "output_dims": {"turbine_power_W": ("turbine",)},
                "output_coords": {"turbine": list(range(9))},
                "units": {"farm_power_W": "W", "turbine_power_W": "W"}, "size": "test"}
    spec.update(changes)
    return Study(**spec)


def test_tiny_study_dimensions_and_values(client, tmp_path, acc2019):
    import dataclasses

    from robustwf.solver import Controls, evaluate

    study = smoke_study()
    r = run_study(study, tmp_path, scheduler=client, progress=False)
    ds = r.dataset
    assert dict(ds.sizes) == {"wind_direction": 3, "wind_speed": 2, "turbine": 9}
    assert ds["farm_power_W"].dims == ("wind_direction", "wind_speed")
    assert ds["turbine_power_W"].dims == ("wind_direction", "wind_speed", "turbine")
    assert ds["farm_power_W"].attrs["units"] == "W"
    inflow = dataclasses.replace(acc2019.inflow, wind_speed=8.0,
                                 wind_direction=[265.0, 270.0, 275.0])
    expected = evaluate(acc2019.farm, inflow, Controls(yaw=np.full(9, 5.0)), acc2019.model)
    np.testing.assert_allclose(ds["turbine_power_W"].sel(wind_speed=8.0).values,
                               expected.power, rtol=1e-12)
    np.testing.assert_allclose(ds["farm_power_W"].sel(wind_speed=8.0).values,
                               expected.farm_power, rtol=1e-12)
    assert (ds["error"].sel(wind_speed=8.0).values == "").all()
    config = json.loads(ds.attrs["study"])
    assert config["settings"] == {"case": "acc2019", "yaw_deg": 5.0}
    assert config["dims"]["wind_speed"] == [8.0, -1.0]
    assert (ds.attrs["n_cases"], ds.attrs["n_finished"], ds.attrs["n_failed"]) == (6, 3, 3)
    on_disk = xr.open_dataset(r.path, engine="h5netcdf").load()
    xr.testing.assert_identical(on_disk.drop_attrs(), ds.drop_attrs())
    assert (r.n_cases, r.n_run, r.n_cached, r.n_failed) == (6, 6, 0, 3)


def test_failing_case_is_recorded_and_does_not_sink_the_study(client, tmp_path):
    study = smoke_study()
    r = run_study(study, tmp_path, scheduler=client, progress=False)
    failed = r.dataset["error"].sel(wind_speed=-1.0).values
    assert all(e.startswith("InputError: wind_speed") for e in failed)
    assert np.isnan(r.dataset["farm_power_W"].sel(wind_speed=-1.0)).all()
    assert np.isnan(r.dataset["turbine_power_W"].sel(wind_speed=-1.0)).all()
    key = study.key({"wind_direction": 270.0, "wind_speed": -1.0})
    record = json.loads((tmp_path / "cases" / f"{key}.error.json").read_text())
    assert record["coords"] == {"wind_direction": 270.0, "wind_speed": -1.0}
    assert "Traceback" in record["traceback"] and "InputError" in record["error"]
    assert not (tmp_path / "cases" / f"{key}.nc").exists()


def test_rerun_skips_completed_cases(client, tmp_path):
    study = smoke_study()
    first = run_study(study, tmp_path, scheduler=client, progress=False)
    stamps = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "cases").glob("*.nc")}
    seen = []
    again = run_study(study, tmp_path, scheduler=client, progress=seen.append,
                      retry_failed=False)
    assert (again.n_run, again.n_cached, again.n_failed) == (0, 6, 3)
    assert seen == []  # nothing submitted
    retried = run_study(study, tmp_path, scheduler=client, progress=seen.append)
    assert (retried.n_run, retried.n_cached, retried.n_failed) == (3, 3, 3)
    assert seen[-1].n_done == 3 and seen[-1].n_cached == 3
    assert stamps == {p.name: p.stat().st_mtime_ns for p in (tmp_path / "cases").glob("*.nc")}
    xr.testing.assert_identical(first.dataset.drop_attrs().drop_vars("wall_s"),
                                retried.dataset.drop_attrs().drop_vars("wall_s"))

    one = study.key({"wind_direction": 275.0, "wind_speed": 8.0})
    (tmp_path / "cases" / f"{one}.nc").unlink()
    partial = gather(study, tmp_path)
    assert partial["error"].sel(wind_direction=275.0, wind_speed=8.0).item() == "missing"
    assert partial.attrs["n_missing"] == 1
    resumed = run_study(study, tmp_path, scheduler=client, progress=False, retry_failed=False)
    assert (resumed.n_run, resumed.n_cached) == (1, 5)
    xr.testing.assert_identical(first.dataset.drop_attrs().drop_vars("wall_s"),
                                resumed.dataset.drop_attrs().drop_vars("wall_s"))


def test_key_depends_on_settings_and_coordinates():
    a, b = smoke_study(), smoke_study(settings={"case": "acc2019", "yaw_deg": 0.0})
    c = {"wind_direction": 270.0, "wind_speed": 8.0}
    assert a.key(c) == smoke_study().key(dict(reversed(list(c.items()))))
    assert a.key(c) != b.key(c)
    assert a.key(c) != a.key({**c, "wind_speed": -1.0})


def test_execute_case_checks_outputs():
    ok = execute_case("robustwf.studies.smoke:run_case",
                      {"wind_direction": 270.0, "wind_speed": 8.0},
                      {"case": "acc2019", "yaw_deg": 0.0}, {"turbine_power_W": ("turbine",)},
                      {"turbine": list(range(9))})
    assert ok.ok and ok.outputs["turbine_power_W"].shape == (9,)
    bad = execute_case("robustwf.studies.smoke:run_case",
                       {"wind_direction": 270.0, "wind_speed": 8.0},
                       {"case": "acc2019", "yaw_deg": 0.0}, {"turbine_power_W": ("turbine",)},
                       {"turbine": list(range(4))})
    assert not bad.ok and "shape (4,)" in bad.error
    missing = execute_case("robustwf.studies.smoke:no_such_function", {}, {})
    assert missing.error.startswith("InputError: run_case")


@pytest.mark.parametrize("changes, field", [
    ({"run_case": "robustwf.studies.smoke.run_case"}, "run_case"),
    ({"dims": {}}, "dims"),
    ({"dims": {"wind_direction": [270.0, 270.0]}}, "dims.wind_direction"),
    ({"dims": {"wind_direction": []}}, "dims.wind_direction"),
    ({"settings": {"wind_speed": 8.0}}, "settings"),
    ({"settings": {"case": object()}}, "settings"),
    ({"output_coords": {}}, "output_coords.turbine"),
    ({"name": ""}, "name"),
])
def test_study_rejects_bad_declarations(changes, field):
    with pytest.raises(InputError) as info:
        smoke_study(**changes)
    assert info.value.field == field


def test_run_study_rejects_bad_scheduler_and_import_path(tmp_path):
    with pytest.raises(InputError) as info:
        run_study(smoke_study(), tmp_path, scheduler=str(tmp_path / "no-such-file.json"),
                  progress=False)
    assert info.value.field == "scheduler"
    with pytest.raises(InputError) as info:
        run_study(smoke_study(run_case="robustwf.studies.smoke:nothing"), tmp_path,
                  progress=False)
    assert info.value.field == "run_case"


@pytest.mark.parametrize("name", sorted(STUDIES))
def test_named_studies_declare_every_size(name):
    module = study_module(name)
    for attr in ("make_study", "run_case", "analyse", "figures", "summary"):
        assert callable(getattr(module, attr)), attr
    counts = []
    for size in SIZES:
        study = get_study(name, size)
        assert study.size == size and study.n_cases >= 1
        counts.append(study.n_cases)
        assert study.run_case.split(":")[0] == module.__name__
    assert counts == sorted(counts)
    with pytest.raises(InputError):
        get_study(name, "huge")


def test_schedule_helpers():
    assert n_updates(2000.0, 600.0, 600.0) == 3
    assert n_updates(1800.0, 600.0, 600.0) == 2
    assert n_updates(400.0, 200.0, 600.0) == 1
    assert n_updates(100.0, 200.0, 600.0) == 0
    assert control_windows(1500.0, 300.0, 600.0) == [(0.0, 300.0), (300.0, 900.0),
                                                     (900.0, 1500.0), (300.0, 1500.0),
                                                     (0.0, 1500.0)]
    assert control_windows(400.0, 200.0, 600.0) == [(0.0, 200.0), (200.0, 400.0),
                                                    (0.0, 400.0)]


def test_mean_ci_is_student_t():
    from scipy import stats

    x = np.array([[1.0, 2.0, 4.0, np.nan], [3.0, 3.0, 3.0, 3.0]])
    da = xr.DataArray(x, dims=("group", "seed"))
    ci = mean_ci(da, "seed")
    half = stats.t.ppf(0.975, 2) * np.std([1.0, 2.0, 4.0], ddof=1) / np.sqrt(3)
    np.testing.assert_allclose(ci["mean"], [7 / 3, 3.0])
    np.testing.assert_allclose(ci["ci_high"] - ci["mean"], [half, 0.0])
    assert list(ci["n"].values) == [3, 4]
    single = mean_ci(da.isel(seed=[0]), "seed")
    assert np.isnan(single["ci_low"]).all()


def test_sigma_sweep_analysis_on_known_numbers():
    from robustwf.studies import sigma_sweep

    study = sigma_sweep.make_study("tiny")
    window = list(study.output_coords["window"])
    shape = (3, 1, 2, len(window))
    power = np.ones(shape) * 1e7
    power[1, 0, :, :] = np.array([1.01e7, 1.03e7])[:, None]  # sigma=0, per seed: +1 %, +3 %
    power[2, 0, :, :] = np.array([1.02e7, 1.05e7])[:, None]  # sigma=2: +2 %, +5 %
    ds = xr.Dataset({"window_power_W": (("controller", "direction_std_deg", "seed", "window"),
                                        power[:, :, :, :]),
                     "est_wind_direction_deg": (("controller", "direction_std_deg", "seed",
                                                 "update"), np.full((3, 1, 2, 1), 271.0)),
                     "true_wind_direction_deg": (("controller", "direction_std_deg", "seed",
                                                  "update"), np.full((3, 1, 2, 1), 269.5))},
                    coords={"controller": study.dims["controller"], "direction_std_deg": [2.0],
                            "seed": [0, 1], "window": window, "update": [0]},
                    attrs={"study": json.dumps(study.config())})
    a = sigma_sweep.analyse(ds)
    np.testing.assert_allclose(a["gain_pct"].sel(direction_std_deg=2.0).values,
                               [[1.0, 3.0], [2.0, 5.0]], atol=1e-9)
    np.testing.assert_allclose(a["gain_mean_pct"].values.ravel(), [2.0, 3.5], atol=1e-9)
    np.testing.assert_allclose(a["delta_vs_sigma0_mean_pct"].values.ravel(), [0.0, 1.5],
                               atol=1e-9)
    assert list(a["sigma_deg"].values) == [0.0, 2.0]
    np.testing.assert_allclose(a["direction_error_deg"], 1.5)
    assert "| 2 | +3.50 [" in sigma_sweep.summary(ds, a)


def test_estimator_series_and_settling():
    from robustwf.studies.estimators import _settling_time, measurement_series

    ds = measurement_series("surrogate", 3, 100.0, 0.0, dt_s=1.0)
    assert dict(ds.sizes) == {"time": 100, "turbine": 9}
    assert ds["true_wind_speed"].values[49] == 8.0 and ds["true_wind_speed"].values[50] == 9.0
    assert ds["true_wind_direction"].values[50] == 275.0
    spread = (ds["wind_direction"] - ds["true_wind_direction"] + 180) % 360 - 180
    assert 4.0 < float(spread.std()) < 8.0
    t = np.arange(10.0)
    err = np.array([0, 0, 0, 0, 0, 3, 2, 0.5, 0.1, 0.0])
    assert _settling_time(err, t, 5.0, 1.0) == 2.0
    assert np.isnan(_settling_time(np.ones(10), t, 5.0, 0.5))
    emulated = measurement_series("emulator", 3, 60.0, 30.0, dt_s=1.0)
    assert np.isfinite(emulated["power"]).all()
    assert float(emulated["true_wind_speed"][40]) > float(emulated["true_wind_speed"][20]) + 0.5


def test_command_line_on_an_existing_cluster(client, tmp_path, capsys):
    from robustwf.commands.study import main

    rc = main(["smoke", "--size", "tiny", "--out", str(tmp_path), "--scheduler",
               client.scheduler.address, "--json"])
    payload = json.loads(capsys.readouterr().out)
    assert rc == 1  # the tiny smoke study fails two cases by design
    assert (payload["n_cases"], payload["n_failed"]) == (4, 2)
    assert Path(payload["paths"]["dataset"]).is_file()
    assert Path(payload["paths"]["summary"]).read_text().startswith("# Study `smoke` (tiny)")
    assert main(["--list"]) == 0
    assert "sigma-sweep" in capsys.readouterr().out


def test_estimators_notebook_runs_at_tiny_size(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    nb = nbformat.read(REPO / "studies" / "estimators.ipynb", as_version=4)
    env = {"ROBUSTWF_STUDY_SIZE": "tiny", "ROBUSTWF_STUDY_OUT": str(tmp_path / "out")}
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        nbclient.NotebookClient(nb, timeout=240, kernel_name="python3",
                                resources={"metadata": {"path": str(tmp_path)}}).execute()
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    assert (tmp_path / "out" / "estimators.nc").is_file()
    assert (tmp_path / "out" / "estimators_rmse.png").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sigma-sweep", "benchmark", "estimator-weights",
                                  "calibration", "estimators", "psi-plant"])
def test_named_study_tiny_end_to_end(name, tmp_path):
    """Every named study at the tiny size on a LocalCluster of one worker process (the closed
    loop starts its plant from inside the worker)."""
    named = run_named(name, "tiny", tmp_path, progress=False, n_workers=1)
    assert named.result.n_failed == 0, named.result.dataset["error"].values
    assert all(p.is_file() for p in named.figures) and named.figures
    assert named.paths["summary"].read_text().startswith(f"# Study `{name}`")
    if name == "sigma-sweep":
        gain = named.analysis["gain_pct"]
        assert gain.dims == ("controller", "direction_std_deg", "seed")
        assert np.isfinite(gain).all() and (np.abs(gain) < 20).all()


# ------------------------------------------------ closed loop inside `dask worker` processes
def _tiny_closed_loop_study() -> Study:
    from robustwf.studies.sigma_sweep import UNITS, UPDATE_OUTPUTS

    duration, dt = 120.0, 0.5
    return Study(
        name="loop-on-workers",
        run_case="robustwf.studies.benchmark:run_case",
        dims={"controller": ["greedy", "robust"], "seed": [0]},
        settings={"case": "acc2019", "emulator": {"duration_s": duration, "dt_s": dt},
                  "schedule": {"first_update_s": 60.0, "control_period_s": 600.0},
                  "windows": [[0.0, 60.0], [60.0, 120.0]], "n_updates": 1},
        output_dims={"window_power_W": ("window",), "yaw_deg": ("update", "turbine"),
                     "farm_power_W": ("time",), **{k: ("update",) for k in UPDATE_OUTPUTS}},
        output_coords={"window": ["0-60", "60-120"], "update": [0], "turbine": list(range(9)),
                       "time": (np.arange(round(duration / dt)) * dt).tolist()},
        units={**UNITS, "farm_power_W": "W"}, size="test")


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture()
def dask_cluster(tmp_path):
    """A real `dask scheduler` and two `dask worker` processes (nanny, daemonic worker
    processes, one thread each) on 127.0.0.1, importing this checkout of robustwf."""
    import subprocess
    import sys

    dask_cli = Path(sys.executable).with_name("dask")
    if not dask_cli.is_file():
        pytest.skip("the `dask` command is not installed next to this Python")
    address = f"tcp://127.0.0.1:{_free_port()}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])])}
    log = open(tmp_path / "dask.log", "wb")
    procs = [subprocess.Popen([str(dask_cli), "scheduler", "--host", "127.0.0.1", "--port",
                               address.rsplit(":", 1)[1], "--no-dashboard"],
                              env=env, stdout=log, stderr=subprocess.STDOUT)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(
                [str(dask_cli), "worker", address, "--nworkers", "1", "--nthreads", "1",
                 "--host", "127.0.0.1", "--no-dashboard", "--local-directory",
                 str(tmp_path / "workers")], env=env, stdout=log, stderr=subprocess.STDOUT))
        with distributed.Client(address, timeout=60) as c:
            c.wait_for_workers(2, timeout=120)
            # the worker processes are daemonic: multiprocessing may not start children there
            # (a builtin the workers can unpickle: this test module is not importable there)
            daemon = c.run(eval, "__import__('multiprocessing').current_process().daemon")
            assert list(daemon.values()) == [True, True]
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        log.close()


def test_closed_loop_cases_run_inside_dask_workers_as_on_a_local_cluster(dask_cluster, tmp_path):
    study = _tiny_closed_loop_study()
    remote = run_study(study, tmp_path / "remote", scheduler=dask_cluster, progress=False)
    assert remote.n_failed == 0, remote.dataset["error"].values
    local = run_study(study, tmp_path / "local", scheduler=None, n_workers=1, progress=False)
    assert local.n_failed == 0, local.dataset["error"].values
    for name in ("window_power_W", "farm_power_W", "yaw_deg", "est_wind_direction_deg",
                 "est_wind_speed_m_s", "expected_power_W"):
        np.testing.assert_array_equal(remote.dataset[name].values, local.dataset[name].values,
                                      err_msg=name)
    robust = remote.dataset["yaw_deg"].sel(controller="robust", seed=0, update=0)
    assert np.any(np.abs(robust.values) > 1.0)  # the robust update yawed turbines
    assert (remote.dataset["window_power_W"] > 5e6).all()


def test_a_study_whose_every_case_fails_is_summarised_not_analysed(client, tmp_path,
                                                                   monkeypatch):
    import robustwf.studies.benchmark as benchmark
    from robustwf.errors import LinkError

    def failing_closed_loop(*args, **kwargs):
        raise LinkError("greedy: the plant process exited with code 1")

    monkeypatch.setattr(benchmark, "closed_loop_case", failing_closed_loop)
    named = run_named("benchmark", "tiny", tmp_path, scheduler=client, progress=False)
    # the benchmark's tiny size: five controllers (greedy, open-loop, closed-loop, robust,
    # lut) x one seed
    assert named.result.n_failed == named.result.n_cases == 5
    assert "No case finished (5 of 5 failed)" in named.summary
    assert "## Failed cases (5)" in named.summary
    assert "`controller=greedy, seed=0`: LinkError: greedy: the plant process" in named.summary
    assert named.analysis.attrs["n_finished"] == 0 and not named.figures
    assert "## Failed cases (5)" in named.paths["summary"].read_text()


def test_failed_cases_lists_each_failure_with_its_coordinates(client, tmp_path):
    from robustwf.studies import failed_cases

    r = run_study(smoke_study(), tmp_path, scheduler=client, progress=False)
    text = failed_cases(r.dataset)
    assert text.count("\n- `") == 3  # the three cases of wind speed -1 m/s
    assert "wind_speed=-1.0" in text and "wind_speed=8.0" not in text
    assert failed_cases(r.dataset.isel(wind_speed=[0])) == ""


def test_a_study_that_takes_a_case_runs_it_and_the_others_refuse_one():
    from robustwf.studies import get_study

    study = get_study("benchmark", "tiny", case="acc2019_plant_calibrated")
    assert study.settings["case"] == "acc2019_plant_calibrated"
    assert get_study("benchmark", "tiny").settings["case"] == "acc2019"
    with pytest.raises(InputError, match="case") as err:
        get_study("sigma-sweep", "tiny", case="acc2019_plant_calibrated")
    assert "benchmark" in str(err.value)
