"""Issue 19, the link's part: nothing lost and nothing silent on the controller link.

Each test names the defect it reproduces; every one of them failed on the code before the fix.
"""

from __future__ import annotations

import logging
import os
import shutil

import numpy as np
import pytest
import zmq
from link_helpers import WAIT_S, values_2019, wait_until

from robustwf.commands.serve import main
from robustwf.errors import InputError, LinkError
from robustwf.link import LinkServer, Setpoints, open_record
from robustwf.link.controller import GreedyController
from robustwf.link.protocol import RejectReason, encode_request
from robustwf.link.recorder import ExchangeRecord, ExchangeRecorder
from robustwf.link.security import SecurityConfig, endpoint_host, generate_curve_keypair

N = 3


def row(k: int, n: int = N) -> ExchangeRecord:
    return ExchangeRecord(
        wall_time_s=1.7e9 + k,
        time_s=0.5 * k,
        values_tm=np.full((n, 3), float(k)),
        setpoints=Setpoints.uniform(n, yaw_deg=float(k % 5)),
        rejected=0,
        held=False,
        controller_late=False,
        controller_error=False,
        latency_s=1e-4,
        request_bytes=9900,
    )


def request(time_s: float, rng: np.random.Generator) -> bytes:
    return encode_request(time_s, values_2019(N, rng)).encode() + b"\x00"


# ---------------------------------------------------------------- time poisoning (item 3)
def test_time_poisoning_a_second_client_cannot_make_sowfa_go_backwards(serve, standin, rng):
    """Defect: a second client's first request was exempt from the time check; t = 1e38 (or
    any later time) from it made every later SOWFA request ``time_backwards``."""
    server = serve(n_turbines=N)
    sowfa = standin(server.endpoint, N)
    sowfa.exchange(1.0, values_2019(N, rng))
    sowfa.exchange(2.0, values_2019(N, rng))
    context = zmq.Context()
    try:
        for t in (1e38, 500.0):
            intruder = context.socket(zmq.REQ)
            intruder.linger = 0
            intruder.rcvtimeo = int(WAIT_S * 1000)
            intruder.connect(server.endpoint)
            intruder.send(request(t, rng))
            intruder.recv()
            intruder.close(linger=0)
    finally:
        context.term()
    for t in (3.0, 4.0):
        sowfa.exchange(t, values_2019(N, rng))
    stats = server.statistics()
    assert stats.n_rejected == {"time_out_of_range": 1}
    assert stats.n_accepted == 5


def test_absurd_times_are_rejected_and_do_not_become_the_reference(rng):
    server = LinkServer(GreedyController(N), N, bind="tcp://127.0.0.1:0", max_time_jump_s=100.0)
    try:
        for t in (0.0, 1e38, -1e9, 1e5, 1.0):
            server.handle_request([request(t, rng)], session=7)
        server.handle_request([request(50.0, rng)], session=8)
        server.handle_request([request(2.0, rng)], session=7)
    finally:
        server.close()
    stats = server.statistics()
    assert stats.n_rejected == {"time_out_of_range": 3}
    assert stats.n_accepted == 4
    assert RejectReason.TIME_OUT_OF_RANGE.name.lower() == "time_out_of_range"


# ---------------------------------------------------------------- recording (item 4)
def test_recording_refuses_an_existing_file_unless_overwrite_or_append(tmp_path):
    """Defect: an existing recording was overwritten at start-up (a restart after a crash
    destroyed the crash's recording)."""
    path = tmp_path / "rec.nc"
    first = ExchangeRecorder(path, "2019", N)
    for k in range(5):
        first.append(row(k))
    first.close("crash")
    with pytest.raises(InputError, match="record"):
        ExchangeRecorder(path, "2019", N)
    with pytest.raises(InputError, match="record"):
        LinkServer(GreedyController(N), N, bind="tcp://127.0.0.1:0", record=path)
    assert open_record(path).sizes["step"] == 5

    again = ExchangeRecorder(path, "2019", N, mode="append")
    assert open_record(path).attrs["complete"] == 0
    for k in range(5, 8):
        again.append(row(k))
    again.close("idle_timeout")
    ds = open_record(path)
    assert ds.sizes["step"] == 8 and ds.attrs["complete"] == 1
    np.testing.assert_allclose(ds.time.values, 0.5 * np.arange(8))
    np.testing.assert_array_equal(ds.step.values, np.arange(8))

    with pytest.raises(InputError, match="append"):
        ExchangeRecorder(path, "2019", N + 1, mode="append")
    ExchangeRecorder(path, "2019", N, mode="overwrite").close()
    assert open_record(path).sizes["step"] == 0
    assert sorted(os.listdir(tmp_path)) == ["rec.nc"]


@pytest.mark.parametrize("where", ["folder", "proc"])
def test_recording_refuses_unusable_paths_before_serving(tmp_path, where):
    """Defect: a folder or unwritable path served with no recording (and exited 0)."""
    path = tmp_path if where == "folder" else "/proc/robustwf-link-test.nc"
    with pytest.raises(InputError, match="record"):
        ExchangeRecorder(path, "2019", N)


def test_a_second_writer_on_one_file_is_refused(tmp_path):
    """Defect: two servers on one file lost one's exchanges."""
    path = tmp_path / "rec.nc"
    first = ExchangeRecorder(path, "2019", N)
    try:
        for mode in ("overwrite", "append"):
            with pytest.raises(InputError, match="other recorder"):
                ExchangeRecorder(path, "2019", N, mode=mode)
    finally:
        first.close()
    ExchangeRecorder(path, "2019", N, mode="append").close()


def test_recording_appends_in_place_and_keeps_only_unwritten_rows(tmp_path):
    """Defect: the recording was rewritten whole every flush and all rows stayed in memory."""
    path = tmp_path / "rec.nc"
    recorder = ExchangeRecorder(path, "2019", N, flush_interval_s=3600.0)
    inode = os.stat(path).st_ino
    for block in range(5):
        for k in range(block * 2000, (block + 1) * 2000):
            recorder.append(row(k))
        assert recorder.n_pending == 2000
        recorder.flush()
        assert recorder.n_pending == 0 and len(recorder) == (block + 1) * 2000
        assert os.stat(path).st_ino == inode
        assert open_record(path).sizes["step"] == (block + 1) * 2000
    recorder.close()
    ds = open_record(path)
    assert ds.attrs["complete"] == 1 and ds.attrs["n_exchanges"] == 10000
    np.testing.assert_allclose(ds.measured_generator_power_W.values[:, 0], np.arange(10000.0))
    assert recorder.n_write_errors == 0


# ---------------------------------------------------------------- item 8, the link's parts
@pytest.mark.parametrize("value", [float("inf"), float("nan"), 0.0, -1.0])
def test_flush_interval_must_be_finite_and_positive(tmp_path, value):
    """Defect: ``--flush-interval inf`` killed the recorder thread (OverflowError)."""
    with pytest.raises(InputError, match="flush_interval_s"):
        ExchangeRecorder(tmp_path / "rec.nc", "2019", N, flush_interval_s=value)
    assert not (tmp_path / "rec.nc").exists()


@pytest.mark.parametrize("port", ["65536", "70000", "99999999", "-1", "1e3"])
def test_out_of_range_ports_are_refused(port):
    """Defect: ``tcp://127.0.0.1:70000`` bound port 4464 (the port modulo 65536)."""
    with pytest.raises(LinkError, match="port"):
        endpoint_host(f"tcp://127.0.0.1:{port}")
    with pytest.raises(LinkError, match="port"):
        LinkServer(GreedyController(N), N, bind=f"tcp://127.0.0.1:{port}")


@pytest.mark.parametrize("endpoint", ["tcp://127.0.0.1:0", "tcp://127.0.0.1:*", "tcp://[::1]:5"])
def test_valid_ports_still_parse(endpoint):
    assert endpoint_host(endpoint)[0] == "tcp"


def test_refused_handshake_warnings_are_rate_limited(serve, rng, caplog):
    """Defect: every refused handshake logged a warning (a flood of clients floods the log)."""
    public, secret = generate_curve_keypair()
    known = generate_curve_keypair()
    server = serve(
        n_turbines=N,
        security=SecurityConfig(
            curve_secret_key=secret, curve_public_key=public, curve_client_keys=(known[0],)
        ),
    )
    n_clients = 25
    context = zmq.Context()
    caplog.set_level(logging.WARNING)
    clients = []
    try:
        for _ in range(n_clients):
            stranger_public, stranger_secret = generate_curve_keypair()
            client = context.socket(zmq.REQ)
            clients.append(client)
            client.linger = 0
            client.curve_serverkey = public
            client.curve_publickey = stranger_public
            client.curve_secretkey = stranger_secret
            client.connect(server.endpoint)
            client.send(request(1.0, rng))
        assert wait_until(lambda: server.statistics().n_auth_failures >= n_clients)
    finally:
        for client in clients:
            client.close(linger=0)
        context.term()
    warnings = [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert len(warnings) <= 2 * 10


# ---------------------------------------------------------------- the command line
def serve_args(*extra: str) -> list[str]:
    return [
        "serve", "--n-turbines", str(N), "--bind", "tcp://127.0.0.1:0",
        "--idle-timeout", "0.2", "--log-level", "ERROR", *extra,
    ]  # fmt: skip


@pytest.mark.parametrize(
    "extra",
    [
        ("--record", "{tmp}"),
        ("--record", "{tmp}/exists.nc"),
        ("--record", "/proc/robustwf-link-test.nc"),
        ("--record", "{tmp}/x.nc", "--flush-interval", "inf"),
        ("--bind", "tcp://127.0.0.1:70000"),
        ("--append",),
    ],
    ids=["folder", "existing", "unwritable", "flush-inf", "port", "append-alone"],
)
def test_serve_refuses_before_serving_with_one_line(tmp_path, capsys, extra):
    (tmp_path / "exists.nc").write_bytes(b"the crash's recording")
    code = main(serve_args(*(e.format(tmp=tmp_path) for e in extra)))
    err = capsys.readouterr().err
    assert code != 0
    assert err.startswith("robustwf serve: error:") and err.count("\n") == 1, err
    assert (tmp_path / "exists.nc").read_bytes() == b"the crash's recording"


def test_serve_overwrite_and_append(tmp_path, capsys):
    path = tmp_path / "rec.nc"
    path.write_bytes(b"old")
    assert main(serve_args("--record", str(path), "--overwrite")) == 0
    assert open_record(path).attrs["complete"] == 1
    assert main(serve_args("--record", str(path), "--append")) == 0
    assert open_record(path).attrs["end_reason"] == "idle_timeout"
    capsys.readouterr()


@pytest.mark.parametrize("transport", ["ipc", "inproc"])
def test_sessions_over_ipc_and_inproc(tmp_path, transport, rng):
    endpoint = f"ipc://{tmp_path}/link" if transport == "ipc" else "inproc://robustwf-faults"
    server = LinkServer(GreedyController(N), N, bind=endpoint, poll_interval_s=0.01).start()
    try:
        socket = server._context.socket(zmq.REQ)
        socket.linger = 0
        socket.rcvtimeo = int(WAIT_S * 1000)
        socket.connect(endpoint)
        for t in (1.0, 2.0, 1.0):
            socket.send(request(t, rng))
            socket.recv()
        socket.close(linger=0)
    finally:
        server.close()
    stats = server.statistics()
    assert stats.n_accepted == 2 and stats.n_rejected == {"time_backwards": 1}
    assert stats.n_internal_errors == 0


def test_a_stale_lock_of_a_killed_recorder_does_not_block_a_restart(tmp_path):
    path = tmp_path / "rec.nc"
    crashed = ExchangeRecorder(path, "2019", N, flush_interval_s=3600.0)
    crashed.append(row(0))
    crashed.flush()
    os.close(crashed._lock_fd)  # what the kernel does when the process dies
    assert (tmp_path / "rec.nc.lock").exists()
    restarted = ExchangeRecorder(path, "2019", N, mode="append")
    restarted.append(row(1))
    restarted.close()
    ds = open_record(path)
    assert ds.sizes["step"] == 2 and ds.attrs["complete"] == 1


def test_rosco_a_turbine_sending_an_absurd_time_is_refused_and_not_poisoned(rng):
    """Defect (ROSCO wire): t = 1e38 became the turbine's clock; all its later calls were
    rejected."""
    from robustwf.link.rosco_server import RoscoServer
    from robustwf.link.rosco_standin import RoscoTurbineClient

    server = RoscoServer(
        GreedyController(N), N, bind="tcp://127.0.0.1:0", poll_interval_s=0.01, budget_s=5.0
    ).start()
    values = np.zeros(14)
    values[1] = 2e6
    try:
        client = RoscoTurbineClient(server.endpoint, 2, timeout_s=WAIT_S)
        client.call(0, 0.0, values)
        client.call(1, 1e38, values)
        client.call(1, 1.0, values)
        client.call(1, 2.0, values)
    finally:
        server.close()
    stats = server.statistics()
    assert stats.n_rejected == {"time_out_of_range": 1}
    assert stats.n_accepted == 3


def test_failing_writes_keep_memory_bounded_and_say_what_was_dropped(tmp_path, caplog):
    folder = tmp_path / "gone"
    folder.mkdir()
    recorder = ExchangeRecorder(folder / "x.nc", "2019", N, flush_interval_s=3600.0, max_pending=8)
    shutil.rmtree(folder)
    for k in range(30):
        recorder.append(row(k))
        assert recorder.n_pending <= 8
    recorder.flush()
    recorder.close()
    assert recorder.n_dropped == 30 - recorder.n_pending > 0
    assert "dropped the" in caplog.text
