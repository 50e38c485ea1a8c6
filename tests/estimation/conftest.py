"""Fixtures of the estimation tests: the acc2019 case, its weights and set-points."""

from __future__ import annotations

import numpy as np
import pytest

from robustwf.cases import Case, load_case

#: a yawed set-point of the acc2019 farm [deg]: upstream, middle and last column
YAWED = np.array([25.0, 25.0, 25.0, 20.0, 20.0, 20.0, 0.0, 0.0, 0.0])
GREEDY = np.zeros(9)


@pytest.fixture(scope="session")
def case() -> Case:
    """The 9-turbine acc2019 case."""
    return load_case("acc2019")


@pytest.fixture(scope="session")
def weights(case: Case) -> np.ndarray:
    """The case's per-turbine estimator weights (3, 2, 1 per column)."""
    return np.asarray(case.sections["controller"]["estimator_weights"], dtype=float)


@pytest.fixture(params=["greedy", "yawed"])
def yaw(request: pytest.FixtureRequest) -> np.ndarray:
    """Greedy (all zero) and yawed set-points [deg]."""
    return GREEDY if request.param == "greedy" else YAWED
