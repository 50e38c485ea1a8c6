"""``robustwf lut``: a robust wake-steering lookup table over direction x speed x TI."""

from __future__ import annotations

import argparse
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from robustwf.commands.common import (
    add_case_positional,
    add_farm_options,
    farm_and_model,
    float_list,
    print_json,
    take_case_positional,
)


def direction_grid(text: str) -> list[float]:
    """Directions [deg] from ``"START:STOP:STEP"`` (STOP excluded) or a comma-separated list.

    Parameters
    ----------
    text
        The grid.
    """
    if ":" not in text:
        return float_list(text)
    try:
        start, stop, step = (float(v) for v in text.split(":"))
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected START:STOP:STEP, received {text!r}") from err
    if step <= 0 or stop <= start:
        raise argparse.ArgumentTypeError(f"expected START < STOP and STEP > 0, received {text!r}")
    import numpy as np

    return np.arange(start, stop, step).tolist()


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``lut`` subcommand to an ``argparse`` subparsers object.

    Parameters
    ----------
    sub
        What ``ArgumentParser.add_subparsers`` returned.
    """
    p = sub.add_parser(
        "lut",
        help="build a robust wake-steering yaw lookup table over direction, speed and TI",
        description="Optimise the yaw at every node of a wind direction x speed x TI grid "
        "(expected power over a wind-direction uncertainty --sigma) and write the table as "
        "NetCDF; optionally smooth it, score it on a wind rose and draw its figures.",
    )
    add_case_positional(p)
    add_farm_options(p)
    p.add_argument("--directions", type=direction_grid, default=direction_grid("0:360:2"),
                   help="wind directions [deg]: START:STOP:STEP or a list (default 0:360:2)")
    p.add_argument("--speeds", type=float_list, default=[8.0],
                   help="wind speeds [m/s], comma-separated (default 8)")
    p.add_argument("--tis", type=float_list, default=[0.06],
                   help="turbulence intensities [-], comma-separated (default 0.06)")
    p.add_argument("--sigma", type=float, default=0.0,
                   help="wind-direction standard deviation the yaw is robust to [deg] "
                   "(default 0)")
    p.add_argument("--n-points", type=int, default=5,
                   help="wind-direction scenarios per node when sigma > 0 (default 5)")
    p.add_argument("--method", choices=("serial-refine", "fast"), default="serial-refine",
                   help="optimiser: a serial refine batched over all nodes (default), or the "
                   "fast solver of robustwf optimize per node")
    p.add_argument("--bounds", type=float, nargs=2, default=(-25.0, 25.0),
                   metavar=("LOW", "HIGH"), help="yaw bounds [deg] (default -25 25)")
    p.add_argument("--smooth", type=float, default=0.0,
                   help="Gaussian smoothing along direction, its standard deviation [deg]")
    p.add_argument("--workers", type=int, default=1,
                   help="local processes (default 1: here)")
    p.add_argument("--scheduler",
                   help="a dask scheduler address (tcp://HOST:PORT) to solve the nodes on")
    p.add_argument("--out", type=Path, default=Path("yaw_table.nc"),
                   help="NetCDF file of the table (default yaw_table.nc)")
    p.add_argument("--rose", type=Path,
                   help="score the table on this wind rose: AEP with it and without steering")
    p.add_argument("--figures", type=Path,
                   help="folder for the figures (yaw vs direction; AEP gain per direction)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


@contextmanager
def executor_for(args: argparse.Namespace) -> Iterator[Any]:
    """``None``, a process pool or a dask client, as ``--workers``/``--scheduler`` ask.

    Parameters
    ----------
    args
        The parsed command-line arguments.
    """
    if args.scheduler:
        import distributed

        with distributed.Client(args.scheduler) as client:
            yield client
    elif args.workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(args.workers) as pool:
            yield pool
    else:
        yield None


def run(args: argparse.Namespace) -> int:
    """Run ``robustwf lut``; returns the exit code.

    Parameters
    ----------
    args
        The parsed command-line arguments.
    """
    from robustwf.commands.common import check_workers
    from robustwf.errors import check_count, check_positive, check_range
    from robustwf.lut import build_table
    from robustwf.solver import MAX_WIND_SPEED

    check_range("--speeds", args.speeds, 0.0, MAX_WIND_SPEED, closed="right", unit="m/s")
    check_range("--tis", args.tis, 0.0, 1.0)
    check_range("--directions", args.directions, -3600.0, 3600.0, unit="deg")
    check_positive("--sigma", args.sigma, allow_zero=True, unit="deg")
    check_count("--n-points", args.n_points, 1, 1000, "scenarios per node, each evaluated")
    if args.smooth is not None:
        check_positive("--smooth", args.smooth, allow_zero=True, unit="deg")
    check_workers("--workers", args.workers)
    take_case_positional(args)
    farm, model, inflow = farm_and_model(args)
    with executor_for(args) as executor:
        table = build_table(farm, model, args.directions, args.speeds, args.tis,
                            sigma=args.sigma, n_points=args.n_points, bounds=tuple(args.bounds),
                            base=inflow, method=args.method, executor=executor)
    table = table.smoothed(args.smooth)
    table.save(args.out)
    payload: dict[str, Any] = {"out": str(args.out), "shape": list(table.shape),
                               "n_turbines": table.n_turbines, **table.attrs}
    score = None
    if args.rose is not None:
        from robustwf.aep import annual_energy, load_wind_rose

        rose = load_wind_rose(args.rose)
        yaw = table.yaw(rose.wind_direction, rose.wind_speed, rose.turbulence_intensity)
        score = annual_energy(farm, model, rose, yaw=yaw, base=inflow)
        payload.update({"aep_GWh": score.aep / 1e9, "baseline_aep_GWh": score.baseline_aep / 1e9,
                        "gain_percent": 100 * score.gain})
    if args.figures is not None:
        from robustwf.plotting.lut import plot_gain_by_direction, plot_yaw_table

        args.figures.mkdir(parents=True, exist_ok=True)
        figures = [plot_yaw_table(table, args.figures / "lut_yaw.png")]
        if score is not None:
            figures.append(plot_gain_by_direction({"table": score.by_direction()},
                                                  args.figures / "lut_gain.png"))
        payload["figures"] = [str(f) for f in figures]
    if args.json:
        print_json(payload)
        return 0
    d, u, i = table.shape
    print(f"yaw table {d} directions x {u} speeds x {i} TI x {table.n_turbines} turbines "
          f"({table.attrs['method']}, sigma {table.attrs['sigma_deg']:g} deg) in "
          f"{table.attrs['wall_time_s']:.1f} s -> {args.out}")
    if score is not None:
        print(f"on rose {args.rose.name}: AEP {score.aep / 1e9:.4f} GWh, no steering "
              f"{score.baseline_aep / 1e9:.4f} GWh, gain {100 * score.gain:.3f} %")
    for f in payload.get("figures", []):
        print(f"figure {f}")
    return 0
