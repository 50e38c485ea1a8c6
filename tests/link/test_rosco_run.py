"""One plant, two wires: the plant emulator in closed loop over SOWFA's and ROSCO's wire.

Over real loopback sockets, the same seed and controller; ``--link rosco`` serves with
:class:`~robustwf.link.rosco_server.LockstepRoscoServer` (every call of a step answered when the
step is complete, offsets that turn each nacelle to the controller's absolute heading) and the
plant calls its turbines at the same time. What must agree, and how closely:

* **Set-points**: the controller computes them from the generator powers alone. SOWFA's wire
  prints a power with ``%g`` (6 significant digits, relative rounding <= 5e-6), ROSCO's with
  ``%.6e`` (7 digits, <= 5e-7); the replies are ``%.6f`` on both (10^-6 deg; ROSCO's pitch in
  rad, 10^-6 rad = 5.7e-5 deg). An estimate fitted to powers that differ by 5e-6 moves by about
  that much, so the tolerances are 1e-4 relative on the estimate and 1e-3 deg on the
  optimised yaw: 100 times what was measured (3e-6 deg), and a thousand times below what a
  wiring error (sign, column, frame, a lost step) gives, which is degrees.
* **Headings and powers**: the plant's physics does not see the wire, only the headings and
  pitch it is sent, at the same steps over both wires. With a steady 270 deg reading the
  ROSCO offsets are exact and the runs are equal bit for bit; with a noisy, heterogeneous
  direction the heading sent back is the turbine's reading (``NacHeading + NacVane``, each
  ``%.6e``: <= 1e-4 deg) minus the offset (``%.6f``), so headings agree to 1e-3 deg and powers
  to 1e-4 relative (``test_rosco_equivalence.py``).
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from link_helpers import WAIT_S

from robustwf.cases import load_case
from robustwf.cli import build_parser
from robustwf.closed_loop import run_closed_loop
from robustwf.control import ControllerSettings
from robustwf.conventions import heading_from_rosco, wind_direction_from_rosco
from robustwf.errors import ConfigError, InputError
from robustwf.link import HoldController, LinkServer, Setpoints, SowfaStandIn
from robustwf.link.rosco_protocol import ROSCO_MEASUREMENT_FIELDS
from robustwf.link.rosco_server import LockstepRoscoServer, RoscoServer
from robustwf.plant.base import RunSettings
from robustwf.plant.driver import sowfa_client
from robustwf.plant.registry import PLANTS
from robustwf.plant.wire_clients import RoscoWire, ValuesWire, rosco_client, rosco_measurements
from robustwf.plant.wires import WIRES, get_wire

ROW3 = {
    "name": "row3",
    "farm": {"x": [0.0, 632.0, 1264.0], "y": [0.0, 0.0, 0.0]},
    "turbine": {"type": "nrel5mw", "rotor_diameter": 126.4},
    "model": {"name": "bastankhah2016", "params": "paper"},
    "inflow": {"wind_speed": 8.0, "wind_direction": 270.0, "turbulence_intensity": 0.06,
               "shear_exponent": 0.0},
    "controller": {"control_period": 20.0, "first_update": 20.0, "estimation_window": 10.0,
                   "estimator_weights": [3, 2, 1]},
}

#: steady direction: the plant's direction reading is 270 deg at every turbine and step (no
#: reading error either: with it both wires carry the same readings, but in their own number
#: formats, and the ROSCO heading round trip through the reading rounds at 1e-7 — not bit for bit)
STEADY = {"seed": 6, "direction_std": 0.0, "direction_heterogeneity": 0.0,
          "direction_reading_std": 0.0}

ROOT = Path(__file__).resolve().parents[2]

COLUMN = {name: k for k, name in enumerate(ROSCO_MEASUREMENT_FIELDS)}


def _pair(variant: str, duration_s: float):
    case = load_case(ROW3)
    run = RunSettings(duration_s=duration_s, **STEADY)
    settings = replace(ControllerSettings.from_case(case, variant=variant),
                       open_loop_xi=(0.0, 0.06, 8.0))
    return {link: run_closed_loop(case, variant, run, settings, link=link, timeout_s=300.0)
            for link in ("sowfa", "rosco")}, run


@pytest.fixture(scope="module")
def open_loop():
    return _pair("open-loop", 60.0)


@pytest.fixture(scope="module")
def closed_loop():
    return _pair("closed-loop", 25.0)


def test_the_wire_registry_and_an_unknown_wire():
    assert sorted(WIRES) == ["rosco", "sowfa"]
    assert get_wire("rosco").server_class() is LockstepRoscoServer
    assert issubclass(LockstepRoscoServer, RoscoServer)
    assert get_wire("sowfa").server_class() is LinkServer
    assert get_wire("rosco").connect_function() is rosco_client
    assert get_wire("sowfa").connect_function() is sowfa_client
    assert get_wire("rosco").requests_per_step(9) == 9
    assert get_wire("sowfa").requests_per_step(9) == 1
    assert get_wire(WIRES["rosco"]) is WIRES["rosco"]
    with pytest.raises(InputError) as err:
        get_wire("openfast")
    assert err.value.field == "link"


def test_run_link_choices_come_from_the_wire_registry(capsys):
    parser = build_parser()
    assert parser.parse_args(["run"]).link == "sowfa"
    assert parser.parse_args(["run", "acc2019", "--link", "rosco"]).link == "rosco"
    with pytest.raises(SystemExit):
        parser.parse_args(["run", "--link", "openfast"])
    assert "invalid choice: 'openfast'" in capsys.readouterr().err


def test_rosco_measurements_carry_power_speed_and_the_direction_reading():
    outputs = {
        "power_W": np.array([1.5e6, 0.8e6]),
        "rotor_speed": np.array([8.0, 6.0]),
        "torque_per_rho": np.array([2.0e5, 1.2e5]),
        "heading_deg": np.array([262.0, 275.0]),
    }
    reading = np.array([265.0, 268.0])
    m = rosco_measurements(outputs, reading, np.array([0.1, 0.2]), 63.0, 1.225)
    assert m.shape == (2, 14)
    np.testing.assert_array_equal(m[:, COLUMN["generator_power_W"]], outputs["power_W"])
    np.testing.assert_array_equal(m[:, COLUMN["wind_speed_m_s"]], outputs["rotor_speed"])
    np.testing.assert_array_equal(m[:, COLUMN["azimuth_rad"]], [0.1, 0.2])
    h, v = m[:, COLUMN["nacelle_heading_deg"]], m[:, COLUMN["nacelle_vane_deg"]]
    np.testing.assert_allclose(heading_from_rosco(h), outputs["heading_deg"])
    np.testing.assert_allclose(wind_direction_from_rosco(h, v), reading)
    omega = m[:, COLUMN["rotor_speed_rad_s"]]
    np.testing.assert_allclose(omega, 7.55 * outputs["rotor_speed"] / 63.0)
    np.testing.assert_allclose(m[:, COLUMN["generator_speed_rad_s"]], 97.0 * omega)


class _Recording(HoldController):
    def __init__(self, setpoints):
        super().__init__(setpoints)
        self.steps = []

    def update(self, time_s, measurements):
        self.steps.append((time_s, measurements))
        return None


def test_a_rosco_offset_turns_from_each_turbines_reading_a_sowfa_heading_is_absolute():
    held = Setpoints(yaw_deg=np.array([10.0, 0.0, -5.0]), pitch_deg=np.array([0.0, 1.0, 2.0]),
                     wind_direction_deg=280.0)
    outputs = {
        "power_W": np.array([1.5e6, 1.0e6, 0.9e6]),
        "torque_per_rho": np.array([2.0e5, 1.5e5, 1.4e5]),
        "thrust_per_rho": np.array([2.0e4, 1.5e4, 1.4e4]),
        "rotor_speed": np.array([8.0, 7.0, 6.8]),
        "heading_deg": np.array([262.0, 265.0, 268.0]),
        "yaw_deg": np.array([3.0, 0.0, -3.0]),  # the wind blows from 265 deg at every turbine
    }
    controller = _Recording(held)
    server = RoscoServer(controller, 3, bind="tcp://127.0.0.1:0", idle_timeout_s=30.0,
                         poll_interval_s=0.01).start()
    try:
        with RoscoWire(server.endpoint, 3, timeout_s=WAIT_S) as wire:
            heading, pitch = wire.exchange_outputs(20000.5, outputs, last=True)
        assert server.join(WAIT_S)
    finally:
        server.close(timeout_s=WAIT_S)
    assert server.end_reason == "all_finished"
    np.testing.assert_allclose(heading, [255.0, 265.0, 270.0], atol=1e-6)  # 265 - gamma
    np.testing.assert_allclose(pitch, [0.0, 1.0, 2.0], atol=1e-4)  # rad %.6f on the wire
    (t, m), = controller.steps
    assert t == 20000.5
    np.testing.assert_allclose(m.generator_power_W, outputs["power_W"], rtol=5e-7)
    np.testing.assert_allclose(m.wind_direction_reading_deg, 265.0, atol=1e-5)

    sowfa = LinkServer(HoldController(held), 3, bind="tcp://127.0.0.1:0", idle_timeout_s=30.0,
                       poll_interval_s=0.01).start()
    try:
        with SowfaStandIn(sowfa.endpoint, 3, "2019", timeout_s=WAIT_S) as client:
            heading, pitch = ValuesWire(client).exchange_outputs(20000.5, outputs)
    finally:
        sowfa.close(timeout_s=WAIT_S)
    np.testing.assert_allclose(heading, [270.0, 280.0, 285.0], atol=1e-6)  # 280 - gamma
    np.testing.assert_allclose(pitch, [0.0, 1.0, 2.0], atol=1e-6)


def test_both_wires_run_every_step_and_rosco_ends_with_all_finished(open_loop):
    runs, run = open_loop
    sowfa, rosco = runs["sowfa"], runs["rosco"]
    assert sowfa.n_exchanges == run.n_steps
    assert rosco.n_exchanges == 3 * run.n_steps  # one call per turbine and step
    assert rosco.statistics["end_of_run"] == "all_finished"
    assert sowfa.statistics["end_of_run"] == "stopped"
    for r in (sowfa, rosco):
        assert r.statistics["n_rejected"] == {}
        assert r.statistics["n_controller_errors"] == 0
        assert r.plant.sizes == {"time": run.n_steps, "turbine": 3}


def test_open_loop_same_setpoints_headings_and_powers_bit_for_bit(open_loop):
    runs, _ = open_loop
    sowfa, rosco = runs["sowfa"], runs["rosco"]
    assert len(sowfa.updates) == len(rosco.updates) == 2
    for a, b in zip(sowfa.updates, rosco.updates, strict=True):
        assert a.time_s == b.time_s
        np.testing.assert_array_equal(a.yaw_deg, b.yaw_deg)
        np.testing.assert_array_equal(a.pitch_deg, b.pitch_deg)
    assert np.any(np.abs(sowfa.updates[0].yaw_deg) > 5.0)  # the nacelles do turn
    assert np.ptp(sowfa.plant["heading_deg"].values[:, 0]) > 5.0
    # every turbine gets its step's set-points: the same turns at the same steps
    for key in ("true_power_W", "power_W", "heading_deg", "pitch_deg", "yaw_deg"):
        np.testing.assert_array_equal(sowfa.plant[key].values, rosco.plant[key].values,
                                      err_msg=key)
    # the replies of the ROSCO steps went out fresh, none held
    assert rosco.statistics["n_held"] == 0


def test_closed_loop_estimates_and_optimises_the_same_up_to_the_number_format(closed_loop):
    runs, _ = closed_loop
    (a,), (b,) = runs["sowfa"].updates, runs["rosco"].updates
    assert a.time_s == b.time_s == 20.0
    # before the first update every heading is equal: the estimators saw the same powers,
    # printed %g (SOWFA) and %.6e (ROSCO)
    np.testing.assert_allclose(
        [b.wind_speed_m_s, b.turbulence_intensity, b.wind_direction_deg],
        [a.wind_speed_m_s, a.turbulence_intensity, a.wind_direction_deg],
        rtol=1e-4,
    )
    np.testing.assert_allclose(b.yaw_deg, a.yaw_deg, rtol=0, atol=1e-3)
    np.testing.assert_allclose(b.pitch_deg, a.pitch_deg, rtol=0, atol=1e-3)
    assert np.any(np.abs(a.yaw_deg) > 1.0)


@pytest.mark.parametrize("plant", sorted(PLANTS))
def test_every_plant_runs_over_rosco_and_ends_the_run(plant):
    entry = PLANTS[plant]
    try:
        entry.check_available()
    except ConfigError as err:
        pytest.skip(f"plant {plant!r} cannot run here: {err}")
    own = entry.settings_class()(**({"spinup_s": 0.0} if plant == "foxes" else {}))
    run = RunSettings(duration_s=5.0, **STEADY)
    result = run_closed_loop(load_case(ROW3), "greedy", run, plant=plant, plant_options=own,
                             timeout_s=300.0, link="rosco")
    assert result.statistics["end_of_run"] == "all_finished"
    assert result.n_exchanges == 3 * run.n_steps
    assert result.plant.attrs["plant"] == plant
    np.testing.assert_allclose(result.plant["heading_deg"].values, 270.0, atol=1e-9)
    assert np.all(result.plant["true_power_W"].values > 0)


def test_the_wire_registry_imports_neither_the_link_nor_zmq():
    code = ("import sys; import robustwf.plant.wires; "
            "print(sorted(m for m in ('zmq', 'xarray', 'robustwf.link') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.stdout.strip() == "[]"
