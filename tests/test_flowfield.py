"""Flow sampling agrees with the solver and returns labelled xarray objects."""

import json

import numpy as np
import pytest

from robustwf.cli import main
from robustwf.errors import InputError
from robustwf.farm import Farm
from robustwf.flowfield import cross_slices, hub_plane, sample_points
from robustwf.solver import Controls, Inflow, RotorGrid, evaluate
from robustwf.turbine import nrel5mw

T = nrel5mw()
D = T.rotor_diameter


@pytest.mark.parametrize("wd", [270.0, 0.0, 123.0])
def test_points_at_the_rotor_reproduce_the_solver_rotor_speed(wd):
    """bastankhah2016 keeps one TI per rotor, so sampling at a rotor's points is exact."""
    theta = np.deg2rad(wd - 270.0)
    ex, ey = np.array([np.cos(theta), -np.sin(theta)]), np.array([np.sin(theta), np.cos(theta)])
    along = np.array([0.0, 5 * D, 10 * D])[:, None] * ex
    pos = along + np.array([0.0, 0.3 * D, -0.2 * D])[:, None] * ey
    farm = Farm(pos[:, 0], pos[:, 1], T)
    inflow = Inflow(8.0, wd, 0.07)
    controls = Controls([15.0, -10.0, 0.0])
    grid = RotorGrid(3, 0.5)
    res = evaluate(farm, inflow, controls, "bastankhah2016", grid)
    dy, dz = grid.offsets(D)
    for j in (1, 2):
        px = farm.x[j] + dy * ey[0]
        py = farm.y[j] + dy * ey[1]
        u = sample_points(farm, px, py, T.hub_height + dz, inflow, controls, "bastankhah2016")
        np.testing.assert_allclose(np.cbrt(np.mean(u[0] ** 3)), res.rotor_speed[0, j], rtol=1e-12)


def test_hub_plane_is_labelled_and_shows_the_wake():
    farm = Farm([0.0], [0.0], T)
    plane = hub_plane(farm, Inflow(8.0, 270.0, 0.06), resolution=(60, 30), model="floris-gauss")
    assert plane.dims == ("scenario", "y", "x")
    assert plane.attrs["units"] == "m/s" and plane["x"].attrs["units"] == "m"
    behind = plane.isel(scenario=0).sel(x=5 * D, y=0.0, method="nearest")
    ahead = plane.isel(scenario=0).sel(x=-2 * D, y=0.0, method="nearest")
    assert float(behind) < 0.8 * 8.0 < float(ahead) + 1e-9


@pytest.mark.parametrize("model", ["bastankhah2016", "floris-gauss"])
def test_slices_follow_the_yaw_deflection_towards_minus_y(model):
    farm = Farm([0.0], [0.0], T)
    cs = cross_slices(farm, 0, y_over_d=np.linspace(-1.5, 1.5, 301), z=[T.hub_height],
                      inflow=Inflow(8.0, 270.0, 0.06), controls=Controls([20.0]), model=model)
    assert cs.dims == ("scenario", "x_D", "y_D", "z")
    centre = cs.isel(scenario=0, z=0).idxmin("y_D").values
    assert np.all(centre < 0) and np.all(np.diff(centre) < 0)


def test_bad_points_raise():
    with pytest.raises(InputError) as err:
        sample_points(Farm([0.0], [0.0], T), [0.0], [0.0], [-5.0])
    assert err.value.field == "z"


def test_cli_evaluate_json(capsys):
    assert main(["evaluate", "--x", "0,630,1260", "--y", "0,0,0", "--model", "floris-gauss",
                 "--ti", "0.1", "--wind-speed", "8", "--yaw", "5,0,0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"turbine_power_W", "turbine_velocity_m_s", "turbine_ti", "turbine_ct",
                        "farm_power_W"}
    assert out["farm_power_W"] == pytest.approx(sum(out["turbine_power_W"]))
    direct = evaluate(Farm([0, 630, 1260], [0, 0, 0], T), Inflow(8.0, 270.0, 0.1),
                      Controls([5.0, 0.0, 0.0]), "floris-gauss")
    np.testing.assert_allclose(out["turbine_power_W"], direct.power[0])


def test_cli_evaluate_bad_input_is_a_clear_error(capsys):
    assert main(["evaluate", "--case", "acc2019", "--yaw", "1,2"]) == 2
    assert "--yaw" in capsys.readouterr().err
