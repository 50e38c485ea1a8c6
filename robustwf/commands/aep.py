"""``robustwf aep``: annual energy production over a wind rose, with and without wake steering."""

from __future__ import annotations

import argparse
from pathlib import Path

from robustwf.commands.common import (
    add_case_positional,
    add_farm_options,
    farm_and_model,
    print_json,
    take_case_positional,
)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``aep`` subcommand to an ``argparse`` subparsers object.

    Parameters
    ----------
    sub
        What ``ArgumentParser.add_subparsers`` returned.
    """
    p = sub.add_parser(
        "aep",
        help="annual energy production over a wind rose, with and without wake steering",
        description="AEP of a farm over a wind rose (windIO energy resource, CSV or FLORIS "
        "WindRose layout), per wind direction and in total; with --steering the yaw is "
        "optimised per condition and the gain is reported.",
    )
    add_case_positional(p)
    add_farm_options(p)
    p.add_argument("--rose", type=Path, required=True,
                   help="wind rose: windIO energy-resource YAML, CSV (wind_direction, "
                   "wind_speed[, turbulence_intensity, frequency]) or FLORIS WindRose YAML")
    p.add_argument("--ti", type=float, default=0.06,
                   help="turbulence intensity where the rose gives none [-] (default 0.06)")
    p.add_argument("--steering", action="store_true", help="optimise the yaw per condition")
    p.add_argument("--sigma", type=float, default=0.0,
                   help="wind-direction standard deviation of the robust yaw [deg] (default 0)")
    p.add_argument("--bounds", type=float, nargs=2, default=(-25.0, 25.0),
                   metavar=("LOW", "HIGH"), help="yaw bounds [deg] (default -25 25)")
    p.add_argument("--workers", type=int, default=1,
                   help="processes for the steering optimisation (default 1: here)")
    p.add_argument("--out", type=Path, help="write the per-condition results as NetCDF")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``robustwf aep``; returns the exit code.

    Parameters
    ----------
    args
        The parsed command-line arguments.
    """
    from robustwf.aep import annual_energy, load_wind_rose
    from robustwf.commands.common import check_workers
    from robustwf.errors import check_positive, check_range

    check_range("--ti", args.ti, 0.0, 1.0)
    check_positive("--sigma", args.sigma, allow_zero=True, unit="deg")
    check_workers("--workers", args.workers)
    take_case_positional(args)
    farm, model, inflow = farm_and_model(args)
    rose = load_wind_rose(args.rose, ti=args.ti)
    options = {}
    if args.steering:
        options = {"sigma": args.sigma, "bounds": tuple(args.bounds)}
    if args.workers > 1 and args.steering:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(args.workers) as pool:
            result = annual_energy(farm, model, rose, steering=True, base=inflow,
                                   executor=pool, **options)
    else:
        result = annual_energy(farm, model, rose, steering=args.steering, base=inflow,
                               **options)
    if args.out is not None:
        write_result(result, args.out)
    per_dir = result.by_direction()
    summary = {"model": model.name, "turbine": farm.turbine.name,
               "n_turbines": farm.n_turbines, **result.summary()}
    if args.json:
        print_json({**summary, "by_direction": {
            "wind_direction_deg": per_dir["wind_direction"],
            "energy_GWh": per_dir["energy"] / 1e9,
            "baseline_energy_GWh": per_dir["baseline_energy"] / 1e9,
            "gain": per_dir["gain"]}})
        return 0
    print(f"{summary['n_turbines']} x {summary['turbine']}, model {model.name}; rose "
          f"{rose.name}: {rose.n_conditions} conditions")
    print(" dir deg  baseline GWh   steered GWh  gain %")
    for wd, e, b, g in zip(per_dir["wind_direction"], per_dir["energy"],
                           per_dir["baseline_energy"], per_dir["gain"], strict=True):
        print(f"{wd:8.1f} {b / 1e9:13.4f} {e / 1e9:13.4f} {100 * g:7.3f}")
    print(f"AEP {result.aep / 1e9:.4f} GWh (no steering {result.baseline_aep / 1e9:.4f} GWh, "
          f"gain {100 * result.gain:.3f} %), {result.wall_time:.2f} s")
    return 0


def write_result(result, path: Path) -> None:
    """Write an :class:`~robustwf.aep.AEPResult` per condition as NetCDF (atomically).

    Parameters
    ----------
    result
        The result.
    path
        The NetCDF file.
    """
    import xarray as xr

    from robustwf.io import write_netcdf

    rose = result.rose
    ds = xr.Dataset(
        {
            "frequency": ("condition", rose.frequency, {"units": "1"}),
            "farm_power": ("condition", result.farm_power, {"units": "W"}),
            "baseline_farm_power": ("condition", result.baseline_farm_power, {"units": "W"}),
            "energy": ("condition", result.energy, {"units": "Wh"}),
            "yaw": (("condition", "turbine"), result.yaw, {"units": "deg"}),
        },
        coords={
            "wind_direction": ("condition", rose.wind_direction, {"units": "deg"}),
            "wind_speed": ("condition", rose.wind_speed, {"units": "m/s"}),
            "turbulence_intensity": ("condition", rose.turbulence_intensity, {"units": "1"}),
        },
        attrs={"aep_Wh": result.aep, "baseline_aep_Wh": result.baseline_aep,
               "gain": result.gain, "steering": int(result.steering)},
    )
    write_netcdf(ds, path)
