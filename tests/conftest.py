"""Shared fixtures: the NREL 5-MW turbine, the acc2019 case, the small row3 case spec of the
closed-loop tests and a factory of FLORIS 4.7 models configured like ``model="floris-gauss"``.

FLORIS is imported only by the tests that ask for :func:`floris_factory`, so the rest of the
suite runs (and is fast) without it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
import pytest

if TYPE_CHECKING:
    from robustwf.cases import Case
    from robustwf.turbine import Turbine

# the tests (and the processes they start) never read or write the user's disk cache
# (robustwf.cache); tests of the cache point it at a temporary folder
os.environ["ROBUSTWF_CACHE_DIR"] = "off"


@pytest.fixture(scope="session")
def turbine() -> Turbine:
    """The NREL 5-MW turbine of FLORIS 4.7 (D = 125.88 m, hub 90 m)."""
    from robustwf.turbine import nrel5mw

    return nrel5mw()


@pytest.fixture(scope="session")
def acc2019() -> Case:
    """The shipped 9-turbine case of Doekemeijer et al. (ACC 2019)."""
    from robustwf.cases import load_case

    return load_case("acc2019")


@pytest.fixture(scope="session")
def row3_spec() -> dict[str, Any]:
    """The small case of the closed-loop tests as a spec for :func:`robustwf.cases.load_case`:
    three NREL 5-MW turbines in a row 5 D apart (D = 126.4 m), 8 m/s from 270 deg, TI 0.06,
    one controller update after 100 s. Tests build variants with ``{**row3_spec, ...}``."""
    return {
        "name": "row3",
        "farm": {"x": [0.0, 632.0, 1264.0], "y": [0.0, 0.0, 0.0]},
        "turbine": {"type": "nrel5mw", "rotor_diameter": 126.4},
        "model": {"name": "bastankhah2016", "params": "paper"},
        "inflow": {"wind_speed": 8.0, "wind_direction": 270.0, "turbulence_intensity": 0.06,
                   "shear_exponent": 0.0},
        "controller": {"control_period": 100.0, "first_update": 100.0,
                       "estimation_window": 60.0, "estimator_weights": [3, 2, 1]},
    }


def _random_farm_case(seed: int) -> dict[str, np.ndarray]:
    """2-9 turbines at least 2 D apart (D = 125.88 m) in a 2.5 km x 1.2 km box, 3 scenarios of
    wind speed [m/s], direction [deg], TI [-] and yaw [deg] each, drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    n_t = int(rng.integers(2, 10))
    pts: list[np.ndarray] = []
    while len(pts) < n_t:
        p = rng.uniform([0.0, 0.0], [2500.0, 1200.0])
        if all(np.hypot(*(p - q)) >= 2 * 125.88 for q in pts):
            pts.append(p)
    xy = np.array(pts)
    return dict(x=xy[:, 0], y=xy[:, 1], ws=rng.uniform(4.0, 14.0, 3),
                wd=rng.uniform(0.0, 360.0, 3), ti=rng.uniform(0.03, 0.2, 3),
                yaw=rng.uniform(-30.0, 30.0, (3, n_t)))


@pytest.fixture(scope="session")
def random_farm_case() -> Callable[[int], dict[str, np.ndarray]]:
    """``random_farm_case(seed)`` -> a random layout with inflows and yaws for the FLORIS
    oracle tests (keys ``x``, ``y`` [m], ``ws``, ``wd``, ``ti``, ``yaw``)."""
    return _random_farm_case


@dataclass(frozen=True)
class FlorisRun:
    """FLORIS's turbine outputs of one run, each (S, T) in the layout's turbine order."""

    power: np.ndarray
    rotor_speed: np.ndarray
    thrust_coefficient: np.ndarray
    axial_induction: np.ndarray
    turbulence_intensity: np.ndarray


class FlorisOracle:
    """A FLORIS 4.7 model with ``gauss`` velocity and deflection, ``crespo_hernandez`` turbulence
    and ``sosfs`` combination, the GCH extras and active wake mixing off: the configuration that
    ``model="floris-gauss"`` reproduces (NREL 5-MW, shear 0.12, hub-height reference, rho 1.225).

    Parameters
    ----------
    grid_points
        ``solver.turbine_grid_points`` (n of the n x n rotor grid).
    flow_field
        Overrides of FLORIS's ``flow_field`` section (``wind_shear``, ``air_density``, ...).
    """

    def __init__(self, grid_points: int = 3, **flow_field: Any):
        from floris import FlorisModel

        d = FlorisModel("defaults").core.as_dict()
        d["wake"]["model_strings"] = {
            "velocity_model": "gauss",
            "deflection_model": "gauss",
            "turbulence_model": "crespo_hernandez",
            "combination_model": "sosfs",
        }
        for key in ("enable_secondary_steering", "enable_yaw_added_recovery",
                    "enable_transverse_velocities", "enable_active_wake_mixing"):
            d["wake"][key] = False
        d["solver"]["turbine_grid_points"] = grid_points
        d["flow_field"].update(flow_field)
        self.model = FlorisModel(d)

    def run(self, x, y, wind_speed, wind_direction, turbulence_intensity, yaw) -> FlorisRun:
        """Run S scenarios (1-D ``wind_speed`` etc.) with yaw (S, T) [deg]."""
        fm = self.model
        fm.set(layout_x=np.asarray(x, float), layout_y=np.asarray(y, float),
               wind_speeds=np.asarray(wind_speed, float),
               wind_directions=np.asarray(wind_direction, float),
               turbulence_intensities=np.asarray(turbulence_intensity, float),
               yaw_angles=np.asarray(yaw, float))
        fm.run()
        return FlorisRun(
            power=fm.get_turbine_powers(),
            rotor_speed=np.array(fm.turbine_average_velocities),
            thrust_coefficient=fm.get_turbine_thrust_coefficients(),
            axial_induction=fm.get_turbine_ais(),
            turbulence_intensity=fm.get_turbine_TIs(),
        )


@pytest.fixture(scope="session")
def floris_factory() -> Callable[..., FlorisOracle]:
    """``floris_factory(grid_points=3, **flow_field)`` -> a :class:`FlorisOracle`
    (cached per configuration; skips the test where FLORIS is not installed)."""
    pytest.importorskip("floris")
    cache: dict[tuple, FlorisOracle] = {}

    def make(grid_points: int = 3, **flow_field: Any) -> FlorisOracle:
        key = (grid_points, tuple(sorted(flow_field.items())))
        if key not in cache:
            cache[key] = FlorisOracle(grid_points, **flow_field)
        return cache[key]

    return make
