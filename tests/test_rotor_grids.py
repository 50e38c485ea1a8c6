"""Rotor grids with area weights: geometry, refusal of points off the disc, and FLORIS 4.7's
``turbine_cubature_grid`` as the oracle of :class:`CubatureGrid` (``floris-gauss``)."""

from __future__ import annotations

import numpy as np
import pytest

from robustwf.errors import InputError
from robustwf.farm import Farm
from robustwf.solver import Controls, CubatureGrid, Inflow, PolarGrid, RotorGrid, evaluate
from robustwf.turbine import nrel5mw

D = 125.88  # FLORIS's NREL 5-MW rotor diameter [m]


# --- geometry --------------------------------------------------------------------------------

@pytest.mark.parametrize("grid", [CubatureGrid(n) for n in range(2, 11)]
                         + [PolarGrid(r, a) for r, a in ((1, 2), (3, 8), (5, 12))])
def test_points_lie_on_the_disc_and_weights_are_areas(grid):
    dy, dz = grid.offsets(D)
    assert dy.shape == dz.shape == (grid.n_points,)
    assert np.all(np.hypot(dy, dz) < D / 2)
    w_ct, cubic, w_pw = grid.averaging()
    assert cubic
    assert w_ct.shape == w_pw.shape == (grid.n_points,)
    w = w_pw / w_pw.sum()
    # exact for polynomials in r**2 of low degree: mean of (r/R)**2 over the disc is 1/2
    np.testing.assert_allclose(np.sum(w * (dy**2 + dz**2)) / (D / 2) ** 2, 0.5, rtol=1e-12)
    # and odd moments vanish
    np.testing.assert_allclose([np.sum(w * dy), np.sum(w * dz)], 0.0, atol=1e-9 * D)


def test_cubature_grid_is_floris_turbine_cubature_grid():
    grid_mod = pytest.importorskip("floris.core.grid")
    for n in range(1, 11):
        c = grid_mod.TurbineCubatureGrid.get_cubature_coefficients(n)
        dy, dz = CubatureGrid(n).offsets(D)
        np.testing.assert_array_equal(dy, np.kron(c["r"], c["q"]) * D / 2)
        np.testing.assert_array_equal(dz, np.kron(c["r"], c["t"]) * D / 2)
        ref_w = (np.kron(c["A"], np.ones((1, n))) * c["B"] / np.pi).ravel()
        np.testing.assert_allclose(CubatureGrid(n).area_weights(), ref_w, rtol=1e-15)


def test_cubature_three_is_a_ring_of_six_and_the_hub():
    dy, dz = CubatureGrid(3).offsets(2.0)
    r = np.hypot(dy, dz)
    w = CubatureGrid(3).area_weights()
    ring = r > 0.5
    np.testing.assert_allclose(r[ring], np.sqrt(2.0 / 3.0), rtol=1e-15)
    assert ring.sum() == 6
    np.testing.assert_allclose([w[ring].sum(), w[~ring].sum()], [0.75, 0.25], rtol=1e-15)


def test_polar_rings_are_equal_area():
    dy, dz = PolarGrid(4, 6).offsets(2.0)
    radii = np.unique(np.round(np.hypot(dy, dz), 12))
    np.testing.assert_allclose(radii**2, (np.arange(4) + 0.5) / 4, rtol=1e-10)


# --- square grids off the disc -------------------------------------------------------------------

@pytest.mark.parametrize("n, ratio", [(5, 1.0), (3, 0.75), (2, 0.71)])
def test_square_grid_outside_the_disc_is_refused(n, ratio):
    with pytest.raises(InputError) as err:
        RotorGrid(n, ratio)
    assert err.value.field == "rotor_grid.radius_ratio"
    assert "allow_outside_disc" in str(err.value)


def test_square_grid_outside_the_disc_when_asked_for():
    dy, dz = RotorGrid(5, 1.0, allow_outside_disc=True).offsets(2.0)
    assert np.sum(np.hypot(dy, dz) > 1.0 + 1e-12) == 12


@pytest.mark.parametrize("n, ratio", [(1, 1.0), (3, 0.5), (9, 1 / np.sqrt(2.0))])
def test_square_grid_on_the_disc_is_accepted(n, ratio):
    dy, dz = RotorGrid(n, ratio).offsets(2.0)
    assert np.all(np.hypot(dy, dz) <= 1.0 + 1e-12)


@pytest.mark.parametrize("kwargs, field", [
    (dict(n=0), "rotor_grid.n"), (dict(n=11), "rotor_grid.n"),
    (dict(n=3, average="mean"), "rotor_grid.average"),
])
def test_cubature_grid_refuses_bad_settings(kwargs, field):
    with pytest.raises(InputError) as err:
        CubatureGrid(**kwargs)
    assert err.value.field == field


def test_polar_grid_refuses_bad_settings():
    with pytest.raises(InputError) as err:
        PolarGrid(0, 4)
    assert err.value.field == "rotor_grid.rings"


# --- averaging ----------------------------------------------------------------------------------

FARM = Farm([0.0, 630.0, 1260.0], [0.0, 0.0, 0.0], nrel5mw())


def test_area_average_is_the_weighted_cubic_mean_and_floris_keeps_thrust_speed():
    inflow, controls = Inflow(8.0, 270.0, 0.06), Controls([[25.0, 10.0, 0.0]])
    area = evaluate(FARM, inflow, controls, "floris-gauss", CubatureGrid(3))
    flor = evaluate(FARM, inflow, controls, "floris-gauss", CubatureGrid(3, average="floris"))
    assert area.extra == {}
    assert set(flor.extra) == {"thrust_speed"}
    # unwaked first turbine in shear: the two averages differ, and so do the powers
    assert flor.extra["thrust_speed"][0, 0] < flor.rotor_speed[0, 0]
    assert abs(area.power[0, 1] - flor.power[0, 1]) > 1e3
    # the free-stream rotor by hand: shear 0.12 about the hub height
    _, dz = CubatureGrid(3).offsets(FARM.turbine.rotor_diameter)
    u = 8.0 * ((FARM.turbine.hub_height + dz) / FARM.turbine.hub_height) ** 0.12
    w = CubatureGrid(3).area_weights()
    np.testing.assert_allclose(area.rotor_speed[0, 0], np.cbrt(np.sum(w * u**3)), rtol=1e-14)
    np.testing.assert_allclose(flor.rotor_speed[0, 0], np.cbrt(np.mean(u**3)), rtol=1e-14)
    np.testing.assert_allclose(flor.extra["thrust_speed"][0, 0], np.sum(w * u), rtol=1e-14)


def test_uniform_inflow_gives_the_same_speed_on_every_grid():
    farm = Farm([0.0], [0.0], nrel5mw())
    speeds = [evaluate(farm, Inflow(9.0, shear_exponent=0.0), rotor_grid=g).rotor_speed[0, 0]
              for g in (RotorGrid(3), CubatureGrid(4), CubatureGrid(5, "floris"), PolarGrid(3, 5))]
    np.testing.assert_allclose(speeds, 9.0, rtol=1e-14)


# --- FLORIS 4.7 turbine_cubature_grid as the oracle -------------------------------------------

def floris_gauss_cubature(n: int):
    floris = pytest.importorskip("floris")
    d = floris.FlorisModel("defaults").core.as_dict()
    d["wake"]["model_strings"] = {"velocity_model": "gauss", "deflection_model": "gauss",
                                  "turbulence_model": "crespo_hernandez",
                                  "combination_model": "sosfs"}
    for key in ("enable_secondary_steering", "enable_yaw_added_recovery",
                "enable_transverse_velocities", "enable_active_wake_mixing"):
        d["wake"][key] = False
    d["solver"] = {"type": "turbine_cubature_grid", "turbine_grid_points": n}
    return floris.FlorisModel(d)


@pytest.mark.parametrize("n, seed", [(3, s) for s in range(8)] + [(2, 8), (4, 9), (5, 10),
                                                                 (7, 11), (10, 12)])
def test_powers_equal_floris_turbine_cubature_grid(n, seed, random_farm_case):
    c = random_farm_case(seed)
    fm = floris_gauss_cubature(n)
    fm.set(layout_x=c["x"], layout_y=c["y"], wind_speeds=c["ws"], wind_directions=c["wd"],
           turbulence_intensities=c["ti"], yaw_angles=c["yaw"])
    fm.run()
    ours = evaluate(Farm(c["x"], c["y"], nrel5mw()), Inflow(c["ws"], c["wd"], c["ti"]),
                    Controls(c["yaw"]), "floris-gauss", CubatureGrid(n, average="floris"))
    ref_power = fm.get_turbine_powers()
    assert np.any(ref_power < 0.95 * ref_power.max(axis=1, keepdims=True))  # waked somewhere
    np.testing.assert_allclose(ours.power, ref_power, rtol=1e-4, atol=1.0)
    for ours_v, ref_v in ((ours.extra["thrust_speed"], fm.turbine_average_velocities),
                          (ours.thrust_coefficient, fm.get_turbine_thrust_coefficients()),
                          (ours.axial_induction, fm.get_turbine_ais()),
                          (ours.turbulence_intensity, fm.get_turbine_TIs())):
        np.testing.assert_allclose(ours_v, ref_v, rtol=1e-6, atol=1e-12)
