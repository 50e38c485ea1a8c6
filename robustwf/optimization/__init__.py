"""Scenario-based robust yaw optimisation.

:func:`optimize_yaw` (:mod:`~robustwf.optimization.optimize`) maximises a risk measure of the
farm power over weighted scenarios of the ambient conditions
(:mod:`~robustwf.optimization.scenarios`): the expected power (Rott et al. 2018; the 2019
tutorial's robust optimisation), the CVaR of the power loss, or the worst case -- objective
objects registered by name in :data:`~robustwf.optimization.objectives.OBJECTIVES`. Two solvers,
registered with their settings in :data:`~robustwf.optimization.settings.SOLVERS`, share one
batched problem (:mod:`~robustwf.optimization.problem`): ``"fast"``
(:mod:`~robustwf.optimization.fast`, default) and ``"scp"``, a cvxpy sequential convex programme
(:mod:`~robustwf.optimization.scp`).

The names below are imported on first use, so that the registries
(:mod:`~robustwf.optimization.objectives`, :mod:`~robustwf.optimization.settings`) can be read
without loading the farm solver (the command line builds its choices from them).

Example
-------
>>> from robustwf.cases import load_case
>>> from robustwf.optimization import optimize_yaw, wind_direction_scenarios
>>> case = load_case("acc2019")
>>> sc = wind_direction_scenarios(case.inflow, sigma=2.0)
>>> res = optimize_yaw(case.farm, case.model, sc)   # doctest: +SKIP
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name -> the module that defines it
_EXPORTS = {
    "OBJECTIVES": "robustwf.optimization.objectives",
    "CVaR": "robustwf.optimization.objectives",
    "ExpectedPower": "robustwf.optimization.objectives",
    "Objective": "robustwf.optimization.objectives",
    "WorstCase": "robustwf.optimization.objectives",
    "cvar_power": "robustwf.optimization.objectives",
    "expected_power": "robustwf.optimization.objectives",
    "make_objective": "robustwf.optimization.objectives",
    "objective_value": "robustwf.optimization.objectives",
    "worst_case_power": "robustwf.optimization.objectives",
    "SOLVERS": "robustwf.optimization.settings",
    "FastSolverSettings": "robustwf.optimization.settings",
    "ScpSettings": "robustwf.optimization.settings",
    "solver_settings": "robustwf.optimization.settings",
    "OptimizationResult": "robustwf.optimization.result",
    "Scenarios": "robustwf.optimization.scenarios",
    "posterior_scenarios": "robustwf.optimization.scenarios",
    "wind_direction_points": "robustwf.optimization.scenarios",
    "wind_direction_scenarios": "robustwf.optimization.scenarios",
    "YawProblem": "robustwf.optimization.problem",
    "optimize_yaw": "robustwf.optimization.optimize",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
