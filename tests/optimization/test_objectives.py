"""Risk measures: expectation, CVaR of the loss and worst case, and how they reduce to each
other."""

from __future__ import annotations

import numpy as np
import pytest

from robustwf.errors import InputError
from robustwf.optimization.objectives import (
    cvar_power,
    expected_power,
    objective_value,
    worst_case_power,
)

W = np.array([0.0545, 0.2442, 0.4026, 0.2442, 0.0545])
W = W / W.sum()


@pytest.fixture()
def powers() -> np.ndarray:
    rng = np.random.default_rng(7)
    return rng.uniform(8e6, 10e6, size=(6, 5))


def test_expected_and_worst(powers):
    np.testing.assert_allclose(expected_power(powers, W), powers @ W)
    np.testing.assert_allclose(worst_case_power(powers, W), powers.min(axis=1))


def test_worst_case_ignores_zero_weight_scenarios():
    p = np.array([[1.0, 5.0, 3.0]])
    assert worst_case_power(p, np.array([0.0, 0.5, 0.5]))[0] == 3.0


def test_cvar_limits(powers):
    np.testing.assert_allclose(cvar_power(powers, W, 0.0), expected_power(powers, W), rtol=1e-14)
    np.testing.assert_allclose(cvar_power(powers, W, 1.0), worst_case_power(powers, W))
    # once the tail mass 1 - alpha is below the smallest weight, CVaR is the worst case
    np.testing.assert_allclose(
        cvar_power(powers, W, 1.0 - 0.5 * W.min()), worst_case_power(powers, W), rtol=1e-14
    )


def test_cvar_by_hand():
    p = np.array([[10.0, 1.0, 4.0, 2.0]])
    w = np.array([0.25, 0.25, 0.25, 0.25])
    # worst 40 %: all of 1.0 (0.25) and 0.15 of 2.0
    assert cvar_power(p, w, 0.6)[0] == pytest.approx((0.25 * 1.0 + 0.15 * 2.0) / 0.4)
    assert cvar_power(p, w, 0.5)[0] == pytest.approx(1.5)


def test_cvar_decreases_with_alpha(powers):
    levels = np.linspace(0.0, 1.0, 21)
    values = np.array([cvar_power(powers, W, a) for a in levels])
    assert np.all(np.diff(values, axis=0) <= 1e-6)


def test_cvar_equals_rockafellar_uryasev_minimum(powers):
    alpha = 0.7
    loss = -powers[0]
    grid = np.linspace(loss.min() - 1, loss.max() + 1, 20001)
    ru = grid + (np.maximum(loss[None, :] - grid[:, None], 0.0) @ W) / (1 - alpha)
    assert -ru.min() == pytest.approx(cvar_power(powers[:1], W, alpha)[0], rel=1e-6)


@pytest.mark.parametrize(
    "objective, alpha", [("mean", 0.9), ("cvar", 1.5), ("cvar", -0.1), ("cvar", float("nan"))]
)
def test_objective_value_bad_input(objective, alpha):
    with pytest.raises(InputError):
        objective_value(np.ones((1, 5)), W, objective, alpha)
