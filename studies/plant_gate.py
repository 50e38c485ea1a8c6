"""The plant gate table (issue 15): LES, emulator and foxes holding the LES yaw settings.

Each plant holds the LES's greedy setting and yaw setting A (fixed compass headings through
``Plant.apply``, :func:`robustwf.plant.gate.hold_setting`) for 1200 s; the noise-free powers of
the last 600 s are averaged, per seed and over the seeds. The table gives greedy farm power, the
row ratios P2/P1 and P3/P1 (row sums) and setting A's farm gain beside the LES
(``data/acc2019_les_powers.csv``), with the 95 % confidence half-widths over the seeds: one
600-s window holds about one independent sample of the plant's slow direction wander (std
2 deg, 300 s), and setting A's gain swings from +21 % to -22 % between -2 and +4 deg, so a
handful of seeds cannot resolve the 2-point tolerance. The emulator's steady expected row (its
steady model averaged over the stationary direction law, the many-seed limit) is printed too;
it is what ``tests/test_plant_gate.py`` checks against the tolerances.

Run from the repository root (the emulator takes about 2 ms per step and seed on an idle
core; foxes far longer)::

    python studies/plant_gate.py --seeds 24 --foxes-seeds 4
"""

from __future__ import annotations

import argparse
import time

from robustwf.cases import load_case
from robustwf.plant.gate import (
    GateRow,
    expected_row,
    gate_row,
    les_row,
    markdown_table,
    seed_spread,
)


def plant_rows(farm, plant: str, n_seeds: int) -> tuple[GateRow, dict[str, float]]:
    """The plant's gate row over ``n_seeds`` seeds (the mean of the per-seed rows) and the
    95 % half-widths over the seeds.

    Parameters
    ----------
    farm
        The acc2019 farm.
    plant
        Registry name of the plant.
    n_seeds
        Number of seeds (0 .. n_seeds - 1).
    """
    per_seed = [gate_row(farm, plant, seeds=(s,)) for s in range(n_seeds)]
    return _pool(per_seed, f"{plant} ({n_seeds} seeds)"), (
        seed_spread(per_seed) if n_seeds > 1 else {})


def _pool(rows: list[GateRow], label: str) -> GateRow:
    """The mean of per-seed rows, labelled ``label``."""
    n = len(rows)
    mean = {k: sum(getattr(r, k) for r in rows) / n
            for k in ("greedy_MW", "p2_p1", "p3_p1", "gain_pct", "front_ratio")}
    return GateRow(label, **mean)


def main() -> None:
    """Print the gate table as markdown."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=24, help="emulator seeds")
    parser.add_argument("--foxes-seeds", type=int, default=4, help="foxes seeds (0: no foxes)")
    args = parser.parse_args()
    farm = load_case("acc2019").farm
    rows, spreads = [les_row(), expected_row(farm)], {}
    for plant, n in (("emulator", args.seeds), ("foxes", args.foxes_seeds)):
        if n < 1:
            continue
        start = time.perf_counter()
        row, spread = plant_rows(farm, plant, n)
        rows.append(row)
        spreads[row.plant] = spread
        print(f"{plant}: {n} seeds in {time.perf_counter() - start:.0f} s", flush=True)
    print(markdown_table(rows))
    for label, spread in spreads.items():
        if spread:
            print(f"95 % half-widths over the seeds, {label}: " + ", ".join(
                f"{k} +-{v:.3f}" for k, v in spread.items()))


if __name__ == "__main__":
    main()
