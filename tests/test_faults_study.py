"""Stopping a study (issue 19, defect 5): its LocalCluster's workers die with it (SIGKILL,
SIGTERM, SIGINT of the study process), SIGINT ends in one line with what was stored kept, and a
corrupt stored case is run again instead of crashing the resume."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

from robustwf.studies.runner import Study, StudyInterrupted, run_study  # noqa: E402

REPO = Path(__file__).resolve().parent.parent

CASE_MODULE = '''
import os, subprocess, time
from pathlib import Path

def run_case(i, folder, sleep_s):
    """Case 0 returns at once; the others start a child (as a closed loop starts its plant),
    record both pids and sleep."""
    if i == 0 or sleep_s == 0:
        return {"value": float(i)}
    child = subprocess.Popen(["sleep", str(sleep_s)])
    Path(folder, f"{i}.pid").write_text(f"{os.getpid()} {child.pid}")
    time.sleep(sleep_s)
    return {"value": float(i)}
'''


def _study(folder: Path, n: int = 3, sleep_s: float = 120.0) -> Study:
    return Study(name="slowcases", run_case="slowcases_mod:run_case",
                 dims={"i": list(range(n))},
                 settings={"folder": str(folder), "sleep_s": sleep_s}, size="test")


@pytest.fixture
def case_module(tmp_path, monkeypatch):
    """An importable case module in ``tmp_path/mod`` (on this process's path and on the
    ``PYTHONPATH`` of child processes)."""
    mod = tmp_path / "mod"
    mod.mkdir()
    (mod / "slowcases_mod.py").write_text(CASE_MODULE)
    monkeypatch.syspath_prepend(str(mod))
    return mod


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                       dashboard_address=":0")
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


def test_a_corrupt_stored_case_is_run_again(client, tmp_path, case_module):
    study = _study(tmp_path, n=3, sleep_s=0.0)
    first = run_study(study, tmp_path / "out", scheduler=client, progress=False)
    assert first.n_run == 3
    stored = sorted((tmp_path / "out" / "cases").glob("*.nc"))
    stored[1].write_bytes(b"not a netcdf file")
    again = run_study(study, tmp_path / "out", scheduler=client, progress=False)
    assert again.n_run == 1 and again.n_cached == 2 and again.n_failed == 0
    assert (stored[1].parent / (stored[1].name + ".corrupt")).is_file()
    assert sorted(again.dataset["value"].values.tolist()) == [0.0, 1.0, 2.0]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped by its parent) counts as gone
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return True


def _start_study(tmp_path: Path, mod: Path) -> tuple[subprocess.Popen, list[int]]:
    """A study process on a 2-worker LocalCluster whose cases sleep; returns it and the pids of
    the worker processes running the sleeping cases and of the children they started."""
    pids = tmp_path / "pids"
    pids.mkdir()
    code = textwrap.dedent(f"""
        from robustwf.studies.runner import Study, run_study
        study = Study(name="slowcases", run_case="slowcases_mod:run_case",
                      dims={{"i": [0, 1, 2, 3]}},
                      settings={{"folder": {str(pids)!r}, "sleep_s": 120.0}}, size="test")
        import sys
        from robustwf.errors import RobustWFError
        try:  # what robustwf.cli.main does with it
            run_study(study, {str(tmp_path / "out")!r}, n_workers=2, threads_per_worker=1,
                      progress=False)
        except RobustWFError as err:
            print(f"robustwf study: error: {{err}}", file=sys.stderr)
            sys.exit(2)
    """)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(mod), str(REPO),
                                                        os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-c", code], env=env, stderr=subprocess.PIPE,
                            text=True, cwd=tmp_path)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        found = [p.read_text().split() for p in pids.glob("*.pid")]
        found = [int(x) for pair in found if len(pair) == 2 for x in pair]
        # case 0 finishes at once: wait for it to be stored and for two sleepers
        if len(found) >= 4 and list((tmp_path / "out" / "cases").glob("*.nc")):
            return proc, sorted(set(found))
        if proc.poll() is not None:
            pytest.fail(f"the study exited early: {proc.stderr.read()}")
        time.sleep(0.2)
    proc.kill()
    pytest.fail("the study's cases did not start")


def _gone_within(pids: list[int], seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if not any(_alive(p) for p in pids):
            return True
        time.sleep(0.2)
    return False


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT],
                         ids=["SIGKILL", "SIGTERM", "SIGINT"])
def test_workers_die_with_the_study(tmp_path, case_module, sig):
    proc, workers = _start_study(tmp_path, case_module)
    try:
        assert workers and all(_alive(p) for p in workers)
        proc.send_signal(sig)
        proc.wait(60)
        assert _gone_within(workers, 30), [p for p in workers if _alive(p)]
    finally:
        if proc.poll() is None:
            proc.kill()
        for p in workers:
            if _alive(p):
                os.kill(p, signal.SIGKILL)
    stderr = proc.stderr.read()
    if sig != signal.SIGKILL:
        assert proc.returncode != 0 and "Traceback" not in stderr, stderr
        assert "interrupted" in stderr
    assert len(list((tmp_path / "out" / "cases").glob("*.nc"))) == 1  # case 0 kept


def test_run_study_turns_an_interrupt_into_one_clear_error(tmp_path, case_module, monkeypatch):
    """The KeyboardInterrupt of SIGINT becomes a StudyInterrupted naming what was kept."""
    from robustwf.studies import runner

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "_client", interrupted)
    with pytest.raises(StudyInterrupted, match="0 case.*run it again to resume"):
        run_study(_study(tmp_path, n=2, sleep_s=0.0), tmp_path / "out", progress=False)
