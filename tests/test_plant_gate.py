"""The plant gate (issue 15, item 3): the emulator's time-averaged powers beside the SOWFA LES.

The gate quantities of the dynamic plant scatter strongly from seed to seed (one 600-s window
holds about one sample of the plant's slow direction wander, and setting A's gain swings by tens
of points over a few degrees; ``studies/plant_gate.py`` prints the many-seed table with its
confidence intervals). The test therefore checks the many-seed limit, the emulator's steady model
averaged over its stationary direction law, against the tolerances, and checks that the dynamic
plant's time means are that steady model (with the inflow held still, where no seed scatter is).
"""

from dataclasses import replace

import numpy as np
import pytest

from robustwf.cases import load_case
from robustwf.datafiles import les_powers
from robustwf.errors import ConfigError, InputError
from robustwf.plant.base import RunSettings
from robustwf.plant.emulator import EmulatorPhysics, rotor_grid_from_spec
from robustwf.plant.gate import (
    GATE_TOLERANCES,
    GateRow,
    expected_powers,
    expected_row,
    hold_setting,
    les_row,
    markdown_table,
    seed_spread,
)
from robustwf.plant.registry import plant_settings_from_case
from robustwf.wake.rotor_grids import CubatureGrid, PolarGrid, RotorGrid


@pytest.fixture(scope="module")
def farm():
    return load_case("acc2019").farm


def test_les_row_is_the_files_row_sums():
    row = les_row()
    assert row.greedy_MW == pytest.approx(9.4382)
    assert row.p2_p1 == pytest.approx((681100 + 603300 + 713600) / (1994700 + 1857100 + 1605100))
    assert row.p3_p1 == pytest.approx(0.3634, abs=1e-4)
    assert row.gain_pct == pytest.approx(100 * (10.3201 / 9.4382 - 1))
    assert les_powers()["yawA"].yaw_deg[3] == -25.09  # FLORIS's (= robustwf's) sign


def test_a_row_outside_a_tolerance_fails_and_inside_passes():
    ref = les_row()
    assert ref.passes(ref)
    inside = replace(ref, greedy_MW=ref.greedy_MW * 1.04, p3_p1=ref.p3_p1 - 0.04,
                     gain_pct=ref.gain_pct + 1.9)
    assert inside.passes(ref)
    for field, value in (("greedy_MW", ref.greedy_MW * 0.94), ("p2_p1", ref.p2_p1 + 0.06),
                         ("gain_pct", ref.gain_pct - 2.1)):
        assert not replace(ref, **{field: value}).passes(ref), field
    assert "fail" in markdown_table([ref, replace(ref, plant="x", p2_p1=0.5)])


def test_emulators_expected_powers_pass_the_gate(farm):
    ref, row = les_row(), expected_row(farm)
    misses = row.misses(ref)
    assert all(abs(misses[k]) <= GATE_TOLERANCES[k] for k in misses), misses
    # the front row's yaw loss in setting A is the LES's within 0.02 (pP fitted)
    assert abs(row.front_ratio - ref.front_ratio) < 0.02


def test_the_old_plant_fails_the_gate(farm):
    # the emulator before issue 15: floris-gauss, FLORIS's set, a 5 x 5 square over +-R
    old = EmulatorPhysics(model="floris-gauss", params="floris_v4",
                          rotor_grid="square5r1.0+outside", cosine_loss_exponent=None)
    row = expected_row(farm, RunSettings(shear_exponent=0.12), old)
    assert not row.passes(les_row())
    assert row.gain_pct < 2.0  # a yawed wake hardly changes a rotor half in free stream


def test_dynamic_plant_time_means_are_its_steady_model(farm):
    still = RunSettings(speed_std=0.0, direction_std=0.0, rotor_turbulence=0.0,
                        speed_heterogeneity=0.0, direction_heterogeneity=0.0)
    les = les_powers()
    for setting in ("greedy", "yawA"):
        dynamic = hold_setting(farm, les[setting].yaw_deg, run=still, seeds=(0,), hold_s=600.0,
                               average_s=300.0)
        steady = expected_powers(farm, les[setting].yaw_deg, still)
        np.testing.assert_allclose(dynamic, steady, rtol=1e-9, err_msg=setting)


def test_seed_spread_is_the_95_percent_half_width():
    rows = [GateRow("s", g, 0.3, 0.3, 10.0 + g, 0.8) for g in (9.0, 9.2, 9.4)]
    half = seed_spread(rows)
    assert half["greedy_MW"] == pytest.approx(1.96 * 0.2 / np.sqrt(3))
    assert half["p2_p1"] == 0.0
    with pytest.raises(InputError):
        seed_spread(rows[:1])


def test_plant_physics_defaults_are_the_fitted_disc_averaged_gch():
    ph = EmulatorPhysics()
    assert (ph.model, ph.params, ph.rotor_grid) == ("floris-gch", "sowfa_acc2019", "cubature3")
    assert RunSettings().shear_exponent == pytest.approx(1.0 / np.log(90.0 / 0.0002))
    assert ph.convection_factor == 0.7


def test_rotor_grid_specs_and_points_outside_the_disc_only_when_asked():
    assert rotor_grid_from_spec("cubature3") == CubatureGrid(3)
    assert rotor_grid_from_spec("polar3x8") == PolarGrid(3, 8)
    assert rotor_grid_from_spec("square3") == RotorGrid(3, 0.5)
    assert rotor_grid_from_spec("square5r1.0+outside") == RotorGrid(5, 1.0,
                                                                    allow_outside_disc=True)
    for bad in ("square5r1.0", "grid9", "cubature11", 5):
        with pytest.raises(InputError) as err:
            EmulatorPhysics(rotor_grid=bad)
        assert err.value.field == "rotor_grid"


def test_retired_plant_keys_are_refused_naming_the_replacement():
    with pytest.raises(ConfigError) as err:
        plant_settings_from_case({"plant": {"rotor_points": 5}}, "emulator")
    assert err.value.field == "case.plant.rotor_points"
    assert "rotor_grid" in str(err.value)
    _, physics = plant_settings_from_case({"plant": {"rotor_grid": "polar2x6"}}, "emulator")
    assert physics.rotor_grid == "polar2x6"
