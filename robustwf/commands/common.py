"""Options shared by the subcommands: how a farm, a model and an inflow are chosen."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

from robustwf.errors import (
    ConfigError,
    InputError,
    check_finite,
    check_positive,
    check_range,
    read_yaml,
)
from robustwf.wake.registry import names as formulation_names

__all__ = [
    "add_farm_options",
    "available_cpus",
    "check_pitch",
    "farm_and_model",
    "float_list",
    "inflow_from_args",
    "print_json",
]


def float_list(text: str) -> list[float]:
    """Parse a comma-separated list of numbers (``"0,5,-3"``).

    Parameters
    ----------
    text
        The numbers, comma-separated.
    """
    try:
        return [float(v) for v in text.split(",") if v.strip() != ""]
    except ValueError as err:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, received {text!r}"
        ) from err


def add_case_positional(p: argparse.ArgumentParser) -> None:
    """Add an optional positional ``CASE`` (the same as ``--case``; read by
    :func:`take_case_positional`).

    Parameters
    ----------
    p
        The subcommand's parser.
    """
    p.add_argument("case_name", nargs="?", metavar="CASE",
                   help="shipped case name or case YAML file (same as --case)")


def take_case_positional(args: argparse.Namespace) -> None:
    """Move a positional ``CASE`` into ``args.case``; both given is an error.

    Parameters
    ----------
    args
        The parsed arguments (of a parser with :func:`add_case_positional`).
    """
    if args.case_name is not None:
        if args.case is not None:
            raise InputError("CASE/--case", "one of them", (args.case_name, args.case))
        args.case = args.case_name


def add_farm_options(parser: argparse.ArgumentParser) -> None:
    """``--case``, ``--farm``, ``--x``/``--y``, ``--turbine``, ``--rotor-diameter``,
    ``--allow-close``, ``--model``, ``--params``.

    Parameters
    ----------
    parser
        The subcommand's parser.
    """
    g = parser.add_argument_group("farm and model")
    g.add_argument("--case", help="shipped case name (acc2019) or case YAML file")
    g.add_argument("--farm", type=Path, help="windIO wind_farm YAML file")
    g.add_argument("--x", type=float_list, help="turbine x coordinates [m], comma-separated")
    g.add_argument("--y", type=float_list, help="turbine y coordinates [m], comma-separated")
    g.add_argument(
        "--turbine",
        help="turbine: a library name (nrel5mw, iea_3.4mw, iea_10mw, iea_15mw, iea_22mw, "
        "dtu_10mw) or a windIO turbine YAML file (default: the case's, else nrel5mw)",
    )
    g.add_argument("--rotor-diameter", type=float, help="override the rotor diameter [m]")
    g.add_argument("--allow-close", action="store_true",
                   help="accept turbines closer than one rotor diameter (refused by default)")
    g.add_argument(
        "--model",
        choices=formulation_names(),
        help="wake formulation (default: the case's, else bastankhah2016)",
    )
    g.add_argument(
        "--params",
        type=Path,
        help="YAML file of parameter overrides (keys of WakeParams; optional 'base')",
    )


def farm_and_model(args: argparse.Namespace) -> tuple[Any, Any, Any]:
    """The farm, wake model and nominal inflow chosen by :func:`add_farm_options`.

    Parameters
    ----------
    args
        The parsed command-line arguments.
    """

    from robustwf.cases import build_model, load_case
    from robustwf.farm import Farm, load_windio_farm
    from robustwf.solver import Inflow
    from robustwf.turbine import nrel5mw
    from robustwf.turbine_library import load_turbine

    turbine = None if args.turbine is None else load_turbine(args.turbine)
    sources = [args.case is not None, args.farm is not None, args.x is not None]
    if sum(sources) != 1:
        raise InputError(
            "--case/--farm/--x",
            "exactly one way to give the farm",
            {"case": args.case, "farm": args.farm, "x": args.x},
        )
    inflow = Inflow()
    model_spec: Any = None
    if args.case is not None:
        case = load_case(args.case)
        farm, inflow = case.farm, case.inflow
        model_spec = {"name": case.model.name, "params": case.model.params}
        if turbine is not None:
            farm = farm.with_turbine(turbine)
    elif args.farm is not None:
        farm = load_windio_farm(args.farm, turbine, allow_close=args.allow_close)
    else:
        if args.y is None or len(args.y) != len(args.x):
            raise InputError("--y", f"{len(args.x)} coordinates like --x", args.y)
        farm = Farm(args.x, args.y, turbine or nrel5mw(), allow_close=args.allow_close)
    if args.rotor_diameter is not None:
        diameter = check_positive("--rotor-diameter", args.rotor_diameter, unit="m")
        farm = farm.with_turbine(farm.turbine.replace(rotor_diameter=diameter))
    if args.model is not None:
        model_spec = {"name": args.model}
    overrides = None
    if args.params is not None:
        overrides = read_yaml(args.params, "--params") or {}
        if not isinstance(overrides, dict):
            raise ConfigError(str(args.params), "a mapping of parameter overrides", overrides)
    if overrides is not None:
        spec = dict(model_spec or {"name": "bastankhah2016"})
        base = spec.pop("params", None)
        model = build_model(spec)
        params = model.params if base is None else base
        if "base" in overrides:
            overrides = dict(overrides)
            params = build_model({"name": model.name, "params": overrides.pop("base")}).params
        overrides = {k: check_finite(f"--params {args.params}: {k}", v, error=ConfigError)
                     for k, v in overrides.items()}
        model = build_model({"name": model.name, "params": params.with_overrides(overrides)})
    else:
        model = build_model(model_spec)
    return farm, model, inflow


def inflow_from_args(args: argparse.Namespace, inflow: Any) -> Any:
    """``inflow`` with ``--wind-speed`` [m/s], ``--wind-direction`` [deg] and ``--ti`` [-]
    applied where given.

    Parameters
    ----------
    args
        The parsed command-line arguments.
    inflow
        The nominal :class:`~robustwf.solver.Inflow`.
    """
    from dataclasses import replace

    changes = {"wind_speed": args.wind_speed, "wind_direction": args.wind_direction,
               "turbulence_intensity": args.ti}
    return replace(inflow, **{k: v for k, v in changes.items() if v is not None})


def available_cpus() -> int:
    """The CPU cores this process may run on (its affinity mask, else ``os.cpu_count()``)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def check_workers(field: str, value: Any, hint: str = "") -> int:
    """A count of local worker processes in [1, the cores this process may use], as an int.

    Parameters
    ----------
    field
        The option, shown in the error (``"--workers"``).
    value
        The count asked for.
    hint
        Appended to the reason (e.g. where more workers can be had).
    """
    from robustwf.errors import check_count

    cores = available_cpus()
    return check_count(field, value, 1, cores, f"the {cores} cores this process may use{hint}")


def check_pitch(field: str, values: Any, turbine: Any) -> Any:
    """Blade pitch values [deg] within the turbine's pitch table, as floats.

    The surrogate clamps pitch to its table (and ignores it without one), so a value outside
    would be computed as the table's edge without a word.

    Parameters
    ----------
    field
        Name of the option, shown in the error.
    values
        The pitch values [deg] (``None`` passes through).
    turbine
        The :class:`~robustwf.turbine.Turbine`.

    Returns
    -------
    numpy.ndarray or None
        The values as a float array.
    """
    import numpy as np

    if values is None:
        return None
    table = turbine.pitch_table
    if table is None:
        pitch = np.atleast_1d(check_finite(field, values, unit="deg"))
        if np.any(pitch != 0):
            raise InputError(field, f"0 [deg] (turbine {turbine.name} has no pitch table)",
                             values)
        return pitch
    low, high = float(table.pitch_deg[0]), float(table.pitch_deg[-1])
    return np.atleast_1d(check_range(f"{field} (the pitch table of {turbine.name})", values,
                                     low, high, unit="deg"))


def print_json(payload: dict[str, Any]) -> None:
    """Print a mapping as JSON, converting NumPy arrays and scalars.

    Parameters
    ----------
    payload
        The mapping to print.
    """
    import numpy as np

    def default(obj: Any) -> Any:
        if isinstance(obj, np.ndarray):
            return obj.tolist()
        if isinstance(obj, np.generic):
            return obj.item()
        raise TypeError(type(obj).__name__)

    print(json.dumps(payload, default=default, indent=2))
