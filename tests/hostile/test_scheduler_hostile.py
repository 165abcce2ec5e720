"""Hostile ``--scheduler`` addresses and a lost scheduler (issue 22, items 8 and Low).

Servers that are not Dask schedulers listen on 127.0.0.1 only, in threads of this test
process: one that accepts and says nothing, one that sends random bytes, one that sends
0xff bytes (a header claiming 2**64 - 1 bytes), and an HTTP server. One subprocess
(``timeout=120``: a hang fails the test instead of holding it) runs ``snake-pin sweep
--scheduler ADDRESS`` for each, and for bogus schemes, with the connect bound lowered to
2 s, file descriptor 2 redirected to one file per case. Each must exit 1 with its last
stderr line the one-line message, and no traceback.
"""

from __future__ import annotations

import http.server
import json
import logging
import os
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

pytest.importorskip("distributed")

REPO = Path(__file__).resolve().parents[2]
SMALL = REPO / "examples" / "sweeps" / "small.toml"

#: Runs ``main`` per case with fd 2 sent to OUT/<case>.err; prints {case: exit status}.
DRIVER = """\
import json, os, sys
import snake_control.experiments.executors as executors
from snake_control.cli import main
executors.DASK_CONNECT_TIMEOUT_S = 2.0
out, toml, cases = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
status = {}
for name, address in cases.items():
    sys.stderr.flush()
    saved = os.dup(2)
    fd = os.open(os.path.join(out, name + ".err"), os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    os.dup2(fd, 2)
    try:
        argv = ["sweep", toml, "--out", os.path.join(out, name), "--quiet"]
        status[name] = main([*argv, "--scheduler", address])
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(fd)
print(json.dumps(status), flush=True)
os._exit(0)  # not the point here: an interpreter exit held by a half-made Client
"""


def _serve(kind: str) -> tuple[str, object]:
    """Start a server thread on 127.0.0.1; (its tcp:// address, what stops it)."""
    if kind == "http":
        server = http.server.ThreadingHTTPServer(
            ("127.0.0.1", 0), http.server.BaseHTTPRequestHandler
        )
        server.RequestHandlerClass.log_message = lambda *a, **k: None  # type: ignore[method-assign]
        threading.Thread(target=server.serve_forever, daemon=True).start()
        return f"tcp://127.0.0.1:{server.server_address[1]}", server.shutdown
    listener = socket.create_server(("127.0.0.1", 0))
    conns: list[socket.socket] = []

    def accept() -> None:
        while True:
            try:
                conn, _ = listener.accept()
            except OSError:  # closed
                return
            conns.append(conn)
            payload = {"silent": b"", "random": os.urandom(4096), "ones": b"\xff" * 4096}[kind]
            try:
                conn.sendall(payload)
            except OSError:
                pass

    threading.Thread(target=accept, daemon=True).start()

    def stop() -> None:
        listener.close()
        for conn in conns:
            conn.close()

    return f"tcp://127.0.0.1:{listener.getsockname()[1]}", stop


SERVERS = ("silent", "random", "ones", "http")
SCHEMES = {
    "bogus": "bogus://127.0.0.1:8786",
    "ucx": "ucx://127.0.0.1:8786",
    "tls": "tls://127.0.0.1:8786",
}


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    out = tmp_path_factory.mktemp("scheduler_hostile")
    cases, stops = dict(SCHEMES), []
    for kind in SERVERS:
        cases[kind], stop = _serve(kind)
        stops.append(stop)
    path = os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    env = {**os.environ, "PYTHONPATH": path}
    try:
        proc = subprocess.run(
            [sys.executable, "-c", DRIVER, str(out), str(SMALL), json.dumps(cases)],
            capture_output=True,
            text=True,
            timeout=120,
            cwd=out,
            env=env,
        )
    except subprocess.TimeoutExpired:
        pytest.fail("snake-pin sweep --scheduler hung on a hostile address (120 s)")
    finally:
        for stop in stops:
            stop()
    assert proc.returncode == 0, proc.stderr[-3000:]
    status = json.loads(proc.stdout.strip().splitlines()[-1])
    errs = {name: (out / f"{name}.err").read_text(errors="replace") for name in cases}
    return cases, status, errs


EXPECTED = {
    "silent": ("not a Dask scheduler at {address}", "did not answer Dask's handshake within 2 s"),
    "random": ("not a Dask scheduler at {address}", "Dask's protocol"),
    "ones": ("not a Dask scheduler at {address}", "Dask's protocol"),
    "http": ("not a Dask scheduler at {address}",),
    "bogus": ("cannot use the scheduler address {address}", "unknown address scheme 'bogus'"),
    "ucx": ("cannot use the scheduler address {address}",),
    "tls": ("cannot use the scheduler address {address}", "TLS", "client certificates"),
}


@pytest.mark.parametrize("case", list(EXPECTED))
def test_hostile_scheduler_address_fails_in_one_line(outcomes, case):
    cases, status, errs = outcomes
    err = errs[case]
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert status[case] == 1, err
    assert lines, "nothing on stderr"
    last = lines[-1]
    assert last.startswith("snake-pin: error: "), err
    for fragment in EXPECTED[case]:
        assert fragment.format(address=cases[case]) in last, err
    assert "Traceback" not in err and "out of memory" not in err, err
    assert len(lines) == 1, err


def test_distributed_logs_are_summarised_in_one_warning(capfd, caplog):
    """Within summarised_logs, distributed's own handlers print nothing (not its ERROR
    tracebacks of a lost scheduler); one warning counts what was kept, after."""
    import distributed  # noqa: F401  (sets up its loggers and their stderr handlers)

    from snake_control.experiments.executors import summarised_logs

    client_log = logging.getLogger("distributed.client")
    handlers = list(client_log.handlers)
    capfd.readouterr()
    with caplog.at_level(logging.WARNING, logger="snake_control.experiments"):
        with summarised_logs():
            try:
                raise ConnectionRefusedError(111, "Connection refused")
            except OSError:
                client_log.exception("")  # as distributed's log_errors does
            logging.getLogger("distributed.core").error("Lost connection to tcp://x")
            logging.getLogger("distributed.core").info("not kept: below WARNING")
    assert capfd.readouterr().err == ""
    assert client_log.handlers == handlers  # restored
    notes = [r for r in caplog.records if r.name == "snake_control.experiments"]
    assert len(notes) == 1
    message = notes[0].getMessage()
    assert "2 warning(s) or error(s)" in message and "ConnectionRefusedError" in message
    assert "\n" not in message


LOST_TOML = """\
[sweep]
name = "lost"
[base]
solver.t_final = 10.0
metrics.settle_time = 5.0
[grid]
"controller.heading.k_theta_p,controller.heading.k_theta_d" = [
    20.0, 30.0, 50.0, 70.0, 100.0, 150.0, 200.0, 300.0, 500.0, 700.0,
]
"""


def _start(cmd: list[str], log: Path) -> subprocess.Popen:
    with open(log, "wb") as fh:
        return subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)


def _wait_for(check, timeout: float, what: str) -> None:
    import time

    deadline = time.monotonic() + timeout
    while not check():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.2)


@pytest.mark.slow
def test_lost_scheduler_keeps_the_rows_and_prints_one_summary_and_the_error(tmp_path):
    """The scheduler is SIGKILLed after the first row: the sweep exits 1, its last stderr
    line is the error, the only other one the summary of distributed's logs (before: about
    36 lines of tracebacks), and the rows finished are in the CSV."""
    py = [sys.executable, "-m", "dask"]
    sched_file = tmp_path / "scheduler.json"
    sched = _start(
        [*py, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"]
        + ["--scheduler-file", str(sched_file), "--idle-timeout", "300"],
        tmp_path / "scheduler.log",
    )
    procs = [sched]
    try:
        _wait_for(sched_file.exists, 60, "the scheduler file")
        _wait_for(lambda: "address" in sched_file.read_text(), 10, "the address")
        address = json.loads(sched_file.read_text())["address"]
        procs.append(
            _start(
                [*py, "worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-nanny"]
                + ["--no-dashboard", "--death-timeout", "30", "--lifetime", "300s"],
                tmp_path / "worker.log",
            )
        )
        (tmp_path / "lost.toml").write_text(LOST_TOML)
        csv = tmp_path / "out" / "lost.csv"
        sweep = subprocess.Popen(
            [sys.executable, "-m", "snake_control.cli", "sweep", str(tmp_path / "lost.toml")]
            + ["--out", str(tmp_path / "out"), "--scheduler", address, "--quiet"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={
                **os.environ,
                "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
            },
        )
        procs.append(sweep)
        _wait_for(lambda: csv.exists() and len(csv.read_text().splitlines()) >= 2, 240, "a row")
        sched.kill()
        _, err = sweep.communicate(timeout=120)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=30)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert sweep.returncode == 1, err
    assert lines[-1].startswith("snake-pin: error: "), err
    assert "saved in the table" in lines[-1], err
    assert "Traceback" not in err and len(lines) <= 2, err
    assert len(csv.read_text().splitlines()) >= 2


def test_a_temporary_local_cluster_listens_on_loopback_only():
    """executor="dask" without an address: the LocalCluster's scheduler and workers bind to
    127.0.0.1, not to every interface (README, Security)."""
    pytest.importorskip("distributed")
    from snake_control.experiments.executors import _dask_client

    client, closers = _dask_client(None, None, 1)
    try:
        info = client.scheduler_info()
        addresses = [client.scheduler.address, *info["workers"]]
        assert len(addresses) == 2
        assert all(a.startswith("tcp://127.0.0.1:") for a in addresses), addresses
    finally:
        for c in reversed(closers):
            c.close()
