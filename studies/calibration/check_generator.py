"""Checks of the RANS generator's shortcuts, written to ``generator_checks.json`` here.

1. Mirror symmetry: one negative-yaw case is run for real and compared with the mirror image
   of the opposite-yaw run that the shipped dataset uses.
2. Iterations: the 30-degree case is rerun with twice the iterations and compared with the
   shipped slices.
3. Disk models: the 30-degree case with ``normal-force`` (the farm's model) against the
   shipped ``actuation-disk`` slices.

Needs OpenFOAM; about 4 runs of the calibration mesh. Run from the repository root::

    python studies/calibration/check_generator.py --workdir /tmp/rwf_foam/checks
"""

from __future__ import annotations

import argparse
import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np

from robustwf.datafiles import data_path
from robustwf.hifi.openfoam import GeneratorSettings, SingleCase, generate_slices
from robustwf.hifi.schema import SLICES, load

HERE = Path(__file__).parent


def _compare(a, b) -> dict[str, float]:
    d = (a["u"] - b["u"]).values
    hub = (a["u"] - b["u"]).sel(z=90.0, method="nearest").values
    deficit = (a["u_background"] - a["u"]).values
    return {"max_abs_du_m_s": float(np.nanmax(np.abs(d))),
            "rms_du_m_s": float(np.sqrt(np.nanmean(d**2))),
            "max_abs_du_hub_m_s": float(np.nanmax(np.abs(hub))),
            "max_deficit_m_s": float(np.nanmax(deficit))}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/rwf_foam/checks"))
    ap.add_argument("--reuse-background", type=Path, default=Path("/tmp/rwf_foam/calibration"),
                    help="work folder of the shipped set: its background runs are reused")
    args = ap.parse_args()
    cached = args.reuse_background / "background_ti060.npz"
    for sub in ("mirror", "long", "force"):
        (args.workdir / sub).mkdir(parents=True, exist_ok=True)
        if cached.is_file():
            shutil.copy(cached, args.workdir / sub / cached.name)
    shipped = load(data_path("hifi/calibration_rans.nc"), SLICES)
    base = GeneratorSettings()
    out = {}
    real = generate_slices([SingleCase(-20.0, 0.0, 0.06)], args.workdir / "mirror.nc",
                           args.workdir / "mirror", replace(base, mirror_negative_yaw=False),
                           print, "check")
    out["mirror_yaw-20_vs_run"] = _compare(shipped.sel(case=["ti060_yaw-20_pitch0"]), real)
    long = generate_slices([SingleCase(30.0, 0.0, 0.06)], args.workdir / "long.nc",
                           args.workdir / "long", replace(base, iterations=2 * base.iterations),
                           print, "check")
    out[f"iterations_{base.iterations}_vs_{2 * base.iterations}"] = _compare(
        shipped.sel(case=["ti060_yaw+30_pitch0"]), long)
    force = generate_slices([SingleCase(30.0, 0.0, 0.06)], args.workdir / "force.nc",
                            args.workdir / "force", replace(base, disk_model="normal-force"),
                            print, "check")
    out["actuation-disk_vs_normal-force_yaw30"] = _compare(
        shipped.sel(case=["ti060_yaw+30_pitch0"]), force)
    (HERE / "generator_checks.json").write_text(json.dumps(out, indent=1))
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
