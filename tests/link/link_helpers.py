"""Helpers shared by the link tests (imported by name; no fixtures here)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

#: Longest any single wait in these tests may take [s].
WAIT_S = 5.0


def wait_until(predicate: Callable[[], bool], timeout_s: float = WAIT_S) -> bool:
    """Poll ``predicate`` every 5 ms for at most ``timeout_s``; return its last value."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    return bool(predicate())


def values_2019(n_turbines: int, rng: np.random.Generator) -> np.ndarray:
    """Plausible 2019-layout request values, shape (n_turbines, 3)."""
    power = rng.uniform(0.5e6, 5e6, n_turbines)
    torque = rng.uniform(1e5, 4e6, n_turbines)
    thrust = rng.uniform(1e4, 6e5, n_turbines)
    return np.column_stack([power, torque, thrust])
