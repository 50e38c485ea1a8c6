"""Solver settings: frozen dataclasses, validated once when they are made.

:data:`SOLVERS` maps each solver name to its settings class; ``settings.solve(problem, x0)``
runs that solver. :func:`solver_settings` makes the settings of a named solver from a mapping
of options (unknown keys are an error that lists the known ones), which is what
:func:`robustwf.optimization.optimize.optimize_yaw` does with its ``options``.

Example
-------
>>> from robustwf.optimization.settings import FastSolverSettings, solver_settings
>>> FastSolverSettings(polish="lbfgsb").polish
'lbfgsb'
>>> solver_settings("scp", {"trust_radius": 2.0}).trust_radius
2.0
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from robustwf.errors import InputError, check_count, check_positive, check_range
from robustwf.optimization.objectives import make_objective

if TYPE_CHECKING:
    from robustwf.optimization.fast import SolverOutput
    from robustwf.optimization.problem import YawProblem

__all__ = [
    "FD_SCHEMES",
    "POLISH_METHODS",
    "SOLVERS",
    "YAW_FRAMES",
    "FastSolverSettings",
    "ScpSettings",
    "SolverSettings",
    "check_optimizer",
    "check_steps",
    "solver_settings",
]

#: frames of the yaw set-points (:mod:`robustwf.optimization.problem`)
YAW_FRAMES = ("heading", "wind")
#: finite-difference schemes of :meth:`robustwf.optimization.problem.YawProblem.gradient_batch`
FD_SCHEMES = ("central", "forward")
#: local methods of the fast solver for a smooth objective
POLISH_METHODS = ("batched", "lbfgsb")


def check_steps(field: str, steps: Any) -> tuple[float, ...]:
    """A sequence of positive step sizes [deg] as a tuple of floats (empty is allowed).

    Parameters
    ----------
    field
        Name of the setting, shown in the error.
    steps
        The step sizes [deg].
    """
    expected = "a sequence of positive step sizes [deg]"
    if isinstance(steps, (str, bytes)):
        raise InputError(field, expected, steps)
    try:
        out = tuple(float(v) for v in steps)
    except (TypeError, ValueError) as err:
        raise InputError(field, expected, steps) from err
    if out:
        check_range(field, out, 0.0, np.inf, closed="neither")
    return out


def _choice(field: str, value: Any, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise InputError(field, f"one of {list(choices)}", value)
    return value


@dataclass(frozen=True, kw_only=True)
class SolverSettings:
    """Settings that both solvers share: the start (sweep), the gradients and the end (refine).

    Parameters
    ----------
    global_stage
        Run the serial-refine sweep (:func:`robustwf.optimization.fast.sweep`) first.
    sweep_points
        Yaw values tried per turbine in the sweep's first pass (>= 2).
    sweep_passes
        Passes of the sweep (>= 0).
    group_tolerance
        Streamwise width of a sweep group [rotor diameters] (>= 0).
    fd_step
        Finite-difference step [deg] (> 0).
    fd_scheme
        ``"central"`` (2n + 1 candidates per gradient) or ``"forward"`` (n + 1).
    refine_steps
        Step sizes [deg] of the batched coordinate search after the local stage
        (:func:`robustwf.optimization.fast.refine`; ``()`` skips it).
    maxiter
        Iteration limit of the local stage (>= 1).
    """

    global_stage: bool = True
    sweep_points: int = 5
    sweep_passes: int = 1
    group_tolerance: float = 1.0
    fd_step: float = 0.01
    fd_scheme: str = "central"
    refine_steps: tuple[float, ...] = (1.0, 0.25, 0.05)
    maxiter: int = 100

    #: the solver's registry name
    name: ClassVar[str] = ""
    #: the solver function, ``"module:function"`` called as ``function(problem, x0, settings)``
    #: (imported when :meth:`solve` first runs)
    runner: ClassVar[str] = ""

    def __post_init__(self) -> None:
        if not isinstance(self.global_stage, (bool, np.bool_)):
            raise InputError("global_stage", "True or False", self.global_stage)
        self._set("global_stage", bool(self.global_stage))
        self._set("sweep_points", check_count("sweep_points", self.sweep_points, 2))
        self._set("sweep_passes", check_count("sweep_passes", self.sweep_passes, 0))
        self._set("group_tolerance",
                  check_positive("group_tolerance", self.group_tolerance, allow_zero=True))
        self._set("fd_step", check_positive("fd_step", self.fd_step))
        self._set("fd_scheme", _choice("fd_scheme", self.fd_scheme, FD_SCHEMES))
        self._set("refine_steps", check_steps("refine_steps", self.refine_steps))
        self._set("maxiter", check_count("maxiter", self.maxiter))

    def _set(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)

    def solve(self, problem: YawProblem, x0: np.ndarray | None = None) -> SolverOutput:
        """Run this solver (:attr:`runner`, e.g. :func:`robustwf.optimization.fast.solve_fast`)
        on ``problem`` with these settings.

        Parameters
        ----------
        problem
            The problem.
        x0
            Start yaw [deg] (T,) or decision vector (n,); default zero yaw.
        """
        if not self.runner:
            raise NotImplementedError
        module, function = self.runner.split(":")
        return getattr(importlib.import_module(module), function)(problem, x0, self)


@dataclass(frozen=True, kw_only=True)
class FastSolverSettings(SolverSettings):
    """Settings of the fast solver (:func:`robustwf.optimization.fast.solve_fast`).

    Parameters
    ----------
    global_stage, sweep_points, sweep_passes, group_tolerance, fd_step, fd_scheme
        As for :class:`SolverSettings`.
    refine_steps, maxiter
        As for :class:`SolverSettings`.
    polish
        Local method for a smooth objective: ``"batched"`` (projected L-BFGS with a batched
        line search, default) or ``"lbfgsb"`` (scipy's L-BFGS-B). Non-smooth objectives always
        use SLSQP on their epigraph.
    ftol
        Objective tolerance of the polish, relative to the objective (>= 0): L-BFGS's (``None``:
        1e-10) or SLSQP's (``None``: 1e-6; the surrogate's added-turbulence overlap makes the
        objective jump by a few kW where a wake edge crosses a rotor point, and SLSQP creeps
        along such steps for long at tighter tolerances).
    gtol
        Projected-gradient tolerance of L-BFGS (>= 0; objective scaled by its best value, yaw by
        10 deg).
    """

    polish: str = "batched"
    ftol: float | None = None
    gtol: float = 1e-8

    name: ClassVar[str] = "fast"
    runner: ClassVar[str] = "robustwf.optimization.fast:solve_fast"

    def __post_init__(self) -> None:
        super().__post_init__()
        self._set("polish", _choice("polish", self.polish, POLISH_METHODS))
        if self.ftol is not None:
            self._set("ftol", check_positive("ftol", self.ftol, allow_zero=True))
        self._set("gtol", check_positive("gtol", self.gtol, allow_zero=True))

    def smooth_ftol(self) -> float:
        """The polish's ``ftol`` for a smooth objective (L-BFGS) [-]."""
        return 1e-10 if self.ftol is None else self.ftol

    def epigraph_ftol(self) -> float:
        """The polish's ``ftol`` for a non-smooth objective (SLSQP) [-]."""
        return 1e-6 if self.ftol is None else self.ftol


@dataclass(frozen=True, kw_only=True)
class ScpSettings(SolverSettings):
    """Settings of the sequential convex programme (:func:`robustwf.optimization.scp.solve_scp`).

    Parameters
    ----------
    global_stage, sweep_points, sweep_passes, group_tolerance, fd_step, fd_scheme
        As for :class:`SolverSettings`.
    refine_steps, maxiter
        As for :class:`SolverSettings` (``maxiter``: the largest number of subproblems).
    trust_radius, min_radius, max_radius
        Initial, smallest and largest half-width of the trust box [deg] (> 0); the iteration
        stops once the radius falls below ``min_radius``.
    eta
        Smallest ratio of actual to predicted gain for a step to be accepted [-], in (0, 1).
    tol
        Stop when the predicted gain, relative to the objective, is below this [-] (>= 0).
    cvx_solver
        cvxpy solver name (``None``: cvxpy's choice, e.g. CLARABEL or HIGHS).
    """

    trust_radius: float = 4.0
    min_radius: float = 1e-3
    max_radius: float = 25.0
    eta: float = 0.1
    tol: float = 1e-9
    cvx_solver: str | None = None

    name: ClassVar[str] = "scp"
    runner: ClassVar[str] = "robustwf.optimization.scp:solve_scp"

    def __post_init__(self) -> None:
        super().__post_init__()
        for field in ("trust_radius", "min_radius", "max_radius"):
            self._set(field, check_positive(field, getattr(self, field)))
        self._set("eta", check_range("eta", self.eta, 0.0, 1.0, closed="neither"))
        self._set("tol", check_positive("tol", self.tol, allow_zero=True))
        if self.cvx_solver is not None and not isinstance(self.cvx_solver, str):
            raise InputError("cvx_solver", "a cvxpy solver name or None", self.cvx_solver)


#: solver name -> its settings class (whose ``solve`` runs the solver)
SOLVERS: dict[str, type[SolverSettings]] = {
    FastSolverSettings.name: FastSolverSettings,
    ScpSettings.name: ScpSettings,
}


def solver_settings(
    solver: str, options: Mapping[str, Any] | SolverSettings | None = None
) -> SolverSettings:
    """The validated settings of a named solver.

    Parameters
    ----------
    solver
        A key of :data:`SOLVERS`: ``"fast"`` or ``"scp"``.
    options
        ``None`` (the defaults), a mapping of setting names to values, or the solver's settings
        object itself.
    """
    _choice("solver", solver, tuple(SOLVERS))
    cls = SOLVERS[solver]
    if options is None:
        return cls()
    if isinstance(options, SolverSettings):
        if type(options) is not cls:
            raise InputError("options", f"a {cls.__name__} for solver {solver!r}", options)
        return options
    if not isinstance(options, Mapping):
        raise InputError("options", f"a mapping of solver options or a {cls.__name__}", options)
    known = [f.name for f in fields(cls)]
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise InputError("options", f"keys among {known} (options of solver {solver!r})", unknown)
    return cls(**options)


def check_optimizer(objective: str, alpha: float, solver: str, yaw_frame: str = "heading") -> None:
    """Validate the names and level an optimisation is chosen by, against the registries.

    Raises :class:`~robustwf.errors.InputError` naming the field, as
    :func:`robustwf.optimization.optimize.optimize_yaw` would; for settings checked when made
    (the controller's) rather than at the first optimisation.

    Parameters
    ----------
    objective
        A key of :data:`~robustwf.optimization.objectives.OBJECTIVES`.
    alpha
        The CVaR level in [0, 1].
    solver
        A key of :data:`SOLVERS`.
    yaw_frame
        One of :data:`YAW_FRAMES`.
    """
    make_objective(objective, alpha)
    _choice("solver", solver, tuple(SOLVERS))
    _choice("yaw_frame", yaw_frame, YAW_FRAMES)
