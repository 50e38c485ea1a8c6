"""Fit the plant's free physics parameters to the acc2019 SOWFA LES powers (issue 15, item 3).

The plant (:mod:`robustwf.plant.emulator`) is FLORIS 4.7's Gauss-Curl hybrid (``floris-gch``)
averaged over the rotor disc (``CubatureGrid(3)``), with the LES's shear (neutral, z0 = 0.0002
m: exponent ``1/ln(90/0.0002) = 0.077`` at hub height). What is left free is physics, not
points: the wake expansion ``k = ka I + kb`` of the GCH set and the plant turbine's yaw
power-loss exponent pP (``cos(gamma)**pP``; the controller keeps 1.88). No per-turbine factors.
By default ka and pP are fitted and kb stays at FLORIS's 0.004: ka and kb are nearly degenerate
at one TI (``--free ka,kb,pP`` finds ka 0.33, kb 0 with the same wakes, ``k = 0.33 I`` against
``0.28 I + 0.004``, and a cost within 7 %).

Targets (``data/acc2019_les_powers.csv``, :func:`robustwf.datafiles.les_powers`): greedy farm
power, the row ratios P2/P1 and P3/P1 (row sums), the farm gain of yaw setting A and its
front-row power ratio (setting A over greedy; it fixes pP). Residuals are normalised by the
gate's tolerances (5 %, 0.05, 0.05, 2 points; 0.02 for the front-row ratio) and solved by
``scipy.optimize.least_squares``. A third LES setting of the same source is kept out of the fit
to judge the plant.

Model of the plant's powers: the steady model averaged over the plant's farm-wide direction
distribution, N(270 deg, direction_std = 2 deg), with the headings held
(:func:`robustwf.plant.gate.expected_powers`). Why not the dynamic plant itself: its 600-s
means scatter with the seed's slow direction wander (a few tenths of a percent per seed), which
makes the residuals noisy in the parameters and the fit slow; the steady average is smooth,
deterministic and a second per evaluation. The dynamic plant's own time means are then checked
by the gate (``studies/plant_gate.py``, ``tests/test_plant_gate.py``); speed variation, rotor
turbulence and heterogeneity change the mean powers by well under the tolerances.

Run from the repository root (a few seconds)::

    python studies/fit_plant.py
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from robustwf.cases import load_case
from robustwf.datafiles import les_powers
from robustwf.plant.base import RunSettings
from robustwf.plant.emulator import EmulatorPhysics
from robustwf.plant.gate import GATE_TOLERANCES, GateRow, expected_powers, les_row
from robustwf.wake.models import get_model
from robustwf.wake.params import parameter_set

#: normalisation of each residual: the gate's tolerances, 0.02 for the front-row ratio
SCALES = {**GATE_TOLERANCES, "front_ratio": 0.02}

#: the free parameters, their start and bounds
START = {"ka": 0.38, "kb": 0.004, "pP": 1.88}
LOWER = {"ka": 0.05, "kb": 0.0, "pP": 1.0}
UPPER = {"ka": 1.5, "kb": 0.05, "pP": 4.0}


def plant_row(theta: dict[str, float], run: RunSettings, base: str = "floris_v4") -> GateRow:
    """The plant's steady expected gate row for the parameters ``theta``.

    Parameters
    ----------
    theta
        ``ka``, ``kb`` [-] and ``pP`` [-].
    run
        The run settings (inflow, shear, direction std).
    base
        The floris-gch parameter set the other parameters come from.
    """
    farm = load_case("acc2019").farm
    les = les_powers()
    params = replace(parameter_set("floris-gch", base), ka=theta["ka"], kb=theta["kb"])
    physics = EmulatorPhysics(cosine_loss_exponent=theta["pP"])
    model = get_model("floris-gch", params)
    powers = [expected_powers(farm, les[s].yaw_deg, run, physics, model=model)
              for s in ("greedy", "yawA")]
    return GateRow.from_powers("plant (steady, direction-averaged)", *powers)


def residuals(row: GateRow, ref: GateRow) -> dict[str, float]:
    """Normalised residuals of each target.

    Parameters
    ----------
    row
        The plant's row.
    ref
        The LES row.
    """
    miss = row.misses(ref)
    miss["front_ratio"] = row.front_ratio - ref.front_ratio
    return {k: v / SCALES[k] for k, v in miss.items()}


def fit(names: tuple[str, ...], run: RunSettings) -> tuple[dict[str, float], object]:
    """Least-squares fit of the parameters ``names`` (the others at their start).

    Parameters
    ----------
    names
        Free parameters among ``ka``, ``kb``, ``pP``.
    run
        The run settings.
    """
    ref = les_row()
    targets = list(SCALES) if "pP" in names else list(GATE_TOLERANCES)

    def fun(x):
        theta = {**START, **dict(zip(names, x, strict=True))}
        r = residuals(plant_row(theta, run), ref)
        return np.array([r[k] for k in targets])

    sol = least_squares(fun, [START[n] for n in names], bounds=([LOWER[n] for n in names],
                        [UPPER[n] for n in names]), x_scale=[START[n] or 0.01 for n in names],
                        diff_step=1e-3)
    return {**START, **dict(zip(names, sol.x, strict=True))}, sol


def main() -> None:
    """Fit and print the fitted values, each target's residual and the cost."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--free", default="ka,pP", help="free parameters (comma-separated)")
    args = parser.parse_args()
    names = tuple(n.strip() for n in args.free.split(",") if n.strip())
    run = RunSettings()
    start = time.perf_counter()
    ref = les_row()
    print(f"shear exponent 1/ln(90/0.0002) = {run.shear_exponent:.4f}, direction std "
          f"{run.direction_std} deg")
    start_row = plant_row(START, run)
    theta, sol = fit(names, run)
    row = plant_row(theta, run)
    print("fitted: " + ", ".join(f"{k} = {theta[k]:.4f}" for k in names))
    print(f"cost (half the sum of squared normalised residuals): {sol.cost:.4f}, "
          f"{sol.nfev} evaluations, {time.perf_counter() - start:.1f} s")
    print("| target | LES | FLORIS v4 set | fitted | residual / tolerance |")
    print("|---|---|---|---|---|")
    res = residuals(row, ref)
    for k in SCALES:
        print(f"| {k} | {getattr(ref, k):.3f} | {getattr(start_row, k):.3f} | "
              f"{getattr(row, k):.3f} | {res[k]:+.2f} |")
    stored = parameter_set("floris-gch", "sowfa_acc2019")
    print(f"the plant's defaults: floris-gch 'sowfa_acc2019' ka = {stored.ka}, kb = {stored.kb};"
          f" EmulatorPhysics.cosine_loss_exponent = {EmulatorPhysics().cosine_loss_exponent}")


if __name__ == "__main__":
    main()
