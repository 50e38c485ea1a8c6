"""The benchmark study's analysis on a hand-made gathered dataset: the controlled stretch, the
paper's values there and the share of credible turbulence-intensity estimates."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

pytest.importorskip("dask")

from robustwf.closed_loop import PAPER_TABLE_MW  # noqa: E402
from robustwf.studies import benchmark  # noqa: E402
from robustwf.studies.common import window_labels  # noqa: E402


def _gathered(est_ti: np.ndarray) -> xr.Dataset:
    study = benchmark.make_study("full")
    controllers = study.dims["controller"]
    seeds = study.dims["seed"][:3]
    windows = study.output_coords["window"]
    power = np.full((len(controllers), len(seeds), len(windows)), 10e6)
    power[controllers.index("robust")] *= 1.05
    ds = xr.Dataset(
        {"window_power_W": (("controller", "seed", "window"), power),
         "est_turbulence_intensity": (("controller", "seed", "update"), est_ti)},
        coords={"controller": controllers, "seed": seeds, "window": windows,
                "update": [0, 1, 2]},
        attrs={"study": json.dumps(study.config())})
    return ds


def test_controlled_stretch_and_ti_share():
    study = benchmark.make_study("full")
    labels = study.output_coords["window"]
    assert window_labels([benchmark.CONTROLLED_WINDOW])[0] in labels
    est = np.full((5, 3, 3), np.nan)  # greedy, open-loop, closed-loop, robust, lut
    est[2] = 0.06 + np.array([[0.0, 0.01, 0.05], [0.02, -0.029, 0.0], [0.1, 0.0, 0.0]])
    est[3] = 0.2
    est[1] = 0.06  # open loop's fixed TI, not an estimate
    out = benchmark.analyse(_gathered(est))
    assert float(out["true_turbulence_intensity"]) == pytest.approx(0.06)
    share = out["ti_within_band"]
    assert float(share.sel(controller="closed-loop")) == pytest.approx(7 / 9)
    assert float(share.sel(controller="robust")) == 0.0
    assert np.isnan(float(share.sel(controller="greedy")))
    assert np.isnan(float(share.sel(controller="open-loop")))
    gain = out["gain_mean_pct"].sel(controller="robust", window="900-1800")
    assert float(gain) == pytest.approx(5.0)
    paper = out["paper_power_W"].sel(controller="greedy", window="900-1800")
    assert float(paper) == pytest.approx(1e6 * np.mean(PAPER_TABLE_MW["greedy"][2:5]))
    text = benchmark.summary(_gathered(est), out)
    assert "900-1800" in text and "closed-loop 78 %" in text
