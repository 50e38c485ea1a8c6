"""One plant, two wires, with a wandering wind: ``--link rosco`` reproduces ``--link sowfa``.

A 200 s closed-loop run of a three-turbine row (seed 0: direction std 2 deg, per-turbine
offsets 0.5 deg, power noise; control every 20 s) over real loopback sockets, once per wire.
The ROSCO wire's server (:class:`~robustwf.link.rosco_server.LockstepRoscoServer`) answers the
calls of a step once the step is complete and turns each nacelle, from its own reading, to the
controller's absolute heading, so the plant gets the same set-points at the same steps as over
SOWFA's wire. What differs is the number format: SOWFA's powers ``%g`` (5e-6 relative), ROSCO's
``%.6e`` (5e-7); ROSCO's reading ``NacHeading + NacVane`` is ``%.6e`` (<= 1e-4 deg) and the
offset ``%.6f``. Measured: set-points and headings within 1.7e-4 deg, powers within 8e-7
relative, the estimated TI within 1.7e-4 relative; the tolerances (1e-3 deg, 1e-5 and 2e-3
relative) are 6 to 13 times that, and far below what a lost step or a relative offset gives
(tenths of a degree to degrees: ``test_rosco_lockstep.py``, ``test_rosco_run.py``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from test_rosco_run import ROW3  # noqa: E402

from robustwf.cases import load_case  # noqa: E402
from robustwf.closed_loop import run_closed_loop  # noqa: E402
from robustwf.control import ControllerSettings  # noqa: E402
from robustwf.link import open_record  # noqa: E402
from robustwf.plant.base import RunSettings  # noqa: E402

DEG = 1e-3
REL = 1e-5


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    case = load_case(ROW3)
    run = RunSettings(duration_s=200.0, seed=0)
    settings = ControllerSettings.from_case(case, variant="closed-loop")
    out = {}
    for link in ("sowfa", "rosco"):
        folder = tmp_path_factory.mktemp(link)
        out[link] = run_closed_loop(case, "closed-loop", run, settings, out_dir=folder,
                                    link=link, timeout_s=300.0)
    return out, run


def test_the_wind_wanders_so_the_yaw_reference_matters(runs):
    (r, _) = runs
    plant = r["sowfa"].plant
    reading = plant["heading_deg"].values + plant["yaw_deg"].values
    assert np.ptp(reading) > 2.0  # the turbines' directions differ from any one reference
    assert len(r["sowfa"].updates) == 9


def test_same_updates_up_to_the_number_format(runs):
    (r, _) = runs
    a, b = r["sowfa"].updates, r["rosco"].updates
    assert [u.time_s for u in a] == [u.time_s for u in b]
    names = ("wind_speed_m_s", "turbulence_intensity", "wind_direction_deg")
    rel = {name: max(abs(getattr(ub, name) / getattr(ua, name) - 1)
                     for ua, ub in zip(a, b, strict=True))
           for name in names}
    # the TI is the least determined of the three: 1.7e-4 measured, against 5e-6 on the powers
    assert rel["wind_speed_m_s"] < 1e-4 and rel["wind_direction_deg"] < 1e-4, rel
    assert rel["turbulence_intensity"] < 2e-3, rel
    for ua, ub in zip(a, b, strict=True):
        np.testing.assert_allclose(ub.yaw_deg, ua.yaw_deg, rtol=0, atol=DEG)
    assert max(np.abs(u.yaw_deg).max() for u in a) > 1.0


def test_same_setpoints_at_every_step_and_none_held(runs):
    (r, run) = runs
    sowfa = open_record(r["sowfa"].paths["link"])
    rosco = open_record(r["rosco"].paths["link"])
    n = run.n_steps
    assert sowfa.sizes["step"] == n and rosco.sizes["step"] == 3 * n
    assert not rosco["held"].values.any() and not sowfa["held"].values.any()
    by_time = {float(t): k for k, t in enumerate(sowfa["time"].values)}
    want = sowfa["setpoint_yaw_compass_deg"].values
    got = rosco["setpoint_yaw_compass_deg"].values
    rows = [by_time[float(t)] for t in rosco["time"].values]
    callers = rosco["caller_turbine"].values
    assert sorted(np.bincount(callers).tolist()) == [n, n, n]
    diff = got[np.arange(3 * n), callers] - want[rows, callers]
    np.testing.assert_allclose(diff, 0.0, atol=DEG)
    assert np.ptp(want) > 1.0  # the set-points do move


def test_same_headings_and_powers_at_every_step(runs):
    (r, _) = runs
    a, b = r["sowfa"].plant, r["rosco"].plant
    assert a.sizes == b.sizes
    np.testing.assert_allclose(b["heading_deg"].values, a["heading_deg"].values, rtol=0,
                               atol=DEG)
    for key in ("true_power_W", "power_W"):
        np.testing.assert_allclose(b[key].values, a[key].values, rtol=REL, err_msg=key)
    assert r["rosco"].statistics["end_of_run"] == "all_finished"
