"""``robustwf evaluate``: turbine and farm power of one operating point."""

from __future__ import annotations

import argparse

from robustwf.commands.common import (
    add_farm_options,
    check_pitch,
    farm_and_model,
    float_list,
    inflow_from_args,
    print_json,
)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``evaluate`` subcommand to an ``argparse`` subparsers object.

    Parameters
    ----------
    sub
        What ``ArgumentParser.add_subparsers`` returned.
    """
    p = sub.add_parser(
        "evaluate",
        help="evaluate the surrogate for one operating point",
        description="Evaluate the steady-state wake surrogate: power, speed, TI "
        "and thrust of every turbine.",
    )
    add_farm_options(p)
    p.add_argument("--wind-speed", type=float, help="free-stream wind speed [m/s]")
    p.add_argument(
        "--wind-direction",
        type=float,
        help="meteorological wind direction [deg] (270 = from the west)",
    )
    p.add_argument("--ti", type=float, help="ambient turbulence intensity [-]")
    p.add_argument(
        "--yaw",
        type=float_list,
        help="yaw per turbine [deg], comma-separated "
        "(FLORIS sign: positive deflects the wake to -y for wind from 270)",
    )
    p.add_argument("--pitch", type=float_list, help="blade pitch per turbine [deg]")
    p.add_argument(
        "--backend",
        choices=("auto", "numba", "numpy"),
        default="auto",
        help="the solver's sweep: 'auto' (default) NumPy for a small farm, which spares a "
        "one-shot run numba's start-up, else the compiled numba kernels; the results agree "
        "to rounding",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``robustwf evaluate``; returns the exit code.

    Parameters
    ----------
    args
        The parsed command-line arguments.
    """
    import numpy as np

    from robustwf.errors import InputError
    from robustwf.solver import Controls, evaluate

    farm, model, inflow = farm_and_model(args)
    inflow = inflow_from_args(args, inflow)
    n = farm.n_turbines
    for name in ("yaw", "pitch"):
        value = getattr(args, name)
        if value is not None and len(value) not in (1, n):
            raise InputError(f"--{name}", f"1 or {n} comma-separated values", value)
    pitch = check_pitch("--pitch", args.pitch, farm.turbine)
    controls = Controls(yaw=np.asarray(args.yaw or [0.0]),
                        pitch=np.asarray([0.0] if pitch is None else pitch))
    r = evaluate(farm, inflow, controls, model, backend=args.backend)
    payload = {
        "model": model.name,
        "turbine_power_W": r.power[0],
        "turbine_velocity_m_s": r.rotor_speed[0],
        "turbine_ti": r.turbulence_intensity[0],
        "turbine_ct": r.thrust_coefficient[0],
        "farm_power_W": float(r.farm_power[0]),
    }
    if args.json:
        print_json(payload)
    else:
        print(
            f"model {model.name}; wind {float(np.atleast_1d(inflow.wind_speed)[0]):.2f} m/s from "
            f"{float(np.atleast_1d(inflow.wind_direction)[0]):.1f} deg, "
            f"TI {float(np.atleast_1d(inflow.turbulence_intensity)[0]):.3f}"
        )
        print(f"{'turbine':>7} {'yaw deg':>8} {'u m/s':>7} {'TI':>6} {'Ct':>6} {'power MW':>9}")
        for i in range(n):
            print(
                f"{f'T{i + 1}':>7} {r.yaw[0, i]:8.2f} {r.rotor_speed[0, i]:7.3f} "
                f"{r.turbulence_intensity[0, i]:6.3f} {r.thrust_coefficient[0, i]:6.3f} "
                f"{r.power[0, i] / 1e6:9.4f}"
            )
        print(f"farm power {r.farm_power[0] / 1e6:.4f} MW")
    return 0
