"""``benchmark``: the paper's comparison of greedy, open-loop, closed-loop deterministic and
closed-loop robust control, and of the lookup-table baseline (``lut``), over several seeds of
the plant emulator.

Grid: ``controller`` (:data:`robustwf.control.VARIANTS`) x ``seed``. Each case is one closed-loop
run of the acc2019 case over the ZeroMQ link with the batch estimator (as
:func:`robustwf.closed_loop.run_benchmark`, one seed per case). The analysis gives the paper's
table (mean farm power per window [MW], ours against the LES values of Doekemeijer et al. 2019)
with the mean over seeds, the gain over greedy on the same seed and its 95 % interval. With the
paper's schedule the windows are the paper's plus the controlled stretch 900-1800 s (the three
windows after the first wake has travelled; the paper's value there is the mean of its three
300-s windows). The analysis also counts the updates whose turbulence-intensity estimate lies
within +-3 points of the plant's true ambient value.

Closed loop against the lookup table: the ``lut`` controller (:mod:`robustwf.control`: the yaw
of a robust table, built once per worker from the controller's surrogate, for the same
estimated Xi) runs on the same seeds, so the analysis pairs them: per seed and window the
difference of the gains over greedy, closed-loop - lut and robust - lut [percentage points of
greedy's power], and its mean over seeds with a 95 % Student-t interval (``vs_lut_*``).

Sizes: ``tiny`` one seed of 400 s runs with an update at 200 s; ``medium`` 3 seeds and
``full`` 10 seeds of the paper's 2000 s runs (updates at 600, 1200, 1800 s).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from robustwf.plotting import new_figure
from robustwf.studies.common import (
    cached_case,
    check_size,
    closed_loop_case,
    control_windows,
    mean_ci,
    n_updates,
    save_figure,
    window_labels,
)
from robustwf.studies.runner import Study
from robustwf.studies.sigma_sweep import UNITS, UPDATE_OUTPUTS

__all__ = ["analyse", "figures", "make_study", "run_case", "summary"]

_SIZES: dict[str, dict[str, Any]] = {
    "tiny": {"seeds": [0], "duration_s": 400.0, "first_update_s": 200.0},
    "medium": {"seeds": [0, 1, 2], "duration_s": 2000.0, "first_update_s": 600.0},
    "full": {"seeds": list(range(10)), "duration_s": 2000.0, "first_update_s": 600.0},
}
_PERIOD_S = 600.0
#: the controlled stretch of the paper's schedule [s]: after the first update's wakes arrived
CONTROLLED_WINDOW = (900.0, 1800.0)
#: half-width of the turbulence-intensity accuracy band [-] (3 points)
TI_BAND = 0.03
#: the variants that estimate the ambient state (open loop uses its fixed, wrong one; lut
#: looks its table up for the estimate by default)
ESTIMATING = ("closed-loop", "robust", "lut")
#: the baseline of the paired comparison, and the controllers compared with it
BASELINE, AGAINST_BASELINE = "lut", ("closed-loop", "robust")


def run_case(controller: str, seed: int, *, case: str, emulator: dict[str, Any],
             schedule: dict[str, float], windows: list[list[float]], n_updates: int
             ) -> dict[str, float | np.ndarray]:
    """One controller on one seed; the outputs of
    :func:`robustwf.studies.common.closed_loop_case` with the farm-power time series.

    Parameters
    ----------
    controller
        Variant (greedy, open-loop, closed-loop, robust, lut).
    seed
        Plant and controller seed.
    case
        Case name.
    emulator
        Emulator settings (``duration_s`` [s]).
    schedule
        ``first_update_s``, ``control_period_s`` [s].
    windows
        Averaging windows [s].
    n_updates
        Controller updates per run.
    """
    return closed_loop_case(case, controller, int(seed), [tuple(w) for w in windows],
                            emulator=emulator, controller=schedule,
                            n_expected_updates=n_updates, time_series=True)


def make_study(size: str = "tiny", case: str = "acc2019") -> Study:
    """The benchmark at ``size`` (see the module docstring).

    Parameters
    ----------
    size
        ``tiny``, ``medium`` or ``full``.
    case
        The case (a shipped name or a YAML file): its farm, controller surrogate, estimator
        and plant settings (``acc2019_plant_calibrated``: the surrogate calibrated to the
        plant).
    """
    from robustwf.closed_loop import WINDOWS
    from robustwf.control import VARIANTS

    check_size(size, _SIZES)
    cfg = _SIZES[size]
    duration, first = cfg["duration_s"], cfg["first_update_s"]
    paper_schedule = duration == 2000.0 and first == 600.0
    windows = [*(tuple(w) for w in WINDOWS), CONTROLLED_WINDOW] if paper_schedule else (
        control_windows(duration, first, _PERIOD_S))
    n_u = n_updates(duration, first, _PERIOD_S)
    dt = 0.5
    n_t = cached_case(case).n_turbines
    return Study(
        name="benchmark",
        run_case="robustwf.studies.benchmark:run_case",
        dims={"controller": list(VARIANTS), "seed": cfg["seeds"]},
        settings={"case": str(case), "emulator": {"duration_s": duration, "dt_s": dt},
                  "schedule": {"first_update_s": first, "control_period_s": _PERIOD_S},
                  "windows": [list(w) for w in windows], "n_updates": n_u},
        output_dims={"window_power_W": ("window",), "yaw_deg": ("update", "turbine"),
                     "farm_power_W": ("time",), **{k: ("update",) for k in UPDATE_OUTPUTS}},
        output_coords={"window": window_labels(windows), "update": list(range(n_u)),
                       "turbine": list(range(n_t)),
                       "time": (np.arange(round(duration / dt)) * dt).tolist()},
        units={**UNITS, "farm_power_W": "W"},
        size=size,
        description="The paper's benchmark (greedy, open-loop, closed-loop deterministic, "
                    "closed-loop robust; batch estimator) and the lookup-table baseline (lut) "
                    f"on the plant emulator over the ZeroMQ link, over seeds (case {case}).",
    )


def analyse(ds: xr.Dataset) -> xr.Dataset:
    """Window means over seeds [W] and gains over greedy [%], with 95 % intervals, and the
    paper's values.

    Parameters
    ----------
    ds
        The gathered results of the study (:func:`robustwf.studies.runner.gather`).

    Returns
    -------
    xarray.Dataset
        ``power_mean_W``, ``power_ci_low_W``, ``power_ci_high_W`` (controller, window);
        ``gain_pct`` (controller, seed, window) and ``gain_mean_pct``, ``gain_ci_low_pct``,
        ``gain_ci_high_pct`` (controller, window); ``ti_within_band`` (controller): the
        fraction of updates over all seeds whose TI estimate is within :data:`TI_BAND` of the
        plant's true ambient TI (``true_turbulence_intensity``; NaN for the variants that do
        not estimate); ``paper_power_W`` and ``paper_gain_pct`` (controller, window) where the
        windows are the paper's (NaN for ``lut``, which the paper did not run). With a ``lut``
        row: ``vs_lut_pct`` (against, seed, window), the paired difference of the gains over
        greedy of closed-loop and robust and lut's on the same seed [percentage points], and
        ``vs_lut_mean_pct``, ``vs_lut_ci_low_pct``, ``vs_lut_ci_high_pct`` (against, window),
        its mean over seeds with a 95 % interval (NaN with fewer than two seeds).
    """

    p = ds["window_power_W"]
    ci = mean_ci(p, "seed")
    gain = 100.0 * (p / p.sel(controller="greedy") - 1.0)
    gci = mean_ci(gain, "seed")
    out = xr.Dataset({
        "power_mean_W": ci["mean"].assign_attrs(units="W"),
        "power_ci_low_W": ci["ci_low"].assign_attrs(units="W"),
        "power_ci_high_W": ci["ci_high"].assign_attrs(units="W"),
        "gain_pct": gain.assign_attrs(units="%"),
        "gain_mean_pct": gci["mean"].assign_attrs(units="%"),
        "gain_ci_low_pct": gci["ci_low"].assign_attrs(units="%"),
        "gain_ci_high_pct": gci["ci_high"].assign_attrs(units="%"),
        "n_seeds": ci["n"],
    }, attrs={"confidence_level": 0.95})
    out.update(_against_baseline(gain))
    true_ti = _true_turbulence_intensity(ds)
    est = ds["est_turbulence_intensity"]
    n_est = est.count(("seed", "update"))
    within = (np.abs(est - true_ti) <= TI_BAND + 1e-12).sum(("seed", "update"))
    estimating = xr.DataArray([c in ESTIMATING for c in ds["controller"].values],
                              coords={"controller": ds["controller"]})
    out["ti_within_band"] = (within / n_est.where((n_est > 0) & estimating)).assign_attrs(
        units="1", band=TI_BAND)
    out["true_turbulence_intensity"] = xr.DataArray(true_ti, attrs={"units": "1"})
    paper = _paper_table(list(ds["window"].values), list(ds["controller"].values))
    if paper is not None:
        controllers = list(ds["controller"].values)
        out["paper_power_W"] = (("controller", "window"), paper, {"units": "W"})
        out["paper_gain_pct"] = (("controller", "window"),
                                 100.0 * (paper / paper[controllers.index("greedy")] - 1.0),
                                 {"units": "%"})
    return out


def _against_baseline(gain: xr.DataArray) -> dict[str, xr.DataArray]:
    """The paired differences of the gains [points] of :data:`AGAINST_BASELINE` and
    :data:`BASELINE` per seed, and their means with 95 % intervals; empty without both."""
    present = [c for c in AGAINST_BASELINE if c in gain["controller"].values]
    if BASELINE not in gain["controller"].values or not present:
        return {}
    diff = (gain.sel(controller=present) - gain.sel(controller=BASELINE, drop=True)).rename(
        controller="against")
    ci = mean_ci(diff, "seed")
    attrs = {"units": "%", "baseline": BASELINE,
             "long_name": "gain over greedy minus the baseline's, same seed [points]"}
    return {"vs_lut_pct": diff.assign_attrs(attrs),
            "vs_lut_mean_pct": ci["mean"].assign_attrs(attrs),
            "vs_lut_ci_low_pct": ci["ci_low"].assign_attrs(attrs),
            "vs_lut_ci_high_pct": ci["ci_high"].assign_attrs(attrs)}


def _true_turbulence_intensity(ds: xr.Dataset) -> float:
    """The plant's ambient TI [-] of the study (its emulator settings over the case's)."""
    from robustwf.plant.registry import plant_settings_from_case

    settings = json.loads(ds.attrs["study"])["settings"]
    run, _ = plant_settings_from_case(cached_case(settings["case"]).sections, "emulator",
                                      **settings["emulator"])
    return float(run.turbulence_intensity)


def _paper_table(labels: list[str], controllers: list[str]) -> np.ndarray | None:
    """The paper's farm power [W] (controller, window) for the paper's windows (and the
    controlled stretch: the mean of its three 300-s windows; NaN for a controller the paper did
    not run), or ``None`` for other windows."""
    from robustwf.closed_loop import PAPER_TABLE_MW, WINDOWS

    paper_labels = window_labels(WINDOWS)
    if not set(labels) <= {*paper_labels, *window_labels([CONTROLLED_WINDOW])}:
        return None
    inside = [i for i, (a, b) in enumerate(WINDOWS)
              if a >= CONTROLLED_WINDOW[0] and b <= CONTROLLED_WINDOW[1]]
    rows = []
    for c in controllers:
        if c not in PAPER_TABLE_MW:
            rows.append([np.nan] * len(labels))
            continue
        table = dict(zip(paper_labels, PAPER_TABLE_MW[c], strict=True))
        table[window_labels([CONTROLLED_WINDOW])[0]] = float(
            np.mean([PAPER_TABLE_MW[c][i] for i in inside]))
        rows.append([table[w] for w in labels])
    return np.array(rows) * 1e6


def figures(ds: xr.Dataset, analysis: xr.Dataset, folder: str | Path) -> list[Path]:
    """``benchmark_farm_power.png`` (seed 0, 50 s centred mean),
    ``benchmark_gains.png`` (gain per window with 95 % intervals, and the paper's) and, with a
    ``lut`` row, ``benchmark_vs_lut.png`` (the paired differences against lut).

    Parameters
    ----------
    ds
        The gathered results of the study (:func:`robustwf.studies.runner.gather`).
    analysis
        What :func:`analyse` returned.
    folder
        Folder of the images.
    """
    from robustwf.plotting import moving_average

    paths = []
    t = ds["time"].values
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    fig, ax = new_figure(figsize=(9, 4))
    sub = ds.isel(seed=0)
    for i, c in enumerate(ds["controller"].values):
        ax.plot(t, moving_average(sub["farm_power_W"].sel(controller=c).values, dt) / 1e6,
                color=f"C{i}", lw=1.0, label=str(c))
    for u in sub["update_time_s"].sel(controller="robust").values:
        if np.isfinite(u):
            ax.axvline(u, color="0.8", lw=0.8, zorder=0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("true farm power [MW] (50 s centred mean)")
    ax.set_title(f"benchmark, seed {int(sub['seed'])}", fontsize=9)
    ax.legend(fontsize=8)
    paths.append(save_figure(fig, folder, "benchmark_farm_power.png"))

    fig, ax = new_figure(figsize=(9, 4))
    windows = list(ds["window"].values)
    controllers = [c for c in ds["controller"].values if c != "greedy"]
    width = 0.8 / len(controllers)
    x = np.arange(len(windows))
    for i, c in enumerate(controllers):
        m = analysis["gain_mean_pct"].sel(controller=c).values
        lo = analysis["gain_ci_low_pct"].sel(controller=c).values
        hi = analysis["gain_ci_high_pct"].sel(controller=c).values
        err = np.vstack([m - lo, hi - m])
        ax.bar(x + i * width, m, width, yerr=np.where(np.isfinite(err), err, 0.0), capsize=3,
               color=f"C{i + 1}", label=f"{c} (ours)")
        if "paper_gain_pct" in analysis:
            ax.plot(x + i * width, analysis["paper_gain_pct"].sel(controller=c).values, "k_",
                    ms=14, mew=2, label="paper (LES)" if i == 0 else None)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xticks(x + width * (len(controllers) - 1) / 2)
    ax.set_xticklabels([f"{w} s" for w in windows], fontsize=8)
    ax.set_ylabel("gain over greedy [%]")
    ax.set_title(f"mean of {int(analysis['n_seeds'].max())} seed(s), 95 % CI", fontsize=9)
    ax.legend(fontsize=8)
    paths.append(save_figure(fig, folder, "benchmark_gains.png"))
    if "vs_lut_mean_pct" in analysis:
        paths.append(_figure_vs_lut(analysis, windows, folder))
    return paths


def _figure_vs_lut(analysis: xr.Dataset, windows: list[str], folder: str | Path) -> Path:
    """``benchmark_vs_lut.png``: the paired difference of the gains, closed-loop - lut and
    robust - lut, per window with its 95 % interval."""
    fig, ax = new_figure(figsize=(9, 4))
    against = [str(a) for a in analysis["against"].values]
    width = 0.8 / len(against)
    x = np.arange(len(windows))
    for i, a in enumerate(against):
        m, lo, hi = (analysis[f"vs_lut_{k}_pct"].sel(against=a).values
                     for k in ("mean", "ci_low", "ci_high"))
        err = np.vstack([m - lo, hi - m])
        ax.bar(x + i * width, m, width, yerr=np.where(np.isfinite(err), err, 0.0), capsize=3,
               color=f"C{2 + i}", label=f"{a} - {BASELINE}")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xticks(x + width * (len(against) - 1) / 2)
    ax.set_xticklabels([f"{w} s" for w in windows], fontsize=8)
    ax.set_ylabel(f"gain over greedy minus {BASELINE}'s [points]")
    ax.set_title(f"paired over {int(analysis['n_seeds'].max())} seed(s), 95 % CI", fontsize=9)
    ax.legend(fontsize=8)
    return save_figure(fig, folder, "benchmark_vs_lut.png")


def _interval(m: float, lo: float, hi: float) -> str:
    """``+1.2 [+0.3, +2.1]`` (the interval left out where it is NaN; ``failed`` for NaN)."""
    if not np.isfinite(m):
        return "failed"
    return f"{m:+.2f}" + (f" [{lo:+.2f}, {hi:+.2f}]" if np.isfinite(lo) else "")


def _baseline_lines(analysis: xr.Dataset, windows: list[str]) -> list[str]:
    """The table of closed-loop and robust against lut (empty without a lut row)."""
    if "vs_lut_mean_pct" not in analysis:
        return []
    against = [str(a) for a in analysis["against"].values]
    shown = [BASELINE, *against]
    lines = ["", (f"Closed loop against the lookup table ({BASELINE}), same seeds: gain over "
                  "greedy [%] of each, and the paired difference of the gains [points], mean "
                  "with its 95 % CI."), "",
             "| window [s] | " + " | ".join(f"{c} gain" for c in shown) + " | "
             + " | ".join(f"{a} - {BASELINE}" for a in against) + " |",
             "|---|" + "---|" * (len(shown) + len(against))]
    for w in windows:
        cells = [_interval(*(float(analysis[f"gain_{k}_pct"].sel(controller=c, window=w))
                             for k in ("mean", "ci_low", "ci_high"))) for c in shown]
        cells += [_interval(*(float(analysis[f"vs_lut_{k}_pct"].sel(against=a, window=w))
                              for k in ("mean", "ci_low", "ci_high"))) for a in against]
        lines.append(f"| {w} | " + " | ".join(cells) + " |")
    return lines


def summary(ds: xr.Dataset, analysis: xr.Dataset) -> str:
    """The paper's table: mean farm power [MW] (gain over greedy [%]) per window, ours / paper.

    Parameters
    ----------
    ds
        The gathered results of the study (:func:`robustwf.studies.runner.gather`).
    analysis
        What :func:`analyse` returned.
    """
    windows = list(ds["window"].values)
    controllers = list(ds["controller"].values)
    n = int(analysis["n_seeds"].max())
    lines = [(f"Mean true farm power per window [MW], mean of {n} seed(s); in brackets the gain "
             "over greedy [%] with its 95 % CI; after the slash the paper's LES value."), "",
             "| window [s] | " + " | ".join(controllers) + " |",
             "|---|" + "---|" * len(controllers)]
    for w in windows:
        row = []
        for c in controllers:
            m = float(analysis["power_mean_W"].sel(controller=c, window=w)) / 1e6
            text = "failed" if not np.isfinite(m) else f"{m:.2f}"
            if c != "greedy" and np.isfinite(m):
                g = float(analysis["gain_mean_pct"].sel(controller=c, window=w))
                lo = float(analysis["gain_ci_low_pct"].sel(controller=c, window=w))
                hi = float(analysis["gain_ci_high_pct"].sel(controller=c, window=w))
                text += f" ({g:+.1f}" + (f" [{lo:+.1f}, {hi:+.1f}]" if np.isfinite(lo) else "") \
                    + ")"
            if "paper_power_W" in analysis:
                paper = float(analysis["paper_power_W"].sel(controller=c, window=w)) / 1e6
                text += f" / {paper:.2f}" if np.isfinite(paper) else " / -"
            row.append(text)
        lines.append(f"| {w} | " + " | ".join(row) + " |")
    lines += _baseline_lines(analysis, windows)
    settings = json.loads(ds.attrs["study"])["settings"]
    lines += ["", (f"Runs of {settings['emulator']['duration_s']:g} s, updates from "
              f"{settings['schedule']['first_update_s']:g} s every "
              f"{settings['schedule']['control_period_s']:g} s.")]
    band = float(analysis["ti_within_band"].attrs["band"])
    truth = float(analysis["true_turbulence_intensity"])
    shares = [f"{c} {100 * float(analysis['ti_within_band'].sel(controller=c)):.0f} %"
              for c in controllers if np.isfinite(analysis["ti_within_band"].sel(controller=c))]
    if shares:
        lines += ["", (f"Updates with the TI estimate within +-{100 * band:.0f} points of the "
                  f"plant's {100 * truth:.0f} %: " + ", ".join(shares) + ".")]
    n_failed = int(ds.attrs.get("n_failed", 0))
    if n_failed:
        lines += ["", f"{n_failed} case(s) failed; see the `error` variable."]
    return "\n".join(lines)
