"""The turbine library: shipped windIO files, their provenance, loading by name and by path.

The turbines' wakes and powers are checked against FLORIS 4.7 in ``test_floris_oracle.py``
(``test_library_turbine_*``); here: the tables equal their sources, names and paths resolve,
and case files and the command line take them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from robustwf.cases import load_case
from robustwf.cli import main
from robustwf.datafiles import data_path
from robustwf.errors import ConfigError
from robustwf.turbine import Turbine, nrel5mw, power, thrust_coefficient
from robustwf.turbine_library import (
    LIBRARY,
    library_file,
    library_turbine,
    load_turbine,
    turbine_names,
)

#: name -> (rotor diameter [m], hub height [m], rated power [MW]) from the reference reports
REFERENCE = {
    "nrel_5mw": (125.88, 90.0, 5.0),
    "iea_3.4mw": (130.0, 110.0, 3.37),
    "iea_10mw": (198.0, 119.0, 10.0),
    "iea_15mw": (242.24, 150.0, 15.0),
    "iea_22mw": (284.0, 170.0, 22.0),
    "dtu_10mw": (178.3, 119.0, 10.6),
}


def test_the_library_holds_the_issues_turbines():
    assert turbine_names() == list(REFERENCE)


@pytest.mark.parametrize("name", list(REFERENCE))
def test_each_turbine_loads_with_its_geometry_and_rating(name):
    d, hub, rated = REFERENCE[name]
    t = library_turbine(name)
    assert isinstance(t, Turbine)
    assert t.rotor_diameter == pytest.approx(d)
    assert t.hub_height == pytest.approx(hub)
    assert t.power.max() / 1e6 == pytest.approx(rated, rel=0.02)
    assert 0.5 < t.ct.max() < 1.2  # the NREL table peaks at 1.13 (3 m/s), clipped in use
    # physically sane: power rises to rated below 12 m/s and Ct falls above rated
    u = np.linspace(4.0, 9.0, 11)
    assert np.all(np.diff(power(t, u)) > 0)
    assert thrust_coefficient(t, 20.0) < thrust_coefficient(t, 8.0)


@pytest.mark.parametrize("name", list(REFERENCE))
def test_each_file_is_windio_and_names_a_licence_of_licenses_md(name):
    path = library_file(name)
    assert path.parent == data_path("turbines")
    data = yaml.safe_load(path.read_text())
    assert {"name", "hub_height", "rotor_diameter", "performance"} <= set(data)
    assert set(data["performance"]) == {"power_curve", "Ct_curve"}
    header = " ".join(line for line in path.read_text().splitlines() if line.startswith("#"))
    licence = next(lic for lic in ("BSD-3-Clause", "Apache-2.0", "MIT") if lic in header)
    notices = data_path("LICENSES.md").read_text()
    assert f"turbines/{LIBRARY[name]}" in notices
    assert licence in notices


def test_the_apache_licence_text_ships_with_the_iea_3_4_mw():
    text = data_path("turbines/LICENSE-Apache-2.0.txt").read_text()
    assert "Apache License" in text and "Version 2.0" in text


def test_nrel_5mw_is_the_historic_turbine_and_its_file_has_the_same_curves():
    t = library_turbine("nrel_5mw")
    ref = nrel5mw()
    np.testing.assert_array_equal(t.power, ref.power)
    assert t.pitch_table is not None
    from_file = load_turbine(str(library_file("nrel_5mw")))
    np.testing.assert_allclose(from_file.power, ref.power, rtol=1e-12)
    np.testing.assert_allclose(from_file.ct, ref.ct, rtol=1e-12)
    np.testing.assert_array_equal(from_file.wind_speed, ref.wind_speed)


FLORIS_NAMES = {"nrel_5mw": "nrel_5MW", "iea_10mw": "iea_10MW", "iea_15mw": "iea_15MW",
                "iea_22mw": "iea_22MW"}


@pytest.mark.parametrize("name", sorted(FLORIS_NAMES))
def test_floris_turbines_equal_floris_4_7s_library_files(name):
    floris = pytest.importorskip("floris")
    src = Path(floris.__file__).parent / "turbine_library" / f"{FLORIS_NAMES[name]}.yaml"
    ref = yaml.safe_load(src.read_text())
    table = ref["power_thrust_table"]
    t = load_turbine(str(library_file(name)))
    np.testing.assert_array_equal(t.wind_speed, table["wind_speed"])
    np.testing.assert_allclose(t.power, np.array(table["power"]) * 1e3, rtol=1e-14)
    np.testing.assert_array_equal(t.ct, table["thrust_coefficient"])
    assert (t.rotor_diameter, t.hub_height) == (ref["rotor_diameter"], ref["hub_height"])
    assert table["ref_air_density"] == t.ref_air_density
    assert table["cosine_loss_exponent_yaw"] == t.cosine_loss_exponent


def test_dtu_10mw_has_the_reports_table():
    t = library_turbine("dtu_10mw")
    np.testing.assert_array_equal(t.wind_speed, np.arange(4.0, 26.0))
    assert t.power[t.wind_speed == 8.0] == pytest.approx(3730.7e3)
    assert t.ct[t.wind_speed == 12.0] == pytest.approx(0.577)


@pytest.mark.parametrize("spelling", ["iea_15MW", "IEA_15MW", " iea_15mw "])
def test_names_are_case_insensitive(spelling):
    assert library_turbine(spelling).rotor_diameter == 242.24


def test_aliases():
    assert library_turbine("nrel5mw").name == nrel5mw().name
    assert library_turbine("DTU10MW").rotor_diameter == 178.3


def test_an_unknown_name_is_a_config_error_listing_the_library():
    with pytest.raises(ConfigError, match="iea_15mw") as err:
        library_turbine("iea_16mw")
    assert err.value.field == "turbine"
    with pytest.raises(ConfigError, match="windIO turbine file"):
        load_turbine("no_such_turbine")


def test_load_turbine_reads_a_path_relative_to_the_naming_file(tmp_path):
    text = library_file("iea_10mw").read_text()
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "mine.yaml").write_text(text.replace("name: iea_10MW", "name: mine"))
    t = load_turbine("sub/mine.yaml", where=tmp_path / "case.yaml")
    assert t.name == "mine" and t.rotor_diameter == 198.0
    assert load_turbine(t) is t


def case_with(turbine) -> dict:
    return {"farm": {"x": [0.0, 1500.0], "y": [0.0, 0.0]}, "turbine": turbine}


@pytest.mark.parametrize("spec", ["iea_15mw", {"type": "iea_15mw"}, {"type": "IEA_15MW"}])
def test_a_case_names_a_library_turbine(spec):
    assert load_case(case_with(spec)).farm.turbine.rotor_diameter == 242.24


def test_a_case_overrides_a_library_turbines_hub_height():
    case = load_case(case_with({"type": "iea_3.4mw", "hub_height": 130}))
    assert case.farm.turbine.hub_height == 130.0
    assert case.farm.turbine.rotor_diameter == 130.0


def test_a_case_names_a_windio_file_relative_to_itself(tmp_path):
    (tmp_path / "t.yaml").write_text(library_file("dtu_10mw").read_text())
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(case_with("t.yaml")))
    assert load_case(path).farm.turbine.rotor_diameter == 178.3


@pytest.mark.parametrize("spec, field", [
    ({"type": "iea_16mw"}, "turbine.type"),
    ({"type": "iea_15mw", "tilt": 6}, "turbine"),
    (42, "turbine"),
])
def test_bad_case_turbines_are_config_errors(spec, field):
    with pytest.raises(ConfigError) as err:
        load_case(case_with(spec))
    assert err.value.field == field


def test_the_command_line_takes_a_library_name(capsys):
    assert main(["evaluate", "--x", "0,1200", "--y", "0,0", "--turbine", "iea_22mw"]) == 0
    out = capsys.readouterr().out
    assert "farm power" in out
    rated = float(out.split("farm power")[1].split()[0])
    assert 0.0 < rated < 2 * 22.0


def test_the_command_line_keeps_a_cases_turbine_unless_told(capsys):
    assert main(["evaluate", "--case", "acc2019"]) == 0
    default = capsys.readouterr().out
    assert main(["evaluate", "--case", "acc2019", "--turbine", "iea_3.4mw"]) == 0
    assert capsys.readouterr().out != default
