"""``robustwf optimize``: robust yaw set-points for one nominal operating point."""

from __future__ import annotations

import argparse

import numpy as np

from robustwf.commands.common import (
    add_farm_options,
    farm_and_model,
    float_list,
    inflow_from_args,
    print_json,
)
from robustwf.optimization.objectives import OBJECTIVES
from robustwf.optimization.settings import SOLVERS, YAW_FRAMES

__all__ = ["MAX_POINTS", "register", "run"]

#: most wind-direction scenarios of one optimisation: every candidate yaw is evaluated in every
#: scenario at once, so memory and time grow with the count (1,000,000 ran > 20 min at 8-10 GB);
#: the paper uses 5, and Gauss-Hermite quadrature of a normal is exact to 1e-6 long before 1000
MAX_POINTS = 1000


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``optimize`` subcommand to an ``argparse`` subparsers object.

    Parameters
    ----------
    sub
        What ``ArgumentParser.add_subparsers`` returned.
    """
    p = sub.add_parser(
        "optimize",
        help="optimise yaw set-points over uncertain wind directions",
        description="Scenario-based robust yaw optimisation: maximise the expected farm power, "
        "its CVaR or its worst case over a discretised wind-direction distribution "
        "(the 2019 tutorial's 5 points on [-2 sigma, 2 sigma]).",
    )
    add_farm_options(p)
    p.add_argument(
        "--wind-speed", type=float, help="free-stream wind speed [m/s] (default: the case's)"
    )
    p.add_argument(
        "--wind-direction",
        type=float,
        help="nominal meteorological wind direction [deg] (270 = from the west)",
    )
    p.add_argument("--ti", type=float, help="ambient turbulence intensity [-]")
    p.add_argument(
        "--sigma",
        type=float,
        default=0.0,
        help="standard deviation of the wind direction [deg] (0: deterministic)",
    )
    p.add_argument(
        "--points", type=int, default=5, help="scenarios of the wind direction (default 5)"
    )
    p.add_argument(
        "--discretisation",
        choices=["paper", "gauss-hermite"],
        default="paper",
        help="paper: equally spaced on [-2 sigma, 2 sigma] with normal-pdf weights "
        "(default); gauss-hermite: Gauss-Hermite quadrature",
    )
    p.add_argument(
        "--objective",
        choices=list(OBJECTIVES),
        default="expected",
        help="expected farm power (default), CVaR of the power loss, or worst case",
    )
    p.add_argument(
        "--alpha",
        type=float,
        default=0.9,
        help="CVaR level: mean power over the worst 1 - alpha (default 0.9)",
    )
    p.add_argument(
        "--bounds",
        type=float_list,
        default=[-25.0, 25.0],
        help="yaw bounds low,high [deg] (default -25,25)",
    )
    p.add_argument(
        "--pitch-bounds",
        type=float_list,
        default=None,
        help="optimise pitch too, within low,high [deg] (e.g. 0,5)",
    )
    p.add_argument(
        "--yaw-frame",
        choices=list(YAW_FRAMES),
        default="heading",
        help="heading: the nacelle heading is held while the wind direction varies "
        "(default); wind: the misalignment is held (the 2019 code)",
    )
    p.add_argument(
        "--solver",
        choices=list(SOLVERS),
        default="fast",
        help="fast: batched sweep + L-BFGS-B/SLSQP (default); scp: cvxpy "
        "sequential convex programme",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def _pair(name: str, values: list[float] | None, within: tuple[float, float],
          closed: str = "both") -> tuple[float, float] | None:
    from robustwf.errors import InputError, check_bounds

    if values is None:
        return None
    if len(values) != 2:
        raise InputError(name, "two comma-separated numbers low,high [deg]", values)
    return check_bounds(name, values, within=within, closed=closed)


def _checked_args(args: argparse.Namespace, farm) -> dict:
    """The solver's bounds, after checking ``--sigma``, ``--points`` and the bounds."""
    from robustwf.errors import check_count, check_positive

    check_positive("--sigma", args.sigma, allow_zero=True, unit="deg")
    check_count("--points", args.points, 1, MAX_POINTS,
                "scenarios are evaluated together, so memory grows with the count")
    table = farm.turbine.pitch_table
    pitch_range = (0.0, 0.0) if table is None else (float(table.pitch_deg[0]),
                                                     float(table.pitch_deg[-1]))
    return {"bounds": _pair("--bounds", args.bounds, (-90.0, 90.0), "neither"),
            "pitch_bounds": _pair("--pitch-bounds", args.pitch_bounds, pitch_range)}


def run(args: argparse.Namespace) -> int:
    """Run the optimisation and print its result.

    Parameters
    ----------
    args
        The parsed command-line arguments.
    """
    from robustwf.conventions import paper_yaw_from_yaw
    from robustwf.optimization import optimize_yaw, wind_direction_scenarios

    farm, model, inflow = farm_and_model(args)
    inflow = inflow_from_args(args, inflow)
    bounds = _checked_args(args, farm)
    scenarios = wind_direction_scenarios(
        inflow, args.sigma, n=args.points, method=args.discretisation
    )
    result = optimize_yaw(
        farm,
        model,
        scenarios,
        args.objective,
        alpha=args.alpha,
        **bounds,
        yaw_frame=args.yaw_frame,
        solver=args.solver,
    )
    if args.json:
        payload = result.to_dict()
        payload["model"] = model.name
        print_json(payload)
        return 0
    print(
        f"model {model.name}; wind {float(scenarios.wind_speed[0]):.2f} m/s from "
        f"{scenarios.nominal_wind_direction:.1f} deg, TI {float(inflow.turbulence_intensity):.3f}"
        f", sigma {args.sigma:g} deg ({scenarios.n_scenarios} scenarios, {args.discretisation})"
    )
    print(
        f"objective {result.objective}"
        + (f" (alpha {result.alpha:g})" if result.objective == "cvar" else "")
        + f", frame {result.yaw_frame}, solver {result.solver}: {result.status}"
    )
    print(f"{'turbine':>7} {'yaw deg':>8} {'paper deg':>9} {'pitch deg':>9}")
    paper = paper_yaw_from_yaw(result.yaw) + 0.0
    for i in range(farm.n_turbines):
        print(f"{f'T{i + 1}':>7} {result.yaw[i]:8.2f} {paper[i]:9.2f} {result.pitch[i]:9.2f}")
    print(
        f"expected farm power {result.expected_farm_power / 1e6:.4f} MW "
        f"(baseline {result.baseline_expected_farm_power / 1e6:.4f} MW, "
        f"gain {result.gain_pct:+.2f} %)"
    )
    print(
        f"{result.evaluations} candidates x {scenarios.n_scenarios} scenarios in "
        f"{result.solver_calls} solver calls, {result.wall_time * 1e3:.1f} ms"
    )
    return 0 if np.isfinite(result.expected_farm_power) else 1
