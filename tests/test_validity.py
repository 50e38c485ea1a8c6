"""Physical validity checks and resource limits (issue 19, items 7 and 8): each defect the probe
found is reproduced here, first as the input that used to pass silently, then refused with a
typed error where the number enters; the nearest valid value still passes.

Defect -> test:
    pitch 1e9 evaluates                      -> test_pitch_beyond_a_blade_angle_is_refused,
                                                test_cli_pitch_outside_the_table_is_refused
    Cp = 3 turbine gives a 425 MW farm       -> test_a_turbine_above_betz_is_refused
    negative or huge Ct                      -> test_thrust_coefficients_outside_0_to_2_are_refused
    direction 1e20 loses precision           -> test_absurd_wind_directions_are_refused_others_wrap
    absurd wind speed                        -> test_wind_speeds_beyond_any_gust_are_refused
    co-located turbines are computed         -> test_co_located_turbines_are_refused,
                                                test_user_layouts_refuse_turbines_closer_than_a_rotor
    validate exits 0 with an RMSE of NaN     -> test_validate_refuses_stations_outside_the_plane,
                                                test_validate_refuses_a_nan_error
    calibrate on garbage writes a file       -> test_calibrate_on_garbage_writes_nothing
    out-of-range ports, --flush-interval inf -> test_serve_refuses_absurd_settings_before_serving
    optimize --points 1e6, study --workers 1000, calibrate --popsize 1e8, run --duration 1e9
                                             -> test_resource_limits_refuse_before_working
"""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest

from robustwf.cli import main
from robustwf.errors import ConfigError, DataError, InputError, check_count
from robustwf.farm import Farm, load_windio_farm
from robustwf.solver import MAX_WIND_SPEED, Controls, Inflow, evaluate
from robustwf.turbine import BETZ_LIMIT, BETZ_TOLERANCE, Turbine, load_windio_turbine, nrel5mw

T5 = nrel5mw()
D = T5.rotor_diameter


def cli(argv: list[str]) -> tuple[int, str]:
    """Exit code and standard error of ``robustwf ARGV`` in-process."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as exit_:
            code = int(exit_.code)
    return code, err.getvalue()


def assert_refused(argv: list[str], field: str) -> None:
    code, err = cli(argv)
    assert code == 2, err
    assert err.count("\n") == 1 and f"error: {field}" in err, err


def _windio(cp: float, ct: float = 0.8) -> dict:
    return {"name": "t", "hub_height": 90.0, "rotor_diameter": 126.0, "performance": {
        "Cp_curve": {"Cp_wind_speeds": [3.0, 10.0, 25.0], "Cp_values": [cp, cp, cp]},
        "Ct_curve": {"Ct_wind_speeds": [3.0, 10.0, 25.0], "Ct_values": [ct, ct, ct]}}}


def test_pitch_beyond_a_blade_angle_is_refused():
    farm = Farm([0.0, 632.0], [0.0, 0.0], T5)
    with pytest.raises(InputError) as err:
        evaluate(farm, Inflow(), Controls(pitch=[1e9, 0.0]))
    assert err.value.field == "pitch"
    assert np.all(np.isfinite(evaluate(farm, Inflow(), Controls(pitch=[90.0, 0.0])).power))


def test_cli_pitch_outside_the_table_is_refused():
    assert_refused(["evaluate", "--case", "acc2019", "--pitch", "1e9"], "--pitch")
    assert_refused(["evaluate", "--case", "acc2019", "--pitch", "5.5"], "--pitch")
    assert_refused(["evaluate", "--case", "acc2019", "--pitch", "-1"], "--pitch")
    assert cli(["evaluate", "--case", "acc2019", "--pitch", "5"])[0] == 0
    assert_refused(["optimize", "--case", "acc2019", "--pitch-bounds", "0,10"], "--pitch-bounds")


def test_a_turbine_above_betz_is_refused():
    with pytest.raises(ConfigError) as err:
        load_windio_turbine(_windio(3.0))
    assert err.value.field == "turbine.power" and "Betz" in err.value.expected
    limit = BETZ_LIMIT * (1 + BETZ_TOLERANCE)
    load_windio_turbine(_windio(limit * 0.999))
    with pytest.raises(ConfigError):
        load_windio_turbine(_windio(limit * 1.001))
    # the same power curve on a rotor too small for it
    with pytest.raises(ConfigError, match="Betz"):
        T5.replace(rotor_diameter=100.0)
    T5.replace(rotor_diameter=126.4)


def test_thrust_coefficients_outside_0_to_2_are_refused():
    for ct in (-0.1, 2.1):
        with pytest.raises(ConfigError) as err:
            load_windio_turbine(_windio(0.45, ct))
        assert err.value.field == "turbine.ct"
    load_windio_turbine(_windio(0.45, 2.0))
    with pytest.raises(ConfigError, match="turbine.power"):
        Turbine("neg", 126.0, 90.0, np.array([3.0, 10.0]), np.array([-1.0, 1e6]),
                np.array([0.8, 0.8]))


def test_absurd_wind_directions_are_refused_others_wrap():
    farm = Farm([0.0, 632.0], [0.0, 0.0], T5)
    with pytest.raises(InputError) as err:
        evaluate(farm, Inflow(wind_direction=1e20), Controls())
    assert err.value.field == "wind_direction"
    _, wd, _ = Inflow(wind_direction=[-90.0, 630.0, 270.0, 3600.0]).arrays()
    np.testing.assert_allclose(wd, [270.0, 270.0, 270.0, 0.0])
    a = evaluate(farm, Inflow(wind_direction=-90.0), Controls()).power
    b = evaluate(farm, Inflow(wind_direction=270.0), Controls()).power
    np.testing.assert_allclose(a, b, rtol=1e-12)
    assert_refused(["evaluate", "--case", "acc2019", "--wind-direction", "1e20"],
                   "wind_direction")
    assert_refused(["serve", "--n-turbines", "2", "--wind-direction", "1e20"],
                   "--wind-direction")


def test_wind_speeds_beyond_any_gust_are_refused():
    with pytest.raises(InputError) as err:
        Inflow(wind_speed=1e9).arrays()
    assert err.value.field == "wind_speed"
    Inflow(wind_speed=MAX_WIND_SPEED).arrays()


def test_co_located_turbines_are_refused():
    with pytest.raises(ConfigError) as err:
        Farm([0.0, 632.0, 0.0], [0.0, 0.0, 0.0], T5)
    assert err.value.field == "farm.x/farm.y" and "turbines 0 and 2" in str(err.value)
    Farm([0.0, 0.5 * D], [0.0, 0.0], T5)  # the near wake may be studied
    with pytest.raises(ConfigError):
        Farm([0.0, 0.5 * D], [0.0, 0.0], T5, allow_close=False)
    Farm([0.0, D], [0.0, 0.0], T5, allow_close=False)


def test_many_turbines_are_checked_with_a_tree():
    x, y = np.meshgrid(np.arange(40) * 5 * D, np.arange(30) * 3 * D)
    Farm(x.ravel(), y.ravel(), T5, allow_close=False)
    x = x.ravel().copy()
    x[700] = x[699] + 0.5 * D
    with pytest.raises(ConfigError, match="turbines 699 and 700"):
        Farm(x, y.ravel(), T5, allow_close=False)


def test_user_layouts_refuse_turbines_closer_than_a_rotor(tmp_path):
    layout = {"layouts": {"coordinates": {"x": [0.0, 50.0], "y": [0.0, 0.0]}}}
    with pytest.raises(ConfigError):
        load_windio_farm(layout)
    assert load_windio_farm(layout, allow_close=True).n_turbines == 2
    assert_refused(["evaluate", "--x", "0,60", "--y", "0,0"], "farm.x/farm.y")
    assert cli(["evaluate", "--x", "0,60", "--y", "0,0", "--allow-close"])[0] == 0
    assert_refused(["evaluate", "--case", "acc2019", "--rotor-diameter", "400"],
                   "farm.x/farm.y")


@pytest.fixture(scope="module")
def farm_flow():
    from robustwf.datafiles import data_path
    from robustwf.hifi.schema import FARM_FLOW, load

    return load(data_path("hifi/validation_farm_rans.nc"), FARM_FLOW)


def test_validate_refuses_stations_outside_the_plane(farm_flow):
    from robustwf.calibration import validate_farm
    from robustwf.wake.params import parameter_set

    sets = {"m": parameter_set("bastankhah2016", "florisse_m")}
    for stations in ([1e9], [float("nan")], [-1.0]):
        with pytest.raises(InputError) as err:
            validate_farm(farm_flow, sets, stations_D=stations)
        assert err.value.field == "stations_D"
    assert np.isfinite(validate_farm(farm_flow, sets).summary["m"]["profile_rmse_m_s"])


def test_validate_refuses_a_nan_error(farm_flow, tmp_path):
    from robustwf.calibration import validate_farm
    from robustwf.hifi.schema import FARM_FLOW, save
    from robustwf.wake.params import parameter_set

    broken = farm_flow.copy(deep=True)
    broken["u"].values[:] = np.nan
    with pytest.raises(DataError, match="rmse"):
        validate_farm(broken, {"m": parameter_set("bastankhah2016", "florisse_m")})
    path = save(broken, tmp_path / "nan.nc", FARM_FLOW)
    code, err = cli(["validate", str(path), "--quiet"])
    assert code == 2 and "rmse" in err


def test_calibrate_on_garbage_writes_nothing(tmp_path):
    from robustwf.datafiles import data_path
    from robustwf.hifi.schema import SLICES, load, save

    small = load(data_path("hifi/calibration_rans.nc"), SLICES).isel(
        case=[0, 7], x_D=[0, 1], y=slice(None, None, 4))
    rng = np.random.default_rng(0)
    for name, u in (("wild", rng.uniform(-1e3, 1e3, small["u"].shape)),
                    ("noise", rng.uniform(4.0, 10.0, small["u"].shape))):
        garbage = small.copy(deep=True)
        garbage["u"].values[:] = u
        path = save(garbage, tmp_path / f"{name}.nc", SLICES)
        out = tmp_path / f"{name}.yaml"
        code, err = cli(["calibrate", str(path), "--out", str(out), "--quiet", "--maxiter", "3",
                         "--popsize", "3", "--no-polish"])
        assert code == 2 and not out.exists(), err
    good = save(small, tmp_path / "good.nc", SLICES)
    code, err = cli(["calibrate", str(good), "--out", str(tmp_path / "good.yaml"), "--quiet",
                     "--maxiter", "3", "--popsize", "3", "--no-polish"])
    assert code == 0, err


@pytest.mark.parametrize("extra, field", [
    (["--bind", "tcp://127.0.0.1:70000"], "bind"),
    (["--flush-interval", "inf"], "--flush-interval"),
    (["--yaw", "1e9"], "--yaw"),
    (["--pitch", "nan"], "--pitch"),
    (["--budget", "0"], "--budget"),
    (["--lost-after-steps", "0"], "--lost-after-steps"),
    (["--generator-torque", "-1"], "--generator-torque"),
])
def test_serve_refuses_absurd_settings_before_serving(extra, field):
    assert_refused(["serve", "--n-turbines", "2", "--bind", "tcp://127.0.0.1:0",
                    "--first-request-timeout", "0.1", "--idle-timeout", "0.1", *extra], field)


@pytest.mark.parametrize("argv, field", [
    (["optimize", "--case", "acc2019", "--sigma", "2", "--points", "1000000"], "--points"),
    (["study", "smoke", "--workers", "1000", "--quiet"], "--workers"),
    (["study", "smoke", "--threads", "100000", "--quiet"], "--threads"),
    (["calibrate", "data/hifi/calibration_rans.nc", "--out", "x.yaml", "--popsize",
      "100000000"], "--popsize"),
    (["run", "acc2019", "--duration", "1e9"], "--duration"),
    (["serve", "--n-turbines", "100000000"], "--n-turbines"),
])
def test_resource_limits_refuse_before_working(argv, field, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = [a.replace("data/hifi", str(_data("hifi"))) for a in argv]
    assert_refused(argv, field)
    assert not any(tmp_path.iterdir())


def _data(name: str):
    from robustwf.datafiles import data_path

    return data_path(name)


def test_check_count_states_its_limit_and_reason():
    assert check_count("n", 5, 1, 10) == 5
    with pytest.raises(InputError, match=r"an integer in \[1, 10\] \(ten fingers\)"):
        check_count("n", 11, 1, 10, "ten fingers")
    with pytest.raises(InputError):
        check_count("n", True)
