"""The ``robustwf`` entry points: ``python -m robustwf`` and number lists that start with a minus
sign, which argparse would otherwise take for options."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import pytest

from robustwf.cli import build_parser, main

YAW = "-20,0,0,5.5,0,0,-1e1,0,0"


def test_python_dash_m_runs_the_command_line():
    out = subprocess.run([sys.executable, "-m", "robustwf", "--help"], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0
    assert "evaluate" in out.stdout and "serve" in out.stdout


def test_a_negative_number_list_is_a_value(capsys):
    assert main(["evaluate", "--case", "acc2019", "--yaw", YAW, "--json"]) == 0
    spaced = json.loads(capsys.readouterr().out)
    assert main(["evaluate", "--case", "acc2019", f"--yaw={YAW}", "--json"]) == 0
    joined = json.loads(capsys.readouterr().out)
    assert spaced == joined


@pytest.mark.parametrize("command", sorted(build_parser()._subparsers._group_actions[0].choices))
def test_every_subcommand_reads_negative_lists_as_values(command):
    parser = build_parser()._subparsers._group_actions[0].choices[command]
    assert parser._negative_number_matcher.match("-25,25")
    assert parser._negative_number_matcher.match("-2.5e-1")
    assert not parser._negative_number_matcher.match("--json")


def _modules_after(argv: list[str]) -> set[str]:
    """The modules imported by ``robustwf ARGV`` in a fresh interpreter (exits tolerated)."""
    code = (
        "import sys\n"
        "from robustwf.cli import main\n"
        "try:\n"
        f"    main({argv!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        "print('\\n'.join(sorted(sys.modules)), file=sys.stderr)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    return set(out.stderr.split())


def test_help_imports_no_command_module():
    from robustwf.cli import COMMANDS

    loaded = _modules_after(["--help"])
    assert "robustwf.cli" in loaded
    assert not loaded & {module for module, _ in COMMANDS.values()}
    assert not loaded & {"numpy", "robustwf.commands.common", "robustwf.link"}


def test_a_command_imports_only_its_own_command_module():
    from robustwf.cli import COMMANDS

    loaded = _modules_after(["evaluate", "--case", "acc2019", "--json"])
    others = {module for module, _ in COMMANDS.values()} - {"robustwf.commands.evaluate"}
    assert "robustwf.commands.evaluate" in loaded
    assert not loaded & others
    assert "robustwf.link" not in loaded


def test_the_table_gives_each_command_its_modules_help():
    from robustwf.cli import COMMANDS

    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    assert list(sub.choices) == list(COMMANDS)
    assert {a.dest: a.help for a in sub._choices_actions} == {
        name: help_text for name, (_, help_text) in COMMANDS.items()
    }


@pytest.mark.parametrize("command", ["evaluate", "serve", "run", "optimize", "estimate", "study",
                                     "calibrate", "validate"])
def test_the_parser_of_one_command_is_the_full_parsers(command):
    def help_of(parser: argparse.ArgumentParser, name: str) -> str:
        return parser._subparsers._group_actions[0].choices[name].format_help()

    assert help_of(build_parser(command), command) == help_of(build_parser(), command)
    assert build_parser(None).format_help() == build_parser().format_help()


def test_a_commands_help_imports_neither_numpy_nor_the_model():
    loaded = _modules_after(["evaluate", "--help"])
    assert "robustwf.commands.evaluate" in loaded
    assert not loaded & {"numpy", "robustwf.solver", "robustwf.cases"}
