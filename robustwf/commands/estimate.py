"""``robustwf estimate``: the ambient state [U, I, phi] from turbine measurements.

One sample on the command line::

    robustwf estimate --case acc2019 --powers P0,...,P8 --yaw 0 --wind-directions d0,...,d8 --json

or a time series (``--series FILE``: NetCDF with dims time, turbine and variables power [W],
yaw [deg], optional pitch [deg] and wind_direction [deg]; or the same as a long CSV with columns
time, turbine, power, yaw, ...). Prints ``wind_speed_m_s``, ``turbulence_intensity``,
``wind_direction_deg`` and their ``*_std``.

Exit codes: 0 for a credible estimate; 2 (one error line, nothing on standard output) when no
usable measurement arrived (every power missing, zero or negative; for ``wind-direction``, every
reading missing), since the prior is no estimate; 3 when the estimate sits at a bound with a
large standard deviation (status ``at-bound``: printed, with a warning line on standard error).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from robustwf.commands.common import check_pitch, float_list, print_json

if TYPE_CHECKING:
    import numpy as np

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``estimate`` subcommand to ``sub``.

    Parameters
    ----------
    sub
        What ``ArgumentParser.add_subparsers`` returned.
    """
    p = sub.add_parser("estimate", help="estimate wind speed, turbulence intensity and direction",
                       description="Estimate the ambient state [U, I, phi] from turbine powers "
                                   "(and per-turbine wind directions) with the batch "
                                   "least-squares fit of the 2019 tutorial, the unscented Kalman "
                                   "filter, or direction fusion alone.")
    p.add_argument("--case", default="acc2019",
                   help="shipped case name or case YAML file (default acc2019)")
    p.add_argument("--estimator", choices=["batch", "ukf", "wind-direction"], default="batch",
                   help="estimator (default batch)")
    src = p.add_argument_group("measurements (one sample, or --series)")
    src.add_argument("--powers", type=float_list, help="turbine powers [W], comma-separated")
    src.add_argument("--yaw", type=float_list,
                     help="yaw in force [deg], one value or one per turbine (default 0)")
    src.add_argument("--pitch", type=float_list, help="pitch [deg], one value or one per turbine")
    src.add_argument("--wind-directions", type=float_list,
                     help="per-turbine wind-direction estimates [deg], comma-separated")
    src.add_argument("--time", type=float, default=0.0, help="time of the sample [s] (default 0)")
    src.add_argument("--series", type=Path,
                     help="NetCDF (.nc) or CSV (.csv) time series of turbine measurements")
    opt = p.add_argument_group("estimator settings")
    opt.add_argument("--window-s", type=float, help="batch window [s] (default: the case's)")
    opt.add_argument("--window-samples", type=int, help="batch window [samples]")
    opt.add_argument("--power-std", type=float,
                     help="power standard deviation of one sample of a weight-1 turbine [W]")
    p.add_argument("--history", type=Path,
                   help="write every estimate of a --series run to this NetCDF file")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def _per_turbine(name: str, value: list[float] | None, n: int, default: float | None
                 ) -> np.ndarray | None:
    import numpy as np

    from robustwf.errors import InputError

    if value is None:
        return None if default is None else np.full(n, default)
    if len(value) == 1 and default is not None:
        return np.full(n, value[0])
    if len(value) != n:
        raise InputError(f"--{name}", f"{n} comma-separated values"
                         + (" (or one)" if default is not None else ""), value)
    return np.asarray(value, dtype=float)


def _settings(args: argparse.Namespace) -> dict:
    from robustwf.errors import InputError, check_count, check_positive

    if args.window_s is not None:
        check_positive("--window-s", args.window_s, unit="s")
    if args.window_samples is not None:
        check_count("--window-samples", args.window_samples)
    if args.power_std is not None:
        check_positive("--power-std", args.power_std, unit="W")
    settings: dict = {}
    if args.window_s is not None or args.window_samples is not None:
        if args.estimator != "batch":
            raise InputError("--window-s/--window-samples", "only with --estimator batch",
                             args.estimator)
        settings.update(window_s=args.window_s, window_samples=args.window_samples)
    if args.power_std is not None:
        if args.estimator == "wind-direction":
            raise InputError("--power-std", "only with --estimator batch or ukf", args.estimator)
        settings["power_std_W"] = args.power_std
    if args.estimator == "batch":
        settings["refit_interval_s"] = float("inf")
    return settings


def _read_series(path: Path, n: int):
    """:func:`~robustwf.estimation.read_series`, with the readers' own errors on a corrupt file
    (xarray's, netCDF's, pandas') as a :class:`~robustwf.errors.DataError` naming it."""
    from robustwf.errors import DataError, RobustWFError
    from robustwf.estimation import read_series

    try:
        return read_series(path, n)
    except RobustWFError:
        raise
    except (OSError, ValueError, KeyError) as err:
        raise DataError("--series", "a readable NetCDF or CSV series",
                        f"{path}: {type(err).__name__}: {err}") from err


def run(args: argparse.Namespace) -> int:
    """Run ``robustwf estimate``; returns the exit code.

    Parameters
    ----------
    args
        The parsed command-line arguments.
    """

    from robustwf.cases import load_case
    from robustwf.errors import InputError, check_finite
    from robustwf.estimation import feed_series, make_estimator

    case = load_case(args.case)
    n = case.n_turbines
    estimator = make_estimator(args.estimator, case, **_settings(args))
    if args.series is not None:
        if args.powers is not None or args.wind_directions is not None:
            raise InputError("--series", "either --series or --powers/--wind-directions",
                             str(args.series))
        feed_series(estimator, _read_series(args.series, n))
    else:
        powers = _per_turbine("powers", args.powers, n, None)
        directions = _per_turbine("wind-directions", args.wind_directions, n, None)
        if powers is None and (args.estimator != "wind-direction" or directions is None):
            raise InputError("--powers", f"{n} comma-separated turbine powers [W] (or --series)",
                             None)
        pitch = check_pitch("--pitch", _per_turbine("pitch", args.pitch, n, 0.0),
                            case.farm.turbine)
        estimator.update(check_finite("--time", args.time, unit="s"), powers,
                         _per_turbine("yaw", args.yaw, n, 0.0), pitch, directions)
    estimate = estimator.estimate()
    if args.history is not None:
        estimator.history().to_netcdf(args.history)
    if estimate.status == "no-estimate":
        raise InputError("measurements", "at least one usable measurement (a finite, positive "
                         "turbine power; for wind-direction a finite reading)",
                         f"none: {estimate.reason}")
    if args.json:
        print_json(estimate.to_dict())
    else:
        print(f"estimator {estimate.estimator} (case {case.name}), time {estimate.time_s} s")
        print(f"wind speed            {estimate.wind_speed_m_s:9.4f} +- "
              f"{estimate.wind_speed_m_s_std:.4f} m/s")
        print(f"turbulence intensity  {estimate.turbulence_intensity:9.4f} +- "
              f"{estimate.turbulence_intensity_std:.4f}")
        print(f"wind direction        {estimate.wind_direction_deg:9.4f} +- "
              f"{estimate.wind_direction_deg_std:.4f} deg")
        print(f"status                {estimate.status}")
    if not estimate.credible:
        print(f"robustwf estimate: warning: {estimate.status}: {estimate.reason}",
              file=sys.stderr)
        return 3
    return 0
