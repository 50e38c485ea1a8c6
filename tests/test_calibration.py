"""Calibration and validation: identifiability on surrogate-generated data, the batched
evaluation, parameter subsets and formulations, results, the CLI, and farm validation."""

from __future__ import annotations

import argparse

import numpy as np
import pytest
import xarray as xr
import yaml

from robustwf.calibration import (
    SliceProblem,
    calibrate,
    default_bounds,
    synthetic_slices,
    validate_farm,
)
from robustwf.errors import DataError, InputError
from robustwf.hifi.schema import FARM_FLOW, SLICES, apply_schema, save
from robustwf.wake.models import get_model, param_vector
from robustwf.wake.params import PAPER_BOUNDS, WakeParams, parameter_set

D = 126.0
#: Known parameters inside the paper's bounds, away from the FLORISSE_M start.
TRUTH = WakeParams(alpha=2.8, beta=0.25, ka=0.25, kb=0.003, ad=-0.05, bd=-0.005)
#: Stated tolerances of the identifiability test (noise-free data).
TOLERANCE = {"alpha": 0.02, "beta": 0.02, "ka": 0.01}  # relative
TOLERANCE_ABS = {"kb": 2e-4, "ad": 5e-3, "bd": 2e-4}


def template(yaws=(-20.0, 0.0, 20.0, 0.0, 0.0, 20.0), pitches=(0.0, 0.0, 0.0, 2.0, 0.0, 0.0),
             tis=(0.06, 0.06, 0.06, 0.06, 0.10, 0.10), shear: float = 0.1) -> xr.Dataset:
    """A small slices dataset: six cases, four slices, 21 x 9 points, sheared background."""
    n = len(yaws)
    y = np.linspace(-2.0, 2.0, 21) * D
    z = 90.0 + np.linspace(-0.6, 1.0, 9) * D
    x_d = np.array([3.0, 5.0, 7.0, 10.0])
    shape = (n, x_d.size, y.size, z.size)
    bg = np.broadcast_to(8.0 * (z / 90.0) ** shear, shape).copy()
    ds = xr.Dataset(
        {"u": (SLICES.dims, bg.copy()), "u_background": (SLICES.dims, bg)},
        coords={"case": [f"c{i}" for i in range(n)], "x_D": x_d, "y": y, "z": z,
                "yaw": ("case", list(yaws)), "pitch": ("case", list(pitches)),
                "inflow": ("case", ["synthetic"] * n), "wind_speed": ("case", np.full(n, 8.0)),
                "turbulence_intensity": ("case", list(tis)),
                "rotor_diameter": ("case", np.full(n, D)),
                "hub_height": ("case", np.full(n, 90.0))},
    )
    return apply_schema(ds, SLICES, float32=False)


@pytest.fixture(scope="module")
def clean() -> xr.Dataset:
    return synthetic_slices(template(), TRUTH)


def test_identifiability_noise_free(clean):
    r = calibrate(clean, initial="florisse_m", popsize=10, maxiter=120, seed=1)
    fitted = dict(zip(r.names, r.x, strict=False))
    for name, tol in TOLERANCE.items():
        assert fitted[name] == pytest.approx(getattr(TRUTH, name), rel=tol), name
    for name, tol in TOLERANCE_ABS.items():
        assert abs(fitted[name] - getattr(TRUTH, name)) < tol, name
    assert r.rmse < 2e-3 < r.rmse_initial
    assert set(r.rmse_by_distance) == {3.0, 5.0, 7.0, 10.0}


def test_identifiability_with_noise():
    noisy = synthetic_slices(template(), TRUTH, noise_std=0.05, rng=np.random.default_rng(3))
    r = calibrate(noisy, initial="florisse_m", popsize=10, maxiter=120, seed=2)
    assert r.rmse == pytest.approx(0.05, rel=0.05)  # the noise level
    for name, value, se in zip(r.names, r.x, r.stderr, strict=False):
        truth = getattr(TRUTH, name)
        assert se > 0
        # within 5 standard errors, and the stated tolerances widened 3x for the noise
        tol = 3 * (TOLERANCE.get(name, 0.0) * abs(truth) + TOLERANCE_ABS.get(name, 0.0))
        assert abs(value - truth) < max(5 * se, tol), name


def test_population_is_one_batched_call_per_generation(clean, monkeypatch):
    sizes = []
    original = SliceProblem.predict

    def spy(self, model, params_sk):
        sizes.append(np.atleast_2d(params_sk).shape[0])
        return original(self, model, params_sk)

    monkeypatch.setattr(SliceProblem, "predict", spy)
    r = calibrate(clean, params=("ka", "kb"), popsize=8, maxiter=15, seed=0, polish=False)
    members = 8 * 2
    assert sizes.count(members) >= r.generations  # every generation: the whole population
    assert r.n_batched_calls == len(sizes)
    assert sum(sizes) == r.n_parameter_sets


def test_subset_keeps_the_other_parameters(clean):
    start = parameter_set("bastankhah2016", "florisse_m")
    r = calibrate(clean, params=("ka", "kb"), initial="florisse_m", popsize=8, maxiter=40)
    assert r.names == ("ka", "kb")
    assert r.params.alpha == start.alpha and r.params.bd == start.bd
    assert r.rmse < r.rmse_initial


def test_floris_gauss_formulation_and_bounds(clean):
    b = default_bounds("floris-gauss", D)
    assert b["alpha"] == pytest.approx(tuple(v / 4 for v in PAPER_BOUNDS["alpha"]))
    assert b["beta"] == pytest.approx(tuple(v / 2 for v in PAPER_BOUNDS["beta"]))
    assert b["ad"] == pytest.approx(tuple(v * D for v in PAPER_BOUNDS["ad"]))
    assert default_bounds("bastankhah2016", D) == PAPER_BOUNDS
    r = calibrate(clean, params=("ka", "kb"), model="floris-gauss", popsize=6, maxiter=20)
    assert r.model == "floris-gauss" and np.isfinite(r.rmse)


def test_result_yaml_round_trip(clean, tmp_path):
    r = calibrate(clean, params=("ka",), popsize=6, maxiter=10)
    path = r.save_yaml(tmp_path / "p.yaml")
    data = yaml.safe_load(path.read_text())
    assert data["model"] == "bastankhah2016"
    assert WakeParams.from_dict(data["params"]) == r.params
    fit = data["calibration"]["fitted"]["ka"]
    assert fit["value"] == pytest.approx(r.x[0]) and fit["stderr"] == pytest.approx(r.stderr[0])
    assert set(data["calibration"]["rmse_by_distance_m_s"]) == {"3D", "5D", "7D", "10D"}


def test_argument_errors(clean):
    with pytest.raises(InputError, match="names among"):
        calibrate(clean, params=("alpha", "gamma"))
    with pytest.raises(InputError, match="keys among"):
        calibrate(clean, params=("ka",), bounds={"kb": (0.0, 1.0)})
    with pytest.raises(InputError, match="no default"):
        calibrate(clean, params=("ti_ai",))
    with pytest.raises(InputError):
        calibrate(clean, params=("ka",), bounds={"ka": (0.5, 0.1)})
    with pytest.raises(DataError) as err:
        SliceProblem.from_dataset(clean.drop_vars("u_background"))
    assert err.value.field == "u_background"
    with pytest.raises(DataError) as err:
        SliceProblem.from_dataset(clean.drop_vars("yaw"))
    assert err.value.field == "yaw"


def test_bounds_and_noise_go_through_the_check_family(clean):
    with pytest.raises(InputError) as err:
        calibrate(clean, params=("ka",), bounds={"ka": (0.1, float("nan"))})
    assert err.value.field == "bounds.ka"
    with pytest.raises(InputError) as err:
        calibrate(clean, params=("ka",), bounds={"ka": "wide"})
    assert err.value.field == "bounds.ka"
    for noise in (-0.1, float("nan"), True):
        with pytest.raises(InputError) as err:
            synthetic_slices(clean, TRUTH, noise_std=noise)
        assert err.value.field == "noise_std"


def test_the_package_keeps_one_job_per_module():
    import robustwf.calibration as pkg
    from robustwf.calibration import fit, slices, synthetic, validation

    assert pkg.calibrate is fit.calibrate and pkg.SliceProblem is slices.SliceProblem
    assert pkg.synthetic_slices is synthetic.synthetic_slices
    assert pkg.validate_farm is validation.validate_farm


def test_uniform_reference_ignores_the_background():
    ds = template(shear=0.0)
    problem = SliceProblem.from_dataset(synthetic_slices(ds, TRUTH, reference="uniform"),
                                        reference="uniform")
    assert problem.background_cn is None
    start = TRUTH.with_overrides({"ka": 0.5, "kb": 0.01})
    r = calibrate(problem, params=("ka", "kb"), initial=start, popsize=8, maxiter=60)
    assert r.x[0] == pytest.approx(TRUTH.ka, rel=0.01)
    assert r.x[1] == pytest.approx(TRUTH.kb, abs=1e-4)


def _calibrate_parser() -> argparse.ArgumentParser:
    from robustwf.commands.calibrate import register

    parser = argparse.ArgumentParser(prog="robustwf")
    sub = parser.add_subparsers(dest="command", required=True)
    register(sub)
    register(sub)  # listed twice in COMMANDS (calibrate, validate): no duplicate parsers
    assert sorted(sub.choices) == ["calibrate", "validate"]
    return parser


def test_calibrate_command(clean, tmp_path, capsys):
    data = save(apply_schema(clean, SLICES), tmp_path / "slices.nc", SLICES)
    out = tmp_path / "fit.yaml"
    args = _calibrate_parser().parse_args(
        ["calibrate", str(data), "--params", "ka,kb", "--popsize", "6", "--maxiter", "20",
         "--out", str(out), "--x-d", "5,7"])
    assert args.func(args) == 0
    text = capsys.readouterr()
    assert "generation" in text.err or "differential evolution" in text.err  # progress
    assert "RMSE" in text.out
    report = yaml.safe_load(out.read_text())["calibration"]
    assert set(report["rmse_by_distance_m_s"]) == {"5D", "7D"}
    assert report["data"] == str(data)


def farm_flow_from_surrogate(params: WakeParams) -> xr.Dataset:
    """A farm-flow dataset produced by the surrogate itself (uniform inflow)."""
    from robustwf.cases import load_case
    from robustwf.conventions import yaw_from_paper_yaw
    from robustwf.farm import Farm
    from robustwf.flowfield import sample_points
    from robustwf.solver import Controls, Inflow, evaluate
    from robustwf.turbine import nrel5mw
    from robustwf.wake.models import get_model, param_vector

    layout = load_case("acc2019").farm
    farm = Farm(layout.x, layout.y, nrel5mw(rotor_diameter=D))
    yaw = yaw_from_paper_yaw([2.9, 32.1, 12.6, -20.3, 16.1, -14.4, -1.9, -21.6, 29.4])
    inflow = Inflow(8.0, 270.0, 0.06, shear_exponent=0.0)
    controls = Controls(yaw=yaw)
    model = get_model("bastankhah2016", params)
    res = evaluate(farm, inflow, controls, model)
    xs = np.linspace(farm.x.min() - 2 * D, farm.x.max() + 6 * D, 60)
    ys = np.linspace(farm.y.min() - 2 * D, farm.y.max() + 2 * D, 40)
    gx, gy = np.meshgrid(xs, ys)
    u = sample_points(farm, gx, gy, 90.0, inflow, controls, model,
                      param_vector(params)[None], result=res)[0].reshape(ys.size, xs.size)
    ds = xr.Dataset(
        {"u": (("y", "x"), u), "u_background": (("y", "x"), np.full_like(u, 8.0)),
         "turbine_x": ("turbine", farm.x), "turbine_y": ("turbine", farm.y),
         "yaw": ("turbine", yaw), "pitch": ("turbine", np.zeros(9)),
         "power": ("turbine", res.power[0])},
        coords={"x": xs, "y": ys, "turbine": np.arange(9)},
        attrs={"rotor_diameter": D, "hub_height": 90.0, "wind_speed": 8.0,
               "turbulence_intensity": 0.06, "wind_direction": 270.0},
    )
    return apply_schema(ds, FARM_FLOW, float32=False)


def test_validate_farm_against_the_surrogate_itself():
    flow = farm_flow_from_surrogate(TRUTH)
    result = validate_farm(flow, {"truth": TRUTH, "nominal": parameter_set("bastankhah2016",
                                                                            "florisse_m")})
    s = result.summary
    assert s["truth"]["power_rmse_W"] < 1e-3
    assert s["truth"]["plane_rmse_m_s"] < 1e-9
    assert s["nominal"]["plane_rmse_m_s"] > 0.05
    ds = result.dataset
    assert ds["power"].dims == ("param_set", "turbine") and ds.sizes["turbine"] == 9
    assert ds["u_profile"].sizes["station"] == ds["u_profile_hifi"].sizes["station"] > 0
    with pytest.raises(DataError) as err:
        validate_farm(flow.drop_vars("power"), {"truth": TRUTH})
    assert err.value.field == "power"


def test_validate_command(tmp_path, capsys):
    flow = save(farm_flow_from_surrogate(TRUTH), tmp_path / "farm.nc", FARM_FLOW)
    fit = tmp_path / "truth.yaml"
    fit.write_text(yaml.safe_dump({"model": "bastankhah2016", "params": TRUTH.to_dict()}))
    args = _calibrate_parser().parse_args(["validate", str(flow), "--params", str(fit),
                                           "--named", "florisse_m", "--out",
                                           str(tmp_path / "cmp.nc")])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "truth: farm power" in out and "florisse_m: farm power" in out
    assert (tmp_path / "cmp.nc").is_file()


def test_blockage_factor_scales_the_background():
    ds = template()
    ds["blockage_factor"] = (("case", "x_D"), np.full((ds.sizes["case"], 4), 1.02))
    syn = synthetic_slices(ds, TRUTH)
    on = SliceProblem.from_dataset(syn)
    off = SliceProblem.from_dataset(syn, blockage=False)
    np.testing.assert_allclose(on.background_cn, 1.02 * off.background_cn)
    model = get_model("bastankhah2016", TRUTH)
    far = np.abs(on.y_n) > 1.9 * D  # beside the wake
    r_on = on.residuals(model, param_vector(TRUTH)[None])[0]
    r_off = off.residuals(model, param_vector(TRUTH)[None])[0]
    assert np.abs(r_on).max() < 1e-5  # float32 data
    np.testing.assert_allclose(r_off[:, far], -0.02 / 1.02 * syn["u"].values.reshape(
        r_off.shape)[:, far], rtol=1e-3, atol=1e-6)


def test_calibration_figures_are_written_from_plotting(clean, tmp_path):
    from robustwf.plotting import rmse_by_distance, slice_comparison, validation_figures

    nominal = parameter_set("bastankhah2016", "florisse_m")
    paths = [slice_comparison(clean, {"truth": TRUTH, "nominal": nominal},
                              tmp_path / "slice.png", case="c0", x_D=5.0),
             rmse_by_distance({"truth": {3.0: 0.0, 5.0: 0.0}, "nominal": {3.0: 0.2, 5.0: 0.1}},
                              tmp_path / "rmse.png")]
    result = validate_farm(farm_flow_from_surrogate(TRUTH), {"truth": TRUTH, "nominal": nominal})
    paths += validation_figures(result, tmp_path / "validation")
    assert [p.name for p in paths[2:]] == ["validation_flow.png", "validation_wake_profiles.png",
                                           "validation_power.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", p
