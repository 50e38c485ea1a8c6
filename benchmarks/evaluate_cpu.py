"""CPU time of one 9-turbine evaluation (acc2019 layout, yawed), per formulation.

CPU time (``time.process_time``), best of 7 rounds of 300 calls, so that machine load moves it
less than wall time. Run it for two trees one after the other to compare them::

    for t in /tmp/base .; do PYTHONPATH=$t python benchmarks/evaluate_cpu.py --label $t; done
"""

from __future__ import annotations

import argparse
import time

from robustwf.cases import load_case
from robustwf.solver import Controls, Inflow, evaluate


def main() -> None:
    """Print one line per formulation."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--label", default="", help="printed before each line")
    parser.add_argument("--models", nargs="+", default=["bastankhah2016", "floris-gauss"])
    args = parser.parse_args()
    case = load_case("acc2019")
    inflow = Inflow(wind_speed=8.0, wind_direction=270.0, turbulence_intensity=0.06)
    controls = Controls(yaw=[20, 20, 20, 10, 10, 10, 0, 0, 0])
    for model in args.models:
        evaluate(case.farm, inflow, controls, model=model)
        rounds = []
        for _ in range(7):
            start = time.process_time()
            for _ in range(300):
                evaluate(case.farm, inflow, controls, model=model)
            rounds.append((time.process_time() - start) / 300 * 1e6)
        print(f"{args.label} {model}: {min(rounds):.1f} us CPU per evaluation (best of 7 x 300)")


if __name__ == "__main__":
    main()
