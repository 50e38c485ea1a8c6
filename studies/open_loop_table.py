"""The 2019 tutorial's open-loop yaw table, recomputed.

The paper's open-loop controller optimises once, deterministically (sigma = 0), for the wrong
ambient conditions Xi = [phi 10 deg, I 1 %, U 6.5 m/s], with yaw bounds +-25 deg, on the
9-turbine acc2019 farm and the bastankhah2016 surrogate with the paper's calibrated parameters.
Its Table (open-loop control policy) gives, in the paper's yaw sign:

    turbines 1-2: -9.6, 3: -10.9, 4: -12.0, 5-6: -11.0, 7-9: 0.0 deg

Two signs are open: phi = +10 deg relative to 270 deg may mean wind *from* 280 deg (clockwise,
meteorological) or from 260 deg (counter-clockwise: FLORISSE_M's ``frame_IF2WF`` rotates the
layout by ``Rz(windDirection)``, which turns the flow counter-clockwise); and the paper's yaw may
be the negative of FLORIS's or equal to it. This
script optimises for both wind directions and compares the table under both readings of the
yaw sign, for the paper's parameters and, as a sensitivity, for the FLORISSE_M defaults the
published controller actually ran on (see ``shared/reference/acc2019_case.md``).

The result (``closest`` line) is what ``robustwf.conventions`` adopts: phi counter-clockwise
(+10 deg is wind from 260 deg) and the paper's yaw in FLORIS's sign.

Run from the repository root::

    python studies/open_loop_table.py
"""

from __future__ import annotations

import argparse
import json
import warnings

import numpy as np

from robustwf.cases import load_case
from robustwf.optimization import optimize_yaw
from robustwf.solver import Inflow
from robustwf.wake.models import Bastankhah2016

#: the paper's open-loop table, turbines 1..9, the paper's sign [deg]
PAPER_TABLE = np.array([-9.6, -9.6, -10.9, -12.0, -11.0, -11.0, 0.0, 0.0, 0.0])


def open_loop_yaw(wind_direction: float, model, case) -> np.ndarray:
    """Deterministic optimum [deg, FLORIS sign] for the open-loop Xi at ``wind_direction``."""
    xi = case.sections["controller"]["open_loop_xi"]
    bounds = tuple(case.sections["controller"]["yaw_bounds"])
    inflow = Inflow(
        wind_speed=xi["wind_speed"],
        wind_direction=wind_direction,
        turbulence_intensity=xi["turbulence_intensity"],
        air_density=case.inflow.air_density,
        shear_exponent=case.inflow.shear_exponent,
        reference_height=case.inflow.reference_height,
    )
    return optimize_yaw(case.farm, model, inflow, bounds=bounds).yaw


def compare(models: dict[str, object]) -> list[dict]:
    case = load_case("acc2019")
    offset = float(case.sections["controller"]["open_loop_xi"]["wind_direction_offset"])
    rows = []
    for name, model in models.items():
        for direction, meaning in (
            (270.0 + offset, "clockwise (meteorological)"),
            (270.0 - offset, "counter-clockwise (FLORISSE_M frame)"),
        ):
            yaw = open_loop_yaw(direction, model, case)
            for reading, table_as_ours in (
                ("paper = -FLORIS", -PAPER_TABLE),
                ("paper = FLORIS", PAPER_TABLE),
            ):
                dev = yaw - table_as_ours
                rows.append(
                    {
                        "parameters": name,
                        "wind_direction_deg": direction,
                        "phi_meaning": meaning,
                        "table_sign": reading,
                        "yaw_floris_sign_deg": np.round(yaw, 2).tolist(),
                        "deviation_deg": np.round(dev, 2).tolist(),
                        "rms_deviation_deg": float(np.sqrt(np.mean(dev**2))),
                        "max_abs_deviation_deg": float(np.max(np.abs(dev))),
                    }
                )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore", FutureWarning)
    models = {
        "paper (calibrated)": load_case("acc2019").model,
        "florisse_m defaults, sum-of-squares TI": Bastankhah2016(
            params="florisse_m", ti_combination="sum-of-squares"
        ),
    }
    rows = compare(models)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print("paper table (paper sign), turbines 1..9:", PAPER_TABLE.tolist())
    for r in rows:
        print()
        print(
            f"{r['parameters']}; wind from {r['wind_direction_deg']:.0f} deg "
            f"(phi {r['phi_meaning']}); table read as {r['table_sign']}"
        )
        print(f"  optimum, FLORIS sign : {r['yaw_floris_sign_deg']}")
        print(
            f"  deviation from table : {r['deviation_deg']}  "
            f"(rms {r['rms_deviation_deg']:.2f}, max {r['max_abs_deviation_deg']:.2f} deg)"
        )
    best = min(rows, key=lambda r: r["rms_deviation_deg"])
    print()
    print(
        f"closest: {best['parameters']}, wind from {best['wind_direction_deg']:.0f} deg, "
        f"table read as {best['table_sign']} (rms {best['rms_deviation_deg']:.2f} deg)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
