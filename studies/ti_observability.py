"""How much the turbine powers tell of the turbulence intensity, with and without wake
steering (issue 15: why the TI estimate misses +-3 points after the controller yaws).

For the case's surrogate (default ``acc2019_plant_calibrated``) at 8 m/s and TI 0.06, prints
the mean power of each row, relative to that at TI 0.06, at TI 0.05 and 0.07, for the wind
from 270, 272 and 275 deg, with every nacelle aligned (greedy) and with the front row yawed
25 deg and the middle row 15 deg (about what the robust controller sets); and the change of
the waked rows' mean power per TI point [% per point]. A 1-% speed factor of one turbine
changes its power by about 3 %: where the waked rows change by less than that per TI point,
one turbine's fixed heterogeneity moves a fit by more than the +-3-point tolerance.

Usage::

    python studies/ti_observability.py

writes ``ti_observability.md`` into ``--out``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

DIRECTIONS = (270.0, 272.0, 275.0)
#: (label, yaw of the front, middle and back row [deg])
SETTINGS = (("aligned (greedy)", (0.0, 0.0, 0.0)), ("steered 25/15/0 deg", (25.0, 15.0, 0.0)))
TI = (0.05, 0.06, 0.07)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="acc2019_plant_calibrated")
    parser.add_argument("--out", type=Path, default=Path("studies/results/ti-estimator-ablation"))
    args = parser.parse_args()
    from robustwf.cases import load_case
    from robustwf.estimation import make_estimator

    case = load_case(args.case)
    model = make_estimator("batch", case).power_model
    rows = np.argsort(case.farm.x, kind="stable").reshape(3, -1)
    lines = [
        "# How much the powers tell of the turbulence intensity",
        "",
        f"`python studies/ti_observability.py --case {args.case}`: the case's surrogate at "
        "8 m/s; each row's mean power at TI 0.05 and 0.07 relative to TI 0.06, and the waked "
        "rows' change per TI point.",
        "",
        "| direction [deg] | set-points | row 2 at 0.05 / 0.07 | row 3 at 0.05 / 0.07 "
        "| waked rows [% per point] |",
        "|---|---|---|---|---|",
    ]
    for phi in DIRECTIONS:
        for label, row_yaw in SETTINGS:
            yaw = np.zeros(case.n_turbines)
            for r, y in zip(rows, row_yaw, strict=True):
                yaw[r] = y
            states = np.column_stack([np.full(len(TI), 8.0), TI, np.full(len(TI), phi)])
            p = model.powers(states, np.tile(yaw, (len(TI), 1)))
            row_p = np.array([p[:, r].mean(axis=1) for r in rows]).T  # (TI, row)
            rel = row_p / row_p[1]
            waked = p[:, np.concatenate(rows[1:])].mean(axis=1)
            slope = 100.0 * (waked[2] - waked[0]) / (2.0 * waked[1])
            lines.append(f"| {phi:.0f} | {label} | {rel[0, 1]:.3f} / {rel[2, 1]:.3f} | "
                         f"{rel[0, 2]:.3f} / {rel[2, 2]:.3f} | {slope:+.1f} |")
    text = "\n".join(lines) + "\n"
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "ti_observability.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
