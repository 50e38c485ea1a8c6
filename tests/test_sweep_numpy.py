"""The NumPy sweep (:mod:`robustwf.wake.sweep_numpy`) against the compiled one, and the lazy
numba of :mod:`robustwf.wake._jit`.

Every registered formulation and every option value, three rotor grids, random layouts, inflows,
yaw and partly non-zero pitch: every output of ``backend="numpy"`` equals ``backend="numba"``'s
to 1e-12 relative. The NumPy twins of the physics equal the scalar functions on random inputs
that reach every branch. ``backend="auto"`` takes NumPy for a small farm only; a formulation
whose pieces lack twins falls back to numba. ``robustwf evaluate`` of one operating point does
not import numba.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import subprocess
import sys

import numpy as np
import pytest

from robustwf.errors import ConfigError, InputError
from robustwf.farm import Farm
from robustwf.solver import (
    NUMPY_MAX_WORK,
    Controls,
    CubatureGrid,
    FarmEvaluator,
    Inflow,
    PolarGrid,
    RotorGrid,
    evaluate,
)
from robustwf.turbine import nrel5mw
from robustwf.wake import _jit, deficit, deflection, gch, registry, sweep_numpy, turbulence
from robustwf.wake import vectorised as vec
from robustwf.wake.models import FormulationModel

T5 = nrel5mw()
FIELDS = ("rotor_speed", "turbulence_intensity", "thrust_coefficient", "axial_induction", "power")
RTOL = 1e-12


def variants() -> list:
    """Every registered formulation with every value of each of its options."""
    out = []
    for formulation in registry.formulations():
        out.append(formulation)
        for option, values in formulation.options.items():
            out += [formulation.variant(**{option: v}) for v in list(values)[1:]]
    return out


VARIANTS = variants()
GRIDS = [RotorGrid(), CubatureGrid(3, average="floris"), PolarGrid()]


def scenarios(seed: int, n_s: int, n_t: int):
    """A random layout (some turbines side by side) and S random inflows, yaw and pitch."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 2500.0, n_t)
    y = rng.uniform(-600.0, 600.0, n_t)
    if n_t > 2:
        x[1] = x[0]  # side by side for wind from 270
    farm = Farm(x, y, T5)
    inflow = Inflow(rng.uniform(3.5, 14.0, n_s), rng.uniform(0.0, 360.0, n_s),
                    rng.uniform(0.03, 0.2, n_s), shear_exponent=rng.uniform(0.0, 0.2))
    yaw = rng.uniform(-30.0, 30.0, (n_s, n_t))
    pitch = np.where(rng.uniform(size=(n_s, n_t)) < 0.3, rng.uniform(0.0, 3.0, (n_s, n_t)), 0.0)
    return farm, inflow, Controls(yaw=yaw, pitch=pitch)


def assert_close(got, want) -> None:
    for name in FIELDS:
        np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=RTOL, atol=0,
                                   err_msg=name)
    assert got.extra.keys() == want.extra.keys()
    for name in want.extra:
        np.testing.assert_allclose(got.extra[name], want.extra[name], rtol=RTOL, atol=0,
                                   err_msg=name)


@pytest.mark.parametrize("formulation", VARIANTS, ids=lambda f: f.pieces.label)
@pytest.mark.parametrize("grid", GRIDS, ids=["square3", "cubature3-floris", "polar"])
def test_numpy_sweep_equals_the_compiled_one(formulation, grid):
    model = FormulationModel(formulation)
    assert sweep_numpy.available(formulation.pieces)
    for seed, (n_s, n_t) in enumerate([(1, 9), (7, 5), (3, 12), (2, 1)]):
        farm, inflow, controls = scenarios(seed, n_s, n_t)
        want = evaluate(farm, inflow, controls, model, grid, backend="numba")
        got = evaluate(farm, inflow, controls, model, grid, backend="numpy")
        assert np.all(np.isfinite(got.power))
        assert_close(got, want)


@pytest.mark.parametrize("name", registry.names())
def test_numpy_sweep_with_targets_and_parameters_per_scenario(name):
    farm, inflow, controls = scenarios(11, 6, 8)
    u, wd, ti = inflow.arrays()
    targets = np.array([0, 7, 3, 5, 1, 6])
    results = [
        FarmEvaluator(farm, name, CubatureGrid(3), backend=backend).solve(
            u, wd, ti, controls.yaw, controls.pitch, targets=targets)
        for backend in ("numba", "numpy")
    ]
    want, got = results
    for field in FIELDS:
        np.testing.assert_array_equal(np.isnan(getattr(got, field)),
                                      np.isnan(getattr(want, field)))
    assert_close(got, want)
    model = FormulationModel(name)
    params = model.param_vector() * np.random.default_rng(2).uniform(0.8, 1.2, (6, 1))
    want, got = (evaluate(farm, inflow, controls, model, params=params, backend=b)
                 for b in ("numba", "numpy"))
    assert_close(got, want)


def test_auto_takes_numpy_for_small_problems_only():
    farm, inflow, controls = scenarios(4, 1, 9)
    model = FormulationModel("bastankhah2016")
    pieces = model.formulation.pieces
    ev = FarmEvaluator(farm, model, backend="auto")
    n_p = RotorGrid().offsets(T5.rotor_diameter)[0].size
    assert ev._sweep(1, 9, n_p) is sweep_numpy.make_sweep(pieces)
    n_s = NUMPY_MAX_WORK // (9 * 9 * n_p) + 1
    assert ev._sweep(n_s, 9, n_p) is pieces.sweep
    assert FarmEvaluator(farm, model)._sweep(1, 9, n_p) is pieces.sweep  # numba by default
    want = evaluate(farm, inflow, controls, model)
    assert_close(evaluate(farm, inflow, controls, model, backend="auto"), want)


def test_pieces_without_twins_fall_back_to_numba():
    import numba

    @numba.njit(cache=False)
    def linear_add(total, v):
        return total + v

    base = registry.get_formulation("bastankhah2016")
    pieces = dataclasses.replace(base.pieces, label="b16-linear", add_deficit=linear_add)
    formulation = dataclasses.replace(base, name="b16-linear", pieces=pieces)
    assert not sweep_numpy.available(pieces)
    with pytest.raises(ConfigError, match="pieces.add_deficit"):
        sweep_numpy.make_sweep(pieces)
    model = FormulationModel(formulation)
    farm, inflow, controls = scenarios(6, 1, 4)
    assert FarmEvaluator(farm, model, backend="auto")._sweep(1, 4, 9) is pieces.sweep
    got = evaluate(farm, inflow, controls, model, backend="auto")
    assert np.array_equal(got.power, evaluate(farm, inflow, controls, model).power)


def test_an_unknown_backend_is_refused():
    farm = Farm([0.0, 600.0], [0.0, 0.0], T5)
    with pytest.raises(InputError, match="backend"):
        evaluate(farm, backend="cuda")
    with pytest.raises(InputError, match="backend"):
        FarmEvaluator(farm, backend="")


# --- the twins of the physics, function by function ----------------------------------------------

def _inputs(rng: np.random.Generator, names: list[str], n: int) -> dict[str, np.ndarray]:
    """Random arguments by name, in ranges that reach both sides of every branch."""
    ranges = {
        "dx": (-200.0, 3000.0), "dy": (-600.0, 600.0), "dz": (-150.0, 150.0),
        "x0": (50.0, 900.0), "yaw_deg": (-35.0, 35.0), "ct": (0.05, 0.95),
        "diameter": (80.0, 180.0), "k": (0.005, 0.08), "ti": (0.02, 0.3),
        "alpha": (0.2, 3.5), "beta": (0.05, 0.4), "ka": (0.1, 0.5), "kb": (0.0, 0.01),
        "ad": (-0.05, 0.05), "bd": (-0.01, 0.01), "gamma": (-0.6, 0.6),
        "distance": (0.0, 300.0), "rotor_radius": (40.0, 90.0), "wake_radius": (20.0, 200.0),
        "axial_induction": (0.05, 0.4), "ti_upstream": (0.02, 0.3), "dx_over_d": (-1.0, 20.0),
        "constant": (0.3, 0.8), "ai": (0.7, 0.9), "initial": (0.0, 0.2),
        "downstream": (-0.4, -0.2), "added": (0.0, 0.3), "ambient": (0.02, 0.2),
        "total": (0.0, 20.0), "deficit": (0.0, 4.0), "theta": (-0.2, 0.2), "c0": (0.05, 0.8),
        "ct_root": (0.2, 0.97), "sig0_prod": (500.0, 2500.0), "k_prod": (1e-4, 5e-3),
        "s_sigma": (1.0, 6.0), "v_mean": (-0.5, 0.5), "v_top": (-1.5, -0.2),
        "v_bottom": (-1.5, -0.2), "v_core": (-0.3, 0.3), "u_rotor": (3.0, 12.0),
        "w_mean": (-0.5, 0.5),
    }
    return {name: rng.uniform(*ranges[name], n) for name in names}


TWINS = [
    (deficit.near_wake_length_bastankhah2016, vec.near_wake_length_bastankhah2016),
    (deficit.near_wake_length_floris, vec.near_wake_length_floris),
    (deficit.deficit_bastankhah2016, vec.deficit_bastankhah2016),
    (deficit.wake_overlap_fraction, vec.wake_overlap_fraction),
    (deficit.wake_radius_bastankhah2016, vec.wake_radius_bastankhah2016),
    (deflection.initial_skew_angle, vec.initial_skew_angle),
    (deflection.log_deflection, vec.log_deflection),
    (deflection.deflection_bastankhah2016, vec.deflection_bastankhah2016),
    (deflection.deflection_floris, vec.deflection_floris),
    (turbulence.crespo_hernandez, vec.crespo_hernandez),
    (turbulence.combine_max, vec.combine_max),
    (turbulence.combine_sum_of_squares, vec.combine_sum_of_squares),
    (gch.added_yaw, vec.added_yaw),
    (gch.mixing_ti, vec.mixing_ti),
]


@pytest.mark.parametrize("scalar, twin", TWINS, ids=lambda f: getattr(f, "__name__", ""))
def test_each_twin_equals_its_scalar_function(scalar, twin):
    fn = _jit.python_function(scalar)
    names = list(inspect.signature(fn).parameters)
    args = _inputs(np.random.default_rng(len(names)), names, 400)
    got = twin(**args)
    want = np.array([fn(*row) for row in zip(*args.values(), strict=True)])
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=1e-300)


def test_the_tuple_twins_equal_their_scalar_functions():
    rng = np.random.default_rng(7)
    n = 200
    d, yaw, ct, ti = (rng.uniform(*r, n) for r in [(80, 180), (-30, 30), (0.05, 0.95),
                                                   (0.02, 0.3)])
    prm = [rng.uniform(0.3, 0.8, n), rng.uniform(0.05, 0.1, n), rng.uniform(0.1, 0.5, n),
           rng.uniform(0.0, 0.01, n)]
    terms = vec.floris_source_terms(d, yaw, ct, ti, *prm)
    dx, dy, dz = rng.uniform(0.2, 3000, n), rng.uniform(-600, 600, n), rng.uniform(-100, 100, n)
    got = vec.floris_deficit_from_terms(dx, dy, dz, ct, terms, d)
    scalar_terms = _jit.python_function(deficit.floris_source_terms)
    scalar_deficit = _jit.python_function(deficit.floris_deficit_from_terms)
    for i in range(n):
        row_terms = scalar_terms(d[i], yaw[i], ct[i], ti[i], *(p[i] for p in prm))
        np.testing.assert_allclose([t[i] for t in terms], row_terms, rtol=RTOL)
        np.testing.assert_allclose(got[i], scalar_deficit(dx[i], dy[i], dz[i], ct[i], row_terms,
                                                         d[i]), rtol=RTOL, atol=1e-300)
    src = vec.vortex_strengths(yaw, ct, 0.3 * ct, 8.0, 8.5, d, 90.0, 0.12, 8.0, 0.2)
    scalar_src = _jit.python_function(gch.vortex_strengths)
    velocity = _jit.python_function(gch.transverse_velocity)
    steering = _jit.python_function(gch.steering_velocity)
    z, dudz = rng.uniform(20, 160, n), rng.uniform(0.0, 0.03, n)
    dxs = rng.uniform(-50, 2000, n)
    tv, tw = vec.transverse_velocity(src, dxs, dy / 4, z, 90.0, d, 8.5, dudz)
    st = vec.steering_velocity(src, dy / 8, z, 90.0, d)
    for i in range(n):
        row = scalar_src(yaw[i], ct[i], 0.3 * ct[i], 8.0, 8.5, d[i], 90.0, 0.12, 8.0, 0.2)
        np.testing.assert_allclose([s[i] for s in src], row, rtol=RTOL)
        np.testing.assert_allclose([tv[i], tw[i]],
                                   velocity(row, dxs[i], dy[i] / 4, z[i], 90.0, d[i], 8.5,
                                            dudz[i]), rtol=RTOL, atol=1e-300)
        np.testing.assert_allclose([s[i] for s in st],
                                   steering(row, dy[i] / 8, z[i], 90.0, d[i]), rtol=RTOL)


def test_every_piece_of_every_variant_has_a_twin():
    for formulation in VARIANTS:
        names = [f.name for f in dataclasses.fields(formulation.pieces)
                 if callable(getattr(formulation.pieces, f.name))]
        missing = [n for n in names if _jit.vectorised_of(getattr(formulation.pieces, n)) is None]
        assert not missing, (formulation.pieces.label, missing)


# --- the command line: one operating point without numba -----------------------------------------

def _run(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_one_evaluation_through_the_cli_imports_no_numba():
    code = (
        "import contextlib, io, json, sys\n"
        "from robustwf.cli import main\n"
        "buf = io.StringIO()\n"
        "with contextlib.redirect_stdout(buf):\n"
        "    main(['evaluate', '--case', 'acc2019', '--json'])\n"
        "print(json.dumps({'numba': 'numba' in sys.modules, 'out': json.loads(buf.getvalue())}))\n"
    )
    result = json.loads(_run(code))
    assert result["numba"] is False
    code_numba = code.replace("'--json'", "'--json', '--backend', 'numba'")
    compiled = json.loads(_run(code_numba))
    assert compiled["numba"] is True
    for key, value in compiled["out"].items():
        if isinstance(value, str):
            assert result["out"][key] == value
        else:
            np.testing.assert_allclose(result["out"][key], value, rtol=RTOL, err_msg=key)


def test_lazy_functions_become_compiled_ones_when_numba_starts():
    code = (
        "import sys\n"
        "import numpy as np\n"
        "from robustwf.wake import deficit, registry\n"
        "registry.formulations()\n"
        "assert 'numba' not in sys.modules\n"
        "lazy = deficit.wake_overlap_fraction\n"
        "before = lazy(np.array([0.0, 50.0, 500.0]), 63.0, 80.0)\n"
        "assert 'numba' in sys.modules\n"
        "assert deficit.wake_overlap_fraction is not lazy\n"
        "after = deficit.wake_overlap_fraction(np.array([0.0, 50.0, 500.0]), 63.0, 80.0)\n"
        "assert np.array_equal(before, after)\n"
        "print('ok')\n"
    )
    assert _run(code).strip() == "ok"



def test_pieces_pickle_before_and_after_numba_starts():
    code = (
        "import pickle\n"
        "from robustwf.wake.registry import formulations\n"
        "pieces = [f.pieces for f in formulations()]\n"
        "before = [pickle.loads(pickle.dumps(p)) for p in pieces]\n"
        "assert before == pieces\n"
        "from robustwf.wake import kernel\n"
        "after = [pickle.loads(pickle.dumps(p)) for p in pieces]\n"
        "assert [a.label for a in after] == [p.label for p in pieces]\n"
        "print(type(after[0].thrust).__name__)\n"
    )
    assert _run(code).strip() == "CPUDispatcher"
