"""The ``robustwf`` command line: one subcommand per stage of the synthesis cycle.

Each subcommand lives in the module that holds its work and registers itself through a
``register(subparsers)`` function; :data:`COMMANDS` names that module and the one-line help of
every subcommand, so ``robustwf --help`` imports no command module and ``robustwf CMD ...``
imports only CMD's.

The error path
    :func:`main` ends every failure a user can cause in one line on standard error,
    ``robustwf CMD: error: <field>: expected ..., received ...``, and exit code
    :data:`EXIT_USER_ERROR`: argparse's own errors (rewritten into that form by
    :func:`argparse_message`), robustwf's typed errors
    (:class:`~robustwf.errors.RobustWFError`), file errors (:class:`OSError`), and the parse
    errors of YAML, text encodings and CSV files (:func:`user_error`). Any other exception is a
    bug: its traceback is printed, then a line asking to report it, and the exit code is
    :data:`EXIT_BUG`. An interrupt (Ctrl-C) ends with one line and :data:`EXIT_INTERRUPTED`.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
import traceback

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


#: exit code of a failure the user caused (bad option, file or number), as argparse's
EXIT_USER_ERROR = 2
#: exit code of a bug (an unexpected exception; sysexits' EX_SOFTWARE)
EXIT_BUG = 70
#: exit code after Ctrl-C (128 + SIGINT)
EXIT_INTERRUPTED = 130

_NUMBER = r"(\d*\.?\d+([eE][-+]?\d+)?|inf|infinity|nan)"

#: a number or a comma-separated list of numbers that starts with a minus sign: argparse takes
#: "-25,25" for an option unless told otherwise, so "--bounds -25,25" would fail; "-inf" is a
#: value too, so that its check (not argparse) rejects it
NEGATIVE_NUMBERS = re.compile(rf"^-{_NUMBER}(,\s*-?{_NUMBER})*$", re.IGNORECASE)

#: argparse's messages -> (field, expected, received) of the one-line form
_ARGPARSE_MESSAGES = (
    (re.compile(r"^argument (?P<f>\S+): invalid (?P<t>\w+) value: (?P<r>.*)$"), None),
    (re.compile(r"^argument (?P<f>\S+): (?P<r>invalid choice: \S+) \(choose from (?P<c>.*)\)$"),
     "one of {c}"),
    (re.compile(r"^argument (?P<f>\S+): expected (?P<e>.+ arguments?)$"), "{e}"),
    (re.compile(r"^argument (?P<f>\S+): not allowed with argument (?P<o>\S+)$"),
     "not together with {o}"),
    (re.compile(r"^the following arguments are required: (?P<f>.+)$"), "a value (required)"),
    (re.compile(r"^one of the arguments (?P<f>.+) is required$"), "one of them (required)"),
    (re.compile(r"^unrecognized arguments: (?P<r>.+)$"), "only the options of --help"),
    (re.compile(r"^argument (?P<f>\S+): (?P<e>expected .+, received .+)$"), None),
)
_TYPE_WORDS = {"float": "a number", "int": "an integer", "Path": "a path"}

#: ``build_parser(ALL)``: every subcommand registered by its module
ALL = "*"


def argparse_message(message: str) -> str:
    """An argparse error message in the form ``<field>: expected ..., received ...``.

    Parameters
    ----------
    message
        What argparse passed to :meth:`argparse.ArgumentParser.error`.

    Returns
    -------
    str
        The message rewritten; one that no rule knows keeps its text as what was received.
    """
    message = " ".join(message.split())
    for pattern, expected in _ARGPARSE_MESSAGES:
        found = pattern.match(message)
        if found is None:
            continue
        parts = found.groupdict()
        field = parts.get("f", "arguments").replace(" ", "/")
        if expected is None and "t" in parts:
            return (f"{field}: expected {_TYPE_WORDS.get(parts['t'], parts['t'])}, "
                    f"received {parts['r']}")
        if expected is None:
            return f"{field}: {parts['e']}"
        received = parts.get("r") or ("none" if "e" in parts or "required" in expected
                                      else "both")
        expected = expected.format(**parts).replace("argument", "value")
        return f"{field}: expected {expected}, received {received}"
    return f"arguments: expected a valid command line (see --help), received {message!r}"


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, ``PROG: error: <field>: expected ...,
    received ...`` (no usage block), with exit code :data:`EXIT_USER_ERROR`; its subparsers are
    of this class too."""

    #: the program name of error lines (``robustwf CMD`` once the command is known)
    error_prog: str | None = None

    def _get_values(self, action: argparse.Action, arg_strings: list[str]):
        """argparse's conversion, except that ``--x=--`` is refused: argparse drops the
        ``--`` and would give the option an empty list without calling its type."""
        if action.nargs is None and action.option_strings and list(arg_strings) == ["--"]:
            self.error(f"argument {'/'.join(action.option_strings)}: expected one argument")
        return super()._get_values(action, arg_strings)

    def error(self, message: str) -> None:  # type: ignore[override]
        """Print the one-line error and exit with :data:`EXIT_USER_ERROR`.

        Parameters
        ----------
        message
            argparse's message.
        """
        prog = self.error_prog or self.prog
        self.exit(EXIT_USER_ERROR, f"{prog}: error: {argparse_message(message)}\n")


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
    parser = _Parser(prog="robustwf", description=__doc__.splitlines()[0])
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


_OS_EXPECTED = (
    (FileNotFoundError, "an existing file or folder"),
    (IsADirectoryError, "a file, not a folder"),
    (NotADirectoryError, "a path whose parents are folders"),
    (FileExistsError, "a path that does not exist yet"),
    (PermissionError, "a path with the permission needed"),
)


def user_error(err: BaseException) -> str | None:
    """The one-line message ``<field>: expected ..., received ...`` of an error the user
    caused, or ``None`` for a bug.

    User errors: :class:`~robustwf.errors.RobustWFError` (its message), :class:`OSError`
    (the file named, what it should be and the system's reason), and the parse errors of
    input files: YAML syntax, text that is not UTF-8, CSV files pandas cannot read.

    Parameters
    ----------
    err
        The exception that ended the command.

    Returns
    -------
    str or None
        The message on one line, or ``None`` when ``err`` is none of these.
    """
    if isinstance(err, RobustWFError):
        text = str(err)
    elif isinstance(err, OSError):
        expected = next((e for kind, e in _OS_EXPECTED if isinstance(err, kind)),
                        "a usable file or connection")
        field = err.filename if err.filename is not None else "file"
        text = f"{field}: expected {expected}, received {err.strerror or err!s}"
    elif isinstance(err, UnicodeDecodeError):
        text = (f"file: expected UTF-8 text, received byte {err.object[err.start:err.start + 1]!r}"
                f" at offset {err.start}")
    else:
        yaml = sys.modules.get("yaml")
        pandas_errors = sys.modules.get("pandas.errors")
        if yaml is not None and isinstance(err, yaml.YAMLError):
            text = f"YAML file: expected valid YAML, received {err}"
        elif pandas_errors is not None and isinstance(
                err, (pandas_errors.EmptyDataError, pandas_errors.ParserError)):
            text = f"CSV file: expected a readable table, received {err}"
        else:
            return None
    return " ".join(text.split())


def main(argv: list[str] | None = None) -> int:
    """Run the ``robustwf`` command line.

    Parameters
    ----------
    argv
        The arguments after the program name; ``None`` reads ``sys.argv``.

    Returns
    -------
    int
        The exit code: the subcommand's; :data:`EXIT_USER_ERROR` after a user error (one line
        on standard error, see :func:`user_error`; argparse's errors exit with it through
        ``SystemExit``); :data:`EXIT_BUG` after a bug (the traceback and a line asking to
        report it); :data:`EXIT_INTERRUPTED` after Ctrl-C.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    command = command_in(argv)
    prog = f"robustwf {command}" if command in COMMANDS else "robustwf"
    parser = build_parser(command)
    if command in COMMANDS:
        parser.error_prog = prog
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as err:
        message = user_error(err)
        if message is not None:
            print(f"{prog}: error: {message}", file=sys.stderr)
            return EXIT_USER_ERROR
        traceback.print_exc()
        summary = " ".join(f"{type(err).__name__}: {err}".split())[:300]
        print(f"{prog}: internal error ({summary}); this is a bug in robustwf: please report it "
              "to its maintainers with the command line and the traceback above", file=sys.stderr)
        return EXIT_BUG


if __name__ == "__main__":
    sys.exit(main())
