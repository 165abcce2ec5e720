"""A sweep on a Dask cluster that is already up, started as separate commands, loses nothing
when a worker is killed mid-way.

``dask scheduler`` and two ``dask worker`` processes (loopback only, one thread each, no
nanny so that the process killed is the worker itself) are started as a user starts them;
``snake-pin sweep FILE.toml --scheduler tcp://...`` runs 12 runs on them; once the first
rows are in the CSV, the worker processing a run is SIGKILLed. The scheduler reruns its
runs on the other worker: every run must be in the CSV exactly once (the raw file, before
``read_csv`` drops anything) and equal the sequential row bit for bit (wall time aside).
Every process is stopped (SIGTERM, then SIGKILL) even when the test fails.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pandas as pd
import pytest

from snake_control.cli import main
from snake_control.experiments import (
    COLUMNS,
    ExperimentError,
    RunSpec,
    deterministic,
    read_csv,
    read_sweep,
    run_experiments,
)
from snake_control.experiments import executors as executors_module

distributed = pytest.importorskip("distributed")

HOST = "127.0.0.1"  # loopback only
#: 12 runs of 60 s of the paper's scenario over the head gains (about 0.5-1 s each).
REPO = Path(__file__).resolve().parents[1]

SWEEP_TOML = """\
[sweep]
name = "cluster"

[base]
solver.t_final = 60.0
metrics.settle_time = 20.0

[grid]
"controller.heading.k_theta_p,controller.heading.k_theta_d" = [
    20.0, 30.0, 50.0, 70.0, 100.0, 150.0, 200.0, 300.0, 500.0, 700.0, 1000.0, 2000.0,
]
"""
N_RUNS = 12
START_TIMEOUT_S = 45.0  # scheduler file written, workers registered
SWEEP_TIMEOUT_S = 60.0


def _spawn(cmd: list[str], cwd: Path, log: Path) -> subprocess.Popen:
    with open(log, "wb") as fh:  # the child keeps its own descriptor
        return subprocess.Popen(
            cmd,
            cwd=cwd,
            stdin=subprocess.DEVNULL,
            stdout=fh,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # its own process group: stopped as a whole
        )


def _stop(procs: list[subprocess.Popen], grace: float = 5.0) -> None:
    """SIGTERM every process group, wait up to ``grace`` s, then SIGKILL what is left."""
    for p in procs:
        if p.poll() is None:
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
    deadline = time.monotonic() + grace
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
    for p in procs:
        if p.poll() is None:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait(timeout=10)


def _log_tail(path: Path, n: int = 30) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-n:])
    except OSError:
        return "(no log)"


class Cluster:
    """A scheduler and two workers, each its own ``python -m dask ...`` command."""

    def __init__(self, root: Path):
        self.root = root
        self.procs: list[subprocess.Popen] = []
        self.workers: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}
        self.address = ""

    def start(self, n_workers: int = 2) -> None:
        py = [sys.executable, "-m", "dask"]
        sched_file = self.root / "scheduler.json"
        self.logs["scheduler"] = self.root / "scheduler.log"
        sched = _spawn(
            py
            + ["scheduler", "--host", HOST, "--port", "0", "--scheduler-file", str(sched_file)]
            + ["--no-dashboard", "--idle-timeout", "300"],  # a leftover exits on its own
            self.root,
            self.logs["scheduler"],
        )
        self.procs.append(sched)
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            if sched.poll() is not None:
                pytest.fail(f"dask scheduler exited:\n{_log_tail(self.logs['scheduler'])}")
            if time.monotonic() > deadline:
                pytest.fail(f"no scheduler file:\n{_log_tail(self.logs['scheduler'])}")
            try:
                self.address = json.loads(sched_file.read_text())["address"]
                break
            except (OSError, ValueError, KeyError):  # not written yet, or half written
                time.sleep(0.2)
        assert self.address.startswith(f"tcp://{HOST}:"), self.address
        for i in range(n_workers):
            name = f"w{i}"
            self.logs[name] = self.root / f"{name}.log"
            proc = _spawn(
                py
                + ["worker", self.address, "--host", HOST, "--name", name]
                + ["--nthreads", "1", "--nworkers", "1", "--no-nanny", "--no-dashboard"]
                + ["--local-directory", str(self.root / name)]
                + ["--death-timeout", "30", "--lifetime", "300s"],  # leftovers exit
                self.root,
                self.logs[name],
            )
            self.procs.append(proc)
            self.workers[name] = proc

    def stop(self) -> None:
        workers = [p for p in self.procs if p is not self.procs[0]]
        _stop(workers)  # the workers first: then the scheduler has no one to wait for
        _stop(self.procs[:1])

    def logs_text(self) -> str:
        return "\n".join(f"--- {k}\n{_log_tail(v)}" for k, v in self.logs.items())


def _data_rows(path: Path) -> list[list[str]]:
    """The raw rows of the CSV journal (header checked), nothing dropped or merged."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    assert rows and rows[0] == list(COLUMNS)
    return rows[1:]


def _n_rows(path: Path) -> int:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError:
        return 0
    return max(0, len([ln for ln in text.splitlines() if ln.strip()]) - 1)


def _same_runs(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(
        deterministic(a).reset_index(drop=True),
        deterministic(b).reset_index(drop=True),
        check_exact=True,
    )


@pytest.mark.slow
def test_sweep_on_an_external_cluster_survives_a_killed_worker(cluster, tmp_path):
    t_start = time.monotonic()
    toml = tmp_path / "cluster.toml"
    toml.write_text(SWEEP_TOML, encoding="utf-8")
    _, specs = read_sweep(toml)
    assert len(specs) == N_RUNS
    out = tmp_path / "out"
    table_csv = out / "cluster.csv"

    with distributed.Client(cluster.address, timeout=30, set_as_default=False) as observer:
        observer.wait_for_workers(2, timeout=START_TIMEOUT_S)
        names = {a: w["name"] for a, w in observer.scheduler_info()["workers"].items()}
        assert sorted(names.values()) == ["w0", "w1"]
        assert all(a.startswith(f"tcp://{HOST}:") for a in names)

        sweep_log = tmp_path / "sweep.log"
        with open(sweep_log, "wb") as fh:
            sweep = subprocess.Popen(
                [sys.executable, "-m", "snake_control.cli", "sweep", str(toml), "--out", str(out)]
                + ["--scheduler", cluster.address, "--quiet"],
                cwd=tmp_path,
                stdin=subprocess.DEVNULL,
                stdout=fh,
                stderr=subprocess.STDOUT,
            )
        try:
            # Kill the worker that is processing a run once the first rows are written.
            victim = killed_keys = None
            deadline = time.monotonic() + SWEEP_TIMEOUT_S
            while victim is None:
                assert sweep.poll() is None, (
                    f"sweep ended before the kill:\n{sweep_log.read_text()}"
                )
                assert time.monotonic() < deadline, cluster.logs_text()
                if _n_rows(table_csv) >= 1:
                    busy = {a: keys for a, keys in observer.processing().items() if keys}
                    if busy:
                        addr = sorted(busy)[0]
                        victim, killed_keys = names[addr], list(busy[addr])
                        cluster.workers[victim].send_signal(signal.SIGKILL)
                        cluster.workers[victim].wait(timeout=10)
                        rows_at_kill = _n_rows(table_csv)
                        break
                time.sleep(0.05)
            status = sweep.wait(timeout=max(1.0, deadline - time.monotonic()))
        finally:
            if sweep.poll() is None:
                sweep.kill()
                sweep.wait()
        report = sweep_log.read_text(errors="replace")
        assert status == 0, f"sweep exited {status}:\n{report}\n{cluster.logs_text()}"
        assert rows_at_kill < N_RUNS, "the kill came after the sweep had finished"
        assert killed_keys and all(k.startswith("snake-pin-run-") for k in killed_keys)
        # the scheduler saw the worker go; the other one is still up
        survivors = list(observer.scheduler_info()["workers"].values())
        assert [w["name"] for w in survivors] == ["w1" if victim == "w0" else "w0"]
    t_cluster = time.monotonic() - t_start

    # Every run exactly once in the raw journal: nothing lost, nothing written twice.
    raw = _data_rows(table_csv)
    run_ids = [r[0] for r in raw]
    assert sorted(run_ids) == sorted(s.run_id for s in specs), (run_ids, report)
    for key in killed_keys:  # the runs the killed worker held were rerun and written once
        assert run_ids.count(key.removeprefix("snake-pin-run-")) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # read_csv warns if it drops a torn or duplicate row
        table = read_csv(table_csv)
    by_id = table.set_index("run_id", drop=False)
    table = by_id.loc[[s.run_id for s in specs]]
    assert list(table["status"]) == ["ok"] * N_RUNS

    t0 = time.monotonic()
    sequential = run_experiments(specs, progress=False)
    t_sequential = time.monotonic() - t0
    _same_runs(table, sequential)
    print(
        f"cluster sweep (start, {N_RUNS} runs, kill of {victim} after {rows_at_kill} rows): "
        f"{t_cluster:.1f} s; sequential: {t_sequential:.1f} s"
    )


@pytest.mark.slow
def test_run_experiments_on_a_scheduler_address_and_a_client(cluster, tmp_path):
    """The Python API (an address, a Client) and examples/sweep.py --scheduler."""
    specs = [RunSpec(t_final=2.0, settle_time=1.0, k_theta_p=k, k_theta_d=k) for k in (50.0, 500.0)]
    toml = tmp_path / "two.toml"
    toml.write_text(
        '[sweep]\nname = "two"\n[base]\nsolver.t_final = 2.0\nmetrics.settle_time = 1.0\n'
        '[grid]\n"controller.heading.k_theta_p,controller.heading.k_theta_d" = [50.0, 500.0]\n',
        encoding="utf-8",
    )
    with distributed.Client(cluster.address, timeout=30, set_as_default=False) as client:
        client.wait_for_workers(2, timeout=START_TIMEOUT_S)
        by_address = run_experiments(
            specs, executor="dask", scheduler=cluster.address, progress=False
        )
        by_client = run_experiments(specs, executor="dask", client=client, progress=False)
        assert client.status == "running"  # a given client is not closed
        example = subprocess.run(
            [sys.executable, str(REPO / "examples" / "sweep.py"), str(toml), "--out"]
            + [str(tmp_path / "out"), "--scheduler", cluster.address, "--quiet"],
            capture_output=True,
            text=True,
            timeout=SWEEP_TIMEOUT_S,
            cwd=tmp_path,
        )
    assert example.returncode == 0, example.stdout + example.stderr
    sequential = run_experiments(specs, progress=False)
    _same_runs(by_address, sequential)
    _same_runs(by_client, sequential)
    # the CSV is in the order the runs finished
    by_example = read_csv(tmp_path / "out" / "two.csv").set_index("run_id", drop=False)
    _same_runs(by_example.loc[list(sequential["run_id"])], sequential)


def test_scheduler_arguments_are_checked(monkeypatch):
    spec = [RunSpec(t_final=1.0)]
    addr = f"tcp://{HOST}:8786"
    with pytest.raises(ExperimentError, match="only used with executor='dask'"):
        run_experiments(spec, scheduler=addr, progress=False)
    with pytest.raises(ExperimentError, match="not both"):
        run_experiments(spec, executor="dask", scheduler=addr, client=object(), progress=False)
    with pytest.raises(ExperimentError, match="n_workers"):
        run_experiments(spec, executor="dask", scheduler=addr, n_workers=2, progress=False)
    with pytest.raises(ExperimentError, match="address"):
        run_experiments(spec, executor="dask", scheduler="", progress=False)
    # nothing listens on a port of a free socket just closed: a named error, quickly
    import socket

    with socket.socket() as s:
        s.bind((HOST, 0))
        port = s.getsockname()[1]
    monkeypatch.setattr(executors_module, "DASK_CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(ExperimentError, match="cannot connect to the Dask scheduler"):
        run_experiments(spec, executor="dask", scheduler=f"tcp://{HOST}:{port}", progress=False)


def test_cli_scheduler_usage_errors(tmp_path, capsys):
    toml = Path(__file__).resolve().parents[1] / "examples" / "sweeps" / "small.toml"
    base = ["sweep", str(toml), "--out", str(tmp_path)]
    assert main([*base, "--scheduler", "127.0.0.1:8786"]) == 2  # no scheme
    assert main([*base, "--scheduler", f"tcp://{HOST}:8786", "--workers", "2"]) == 2
    assert main([*base, "--scheduler", f"tcp://{HOST}:8786", "--executor", "processes"]) == 2
    err = capsys.readouterr().err
    assert "tcp://127.0.0.1:8786" in err and "--workers" in err and "--executor" in err
