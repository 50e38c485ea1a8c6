"""The plant gate: a plant's time-averaged powers for the LES yaw settings beside the SOWFA LES.

The acc2019 case's SOWFA LES held two yaw settings (``greedy``, all turbines aligned, and
``yawA``, rows 1 and 2 yawed by about -25 deg) and averaged the turbine powers
(``data/acc2019_les_powers.csv``, :func:`robustwf.datafiles.les_powers`). A plant passes the gate
(issue 15) when, holding each setting, its greedy farm power is within 5 % of the LES, its row
ratios P2/P1 and P3/P1 within 0.05 and setting A's farm gain within 2 points.

:func:`hold_setting` steps the plant directly (``Plant.apply`` with the setting's fixed compass
headings, then ``Plant.step``), which is what the link does minus the ZeroMQ round trips: the
controller side of the link only echoes fixed set-points. It averages the noise-free
``true_power_W`` over the last ``average_s`` of ``hold_s`` and over several seeds (the inflow
realisation's slow direction wander, std 2 deg over 300 s, makes a single 600-s mean scatter).
:func:`expected_powers` is the steady counterpart used to fit the plant
(``studies/fit_plant.py``): the plant's steady model averaged over the plant's normal
distribution of the farm-wide direction with the headings held.

Row ratios are row sums: ``P2/P1 = sum(T4..T6) / sum(T1..T3)``, ``P3/P1 = sum(T7..T9) /
sum(T1..T3)`` (the acc2019 order, x = 868 m column first).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from robustwf.conventions import compass_from_yaw
from robustwf.datafiles import LES_POWERS, les_powers
from robustwf.errors import InputError
from robustwf.farm import Farm
from robustwf.plant.base import RunSettings
from robustwf.plant.registry import get_plant

__all__ = [
    "GATE_TOLERANCES",
    "GateRow",
    "expected_powers",
    "expected_row",
    "gate_row",
    "gate_table",
    "hold_setting",
    "les_row",
    "markdown_table",
    "seed_spread",
]

#: the gate's tolerances (issue 15): greedy farm power [relative], row ratios [-], gain [points]
GATE_TOLERANCES = {"greedy_MW": 0.05, "p2_p1": 0.05, "p3_p1": 0.05, "gain_pct": 2.0}

#: the two settings the gate holds
SETTINGS = ("greedy", "yawA")


@dataclass(frozen=True)
class GateRow:
    """One plant's row of the gate table (units in brackets).

    Parameters
    ----------
    plant
        Its label.
    greedy_MW
        Farm power of the greedy setting [MW].
    p2_p1, p3_p1
        Row ratios of the greedy setting (row sums) [-].
    gain_pct
        Farm power of setting A over greedy, minus 1 [%].
    front_ratio
        Front-row power of setting A over greedy [-] (the yaw power loss).
    """

    plant: str
    greedy_MW: float
    p2_p1: float
    p3_p1: float
    gain_pct: float
    front_ratio: float

    @classmethod
    def from_powers(cls, plant: str, greedy_W: np.ndarray, yaw_a_W: np.ndarray) -> GateRow:
        """The row of the turbine powers of the two settings.

        Parameters
        ----------
        plant
            Its label.
        greedy_W, yaw_a_W
            Turbine powers of the greedy setting and of setting A [W], (9,), acc2019 order.
        """
        g, a = np.asarray(greedy_W, dtype=float), np.asarray(yaw_a_W, dtype=float)
        if g.shape != (9,) or a.shape != (9,):
            raise InputError("powers", "two arrays of 9 turbine powers [W]", (g.shape, a.shape))
        r1, r2, r3 = g[:3].sum(), g[3:6].sum(), g[6:].sum()
        return cls(plant, g.sum() / 1e6, r2 / r1, r3 / r1, 100.0 * (a.sum() / g.sum() - 1.0),
                   a[:3].sum() / r1)

    def misses(self, reference: GateRow) -> dict[str, float]:
        """Each gate quantity's miss against ``reference`` in the tolerance's unit (relative for
        the greedy power, absolute otherwise).

        Parameters
        ----------
        reference
            The LES row.
        """
        return {
            "greedy_MW": self.greedy_MW / reference.greedy_MW - 1.0,
            "p2_p1": self.p2_p1 - reference.p2_p1,
            "p3_p1": self.p3_p1 - reference.p3_p1,
            "gain_pct": self.gain_pct - reference.gain_pct,
        }

    def passes(self, reference: GateRow) -> bool:
        """Whether every quantity is within :data:`GATE_TOLERANCES` of ``reference``.

        Parameters
        ----------
        reference
            The LES row.
        """
        return all(abs(v) <= GATE_TOLERANCES[k] for k, v in self.misses(reference).items())


def les_row(name: str = LES_POWERS) -> GateRow:
    """The LES's row of the gate table.

    Parameters
    ----------
    name
        The LES power table in ``data/``.
    """
    les = les_powers(name)
    return GateRow.from_powers("SOWFA LES", les["greedy"].power_W, les["yawA"].power_W)


def expected_powers(
    farm: Farm,
    yaw_deg: np.ndarray,
    run: RunSettings | None = None,
    physics: Any = None,
    n_directions: int = 15,
    model: Any = None,
) -> np.ndarray:
    """Steady turbine powers [W] of the emulator's physics averaged over the plant's farm-wide
    direction distribution, with the nacelle headings held at ``yaw_deg`` for the mean direction.

    The direction is normal with the mean ``run.wind_direction`` and std ``run.direction_std``
    (the stationary law of the plant's Ornstein-Uhlenbeck direction), integrated by
    Gauss-Hermite quadrature; at direction ``270 + d`` a turbine held at yaw ``gamma`` for 270
    deg is misaligned by ``gamma + d``. Speed variation, rotor turbulence and heterogeneity are
    left out (their effect on mean power is below 0.5 %).

    Parameters
    ----------
    farm
        Layout and turbine.
    yaw_deg
        Yaw misalignment [deg] for the mean direction, (T,).
    run
        Run settings (inflow, shear, direction std); default :class:`RunSettings`.
    physics
        :class:`~robustwf.plant.emulator.EmulatorPhysics` (default its defaults).
    n_directions
        Quadrature nodes [-].
    model
        A wake model in place of the physics' own (e.g. trial parameters of a fit).
    """
    from robustwf.plant.emulator import EmulatorPhysics, plant_farm
    from robustwf.solver import Controls, Inflow, evaluate

    run = run or RunSettings()
    physics = physics or EmulatorPhysics()
    if run.direction_std > 0:
        x, w = np.polynomial.hermite_e.hermegauss(int(n_directions))
        d, w = run.direction_std * x, w / w.sum()
    else:
        d, w = np.zeros(1), np.ones(1)
    yaw = np.asarray(yaw_deg, dtype=float)[None, :] + d[:, None]
    inflow = Inflow(
        wind_speed=np.full(d.size, run.wind_speed),
        wind_direction=run.wind_direction + d,
        turbulence_intensity=np.full(d.size, run.turbulence_intensity),
        air_density=run.air_density,
        shear_exponent=run.shear_exponent,
    )
    result = evaluate(plant_farm(farm, physics), inflow, Controls(yaw=yaw),
                      physics.wake_model() if model is None else model, physics.grid())
    return w @ result.power


def expected_row(farm: Farm, run: RunSettings | None = None, physics: Any = None,
                 label: str = "emulator (expected)") -> GateRow:
    """The emulator's gate row from its steady expected powers (:func:`expected_powers`): the
    limit of :func:`gate_row` over many seeds.

    Parameters
    ----------
    farm
        The acc2019 farm.
    run
        Run settings; default :class:`RunSettings`.
    physics
        :class:`~robustwf.plant.emulator.EmulatorPhysics` (default its defaults).
    label
        The row's label.
    """
    les = les_powers()
    powers = [expected_powers(farm, les[s].yaw_deg, run, physics) for s in SETTINGS]
    return GateRow.from_powers(label, *powers)


def hold_setting(
    farm: Farm,
    yaw_deg: np.ndarray,
    plant: str = "emulator",
    run: RunSettings | None = None,
    plant_settings: Any = None,
    seeds: tuple[int, ...] = (0, 1, 2),
    hold_s: float = 1200.0,
    average_s: float = 600.0,
) -> np.ndarray:
    """Mean noise-free turbine powers [W] of a plant holding fixed yaw set-points, (T,).

    The plant is built per seed, given the compass headings of ``yaw_deg`` for the mean direction
    through ``Plant.apply`` before its first step, stepped for ``hold_s`` and its
    ``true_power_W`` averaged over the last ``average_s`` and over the seeds.

    Parameters
    ----------
    farm
        Layout and turbine.
    yaw_deg
        Yaw misalignment [deg] for the mean direction, (T,).
    plant
        Registry name of the plant.
    run
        Run settings (``duration_s`` and ``seed`` are replaced); default :class:`RunSettings`.
    plant_settings
        The plant's own settings (default its defaults).
    seeds
        Seeds of the inflow realisations.
    hold_s, average_s
        Holding time [s] and the averaging window at its end [s].
    """
    run = (run or RunSettings()).run_settings()
    if not 0 < average_s <= hold_s:
        raise InputError("average_s", f"in (0, hold_s = {hold_s}] [s]", average_s)
    if not seeds:
        raise InputError("seeds", "at least one seed", seeds)
    entry = get_plant(plant)
    headings = compass_from_yaw(np.asarray(yaw_deg, dtype=float), run.wind_direction)
    means = []
    for seed in seeds:
        settings = replace(run, duration_s=hold_s, seed=int(seed))
        n_avg = int(round(average_s / settings.dt_s))
        with entry.build(farm, settings, plant_settings) as p:
            p.apply(headings, np.zeros(farm.n_turbines))
            powers = [p.step()["true_power_W"] for _ in range(settings.n_steps)]
        means.append(np.mean(powers[-n_avg:], axis=0))
    return np.mean(means, axis=0)


def gate_row(farm: Farm, plant: str = "emulator", label: str | None = None,
             **hold: Any) -> GateRow:
    """A plant's row of the gate table (:func:`hold_setting` for both LES settings).

    Parameters
    ----------
    farm
        The acc2019 farm (its turbine order is the LES file's).
    plant
        Registry name of the plant.
    label
        The row's label (default the plant's name).
    **hold
        Passed to :func:`hold_setting` (``run``, ``plant_settings``, ``seeds``, ``hold_s``,
        ``average_s``).
    """
    les = les_powers()
    powers = [hold_setting(farm, les[s].yaw_deg, plant, **hold) for s in SETTINGS]
    return GateRow.from_powers(label or plant, *powers)


def gate_table(farm: Farm, plants: tuple[str, ...] = ("emulator",), **hold: Any
               ) -> list[GateRow]:
    """The LES row and one row per plant.

    Parameters
    ----------
    farm
        The acc2019 farm.
    plants
        Registry names of the plants.
    **hold
        Passed to :func:`hold_setting`.
    """
    return [les_row(), *(gate_row(farm, p, **hold) for p in plants)]


def seed_spread(rows: list[GateRow]) -> dict[str, float]:
    """Half-widths of the 95 % confidence intervals of the gate quantities' means over per-seed
    rows (1.96 standard errors; the units of :class:`GateRow`).

    Parameters
    ----------
    rows
        One row per seed (:func:`gate_row` with one seed each), at least two.
    """
    if len(rows) < 2:
        raise InputError("rows", "at least two per-seed rows", len(rows))
    names = ("greedy_MW", "p2_p1", "p3_p1", "gain_pct")
    values = np.array([[getattr(r, k) for k in names] for r in rows])
    half = 1.96 * values.std(axis=0, ddof=1) / np.sqrt(len(rows))
    return dict(zip(names, half.tolist(), strict=True))


def markdown_table(rows: list[GateRow]) -> str:
    """The gate table in markdown, the first row being the reference (LES).

    Parameters
    ----------
    rows
        Rows, the LES first.
    """
    ref = rows[0]
    lines = [
        "| plant | greedy farm [MW] | P2/P1 | P3/P1 | farm gain of LES yaw setting A | gate |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        verdict = "" if r is ref else ("pass" if r.passes(ref) else "fail")
        lines.append(f"| {r.plant} | {r.greedy_MW:.2f} | {r.p2_p1:.3f} | {r.p3_p1:.3f} | "
                     f"{r.gain_pct:+.1f} % | {verdict} |")
    return "\n".join(lines)
