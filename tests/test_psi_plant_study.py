"""The ``psi-plant`` study (issue 15, item 5): its grid, and its analysis on a gathered dataset
with known numbers (the closed-loop runs themselves are in the slow tiny end-to-end test of
tests/test_study.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

from robustwf.errors import InputError
from robustwf.studies import STUDIES, get_study, psi_plant


def test_registered_with_its_grid():
    assert STUDIES["psi-plant"] == "robustwf.studies.psi_plant"
    study = get_study("psi-plant", "medium")
    assert study.dims == {"psi": ["paper", "plant"],
                          "controller": ["greedy", "closed-loop", "robust"], "seed": [0, 1, 2]}
    assert study.settings["n_updates"] == 3
    assert len(get_study("psi-plant", "full").dims["seed"]) == 10


def _gathered() -> xr.Dataset:
    """A gathered study: 2 Psi x 3 controllers x 2 seeds x 2 updates, known powers and TI."""
    study = get_study("psi-plant", "tiny")
    windows = study.output_coords["window"]
    psi, ctrl, seeds = ["paper", "plant"], ["greedy", "closed-loop", "robust"], [0, 1]
    power = np.full((2, 3, 2, len(windows)), 10e6)
    power[:, 1] *= 1.01  # closed loop +1 %
    power[0, 2] *= 1.02  # robust +2 % with the paper's Psi ...
    power[1, 2, 0] *= 1.03  # ... +3 % and +5 % with the plant's
    power[1, 2, 1] *= 1.05
    ti = np.full((2, 3, 2, 2), np.nan)
    # (seed, update) per Psi and controller; truth 0.06, within means |error| <= 0.03
    ti[0, 1] = [[0.20, 0.18], [0.25, 0.30]]  # paper, closed loop: none within
    ti[0, 2] = [[0.085, 0.07], [0.25, 0.20]]  # paper, robust: 2 of 4
    ti[1, 1] = [[0.07, 0.09], [0.061, 0.05]]  # plant, closed loop: all (0.09 on the edge)
    ti[1, 2] = [[0.06, np.nan], [0.20, 0.06]]  # plant, robust: 2 of 3 (one update missing)
    return xr.Dataset(
        {"window_power_W": (("psi", "controller", "seed", "window"), power),
         "est_turbulence_intensity": (("psi", "controller", "seed", "update"), ti),
         "true_turbulence_intensity": (("psi", "controller", "seed"),
                                       np.full((2, 3, 2), 0.06)),
         "psi_value": (("psi", "controller", "seed", "param"), np.ones((2, 3, 2, 6))),
         "psi_rmse_m_s": (("psi", "controller", "seed"), np.full((2, 3, 2), 0.05)),
         "error": (("psi", "controller", "seed"), np.full((2, 3, 2), ""))},
        coords={"psi": psi, "controller": ctrl, "seed": seeds, "window": windows,
                "update": [0, 1], "param": list(psi_plant._NAMES)},
        attrs={"study": json.dumps({"settings": study.settings})})


def test_analysis_gains_and_ti_fraction():
    ds = _gathered()
    a = psi_plant.analyse(ds)
    whole = psi_plant._whole_run(ds)
    assert whole == "0-400"
    g = a["gain_mean_pct"].sel(window=whole)
    assert float(g.sel(psi="paper", controller="robust")) == pytest.approx(2.0)
    assert float(g.sel(psi="plant", controller="robust")) == pytest.approx(4.0)
    assert float(g.sel(psi="plant", controller="greedy")) == 0.0
    lo = float(a["gain_ci_low_pct"].sel(window=whole, psi="plant", controller="robust"))
    assert lo < 4.0  # two different seeds: an interval
    frac = a["ti_within_fraction"]
    assert float(frac.sel(psi="paper", controller="robust")) == 0.5
    assert float(frac.sel(psi="paper", controller="closed-loop")) == 0.0
    assert float(frac.sel(psi="plant", controller="closed-loop")) == 1.0
    assert float(frac.sel(psi="plant", controller="robust")) == pytest.approx(2 / 3)
    assert int(a["ti_updates"].sel(psi="plant", controller="robust")) == 3
    assert float(a["ti_error_mean_pts"].sel(psi="plant", controller="closed-loop")) == (
        pytest.approx((1.0 + 3.0 + 0.1 - 1.0) / 4))
    text = psi_plant.summary(ds, a)
    assert "| plant | robust | +4.00" in text and "| paper | closed-loop |" in text


def test_run_case_refuses_an_unknown_psi():
    with pytest.raises(InputError, match="psi"):
        psi_plant.run_case("les", "greedy", 0, case="acc2019", emulator={}, schedule={},
                           windows=[[0, 1]], n_updates=0, calibration={})
