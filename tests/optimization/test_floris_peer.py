"""Peer check against FLORIS 4.7: the same objective, each solution evaluated by FLORIS.

The full comparison (acc2019 farm, 10 x 10 farm, timings) is ``benchmarks/optimizer_vs_floris.py``;
this is a 2 x 2 farm that runs in a few seconds.
"""

from __future__ import annotations

import numpy as np
import pytest

from robustwf.farm import Farm
from robustwf.optimization import optimize_yaw, wind_direction_scenarios
from robustwf.solver import Inflow
from robustwf.turbine import nrel5mw

D = 125.88
X = np.array([0.0, 5 * D] * 2)
Y = np.repeat([0.0, 3 * D], 2)


@pytest.fixture(scope="module")
def floris_model(floris_factory):
    fm = floris_factory().model.copy()
    fm.set(
        layout_x=X,
        layout_y=Y,
        wind_directions=[270.0],
        wind_speeds=[8.0],
        turbulence_intensities=[0.06],
    )
    return fm


def _uncertain(fm, heading: bool, yaw_resolution: float = 1.0):
    from floris import UncertainFlorisModel

    return UncertainFlorisModel(
        fm, wd_std=2.0, yaw_resolution=yaw_resolution, fix_yaw_to_nominal_direction=heading
    )


def _power(model, yaw) -> float:
    model.set(yaw_angles=np.asarray(yaw, dtype=float)[None, :])
    model.run()
    return float(model.get_farm_power()[0])


@pytest.mark.parametrize("frame", ["wind", pytest.param("heading", marks=pytest.mark.slow)])
def test_robust_optimum_matches_or_beats_floris_serial_refine(floris_model, frame):
    from floris.optimization.yaw_optimization.yaw_optimizer_sr import YawOptimizationSR

    heading = frame == "heading"
    sr = YawOptimizationSR(
        _uncertain(floris_model, heading), minimum_yaw_angle=-25.0, maximum_yaw_angle=25.0
    ).optimize(print_progress=False)
    sr_yaw = np.asarray(sr["yaw_angles_opt"].iloc[0], dtype=float)

    farm = Farm(X, Y, nrel5mw())
    inflow = Inflow(8.0, 270.0, 0.06, shear_exponent=0.12, reference_height=90.0)
    ours = optimize_yaw(
        farm, "floris-gauss", wind_direction_scenarios(inflow, 2.0), yaw_frame=frame
    )

    fine = _uncertain(floris_model, heading, yaw_resolution=1e-6)
    # FLORIS evaluates our solution exactly as we predicted it: the same objective
    assert _power(fine, ours.yaw) == pytest.approx(ours.expected_farm_power, rel=1e-9)
    default = _uncertain(floris_model, heading)
    assert _power(default, ours.yaw) >= _power(default, sr_yaw) * (1 - 5e-4)
    assert _power(fine, ours.yaw) >= _power(fine, sr_yaw) * (1 - 5e-4)
