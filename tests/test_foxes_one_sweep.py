"""The foxes plant's fast path (``OneSweepSequential``: one wake sweep per state, numpy
bookkeeping) gives foxes' own ``Sequential`` results (project issue 17).

foxes is optional (``pip install robustwf[foxes]``): these tests skip with a reason where it is
missing; CI installs it.
"""

import numpy as np
import pytest

from robustwf.farm import Farm
from robustwf.plant.emulator import EmulatorSettings
from robustwf.plant.foxes_plant import FoxesPlant, FoxesSettings
from robustwf.turbine import nrel5mw

D = 126.4


@pytest.fixture(scope="module")
def foxes_installed():
    return pytest.importorskip(
        "foxes",
        reason="foxes is an optional dependency (pip install robustwf[foxes]); "
        "CI installs it to run these tests",
    )


@pytest.fixture(scope="module")
def grid2x3() -> Farm:
    """Two columns 5 D apart, three turbines 3 D apart in each: neighbours side by side, so
    that a rotor can lie within a source's newest wake segment when the wind turns."""
    x = np.repeat([0.0, 5 * D], 3)
    y = np.tile([0.0, 3 * D, 6 * D], 2)
    return Farm(x=x, y=y, turbine=nrel5mw(D), name="grid2x3")


def _run(farm: Farm, one_sweep: bool, sweeps: list[int] | None = None):
    """States and outputs of a 150-s run: turbulent inflow (the emulator's seeded
    realisation), the first column yawed at 40 s, the second at 90 s."""
    settings = EmulatorSettings(duration_s=150.0, seed=4, direction_std=4.0, yaw_rate_deg_s=2.0)
    states, rows = [], []
    with FoxesPlant(farm, settings, FoxesSettings(spinup_s=100.0), one_sweep=one_sweep) as plant:
        for k in range(settings.n_steps):
            if k == 80:
                plant.apply(np.array([250.0, 255.0, 260.0, 270.0, 270.0, 270.0]), np.zeros(6))
            if k == 180:
                plant.apply(np.array([250.0, 255.0, 260.0, 285.0, 280.0, 275.0]), np.zeros(6))
            rows.append(plant.step())
            if k % plant._m == 0:
                states.append(plant.foxes_state)
        name = type(plant.algorithm).__name__
        results = plant.algorithm.farm_results.copy(deep=True)
        downwind = plant.algorithm._farm_results_dwnd.copy(deep=True)
    return name, states, rows, results, downwind


@pytest.fixture(scope="module")
def both(foxes_installed, grid2x3):
    from foxes.algorithms.iterative.models.farm_wakes_calc import FarmWakesCalculation

    calls = {"n": 0}
    original = FarmWakesCalculation.calculate

    def counting(self, *args, **kwargs):
        calls["n"] += 1
        return original(self, *args, **kwargs)

    FarmWakesCalculation.calculate = counting
    try:
        fast = _run(grid2x3, one_sweep=True)
        n_fast, calls["n"] = calls["n"], 0
        stock = _run(grid2x3, one_sweep=False)
        n_stock = calls["n"]
    finally:
        FarmWakesCalculation.calculate = original
    return fast, stock, n_fast, n_stock


#: foxes' own iteration returns its first pass's results for a state (in farm order) and keeps
#: the second sweep's, in downwind order, for the wakes of later states; the two differ only
#: where a rotor lies within a neighbour's newest wake segment (+-U step_s along the wind, here
#: 3 D to the side, in the Gaussian tails: ~1e-12), far below foxes' convergence criterion
#: (1e-6 REWS, 1e-7 TI and Ct); on acc2019 the plant's outputs are bitwise equal
RTOL = 1e-9


def test_one_sweep_gives_foxes_own_iteration_results(both):
    (_, fast_states, fast_rows, *_), (_, stock_states, stock_rows, *_), _, _ = both
    assert len(fast_states) == len(stock_states) == 30
    for a, b in zip(fast_states, stock_states, strict=True):
        for key in ("rews", "ct", "power_W", "yawm"):
            np.testing.assert_allclose(a[key], b[key], rtol=RTOL, atol=0.0)
    for a, b in zip(fast_rows, stock_rows, strict=True):
        for key in ("rotor_speed", "true_power_W", "power_W", "thrust_per_rho"):
            np.testing.assert_allclose(a[key], b[key], rtol=RTOL, atol=0.0)
    # the yaw steps reach the wakes: the second column's inflow changes during the run
    u = np.array([s["rews"][3:] for s in fast_states])
    assert np.ptp(u, axis=0).max() > 0.2


def test_one_sweep_stores_foxes_own_results_for_every_variable(both):
    """The run's results in farm and in downwind order (the latter feed the wakes of later
    states) agree for every foxes variable, not only the four the plant reads."""
    (*_, fast_results, fast_downwind), (*_, stock_results, stock_downwind), _, _ = both
    for fast, stock in ((fast_results, stock_results), (fast_downwind, stock_downwind)):
        assert sorted(fast.data_vars) == sorted(stock.data_vars)
        for v in stock.data_vars:
            if np.issubdtype(stock[v].dtype, np.number):
                np.testing.assert_allclose(fast[v].values, stock[v].values, rtol=RTOL, atol=0.0)
            else:
                np.testing.assert_array_equal(fast[v].values, stock[v].values)


def test_one_sweep_computes_the_wakes_once_per_state(both):
    (fast_name, fast_states, *_), (stock_name, *_), n_fast, n_stock = both
    n_states = 20 + len(fast_states)  # spin-up and run
    assert fast_name == "OneSweepSequential" and stock_name == "Sequential"
    assert n_fast == n_states
    assert n_stock == 2 * n_states  # foxes: a first sweep and a second that confirms it


def test_an_explicit_iteration_count_runs_foxes_own_iteration(foxes_installed, grid2x3):
    plant = FoxesPlant(grid2x3, EmulatorSettings(duration_s=10.0), FoxesSettings(max_iterations=2))
    assert type(plant.algorithm).__name__ == "Sequential"
