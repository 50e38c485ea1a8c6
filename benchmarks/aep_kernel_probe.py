"""What the wake kernel needs for cases b and c of ``benchmarks/aep.py`` (issue 18): a probe.

On the 10 x 10 farm of IEA 15-MW turbines (48 conditions), :func:`robustwf.aep.annual_energy`
spends 99 % of its time in the compiled sweep, and much of that in ``math.exp`` of the Gaussian
deficit far outside the wakes, where the argument is below -745.13 and the result is exactly 0
(libm takes its slow underflow path there). This script rebuilds the ``floris-gauss`` sweep with
changed pieces (the sweep template of :mod:`robustwf.wake.kernel` itself, unchanged), checks that
all seven outputs of the sweep are bit-identical to today's on the case (zero and random yaw),
and times the whole AEP with each, FLORIS 4.7 called alternately:

- ``today``: the registered ``floris-gauss`` sweep;
- ``cut``: :func:`robustwf.wake.deficit.deficit_floris` returning 0 where
  ``r2 = dy^2/(2 sy^2) + dz^2/(2 sz^2) > 745.2`` (``exp(-r2)`` is 0 there), before the ``exp``;
- ``source+cut``: also the per-source part of that deficit (``cos(gamma)``, ``sigma_y0``,
  ``sigma_z0``, ``x0``, the rotor width, ``k``) computed once per pair in the formulation's
  ``source`` piece (today an empty tuple) instead of at every rotor point.

It is a probe of a change in ``robustwf/wake/`` (owned elsewhere): delete it once the kernel has
the change. Run from the repository root::

    python benchmarks/aep_kernel_probe.py --repeat 5             # case c
    python benchmarks/aep_kernel_probe.py --repeat 5 --case b    # case b
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import types
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from aep import floris_model, rose_table, timed  # noqa: E402

from robustwf.aep import WindRose, annual_energy  # noqa: E402
from robustwf.cases import load_case  # noqa: E402
from robustwf.farm import Farm  # noqa: E402
from robustwf.solver import Controls, evaluate  # noqa: E402
from robustwf.turbine import nrel5mw  # noqa: E402
from robustwf.turbine_library import library_turbine  # noqa: E402
from robustwf.wake import kernel  # noqa: E402
from robustwf.wake.deficit import near_wake_length_floris  # noqa: E402
from robustwf.wake.models import get_model  # noqa: E402

#: exp(-r2) is exactly 0 for r2 > 745.1332... (below half the smallest subnormal)
EXP_ZERO = 745.2


@numba.njit(inline="always")
def _widths(dx, x0, sigma_rotor, sigma_y0, sigma_z0, k):
    if dx < x0:
        up = dx / x0
        return (1.0 - up) * sigma_rotor + up * sigma_y0, (1.0 - up) * sigma_rotor + up * sigma_z0
    return k * (dx - x0) + sigma_y0, k * (dx - x0) + sigma_z0


@numba.njit(inline="always")
def _gauss(dy, dz, ct, cg, sigma_y, sigma_z, diameter):
    r2 = dy * dy / (2.0 * sigma_y * sigma_y) + dz * dz / (2.0 * sigma_z * sigma_z)
    if r2 > EXP_ZERO:
        return 0.0
    d = min(max(1.0 - ct * cg / (8.0 * sigma_y * sigma_z / (diameter * diameter)), 0.0), 1.0)
    return (1.0 - math.sqrt(d)) * math.exp(-r2)


@numba.njit(inline="always")
def _source(prm, yaw_deg, ct, ti, diameter):
    cg = math.cos(math.radians(yaw_deg))
    s = math.sqrt(1.0 - ct)
    sigma_z0 = diameter * 0.5 * math.sqrt(ct / (2.0 * (1.0 - s)) / (1.0 + s))
    x0 = near_wake_length_floris(diameter, yaw_deg, ct, ti, prm[0], prm[1])
    return (cg, sigma_z0 * cg, sigma_z0, x0, 0.501 * diameter * math.sqrt(ct / 2.0),
            prm[2] * ti + prm[3])


@numba.njit(inline="always")
def _deficit_cut(prm, src, dx, dy, dz, yaw_deg, ct, ti, diameter):
    """deficit_floris, with the cut: its own per-source part, as today."""
    if dx <= 0.1:
        return 0.0
    cg, sigma_y0, sigma_z0, x0, sigma_rotor, k = _source(prm, yaw_deg, ct, ti, diameter)
    sigma_y, sigma_z = _widths(dx, x0, sigma_rotor, sigma_y0, sigma_z0, k)
    return _gauss(dy, dz, ct, cg, sigma_y, sigma_z, diameter)


@numba.njit(inline="always")
def _deficit_from_source(prm, src, dx, dy, dz, yaw_deg, ct, ti, diameter):
    """deficit_floris, with the cut, from the per-source part the sweep computed per pair."""
    if dx <= 0.1:
        return 0.0
    cg, sigma_y0, sigma_z0, x0, sigma_rotor, k = src
    sigma_y, sigma_z = _widths(dx, x0, sigma_rotor, sigma_y0, sigma_z0, k)
    return _gauss(dy, dz, ct, cg, sigma_y, sigma_z, diameter)


def build(pieces, **changed):
    """The plain sweep template compiled with some of ``pieces`` replaced (not cached)."""
    namespace = types.ModuleType("probe_pieces")
    values = {**pieces.namespace(), "unpack": kernel._unpacker(pieces.n_params), **changed}
    for name, value in values.items():
        setattr(namespace, name, value)
    template = kernel._sweep
    glb = dict(template.__globals__)
    glb["pieces"] = namespace
    fn = types.FunctionType(template.__code__, glb, template.__name__, template.__defaults__)
    return numba.njit(fn)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="timed calls per variant")
    parser.add_argument("--case", choices=("b", "c"), default="c",
                        help="case of benchmarks/aep.py (b: acc2019, 72 x 20 rose; c: 10 x 10 "
                             "IEA 15 MW, 12 x 4 rose)")
    args = parser.parse_args(argv)
    from floris import WindRose as FlorisRose

    if args.case == "c":
        iea = library_turbine("iea_15mw")
        farm = Farm.grid(10, 10, 7 * iea.rotor_diameter, 7 * iea.rotor_diameter, iea)
        table, floris_name = rose_table(12, np.array([6.0, 8.0, 10.0, 12.0])), "iea_15MW"
    else:
        acc = load_case("acc2019").farm
        farm = Farm(acc.x, acc.y, nrel5mw())
        table, floris_name = rose_table(72, np.arange(4.0, 24.0)), "nrel_5MW"
    f_rose = FlorisRose(*table)
    rose = WindRose.from_floris(f_rose)
    fm = floris_model(farm, floris_name)
    model = get_model("floris-gauss")
    pieces = model.formulation.pieces
    sweeps = {"today": pieces.sweep,
              "cut": build(pieces, deficit=_deficit_cut),
              "source+cut": build(pieces, source=_source, deficit=_deficit_from_source)}

    captured = []

    def capture(*a):
        captured.append(a)
        return sweeps["today"](*a)

    pieces.__dict__["sweep"] = capture
    yaw = np.random.default_rng(1).uniform(-20.0, 20.0, (rose.n_conditions, farm.n_turbines))
    for controls in (np.zeros_like(yaw), yaw):
        evaluate(farm, rose.inflow(), Controls(controls), model)
    pieces.__dict__["sweep"] = sweeps["today"]
    for name, sweep in sweeps.items():
        same = True
        for a in captured:
            outs = [[np.empty_like(x) for x in a[-7:]] for _ in range(2)]
            sweeps["today"](*a[:-7], *outs[0])
            sweep(*a[:-7], *outs[1])
            same &= all(np.array_equal(x, y) for x, y in zip(*outs, strict=True))
        print(f"{name}: sweep outputs {'bit-identical' if same else 'DIFFER'} "
              f"({len(captured)} calls x 7 outputs)")

    def floris_aep():
        fm.set(wind_data=f_rose)
        fm.run()
        return fm.get_farm_AEP()

    def with_sweep(sweep):
        def ours():
            pieces.__dict__["sweep"] = sweep
            try:
                return annual_energy(farm, model, rose).aep
            finally:
                pieces.__dict__["sweep"] = sweeps["today"]
        return ours

    fns = {"FLORIS 4.7": floris_aep, **{k: with_sweep(v) for k, v in sweeps.items()}}
    aeps = {name: fn() for name, fn in fns.items()}
    times = {name: [] for name in fns}
    for _ in range(args.repeat):
        for name, fn in fns.items():
            times[name].append(timed(fn))
    med = {name: [statistics.median(t[i] for t in ts) for i in (0, 1)]
           for name, ts in times.items()}
    f_wall, f_cpu = med["FLORIS 4.7"]
    print("\n| AEP with | AEP [Wh] | wall | CPU | ratio (wall) | ratio (CPU) |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, (wall, cpu) in med.items():
        print(f"| {name} | {aeps[name]!r} | {wall * 1e3:.1f} ms | {cpu * 1e3:.1f} ms | "
              f"{f_wall / wall:.1f}x | {f_cpu / cpu:.1f}x |")
    print("\nload average (1, 5, 15 min):", " ".join(f"{v:.2f}" for v in os.getloadavg()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
