"""The command line's one error path, fuzzed: every invocation with an invalid option value or a
corrupt input file exits non-zero with one line ``robustwf CMD: error: <field>: expected ...,
received ...`` on standard error and no traceback; a bug (any other exception) prints its
traceback and a line asking to report it.

Each generated invocation is a valid base command of one subcommand plus one option whose value
is invalid by construction: not a number, NaN or infinite, outside the range the option accepts
(physical limits and resource limits), or a file that is missing, a folder, empty, not UTF-8,
not YAML, of the wrong shape or corrupt NetCDF. The default suite runs a fast sample; the
``slow`` test runs >= 1000 invocations.
"""

from __future__ import annotations

import contextlib
import io
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, find, given, settings
from hypothesis import strategies as st

from robustwf.cli import EXIT_BUG, EXIT_USER_ERROR, main
from robustwf.commands.common import available_cpus
from robustwf.datafiles import data_path

#: the one line of a user error
ONE_LINE = re.compile(r"^robustwf( [a-z]+)?: error: .+: expected .+, received .+$")

N9 = ",".join(["1.5e6"] * 9)
#: a waked farm's powers [W] (the SOWFA LES greedy powers of data/acc2019_les_powers.csv): an
#: estimate within the bounds (nine equal powers put the TI at its upper bound: exit 3)
WAKED9 = "1994700,1857100,1605100,681100,603300,713600,694200,655700,633400"
CORES = available_cpus()


def invoke(argv: list[str]) -> tuple[int, str, str]:
    """``robustwf ARGV`` in-process: exit code, standard output and standard error."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exit_:
            code = exit_.code if isinstance(exit_.code, int) else 1
    return code, out.getvalue(), err.getvalue()


def assert_one_line_user_error(argv: list[str]) -> None:
    """``argv`` fails cleanly: exit 2, one stderr line in the documented form, no traceback."""
    code, _, err = invoke(argv)
    lines = [line for line in err.splitlines() if line.strip()]
    assert "Traceback" not in err, (argv, err)
    assert code == EXIT_USER_ERROR, (argv, code, err)
    assert len(lines) == 1 and ONE_LINE.match(lines[0]), (argv, err)


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, str]:
    """Corrupt and hostile input files by name (and an output folder, ``out``)."""
    root = tmp_path_factory.mktemp("fuzz")
    case = data_path("cases/acc2019.yaml").read_text()
    slices = data_path("hifi/calibration_rans.nc").read_bytes()
    contents: dict[str, str | bytes] = {
        "empty.yaml": "",
        "syntax.yaml": "a: [1, 2\nb: : :\n",
        "binary.yaml": b"\xff\xfe\x00\x81garbage",
        "list.yaml": "- 1\n- 2\n",
        "scalar.yaml": "3\n",
        "case_text_speed.yaml": case.replace("wind_speed: 8.0", "wind_speed: fast"),
        "case_nan_speed.yaml": case.replace("wind_speed: 8.0", "wind_speed: .nan"),
        "case_direction.yaml": case.replace("wind_direction: 270.0", "wind_direction: 1.0e20"),
        "case_colocated.yaml": case.replace("1500.0, 1500.0, 1500.0", "868.0, 868.0, 868.0"),
        "params_text.yaml": "alpha: fish\n",
        "params_nan.yaml": "alpha: .nan\n",
        "params_unknown.yaml": "no_such_parameter: 1.0\n",
        "turbine_cp3.yaml": "name: x\nhub_height: 90\nrotor_diameter: 126\nperformance:\n"
                            "  Cp_curve: {Cp_wind_speeds: [3, 10, 25], Cp_values: [3, 3, 3]}\n"
                            "  Ct_curve: {Ct_wind_speeds: [3, 10, 25], Ct_values: [0.8, 0.8, "
                            "0.8]}\n",
        "turbine_ct.yaml": "name: x\nhub_height: 90\nrotor_diameter: 126\nperformance:\n"
                           "  Cp_curve: {Cp_wind_speeds: [3, 10, 25], Cp_values: [0.4, 0.4, "
                           "0.4]}\n  Ct_curve: {Ct_wind_speeds: [3, 10, 25], Ct_values: [-1, "
                           "0.8, 0.8]}\n",
        "farm_text.yaml": "layouts:\n  coordinates:\n    x: [0, a]\n    y: [0, 1]\n",
        "farm_close.yaml": "layouts:\n  coordinates:\n    x: [0, 50]\n    y: [0, 0]\n",
        "bounds_short.yaml": "alpha: [1]\n",
        "layout_bad.yaml": "name: x\ninputs: 3\n",
        "empty.nc": b"",
        "truncated.nc": slices[:600],
        "garbage.nc": bytes(np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8)),
        "text.nc": "not netcdf\n",
        "series_empty.csv": "",
        "series_text.csv": "time,turbine,power,yaw\n0,0,abc,0\n",
        "series_columns.csv": "a,b\n1,2\n",
        "rose.csv": "wind_direction,wind_speed,frequency\n270,8,1\n",
        "rose_text.csv": "wind_direction,wind_speed,frequency\n270,fast,1\n",
        "rose_negative.csv": "wind_direction,wind_speed,frequency\n270,8,-1\n",
        "rose_columns.csv": "a,b\n1,2\n",
    }
    out = {}
    for name, content in contents.items():
        path = root / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
        out[name] = str(path)
    from robustwf.hifi.schema import SLICES, load, save

    full = load(data_path("hifi/calibration_rans.nc"), SLICES)
    out["slices.nc"] = str(save(full.isel(case=[0, 7], x_D=[0, 1], y=slice(None, None, 4)),
                                root / "slices.nc", SLICES))
    (root / "folder").mkdir()
    out["folder"] = str(root / "folder")
    out["missing"] = str(root / "missing" / "file.yaml")
    out["out"] = str(root / "out")
    return out


#: YAML files no option accepts (an empty file is no overrides, so --params and --bounds take it)
YAML_BAD = ["syntax.yaml", "binary.yaml", "list.yaml", "scalar.yaml", "folder", "missing"]
YAML_NO_MAPPING = [*YAML_BAD, "empty.yaml"]
NC_BAD = ["empty.nc", "truncated.nc", "garbage.nc", "text.nc", "folder", "missing",
          "syntax.yaml"]
NOT_NUMBERS = ["abc", "", "1,2", "0x", "--", "1e", "nan1"]
NON_FINITE = ["nan", "inf", "-inf", "NaN", "-Infinity"]


def _numbers_outside(low: float | None, high: float | None, closed: str = "both"):
    """Floats outside [low, high] (``closed`` says which ends are valid), as text."""
    parts = []
    if low is not None:
        parts.append(st.floats(max_value=low, exclude_max=closed in ("both", "left"),
                               allow_nan=False))
    if high is not None:
        parts.append(st.floats(min_value=high, exclude_min=closed in ("both", "right"),
                               allow_nan=False))
    return st.one_of(*parts).map(repr)


def _ints_outside(low: int | None, high: int | None):
    parts = []
    if low is not None:
        parts.append(st.integers(max_value=low - 1))
    if high is not None:
        parts.append(st.integers(min_value=high + 1, max_value=10**12))
    return st.one_of(*parts).map(str)


def bad_float(low: float | None = None, high: float | None = None, closed: str = "both"):
    """Invalid values of a float option valid on [low, high]."""
    choices = [st.sampled_from(NOT_NUMBERS + NON_FINITE)]
    if low is not None or high is not None:
        choices.append(_numbers_outside(low, high, closed))
    return st.one_of(*choices)


def bad_int(low: int | None = 1, high: int | None = None):
    """Invalid values of an integer option valid on [low, high]."""
    return st.one_of(st.sampled_from(NOT_NUMBERS + NON_FINITE + ["1.5", "1e3"]),
                     _ints_outside(low, high))


def bad_list(n: int, low: float, high: float, closed: str = "both"):
    """Invalid comma-separated lists for an option of 1 or ``n`` values in [low, high]."""
    one_bad = st.tuples(st.integers(0, n - 1), st.one_of(
        _numbers_outside(low, high, closed), st.sampled_from(NON_FINITE + ["abc"])))
    return st.one_of(
        one_bad.map(lambda ib: ",".join(ib[1] if i == ib[0] else "0" for i in range(n))),
        st.integers(2, n - 1).map(lambda k: ",".join(["0"] * k)),
        st.sampled_from(["abc", "1,,x", "nan"]),
    )


def bad_file(names: list[str]):
    return st.sampled_from(names).map(lambda name: ("file", name))


def bad_pair(low: float, high: float):
    """Invalid low,high pairs for bounds within [low, high]."""
    return st.one_of(
        st.sampled_from(["5,-5", "1,1", "3", "1,2,3", "nan,1", "abc"]),
        _numbers_outside(low, high).map(lambda v: f"{v},{max(high, 0.0) + 1e9!r}"),
        _numbers_outside(low, high).map(lambda v: f"{min(low, 0.0) - 1e9!r},{v}"),
    )


#: subcommand -> (base arguments, {option: strategy of invalid values}); a value ("file", name)
#: names a file of the ``files`` fixture. Every base command is valid on its own.
SPECS = {
    "evaluate": (["--case", "acc2019"], {
        "--wind-speed": bad_float(0.0, 113.0),
        "--wind-direction": bad_float(-3600.0, 3600.0),
        "--ti": bad_float(0.0, 1.0),
        # valid: 109.2 m (Betz at the NREL 5-MW's curve) to 379.2 m (the case's spacing)
        "--rotor-diameter": st.one_of(bad_float(None, None),
                                      _numbers_outside(109.0, 380.0)),
        "--yaw": bad_list(9, -90.0, 90.0, "neither"),
        "--pitch": bad_list(9, 0.0, 5.0),
        "--params": bad_file(YAML_BAD + ["params_text.yaml", "params_nan.yaml",
                                         "params_unknown.yaml"]),
        "--turbine": bad_file(YAML_NO_MAPPING + ["turbine_cp3.yaml", "turbine_ct.yaml"]),
        "--model": st.sampled_from(["", "gauss", "jensen"]),
    }),
    "evaluate-farm": ([], {
        "--case": bad_file(YAML_NO_MAPPING + ["case_text_speed.yaml", "case_nan_speed.yaml",
                                       "case_direction.yaml", "case_colocated.yaml"]),
        "--farm": bad_file(YAML_NO_MAPPING + ["farm_text.yaml", "farm_close.yaml"]),
    }),
    "evaluate-xy": (["--y", "0,0"], {
        "--x": st.one_of(_numbers_outside(-4.0e7, 4.0e7).map(lambda v: f"0,{v}"),
                         st.sampled_from(["0,0", "0,5", "0,125", "0", "0,1e3,2e3", "nan,632",
                                          "abc"])),
    }),
    "optimize": (["--case", "acc2019", "--sigma", "2"], {
        "--sigma": bad_float(0.0, None),
        "--points": bad_int(1, 1000),
        "--alpha": bad_float(0.0, 1.0),
        "--bounds": bad_pair(-89.0, 89.0),
        "--pitch-bounds": bad_pair(0.0, 5.0),
        "--wind-speed": bad_float(0.0, 113.0),
        "--discretisation": st.sampled_from(["", "simpson"]),
        "--objective": st.sampled_from(["", "best"]),
    }),
    "estimate": (["--powers", N9], {
        "--powers": st.sampled_from(["abc", "1,2", "1e6"]),
        "--yaw": bad_list(9, -90.0, 90.0, "neither"),
        "--pitch": bad_list(9, 0.0, 5.0),
        "--wind-directions": st.sampled_from(["abc", "1,2", "nan"]),
        "--time": bad_float(None, None),
        "--window-s": bad_float(0.0, None, "right"),
        "--window-samples": bad_int(1),
        "--power-std": bad_float(0.0, None, "right"),
        "--series": bad_file(NC_BAD + ["series_empty.csv", "series_text.csv",
                                       "series_columns.csv"]),
        "--history": bad_file(["folder"]),
        "--estimator": st.sampled_from(["", "kalman"]),
        "--case": bad_file(YAML_NO_MAPPING),
    }),
    "calibrate": (["{slices}", "--out", "{out}/params.yaml", "--quiet", "--maxiter", "1",
                   "--popsize", "2"], {
        "--popsize": bad_int(1, 100),
        "--maxiter": bad_int(0),
        "--seed": bad_int(0),
        "--bounds": bad_file(YAML_BAD + ["bounds_short.yaml"]),
        "--x-d": st.sampled_from(["nan", "abc", "-1", "1e9", "2"]),
        "--cases": st.sampled_from(["nosuch", "ti060"]),
        "--params": st.sampled_from(["nosuch", "alpha,nosuch"]),
        "--initial": st.sampled_from(["nosuch"]),
        "--out": bad_file(["folder"]),
    }),
    "calibrate-data": (["--out", "{out}/params.yaml", "--quiet"], {
        "": bad_file(NC_BAD),
    }),
    "validate": (["{farm_flow}", "--quiet"], {
        "--params": bad_file(YAML_BAD + ["params_text.yaml"]),
        "--named": st.sampled_from(["nosuch"]),
        "--stations": st.one_of(st.sampled_from(["nan", "abc", "-1", "0", "1e9"]),
                                _numbers_outside(0.0, None)),
        "--out": bad_file(["folder"]),
    }),
    "validate-data": ([], {
        "": bad_file(NC_BAD),
    }),
    "run": (["acc2019", "--no-figures", "--controllers", "greedy", "--out", "{out}/run"], {
        "--duration": bad_float(0.0, 1.0e6, "right"),
        "--seed": bad_int(0),
        "--jobs": bad_int(1),
        "--controllers": st.sampled_from(["", ",", "nosuch", "greedy,nosuch"]),
        "--estimator": st.sampled_from(["", "kalman"]),
        "--plant": st.sampled_from(["", "sowfa"]),
        "--link": st.sampled_from(["", "openfast"]),
    }),
    "run-case": (["--no-figures", "--controllers", "greedy", "--out", "{out}/run"], {
        "": bad_file(YAML_NO_MAPPING + ["case_text_speed.yaml", "case_colocated.yaml"]),
    }),
    "study": (["smoke", "--quiet", "--no-figures", "--out", "{out}/study"], {
        "--workers": bad_int(1, CORES),
        "--threads": bad_int(1, max(2, 2 * CORES)),
        "--size": st.sampled_from(["", "huge"]),
    }),
    "serve": (["--n-turbines", "2", "--bind", "tcp://127.0.0.1:0", "--first-request-timeout",
               "0.2", "--idle-timeout", "0.2"], {
        "--bind": st.sampled_from(["tcp://127.0.0.1:70000", "tcp://127.0.0.1:-1", "garbage",
                                   "tcp://127.0.0.1:abc", "tcp://0.0.0.0:0"]),
        "--n-turbines": bad_int(1, 10_000),
        "--yaw": bad_float(-90.0, 90.0, "neither"),
        "--pitch": bad_float(-90.0, 90.0),
        "--wind-direction": bad_float(-3600.0, 3600.0),
        "--generator-torque": bad_float(0.0, None),
        "--budget": bad_float(0.0, None, "right"),
        "--idle-timeout": bad_float(0.0, None, "right"),
        "--lost-after-steps": bad_int(1),
        "--max-message-bytes": bad_int(1),
        "--layout": bad_file(["syntax.yaml", "layout_bad.yaml", "binary.yaml", "list.yaml"]),
        "--record": bad_file(["folder", "syntax.yaml"]),
        "--flush-interval": st.just("inf"),
        "--curve-cert": bad_file(["syntax.yaml", "missing"]),
        "--curve-clients": bad_file(["syntax.yaml"]),
    }),
    "aep": (["--case", "acc2019", "--rose", "{rose}"], {
        "--rose": bad_file(YAML_NO_MAPPING + ["series_empty.csv", "rose_text.csv",
                                              "rose_negative.csv", "rose_columns.csv"]),
        "--ti": bad_float(0.0, 1.0),
        "--sigma": bad_float(0.0, None),
        "--workers": bad_int(1, CORES),
        "--out": bad_file(["folder"]),
    }),
    "lut": (["--case", "acc2019", "--directions", "270", "--speeds", "8", "--tis", "0.06",
             "--out", "{out}/lut.nc"], {
        "--directions": st.sampled_from(["abc", "nan", "0:360:0", "1:2:3:4", "inf"]),
        # lists: "1,2" is valid here, so the invalid values are drawn without it
        "--speeds": st.one_of(_numbers_outside(0.0, 113.0, "right"),
                              st.sampled_from([*NON_FINITE, "abc", "8,abc", "8,nan", "8,-1"])),
        "--tis": st.one_of(_numbers_outside(0.0, 1.0),
                           st.sampled_from([*NON_FINITE, "abc", "0.06,abc", "0.06,2"])),
        "--sigma": bad_float(0.0, None),
        "--n-points": bad_int(1, 1000),
        "--smooth": bad_float(0.0, None),
        "--workers": bad_int(1, CORES),
        "--rose": bad_file(YAML_NO_MAPPING + ["rose_text.csv", "rose_columns.csv"]),
        "--out": bad_file(["folder"]),
    }),
    "serve-case": (["--bind", "tcp://127.0.0.1:0", "--first-request-timeout", "0.2",
                    "--idle-timeout", "0.2"], {
        "--case": bad_file(YAML_NO_MAPPING + ["case_text_speed.yaml", "case_colocated.yaml"]),
    }),
}

#: the subcommand each spec runs
COMMAND = {name: name.split("-")[0] for name in SPECS}
_PER_COMMAND = sorted((name, option) for name, (_, opts) in SPECS.items() for option in opts)


@st.composite
def invalid_invocations(draw) -> tuple[str, str, object]:
    """(spec name, option, invalid value) of one subcommand's options."""
    name, option = draw(st.sampled_from(_PER_COMMAND))
    return name, option, draw(SPECS[name][1][option])


def argv_of(name: str, option: str, value: object, files: dict[str, str]) -> list[str]:
    """The command line of a generated invocation."""
    base, _ = SPECS[name]
    paths = {"slices": files["slices.nc"], "rose": files["rose.csv"],
             "farm_flow": str(data_path("hifi/validation_farm_rans.nc")), "out": files["out"]}
    argv = [COMMAND[name], *(a.format(**paths) for a in base)]
    text = files[value[1]] if isinstance(value, tuple) else str(value)
    if option == "":
        return [argv[0], text, *argv[1:]]
    return [*argv, f"{option}={text}"]


def _fuzz(files: dict[str, str], examples: int):
    @settings(max_examples=examples, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    @given(invalid_invocations())
    def run(drawn):
        name, option, value = drawn
        assert_one_line_user_error(argv_of(name, option, value, files))
        shutil.rmtree(Path(files["out"]), ignore_errors=True)

    run()


def test_the_fuzzed_subcommands_exist():
    from robustwf.cli import build_parser

    commands = build_parser()._subparsers._group_actions[0].choices
    assert set(COMMAND.values()) <= set(commands)
    assert {"evaluate", "serve", "run", "optimize", "estimate", "study", "calibrate",
            "validate", "aep", "lut"} <= set(COMMAND.values())


def test_a_fast_sample_of_invalid_invocations_fails_in_one_line(files):
    _fuzz(files, 150)


@pytest.mark.slow
def test_a_thousand_invalid_invocations_fail_in_one_line(files):
    _fuzz(files, 1200)


@pytest.mark.parametrize("name, option", _PER_COMMAND)
def test_each_option_once(files, name, option):
    """Each fuzzed option with its simplest invalid value, so that every one runs every time."""
    value = find(SPECS[name][1][option], lambda v: True,
                 settings=settings(database=None, max_examples=10))
    assert_one_line_user_error(argv_of(name, option, value, files))
    shutil.rmtree(Path(files["out"]), ignore_errors=True)


def test_a_bug_prints_its_traceback_and_asks_for_a_report(monkeypatch):
    import robustwf.commands.evaluate as evaluate

    def broken(args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(evaluate, "run", broken)
    code, _, err = invoke(["evaluate", "--case", "acc2019"])
    assert code == EXIT_BUG
    assert "Traceback" in err and "ZeroDivisionError: a bug" in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("robustwf evaluate: internal error") and "report" in last


def test_an_interrupt_ends_in_one_line(monkeypatch):
    import robustwf.commands.evaluate as evaluate

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(evaluate, "run", interrupted)
    code, _, err = invoke(["evaluate", "--case", "acc2019"])
    assert code == 130 and err == "robustwf evaluate: interrupted\n"


@pytest.mark.parametrize("argv", [
    ["evaluate", "--case", "acc2019", "--json"],
    ["evaluate", "--case", "acc2019", "--pitch", "2.5", "--wind-direction", "-90"],
    ["evaluate", "--x", "0,632", "--y", "0,0", "--json"],
    ["evaluate", "--x", "0,60", "--y", "0,0", "--allow-close", "--json"],
    ["optimize", "--case", "acc2019", "--sigma", "2", "--points", "3", "--json"],
    ["estimate", "--powers", WAKED9, "--json"],
])
def test_valid_invocations_still_exit_0(argv):
    code, out, err = invoke(argv)
    assert code == 0, err
    assert out


@pytest.mark.parametrize("message, line", [
    ("argument --x: invalid float value: 'a'", "--x: expected a number, received 'a'"),
    ("argument --n: invalid int value: '1.5'", "--n: expected an integer, received '1.5'"),
    ("argument --m: invalid choice: 'z' (choose from 'a', 'b')",
     "--m: expected one of 'a', 'b', received invalid choice: 'z'"),
    ("argument --x: expected one argument", "--x: expected one value, received none"),
    ("the following arguments are required: --out", "--out: expected a value (required), "
     "received none"),
    ("unrecognized arguments: --foo 1", "arguments: expected only the options of --help, "
     "received --foo 1"),
    ("argument --case: not allowed with argument --n-turbines",
     "--case: expected not together with --n-turbines, received both"),
    ("something new", "arguments: expected a valid command line (see --help), received "
     "'something new'"),
])
def test_argparse_messages_take_the_one_line_form(message, line):
    from robustwf.cli import argparse_message

    assert argparse_message(message) == line
