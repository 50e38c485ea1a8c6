"""The ``robustwf`` command line: one subcommand per stage of the synthesis cycle.

Each subcommand lives in the module that holds its work and registers itself through a
``register(subparsers)`` function; :data:`COMMANDS` names that module and the one-line help of
every subcommand, so ``robustwf --help`` imports no command module and ``robustwf CMD ...``
imports only CMD's.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from robustwf.errors import RobustWFError

#: name -> (module path, one-line help) of each subcommand, in the order ``--help`` lists them.
#: The module defines ``register(subparsers)``, which adds a parser with the same help whose
#: ``func`` default takes the parsed arguments and returns an exit code; one module may register
#: several names (``robustwf.commands.calibrate``: calibrate and validate).
COMMANDS: dict[str, tuple[str, str]] = {
    "evaluate": ("robustwf.commands.evaluate", "evaluate the surrogate for one operating point"),
    "serve": ("robustwf.commands.serve",
              "serve the SOWFA or ROSCO ZeroMQ controller link until the run ends"),
    "run": ("robustwf.commands.run",
            "run the closed-loop benchmark on a plant over the ZeroMQ link"),
    "optimize": ("robustwf.commands.optimize",
                 "optimise yaw set-points over uncertain wind directions"),
    "estimate": ("robustwf.commands.estimate",
                 "estimate wind speed, turbulence intensity and direction"),
    "study": ("robustwf.commands.study",
              "run a named study (a grid of closed-loop or estimator cases) on dask"),
    "calibrate": ("robustwf.commands.calibrate",
                  "fit wake parameters to high-fidelity flow slices"),
    "validate": ("robustwf.commands.calibrate",
                 "compare parameter sets with a high-fidelity farm flow"),
    "aep": ("robustwf.commands.aep",
            "annual energy production over a wind rose, with and without wake steering"),
    "lut": ("robustwf.commands.lut",
            "build a robust wake-steering yaw lookup table over direction, speed and TI"),
}


#: a number or a comma-separated list of numbers that starts with a minus sign: argparse takes
#: "-25,25" for an option unless told otherwise, so "--bounds -25,25" would fail
NEGATIVE_NUMBERS = re.compile(r"^-\d*\.?\d+([eE][-+]?\d+)?(,\s*-?\d*\.?\d+([eE][-+]?\d+)?)*$")

#: ``build_parser(ALL)``: every subcommand registered by its module
ALL = "*"


def build_parser(command: str | None = ALL) -> argparse.ArgumentParser:
    """The ``robustwf`` argument parser; numbers and number lists that start with a minus sign
    (``--yaw -20,0,20``) are values.

    Parameters
    ----------
    command
        Which subcommands get their full parser from their module's ``register``:
        :data:`ALL` (the default, for the documentation and tests) every one; a name of
        :data:`COMMANDS` only those of its module; ``None`` (or an unknown name) none. The
        others are placeholders with their one-line help, enough for ``robustwf --help`` and
        for argparse's choice of subcommand.

    Returns
    -------
    argparse.ArgumentParser
        The parser; each fully registered subcommand sets ``func``.
    """
    parser = argparse.ArgumentParser(prog="robustwf", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    if command == ALL:
        wanted = {module for module, _ in COMMANDS.values()}
    else:
        wanted = {COMMANDS[command][0]} if command in COMMANDS else set()
    registered: set[str] = set()
    for name, (module, help_text) in COMMANDS.items():
        if module in wanted and module not in registered:
            importlib.import_module(module).register(sub)
            registered.add(module)
        if name not in sub.choices:
            sub.add_parser(name, help=help_text)
    for choice in sub.choices.values():
        choice._negative_number_matcher = NEGATIVE_NUMBERS
    return parser


def command_in(argv: list[str]) -> str | None:
    """The subcommand named in ``argv``: its first argument that is not an option (the top-level
    parser has no option that takes a value), or ``None``.

    Parameters
    ----------
    argv
        The arguments after the program name.
    """
    return next((arg for arg in argv if not arg.startswith("-")), None)


def main(argv: list[str] | None = None) -> int:
    """Run the ``robustwf`` command line.

    Parameters
    ----------
    argv
        The arguments after the program name; ``None`` reads ``sys.argv``.

    Returns
    -------
    int
        The exit code: the subcommand's, or 2 after a :class:`~robustwf.errors.RobustWFError`,
        whose message is printed to standard error.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(command_in(argv)).parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except RobustWFError as err:
        print(f"robustwf {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
