"""AEP and the gain from wake steering on a 12-sector, 4-speed wind rose (issue 18).

Two farms on the same rose:

- the acc2019 layout (9 NREL 5-MW turbines, the case's D = 126.4 m, 5 D x 3 D) with its case
  model (``bastankhah2016``, paper parameters) and with ``floris-gauss``;
- a 10 x 10 farm of IEA 15-MW turbines at 7 D x 7 D with ``floris-gauss``.

The rose: 12 sectors of 30 deg with a westerly prevailing wind (sector weights
``1 + 1.5 exp(-((wd - 270) / 45)^2 / 2)``), speeds 6, 8, 10, 12 m/s with Weibull(A = 9 m/s,
k = 2.2) probabilities binned between midpoints, TI 0.07 -- the windIO ``sector_probability``,
``weibull_a``, ``weibull_k`` layout read by :meth:`robustwf.aep.WindRose.from_windio`. Shear
0.12 with the hub as reference height.

The steering yaw is optimised per condition (deterministic, +-25 deg) with the batched serial
refine and, for the 9-turbine farm, also with the fast solver; the wall time of each AEP
(including its optimisation) is reported.

Run from the repository root::

    python studies/aep_rose.py        # writes studies/results/aep_rose.md and .json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from robustwf.aep import WindRose, annual_energy
from robustwf.cases import load_case
from robustwf.farm import Farm
from robustwf.solver import Inflow
from robustwf.turbine_library import library_turbine

OUT = Path(__file__).parent / "results"

WD = np.arange(0.0, 360.0, 30.0)
RESOURCE = {"name": "12 sectors x 4 speeds", "wind_resource": {
    "wind_direction": WD.tolist(),
    "wind_speed": [6.0, 8.0, 10.0, 12.0],
    "sector_probability": {"data": (1.0 + 1.5 * np.exp(-0.5 * ((WD - 270.0) / 45.0) ** 2)
                                    ).tolist(), "dims": ["wind_direction"]},
    "weibull_a": {"data": 9.0, "dims": []},
    "weibull_k": {"data": 2.2, "dims": []},
    "turbulence_intensity": {"data": 0.07, "dims": []},
}}


def run(label: str, farm: Farm, model, rose: WindRose, method: str | None) -> dict:
    start = time.perf_counter()
    if method is None:
        r = annual_energy(farm, model, rose, base=Inflow())
    else:
        r = annual_energy(farm, model, rose, steering=True, base=Inflow(), method=method)
    wall = time.perf_counter() - start
    per = r.by_direction()
    return {"case": label, "model": getattr(model, "name", model), "steering": method or "none",
            "turbines": farm.n_turbines, "conditions": rose.n_conditions,
            "aep_GWh": r.aep / 1e9, "baseline_aep_GWh": r.baseline_aep / 1e9,
            "gain_percent": 100 * r.gain, "wall_time_s": wall,
            "gain_by_direction_percent": dict(zip(per["wind_direction"].tolist(),
                                                  (100 * per["gain"]).round(3).tolist(),
                                                  strict=True))}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-write", action="store_true", help="only print")
    args = parser.parse_args(argv)
    rose = WindRose.from_windio(RESOURCE)
    case = load_case("acc2019")
    acc = case.farm
    iea = library_turbine("iea_15mw")
    big = Farm.grid(10, 10, 7 * iea.rotor_diameter, 7 * iea.rotor_diameter, iea,
                    name="10x10 IEA 15 MW")
    rows = [
        run("acc2019, 9 x NREL 5 MW", acc, case.model, rose, "serial-refine"),
        run("acc2019, 9 x NREL 5 MW", acc, case.model, rose, "fast"),
        run("acc2019, 9 x NREL 5 MW", acc, "floris-gauss", rose, "serial-refine"),
        run("10 x 10 IEA 15 MW at 7 D", big, "floris-gauss", rose, None),
        run("10 x 10 IEA 15 MW at 7 D", big, "floris-gauss", rose, "serial-refine"),
    ]
    load = " ".join(f"{v:.2f}" for v in os.getloadavg())
    lines = [
        "# AEP and wake-steering gain on a 12-sector, 4-speed rose",
        "",
        "- command: `python studies/aep_rose.py`",
        f"- rose: {rose.n_conditions} conditions (see the script's docstring); shear 0.12",
        f"- machine: {os.cpu_count()} cores, load average at the end {load}",
        "",
        "| farm | model | steering | conditions | AEP no steering [GWh] | AEP steered [GWh] | "
        "gain [%] | wall time [s] |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(f"| {r['case']} | {r['model']} | {r['steering']} | {r['conditions']} | "
                     f"{r['baseline_aep_GWh']:.2f} | {r['aep_GWh']:.2f} | "
                     f"{r['gain_percent']:.3f} | {r['wall_time_s']:.1f} |")
    lines += ["", "Gain per wind direction [%] (serial refine):", "",
              "| direction [deg] | " + " | ".join(f"{d:g}" for d in WD) + " |",
              "|---|" + "---:|" * WD.size]
    for r in rows:
        if r["steering"] == "serial-refine":
            g = r["gain_by_direction_percent"]
            lines.append(f"| {r['case']}, {r['model']} | "
                         + " | ".join(f"{g[d]:.2f}" for d in WD.tolist()) + " |")
    text = "\n".join(lines) + "\n"
    print(text)
    if not args.no_write:
        OUT.mkdir(exist_ok=True)
        (OUT / "aep_rose.md").write_text(text)
        (OUT / "aep_rose.json").write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
