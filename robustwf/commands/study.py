"""``robustwf study``: run a named study on dask.distributed, resumably, and write its dataset,
analysis, figures and summary.

::

    robustwf study sigma-sweep --size medium --out out/studies/sigma-sweep-medium
    robustwf study estimators --size tiny --scheduler tcp://HOST:8786
    robustwf study --list
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from robustwf.commands.common import print_json

__all__ = ["main", "register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``study`` subcommand to ``sub``.

    Parameters
    ----------
    sub
        What ``ArgumentParser.add_subparsers`` returned.
    """
    from robustwf.studies import SIZES, STUDIES

    p = sub.add_parser(
        "study", help="run a named study (a grid of closed-loop or estimator cases) on dask",
        description="Run a named study on dask.distributed: a LocalCluster on this machine by "
                    "default, or an existing cluster (--scheduler). Finished cases are stored "
                    "in OUT/cases/ as they complete and skipped on a rerun; a failed case is "
                    "recorded with its error. Writes OUT/NAME.nc (every case), "
                    "OUT/NAME_analysis.nc, OUT/NAME_summary.md and the figures.")
    p.add_argument("name", nargs="?", choices=sorted(STUDIES), help="the study")
    p.add_argument("--size", choices=SIZES, default="tiny", help="grid size (default tiny)")
    p.add_argument("--out", type=Path, help="output folder (default out/studies/NAME-SIZE)")
    p.add_argument("--case", help="case name or YAML file of a study that takes one "
                                  "(benchmark; default its own, acc2019)")
    p.add_argument("--scheduler",
                   help="scheduler address (tcp://HOST:8786) or scheduler file (JSON); default: "
                        "a LocalCluster on this machine")
    p.add_argument("--workers", type=int,
                   help="LocalCluster worker processes (default: one per core)")
    p.add_argument("--threads", type=int, default=2,
                   help="threads per LocalCluster worker, i.e. cases at a time per worker "
                        "(default 2: a closed-loop case keeps a core only half busy)")
    p.add_argument("--no-retry-failed", action="store_true",
                   help="keep the recorded errors of failed cases instead of running them again")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    p.add_argument("--list", action="store_true", help="list the studies and their sizes")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the ``study`` subcommand; returns 0, or 1 when some case failed.

    Parameters
    ----------
    args
        The parsed command-line arguments.
    """
    from robustwf.errors import InputError
    from robustwf.studies import STUDIES, get_study, run_named

    if args.list:
        for name in sorted(STUDIES):
            sizes = []
            for size in ("tiny", "medium", "full"):
                study = get_study(name, size)
                sizes.append(f"{size} {study.n_cases}")
            print(f"{name:>18}  cases: {', '.join(sizes)}")
        return 0
    if args.name is None:
        raise InputError("name", f"a study among {sorted(STUDIES)} (or --list)", None)
    _check_resources(args)
    out = args.out or Path("out") / "studies" / f"{args.name}-{args.size}"
    named = run_named(args.name, args.size, out, scheduler=args.scheduler,
                      progress=not (args.quiet or args.json), make_figures=not args.no_figures,
                      retry_failed=not args.no_retry_failed, n_workers=args.workers,
                      threads_per_worker=args.threads, case=args.case)
    r = named.result
    if args.json:
        print_json({"study": args.name, "size": args.size, "n_cases": r.n_cases,
                    "n_run": r.n_run, "n_cached": r.n_cached, "n_failed": r.n_failed,
                    "wall_s": r.wall_s, "scheduler": r.scheduler,
                    "paths": {k: str(v) for k, v in named.paths.items()},
                    "figures": [str(f) for f in named.figures]})
    else:
        print(named.summary)
        print(f"\n{r.n_cases} cases ({r.n_run} run, {r.n_cached} stored before, {r.n_failed} "
              f"failed) in {r.wall_s:.0f} s; results in {out}/")
    return 1 if r.n_failed else 0


def _check_resources(args: argparse.Namespace) -> None:
    """``InputError`` for more LocalCluster workers than this machine's cores, or threads per
    worker beyond twice its cores (every worker process is a full Python with the model)."""
    from robustwf.commands.common import available_cpus, check_workers
    from robustwf.errors import check_count

    cores = available_cpus()
    if args.scheduler is None and args.workers is not None:
        check_workers("--workers", args.workers, "; an existing cluster: --scheduler")
    check_count("--threads", args.threads, 1, max(2, 2 * cores),
                f"cases at a time per worker, at most twice the {cores} cores")


def main(argv: list[str] | None = None) -> int:
    """``python -m robustwf.commands.study``: the subcommand on its own.

    Parameters
    ----------
    argv
        The arguments after the program name; ``None`` reads ``sys.argv``.
    """
    from robustwf.errors import RobustWFError

    parser = argparse.ArgumentParser(prog="robustwf")
    sub = parser.add_subparsers(dest="command", required=True)
    register(sub)
    args = parser.parse_args(["study", *(sys.argv[1:] if argv is None else argv)])
    try:
        return int(args.func(args) or 0)
    except RobustWFError as err:
        print(f"robustwf study: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
