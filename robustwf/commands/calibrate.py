"""``robustwf calibrate`` and ``robustwf validate``: fit wake parameters to high-fidelity slices
and compare parameter sets with a high-fidelity farm run.

:func:`register` adds both subcommands (:func:`register_calibrate`, :func:`register_validate`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from robustwf.wake.registry import names as formulation_names

__all__ = ["register", "register_calibrate", "register_validate", "run_calibrate",
           "run_validate"]


#: largest --popsize: the population (popsize x parameters) is evaluated in one batched call,
#: whose memory grows with popsize x parameters x data points (10^8 asked for 27 GiB; 100 x 6
#: parameters x the shipped slices is 0.3 GB per array); scipy's default is 15
MAX_POPSIZE = 100


def _names(text: str) -> list[str]:
    return [v.strip() for v in text.split(",") if v.strip()]


def _progress(quiet: bool):
    def show(line: str) -> None:
        if not quiet:
            print(line, file=sys.stderr, flush=True)
    return show


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``calibrate`` and ``validate`` (each only once, so that :data:`robustwf.cli.COMMANDS`
    may list this module under both names).

    Parameters
    ----------
    sub
        What ``ArgumentParser.add_subparsers`` returned.
    """
    if "calibrate" not in sub.choices:
        register_calibrate(sub)
    if "validate" not in sub.choices:
        register_validate(sub)


def register_calibrate(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``calibrate`` subcommand: ``robustwf calibrate DATA.nc --out params.yaml``.

    Parameters
    ----------
    sub
        What ``ArgumentParser.add_subparsers`` returned.
    """
    p = sub.add_parser(
        "calibrate", help="fit wake parameters to high-fidelity flow slices",
        description="Fit wake parameters to a slices dataset (robustwf.hifi schema 'slices'), "
                    "or with --from-plant to the paper's calibration set generated from a "
                    "plant's own steady flow: differential evolution with the whole "
                    "population evaluated in one batched surrogate call per generation, then "
                    "a least-squares polish. Writes the parameters, their standard errors and "
                    "the fit per slice distance as YAML (a case file names it with "
                    "model: {name: ..., params: {file: params.yaml}}).")
    p.add_argument("data", type=Path, nargs="?", default=None,
                   help="slices NetCDF file (e.g. data/hifi/calibration_rans.nc); not with "
                        "--from-plant")
    p.add_argument("--from-plant", choices=["emulator", "foxes"], default=None,
                   help="generate the calibration set from this plant's steady flow (the "
                        "case's turbine and plant settings) instead of reading DATA")
    p.add_argument("--case", default="acc2019",
                   help="case name or YAML file of --from-plant (default acc2019); its model "
                        "is the one fitted unless --model is given")
    p.add_argument("--plant-ti", type=lambda t: [float(v) for v in _names(t)], default=None,
                   help="--from-plant: comma-separated ambient turbulence intensities [-] "
                        "(default the case's and 0.10)")
    p.add_argument("--yaws", type=lambda t: [float(v) for v in _names(t)], default=None,
                   help="--from-plant: yaw angles at pitch 0 [deg] (default -30,-20,...,30)")
    p.add_argument("--pitches", type=lambda t: [float(v) for v in _names(t)], default=None,
                   help="--from-plant: pitch angles at yaw 0 [deg] (default 1,2,3,4)")
    p.add_argument("--grid", type=lambda t: [int(v) for v in _names(t)], default=None,
                   metavar="NY,NZ",
                   help="--from-plant: lateral and vertical points per slice (default 41,16)")
    p.add_argument("--save-slices", type=Path, default=None,
                   help="--from-plant: also write the generated slices dataset (NetCDF)")
    p.add_argument("--params", type=_names, default=None,
                   help="comma-separated parameters to fit (default alpha,beta,ka,kb,ad,bd)")
    p.add_argument("--model", default=None, choices=formulation_names(),
                   help="wake formulation (default bastankhah2016; with --from-plant the "
                        "case's model)")
    p.add_argument("--initial", help="starting parameter set name (default: the model's)")
    p.add_argument("--bounds", type=Path,
                   help="YAML mapping of name: [lower, upper] (default: the paper's bounds)")
    p.add_argument("--cases", type=_names, help="comma-separated case labels to use")
    p.add_argument("--x-d", type=lambda t: [float(v) for v in _names(t)],
                   help="comma-separated slice distances [D] to use")
    p.add_argument("--reference", choices=["background", "uniform"], default="background",
                   help="surrogate inflow: the data's turbine-free velocity (default) or "
                        "uniform")
    p.add_argument("--no-blockage", action="store_true",
                   help="ignore the data's blockage_factor (confinement speed-up)")
    p.add_argument("--popsize", type=int, default=12, help="population size per parameter")
    p.add_argument("--maxiter", type=int, default=150, help="maximum generations")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--no-polish", action="store_true", help="skip the least-squares polish")
    p.add_argument("--out", type=Path, required=True, help="YAML file to write")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run_calibrate)
    return p


def run_calibrate(args: argparse.Namespace) -> int:
    """Run ``robustwf calibrate``; returns the exit code.

    Parameters
    ----------
    args
        The parsed command-line arguments.
    """
    from robustwf.calibration import CALIBRATED_NAMES, SliceProblem, calibrate
    from robustwf.errors import ConfigError, InputError, check_count, read_yaml
    from robustwf.hifi.schema import SLICES, load

    check_count("--popsize", args.popsize, 1, MAX_POPSIZE,
                "the whole population is evaluated in one batched call")
    check_count("--maxiter", args.maxiter, 0)
    check_count("--seed", args.seed, 0)
    if args.out.is_dir():
        raise ConfigError("--out", "a YAML file to write, not a folder", str(args.out))
    progress = _progress(args.quiet)
    model: Any = args.model or "bastankhah2016"
    if args.from_plant is not None:
        if args.data is not None:
            raise InputError("data", "no slices file with --from-plant (the set is generated)",
                             str(args.data))
        ds, case_model = _plant_set(args, progress)
        if args.model is None:
            model = case_model
    else:
        if args.data is None:
            raise InputError("data", "a slices NetCDF file, or --from-plant emulator|foxes",
                             None)
        ds = load(args.data, SLICES)
    bounds: dict[str, Any] | None = None
    if args.bounds is not None:
        bounds = read_yaml(args.bounds, "--bounds") or {}
        if not isinstance(bounds, dict):
            raise ConfigError(str(args.bounds), "a mapping of name: [lower, upper]", bounds)
    for option, values, coord in (("--cases", args.cases, "case"), ("--x-d", args.x_d, "x_D")):
        known = ds[coord].values.tolist()
        if values is not None and not set(values) <= set(known):
            raise ConfigError(option, f"values among the data's {known}", values)
    problem = SliceProblem.from_dataset(ds, reference=args.reference, cases=args.cases,
                                        x_D=args.x_d, blockage=not args.no_blockage)
    _check_velocities(problem.u_cn)
    result = calibrate(problem, params=args.params or CALIBRATED_NAMES, model=model,
                       initial=args.initial, bounds=bounds, popsize=args.popsize,
                       maxiter=args.maxiter, seed=args.seed, polish=not args.no_polish,
                       progress=progress, reference=args.reference,
                       blockage=not args.no_blockage)
    _check_fit(result.rmse, problem.u_cn)
    result.extra["data"] = str(args.data) if args.data is not None else (
        str(args.save_slices) if args.save_slices is not None else "generated")
    result.extra["data_source"] = str(ds.attrs.get("source", ""))
    if args.from_plant is not None:
        result.extra["plant"] = args.from_plant
        result.extra["case"] = str(args.case)
    result.save_yaml(args.out)
    print(f"{'parameter':>10} {'value':>12} {'stderr':>10}   bounds")
    for n, v, e in zip(result.names, result.x, result.stderr, strict=False):
        lo, hi = result.bounds[n]
        print(f"{n:>10} {v:12.5g} {e:10.2g}   [{lo:.3g}, {hi:.3g}]")
    print("RMSE [m/s] per slice distance (initial -> calibrated):")
    for xd, v in result.rmse_by_distance.items():
        print(f"  {xd:4g} D: {result.rmse_by_distance_initial[xd]:.4f} -> {v:.4f}")
    print(f"  all : {result.rmse_initial:.4f} -> {result.rmse:.4f} ({result.n_points} points)")
    print(f"{result.generations} generations, {result.n_parameter_sets} parameter sets in "
          f"{result.n_batched_calls} batched calls; CPU {result.cpu_time:.1f} s, wall "
          f"{result.wall_time:.1f} s; wrote {args.out}")
    return 0


def _plant_set(args: argparse.Namespace, progress) -> tuple[Any, Any]:
    """The calibration set of ``--from-plant`` and the case's wake model."""
    from dataclasses import replace

    from robustwf.cases import load_case
    from robustwf.errors import InputError
    from robustwf.hifi.schema import SLICES, save
    from robustwf.plant.calibration_set import CalibrationSetSpec, plant_slices

    case = load_case(args.case)
    ti = float(case.inflow.arrays()[2][0])
    tis = args.plant_ti or sorted({round(ti, 6), 0.10 if abs(ti - 0.10) > 1e-9 else 0.06})
    spec = CalibrationSetSpec(turbulence_intensities=tuple(tis))
    if args.yaws is not None:
        spec = replace(spec, yaws=tuple(args.yaws))
    if args.pitches is not None:
        spec = replace(spec, pitches=tuple(args.pitches))
    if args.grid is not None:
        if len(args.grid) != 2:
            raise InputError("--grid", "two counts NY,NZ", args.grid)
        spec = replace(spec, y_D=(*spec.y_D[:2], args.grid[0]), z_D=(*spec.z_D[:2],
                                                                       args.grid[1]))
    ds = plant_slices(args.from_plant, case, spec, progress=progress)
    if args.save_slices is not None:
        save(ds, args.save_slices, SLICES)
        progress(f"wrote {args.save_slices}")
    return ds, case.model


def _check_velocities(u: Any) -> None:
    """``DataError`` unless the slices' velocities [m/s] are wind speeds a wake can have."""
    import numpy as np

    from robustwf.errors import DataError, check_range
    from robustwf.solver import MAX_WIND_SPEED

    check_range("u (the slices' streamwise velocity)", u[np.isfinite(u)], -MAX_WIND_SPEED,
                MAX_WIND_SPEED, error=DataError, unit="m/s")


def _check_fit(rmse: float, u: Any) -> None:
    """``DataError`` (nothing is written) when the calibrated surrogate is no closer to the data
    than their mean: the data are not a wake the model can describe."""
    import numpy as np

    from robustwf.errors import DataError

    spread = float(np.sqrt(np.nanmean((u - np.nanmean(u)) ** 2)))
    if not rmse < spread:
        raise DataError("data", "slices the surrogate fits better than their mean (calibrated "
                        f"RMSE below the data's spread, {spread:.4g} m/s)",
                        f"calibrated RMSE {rmse:.4g} m/s")


def register_validate(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``validate`` subcommand: ``robustwf validate FARM.nc --params FILE``.

    Parameters
    ----------
    sub
        What ``ArgumentParser.add_subparsers`` returned.
    """
    p = sub.add_parser(
        "validate", help="compare parameter sets with a high-fidelity farm flow",
        description="Compare the surrogate under named and calibrated parameter sets with a "
                    "farm-flow dataset (robustwf.hifi schema 'farm_flow'): per-turbine power, "
                    "hub-height wake profiles and the plane's RMS error.")
    p.add_argument("data", type=Path, help="farm-flow NetCDF file (e.g. data/hifi/"
                   "validation_farm_rans.nc)")
    p.add_argument("--params", type=Path, action="append", default=[],
                   help="parameter YAML written by 'robustwf calibrate' (repeatable)")
    p.add_argument("--named", action="append", default=None,
                   help="shipped parameter set of the model (repeatable; default florisse_m)")
    p.add_argument("--model", default="bastankhah2016",
                   choices=formulation_names(), help="wake formulation")
    p.add_argument("--stations", type=lambda t: [float(v) for v in _names(t)],
                   default=[2.0, 4.0], help="profile distances behind each column [D]")
    p.add_argument("--reference", choices=["background", "uniform"], default="background",
                   help="surrogate inflow: the data's turbine-free velocity (default) or "
                        "uniform")
    p.add_argument("--no-blockage", action="store_true",
                   help="ignore the data's blockage_factor (confinement speed-up)")
    p.add_argument("--figures", type=Path, help="folder for PNG figures")
    p.add_argument("--out", type=Path, help="NetCDF file for the comparison")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run_validate)
    return p


def _load_params(path: Path, model: str):
    """A parameter file of any formulation (:func:`robustwf.cases.load_params_file`)."""
    from robustwf.cases import load_params_file

    return load_params_file(path, model)


def run_validate(args: argparse.Namespace) -> int:
    """Run ``robustwf validate``; returns the exit code.

    Parameters
    ----------
    args
        The parsed command-line arguments.
    """
    from robustwf.calibration import validate_farm
    from robustwf.commands.common import print_json
    from robustwf.errors import ConfigError
    from robustwf.hifi.schema import FARM_FLOW, load, save
    from robustwf.wake.params import parameter_set

    if args.out is not None and args.out.is_dir():
        raise ConfigError("--out", "a NetCDF file to write, not a folder", str(args.out))
    progress = _progress(args.quiet)
    ds = load(args.data, FARM_FLOW)
    sets = {}
    for name in (args.named if args.named is not None else ["florisse_m"]):
        sets[name] = parameter_set(args.model, name)
    for path in args.params:
        sets[path.stem] = _load_params(path, args.model)
    result = validate_farm(ds, sets, model=args.model, stations_D=args.stations,
                           reference=args.reference, blockage=not args.no_blockage,
                           progress=progress)
    if args.out is not None:
        save(result.dataset, args.out)
    if args.figures is not None:
        from robustwf.plotting import calibration as figures

        for path in figures.validation_figures(result, args.figures):
            progress(f"wrote {path}")
    if args.json:
        print_json(result.summary)
        return 0
    p_hifi = ds["power"].values
    header = f"{'turbine':>7} {'yaw deg':>8} {'hifi MW':>8}" + "".join(
        f" {n[:12]:>12}" for n in sets)
    print(header)
    for i in range(p_hifi.size):
        row = f"{f'T{i + 1}':>7} {float(ds['yaw'][i]):8.1f} {p_hifi[i] / 1e6:8.3f}"
        row += "".join(f" {result.dataset['power'].values[k, i] / 1e6:12.3f}"
                       for k in range(len(sets)))
        print(row)
    for n, s in result.summary.items():
        print(f"{n}: farm power {s['farm_power_W'] / 1e6:.3f} MW "
              f"({100 * s['farm_power_relative_error']:+.1f} %), power RMSE "
              f"{s['power_rmse_W'] / 1e3:.0f} kW, plane RMSE {s['plane_rmse_m_s']:.3f} m/s, "
              f"profile RMSE {s['profile_rmse_m_s']:.3f} m/s")
    return 0
