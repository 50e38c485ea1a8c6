"""FLORIS 4.7's Gauss-Curl hybrid as the oracle of ``model="floris-gch"``.

FLORIS runs its shipped defaults (``floris/default_inputs.yaml``: GCH, NREL 5-MW, shear 0.12,
hub-height reference, Crespo-Hernandez constant 0.5), on its ``turbine_grid`` (3 x 3 within +-D/4,
robustwf's default :class:`RotorGrid`) or its ``turbine_cubature_grid`` (robustwf's
``CubatureGrid(n, average="floris")``). Tolerances as in test_floris_oracle.py: turbine power
1e-4 relative (+ 1 W), the states upstream of the power curve 1e-6. The fixed references (FLORIS's
own regression baselines and the case of /work/notes/gch_spec.md section 7.1) need no FLORIS.
"""

from __future__ import annotations

import numpy as np
import pytest

from robustwf.farm import Farm
from robustwf.solver import Controls, CubatureGrid, Inflow, RotorGrid, evaluate
from robustwf.turbine import nrel5mw
from robustwf.wake.registry import get_formulation

GCH = get_formulation("floris-gch")
D = 125.88
POWER_RTOL, POWER_ATOL, STATE_RTOL = 1e-4, 1.0, 1e-6


# --- fixed references --------------------------------------------------------------------------

def reference_case(grid):
    farm = Farm([0.0, 5 * 126.0, 10 * 126.0], [0.0, 0.0, 0.0], nrel5mw())
    return evaluate(farm, Inflow(8.0, 270.0, 0.06), Controls([[25.0, 10.0, 0.0]]), "floris-gch",
                    grid)


def test_reference_case_on_the_cubature_grid():
    r = reference_case(CubatureGrid(3, average="floris"))
    np.testing.assert_allclose(r.power[0], [1453189.3510889632, 907328.7420910511,
                                            859981.5851775247], rtol=1e-9)
    np.testing.assert_allclose(r.extra["thrust_speed"][0], [7.941584532, 6.3894852794,
                                                            6.2471576313], rtol=1e-9)
    np.testing.assert_allclose(r.rotor_speed[0], [7.9630100361, 6.4390224271, 6.27223259],
                               rtol=1e-9)
    np.testing.assert_allclose(r.thrust_coefficient[0], [0.7134274422, 0.8303272367,
                                                         0.8496091929], rtol=1e-9)
    np.testing.assert_allclose(r.axial_induction[0], [0.2237168778, 0.290944517, 0.3060987319],
                               rtol=1e-8)
    np.testing.assert_allclose(r.turbulence_intensity[0], [0.0735090394, 0.1092619202,
                                                           0.1127285356], rtol=1e-8)
    # the intermediate values of the secondary steering and the mixing
    np.testing.assert_allclose(r.extra["effective_yaw"][0], [25.000156, 21.16388321,
                                                             14.06186038], rtol=1e-7)
    np.testing.assert_allclose(r.extra["deflection_ti"][0], [0.06, 0.0907136, 0.1031888],
                               rtol=1e-6)


def test_reference_case_on_the_turbine_grid():
    r = reference_case(RotorGrid(3))
    np.testing.assert_allclose(r.power[0], [1458955.275076641, 882042.7913431326,
                                            846936.8623834274], rtol=1e-9)
    np.testing.assert_allclose(r.rotor_speed[0], [7.9736858134, 6.3822378277, 6.2432177811],
                               rtol=1e-9)
    np.testing.assert_allclose(r.turbulence_intensity[0], [0.0764234352, 0.1135513486,
                                                           0.1147617146], rtol=1e-8)


# FLORIS-v4 tests/reg_tests/gauss_regression_test.py at 8 m/s: (rotor speed, power) per turbine
REGRESSION = {
    ("on", "off", 3): [(7.9736858, 1741508.672), (5.9521559, 721623.954),
                       (6.0187788, 746031.689)],
    ("off", "on", 3): [(7.9736858, 1741508.672), (5.9689332, 727222.354),
                       (6.0305406, 751319.650)],
    ("on", "on", 10): [(7.9736858, 1741508.672), (5.9689340, 727222.605),
                       (6.0360908, 753814.963)],
}
GCH_10_DOWNSTREAM = [6.1227167, 6.1410254, 6.1432541, 6.1442434, 6.1453974, 6.1465880,
                     6.1477750]


@pytest.mark.parametrize("steering, recovery, n_t", list(REGRESSION))
def test_floris_regression_baselines(steering, recovery, n_t):
    model = GCH.variant(secondary_steering=steering, yaw_added_recovery=recovery)
    from robustwf.wake.models import FormulationModel

    farm = Farm(np.arange(n_t) * 5 * 126.0, np.zeros(n_t), nrel5mw())
    yaw = np.zeros(n_t)
    yaw[0] = 5.0
    r = evaluate(farm, Inflow(8.0, 270.0, 0.1, reference_height=90.0), Controls(yaw),
                 FormulationModel(model), RotorGrid(3))
    u, p = np.array(REGRESSION[(steering, recovery, n_t)]).T
    np.testing.assert_allclose(r.rotor_speed[0, :3], u, rtol=2e-8)
    np.testing.assert_allclose(r.power[0, :3], p, rtol=2e-9)
    if n_t == 10:
        np.testing.assert_allclose(r.rotor_speed[0, 3:], GCH_10_DOWNSTREAM, rtol=2e-8)


# --- FLORIS 4.7 live --------------------------------------------------------------------------

def floris_gch(grid: str = "turbine_grid", n: int = 3, steering=True, recovery=True):
    floris = pytest.importorskip("floris")
    d = floris.FlorisModel("defaults").core.as_dict()
    d["logging"]["console"]["enable"] = False
    d["solver"] = {"type": grid, "turbine_grid_points": n}
    d["wake"]["enable_secondary_steering"] = steering
    d["wake"]["enable_yaw_added_recovery"] = recovery
    assert d["wake"]["enable_transverse_velocities"]
    return floris.FlorisModel(d)


def compare(fm, c, grid, model="floris-gch"):
    fm.set(layout_x=c["x"], layout_y=c["y"], wind_speeds=c["ws"], wind_directions=c["wd"],
           turbulence_intensities=c["ti"], yaw_angles=c["yaw"])
    fm.run()
    ours = evaluate(Farm(c["x"], c["y"], nrel5mw()), Inflow(c["ws"], c["wd"], c["ti"]),
                    Controls(c["yaw"]), model, grid)
    np.testing.assert_allclose(ours.power, fm.get_turbine_powers(), rtol=POWER_RTOL,
                               atol=POWER_ATOL, err_msg="power")
    speed = ours.extra.get("thrust_speed", ours.rotor_speed)
    for name, a, b in (("rotor_speed", speed, fm.turbine_average_velocities),
                       ("thrust_coefficient", ours.thrust_coefficient,
                        fm.get_turbine_thrust_coefficients()),
                       ("axial_induction", ours.axial_induction, fm.get_turbine_ais()),
                       ("turbulence_intensity", ours.turbulence_intensity,
                        fm.get_turbine_TIs())):
        np.testing.assert_allclose(a, b, rtol=STATE_RTOL, atol=1e-12, err_msg=name)
    return ours


@pytest.mark.parametrize("seed", range(16))
def test_random_layouts_yaws_and_inflows_turbine_grid(seed, random_farm_case):
    compare(floris_gch(), random_farm_case(seed), RotorGrid(3))


@pytest.mark.parametrize("n, seed", [(3, 20), (3, 21), (3, 22), (3, 23), (2, 24), (4, 25),
                                     (5, 26)])
def test_random_layouts_yaws_and_inflows_cubature_grid(n, seed, random_farm_case):
    compare(floris_gch("turbine_cubature_grid", n), random_farm_case(seed),
            CubatureGrid(n, average="floris"))


@pytest.mark.parametrize("steering, recovery", [("off", "on"), ("on", "off")])
def test_options_are_floris_flags(steering, recovery, random_farm_case):
    from robustwf.wake.models import FormulationModel

    fm = floris_gch(steering=steering == "on", recovery=recovery == "on")
    model = FormulationModel(GCH.variant(secondary_steering=steering,
                                         yaw_added_recovery=recovery))
    for seed in (30, 31):
        compare(fm, random_farm_case(seed), RotorGrid(3), model)


def test_aligned_rows_and_side_by_side_turbines():
    """Rows along the wind at 0/90/180/270 deg: rotated x tie to rounding, and turbines side by
    side see each other's transverse field only where FLORIS's dx >= 0."""
    xs, ys = np.meshgrid(np.arange(4) * 5 * D, np.arange(3) * 3 * D)
    wd = np.arange(0.0, 360.0, 15.0)
    n = wd.size
    c = dict(x=xs.ravel(), y=ys.ravel(), ws=np.full(n, 8.0), wd=wd, ti=np.full(n, 0.06),
             yaw=np.tile(np.linspace(-20.0, 20.0, 12), (n, 1)))
    compare(floris_gch(), c, RotorGrid(3))


def test_gch_recovers_more_than_gauss_behind_a_yawed_rotor():
    """The GCH extras matter: behind a 25 deg yawed rotor the second turbine gains power over
    floris-gauss (secondary steering and yaw-added recovery)."""
    farm = Farm([0.0, 5 * D, 10 * D], [0.0, 0.0, 0.0], nrel5mw())
    args = (Inflow(8.0, 270.0, 0.06), Controls([[25.0, 0.0, 0.0]]))
    gch, gauss = evaluate(farm, *args, "floris-gch"), evaluate(farm, *args, "floris-gauss")
    assert gch.power[0, 1] > 1.01 * gauss.power[0, 1]
    assert gch.power[0, 0] == pytest.approx(gauss.power[0, 0], rel=1e-12)
