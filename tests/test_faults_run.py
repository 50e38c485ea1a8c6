"""``robustwf run --out``: a folder locked for one run, results from the run's own data (issue
19, defect 2: two runs with the same ``--out`` reported each other's powers)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from robustwf.cases import load_case
from robustwf.closed_loop import run_closed_loop
from robustwf.errors import InputError
from robustwf.io import LOCK_NAME, _pidfile, locked_folder
from robustwf.plant.emulator import EmulatorSettings


def _holder(folder):
    """A process that holds ``folder``'s lock until killed."""
    code = textwrap.dedent(f"""
        import time
        from robustwf.io import locked_folder
        with locked_folder({str(folder)!r}):
            print("held", flush=True)
            time.sleep(120)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_a_held_folder_is_refused_with_the_holders_pid(tmp_path):
    with locked_folder(tmp_path / "out"):
        with pytest.raises(InputError) as info:
            with locked_folder(tmp_path / "out"):
                pass
    assert info.value.field == "--out"
    assert f"pid {os.getpid()}" in str(info.value)
    assert not (tmp_path / "out" / LOCK_NAME).exists()
    with locked_folder(tmp_path / "out"):  # released: free again
        pass


def test_a_lock_of_a_killed_run_is_taken_over(tmp_path):
    proc = _holder(tmp_path)
    try:
        with pytest.raises(InputError, match=f"pid {proc.pid}"):
            with locked_folder(tmp_path):
                pass
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    assert (tmp_path / LOCK_NAME).exists()  # left behind by the killed run
    with locked_folder(tmp_path):
        owner = json.loads((tmp_path / LOCK_NAME).read_text())
        assert owner["pid"] == os.getpid()


def test_pid_file_fallback_takes_over_dead_pids_only(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait(30)
    import socket

    lock = tmp_path / LOCK_NAME
    lock.write_text(json.dumps({"pid": dead.pid, "host": socket.gethostname(), "since": "x"}))
    with _pidfile(tmp_path, lock, "--out"):
        assert json.loads(lock.read_text())["pid"] == os.getpid()
        with pytest.raises(InputError, match=f"pid {os.getpid()}"):
            with _pidfile(tmp_path, lock, "--out"):
                pass
    assert not lock.exists()


def test_cli_run_into_a_held_folder_is_one_error_line(tmp_path, capsys):
    from robustwf.cli import main

    with locked_folder(tmp_path):
        code = main(["run", "--out", str(tmp_path), "--duration", "10", "--controllers",
                     "greedy", "--no-figures", "--json"])
    captured = capsys.readouterr()
    assert code == 2 and captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("robustwf run: error: --out:")


def test_a_run_returns_its_own_plant_data_when_another_writes_the_shared_name(
        tmp_path, row3_spec, monkeypatch):
    """Another run's plant file lands on ``<folder>/greedy_plant.nc`` after this run's plant
    finished and before its results are read: the run still returns its own data."""
    import shutil

    from robustwf import closed_loop

    case = load_case(row3_spec)
    other = run_closed_loop(case, "greedy", EmulatorSettings(duration_s=60.0, seed=2),
                            out_dir=tmp_path / "other")
    alone = run_closed_loop(case, "greedy", EmulatorSettings(duration_s=60.0, seed=1),
                            out_dir=tmp_path / "alone")
    shared = tmp_path / "shared"
    original = closed_loop._log_tail

    def other_run_writes(*args, **kwargs):
        shutil.copyfile(other.paths["plant"], shared / "greedy_plant.nc")
        return original(*args, **kwargs)

    monkeypatch.setattr(closed_loop, "_log_tail", other_run_writes)
    mine = run_closed_loop(case, "greedy", EmulatorSettings(duration_s=60.0, seed=1),
                           out_dir=shared)
    assert not np.array_equal(alone.plant["true_power_W"].values,
                              other.plant["true_power_W"].values)
    np.testing.assert_array_equal(mine.plant["true_power_W"].values,
                                  alone.plant["true_power_W"].values)
    assert not list(shared.glob(".greedy_plant.*"))
