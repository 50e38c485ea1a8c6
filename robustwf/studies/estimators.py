"""``estimators``: batch weighted least squares against the UKF against the fused wind direction
alone, on measurements with a known truth.

Grid: ``estimator`` (``batch``, ``ukf``, ``wind-direction``) x ``plant`` x
``direction_noise_tau_s`` x ``seed``.

``plant``
    ``surrogate``: turbine powers from the controller's own surrogate
    (:func:`robustwf.estimation.synthetic_series`, white power noise of 50 kW), no model
    error. ``emulator``: the plant emulator (``floris-gauss`` physics, Ornstein-Uhlenbeck
    inflow, rotor turbulence, 1 % power noise; see :mod:`robustwf.plant.emulator`) stepped
    without the link at yaw 0: model mismatch and a varying truth.
Step change
    Halfway through the run the free-stream wind speed steps up by ``step_wind_speed`` [m/s]
    and the wind direction by ``step_direction`` [deg] (on the emulator: added to its inflow
    realisation, so the step is advected through the farm). The turbulence intensity stays
    at 6 %.
Direction readings
    Each turbine reads the true farm-wide direction plus noise of 6 deg standard deviation,
    white (``direction_noise_tau_s = 0``) or an Ornstein-Uhlenbeck process of that time scale
    [s] (errors correlated over a window, as the 2019 tutorial assumes of blade-load
    estimates).

Metrics per state component (``state``: wind speed [m/s], turbulence intensity [-], direction
[deg]), over the evaluation times (after ``burn_in_s`` and outside the ``settle_s`` after the
step): ``bias``, ``rmse``; ``settling_time_s``, the time after the step until the error stays
within ``tolerance``; ``coverage``, the fraction of evaluation times with the truth inside the
estimate's 95 % interval (nominal 0.95); ``nes``, the mean normalised error squared
``err**2 / std**2`` (nominal 1). Components an estimator does not estimate (the fused direction's
speed and turbulence intensity) are NaN. Cost: wall time per ``update`` call, mean and 99th
percentile [s] (the batch refits on about one call in ``batch_refit_s / dt_s``, so its 99th
percentile is the cost of a fit), leaving out the first five calls (compilation, caches).

The batch estimator refits every ``batch_refit_s`` [s] over the case's 300 s window (the
controller fits once per 600 s control period; a frequent refit shows its own response).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from robustwf.errors import InputError
from robustwf.plotting import new_figure
from robustwf.studies.common import cached_case, check_size, mean_ci, save_figure
from robustwf.studies.runner import Study

__all__ = ["ESTIMATORS", "PLANTS", "STATES", "analyse", "figures", "make_study",
           "measurement_series", "run_case", "summary"]

#: estimators compared, by their registry name
ESTIMATORS = ("batch", "ukf", "wind-direction")
#: sources of the measurements
PLANTS = ("surrogate", "emulator")
#: state components, in the order of the ``state`` dimension
STATES = ("wind_speed", "turbulence_intensity", "wind_direction")

_COMMON = {"dt_s": 1.0, "wind_speed": 8.0, "turbulence_intensity": 0.06,
           "wind_direction": 270.0, "step_wind_speed": 1.0, "step_direction": 5.0,
           "direction_std_deg": 6.0, "power_std_W": 5.0e4, "batch_refit_s": 10.0,
           "tolerance": [0.25, 0.01, 1.5], "record_every_s": 5.0}

_SIZES: dict[str, dict[str, Any]] = {
    "tiny": {"grid": {"estimator": list(ESTIMATORS), "plant": ["surrogate"],
                      "direction_noise_tau_s": [0.0], "seed": [0]},
             "duration_s": 240.0, "burn_in_s": 30.0, "settle_s": 60.0},
    "medium": {"grid": {"estimator": list(ESTIMATORS), "plant": list(PLANTS),
                        "direction_noise_tau_s": [0.0, 60.0], "seed": [0, 1, 2, 3]},
               "duration_s": 1800.0, "burn_in_s": 300.0, "settle_s": 300.0},
    "full": {"grid": {"estimator": list(ESTIMATORS), "plant": list(PLANTS),
                      "direction_noise_tau_s": [0.0, 30.0, 120.0], "seed": list(range(10))},
             "duration_s": 2400.0, "burn_in_s": 300.0, "settle_s": 300.0},
}


def _ou_noise(rng: np.random.Generator, n_k: int, n_t: int, std: float, tau_s: float,
              dt_s: float) -> np.ndarray:
    """Noise (K, T) of standard deviation ``std``: white for ``tau_s = 0``, else a stationary
    Ornstein-Uhlenbeck process of time scale ``tau_s`` [s]."""
    if tau_s <= 0:
        return std * rng.standard_normal((n_k, n_t))
    phi = np.exp(-dt_s / tau_s)
    kick = std * np.sqrt(1.0 - phi**2)
    out = np.empty((n_k, n_t))
    x = std * rng.standard_normal(n_t)
    for k in range(n_k):
        out[k] = x
        x = phi * x + kick * rng.standard_normal(n_t)
    return out


def measurement_series(plant: str, seed: int, duration_s: float, direction_noise_tau_s: float,
                       *, case: str = "acc2019", dt_s: float = 1.0, wind_speed: float = 8.0,
                       turbulence_intensity: float = 0.06, wind_direction: float = 270.0,
                       step_wind_speed: float = 1.0, step_direction: float = 5.0,
                       direction_std_deg: float = 6.0, power_std_W: float = 5.0e4
                       ) -> xr.Dataset:
    """Turbine measurements at yaw 0 with a known truth and a step change halfway.

    Parameters
    ----------
    plant
        ``"surrogate"`` or ``"emulator"`` (module docstring).
    seed
        Seeds the inflow and every noise.
    duration_s, dt_s
        Length and time step of the series [s].
    direction_noise_tau_s
        Time scale of the direction readings' noise [s] (0: white).
    case
        Case name (farm and surrogate).
    wind_speed, turbulence_intensity, wind_direction
        Truth before the step [m/s], [-], [deg].
    step_wind_speed, step_direction
        Step at ``duration_s / 2`` [m/s], [deg].
    direction_std_deg
        Standard deviation of each turbine's direction reading [deg].
    power_std_W
        White power noise of the surrogate plant [W] (the emulator has its own, 1 %).

    Returns
    -------
    xarray.Dataset
        The series layout of :mod:`robustwf.estimation.series` (``power``, ``yaw``,
        ``wind_direction``) plus ``true_wind_speed``, ``true_turbulence_intensity`` and
        ``true_wind_direction`` (time).
    """
    from robustwf.estimation import synthetic_series

    if plant not in PLANTS:
        raise InputError("plant", f"one of {PLANTS}", plant)
    if not (duration_s > 0 and dt_s > 0):
        raise InputError("duration_s/dt_s", "positive durations [s]", (duration_s, dt_s))
    c = cached_case(case)
    n_t = c.n_turbines
    rng = np.random.default_rng([int(seed), 1 if plant == "surrogate" else 2])
    t = np.arange(0.0, duration_s, dt_s)
    after = t >= duration_s / 2
    if plant == "surrogate":
        u = wind_speed + step_wind_speed * after
        phi = wind_direction + step_direction * after
        ds = synthetic_series(c, t, u, turbulence_intensity, phi, yaw=0.0, rng=rng,
                              power_std_W=power_std_W, direction_std_deg=0.0)
        power = ds["power"].values
        truth_u, truth_phi = u, phi
    else:
        power, truth_u, truth_phi = _emulator_powers(c, int(seed), t.size, dt_s, wind_speed,
                                                     turbulence_intensity, wind_direction,
                                                     duration_s / 2, step_wind_speed,
                                                     step_direction)
    readings = truth_phi[:, None] + _ou_noise(rng, t.size, n_t, direction_std_deg,
                                              direction_noise_tau_s, dt_s)
    dims = ("time", "turbine")
    return xr.Dataset(
        {"power": (dims, power, {"units": "W"}),
         "yaw": (dims, np.zeros((t.size, n_t)), {"units": "deg"}),
         "wind_direction": (dims, readings % 360.0, {"units": "deg"}),
         "true_wind_speed": ("time", np.asarray(truth_u, dtype=float), {"units": "m/s"}),
         "true_turbulence_intensity": ("time", np.full(t.size, turbulence_intensity),
                                       {"units": "1"}),
         "true_wind_direction": ("time", np.asarray(truth_phi, dtype=float), {"units": "deg"})},
        coords={"time": ("time", t, {"units": "s"}), "turbine": np.arange(n_t)},
        attrs={"plant": plant, "seed": int(seed)})


def _emulator_powers(case: Any, seed: int, n_k: int, dt_s: float, wind_speed: float,
                     turbulence_intensity: float, wind_direction: float, step_time_s: float,
                     step_wind_speed: float, step_direction: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Measured powers (K, T) [W] of ``n_k`` emulator steps at yaw 0 (headings at the nominal
    direction), with the step [m/s, deg] added to its inflow realisation from
    ``step_time_s`` [s] on, and the farm-wide truth at the farm's upstream edge (K,)."""
    import dataclasses

    from robustwf.plant.base import RunSettings
    from robustwf.plant.emulator import PlantEmulator

    settings = RunSettings(duration_s=float(n_k * dt_s), dt_s=dt_s, wind_speed=wind_speed,
                           wind_direction=wind_direction,
                           turbulence_intensity=turbulence_intensity, seed=seed)
    plant = PlantEmulator(case.farm, settings)
    inflow = plant.inflow
    step = inflow.time_s >= step_time_s - 1e-9
    plant.inflow = dataclasses.replace(
        inflow, wind_speed=inflow.wind_speed + step_wind_speed * step,
        wind_direction=inflow.wind_direction + step_direction * step)
    power = np.empty((n_k, case.n_turbines))
    truth_u = np.empty(n_k)
    truth_phi = np.empty(n_k)
    for k in range(n_k):
        m = plant.step()
        power[k] = m["power_W"]
        truth_u[k] = m["wind_speed"]
        truth_phi[k] = m["wind_direction"]
    return power, truth_u, truth_phi


def _make(name: str, case: Any, batch_refit_s: float) -> Any:
    from robustwf.estimation import make_estimator

    if name == "batch":
        return make_estimator("batch", case, refit_interval_s=batch_refit_s)
    if name == "ukf":
        return make_estimator("ukf", case)
    if name == "wind-direction":
        return make_estimator("wind-direction", case)
    raise InputError("estimator", f"one of {ESTIMATORS}", name)


def _angle_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0


def _settling_time(err: np.ndarray, t: np.ndarray, t_step: float, tol: float) -> float:
    """Time [s] after ``t_step`` from which ``|err| <= tol`` holds to the end; NaN if never."""
    after = t >= t_step
    bad = np.flatnonzero(after & ~(np.abs(err) <= tol))
    if bad.size == 0:
        return 0.0
    last_bad = bad[-1]
    if last_bad == t.size - 1:
        return float("nan")
    return float(t[last_bad + 1] - t_step)


def run_case(estimator: str, plant: str, direction_noise_tau_s: float, seed: int, *,
             case: str, duration_s: float, burn_in_s: float, settle_s: float, dt_s: float,
             wind_speed: float, turbulence_intensity: float, wind_direction: float,
             step_wind_speed: float, step_direction: float, direction_std_deg: float,
             power_std_W: float, batch_refit_s: float, tolerance: list[float],
             record_every_s: float) -> dict[str, float | np.ndarray]:
    """Feed one measurement series to one estimator and score it against the truth.

    Parameters
    ----------
    estimator, plant, direction_noise_tau_s, seed
        The case's coordinates (module docstring).
    case, duration_s, dt_s, wind_speed, turbulence_intensity, wind_direction
        The series (:func:`measurement_series`).
    step_wind_speed, step_direction, direction_std_deg, power_std_W
        The series' step and noise (:func:`measurement_series`).
    burn_in_s, settle_s
        Left out of the error statistics: the first ``burn_in_s`` and the ``settle_s`` after
        the step [s].
    batch_refit_s
        Refit interval of the batch estimator [s].
    tolerance
        Settling tolerances per state component [m/s, -, deg].
    record_every_s
        Spacing of the recorded estimate trajectory [s].

    Returns
    -------
    dict
        ``bias``, ``rmse``, ``settling_time_s``, ``coverage``, ``nes`` (state,);
        ``wall_mean_s``, ``wall_p99_s`` (per update call) [s]; trajectories ``estimate``,
        ``estimate_std``, ``truth`` (record_time, state).
    """
    c = cached_case(case)
    ds = measurement_series(plant, int(seed), duration_s, direction_noise_tau_s, case=case,
                            dt_s=dt_s, wind_speed=wind_speed,
                            turbulence_intensity=turbulence_intensity,
                            wind_direction=wind_direction, step_wind_speed=step_wind_speed,
                            step_direction=step_direction, direction_std_deg=direction_std_deg,
                            power_std_W=power_std_W)
    est = _make(estimator, c, batch_refit_s)
    t = ds["time"].values
    power, yaw, readings = ds["power"].values, ds["yaw"].values, ds["wind_direction"].values
    mean = np.empty((t.size, 3))
    std = np.empty((t.size, 3))
    wall = np.empty(t.size)
    estimated = np.ones(3, dtype=bool)
    for k in range(t.size):
        start = time.perf_counter()
        e = est.update(float(t[k]), power[k], yaw[k], None, readings[k])
        wall[k] = time.perf_counter() - start
        mean[k] = e.mean
        std[k] = e.std
        names = e.diagnostics.get("estimated")
        if names is not None:
            estimated = np.array([s in list(names) for s in STATES])
    truth = np.column_stack([ds["true_wind_speed"].values,
                             ds["true_turbulence_intensity"].values,
                             ds["true_wind_direction"].values])
    err = mean - truth
    err[:, 2] = _angle_error(mean[:, 2], truth[:, 2])
    t_step = duration_s / 2
    evaluate = (t >= burn_in_s) & ~((t >= t_step) & (t < t_step + settle_s))
    e_eval = err[evaluate]
    s_eval = std[evaluate]
    with np.errstate(divide="ignore", invalid="ignore"):
        nes = np.nanmean(e_eval**2 / s_eval**2, axis=0) if e_eval.size else np.full(3, np.nan)
        coverage = (np.mean(np.abs(e_eval) <= 1.96 * s_eval, axis=0) if e_eval.size
                    else np.full(3, np.nan))
    settle = np.array([_settling_time(err[:, j], t, t_step, float(tolerance[j]))
                       for j in range(3)])
    out_nan = np.where(estimated, 1.0, np.nan)
    warm = min(5, t.size - 1)  # the first calls compile and fill caches
    step = max(round(record_every_s / dt_s), 1)
    return {
        "bias": (e_eval.mean(axis=0) if e_eval.size else np.full(3, np.nan)) * out_nan,
        "rmse": (np.sqrt(np.mean(e_eval**2, axis=0)) if e_eval.size else np.full(3, np.nan))
        * out_nan,
        "settling_time_s": settle * out_nan,
        "coverage": coverage * out_nan,
        "nes": nes * out_nan,
        "wall_mean_s": float(wall[warm:].mean()),
        "wall_p99_s": float(np.percentile(wall[warm:], 99)),
        "estimate": mean[::step],
        "estimate_std": std[::step],
        "truth": truth[::step],
    }


def make_study(size: str = "tiny") -> Study:
    """The estimator comparison at ``size`` (see the module docstring).

    Parameters
    ----------
    size
        ``tiny``, ``medium`` or ``full``.
    """
    check_size(size, _SIZES)
    cfg = _SIZES[size]
    settings = {"case": "acc2019", "duration_s": cfg["duration_s"], "burn_in_s": cfg["burn_in_s"],
                "settle_s": cfg["settle_s"], **_COMMON}
    step = max(round(settings["record_every_s"] / settings["dt_s"]), 1)
    record = np.arange(0.0, cfg["duration_s"], settings["dt_s"])[::step]
    state_outputs = ("bias", "rmse", "settling_time_s", "coverage", "nes")
    return Study(
        name="estimators",
        run_case="robustwf.studies.estimators:run_case",
        dims=cfg["grid"],
        settings=settings,
        output_dims={**{k: ("state",) for k in state_outputs},
                     **{k: ("record_time", "state") for k in ("estimate", "estimate_std",
                                                               "truth")}},
        output_coords={"state": list(STATES), "record_time": record.tolist()},
        units={"settling_time_s": "s", "wall_mean_s": "s", "wall_p99_s": "s",
               "coverage": "1", "nes": "1",
               "bias": "m/s, 1, deg (per state)", "rmse": "m/s, 1, deg (per state)",
               "estimate": "m/s, 1, deg (per state)", "estimate_std": "m/s, 1, deg (per state)",
               "truth": "m/s, 1, deg (per state)"},
        size=size,
        description="Batch weighted least squares vs UKF vs the fused wind direction alone on "
                    "measurements with a known truth and a step change (+1 m/s, +5 deg) "
                    "halfway: bias, RMSE, settling time, 95 % coverage, normalised error "
                    "squared, cost per update.",
    )


def analyse(ds: xr.Dataset) -> xr.Dataset:
    """Means over seeds with 95 % intervals of every scalar metric, and the mean error
    trajectory.

    Parameters
    ----------
    ds
        The gathered results of the study (:func:`robustwf.studies.runner.gather`).

    Returns
    -------
    xarray.Dataset
        ``<metric>_mean``, ``<metric>_ci_low``, ``<metric>_ci_high`` over (estimator, plant,
        direction_noise_tau_s[, state]) for bias, rmse, settling_time_s, coverage, nes,
        wall_mean_s, wall_p99_s; ``error_mean`` (estimator, plant, direction_noise_tau_s,
        record_time, state): estimate minus truth averaged over seeds (directions wrapped).
    """
    out = xr.Dataset(attrs={"confidence_level": 0.95})
    for metric in ("bias", "rmse", "settling_time_s", "coverage", "nes", "wall_mean_s",
                   "wall_p99_s"):
        ci = mean_ci(ds[metric], "seed")
        units = ds[metric].attrs.get("units", "")
        out[f"{metric}_mean"] = ci["mean"].assign_attrs(units=units)
        out[f"{metric}_ci_low"] = ci["ci_low"].assign_attrs(units=units)
        out[f"{metric}_ci_high"] = ci["ci_high"].assign_attrs(units=units)
    err = ds["estimate"] - ds["truth"]
    wrapped = (err.sel(state="wind_direction") + 180.0) % 360.0 - 180.0
    err = xr.concat([err.sel(state=["wind_speed", "turbulence_intensity"]),
                     wrapped.expand_dims(state=["wind_direction"])], dim="state")
    out["error_mean"] = err.mean("seed").transpose("estimator", "plant", "direction_noise_tau_s",
                                                   "record_time", "state")
    out["n_seeds"] = ds["rmse"].isel(state=2).count("seed")
    return out


_LABELS = {"wind_speed": ("wind speed", "m/s"),
           "turbulence_intensity": ("turbulence intensity", "-"),
           "wind_direction": ("wind direction", "deg")}


def figures(ds: xr.Dataset, analysis: xr.Dataset, folder: str | Path) -> list[Path]:
    """``estimators_trajectories_<plant>.png`` (estimates and truth of the first seed, white
    direction noise), ``estimators_step_<plant>.png`` (mean error around the step),
    ``estimators_rmse.png`` and ``estimators_cost.png``.

    Parameters
    ----------
    ds
        The gathered results of the study (:func:`robustwf.studies.runner.gather`).
    analysis
        What :func:`analyse` returned.
    folder
        Folder of the images.
    """
    import json

    paths: list[Path] = []
    t = ds["record_time"].values
    step_time = json.loads(ds.attrs["study"])["settings"]["duration_s"] / 2
    tau0 = ds["direction_noise_tau_s"].values[0]
    for plant in ds["plant"].values:
        fig, axes = new_figure(3, 1, figsize=(8, 8), sharex=True)
        sel = {"plant": plant, "direction_noise_tau_s": tau0}
        sub = ds.sel(**sel).isel(seed=0)
        for j, state in enumerate(STATES):
            ax = axes[j]
            ax.plot(t, sub["truth"].isel(estimator=0).sel(state=state), color="k", lw=1.2,
                    label="truth")
            for i, name in enumerate(ds["estimator"].values):
                m = sub["estimate"].sel(estimator=name, state=state).values
                s = sub["estimate_std"].sel(estimator=name, state=state).values
                if name == "wind-direction" and state != "wind_direction":
                    continue
                ax.plot(t, m, color=f"C{i}", lw=1.0, label=str(name))
                ax.fill_between(t, m - 1.96 * s, m + 1.96 * s, color=f"C{i}", alpha=0.15,
                                lw=0)
            label, unit = _LABELS[state]
            ax.set_ylabel(f"{label} [{unit}]")
        axes[0].legend(fontsize=8, ncol=4)
        axes[-1].set_xlabel("time [s]")
        axes[0].set_title(f"{plant} plant, seed {int(sub['seed'])}, white direction noise: "
                          "estimates with 95 % intervals", fontsize=9)
        paths.append(save_figure(fig, folder, f"estimators_trajectories_{plant}.png"))

        fig, axes = new_figure(1, 2, figsize=(10, 3.8))
        for j, state in enumerate(("wind_speed", "wind_direction")):
            ax = axes[j]
            for i, name in enumerate(ds["estimator"].values):
                if name == "wind-direction" and state != "wind_direction":
                    continue
                for k, tau in enumerate(ds["direction_noise_tau_s"].values):
                    e = analysis["error_mean"].sel(estimator=name, plant=plant,
                                                   direction_noise_tau_s=tau, state=state)
                    ax.plot(t, e, color=f"C{i}", ls=("-", "--", ":")[k % 3], lw=1.0,
                            label=f"{name}, tau {tau:g} s")
            ax.axvline(step_time, color="0.7", lw=0.8)
            ax.axhline(0.0, color="0.7", lw=0.8)
            label, unit = _LABELS[state]
            ax.set_ylabel(f"mean error of {label} [{unit}]")
            ax.set_xlabel("time [s]")
        axes[1].legend(fontsize=7)
        n = int(analysis["n_seeds"].max())
        fig.suptitle(f"{plant} plant: error averaged over {n} seed(s); step at mid-run",
                     fontsize=9)
        paths.append(save_figure(fig, folder, f"estimators_step_{plant}.png"))

    fig, axes = new_figure(1, 3, figsize=(12, 3.8))
    groups = [(p, tau) for p in ds["plant"].values for tau in ds["direction_noise_tau_s"].values]
    width = 0.8 / len(ds["estimator"])
    for j, state in enumerate(STATES):
        ax = axes[j]
        for i, name in enumerate(ds["estimator"].values):
            m = [float(analysis["rmse_mean"].sel(estimator=name, plant=p,
                                                 direction_noise_tau_s=tau, state=state))
                 for p, tau in groups]
            ax.bar(np.arange(len(groups)) + i * width, m, width, label=str(name), color=f"C{i}")
        ax.set_xticks(np.arange(len(groups)) + width * (len(ds["estimator"]) - 1) / 2)
        ax.set_xticklabels([f"{p}\ntau {tau:g} s" for p, tau in groups], fontsize=7)
        label, unit = _LABELS[state]
        ax.set_ylabel(f"RMSE of {label} [{unit}]")
    axes[0].legend(fontsize=8)
    paths.append(save_figure(fig, folder, "estimators_rmse.png"))

    fig, ax = new_figure(figsize=(5.5, 3.6))
    names = list(ds["estimator"].values)
    mean_cost = [1e3 * float(analysis["wall_mean_s_mean"].sel(estimator=n).mean()) for n in names]
    max_cost = [1e3 * float(analysis["wall_p99_s_mean"].sel(estimator=n).mean()) for n in names]
    x = np.arange(len(names))
    ax.bar(x - 0.2, mean_cost, 0.4, label="mean per update call")
    ax.bar(x + 0.2, max_cost, 0.4, label="99th percentile per update call")
    ax.set_xticks(x)
    ax.set_xticklabels(names)
    ax.set_yscale("log")
    ax.set_ylabel("wall time [ms]")
    ax.legend(fontsize=8)
    paths.append(save_figure(fig, folder, "estimators_cost.png"))
    return paths


def _fmt(value: float, digits: int) -> str:
    return "-" if not np.isfinite(value) else f"{value:.{digits}f}"


def summary(ds: xr.Dataset, analysis: xr.Dataset) -> str:
    """Markdown tables of the metrics, means over seeds.

    Parameters
    ----------
    ds
        The gathered results of the study (:func:`robustwf.studies.runner.gather`).
    analysis
        What :func:`analyse` returned.
    """
    n = int(analysis["n_seeds"].max())
    lines = [(f"Means over {n} seed(s); '-' where the estimator does not estimate the quantity "
             "(or it did not settle)."), ""]
    digits = {"wind_speed": 3, "turbulence_intensity": 4, "wind_direction": 2}
    head = ("| plant | direction noise tau [s] | estimator | quantity | bias | RMSE | "
            "settling [s] | 95 % coverage | NES |")
    lines += [head, "|---|---|---|---|---|---|---|---|---|"]
    for p in ds["plant"].values:
        for tau in ds["direction_noise_tau_s"].values:
            for name in ds["estimator"].values:
                for state in STATES:
                    sel = {"estimator": name, "plant": p, "direction_noise_tau_s": tau,
                           "state": state}
                    d = digits[state]
                    row = [str(p), f"{tau:g}", str(name), (f"{_LABELS[state][0]} "
                           f"[{_LABELS[state][1]}]"),
                           _fmt(float(analysis["bias_mean"].sel(**sel)), d),
                           _fmt(float(analysis["rmse_mean"].sel(**sel)), d),
                           _fmt(float(analysis["settling_time_s_mean"].sel(**sel)), 0),
                           _fmt(float(analysis["coverage_mean"].sel(**sel)), 2),
                           _fmt(float(analysis["nes_mean"].sel(**sel)), 2)]
                    lines.append("| " + " | ".join(row) + " |")
    lines += ["", "Cost per `update` call [ms], mean over every case:", "",
              "| estimator | mean | 99th percentile |", "|---|---|---|"]
    for name in ds["estimator"].values:
        lines.append(f"| {name} | {1e3 * float(ds['wall_mean_s'].sel(estimator=name).mean()):.2f}"
                     f" | {1e3 * float(ds['wall_p99_s'].sel(estimator=name).mean()):.1f} |")
    n_failed = int(ds.attrs.get("n_failed", 0))
    if n_failed:
        lines += ["", f"{n_failed} case(s) failed; see the `error` variable."]
    return "\n".join(lines)
