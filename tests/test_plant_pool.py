"""The plant pool (robustwf.plant.pool): one process imports the plant side once and forks a
child per plant run; a pooled run equals a run in a plant process of its own."""

import subprocess
import sys

import numpy as np
import pytest

from robustwf.cases import load_case
from robustwf.closed_loop import _plant_env, run_closed_loop
from robustwf.errors import LinkError
from robustwf.plant.emulator import EmulatorSettings
from robustwf.plant.pool import PlantPool, pool_supported

pytestmark = pytest.mark.skipif(not pool_supported(), reason="the pool needs os.fork")

@pytest.fixture(scope="module")
def pool():
    with PlantPool(_plant_env()) as p:
        yield p


def test_a_pooled_run_equals_a_run_in_its_own_process(pool, tmp_path, row3_spec):
    case = load_case(row3_spec)
    settings = EmulatorSettings(duration_s=150.0, seed=4)
    own = run_closed_loop(case, "robust", settings, out_dir=tmp_path / "own")
    pooled = run_closed_loop(case, "robust", settings, out_dir=tmp_path / "pool", pool=pool)
    assert pooled.n_exchanges == own.n_exchanges == 300
    for name in ("true_power_W", "power_W", "yaw_deg", "pitch_deg", "wind_direction"):
        np.testing.assert_array_equal(pooled.plant[name].values, own.plant[name].values)
    assert len(pooled.updates) == len(own.updates) == 1
    np.testing.assert_array_equal(pooled.updates[0].yaw_deg, own.updates[0].yaw_deg)


def test_one_pool_serves_several_runs_in_turn(pool, tmp_path, row3_spec):
    case = load_case(row3_spec)
    runs = [run_closed_loop(case, "greedy", EmulatorSettings(duration_s=5.0, seed=s),
                            out_dir=tmp_path / str(s), pool=pool) for s in (1, 2)]
    assert [r.n_exchanges for r in runs] == [10, 10]
    assert not np.array_equal(runs[0].plant["wind_speed"].values,
                              runs[1].plant["wind_speed"].values)


def test_a_failing_pooled_plant_is_a_link_error_with_its_last_output(pool, tmp_path, row3_spec):
    from robustwf.plant.registry import PlantEntry

    broken = PlantEntry("broken", "robustwf.plant.emulator:NoSuchPlant",
                        "robustwf.plant.emulator:EmulatorPhysics")
    with pytest.raises(LinkError) as err:
        run_closed_loop(load_case(row3_spec), "greedy", EmulatorSettings(duration_s=5.0),
                        out_dir=tmp_path, plant=broken, pool=pool)
    assert "exited with code 1" in str(err.value)
    assert "NoSuchPlant" in str(err.value)


def test_a_handle_times_out_and_terminates(pool, tmp_path):
    args = tmp_path / "args.pkl"
    args.write_bytes(b"not a pickle of keywords")  # the child fails at once
    handle = pool.start(args, tmp_path / "log.txt")
    assert handle.wait(60.0) == 1
    assert handle.poll() == 1
    handle.terminate()  # a finished child: nothing to do, no error
    assert "UnpicklingError" in (tmp_path / "log.txt").read_text()


def test_the_pool_process_ends_when_its_input_closes():
    proc = subprocess.Popen([sys.executable, "-m", "robustwf.plant", "--pool"],
                            env=_plant_env(), stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    out, _ = proc.communicate(b"", timeout=60)
    assert proc.returncode == 0 and out == b""


def test_the_shared_pool_is_reused_and_replaced_once_closed():
    from robustwf.plant.pool import shared_pool

    first = shared_pool(_plant_env())
    assert shared_pool() is first and first.alive
    first.close()
    assert not first.alive
    second = shared_pool(_plant_env())
    assert second is not first and second.alive
