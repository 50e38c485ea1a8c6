"""The ``robustwf estimate`` subcommand (tested through its own parser; the lead wires it into
robustwf.cli.COMMANDS)."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from robustwf.commands import estimate as estimate_command
from robustwf.errors import InputError
from robustwf.estimation import synthetic_series
from robustwf.estimation.base import PowerModel

KEYS = ("wind_speed_m_s", "turbulence_intensity", "wind_direction_deg", "wind_speed_m_s_std",
        "turbulence_intensity_std", "wind_direction_deg_std")


def _run(argv, capsys):
    parser = argparse.ArgumentParser(prog="robustwf")
    estimate_command.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["estimate", *argv])
    code = args.func(args)
    return code, capsys.readouterr().out


def _csv(values):
    return ",".join(f"{v:.6f}" for v in values)


@pytest.mark.parametrize("name", ["batch", "ukf"])
def test_one_sample_json(case, capsys, name):
    truth = np.array([8.2, 0.07, 270.0])
    powers = PowerModel(case).powers(truth[None], np.zeros(9))[0]
    code, out = _run(["--case", "acc2019", "--powers", _csv(powers), "--yaw", "0",
                      "--wind-directions", _csv(np.full(9, 270.0)), "--estimator", name,
                      "--json"], capsys)
    assert code == 0
    payload = json.loads(out)
    for key in KEYS:
        assert isinstance(payload[key], float), key
    assert payload["estimator"] == name
    # one filter update from the case's prior (8 +- 1 m/s) is a statistical linearisation over
    # the prior's spread, not a fit: it lands near, not on, the truth
    assert payload["wind_speed_m_s"] == pytest.approx(8.2, abs=0.05 if name == "batch" else 0.15)
    assert payload["wind_speed_m_s_std"] < 0.5
    assert payload["wind_direction_deg_std"] == pytest.approx(2.0, abs=0.5)


def test_series_netcdf_and_csv(case, capsys, tmp_path):
    ds = synthetic_series(case, np.arange(0.0, 200.0, 0.5), 8.4, 0.08, 270.0, 0.0,
                          rng=np.random.default_rng(3), power_std_W=5.0e4)
    keep = ["power", "yaw", "wind_direction"]
    nc, csv = tmp_path / "m.nc", tmp_path / "m.csv"
    ds[keep].to_netcdf(nc)
    ds[keep].to_dataframe().to_csv(csv)
    results = []
    for path in (nc, csv):
        code, out = _run(["--series", str(path), "--json"], capsys)
        assert code == 0
        results.append(json.loads(out))
    assert results[0]["wind_speed_m_s"] == pytest.approx(results[1]["wind_speed_m_s"], rel=1e-9)
    assert results[0]["wind_speed_m_s"] == pytest.approx(8.4, abs=0.03)
    assert results[0]["diagnostics"]["n_samples"] == 400
    history = tmp_path / "h.nc"
    code, out = _run(["--series", str(nc), "--estimator", "ukf", "--power-std", "5e4",
                      "--history", str(history)], capsys)
    assert code == 0 and "wind speed" in out
    import xarray as xr

    with xr.open_dataset(history) as h:
        assert h.sizes["time"] == 400 and h["wind_speed"].attrs["units"] == "m/s"


def test_window_samples_option(case, capsys, tmp_path):
    ds = synthetic_series(case, np.arange(0.0, 100.0, 0.5), 8.0, 0.06, 270.0, 0.0,
                          rng=np.random.default_rng(4))
    path = tmp_path / "m.nc"
    ds[["power", "yaw"]].to_netcdf(path)
    _, out = _run(["--series", str(path), "--window-samples", "50", "--json"], capsys)
    assert json.loads(out)["diagnostics"]["n_samples"] == 50


@pytest.mark.parametrize("argv, field", [
    (["--powers", "1,2,3", "--yaw", "0"], "--powers"),
    (["--yaw", "0"], "--powers"),
    (["--powers", ",".join(["1e6"] * 9), "--yaw", "0,0"], "--yaw"),
    (["--powers", ",".join(["1e6"] * 9), "--estimator", "ukf", "--window-s", "10"],
     "--window-s/--window-samples"),
])
def test_bad_arguments_raise_input_error(capsys, argv, field):
    with pytest.raises(InputError) as info:
        _run(argv, capsys)
    assert info.value.field == field


def test_series_file_errors(tmp_path, capsys):
    from robustwf.errors import DataError

    bad = tmp_path / "m.txt"
    bad.write_text("x")
    with pytest.raises(DataError):
        _run(["--series", str(bad)], capsys)
    csv = tmp_path / "m.csv"
    csv.write_text("time,power\n0,1\n")
    with pytest.raises(DataError):
        _run(["--series", str(csv)], capsys)


@pytest.mark.parametrize("name", ["batch", "ukf"])
@pytest.mark.parametrize("value", ["nan", "0", "-5e5"])
def test_no_usable_powers_is_an_error_not_a_certain_prior(capsys, name, value):
    """Issue 19: all-NaN powers gave "8.0000 +- 0.0000 m/s" and exit 0."""
    from robustwf.cli import main

    code = main(["estimate", "--estimator", name, "--powers", ",".join([value] * 9)])
    captured = capsys.readouterr()
    assert code == 2 and captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("robustwf estimate: error: measurements:")


def test_no_direction_readings_is_an_error(capsys):
    with pytest.raises(InputError) as info:
        _run(["--estimator", "wind-direction", "--wind-directions", ",".join(["nan"] * 9)],
             capsys)
    assert info.value.field == "measurements"


def test_an_estimate_at_a_bound_exits_3_with_a_warning(capsys):
    code, out = _run(["--powers", ",".join(["1e8"] * 9), "--json"], capsys)
    assert code == 3
    payload = json.loads(out)
    assert payload["status"] == "at-bound" and "bound" in payload["reason"]
