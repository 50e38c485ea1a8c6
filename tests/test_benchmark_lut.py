"""The benchmark study's comparison with the lookup table: closed-loop and robust against lut,
the paired difference of the gains per seed and its 95 % interval, on a hand-made gathered
dataset of four seeds."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr
from scipy import stats

pytest.importorskip("dask")

from robustwf.studies import benchmark  # noqa: E402

#: gains over greedy [-] per seed: lut, closed-loop and robust move together across seeds (the
#: same inflow), so the paired difference is far tighter than the gains
GAINS = {"lut": [0.01, 0.04, -0.02, 0.03], "closed-loop": [0.02, 0.05, -0.01, 0.045],
         "robust": [0.015, 0.035, -0.025, 0.02], "open-loop": [0.0, 0.0, 0.0, 0.0]}


def _gathered(power_lut_seed3: float | None = None) -> xr.Dataset:
    study = benchmark.make_study("full")
    controllers = study.dims["controller"]
    assert "lut" in controllers
    seeds = study.dims["seed"][:4]
    windows = study.output_coords["window"]
    greedy = 10e6 * (1 + 0.1 * np.arange(len(seeds)))  # seeds differ in the greedy power
    power = np.empty((len(controllers), len(seeds), len(windows)))
    for i, c in enumerate(controllers):
        g = np.zeros(len(seeds)) if c == "greedy" else np.array(GAINS[c])
        power[i] = (greedy * (1 + g))[:, None]
    if power_lut_seed3 is not None:
        power[controllers.index("lut"), 3] = power_lut_seed3
    return xr.Dataset(
        {"window_power_W": (("controller", "seed", "window"), power),
         "est_turbulence_intensity": (("controller", "seed", "update"),
                                      np.full((len(controllers), len(seeds), 3), 0.06))},
        coords={"controller": controllers, "seed": seeds, "window": windows,
                "update": [0, 1, 2]},
        attrs={"study": json.dumps(study.config())})


def test_paired_differences_against_lut_with_their_intervals():
    ds = _gathered()
    out = benchmark.analyse(ds)
    w = "900-1800"
    assert list(out["against"].values) == ["closed-loop", "robust"]
    for c in ("closed-loop", "robust"):
        diff = 100 * (np.array(GAINS[c]) - np.array(GAINS["lut"]))
        np.testing.assert_allclose(out["vs_lut_pct"].sel(against=c, window=w), diff,
                                   atol=1e-9)
        half = stats.t.ppf(0.975, 3) * diff.std(ddof=1) / 2.0
        assert float(out["vs_lut_mean_pct"].sel(against=c, window=w)) == pytest.approx(
            diff.mean())
        assert float(out["vs_lut_ci_low_pct"].sel(against=c, window=w)) == pytest.approx(
            diff.mean() - half)
        assert float(out["vs_lut_ci_high_pct"].sel(against=c, window=w)) == pytest.approx(
            diff.mean() + half)
        # pairing: the interval of the difference is narrower than either gain's
        width = float(out["vs_lut_ci_high_pct"].sel(against=c, window=w)
                      - out["vs_lut_ci_low_pct"].sel(against=c, window=w))
        gain_width = float(out["gain_ci_high_pct"].sel(controller=c, window=w)
                           - out["gain_ci_low_pct"].sel(controller=c, window=w))
        assert width < 0.5 * gain_width
    assert float(out["gain_mean_pct"].sel(controller="lut", window=w)) == pytest.approx(1.5)
    # closed-loop beats lut on every seed: its interval excludes 0; robust's does not
    assert float(out["vs_lut_ci_low_pct"].sel(against="closed-loop", window=w)) > 0
    assert float(out["vs_lut_ci_low_pct"].sel(against="robust", window=w)) < 0
    # lut has no paper value and estimates (its TI counted)
    assert np.isnan(float(out["paper_power_W"].sel(controller="lut", window=w)))
    assert float(out["ti_within_band"].sel(controller="lut")) == 1.0
    text = benchmark.summary(ds, out)
    assert "| lut gain | closed-loop gain | robust gain | closed-loop - lut | robust - lut |" \
        in text
    # the comparison table's row (the paper's table has "/ -" for lut): cells lut, closed-loop,
    # robust, closed-loop - lut, robust - lut
    row = next(line for line in text.splitlines()
               if line.startswith(f"| {w} |") and "/ -" not in line)
    cells = [c.strip() for c in row.strip("|").split("|")][1:]
    mean_diff = float(out["vs_lut_mean_pct"].sel(against="closed-loop", window=w))
    assert cells[0].startswith("+1.50 [") and cells[3].startswith(f"{mean_diff:+.2f} [")


def test_a_failed_lut_seed_leaves_its_pair_out():
    out = benchmark.analyse(_gathered(power_lut_seed3=np.nan))
    w = "0-2000"
    diff = 100 * (np.array(GAINS["robust"]) - np.array(GAINS["lut"]))[:3]
    assert float(out["vs_lut_mean_pct"].sel(against="robust", window=w)) == pytest.approx(
        diff.mean())
    assert int(out["n_seeds"].sel(controller="robust", window=w)) == 4


def test_without_lut_no_comparison():
    ds = _gathered().sel(controller=["greedy", "closed-loop", "robust"])
    out = benchmark.analyse(ds)
    assert "vs_lut_mean_pct" not in out
    assert "lut" not in benchmark.summary(ds, out)


def test_the_paired_comparison_has_its_figure(tmp_path):
    pytest.importorskip("matplotlib")
    ds = _gathered()
    t = np.arange(800) * 0.5
    ds["farm_power_W"] = (("controller", "seed", "time"),
                          np.full(ds["window_power_W"].shape[:2] + t.shape, 10e6))
    ds = ds.assign_coords(time=t)
    ds["update_time_s"] = (("controller", "seed", "update"),
                           np.full(ds["est_turbulence_intensity"].shape, 600.0))
    paths = benchmark.figures(ds, benchmark.analyse(ds), tmp_path)
    assert [p.name for p in paths] == ["benchmark_farm_power.png", "benchmark_gains.png",
                                       "benchmark_vs_lut.png"]
    assert all(p.stat().st_size > 0 for p in paths)
