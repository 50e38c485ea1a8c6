"""Work beside the closed loops in the plant pool (issue 17): ``PlantPool.call`` (a function in
a forked child, its value or its exception back), ``PlantPool.prepare`` (imports the children
inherit), the lut table built in a pool child (bit for bit the table built here) and the figures
of ``robustwf run`` drawn in pool children (byte for byte those drawn here)."""

import math
import pickle

import numpy as np
import pytest

from robustwf.cases import load_case
from robustwf.closed_loop import _plant_env, run_benchmark, run_closed_loop
from robustwf.control import (
    ControllerSettings,
    build_controller_table,
    cached_table,
    controller_table,
    keep_table,
    table_build_args,
)
from robustwf.errors import InputError, RobustWFError
from robustwf.plant.emulator import EmulatorSettings
from robustwf.plant.pool import PlantPool, pool_supported

pytestmark = pytest.mark.skipif(not pool_supported(), reason="the pool needs os.fork")


@pytest.fixture(scope="module")
def pool():
    with PlantPool(_plant_env()) as p:
        yield p


def test_a_call_returns_its_value_and_raises_its_exception(pool):
    assert pool.call(math.sqrt, 16.0).result(60) == 4.0
    np.testing.assert_array_equal(pool.call(np.arange, 5).result(60), np.arange(5))
    with pytest.raises(ValueError, match="math domain error"):
        pool.call(math.sqrt, -1.0).result(60)


def test_a_call_whose_value_does_not_pickle_is_an_error_naming_it(pool):
    with pytest.raises(RuntimeError, match="pickle"):
        pool.call(eval, "lambda: 1").result(60)


def test_a_killed_call_is_a_clear_error(pool):
    call = pool.call(eval, "__import__('os').kill(__import__('os').getpid(), 9)")
    with pytest.raises(RobustWFError, match="ended with code -9 and no result"):
        call.result(60)
    assert call.done()


def test_a_prepared_module_is_inherited_by_later_children(pool, tmp_path, row3_spec):
    probe = "'matplotlib.backends.backend_agg' in __import__('sys').modules"
    assert pool.call(eval, probe).result(60) is False
    # a plant first (preparations wait for the plants), then the preparation, then a call
    run_closed_loop(load_case(row3_spec), "greedy", EmulatorSettings(duration_s=5.0),
                    out_dir=tmp_path, pool=pool)
    pool.prepare("robustwf.plotting.common:warm_up")
    pool.prepare("robustwf.no_such_module:f")  # reported on the pool's stderr, then ignored
    assert pool.call(eval, probe).result(60) is True


def test_the_table_built_in_a_pool_child_equals_the_one_built_here(pool, row3_spec):
    case = load_case({**row3_spec, "name": "row3-pool-table"})
    settings = ControllerSettings.from_case(case, variant="lut", seed=5)
    assert cached_table(case, settings) is None
    there = pool.call(build_controller_table, *table_build_args(case, settings)).result(300)
    here = controller_table(case, settings)
    for axis in ("wind_direction", "wind_speed", "turbulence_intensity", "values", "x", "y"):
        np.testing.assert_array_equal(getattr(there, axis), getattr(here, axis))
    assert np.any(np.abs(here.values) > 1.0)
    assert cached_table(case, settings) is here
    keep_table(case, settings, there)  # the cached one stays
    assert controller_table(case, settings) is here


def test_a_kept_table_is_the_one_the_controller_uses(row3_spec):
    case = load_case({**row3_spec, "name": "row3-kept-table"})
    settings = ControllerSettings.from_case(case, variant="lut")
    table = build_controller_table(*table_build_args(case, settings))
    keep_table(case, settings, table)
    assert cached_table(case, settings) is table
    assert controller_table(case, ControllerSettings.from_case(case, variant="lut",
                                                               seed=3)) is table
    other = ControllerSettings.from_case(case, variant="lut", yaw_bounds=(-5.0, 5.0))
    assert cached_table(case, other) is None
    with pytest.raises(InputError, match="lut_file"):
        keep_table(case, ControllerSettings.from_case(case, variant="lut",
                                                      lut_file="yaw.nc"), table)


def test_a_benchmark_with_its_table_built_in_the_pool_equals_one_built_here(row3_spec):
    import robustwf.control as control

    case = load_case({**row3_spec, "name": "row3-pool-benchmark"})
    settings = EmulatorSettings(duration_s=230.0, seed=2)
    pooled = run_benchmark(case, ("greedy", "lut"), settings, show_progress=False, jobs=2)
    key = control._table_inputs(case, ControllerSettings.from_case(case, variant="lut"))[0]
    with control._TABLES_LOCK:
        control._TABLES.pop(key)
    here = run_benchmark(case, ("lut", "greedy"), settings, show_progress=False, jobs=1,
                         pool=None)
    assert [u.time_s for u in pooled["lut"].updates] == [100.0, 200.0]
    for a, b in zip(pooled["lut"].updates, here["lut"].updates, strict=True):
        np.testing.assert_array_equal(a.table_yaw_deg, b.table_yaw_deg)
        np.testing.assert_array_equal(a.yaw_deg, b.yaw_deg)
    for name in ("true_power_W", "yaw_deg"):
        np.testing.assert_array_equal(pooled["lut"].plant[name].values,
                                      here["lut"].plant[name].values)


def test_figures_drawn_in_pool_children_equal_figures_drawn_here(pool, tmp_path, row3_spec):
    from robustwf.commands.run import _FigureWork
    from robustwf.plant.emulator import EmulatorPhysics

    case = load_case(row3_spec)
    emulator = EmulatorSettings(duration_s=1250.0, seed=1)
    names = ("greedy", "robust")
    runs = run_benchmark(case, names, emulator, show_progress=False, jobs=2, pool=pool)
    paths = {}
    for label, p in (("here", None), ("pool", pool)):
        out = tmp_path / label
        out.mkdir()
        work = _FigureWork(case, names, emulator, out, EmulatorPhysics(), p)
        for name in reversed(names):  # robust ends first: its figure waits for greedy's run
            work.run_ended(name, pickle.loads(pickle.dumps(runs[name])))
        paths[label] = work.finish(runs)
    assert list(paths["here"]) == ["farm_power", "greedy_timeseries", "robust_timeseries",
                                   "flow_field"]
    assert list(paths["pool"]) == list(paths["here"])
    for key, path in paths["here"].items():
        assert paths["pool"][key] == path.replace("/here/", "/pool/")
        with open(path, "rb") as a, open(paths["pool"][key], "rb") as b:
            assert a.read() == b.read(), key
