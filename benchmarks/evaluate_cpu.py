"""CPU time of one 9-turbine evaluation (acc2019 layout, yawed), per formulation.

CPU time (``time.process_time``), best of 7 rounds of 300 calls, so that machine load moves it
less than wall time; ``evaluate`` (set-up on every call) and, where the tree has it, a
:class:`~robustwf.solver.FarmEvaluator` set up once (``solve``). Run it for two trees one after
the other to compare them::

    for t in /tmp/base .; do PYTHONPATH=$t python benchmarks/evaluate_cpu.py --label $t; done
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from robustwf import solver
from robustwf.cases import load_case
from robustwf.solver import Controls, Inflow, evaluate


def main() -> None:
    """Print one line per formulation."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--label", default="", help="printed before each line")
    parser.add_argument("--models", nargs="+",
                        default=["bastankhah2016", "floris-gauss", "floris-gch"])
    args = parser.parse_args()
    case = load_case("acc2019")
    inflow = Inflow(wind_speed=8.0, wind_direction=270.0, turbulence_intensity=0.06)
    controls = Controls(yaw=[20, 20, 20, 10, 10, 10, 0, 0, 0])
    yaw = np.asarray(controls.yaw, dtype=float)[None, :]
    for model in args.models:
        calls = {"evaluate": lambda m=model: evaluate(case.farm, inflow, controls, model=m)}
        if hasattr(solver, "FarmEvaluator"):
            prepared = solver.FarmEvaluator(case.farm, model)
            calls["solve"] = lambda p=prepared: p.solve([8.0], [270.0], [0.06], yaw)
        for name, call in calls.items():
            call()
            rounds = []
            for _ in range(7):
                start = time.process_time()
                for _ in range(300):
                    call()
                rounds.append((time.process_time() - start) / 300 * 1e6)
            print(f"{args.label} {model} {name}: {min(rounds):.1f} us CPU per evaluation "
                  "(best of 7 x 300)")


if __name__ == "__main__":
    main()
