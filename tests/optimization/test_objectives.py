"""Risk measures: expectation, CVaR of the loss and worst case, and how they reduce to each
other."""

from __future__ import annotations

import numpy as np
import pytest

from robustwf.errors import InputError
from robustwf.optimization.objectives import (
    OBJECTIVES,
    CVaR,
    Objective,
    WorstCase,
    cvar_power,
    expected_power,
    make_objective,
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


# ---------------------------------------------------------------- objective objects
LEVELS = {"expected": 0.9, "cvar": 0.7, "worst": 0.9}


def _objectives():
    return [
        OBJECTIVES["expected"].at_level(0.9),
        OBJECTIVES["cvar"].at_level(0.0),
        OBJECTIVES["cvar"].at_level(0.7),
        OBJECTIVES["cvar"].at_level(1.0),
        OBJECTIVES["worst"].at_level(0.9),
    ]


def test_registry_names_match_their_classes():
    assert list(OBJECTIVES) == ["expected", "cvar", "worst"]
    for name, cls in OBJECTIVES.items():
        obj = make_objective(name, LEVELS[name])
        assert isinstance(obj, cls) and isinstance(obj, Objective)
        assert obj.name == name
    assert make_objective("cvar", 0.7) == CVaR(0.7)


@pytest.mark.parametrize("obj", _objectives(), ids=repr)
def test_contract_shapes_and_smoothness(obj, powers):
    value = obj.value(powers, W)
    grad = obj.gradient(powers, W)
    assert value.shape == (powers.shape[0],) and grad.shape == powers.shape
    # the gradient is a probability vector over the scenarios for every risk measure here
    np.testing.assert_allclose(grad.sum(axis=1), 1.0, rtol=1e-12)
    assert np.all(grad >= 0)
    assert (obj.epigraph(W) is None) == obj.smooth


@pytest.mark.parametrize("obj", _objectives(), ids=repr)
def test_gradient_matches_finite_differences(obj, powers):
    # random powers have no ties, so every measure is differentiable there
    h = 1e-3
    grad = obj.gradient(powers, W)
    for s in range(powers.shape[1]):
        up, down = powers.copy(), powers.copy()
        up[:, s] += h
        down[:, s] -= h
        fd = (obj.value(up, W) - obj.value(down, W)) / (2 * h)
        np.testing.assert_allclose(fd, grad[:, s], atol=1e-6)


def test_gradient_is_a_supergradient_of_the_concave_measures(powers):
    # R(q) <= R(p) + g(p) . (q - p) for the concave CVaR and worst case
    rng = np.random.default_rng(3)
    for obj in _objectives():
        g = obj.gradient(powers, W)
        q = powers + rng.normal(0, 5e5, size=powers.shape)
        bound = obj.value(powers, W) + np.sum(g * (q - powers), axis=1)
        assert np.all(obj.value(q, W) <= bound * (1 + 1e-12))


@pytest.mark.parametrize("obj", _objectives(), ids=repr)
def test_cvxpy_form_of_constant_powers_is_the_value(obj, powers):
    import cvxpy as cp

    for p in powers[:3]:
        gain, constraints = obj.cvxpy_form(cp.Constant(p / 1e6), W)
        problem = cp.Problem(cp.Maximize(gain), constraints)
        problem.solve()
        assert problem.value == pytest.approx(obj.value(p[None, :], W)[0] / 1e6, rel=1e-7)


def test_cvar_at_level_one_is_the_worst_case_everywhere(powers):
    w = np.array([0.0, 0.3, 0.3, 0.2, 0.2])
    cvar, worst = CVaR(1.0), WorstCase()
    np.testing.assert_array_equal(cvar.value(powers, w), worst.value(powers, w))
    np.testing.assert_array_equal(cvar.gradient(powers, w), worst.gradient(powers, w))
    a, b = cvar.epigraph(w), worst.epigraph(w)
    np.testing.assert_array_equal(a.scenarios, b.scenarios)
    assert a.slack_weights is None and b.slack_weights is None


def test_worst_case_epigraph_leaves_out_zero_weight_scenarios():
    w = np.array([0.0, 0.5, 0.5])
    ep = WorstCase().epigraph(w)
    np.testing.assert_array_equal(ep.select(np.array([1.0, 5.0, 3.0])), [5.0, 3.0])
    assert WorstCase().gradient(np.array([[1.0, 5.0, 3.0]]), w).tolist() == [[0.0, 0.0, 1.0]]


def test_cvar_epigraph_is_rockafellar_uryasev():
    ep = CVaR(0.75).epigraph(W)
    assert ep.scenarios is None and ep.tail == pytest.approx(0.25)
    np.testing.assert_array_equal(ep.slack_weights, W)


@pytest.mark.parametrize("alpha", [1.5, -0.1, float("nan"), "high", None])
def test_cvar_level_is_checked_when_made(alpha):
    with pytest.raises(InputError) as info:
        CVaR(alpha)
    assert info.value.field == "alpha"


def test_objectives_are_frozen():
    with pytest.raises(AttributeError):
        CVaR(0.5).alpha = 0.6
