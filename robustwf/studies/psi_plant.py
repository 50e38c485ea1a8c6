"""``psi-plant``: the controller with the paper's Psi against the controller with Psi calibrated
to the plant itself (issue 15, item 5: the cycle closed on the plant).

Grid: ``psi`` (``paper``: the case's parameter set; ``plant``: fitted by
:func:`robustwf.calibration.calibrate` to the paper's calibration set generated from the
emulator plant's own steady flow, :func:`robustwf.plant.calibration_set.plant_slices`) x
``controller`` (greedy, closed-loop, robust) x ``seed``. Each case is one closed-loop run of
the acc2019 case on the emulator over the ZeroMQ link with the batch estimator
(:func:`robustwf.studies.common.closed_loop_case`); plant and controller seeds are the case's
seed, so both Psi face the same inflow. Greedy does not use Psi; it is run under both labels
(the same run, a check) so that each Psi's gains are over the greedy run of the same seed.

The plant-calibrated Psi is fitted once per worker process (a deterministic fit: fixed seed)
and stored as the case's ``psi_value`` output. The analysis gives, per Psi and controller, the
whole-run and controlled-window gains over greedy with 95 % intervals over seeds, and the
turbulence-intensity estimate at each update against the plant's truth (its run settings'
``turbulence_intensity``): mean error and the fraction of updates within +-3 points.

Windows: the greedy start, each control period, the controlled part, the whole run and, in
runs that cover it, 900-1800 s (the window of the issue's >= 5 % goal).

Sizes: ``tiny`` one seed of 400 s with an update at 200 s and a reduced calibration;
``medium`` 3 seeds and ``full`` 10 seeds of the paper's 2000 s runs (updates at 600, 1200,
1800 s), the calibration on 21 x 9 points per slice.
"""

from __future__ import annotations

import dataclasses
import functools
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

__all__ = ["CONTROLLERS", "PSI", "TI_TOLERANCE", "analyse", "figures", "make_study",
           "plant_psi", "run_case", "summary"]

#: the compared parameter sets
PSI = ("paper", "plant")
#: the controllers run under each
CONTROLLERS = ("greedy", "closed-loop", "robust")
#: an update's TI estimate counts as right within this many points of the truth [-]
TI_TOLERANCE = 0.03
_NAMES = ("alpha", "beta", "ka", "kb", "ad", "bd")
_PERIOD_S = 600.0
#: the window of the issue's goal for the robust controller's gain (>= 5 %) [s]
_ISSUE_WINDOW_S = (900.0, 1800.0)

_SIZES: dict[str, dict[str, Any]] = {
    "tiny": {"seeds": [0], "duration_s": 400.0, "first_update_s": 200.0,
             "calibration": {"grid": [11, 6], "popsize": 6, "maxiter": 30}},
    "medium": {"seeds": [0, 1, 2], "duration_s": 2000.0, "first_update_s": 600.0,
               "calibration": {"grid": [21, 9], "popsize": 10, "maxiter": 100}},
    "full": {"seeds": list(range(10)), "duration_s": 2000.0, "first_update_s": 600.0,
             "calibration": {"grid": [21, 9], "popsize": 10, "maxiter": 100}},
}


@functools.lru_cache(maxsize=4)
def plant_psi(case: str, grid: tuple[int, int], popsize: int, maxiter: int,
              seed: int = 0) -> tuple[Any, float, float]:
    """Psi of the case's model fitted to the emulator plant's calibration set (once per
    process).

    Parameters
    ----------
    case
        Case name.
    grid
        Lateral and vertical points per slice [-].
    popsize, maxiter, seed
        Of :func:`robustwf.calibration.calibrate`.

    Returns
    -------
    tuple
        The fitted parameters, the fit's RMSE and the starting (case's Psi) RMSE [m/s].
    """
    from robustwf.calibration import calibrate
    from robustwf.plant.calibration_set import CalibrationSetSpec, plant_slices

    c = cached_case(case)
    ti = float(c.inflow.arrays()[2][0])
    spec = CalibrationSetSpec(
        turbulence_intensities=tuple(sorted({round(ti, 6), 0.10 if abs(ti - 0.10) > 1e-9
                                             else 0.06})),
        y_D=(-2.0, 2.0, int(grid[0])), z_D=(-0.5, 1.0, int(grid[1])))
    ds = plant_slices("emulator", c, spec)
    r = calibrate(ds, model=c.model, popsize=int(popsize), maxiter=int(maxiter), seed=seed)
    return r.params, float(r.rmse), float(r.rmse_initial)


def run_case(psi: str, controller: str, seed: int, *, case: str, emulator: dict[str, Any],
             schedule: dict[str, float], windows: list[list[float]], n_updates: int,
             calibration: dict[str, Any]) -> dict[str, Any]:
    """One controller with one Psi on one seed.

    Parameters
    ----------
    psi
        ``"paper"`` (the case's parameters) or ``"plant"`` (:func:`plant_psi`).
    controller
        Variant (greedy, closed-loop, robust).
    seed
        Plant and controller seed.
    case
        Case name.
    emulator
        Emulator settings (``duration_s``, ``dt_s`` [s]).
    schedule
        ``first_update_s``, ``control_period_s`` [s].
    windows
        Averaging windows [s].
    n_updates
        Controller updates per run.
    calibration
        ``grid`` [NY, NZ], ``popsize``, ``maxiter`` of the plant fit.

    Returns
    -------
    dict
        The outputs of :func:`robustwf.studies.common.closed_loop_case`, ``psi_value`` (param,)
        [paper units], ``psi_rmse_m_s`` (the fit's RMSE on the plant's set; NaN for the
        paper's Psi) and ``true_turbulence_intensity`` [-].
    """
    from robustwf.plant.registry import plant_settings_from_case
    from robustwf.wake.models import get_model

    c = cached_case(case)
    rmse = float("nan")
    if psi == "plant":
        params, rmse, _ = plant_psi(case, tuple(calibration["grid"]),
                                    int(calibration["popsize"]), int(calibration["maxiter"]))
        c = dataclasses.replace(c, model=get_model(c.model.name, params))
    elif psi != "paper":
        from robustwf.errors import InputError

        raise InputError("psi", f"one of {PSI}", psi)
    out = closed_loop_case(c, controller, int(seed), [tuple(w) for w in windows],
                           emulator=emulator, controller=schedule,
                           n_expected_updates=n_updates)
    run, _ = plant_settings_from_case(c.sections, "emulator", **emulator)
    out["psi_value"] = np.array([float(getattr(c.model.params, n)) for n in _NAMES])
    out["psi_rmse_m_s"] = rmse
    out["true_turbulence_intensity"] = float(run.turbulence_intensity)
    return out


def make_study(size: str = "tiny") -> Study:
    """The study at ``size`` (see the module docstring).

    Parameters
    ----------
    size
        ``tiny``, ``medium`` or ``full``.
    """
    check_size(size, _SIZES)
    cfg = _SIZES[size]
    duration, first = cfg["duration_s"], cfg["first_update_s"]
    windows = control_windows(duration, first, _PERIOD_S)
    if first <= _ISSUE_WINDOW_S[0] and duration >= _ISSUE_WINDOW_S[1]:
        windows.append(_ISSUE_WINDOW_S)
    n_u = n_updates(duration, first, _PERIOD_S)
    n_t = cached_case("acc2019").n_turbines
    return Study(
        name="psi_plant",
        run_case="robustwf.studies.psi_plant:run_case",
        dims={"psi": list(PSI), "controller": list(CONTROLLERS), "seed": cfg["seeds"]},
        settings={"case": "acc2019", "emulator": {"duration_s": duration, "dt_s": 0.5},
                  "schedule": {"first_update_s": first, "control_period_s": _PERIOD_S},
                  "windows": [list(w) for w in windows], "n_updates": n_u,
                  "calibration": dict(cfg["calibration"])},
        output_dims={"window_power_W": ("window",), "yaw_deg": ("update", "turbine"),
                     "psi_value": ("param",), **{k: ("update",) for k in UPDATE_OUTPUTS}},
        output_coords={"window": window_labels(windows), "update": list(range(n_u)),
                       "turbine": list(range(n_t)), "param": list(_NAMES)},
        units={**UNITS, "psi_rmse_m_s": "m/s", "true_turbulence_intensity": "1"},
        size=size,
        description="The controller with the paper's Psi against the controller with Psi "
                    "calibrated to the emulator plant's own steady flow (acc2019, batch "
                    "estimator, ZeroMQ link), over seeds: gains over greedy and the TI "
                    "estimate against the plant's truth.",
    )


def _whole_run(ds: xr.Dataset) -> str:
    """Label of the window of the whole run."""
    settings = json.loads(ds.attrs["study"])["settings"]
    return f"0-{settings['emulator']['duration_s']:g}"


def _controlled(ds: xr.Dataset) -> str:
    """Label of the window from the first update to the end."""
    settings = json.loads(ds.attrs["study"])["settings"]
    return (f"{settings['schedule']['first_update_s']:g}-"
            f"{settings['emulator']['duration_s']:g}")


def analyse(ds: xr.Dataset) -> xr.Dataset:
    """Gains over greedy [%] per Psi with 95 % intervals, and the TI estimate's error.

    Parameters
    ----------
    ds
        The gathered results of the study (:func:`robustwf.studies.runner.gather`).

    Returns
    -------
    xarray.Dataset
        ``gain_pct`` (psi, controller, seed, window) and ``gain_mean_pct``,
        ``gain_ci_low_pct``, ``gain_ci_high_pct`` (psi, controller, window);
        ``ti_error_mean_pts`` (mean estimate minus truth [points]) and ``ti_within_fraction``
        (updates within +-3 points [-]) and ``ti_updates`` (psi, controller);
        ``psi_value`` (psi, param) and ``psi_rmse_m_s`` (psi).
    """
    p = ds["window_power_W"]
    gain = 100.0 * (p / p.sel(controller="greedy") - 1.0)
    gci = mean_ci(gain, "seed")
    err = ds["est_turbulence_intensity"] - ds["true_turbulence_intensity"]
    finite = np.isfinite(err)
    within = (np.abs(err) <= TI_TOLERANCE + 1e-12).where(finite)
    n = finite.sum(("seed", "update"))
    out = xr.Dataset({
        "gain_pct": gain.assign_attrs(units="%"),
        "gain_mean_pct": gci["mean"].assign_attrs(units="%"),
        "gain_ci_low_pct": gci["ci_low"].assign_attrs(units="%"),
        "gain_ci_high_pct": gci["ci_high"].assign_attrs(units="%"),
        "n_seeds": gci["n"],
        "ti_error_mean_pts": (100.0 * err.mean(("seed", "update"))).assign_attrs(units="%"),
        "ti_within_fraction": (within.sum(("seed", "update")) / n.where(n > 0)).assign_attrs(
            units="1"),
        "ti_updates": n,
        "psi_value": ds["psi_value"].isel(controller=0).mean("seed"),
        "psi_rmse_m_s": ds["psi_rmse_m_s"].isel(controller=0).mean("seed"),
    }, attrs={"confidence_level": 0.95, "ti_tolerance": TI_TOLERANCE})
    return out


def figures(ds: xr.Dataset, analysis: xr.Dataset, folder: str | Path) -> list[Path]:
    """``psi_plant_gains.png``: whole-run gain over greedy per controller and Psi (95 % CI).

    Parameters
    ----------
    ds
        The gathered results of the study (:func:`robustwf.studies.runner.gather`).
    analysis
        What :func:`analyse` returned.
    folder
        Folder of the images.
    """
    window = _whole_run(ds)
    controllers = [c for c in ds["controller"].values if c != "greedy"]
    fig, ax = new_figure(figsize=(6, 4))
    x = np.arange(len(controllers))
    width = 0.8 / ds.sizes["psi"]
    for i, psi in enumerate(ds["psi"].values):
        sel = {"psi": psi, "window": window}
        m = np.array([float(analysis["gain_mean_pct"].sel(controller=c, **sel))
                      for c in controllers])
        lo = np.array([float(analysis["gain_ci_low_pct"].sel(controller=c, **sel))
                       for c in controllers])
        hi = np.array([float(analysis["gain_ci_high_pct"].sel(controller=c, **sel))
                       for c in controllers])
        yerr = np.where(np.isfinite([m - lo, hi - m]), [m - lo, hi - m], 0.0)
        ax.bar(x + i * width, m, width, yerr=yerr, capsize=3, color=f"C{i}",
               label=f"Psi: {psi}")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xticks(x + width * (ds.sizes["psi"] - 1) / 2)
    ax.set_xticklabels(controllers)
    ax.set_ylabel(f"whole-run gain over greedy [%] ({window} s)")
    ax.set_title(f"mean of {int(analysis['n_seeds'].max())} seed(s), 95 % CI", fontsize=9)
    ax.legend(fontsize=8)
    return [save_figure(fig, folder, "psi_plant_gains.png")]


def summary(ds: xr.Dataset, analysis: xr.Dataset) -> str:
    """Markdown: the two Psi, and per Psi and controller the gains and the TI estimate.

    Parameters
    ----------
    ds
        The gathered results of the study (:func:`robustwf.studies.runner.gather`).
    analysis
        What :func:`analyse` returned.
    """
    whole, controlled = _whole_run(ds), _controlled(ds)
    n = int(analysis["n_seeds"].max())
    lines = ["| Psi | " + " | ".join(_NAMES) + " | RMSE on the plant's set [m/s] |",
             "|---|" + "---|" * (len(_NAMES) + 1)]
    for psi in ds["psi"].values:
        values = analysis["psi_value"].sel(psi=psi).values
        rmse = float(analysis["psi_rmse_m_s"].sel(psi=psi))
        lines.append(f"| {psi} | " + " | ".join(f"{v:.4g}" for v in values)
                     + f" | {'-' if not np.isfinite(rmse) else f'{rmse:.4f}'} |")

    def gain(psi: str, c: str, w: str) -> str:
        sel = {"psi": psi, "controller": c, "window": w}
        m = float(analysis["gain_mean_pct"].sel(**sel))
        lo = float(analysis["gain_ci_low_pct"].sel(**sel))
        hi = float(analysis["gain_ci_high_pct"].sel(**sel))
        if not np.isfinite(m):
            return "failed"
        return f"{m:+.2f}" + (f" [{lo:+.2f}, {hi:+.2f}]" if np.isfinite(lo) else "")

    issue = "{:g}-{:g}".format(*_ISSUE_WINDOW_S)
    extra = issue in list(ds["window"].values)
    lines += ["", f"Gains over greedy [%] (mean of {n} seed(s), 95 % CI) and the TI estimate "
              f"at each update against the plant's truth (fraction within "
              f"+-{100 * TI_TOLERANCE:g} points, mean error in points):", "",
              f"| Psi | controller | whole run {whole} s | controlled {controlled} s | "
              + (f"{issue} s | " if extra else "")
              + "TI within +-3 pts | TI error [pts] | updates |",
              "|---|---|---|---|" + ("---|" if extra else "") + "---|---|---|"]
    for psi in ds["psi"].values:
        for c in ds["controller"].values:
            if c == "greedy":
                continue
            frac = float(analysis["ti_within_fraction"].sel(psi=psi, controller=c))
            bias = float(analysis["ti_error_mean_pts"].sel(psi=psi, controller=c))
            k = int(analysis["ti_updates"].sel(psi=psi, controller=c))
            lines.append(f"| {psi} | {c} | {gain(psi, c, whole)} | {gain(psi, c, controlled)}"
                         + (f" | {gain(psi, c, issue)}" if extra else "")
                         + f" | {frac:.2f} | {bias:+.1f} | {k} |")
    n_failed = int(ds.attrs.get("n_failed", 0))
    if n_failed:
        lines += ["", f"{n_failed} case(s) failed; see the `error` variable."]
    return "\n".join(lines)
