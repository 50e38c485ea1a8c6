"""Solver settings: frozen, validated once when made, and the registries every caller uses."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from robustwf.cli import build_parser
from robustwf.errors import InputError
from robustwf.farm import Farm
from robustwf.optimization import optimize_yaw, wind_direction_scenarios
from robustwf.optimization.objectives import OBJECTIVES
from robustwf.optimization.settings import (
    SOLVERS,
    YAW_FRAMES,
    FastSolverSettings,
    ScpSettings,
    check_optimizer,
    solver_settings,
)
from robustwf.solver import Inflow
from robustwf.turbine import nrel5mw


def test_defaults_are_the_documented_ones():
    fast, scp = FastSolverSettings(), ScpSettings()
    assert (fast.sweep_points, fast.sweep_passes, fast.fd_step, fast.fd_scheme) == (
        5, 1, 0.01, "central"
    )
    assert fast.refine_steps == (1.0, 0.25, 0.05) and fast.maxiter == 100
    assert fast.polish == "batched" and fast.smooth_ftol() == 1e-10
    assert fast.epigraph_ftol() == 1e-6 and fast.gtol == 1e-8
    tight = FastSolverSettings(ftol=1e-7)
    assert tight.smooth_ftol() == tight.epigraph_ftol() == 1e-7
    assert (scp.trust_radius, scp.min_radius, scp.max_radius, scp.eta, scp.tol) == (
        4.0, 1e-3, 25.0, 0.1, 1e-9
    )


def test_settings_are_frozen_and_keyword_only():
    s = FastSolverSettings()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.fd_step = 0.1
    with pytest.raises(TypeError):
        FastSolverSettings(True, 5)


def test_values_are_normalised_when_made():
    s = ScpSettings(refine_steps=[1, 0.5], fd_step=1, trust_radius=np.float32(2.0))
    assert s.refine_steps == (1.0, 0.5) and isinstance(s.fd_step, float)
    assert type(s.trust_radius) is float


@pytest.mark.parametrize(
    "cls, kwargs, field",
    [
        (FastSolverSettings, {"fd_step": 0.0}, "fd_step"),
        (FastSolverSettings, {"fd_step": "small"}, "fd_step"),
        (FastSolverSettings, {"fd_scheme": "backward"}, "fd_scheme"),
        (FastSolverSettings, {"sweep_points": 1}, "sweep_points"),
        (FastSolverSettings, {"sweep_passes": -1}, "sweep_passes"),
        (FastSolverSettings, {"sweep_points": 5.0}, "sweep_points"),
        (FastSolverSettings, {"group_tolerance": np.nan}, "group_tolerance"),
        (FastSolverSettings, {"refine_steps": (1.0, -0.5)}, "refine_steps"),
        (FastSolverSettings, {"refine_steps": 1.0}, "refine_steps"),
        (FastSolverSettings, {"refine_steps": "1"}, "refine_steps"),
        (FastSolverSettings, {"maxiter": 0}, "maxiter"),
        (FastSolverSettings, {"maxiter": True}, "maxiter"),
        (FastSolverSettings, {"global_stage": "yes"}, "global_stage"),
        (FastSolverSettings, {"polish": "newton"}, "polish"),
        (FastSolverSettings, {"ftol": -1.0}, "ftol"),
        (FastSolverSettings, {"gtol": np.inf}, "gtol"),
        (ScpSettings, {"trust_radius": np.nan}, "trust_radius"),
        (ScpSettings, {"min_radius": 0.0}, "min_radius"),
        (ScpSettings, {"max_radius": -1.0}, "max_radius"),
        (ScpSettings, {"eta": 1.0}, "eta"),
        (ScpSettings, {"eta": 0.0}, "eta"),
        (ScpSettings, {"tol": -1e-9}, "tol"),
        (ScpSettings, {"cvx_solver": 3}, "cvx_solver"),
    ],
)
def test_bad_settings_are_clear_errors(cls, kwargs, field):
    with pytest.raises(InputError) as info:
        cls(**kwargs)
    assert info.value.field == field


def test_solver_settings_from_options():
    assert solver_settings("fast") == FastSolverSettings()
    assert solver_settings("scp", {"eta": 0.2}) == ScpSettings(eta=0.2)
    own = FastSolverSettings(polish="lbfgsb")
    assert solver_settings("fast", own) is own
    with pytest.raises(InputError) as info:
        solver_settings("fast", {"trust_radius": 2.0})
    assert info.value.field == "options" and "polish" in info.value.expected
    with pytest.raises(InputError) as info:
        solver_settings("scp", own)
    assert info.value.field == "options"
    with pytest.raises(InputError) as info:
        solver_settings("fast", [("fd_step", 0.1)])
    assert info.value.field == "options"
    with pytest.raises(InputError) as info:
        solver_settings("genetic")
    assert info.value.field == "solver"


def test_a_settings_object_is_the_same_as_its_options():
    d = 125.88
    farm = Farm([0.0, 5 * d, 10 * d], [0.0, 0.0, 0.0], nrel5mw())
    sc = wind_direction_scenarios(Inflow(8.0, 275.0, 0.06), 3.0)
    a = optimize_yaw(farm, "floris-gauss", sc, options={"polish": "lbfgsb", "fd_step": 0.02})
    b = optimize_yaw(
        farm, "floris-gauss", sc, options=FastSolverSettings(polish="lbfgsb", fd_step=0.02)
    )
    np.testing.assert_array_equal(a.yaw, b.yaw)
    assert a.evaluations == b.evaluations and a.objective_value == b.objective_value


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"objective": "median"}, "objective"),
        ({"alpha": 2.0}, "alpha"),
        ({"solver": "genetic"}, "solver"),
        ({"yaw_frame": "compass"}, "yaw_frame"),
    ],
)
def test_check_optimizer_names_the_field(kwargs, field):
    args = {"objective": "cvar", "alpha": 0.8, "solver": "scp", "yaw_frame": "wind"}
    check_optimizer(**args)
    with pytest.raises(InputError) as info:
        check_optimizer(**{**args, **kwargs})
    assert info.value.field == field


def test_controller_settings_check_the_optimiser_names():
    from robustwf.control import ControllerSettings

    assert ControllerSettings(objective="worst", solver="scp").objective == "worst"
    for kwargs, field in [({"objective": "median"}, "objective"), ({"solver": "ga"}, "solver"),
                          ({"objective": "cvar", "alpha": 1.5}, "alpha")]:
        with pytest.raises(InputError) as info:
            ControllerSettings(**kwargs)
        assert info.value.field == field


def test_command_line_choices_come_from_the_registries():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices["optimize"]
    choices = {a.dest: a.choices for a in sub._actions if a.choices is not None}
    assert list(choices["objective"]) == list(OBJECTIVES)
    assert list(choices["solver"]) == list(SOLVERS)
    assert list(choices["yaw_frame"]) == list(YAW_FRAMES)


def test_registries_load_without_the_farm_solver():
    code = (
        "import sys, robustwf.optimization.objectives, robustwf.optimization.settings; "
        "print(sorted(m for m in ('numba', 'cvxpy', 'robustwf.solver') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
