"""Calibrate the surrogate to the shipped RANS actuator-disk slices and validate it on the
9-turbine RANS farm run; writes the parameters, a JSON summary and the figures beside this file.

Run from the repository root::

    python studies/calibration/run_calibration.py

Data: ``data/hifi/calibration_rans.nc`` and ``data/hifi/validation_farm_rans.nc``
(OpenFOAM v1912 k-omega SST RANS actuator disk, not LES; see ``data/hifi/README.md``).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from robustwf.calibration import CALIBRATED_NAMES, SliceProblem, calibrate, validate_farm
from robustwf.datafiles import data_path
from robustwf.hifi.schema import FARM_FLOW, SLICES, load
from robustwf.plotting import calibration as figures
from robustwf.wake.models import get_model, param_vector
from robustwf.wake.params import parameter_set

HERE = Path(__file__).parent
MODEL = "bastankhah2016"
#: Nominal literature set Psi_0 (FLORISSE_M defaults) and the paper's LES-calibrated Psi_opt.
NAMED = ("florisse_m", "paper")


def main() -> None:
    slices = load(data_path("hifi/calibration_rans.nc"), SLICES)
    problem = SliceProblem.from_dataset(slices)
    t0 = time.perf_counter()
    result = calibrate(problem, CALIBRATED_NAMES, MODEL, initial="florisse_m", progress=print)
    print(f"calibration: {time.perf_counter() - t0:.1f} s wall, {result.cpu_time:.1f} s CPU")
    result.extra["data"] = "data/hifi/calibration_rans.nc"
    result.save_yaml(HERE / "params_rans.yaml")
    model = get_model(MODEL)
    sets = {name: parameter_set(MODEL, name) for name in NAMED}
    sets["calibrated (RANS)"] = result.params
    rmse = {}
    for name, p in sets.items():
        r = problem.residuals(model, param_vector(p)[None])[0]
        rmse[name] = problem.rmse_by_distance(r)
        rmse[name]["all"] = float(np.sqrt(np.nanmean(r**2)))
    summary = {"calibration": result.to_dict(), "rmse_by_distance_m_s": {
        n: {f"{k:g}" if isinstance(k, float) else k: v for k, v in r.items()}
        for n, r in rmse.items()}}
    figures.rmse_by_distance({n: {k: v for k, v in r.items() if k != "all"}
                              for n, r in rmse.items()}, HERE / "calibration_rmse.png")
    for case in ("ti060_yaw+20_pitch0", "ti100_yaw-30_pitch0", "ti060_yaw+00_pitch3"):
        figures.slice_comparison(slices, sets, HERE / f"slice_5D_{case}.png", case, 5.0, MODEL)
    farm_path = data_path("hifi/validation_farm_rans.nc")
    if farm_path.is_file():
        farm = load(farm_path, FARM_FLOW)
        validation = validate_farm(farm, sets, MODEL, progress=print)
        figures.validation_figures(validation, HERE)
        summary["validation"] = validation.summary
        summary["validation_power_hifi_W"] = farm["power"].values.tolist()
    (HERE / "summary.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary["rmse_by_distance_m_s"], indent=1))


if __name__ == "__main__":
    main()
