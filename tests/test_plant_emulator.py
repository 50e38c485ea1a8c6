"""The plant emulator: reproducibility, yaw actuator, wake delay, SOWFA-style outputs."""

import numpy as np
import pytest

from robustwf.errors import InputError
from robustwf.farm import Farm
from robustwf.plant.emulator import EmulatorSettings, InflowRealisation, PlantEmulator
from robustwf.turbine import nrel5mw

QUIET = dict(speed_std=0.0, direction_std=0.0, rotor_turbulence=0.0, speed_heterogeneity=0.0,
             direction_heterogeneity=0.0, power_noise=0.0)


def _row(spacing_d=5.0, n=3):
    t = nrel5mw()
    return Farm(np.arange(n) * spacing_d * t.rotor_diameter, np.zeros(n), t)


def test_same_seed_same_inflow_and_other_seed_differs():
    s = EmulatorSettings(duration_s=50.0, seed=3)
    a = InflowRealisation.generate(s, 3)
    b = InflowRealisation.generate(s, 3)
    c = InflowRealisation.generate(EmulatorSettings(duration_s=50.0, seed=4), 3)
    np.testing.assert_array_equal(a.wind_speed, b.wind_speed)
    np.testing.assert_array_equal(a.rotor_factor_kt, b.rotor_factor_kt)
    assert not np.allclose(a.wind_speed, c.wind_speed)


def test_a_shorter_run_is_the_start_of_a_longer_one():
    short = InflowRealisation.generate(EmulatorSettings(duration_s=600.0, seed=3), 9, n_extra=40)
    long = InflowRealisation.generate(EmulatorSettings(duration_s=2000.0, seed=3), 9, n_extra=40)
    n = short.time_s.size
    np.testing.assert_array_equal(long.time_s[:n], short.time_s)
    for name in ("wind_speed", "wind_direction", "rotor_factor_kt"):
        np.testing.assert_array_equal(getattr(long, name)[:n], getattr(short, name))
    np.testing.assert_array_equal(long.speed_factor_t, short.speed_factor_t)
    np.testing.assert_array_equal(long.direction_offset_t, short.direction_offset_t)


def test_ou_statistics_match_settings():
    s = EmulatorSettings(duration_s=200000.0, dt_s=5.0, direction_std=2.0, direction_tau_s=300.0,
                         seed=1)
    r = InflowRealisation.generate(s, 1)
    # 40000 samples with correlation time 60 steps: the sample std is within ~5 % of 2 deg
    assert abs(np.std(r.wind_direction) - 2.0) < 0.2
    assert abs(np.mean(r.wind_direction) - 270.0) < 0.3


def test_yaw_actuator_moves_at_the_rate_limit():
    plant = PlantEmulator(_row(), EmulatorSettings(duration_s=60.0, yaw_rate_deg_s=1.0, **QUIET))
    plant.apply(np.full(3, 250.0), np.zeros(3))  # heading 250: yaw +20 in wind from 270
    yaws = [plant.step()["yaw_deg"][0] for _ in range(10)]
    np.testing.assert_allclose(np.diff(yaws), 0.5)  # 1 deg/s x 0.5 s per step


def test_wake_change_reaches_downstream_after_the_convection_delay():
    s = EmulatorSettings(duration_s=400.0, yaw_rate_deg_s=100.0, **QUIET)
    plant = PlantEmulator(_row(n=2), s)
    before = plant.step()["true_power_W"]
    plant.apply(np.array([245.0, 270.0]), np.zeros(2))  # yaw the upstream turbine by 25 deg
    rows = [plant.step() for _ in range(400)]
    p1 = np.array([r["true_power_W"][1] for r in rows])
    p0 = np.array([r["true_power_W"][0] for r in rows])
    delay_s = 5 * nrel5mw().rotor_diameter / (0.7 * 8.0)
    k_delay = int(round(delay_s / s.dt_s))
    assert p0[2] < before[0]  # the yawed turbine loses power at once
    np.testing.assert_allclose(p1[: k_delay - 2], before[1], rtol=1e-12)  # wake not yet there
    assert p1[k_delay + 2] > before[1] * 1.05  # the deflected wake has arrived


def test_reported_torque_and_thrust_are_divided_by_air_density():
    s = EmulatorSettings(duration_s=10.0, air_density=1.225, **QUIET)
    plant = PlantEmulator(_row(n=1), s)
    m = plant.step()
    t = nrel5mw()
    u = m["rotor_speed"][0]
    omega = min(7.55 * u / (t.rotor_diameter / 2), 12.1 * 2 * np.pi / 60)
    np.testing.assert_allclose(m["torque_per_rho"][0] * 1.225 * omega * 0.944, m["true_power_W"][0])
    assert 1e5 < m["thrust_per_rho"][0] * 1.225 < 1e6  # a few hundred kN at 8 m/s


def test_bad_settings_name_the_field():
    with pytest.raises(InputError) as err:
        EmulatorSettings(dt_s=-1.0)
    assert err.value.field == "emulator.dt_s"


def test_emulator_settings_split_into_run_settings_and_physics_and_join_back():
    from robustwf.plant.base import RunSettings
    from robustwf.plant.emulator import EmulatorPhysics

    s = EmulatorSettings(duration_s=30.0, seed=4, model="bastankhah2016", convection_factor=0.8)
    run, physics = s.split()
    assert type(run) is RunSettings and run.seed == 4 and run.duration_s == 30.0
    assert physics == EmulatorPhysics(convection_factor=0.8, model="bastankhah2016")
    assert EmulatorSettings.join(run, physics) == s
    with pytest.raises(InputError) as err:
        EmulatorSettings(convection_factor=0.0)
    assert err.value.field == "emulator.convection_factor"


def test_flat_settings_and_run_settings_with_physics_give_the_same_plant():
    s = EmulatorSettings(duration_s=20.0, seed=8, rotor_grid="cubature5", convection_factor=0.9)
    run, physics = s.split()
    a, b = PlantEmulator(_row(), s), PlantEmulator(_row(), run, physics)
    c = PlantEmulator(_row(), run)  # default physics: cubature of order 3
    for _ in range(5):
        ma, mb, mc = a.step(), b.step(), c.step()
    np.testing.assert_array_equal(ma["true_power_W"], mb["true_power_W"])
    assert not np.array_equal(ma["true_power_W"], mc["true_power_W"])
    assert a.time_series_attrs() == b.time_series_attrs()
    assert a.time_series_attrs()["emulator_rotor_grid"] == "cubature5"


@pytest.mark.parametrize("heading, pitch, field", [
    ([270.0, np.nan, 270.0], [0.0, 0.0, 0.0], "heading_deg"),
    ([270.0, 270.0, 270.0], [0.0, 91.0, 0.0], "pitch_deg"),
    ([270.0, 270.0, 270.0], [0.0, np.nan, 0.0], "pitch_deg"),
])
def test_set_points_the_steps_cannot_solve_are_refused_when_applied(heading, pitch, field):
    plant = PlantEmulator(Farm([0.0, 630.0, 1260.0], [0.0, 0.0, 0.0], nrel5mw()),
                          EmulatorSettings(duration_s=10.0))
    with pytest.raises(InputError) as err:
        plant.apply(np.array(heading), np.array(pitch))
    assert err.value.field == field
    assert np.isfinite(plant.step()["power_W"]).all()  # the previous set-points still hold
