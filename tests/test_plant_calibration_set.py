"""The cycle closed on any plant (issue 15, item 5): the paper's calibration set generated from a
plant's steady flow, ``robustwf calibrate --from-plant``, parameter files of any formulation and
the case file's ``params: {file: ...}`` form."""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
import pytest
import xarray as xr
import yaml

from robustwf.calibration import SliceProblem, calibrate, synthetic_slices
from robustwf.cases import load_case, load_params_file, with_params_file
from robustwf.datafiles import data_path
from robustwf.errors import ConfigError, InputError
from robustwf.hifi.schema import SLICES, load, validate
from robustwf.plant.base import RunSettings
from robustwf.plant.calibration_set import (
    CalibrationSetSpec,
    emulator_slices,
    model_slices,
    plant_slices,
)
from robustwf.plant.registry import get_plant, plant_settings_from_case
from robustwf.turbine import nrel5mw
from robustwf.wake.models import get_model, param_vector
from robustwf.wake.params import WakeParams

TURBINE = nrel5mw(rotor_diameter=126.4)
#: Known parameters inside the paper's bounds, away from the paper's set (the fit's start).
TRUTH = WakeParams(alpha=2.8, beta=0.25, ka=0.25, kb=0.003, ad=-0.05, bd=-0.005)
#: Stated tolerances of the identifiability check on noise-free plant data.
TOLERANCE = {"alpha": 0.02, "beta": 0.02, "ka": 0.01}  # relative
TOLERANCE_ABS = {"kb": 2e-4, "ad": 5e-3, "bd": 2e-4}
#: A reduced set: three yaws, one pitch, two TIs (8 cases), 21 x 9 points per slice.
SMALL = CalibrationSetSpec(yaws=(-20.0, 0.0, 20.0), pitches=(2.0,), y_D=(-2.0, 2.0, 21),
                           z_D=(-0.5, 1.0, 9))


@pytest.fixture(scope="module")
def emulator_set() -> xr.Dataset:
    """The full default set of the acc2019 emulator plant."""
    return plant_slices("emulator", "acc2019")


def test_generated_set_has_the_schema_and_the_papers_cases(emulator_set):
    ds = emulator_set
    validate(ds, SLICES)
    assert ds.sizes == {"case": 22, "x_D": 4, "y": 41, "z": 16}
    assert list(ds["x_D"].values) == [3.0, 5.0, 7.0, 10.0]
    for ti in (0.06, 0.10):
        sub = ds.where(ds["turbulence_intensity"] == ti, drop=True)
        yaws = sub["yaw"].values[sub["pitch"].values == 0]
        pitches = sub["pitch"].values[sub["yaw"].values == 0]
        assert sorted(yaws) == [-30, -20, -10, 0, 10, 20, 30]
        assert sorted(pitches) == [0, 1, 2, 3, 4]
    assert "ti060_yaw+20_pitch0" in ds["case"].values  # the shipped RANS set's labels
    assert np.all(ds["wind_speed"].values == 8.0)
    assert np.all(ds["rotor_diameter"].values == 126.4)  # the case's turbine
    assert ds["y"].values[[0, -1]] == pytest.approx([-2 * 126.4, 2 * 126.4])
    # the background is the plant's sheared turbine-free inflow
    shear = plant_settings_from_case(load_case("acc2019").sections, "emulator")[0].shear_exponent
    z = ds["z"].values
    bg = ds["u_background"].isel(case=0, x_D=0, y=0).values
    assert bg == pytest.approx(8.0 * (z / 90.0) ** shear, rel=1e-5)
    assert ds.attrs["plant"] == "emulator" and ds.attrs["plant_case"] == "acc2019"


def test_generated_wakes_behave_like_wakes(emulator_set):
    ds = emulator_set
    hub = ds["u"].sel(z=90.0, method="nearest")
    centre = hub.sel(case="ti060_yaw+00_pitch0").sel(y=0.0, method="nearest").values
    assert np.all(centre < 8.0 * 0.9)  # a deficit on the axis at every distance
    assert np.all(np.diff(centre) > 0)  # recovering downstream
    # positive yaw deflects the wake to -y, the negative yaw mirrors it
    plus = hub.sel(case="ti060_yaw+20_pitch0", x_D=7.0).values
    minus = hub.sel(case="ti060_yaw-20_pitch0", x_D=7.0).values
    assert ds["y"].values[np.argmin(plus)] < 0 < ds["y"].values[np.argmin(minus)]
    # the wake centres mirror; the values need not: the plant's floris-gch adds the wake
    # rotation's secondary steering, which differs between +-yaw in sheared inflow
    y = ds["y"].values
    assert y[np.argmin(plus)] == pytest.approx(-y[np.argmin(minus)])
    # pitching lowers the thrust: a smaller deficit; higher TI recovers faster
    p4 = hub.sel(case="ti060_yaw+00_pitch4").sel(y=0.0, method="nearest").values
    ti10 = hub.sel(case="ti100_yaw+00_pitch0").sel(y=0.0, method="nearest").values
    assert np.all(p4 > centre) and np.all(ti10[1:] > centre[1:])


def test_the_second_ti_and_the_grid_are_configurable():
    spec = dataclasses.replace(SMALL, turbulence_intensities=(0.06, 0.14))
    ds = plant_slices("emulator", "acc2019", spec)
    assert sorted(set(ds["turbulence_intensity"].values)) == [0.06, 0.14]
    assert ds.sizes == {"case": 8, "x_D": 4, "y": 21, "z": 9}
    with pytest.raises(InputError, match="plant"):
        plant_slices("sowfa", "acc2019", SMALL)
    with pytest.raises(InputError, match="calibration_set.y_D"):
        CalibrationSetSpec(y_D=(2.0, -2.0, 5))
    with pytest.raises(InputError, match="calibration_set.turbulence_intensities"):
        CalibrationSetSpec(turbulence_intensities=(0.0,))


def test_a_plant_with_the_surrogates_physics_gives_the_surrogates_slices():
    """The generator and the calibration's predictor agree: a bastankhah2016 emulator plant
    with the paper's set and uniform inflow reproduces synthetic_slices to float32."""
    physics = dataclasses.replace(get_plant("emulator").plant_settings(None),
                                  model="bastankhah2016", params="paper")
    ds = emulator_slices(TURBINE, RunSettings(shear_exponent=0.0), physics, SMALL)
    expected = synthetic_slices(ds, get_model("bastankhah2016").params)
    assert ds["u"].values == pytest.approx(expected["u"].values, abs=2e-5)
    problem = SliceProblem.from_dataset(ds)
    r = problem.residuals(get_model("bastankhah2016"), param_vector(
        get_model("bastankhah2016").params)[None])
    assert float(np.sqrt(np.mean(r**2))) < 1e-5


def test_calibration_recovers_a_bastankhah2016_plants_known_parameters():
    """Identifiability on plant data: slices of a bastankhah2016 'plant' with TRUTH on a
    sheared inflow (0.12), fitted from the paper's set; tolerances TOLERANCE (relative) and
    TOLERANCE_ABS (absolute), noise-free."""
    ds = model_slices(TURBINE, get_model("bastankhah2016", TRUTH), SMALL, shear_exponent=0.12)
    r = calibrate(ds, initial="paper", popsize=10, maxiter=120, seed=1)
    fitted = dict(zip(r.names, r.x, strict=True))
    for name, tol in TOLERANCE.items():
        assert fitted[name] == pytest.approx(getattr(TRUTH, name), rel=tol), name
    for name, tol in TOLERANCE_ABS.items():
        assert abs(fitted[name] - getattr(TRUTH, name)) < tol, name
    assert r.rmse < 2e-3 < r.rmse_initial


def _parser() -> argparse.ArgumentParser:
    from robustwf.commands import calibrate as command

    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    command.register_calibrate(sub)
    return parser


def test_calibrate_from_plant_end_to_end(tmp_path, capsys):
    out, slices = tmp_path / "params.yaml", tmp_path / "slices.nc"
    args = _parser().parse_args(
        ["calibrate", "--from-plant", "emulator", "--case", "acc2019", "--grid", "11,6",
         "--yaws=-20,0,20", "--pitches", "2", "--popsize", "6", "--maxiter", "15",
         "--out", str(out), "--save-slices", str(slices)])
    assert args.func(args) == 0
    text = capsys.readouterr()
    assert "emulator plant's steady flow" in text.err and "generation" in text.err  # progress
    assert "RMSE" in text.out
    data = yaml.safe_load(out.read_text())
    assert data["model"] == "bastankhah2016"  # the case's model
    assert data["calibration"]["plant"] == "emulator"
    assert data["calibration"]["data"] == str(slices)
    assert data["calibration"]["rmse_m_s"] < data["calibration"]["rmse_initial_m_s"]
    ds = load(slices, SLICES)
    assert ds.sizes == {"case": 8, "x_D": 4, "y": 11, "z": 6}
    params = load_params_file(out, "bastankhah2016")
    assert params.alpha == pytest.approx(data["params"]["alpha"])
    case = with_params_file(load_case("acc2019"), out)
    assert case.model.params == params and case.model.name == "bastankhah2016"


def test_calibrate_needs_data_or_a_plant(tmp_path):
    args = _parser().parse_args(["calibrate", "--out", str(tmp_path / "p.yaml")])
    with pytest.raises(InputError, match="data"):
        args.func(args)
    args = _parser().parse_args(["calibrate", str(tmp_path / "x.nc"), "--from-plant",
                                 "emulator", "--out", str(tmp_path / "p.yaml")])
    with pytest.raises(InputError, match="data"):
        args.func(args)


def _params_file(path, model: str, params: dict) -> None:
    path.write_text(yaml.safe_dump({"model": model, "params": params,
                                    "calibration": {"rmse_m_s": 0.1}}))


def _case_file(folder, params_spec, name: str = "bastankhah2016"):
    data = yaml.safe_load(data_path("cases/acc2019.yaml").read_text())
    data["model"] = {"name": name, "params": params_spec}
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "case.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_case_file_names_a_parameter_file_relative_to_itself(tmp_path, monkeypatch):
    (tmp_path / "cases" / "fit").mkdir(parents=True)
    _params_file(tmp_path / "cases" / "fit" / "p.yaml", "bastankhah2016", TRUTH.to_dict())
    path = _case_file(tmp_path / "cases", {"file": "fit/p.yaml"})
    monkeypatch.chdir(tmp_path)  # not the case's folder
    case = load_case(path)
    assert case.model.name == "bastankhah2016" and case.model.params == TRUTH


def test_case_file_parameter_file_errors(tmp_path):
    path = _case_file(tmp_path, {"file": "missing.yaml"})
    with pytest.raises(ConfigError, match="model.params.file") as err:
        load_case(path)
    assert "missing.yaml" in str(err.value)
    _params_file(tmp_path / "gauss.yaml", "floris-gauss", TRUTH.to_dict())
    path = _case_file(tmp_path, {"file": "gauss.yaml"})
    with pytest.raises(ConfigError, match="model.params.file.*'bastankhah2016'.*floris-gauss"):
        load_case(path)
    path = _case_file(tmp_path, {"file": "gauss.yaml", "ka": 0.3})
    with pytest.raises(ConfigError, match="model.params"):
        load_case(path)
    _params_file(tmp_path / "extra.yaml", "bastankhah2016",
                 {**TRUTH.to_dict(), "tip_speed_ratio": 8.0})
    path = _case_file(tmp_path, {"file": "extra.yaml"})
    with pytest.raises(ConfigError, match="tip_speed_ratio"):
        load_case(path)


def test_gch_parameter_file_round_trips(tmp_path):
    """A floris-gch fit's file (with tip_speed_ratio) loads back, by the loader, a case file
    and ``robustwf validate``'s reader (which refused it before)."""
    from robustwf.commands.calibrate import _load_params

    gch = get_model("floris-gch")
    ds = model_slices(TURBINE, gch, dataclasses.replace(SMALL, yaws=(0.0, 20.0), pitches=(),
                                                        turbulence_intensities=(0.06,)))
    r = calibrate(ds, params=("ka", "kb"), model="floris-gch", popsize=4, maxiter=3,
                  polish=False, seed=0)
    path = r.save_yaml(tmp_path / "gch.yaml")
    assert "tip_speed_ratio" in yaml.safe_load(path.read_text())["params"]
    loaded = load_params_file(path, "floris-gch")
    assert loaded == r.params and type(loaded) is type(gch.params)
    assert _load_params(path, "floris-gch") == r.params
    case = load_case(_case_file(tmp_path, {"file": "gch.yaml"}, name="floris-gch"))
    assert case.model.name == "floris-gch" and case.model.params == r.params
    with pytest.raises(ConfigError, match="model"):
        load_params_file(path, "bastankhah2016")


def test_fitting_a_formulations_own_parameter():
    """Names are checked against the formulation's parameters: floris-gch fits its
    tip-speed ratio, bastankhah2016 refuses it."""
    gch = get_model("floris-gch")
    spec = dataclasses.replace(SMALL, yaws=(20.0,), pitches=(), turbulence_intensities=(0.06,))
    ds = model_slices(TURBINE, gch, spec)
    r = calibrate(ds, params=("tip_speed_ratio",), model="floris-gch",
                  bounds={"tip_speed_ratio": (4.0, 12.0)}, popsize=4, maxiter=2, seed=0)
    assert r.names == ("tip_speed_ratio",)
    with pytest.raises(InputError, match="params"):
        calibrate(ds, params=("tip_speed_ratio",), bounds={"tip_speed_ratio": (4.0, 12.0)})


def test_foxes_plant_set():
    pytest.importorskip("foxes", reason="foxes is an optional dependency "
                        "(pip install robustwf[foxes])")
    spec = dataclasses.replace(SMALL, y_D=(-2.0, 2.0, 17), z_D=(-0.5, 1.0, 4))
    ds = plant_slices("foxes", "acc2019", spec)
    validate(ds, SLICES)
    assert ds.attrs["plant"] == "foxes"
    hub = ds["u"].sel(z=90.0, method="nearest")
    centre = hub.sel(case="ti060_yaw+00_pitch0").sel(y=0.0, method="nearest").values
    # foxes' Bastankhah 2016 keeps the potential-core speed up to x0 (here beyond 3 D)
    assert np.all(centre < 7.2) and np.all(np.diff(centre) > -1e-5) and centre[-1] > centre[0]
    plus = hub.sel(case="ti060_yaw+20_pitch0", x_D=7.0).values
    assert ds["y"].values[np.argmin(plus)] < 0  # foxes' YAWM sign is converted
    # the plant's thrust has no pitch: the pitch case has the pitch-0 wake (documented)
    assert hub.sel(case="ti060_yaw+00_pitch2").values == pytest.approx(
        hub.sel(case="ti060_yaw+00_pitch0").values)
