"""Case files (``robustwf.cases``) and windIO ``wind_farm`` layouts (``robustwf.farm``)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from robustwf.cases import build_model, load_case
from robustwf.datafiles import data_path
from robustwf.errors import ConfigError, InputError
from robustwf.farm import Farm, load_windio_farm
from robustwf.solver import evaluate
from robustwf.turbine import nrel5mw, power
from robustwf.wake.models import Bastankhah2016, FlorisGauss
from robustwf.wake.params import parameter_set

# --- the shipped acc2019 case --------------------------------------------------------------------

def test_acc2019_loads(acc2019):
    assert acc2019.name == "acc2019"
    assert acc2019.n_turbines == 9
    farm = acc2019.farm
    assert (farm.turbine.rotor_diameter, farm.turbine.hub_height) == (126.4, 90.0)
    # 3 x 3 grid: 5 D streamwise, 3 D spanwise (D = 126.4 m)
    assert sorted(set(farm.x)) == pytest.approx([868.0, 1500.0, 2132.0])
    assert sorted(set(farm.y)) == pytest.approx([1120.8, 1500.0, 1879.2])
    np.testing.assert_allclose(np.diff(sorted(set(farm.x))), 5 * 126.4)
    np.testing.assert_allclose(np.diff(sorted(set(farm.y))), 3 * 126.4)
    assert isinstance(acc2019.model, Bastankhah2016)
    assert acc2019.model.params == parameter_set("bastankhah2016", "paper")
    assert acc2019.wind_direction == 270.0
    u, wd, ti = acc2019.inflow.arrays()
    assert (u[0], wd[0], ti[0]) == (8.0, 270.0, 0.06)
    assert acc2019.inflow.shear_exponent == 0.0
    assert acc2019.inflow.air_density == 1.225
    assert {"controller", "simulation"} <= set(acc2019.sections)
    assert acc2019.sections["controller"]["yaw_bounds"] == [-25.0, 25.0]


def test_acc2019_evaluates(acc2019):
    r = evaluate(acc2019.farm, acc2019.inflow, model=acc2019.model)
    assert r.power.shape == (1, 9)
    front = acc2019.farm.x == acc2019.farm.x.min()
    # the first column sees the free stream (uniform inflow): the power curve at 8 m/s
    np.testing.assert_allclose(r.power[0, front], power(acc2019.farm.turbine, 8.0), rtol=1e-12)
    # the waked columns produce less, the last column least
    cols = [r.power[0, acc2019.farm.x == x].mean() for x in sorted(set(acc2019.farm.x))]
    assert cols[0] > cols[1] > cols[2]


# --- case validation -----------------------------------------------------------------------------

def acc2019_dict() -> dict:
    from robustwf.datafiles import data_path

    return yaml.safe_load(data_path("cases/acc2019.yaml").read_text())


def changed(path: tuple[str, ...], value) -> dict:
    data = acc2019_dict()
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


@pytest.mark.parametrize("data, field, named", [
    (changed(("windfarm",), {}), "case", "windfarm"),
    (changed(("inflow", "veer"), 0.0), "case.inflow", "veer"),
    (changed(("farm",), KeyError), "case.farm", ""),
    (changed(("farm", "z"), [90.0] * 9), "case.farm", ""),
    (changed(("farm", "y"), KeyError), "case.farm", ""),
    (changed(("turbine", "tip_speed"), 80.0), "turbine", "tip_speed"),
    (changed(("turbine", "type"), "iea15mw"), "turbine.type", "iea15mw"),
    (changed(("turbine",), {"type": "windio"}), "turbine.file", ""),
    (changed(("model", "solver"), "fast"), "model", "solver"),
    (changed(("model", "name"), "jensen"), "model", "jensen"),
    (changed(("model", "params"), "calibrated"), "params", "calibrated"),
    (changed(("model", "params"), {"base": "paper", "alpah": 3.0}), "params", "alpah"),
    (changed(("model", "params"), {"alpha": -3.0}), "params.alpha", ""),
    (changed(("model", "params"), 3.16), "model.params", ""),
    (changed(("inflow", "turbulence_intensity"), 1.5), "turbulence_intensity", ""),
    (changed(("inflow", "wind_speed"), -8.0), "wind_speed", ""),
], ids=["unknown-top", "unknown-inflow", "no-farm", "farm-z", "farm-no-y", "unknown-turbine",
        "turbine-type", "windio-no-file", "unknown-model-key", "model-name", "params-set",
        "params-override", "params-range", "params-type", "ti", "wind-speed"])
def test_bad_case_names_the_field(data, field, named):
    with pytest.raises(InputError) as err:  # ConfigError, or InputError from Inflow's checks
        load_case(data)
    assert err.value.field == field
    assert named in str(err.value)


def test_unknown_case_name():
    with pytest.raises(ConfigError) as err:
        load_case("acc2020")
    assert err.value.field == "case"


def test_case_from_path_with_a_windio_turbine(tmp_path):
    turbine = {"name": "demo", "hub_height": 100.0, "rotor_diameter": 130.0, "performance": {
        "power_curve": {"power_wind_speeds": [3.0, 12.0, 25.0],
                        "power_values": [0.0, 5e6, 5e6]},
        "Ct_curve": {"Ct_wind_speeds": [3.0, 12.0, 25.0], "Ct_values": [0.8, 0.7, 0.1]}}}
    (tmp_path / "turbines").mkdir()
    (tmp_path / "turbines" / "demo.yaml").write_text(yaml.safe_dump(turbine))
    case = {"name": "mine", "farm": {"x": [0.0, 650.0], "y": [0.0, 0.0]},
            "turbine": {"type": "windio", "file": "turbines/demo.yaml"},
            "model": {"name": "floris-gauss", "params": {"ka": 0.3}},
            "inflow": {"wind_speed": 9.0, "turbulence_intensity": 0.08}}
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(case))
    loaded = load_case(path)
    assert loaded.farm.turbine.name == "demo"
    assert loaded.farm.turbine.rotor_diameter == 130.0
    assert isinstance(loaded.model, FlorisGauss)
    assert loaded.model.params == parameter_set("floris-gauss", "floris_v4").with_overrides(
        {"ka": 0.3})
    assert loaded.sections == {}
    assert evaluate(loaded.farm, loaded.inflow, model=loaded.model).power.shape == (1, 2)


# --- build_model ---------------------------------------------------------------------------------

def test_build_model_forms():
    assert isinstance(build_model(None), Bastankhah2016)
    assert isinstance(build_model("floris-gauss"), FlorisGauss)
    m = build_model({"name": "bastankhah2016", "params": "florisse_m"})
    assert m.params == parameter_set("bastankhah2016", "florisse_m")
    m = build_model({"name": "bastankhah2016", "params": {"base": "florisse_m", "ad": 0.0}})
    assert m.params == parameter_set("bastankhah2016", "florisse_m").with_overrides({"ad": 0.0})
    m = build_model({"params": {"bd": 0.0}})  # the default model and its default set
    assert m.params == parameter_set("bastankhah2016", "paper").with_overrides({"bd": 0.0})


@pytest.mark.parametrize("spec, field", [
    ({"name": "bastankhah2016", "params": {"kc": 1.0}}, "params"),
    ({"name": "floris-gauss", "params": {"base": "paper"}}, "params"),
    ({"name": "bastankhah2016", "extra": 1}, "model"),
    (42, "model"),
])
def test_build_model_errors(spec, field):
    with pytest.raises(ConfigError) as err:
        build_model(spec)
    assert err.value.field == field


# --- windIO wind_farm ----------------------------------------------------------------------------

LAYOUT = {"name": "three", "layouts": {"coordinates": {"x": [0.0, 630.0, 1260.0],
                                                       "y": [0.0, 0.0, 10.0]}}}


def test_windio_farm_from_file(tmp_path):
    path = tmp_path / "farm.yaml"
    path.write_text(yaml.safe_dump(LAYOUT))
    farm = load_windio_farm(path)
    assert isinstance(farm, Farm)
    assert farm.name == "three" and farm.n_turbines == 3
    np.testing.assert_array_equal(farm.x, [0.0, 630.0, 1260.0])
    np.testing.assert_array_equal(farm.y, [0.0, 0.0, 10.0])
    assert farm.turbine.rotor_diameter == nrel5mw().rotor_diameter


def test_windio_farm_layout_list_and_turbine():
    data = copy.deepcopy(LAYOUT)
    data["layouts"] = [data["layouts"], {"coordinates": {"x": [1.0], "y": [2.0]}}]
    data["turbines"] = {"name": "demo", "hub_height": 100.0, "rotor_diameter": 130.0,
                        "performance": {
                            "power_curve": {"power_wind_speeds": [3.0, 25.0],
                                            "power_values": [0.0, 5e6]},
                            "Ct_curve": {"Ct_wind_speeds": [3.0, 25.0], "Ct_values": [0.8, 0.1]}}}
    farm = load_windio_farm(data)
    assert farm.n_turbines == 3  # the first layout
    assert farm.turbine.name == "demo"
    other = load_windio_farm(LAYOUT, turbine=nrel5mw(rotor_diameter=126.4))
    assert other.turbine.rotor_diameter == 126.4


@pytest.mark.parametrize("data, field", [
    ({**LAYOUT, "wake_model": "gauss"}, "wind_farm"),
    ({"name": "x"}, "wind_farm.layouts"),
    ({"layouts": []}, "wind_farm.layouts"),
    ({"layouts": {"positions": {}}}, "wind_farm.layouts.coordinates"),
    ({"layouts": {"coordinates": {"x": [0.0]}}}, "wind_farm.layouts.coordinates.y"),
    ({"layouts": {"coordinates": {"x": [0.0], "y": [0.0], "z": [0.0]}}},
     "wind_farm.layouts.coordinates"),
    ({"layouts": {"coordinates": {"x": ["a"], "y": [0.0]}}}, "wind_farm.layouts.coordinates.x"),
    ({"layouts": {"coordinates": {"x": [0.0, 1.0], "y": [0.0]}}}, "farm.x/farm.y"),
], ids=["unknown-key", "no-layouts", "empty-layouts", "no-coordinates", "no-y", "unknown-coord",
        "not-numbers", "length-mismatch"])
def test_windio_farm_errors_name_the_field(data, field):
    with pytest.raises(ConfigError) as err:
        load_windio_farm(data)
    assert err.value.field == field


def test_farm_grid_numbering():
    farm = Farm.grid(3, 2, 630.0, 380.0)
    assert farm.n_turbines == 6
    # numbered column by column: the first column (x = 0) holds turbines 0, 1, 2
    np.testing.assert_array_equal(farm.x, [0.0, 0.0, 0.0, 630.0, 630.0, 630.0])
    np.testing.assert_array_equal(farm.y, [0.0, 380.0, 760.0, 0.0, 380.0, 760.0])


def test_a_case_with_a_base_is_the_base_with_its_sections_over_it(tmp_path):
    params = tmp_path / "p.yaml"
    params.write_text((data_path("cases") / "acc2019_emulator_gch_params.yaml").read_text())
    derived = tmp_path / "derived.yaml"
    derived.write_text(
        "base: acc2019\nname: derived\nmodel: {name: floris-gch, params: {file: p.yaml}}\n"
        "inflow: {shear_exponent: 0.1}\ncontroller: {robust_points: 7}\n")
    base, case = load_case("acc2019"), load_case(derived)
    assert case.name == "derived" and case.model.name == "floris-gch"
    assert case.model.params.ka == pytest.approx(0.281, abs=0.01)
    assert case.inflow.shear_exponent == 0.1
    assert case.inflow.wind_speed == base.inflow.wind_speed  # merged key by key
    assert case.sections["controller"]["robust_points"] == 7
    assert case.sections["controller"]["estimator_weights"] == (
        base.sections["controller"]["estimator_weights"])
    np.testing.assert_array_equal(case.farm.x, base.farm.x)
    # a base of a base, and a cycle refused naming the chain
    (tmp_path / "second.yaml").write_text("base: derived.yaml\nname: second\n")
    assert load_case(tmp_path / "second.yaml").model.name == "floris-gch"
    (tmp_path / "a.yaml").write_text("base: b.yaml\n")
    (tmp_path / "b.yaml").write_text("base: a.yaml\n")
    with pytest.raises(ConfigError, match="case.base"):
        load_case(tmp_path / "a.yaml")


def test_the_shipped_plant_calibrated_case():
    case = load_case("acc2019_plant_calibrated")
    assert case.model.name == "floris-gch"
    assert case.sections["estimator"]["batch"]["inflow"] == "advected"
    np.testing.assert_array_equal(case.farm.x, load_case("acc2019").farm.x)
