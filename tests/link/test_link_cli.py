"""``robustwf serve``: the real entry point in a subprocess, and argument handling in-process."""

from __future__ import annotations

import argparse
import os
import selectors
import signal
import subprocess
import sys
import time
import types

import numpy as np
import pytest
from link_helpers import WAIT_S, values_2019, wait_until

from robustwf.commands.serve import main, register
from robustwf.conventions import rosco_yaw_offset_from_heading, wind_direction_from_rosco
from robustwf.errors import ConfigError
from robustwf.link import SowfaStandIn, open_record
from robustwf.link.rosco_protocol import ROSCO_MEASUREMENT_FIELDS

N = 3
COLUMN = {name: k for k, name in enumerate(ROSCO_MEASUREMENT_FIELDS)}


def start_serve(*args: str) -> tuple[subprocess.Popen, str]:
    """Start ``python -m robustwf serve ...``; return it and the endpoint it printed."""
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "robustwf",
            "serve",
            "--n-turbines",
            str(N),
            "--bind",
            "tcp://127.0.0.1:0",
            "--log-level",
            "WARNING",
            *args,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    selector = selectors.DefaultSelector()
    selector.register(proc.stdout, selectors.EVENT_READ)
    out = b""
    deadline = time.monotonic() + 30.0
    while b"\n" not in out and time.monotonic() < deadline:
        if selector.select(timeout=0.5):
            chunk = os.read(proc.stdout.fileno(), 4096)
            if not chunk:
                break
            out += chunk
    selector.close()
    line = out.split(b"\n")[0].decode()
    if "listening on " not in line:
        proc.kill()
        proc.wait(WAIT_S)
        raise AssertionError(f"serve did not start: {line!r} {proc.stderr.read()!r}")
    return proc, line.split("listening on ")[1].strip()


def finish(proc: subprocess.Popen) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=20.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate(timeout=WAIT_S)
    return proc.returncode, out.decode(), err.decode()


def test_serve_runs_until_idle_timeout_and_records(tmp_path, rng):
    record = tmp_path / "serve.nc"
    # the first request may wait for this process's stand-in (its compiled code loads when it
    # is made); the idle timeout under test is the one after the last request
    proc, endpoint = start_serve("--idle-timeout", "0.5", "--first-request-timeout", "60",
                                 "--record", str(record))
    try:
        with SowfaStandIn(endpoint, N, timeout_s=WAIT_S) as sowfa:
            for k in range(20):
                reply = sowfa.exchange(20000.0 + 0.5 * k, values_2019(N, rng))
    finally:
        code, out, err = finish(proc)
    assert code == 0, err
    np.testing.assert_allclose(reply, np.tile([270.0, 0.0], (N, 1)))
    assert "idle_timeout: 20 requests, 20 replies, 0 held" in out
    ds = open_record(record)
    assert ds.attrs["complete"] == 1 and ds.sizes["step"] == 20


def test_killed_server_leaves_a_complete_looking_file_marked_incomplete(tmp_path, rng):
    record = tmp_path / "killed.nc"
    proc, endpoint = start_serve(
        "--idle-timeout", "60", "--record", str(record), "--flush-interval", "0.1"
    )
    try:
        with SowfaStandIn(endpoint, N, timeout_s=WAIT_S) as sowfa:
            for k in range(25):
                sowfa.exchange(float(k), values_2019(N, rng))

        def recorded() -> int:
            try:
                return open_record(record).sizes["step"]
            except (OSError, ValueError, KeyError):
                return -1

        assert wait_until(lambda: recorded() == 25)
    finally:
        proc.send_signal(signal.SIGKILL)
        finish(proc)
    ds = open_record(record)
    assert ds.attrs["complete"] == 0
    assert ds.sizes["step"] == 25
    np.testing.assert_allclose(ds.time.values, np.arange(25.0))


def test_sigterm_shuts_down_cleanly(tmp_path):
    record = tmp_path / "term.nc"
    proc, _ = start_serve("--idle-timeout", "60", "--record", str(record))
    proc.send_signal(signal.SIGTERM)
    code, _out, err = finish(proc)
    assert code == 0, err
    ds = open_record(record)
    assert ds.attrs["complete"] == 1 and ds.attrs["end_reason"] == "stopped"


def test_register_adds_serve_with_a_func():
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["serve", "--n-turbines", "2", "--controller", "hold", "--yaw", "5"])
    assert callable(args.func)
    assert args.bind == "tcp://127.0.0.1:1876"
    with pytest.raises(SystemExit):
        parser.parse_args(["serve", "--n-turbines", "2", "--case", "acc2019"])


def test_exposed_bind_without_allow_list_exits_2(capsys):
    code = main(["serve", "--n-turbines", "2", "--bind", "tcp://0.0.0.0:1876"])
    assert code == 2
    assert "allow-list" in capsys.readouterr().err


def test_user_layout_file(tmp_path, capsys):
    layout = tmp_path / "layout.yaml"
    layout.write_text("name: mine\ninputs: [power_W, speed_rad_s]\noutputs: [yaw_compass_deg]\n")
    args = [
        "serve",
        "--n-turbines",
        "2",
        "--bind",
        "tcp://127.0.0.1:0",
        "--idle-timeout",
        "0.1",
        "--log-level",
        "WARNING",
        "--layout",
    ]
    assert main([*args, str(layout)]) == 0
    layout.write_text("name: mine\ninputs: [power_W]\noutputs: [thrust]\n")
    assert main([*args, str(layout)]) == 2
    assert main([*args, str(tmp_path / "none.yaml")]) == 2
    assert "layout" in capsys.readouterr().err


def test_case_gives_turbine_count_and_wind_direction(tmp_path, monkeypatch):
    case = types.SimpleNamespace(farm=types.SimpleNamespace(n_turbines=4), wind_direction=250.0)
    fake = types.ModuleType("robustwf.cases")
    fake.load_case = lambda name: case
    monkeypatch.setitem(sys.modules, "robustwf.cases", fake)
    record = tmp_path / "case.nc"
    code = main(
        [
            "serve",
            "--case",
            "anything",
            "--bind",
            "tcp://127.0.0.1:0",
            "--idle-timeout",
            "0.1",
            "--log-level",
            "WARNING",
            "--record",
            str(record),
        ]
    )
    assert code == 0
    assert open_record(record).attrs["n_turbines"] == 4


def test_2020_layout_needs_a_generator_torque(capsys):
    base = [
        "serve",
        "--n-turbines",
        "2",
        "--layout",
        "2020",
        "--bind",
        "tcp://127.0.0.1:0",
        "--idle-timeout",
        "0.1",
        "--log-level",
        "WARNING",
    ]
    assert main(base) == 2
    assert "generator_torque" in capsys.readouterr().err
    assert main([*base, "--generator-torque", "40000"]) == 0


def test_curve_certificates_and_allow_list_become_security_settings(tmp_path):
    import zmq.auth

    from robustwf.commands.serve import _security

    server_public, server_secret = zmq.auth.create_certificates(tmp_path, "server")
    clients = tmp_path / "clients"
    clients.mkdir()
    zmq.auth.create_certificates(clients, "sowfa_proxy")
    (clients / "sowfa_proxy.key_secret").unlink()
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(
        [
            "serve",
            "--n-turbines",
            "2",
            "--allow",
            "127.0.0.2",
            "--allow",
            "127.0.0.3",
            "--curve-cert",
            server_secret,
            "--curve-clients",
            str(clients),
        ]
    )
    security = _security(args)
    assert security.allow == ("127.0.0.2", "127.0.0.3")
    assert security.uses_curve
    assert security.curve_public_key == zmq.auth.load_certificate(server_public)[0]
    assert len(security.curve_client_keys) == 1
    args.curve_cert = server_public
    with pytest.raises(ConfigError, match="secret"):
        _security(args)


def test_serve_rosco_runs_until_every_turbine_finished(tmp_path, rng):
    from robustwf.link.rosco_standin import RoscoStandIn

    record = tmp_path / "rosco.nc"
    proc, endpoint = start_serve(
        "--protocol", "rosco", "--zmq-ids", "5,6,7", "--controller", "hold", "--yaw", "4",
        "--record", str(record),
    )
    try:
        farm = RoscoStandIn(endpoint, N, turbine_ids=(5, 6, 7), timeout_s=WAIT_S)
        for k in range(3):
            reply = farm.exchange(float(k), np.ones((N, 14)))
        farm.finish(3.0, np.ones((N, 14)))
    finally:
        code, out, err = finish(proc)
    assert code == 0, err
    np.testing.assert_allclose(reply[:, 1], 4.0)
    assert "all_finished: 12 requests, 12 replies" in out
    assert "steps: 4, turbines finished: 3/3" in out
    ds = open_record(record)
    assert ds.attrs["complete"] == 1 and ds.attrs["zmq_ids"] == "5 6 7"


def test_serve_rosco_step_replies_and_heading_offsets_from_the_command_line(tmp_path, rng):
    from robustwf.link.rosco_standin import RoscoStandIn

    proc, endpoint = start_serve(
        "--protocol", "rosco", "--controller", "hold", "--yaw", "4", "--replies", "step",
        "--yaw-reference", "heading",
    )
    try:
        farm = RoscoStandIn(endpoint, N, timeout_s=WAIT_S, concurrent=True)
        values = np.ones((N, 14))
        values[:, COLUMN["nacelle_vane_deg"]] = [1.0, 3.0, -2.0]
        for k in range(3):
            reply = farm.exchange(float(k), values)
        farm.finish(3.0, values)
    finally:
        code, out, err = finish(proc)
    assert code == 0, err
    assert " 0 held" in out  # every call of a step answered with that step's set-points
    # heading-referenced: the offset turns each nacelle to the controller's absolute heading
    # (yaw 4 deg in its 270 deg wind: compass 266) from the reading the turbine sent
    reading = wind_direction_from_rosco(values[:, COLUMN["nacelle_heading_deg"]],
                                        values[:, COLUMN["nacelle_vane_deg"]])
    np.testing.assert_allclose(reply[:, 1], rosco_yaw_offset_from_heading(266.0, reading),
                               atol=1e-5)
    assert not np.allclose(reply[:, 1], 4.0)  # not the plain relative offset


@pytest.mark.parametrize(
    "extra",
    [
        ["--protocol", "rosco", "--layout", "2019"],
        ["--replies", "step"],
        ["--yaw-reference", "heading"],
        ["--zmq-ids", "1,2"],
        ["--protocol", "rosco", "--zmq-ids", "1,1"],
        ["--protocol", "rosco", "--zmq-ids", "1,x"],
        ["--protocol", "rosco", "--lost-after-steps", "0"],
    ],
)
def test_serve_rosco_option_errors_exit_2(extra, capsys):
    base = ["serve", "--n-turbines", "2", "--bind", "tcp://127.0.0.1:0", "--idle-timeout", "0.1"]
    assert main([*base, *extra]) == 2
    assert "error" in capsys.readouterr().err
