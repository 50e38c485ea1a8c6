"""Why the built-in plant cannot reward wake steering: rotor averaging, not the wake model.

Two NREL 5-MW turbines 5 D apart, wind from 270 deg at 8 m/s, TI 6 %; the front turbine yawed
25 deg. Prints, for each wake formulation and rotor grid, the downstream turbine's power
relative to the front one's (greedy) and the pair's power gain from the yaw. The emulator's
grid today (5 x 5 points spanning +-R: 12 of 25 outside the disc) sees half free stream on a
waked rotor, so moving the wake sideways hardly helps; grids over the disc do not.

Run: ``python studies/rotor_averaging.py``.
"""

from __future__ import annotations

import numpy as np

from robustwf.cases import load_case
from robustwf.farm import Farm
from robustwf.solver import Controls, Inflow, evaluate
from robustwf.wake.rotor_grids import CubatureGrid, PolarGrid, RotorGrid

GRIDS = {
    "square 5 x 5 over +-R (the emulator's today)": RotorGrid(5, 1.0, allow_outside_disc=True),
    "square 3 x 3 over +-R/2 (FLORIS TurbineGrid)": RotorGrid(3, 0.5),
    "FLORIS cubature n = 3, area-weighted": CubatureGrid(3),
    "FLORIS cubature n = 5, area-weighted": CubatureGrid(5),
    "polar 4 rings x 8 azimuths": PolarGrid(4, 8),
}


def main() -> None:
    """Print the table."""
    turbine = load_case("acc2019").farm.turbine
    d = turbine.rotor_diameter
    pair = Farm(x=np.array([0.0, 5.0 * d]), y=np.zeros(2), turbine=turbine)
    inflow = Inflow(wind_speed=8.0, wind_direction=270.0, turbulence_intensity=0.06)
    print("| formulation | rotor grid | P2/P1 greedy | pair gain, front yawed 25 deg |")
    print("|---|---|---:|---:|")
    for model in ("floris-gauss", "floris-gch"):
        for name, grid in GRIDS.items():
            greedy = evaluate(pair, inflow, Controls(yaw=[0.0, 0.0]), model=model,
                              rotor_grid=grid)
            yawed = evaluate(pair, inflow, Controls(yaw=[25.0, 0.0]), model=model,
                             rotor_grid=grid)
            ratio = greedy.power[0, 1] / greedy.power[0, 0]
            gain = 100.0 * (yawed.farm_power[0] / greedy.farm_power[0] - 1.0)
            print(f"| {model} | {name} | {ratio:.3f} | {gain:+.2f} % |")


if __name__ == "__main__":
    main()
