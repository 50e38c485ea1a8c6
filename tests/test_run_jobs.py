"""``run_benchmark`` / ``robustwf run --jobs``: the controllers run at the same time give the same
results as one after another (issue 17)."""

import numpy as np
import pytest

from robustwf.cases import load_case
from robustwf.cli import main
from robustwf.closed_loop import _JointProgress, default_jobs, run_benchmark
from robustwf.control import VARIANTS
from robustwf.errors import InputError
from robustwf.plant.emulator import EmulatorSettings


@pytest.fixture(scope="module")
def both(tmp_path_factory, row3_spec):
    case = load_case(row3_spec)
    settings = EmulatorSettings(duration_s=230.0, seed=3)
    runs = {}
    for jobs in (1, 4):
        out = tmp_path_factory.mktemp(f"jobs{jobs}")
        runs[jobs] = run_benchmark(case, VARIANTS, settings, out, show_progress=False, jobs=jobs)
    return runs


def test_concurrent_runs_equal_sequential_runs(both):
    sequential, concurrent = both[1], both[4]
    assert list(sequential) == list(concurrent) == list(VARIANTS)
    for variant in VARIANTS:
        a, b = sequential[variant], concurrent[variant]
        np.testing.assert_array_equal(a.window_means_W(), b.window_means_W())
        for name in ("true_power_W", "yaw_deg", "wind_direction"):
            np.testing.assert_array_equal(a.plant[name].values, b.plant[name].values)
        assert a.n_exchanges == b.n_exchanges == a.plant.sizes["time"] == 460  # dt 0.5 s
        assert len(a.updates) == len(b.updates)
        for ua, ub in zip(a.updates, b.updates, strict=True):
            np.testing.assert_array_equal(ua.yaw_deg, ub.yaw_deg)
            assert ua.wind_direction_deg == ub.wind_direction_deg
            assert ua.wind_speed_m_s == ub.wind_speed_m_s


def test_the_controllers_differ_so_the_comparison_means_something(both):
    runs = both[4]
    assert len(runs["robust"].updates) == 2
    assert not np.array_equal(runs["greedy"].plant["yaw_deg"].values,
                              runs["robust"].plant["yaw_deg"].values)


@pytest.mark.parametrize("jobs", [0, -2, 1.5, True])
def test_bad_jobs_is_a_clear_error(jobs, row3_spec):
    with pytest.raises(InputError, match="jobs"):
        run_benchmark(load_case(row3_spec), ("greedy",), jobs=jobs)


def test_cli_rejects_jobs_below_one(tmp_path, capsys):
    assert main(["run", "acc2019", "--jobs", "0", "--out", str(tmp_path), "--no-figures"]) == 2
    assert "--jobs: expected a positive integer, received 0" in capsys.readouterr().err


def test_default_jobs_is_between_one_and_four():
    assert 1 <= default_jobs() <= 4


def test_joint_progress_reports_each_run_every_quarter_off_a_terminal(capsys):
    progress = _JointProgress(("greedy", "robust"))
    for f in (0.1, 0.3, 0.6, 1.0):
        progress("greedy", f)
    progress("robust", 0.5)
    err = capsys.readouterr().err.splitlines()
    assert err == ["      greedy:  30.0 %", "      greedy:  60.0 %", "      greedy: 100.0 %",
                   "      robust:  50.0 %"]
