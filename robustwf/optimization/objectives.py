"""Risk measures of the farm power over scenarios, as objects, vectorised over candidates.

Every objective takes the farm power ``p_ks`` [W] of K candidates in S scenarios, shape (K, S),
and the scenario probabilities ``w_s`` (S,), and returns one value per candidate (K,) [W] that
the optimiser *maximises*:

- ``"expected"`` (:class:`ExpectedPower`): ``sum_s w_s P_s``, the robust objective of Rott et al.
  (2018) used by the 2019 tutorial; smooth;
- ``"cvar"`` (:class:`CVaR`): ``-CVaR_alpha(-P)``, the mean farm power over the worst
  ``1 - alpha`` of the probability mass, i.e. the conditional value-at-risk at level ``alpha`` of
  the power loss (Rockafellar & Uryasev 2000). ``alpha = 0`` gives the expectation, ``alpha -> 1``
  the worst case; once ``1 - alpha`` is below the smallest scenario weight it *is* the worst
  case, and at ``alpha = 1`` it is :class:`WorstCase` (value, gradient and epigraph);
- ``"worst"`` (:class:`WorstCase`): ``min_s P_s`` over the scenarios of positive weight.

Each objective says whether it is smooth (:attr:`Objective.smooth`: the fast solver polishes a
smooth one with L-BFGS on its gradient, a non-smooth one with SLSQP on its epigraph), how it
aggregates the scenario powers (:meth:`Objective.value`, and :meth:`Objective.gradient`, the
derivative or a supergradient with respect to the scenario powers), and how it forms an epigraph
(:meth:`Objective.epigraph`, shared by the SLSQP polish and the cvxpy subproblem of the SCP
solver, :meth:`Objective.cvxpy_form`). :data:`OBJECTIVES` maps each name to its class; the
solvers, the ``robustwf optimize`` command and the controller settings take their names from it.

References
----------
Rockafellar & Uryasev (2000), Optimization of conditional value-at-risk, J. Risk 2(3), 21-41,
doi:10.21314/JOR.2000.038.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from robustwf.errors import InputError, check_range

__all__ = [
    "OBJECTIVES",
    "CVaR",
    "Epigraph",
    "ExpectedPower",
    "Objective",
    "WorstCase",
    "check_objective",
    "cvar_power",
    "expected_power",
    "make_objective",
    "objective_value",
    "worst_case_power",
]


@dataclass(frozen=True)
class Epigraph:
    """A risk measure as the optimum of a linear programme over the scenario powers.

    With the constrained scenarios ``j`` (all, or those selected by ``scenarios``)::

        R(P) = max_{t, z >= 0}  t - sum_j v_j z_j / tail   s.t.  t - z_j <= P_j

    where ``v = slack_weights``; without slack weights there is no ``z`` and ``R(P) = max t``
    s.t. ``t <= P_j``, the worst case.

    Parameters
    ----------
    scenarios
        Boolean mask (S,) of the constrained scenarios, or ``None`` for every scenario.
    slack_weights
        Weights ``v_j`` [-] of the slack variables, one per constrained scenario, or ``None``
        for no slack.
    tail
        The divisor of the slack weights [-] (``1 - alpha`` for CVaR).
    """

    scenarios: np.ndarray | None
    slack_weights: np.ndarray | None = None
    tail: float = 1.0

    def select(self, p_s: Any) -> Any:
        """The constrained scenarios' entries of ``p_s`` (last axis).

        Parameters
        ----------
        p_s
            Per-scenario values (S,) or (..., S), an array or a cvxpy expression of shape (S,).
        """
        if self.scenarios is None:
            return p_s
        if isinstance(p_s, np.ndarray):
            return p_s[..., self.scenarios]
        return p_s[np.flatnonzero(self.scenarios)]

    def cvxpy(self, power_s: Any) -> tuple[Any, list[Any]]:
        """The epigraph in cvxpy: the expression to maximise and its constraints.

        Parameters
        ----------
        power_s
            The scenario powers (S,) as a cvxpy expression (affine in the decision variables).
        """
        import cvxpy as cp

        t = cp.Variable()
        selected = self.select(power_s)
        if self.slack_weights is None:
            return t, [t <= selected]
        z = cp.Variable(self.slack_weights.size, nonneg=True)
        return t - (self.slack_weights @ z) / self.tail, [z >= t - selected]


@runtime_checkable
class Objective(Protocol):
    """What every objective of :data:`OBJECTIVES` provides.

    ``name`` is its registry key and ``smooth`` whether :meth:`value` is differentiable in the
    scenario powers (then :meth:`gradient` is its gradient and :meth:`epigraph` is ``None``).
    """

    name: ClassVar[str]
    smooth: ClassVar[bool]

    @classmethod
    def at_level(cls, alpha: float) -> Objective:
        """The objective at CVaR level ``alpha`` (ignored by those without a level).

        Parameters
        ----------
        alpha
            The level in [0, 1].
        """

    def value(self, p_ks: np.ndarray, w_s: np.ndarray) -> np.ndarray:
        """The risk measure [W], (K,).

        Parameters
        ----------
        p_ks
            Farm power [W], (K, S).
        w_s
            Scenario probabilities [-], (S,), summing to one.
        """

    def gradient(self, p_ks: np.ndarray, w_s: np.ndarray) -> np.ndarray:
        """Derivative (a supergradient where not smooth) of :meth:`value` in ``p_ks`` [-], (K, S).

        Parameters
        ----------
        p_ks
            Farm power [W], (K, S).
        w_s
            Scenario probabilities [-], (S,), summing to one.
        """

    def epigraph(self, w_s: np.ndarray) -> Epigraph | None:
        """The epigraph form, ``None`` for a smooth objective.

        Parameters
        ----------
        w_s
            Scenario probabilities [-], (S,), summing to one.
        """

    def cvxpy_form(self, power_s: Any, w_s: np.ndarray) -> tuple[Any, list[Any]]:
        """The objective of affine scenario powers in cvxpy: expression and constraints.

        Parameters
        ----------
        power_s
            The scenario powers (S,) as a cvxpy expression.
        w_s
            Scenario probabilities [-], (S,), summing to one.
        """


@dataclass(frozen=True)
class ExpectedPower:
    """Expected farm power ``sum_s w_s P_s`` [W]: smooth, linear in the scenario powers."""

    name: ClassVar[str] = "expected"
    smooth: ClassVar[bool] = True

    @classmethod
    def at_level(cls, alpha: float) -> ExpectedPower:
        """The expected power (it has no level).

        Parameters
        ----------
        alpha
            Ignored.
        """
        return cls()

    def value(self, p_ks: np.ndarray, w_s: np.ndarray) -> np.ndarray:
        """``p_ks @ w_s`` [W], (K,).

        Parameters
        ----------
        p_ks
            Farm power [W], (K, S).
        w_s
            Scenario probabilities [-], (S,), summing to one.
        """
        return np.asarray(p_ks, dtype=float) @ np.asarray(w_s, dtype=float)

    def gradient(self, p_ks: np.ndarray, w_s: np.ndarray) -> np.ndarray:
        """The weights ``w_s`` for every candidate [-], (K, S).

        Parameters
        ----------
        p_ks
            Farm power [W], (K, S).
        w_s
            Scenario probabilities [-], (S,), summing to one.
        """
        p_ks = np.atleast_2d(np.asarray(p_ks, dtype=float))
        return np.broadcast_to(np.asarray(w_s, dtype=float), p_ks.shape).copy()

    def epigraph(self, w_s: np.ndarray) -> None:
        """None: the expected power is smooth.

        Parameters
        ----------
        w_s
            Scenario probabilities [-], (S,).
        """
        return None

    def cvxpy_form(self, power_s: Any, w_s: np.ndarray) -> tuple[Any, list[Any]]:
        """``w_s @ power_s`` and no constraints.

        Parameters
        ----------
        power_s
            The scenario powers (S,) as a cvxpy expression.
        w_s
            Scenario probabilities [-], (S,), summing to one.
        """
        return w_s @ power_s, []


@dataclass(frozen=True)
class WorstCase:
    """Lowest farm power over the scenarios of positive weight [W]: non-smooth, concave."""

    name: ClassVar[str] = "worst"
    smooth: ClassVar[bool] = False

    @classmethod
    def at_level(cls, alpha: float) -> WorstCase:
        """The worst case (it has no level).

        Parameters
        ----------
        alpha
            Ignored.
        """
        return cls()

    def value(self, p_ks: np.ndarray, w_s: np.ndarray) -> np.ndarray:
        """``min`` over the scenarios with ``w_s > 0`` [W], (K,).

        Parameters
        ----------
        p_ks
            Farm power [W], (K, S).
        w_s
            Scenario probabilities [-], (S,).
        """
        p_ks = np.asarray(p_ks, dtype=float)
        return np.min(np.where(np.asarray(w_s)[None, :] > 0, p_ks, np.inf), axis=1)

    def gradient(self, p_ks: np.ndarray, w_s: np.ndarray) -> np.ndarray:
        """One at the (first) lowest scenario of positive weight, zero elsewhere [-], (K, S).

        Parameters
        ----------
        p_ks
            Farm power [W], (K, S).
        w_s
            Scenario probabilities [-], (S,).
        """
        p_ks = np.atleast_2d(np.asarray(p_ks, dtype=float))
        masked = np.where(np.asarray(w_s)[None, :] > 0, p_ks, np.inf)
        out = np.zeros_like(p_ks)
        out[np.arange(p_ks.shape[0]), np.argmin(masked, axis=1)] = 1.0
        return out

    def epigraph(self, w_s: np.ndarray) -> Epigraph:
        """``max t`` s.t. ``t <= P_s`` for every scenario of positive weight.

        Parameters
        ----------
        w_s
            Scenario probabilities [-], (S,).
        """
        return Epigraph(scenarios=np.asarray(w_s) > 0)

    def cvxpy_form(self, power_s: Any, w_s: np.ndarray) -> tuple[Any, list[Any]]:
        """The epigraph in cvxpy (:meth:`Epigraph.cvxpy`).

        Parameters
        ----------
        power_s
            The scenario powers (S,) as a cvxpy expression.
        w_s
            Scenario probabilities [-], (S,).
        """
        return self.epigraph(w_s).cvxpy(power_s)


@dataclass(frozen=True)
class CVaR:
    """Mean farm power over the worst ``1 - alpha`` of the probability mass [W]: non-smooth.

    This is ``-CVaR_alpha(L)`` of the loss ``L = -P`` for a discrete distribution: the scenarios
    are sorted from the lowest power up and weighted by the part of their probability that
    falls within the tail mass ``1 - alpha`` (the boundary scenario contributes fractionally).
    At ``alpha = 1`` every method is that of :class:`WorstCase`.

    Parameters
    ----------
    alpha
        Level in [0, 1] [-].
    """

    alpha: float = 0.9
    name: ClassVar[str] = "cvar"
    smooth: ClassVar[bool] = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "alpha", check_level(self.alpha))

    @classmethod
    def at_level(cls, alpha: float) -> CVaR:
        """CVaR at level ``alpha``.

        Parameters
        ----------
        alpha
            The level in [0, 1].
        """
        return cls(alpha)

    @property
    def tail(self) -> float:
        """The tail mass ``1 - alpha`` [-]."""
        return 1.0 - self.alpha

    def _shares(self, p_ks: np.ndarray, w_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sort order (K, S) and each sorted scenario's share of the tail mass (K, S)."""
        order = np.argsort(p_ks, axis=1, kind="stable")
        cum = np.cumsum(w_s[order], axis=1)
        before = cum - w_s[order]
        share = np.clip(np.minimum(cum, self.tail) - before, 0.0, None)
        return order, share

    def value(self, p_ks: np.ndarray, w_s: np.ndarray) -> np.ndarray:
        """The tail mean [W], (K,).

        Parameters
        ----------
        p_ks
            Farm power [W], (K, S).
        w_s
            Scenario probabilities [-], (S,), summing to one.
        """
        p_ks = np.atleast_2d(np.asarray(p_ks, dtype=float))
        w_s = np.asarray(w_s, dtype=float)
        if self.tail <= 0.0:
            return WorstCase().value(p_ks, w_s)
        order, share = self._shares(p_ks, w_s)
        p_sorted = np.take_along_axis(p_ks, order, axis=1)
        return (share * p_sorted).sum(axis=1) / share.sum(axis=1)

    def gradient(self, p_ks: np.ndarray, w_s: np.ndarray) -> np.ndarray:
        """Each scenario's share of the tail mass over the tail mass [-], (K, S).

        Parameters
        ----------
        p_ks
            Farm power [W], (K, S).
        w_s
            Scenario probabilities [-], (S,), summing to one.
        """
        p_ks = np.atleast_2d(np.asarray(p_ks, dtype=float))
        w_s = np.asarray(w_s, dtype=float)
        if self.tail <= 0.0:
            return WorstCase().gradient(p_ks, w_s)
        order, share = self._shares(p_ks, w_s)
        out = np.zeros_like(p_ks)
        np.put_along_axis(out, order, share / share.sum(axis=1, keepdims=True), axis=1)
        return out

    def epigraph(self, w_s: np.ndarray) -> Epigraph:
        """The Rockafellar-Uryasev form ``max t - sum_s w_s z_s / (1 - alpha)`` s.t.
        ``z_s >= t - P_s``, ``z >= 0`` (the worst case's at ``alpha = 1``).

        Parameters
        ----------
        w_s
            Scenario probabilities [-], (S,), summing to one.
        """
        if self.tail <= 0.0:
            return WorstCase().epigraph(w_s)
        return Epigraph(scenarios=None, slack_weights=np.asarray(w_s, dtype=float), tail=self.tail)

    def cvxpy_form(self, power_s: Any, w_s: np.ndarray) -> tuple[Any, list[Any]]:
        """The epigraph in cvxpy (:meth:`Epigraph.cvxpy`).

        Parameters
        ----------
        power_s
            The scenario powers (S,) as a cvxpy expression.
        w_s
            Scenario probabilities [-], (S,), summing to one.
        """
        return self.epigraph(w_s).cvxpy(power_s)


#: objective name -> its class (``OBJECTIVES[name].at_level(alpha)`` makes one)
OBJECTIVES: dict[str, type[Objective]] = {
    "expected": ExpectedPower,
    "cvar": CVaR,
    "worst": WorstCase,
}


def check_level(alpha: Any) -> float:
    """Validate a CVaR level; return it as a float.

    Parameters
    ----------
    alpha
        The level, a number in [0, 1].
    """
    try:
        level = float(alpha)
    except (TypeError, ValueError) as err:
        raise InputError("alpha", "a CVaR level in [0, 1]", alpha) from err
    check_range("alpha", level, 0.0, 1.0)
    return level


def make_objective(objective: str, alpha: float = 0.9) -> Objective:
    """The objective of a registered name at level ``alpha``.

    Parameters
    ----------
    objective
        A key of :data:`OBJECTIVES`: ``"expected"``, ``"cvar"`` or ``"worst"``.
    alpha
        The CVaR level in [0, 1], checked for every objective (used by ``"cvar"``).
    """
    if not isinstance(objective, str) or objective not in OBJECTIVES:
        raise InputError("objective", f"one of {sorted(OBJECTIVES)}", objective)
    return OBJECTIVES[objective].at_level(check_level(alpha))


def check_objective(objective: str, alpha: float) -> float:
    """Validate an objective name and its level; return ``alpha`` as a float.

    Parameters
    ----------
    objective
        A key of :data:`OBJECTIVES`.
    alpha
        The CVaR level, in [0, 1] for every objective.
    """
    make_objective(objective, alpha)
    return check_level(alpha)


def expected_power(p_ks: np.ndarray, w_s: np.ndarray, alpha: float = 0.0) -> np.ndarray:
    """Expected farm power ``sum_s w_s p_ks`` [W], (K,) (:class:`ExpectedPower`).

    Parameters
    ----------
    p_ks
        Farm power [W], (K, S).
    w_s
        Scenario probabilities [-], (S,), summing to one.
    alpha
        Unused; in the signature so that every objective is called alike.
    """
    return ExpectedPower().value(p_ks, w_s)


def worst_case_power(p_ks: np.ndarray, w_s: np.ndarray, alpha: float = 1.0) -> np.ndarray:
    """Lowest farm power over the scenarios of positive weight [W], (K,) (:class:`WorstCase`).

    Parameters
    ----------
    p_ks
        Farm power [W], (K, S).
    w_s
        Scenario probabilities [-], (S,).
    alpha
        Unused; in the signature so that every objective is called alike.
    """
    return WorstCase().value(p_ks, w_s)


def cvar_power(p_ks: np.ndarray, w_s: np.ndarray, alpha: float) -> np.ndarray:
    """Mean farm power over the worst ``1 - alpha`` of the probability mass [W], (K,)
    (:class:`CVaR`).

    Parameters
    ----------
    p_ks
        Farm power [W], (K, S).
    w_s
        Scenario probabilities [-], (S,), summing to one.
    alpha
        Level in [0, 1]; 1 gives :func:`worst_case_power`.
    """
    return CVaR(alpha).value(p_ks, w_s)


def objective_value(
    p_ks: np.ndarray, w_s: np.ndarray, objective: str = "expected", alpha: float = 0.9
) -> np.ndarray:
    """The named risk measure of the farm power [W], (K,).

    Parameters
    ----------
    p_ks
        Farm power [W], (K, S) or (S,).
    w_s
        Scenario probabilities [-], (S,), summing to one.
    objective
        A key of :data:`OBJECTIVES`: ``"expected"``, ``"cvar"`` or ``"worst"``.
    alpha
        The CVaR level in [0, 1] (used by ``"cvar"``).
    """
    return make_objective(objective, alpha).value(np.atleast_2d(p_ks), w_s)
