"""How well can turbine powers tell the turbulence intensity on the emulator plant?
(issue 15: "the TI estimate within +-3 points of the truth at >= 80 % of updates")

The plant (``robustwf.plant.emulator``, defaults: the acc2019 LES fit) runs greedy until 600 s,
then holds the LES's yaw setting A (``data/acc2019_les_powers.csv``) to 1800 s. At 600, 1200
and 1800 s the paper's batch fit (Eq. estimation: window-mean powers over 300 s, weights 3/2/1
per row, bounded least squares of [I, U]) is made with what the estimator is told about the
window's inflow, from the least to the most informed:

- ``reading at update``: one farm-wide direction, the mean of the nine turbines' readings at the
  update (what the controller of ``robustwf run`` gives the batch estimator today);
- ``direction fitted, reading prior``: the farm-wide direction fitted jointly with [I, U] to the
  powers, with the update's reading as a Gaussian prior of std 6 / sqrt(9) = 2 deg (the paper's
  sigma / sqrt(N_t)), best of starts at the reading and +-3 deg;
- ``true farm direction``: one farm-wide direction, the window mean of the true direction at the
  farm's upstream edge;
- ``advected speed, reading``: each turbine's window-mean speed relative to the upstream row's,
  estimated from the upstream row's power time series advected at the mean speed (Taylor), and
  the reading at the update, or the direction fitted as above;
- ``advected speed, true direction``: the same speeds and each turbine's true window-mean local
  direction;
- ``true per-turbine inflow``: each turbine's true window-mean speed ratio and local direction.

Each is fitted with three surrogates: the controller's (``bastankhah2016`` with the paper's Psi,
3 x 3 rotor grid, uniform inflow), ``bastankhah2016`` with Psi calibrated to the plant's steady
flow (:func:`robustwf.studies.psi_plant.plant_psi`) on the plant's disc cubature and shear, and the
plant's own physics (``floris-gch``, ``sowfa_acc2019``, disc cubature, shear): the last isolates
what the inflow information alone costs. Direction errors and yaw: the set-points are passed as
nacelle headings (``yaw_frame="heading"``), so a candidate direction implies its misalignment.

Usage::

    python studies/ti_identifiability.py --seeds 10 --out studies/results/ti-identifiability

writes ``ti_identifiability.md`` (the table), ``ti_identifiability.csv`` (every fit) and
``ti_identifiability.png`` (TI estimates per information level and surrogate) into ``--out``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from robustwf.cases import Case, load_case
from robustwf.conventions import heading_from_yaw
from robustwf.plant.emulator import PlantEmulator, emulator_settings_from_case, rotor_grid_from_spec
from robustwf.plant.gate import les_powers
from robustwf.solver import Controls, evaluate

UPDATES_S = (600.0, 1200.0, 1800.0)
WINDOW_S = 300.0
TOLERANCE = 0.03  # the issue's +-3 points
READING_STD = 6.0  # [deg] one turbine's reading error (the plant's and the paper's)
LEVELS = ("reading at update", "direction fitted, reading prior", "true farm direction",
          "advected speed, reading", "advected speed, direction fitted",
          "advected speed, true direction", "true per-turbine inflow")
#: the levels whose farm-wide direction is fitted with the powers (prior: the reading)
FITTED = (LEVELS[1], LEVELS[4])


@dataclasses.dataclass(frozen=True)
class Surrogate:
    """A surrogate for the fit: its case (farm, model, shear) and rotor grid."""

    label: str
    case: Case
    grid: object | None

    def powers(self, speed_st: np.ndarray, ti: float, direction_st: np.ndarray,
               heading_t: np.ndarray) -> np.ndarray:
        """Turbine powers [W] (S, T): scenario s gives turbine t the inflow of column t
        (speed [m/s], direction [deg]); every turbine held at ``heading_t`` [deg]."""
        s, n_t = speed_st.shape
        inflow = dataclasses.replace(
            self.case.inflow,
            wind_speed=speed_st.reshape(-1), turbulence_intensity=np.full(s * n_t, ti),
            wind_direction=direction_st.reshape(-1))
        controls = Controls(yaw=np.tile(heading_t, (s * n_t, 1)), yaw_frame="heading")
        p = evaluate(self.case.farm, inflow, controls, self.case.model, self.grid).power
        return p.reshape(s, n_t, n_t)[:, np.arange(n_t), np.arange(n_t)]


def surrogates(plant_params: object) -> list[Surrogate]:
    """The three surrogates of the module docstring."""
    paper = load_case("acc2019")
    shear = emulator_settings_from_case(paper.sections).shear_exponent
    sheared = dataclasses.replace(paper.inflow, shear_exponent=shear)
    disc = rotor_grid_from_spec("cubature3")
    from robustwf.wake.models import get_model

    return [
        Surrogate("bastankhah2016, paper Psi (the controller)", paper, None),
        Surrogate("bastankhah2016, plant-calibrated Psi, disc, shear",
                  dataclasses.replace(paper, model=get_model("bastankhah2016", plant_params),
                                      inflow=sheared), disc),
        Surrogate("floris-gch sowfa_acc2019, disc, shear (the plant's own)",
                  dataclasses.replace(paper, model=get_model("floris-gch", "sowfa_acc2019"),
                                      inflow=sheared), disc),
    ]


def simulate(case: Case, seed: int, yaw_a: np.ndarray) -> dict[str, np.ndarray]:
    """Greedy to 600 s, then yaw setting A, to 1800 s; the time series the fits need."""
    settings = emulator_settings_from_case(case.sections, seed=seed, duration_s=UPDATES_S[-1])
    plant = PlantEmulator(case.farm, settings)
    n_t = case.n_turbines
    keys = ("time_s", "power_W", "direction_reading", "local_wind_direction", "wind_speed")
    out: dict[str, list] = {k: [] for k in keys}
    for k in range(settings.n_steps + 1):
        yaw = yaw_a if k * settings.dt_s >= UPDATES_S[0] else np.zeros(n_t)
        plant.apply(heading_from_yaw(yaw, settings.wind_direction), np.zeros(n_t))
        step = plant.step()
        for key in keys:
            out[key].append(step[key])
    series = {k: np.asarray(v, dtype=float) for k, v in out.items()}
    series["lag_steps"] = plant.advection_steps_t.astype(int)
    series["speed_factor"] = np.asarray(plant.inflow.speed_factor_t, dtype=float)
    series["direction0"] = settings.wind_direction
    return series


def window_inflow(series: dict[str, np.ndarray], update_s: float) -> dict[str, np.ndarray]:
    """Per-turbine (T,) speed ratios and directions [deg] of each information level."""
    t = series["time_s"]
    idx = np.nonzero((t > update_s - WINDOW_S) & (t <= update_s + 1e-9))[0]
    lag = series["lag_steps"]
    n_t = lag.size
    front = lag == lag.min()
    if idx[0] - lag.max() < 0:
        raise ValueError(f"the window before {update_s} s does not reach back over the advection")
    upstream = series["power_W"][:, front].mean(axis=1) ** (1.0 / 3.0)
    advected = np.array([upstream[idx - lag[j]].mean() for j in range(n_t)]) / upstream[idx].mean()
    farm_speed = series["wind_speed"]
    true_speed = np.array([farm_speed[idx - lag[j]].mean() * series["speed_factor"][j]
                           for j in range(n_t)])
    true_speed = true_speed / true_speed[front].mean()
    reading = np.full(n_t, series["direction_reading"][idx[-1]].mean())
    true_farm = np.full(n_t, series["local_wind_direction"][idx][:, front].mean())
    true_local = series["local_wind_direction"][idx].mean(axis=0)
    ones = np.ones(n_t)
    return {
        LEVELS[0]: (ones, reading), LEVELS[1]: (ones, reading), LEVELS[2]: (ones, true_farm),
        LEVELS[3]: (advected, reading), LEVELS[4]: (advected, reading),
        LEVELS[5]: (advected, true_local), LEVELS[6]: (true_speed, true_local),
        "powers": series["power_W"][idx].mean(axis=0),
    }


def fit_ti(surrogate: Surrogate, powers: np.ndarray, speed_ratio: np.ndarray,
           direction: np.ndarray, heading: np.ndarray, weights: np.ndarray,
           direction_prior_std: float | None = None) -> float:
    """The batch fit of [I, U] (the paper's bounds) to window-mean powers; returns I [-].

    With ``direction_prior_std`` [deg] a farm-wide direction offset is fitted too, with the
    given ``direction`` as its Gaussian prior (powers scaled by 1e5 W against it)."""
    sqrt_w = np.sqrt(weights)

    def residuals(x: np.ndarray) -> np.ndarray:
        shift = x[2] if direction_prior_std else 0.0
        p = surrogate.powers((x[1] * speed_ratio)[None, :], float(x[0]),
                             (direction + shift)[None, :], heading)[0]
        r = sqrt_w * (powers - p) / (1.0e5 if direction_prior_std else 1.0e6)
        return np.append(r, shift / direction_prior_std) if direction_prior_std else r

    if not direction_prior_std:
        sol = least_squares(residuals, [0.06, 8.0], bounds=([0.0, 6.0], [0.4, 10.0]),
                            x_scale=[0.4, 4.0])
        return float(sol.x[0])
    best = None
    for start in (0.0, -3.0, 3.0):
        sol = least_squares(residuals, [0.06, 8.0, start],
                            bounds=([0.0, 6.0, -15.0], [0.4, 10.0, 15.0]),
                            x_scale=[0.4, 4.0, 3.0])
        if best is None or sol.cost < best.cost:
            best = sol
    return float(best.x[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--out", type=Path, default=Path("studies/results/ti-identifiability"))
    args = parser.parse_args()
    start = time.perf_counter()
    from robustwf.studies.psi_plant import plant_psi

    plant_params, rmse, _ = plant_psi("acc2019", (21, 9), 10, 100)
    print(f"plant-calibrated Psi (RMSE {rmse:.4f} m/s): {plant_params}", flush=True)
    case = load_case("acc2019")
    weights = np.asarray(case.sections["controller"]["estimator_weights"], dtype=float)
    yaw_a = les_powers()["yawA"].yaw_deg
    models = surrogates(plant_params)
    ti = np.full((len(models), len(LEVELS), args.seeds, len(UPDATES_S)), np.nan)
    for seed in range(args.seeds):
        series = simulate(case, seed, yaw_a)
        for u, update in enumerate(UPDATES_S):
            info = window_inflow(series, update)
            yaw = np.zeros(case.n_turbines) if update <= UPDATES_S[0] else yaw_a
            heading = heading_from_yaw(yaw, series["direction0"])
            for m, model in enumerate(models):
                for lv, level in enumerate(LEVELS):
                    ratio, direction = info[level]
                    prior = READING_STD / np.sqrt(case.n_turbines) if level in FITTED else None
                    ti[m, lv, seed, u] = fit_ti(model, info["powers"], ratio, direction,
                                                heading, weights, prior)
        print(f"seed {seed}: done ({time.perf_counter() - start:.0f} s)", flush=True)
    truth = case.inflow.turbulence_intensity
    within = np.mean(np.abs(ti - truth) <= TOLERANCE + 1e-12, axis=(2, 3))
    bias = np.mean(ti - truth, axis=(2, 3))
    lines = [
        "# How well turbine powers tell the TI on the emulator plant",
        "",
        f"`python studies/ti_identifiability.py --seeds {args.seeds}`: {args.seeds} seeds x "
        f"updates at {', '.join(f'{u:.0f}' for u in UPDATES_S)} s (greedy to 600 s, then the "
        "LES's yaw setting A); batch fit of [I, U] to 300-s window-mean powers (weights 3/2/1). "
        f"Truth TI {truth:.2f}. Wall time {time.perf_counter() - start:.0f} s.",
        "",
        "Fraction of fits within +-3 points of the truth (mean error in points):",
        "",
        "| surrogate | " + " | ".join(LEVELS) + " |",
        "|---|" + "---|" * len(LEVELS),
    ]
    for m, model in enumerate(models):
        cells = [f"{within[m, lv]:.2f} ({100 * bias[m, lv]:+.1f})" for lv in range(len(LEVELS))]
        lines.append(f"| {model.label} | " + " | ".join(cells) + " |")
    args.out.mkdir(parents=True, exist_ok=True)
    text = "\n".join(lines) + "\n"
    (args.out / "ti_identifiability.md").write_text(text)
    print(text)
    with open(args.out / "ti_identifiability.csv", "w") as f:
        f.write("surrogate,information,seed,update_s,turbulence_intensity\n")
        for m, lv, seed, u in np.ndindex(ti.shape):
            f.write(f"{models[m].label.replace(',', ';')},{LEVELS[lv].replace(',', ';')},"
                    f"{seed},{UPDATES_S[u]:.0f},{ti[m, lv, seed, u]:.6f}\n")
    _figure(ti, truth, models, args.out / "ti_identifiability.png")


def _figure(ti: np.ndarray, truth: float, models: list[Surrogate], path: Path) -> None:
    """TI estimates per information level (x) and surrogate (colour), the band +-3 points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.axhspan(100 * (truth - TOLERANCE), 100 * (truth + TOLERANCE), color="0.9",
               label="truth +-3 points")
    for m, model in enumerate(models):
        for lv in range(len(LEVELS)):
            values = 100 * ti[m, lv].ravel()
            x = lv + (m - 1) * 0.25 + np.linspace(-0.06, 0.06, values.size)
            ax.plot(x, values, "o", ms=3, color=f"C{m}", label=model.label if lv == 0 else None)
    ax.set_xticks(range(len(LEVELS)), [lv.replace(", ", ",\n") for lv in LEVELS], fontsize=8)
    ax.set_ylabel("estimated TI [%]")
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
