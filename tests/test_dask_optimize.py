"""``snake-pin optimize --scheduler tcp://...`` on a Dask cluster that is already up,
interrupted by Ctrl-C, killed, and one of its workers killed, ends with the table and the
best gait of one uninterrupted search on one machine.

The cluster is the one of ``test_dask_cluster`` (``dask scheduler`` and two ``dask worker``
processes on loopback, one thread each, no nanny). The search (24 evaluations: 6
generations of 4, 60 s runs) is run as a user runs it, by the command line in separate
processes:

1. on one machine (``--workers 2``, the README's command): the reference;
2. on the cluster, sent SIGINT once its table has a generation and the next generation
   is part done (some runs journalled, the others on the workers): it exits 130;
3. the same command again (it resumes), SIGKILLed likewise once its table has grown by a
   generation (nothing of it runs its ``finally``; the journal's lock file stays);
4. the same command again, one worker SIGKILLed while it holds a run of the search (the
   scheduler reruns it on the other worker): it finishes, exit status 0.

The fast tests at the end: the scheduler options' usage errors, and an address that does
not answer named in one line before the run folder is made.

The final ``optimize.csv`` must equal the reference row by row (the runs are deterministic:
every number to 1e-12 relative, every text exactly, the wall time aside), its journal
must hold each run once, and ``best_gait.json`` must name the same gait. Every process is
stopped (SIGTERM, then SIGKILL) even when the test fails.
"""

from __future__ import annotations

import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_dask_cluster import START_TIMEOUT_S, Cluster, _log_tail, _stop

distributed = pytest.importorskip("distributed")
pytest.importorskip("cma")

#: The search: 6 generations of 4 gaits in a small box (60 s runs of about 0.4 s each).
SEARCH = [
    "--budget", "24", "--popsize", "4", "--seed", "3", "--t-final", "60",
    "--bounds", "alpha_deg=10:40", "--bounds", "omega=1:3", "--bounds", "delta_deg=30:150",
    "--quiet",
]  # fmt: skip
BUDGET, POPSIZE = 24, 4
RUN_TIMEOUT_S = 120.0  # one whole search, process start included
STOP_TIMEOUT_S = 30.0  # from SIGINT to the exit
#: The numbers of a row: deterministic functions of its gait, so equal up to round-off.
RTOL, ATOL = 1e-12, 1e-15


def _optimize(out: Path, log: Path, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "snake_control.cli", "optimize", "--out", str(out)]
    with open(log, "ab") as fh:  # the child keeps its own descriptor
        return subprocess.Popen(
            [*cmd, *SEARCH, *extra],
            cwd=out.parent,
            stdin=subprocess.DEVNULL,
            stdout=fh,
            stderr=subprocess.STDOUT,
        )


def _rows(path: Path) -> int:
    """Data rows of a CSV file written so far (0 if there is none yet)."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            return max(0, sum(1 for _ in csv.reader(fh)) - 1)
    except OSError:
        return 0


def _mid_generation(table: Path, journal: Path, rows_before: int) -> bool:
    """The table has grown past ``rows_before`` (and has a generation) and the journal
    holds part of the next generation: some of its runs done, the others in flight."""
    n_table, n_journal = _rows(table), _rows(journal)
    return n_table >= max(POPSIZE, rows_before + 1) and n_journal % POPSIZE != 0


def _wait_for(proc: subprocess.Popen, done, what: str, log: Path, timeout: float) -> None:
    """Poll ``done()`` every 20 ms while ``proc`` runs; fail if it ends first or times out."""
    deadline = time.monotonic() + timeout
    while not done():
        assert proc.poll() is None, f"optimize ended before {what}:\n{_log_tail(log)}"
        assert time.monotonic() < deadline, f"no {what} in {timeout} s:\n{_log_tail(log)}"
        time.sleep(0.02)


def _same_table(got: pd.DataFrame, ref: pd.DataFrame) -> float:
    """Row by row: texts and flags exactly, numbers to RTOL (missing where missing); the
    largest relative difference of a number."""
    got, ref = got.drop(columns=["wall_time_s"]), ref.drop(columns=["wall_time_s"])
    assert list(got.columns) == list(ref.columns)
    assert len(got) == len(ref) == BUDGET
    worst = 0.0
    for col in ref.columns:
        a, b = got[col], ref[col]
        if pd.api.types.is_numeric_dtype(b) and not pd.api.types.is_bool_dtype(b):
            x, y = a.to_numpy(float), b.to_numpy(float)
            np.testing.assert_allclose(x, y, rtol=RTOL, atol=ATOL, err_msg=col)
            nonzero = np.isfinite(y) & (y != 0)
            if nonzero.any():
                worst = max(worst, float(np.max(np.abs(x - y)[nonzero] / np.abs(y[nonzero]))))
        else:
            assert a.isna().tolist() == b.isna().tolist(), col
            assert a.dropna().tolist() == b.dropna().tolist(), col
    return worst


class _Interrupted:
    """The cluster search of the test, run and interrupted step by step (see the module
    docstring); what each step saw is kept for the report."""

    def __init__(self, cluster: Cluster, observer, root: Path):
        self.cluster, self.observer = cluster, observer
        self.out, self.log = root / "cluster", root / "optimize.log"
        self.table, self.journal = self.out / "optimize.csv", self.out / "optimize.runs.csv"
        self.procs: list[subprocess.Popen] = []
        self.seen: dict = {}

    def start(self) -> subprocess.Popen:
        proc = _optimize(self.out, self.log, "--scheduler", self.cluster.address)
        self.procs.append(proc)
        return proc

    def wait_mid_generation(self, proc: subprocess.Popen, rows_before: int, what: str) -> None:
        _wait_for(proc, lambda: _mid_generation(self.table, self.journal, rows_before),
                  "a generation and part of the next", self.log, RUN_TIMEOUT_S)  # fmt: skip
        self.seen[f"{what} at table/journal rows"] = (_rows(self.table), _rows(self.journal))

    def sigint(self) -> int:
        """Ctrl-C once a generation is in the table and the next one is part done."""
        proc = self.start()
        self.wait_mid_generation(proc, 0, "SIGINT")
        proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        assert proc.wait(timeout=STOP_TIMEOUT_S) == 130, _log_tail(self.log)
        self.seen["SIGINT to exit [s]"] = round(time.monotonic() - t0, 2)
        return _rows(self.table)

    def sigkill(self, rows_before: int) -> int:
        """Resumed, then SIGKILLed once the table has grown by a generation."""
        proc = self.start()
        self.wait_mid_generation(proc, rows_before, "SIGKILL")
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=STOP_TIMEOUT_S) == -signal.SIGKILL
        # what a kill leaves: the journal's lock file (the OS released the lock)
        assert (self.out / "optimize.runs.csv.lock").exists()
        return _rows(self.table)

    def kill_a_worker(self) -> list[str]:
        """Resumed again; the worker running one of its runs SIGKILLed; it finishes (0)."""
        proc = self.start()
        busy: dict = {}

        def a_run_in_progress() -> bool:
            busy.update({a: k for a, k in self.observer.processing().items() if k})
            return bool(busy)

        names = {a: w["name"] for a, w in self.observer.scheduler_info()["workers"].items()}
        _wait_for(proc, a_run_in_progress, "a run on a worker", self.log, RUN_TIMEOUT_S)
        address = sorted(busy)[0]
        victim = self.cluster.workers[names[address]]
        victim.send_signal(signal.SIGKILL)
        victim.wait(timeout=10)
        self.seen["worker killed, table rows"] = _rows(self.table)
        assert proc.wait(timeout=RUN_TIMEOUT_S) == 0, _log_tail(self.log)
        survivors = [w["name"] for w in self.observer.scheduler_info()["workers"].values()]
        assert survivors == [n for n in sorted(names.values()) if n != names[address]]
        return list(busy[address])


def _check_best(out: Path, ref_dir: Path) -> None:
    best, best_ref = (json.loads((d / "best_gait.json").read_text()) for d in (out, ref_dir))
    assert best["run_id"] == best_ref["run_id"]
    assert best["n_evaluations"] == best_ref["n_evaluations"] == BUDGET
    assert sorted(best["gait"]) == ["alpha", "delta", "omega"]
    for key, value in best_ref["gait"].items():
        np.testing.assert_allclose(best["gait"][key], value, rtol=RTOL, atol=0, err_msg=key)
    np.testing.assert_allclose(best["best_value"], best_ref["best_value"], rtol=RTOL, atol=0)


@pytest.mark.slow
def test_optimize_on_a_cluster_resumes_after_interrupts(cluster, tmp_path):
    t0 = time.monotonic()
    ref_dir = tmp_path / "one-machine"
    ref = _optimize(ref_dir, tmp_path / "reference.log", "--workers", "2")  # the README's
    try:
        assert ref.wait(timeout=RUN_TIMEOUT_S) == 0, _log_tail(tmp_path / "reference.log")
    finally:
        _stop([ref])
    t_ref = time.monotonic() - t0

    with distributed.Client(cluster.address, timeout=30, set_as_default=False) as observer:
        observer.wait_for_workers(2, timeout=START_TIMEOUT_S)
        search = _Interrupted(cluster, observer, tmp_path)
        try:
            after_sigint = search.sigint()
            assert POPSIZE <= after_sigint < BUDGET
            after_sigkill = search.sigkill(after_sigint)
            assert after_sigint < after_sigkill < BUDGET
            killed_keys = search.kill_a_worker()
        finally:
            _stop(search.procs)
    t_cluster = time.monotonic() - t0 - t_ref
    report = search.log.read_text(errors="replace")
    assert "Traceback" not in report, report
    assert report.count("snake-pin: interrupted") == 1, report
    assert search.seen["worker killed, table rows"] < BUDGET and killed_keys
    assert all(k.startswith("snake-pin-run-") for k in killed_keys)

    # The table and the best gait of the uninterrupted search, row by row.
    got = pd.read_csv(search.table)
    worst = _same_table(got, pd.read_csv(ref_dir / "optimize.csv"))
    _check_best(search.out, ref_dir)
    # The journal: every evaluated run exactly once (raw rows, nothing dropped), none lost.
    with open(search.journal, newline="", encoding="utf-8") as fh:
        run_ids = [r[0] for r in list(csv.reader(fh))[1:]]
    assert sorted(run_ids) == sorted(got["run_id"])
    assert len(set(run_ids)) == len(run_ids) == BUDGET
    for key in killed_keys:
        assert run_ids.count(key.removeprefix("snake-pin-run-")) == 1
    print(
        f"one machine: {t_ref:.1f} s; cluster, three commands: {t_cluster:.1f} s; "
        f"{search.seen}; the killed worker held {killed_keys}; largest relative difference "
        f"from the one-machine table {worst:.3g}"
    )


# ---------------------------------------------------------------------------- fast checks


def _closed_port() -> int:
    """A loopback port nothing listens on (a free socket's, just closed)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    ("bad", "said"),
    [
        (["--scheduler", "127.0.0.1:8786"], "tcp://127.0.0.1:8786"),  # no scheme
        (["--scheduler", "tcp://127.0.0.1:8786", "--workers", "2"], "cluster's workers run"),
        (["--scheduler", "tcp://127.0.0.1:8786", "--executor", "processes"], "--executor"),
        (["--scheduler", "tcp://127.0.0.1:8786", "--executor", "sequential"], "--executor"),
    ],
)
def test_cli_scheduler_usage_errors(tmp_path, capsys, bad, said):
    from snake_control.cli import main

    out = tmp_path / "run"
    assert main(["optimize", "--out", str(out), *bad]) == 2
    err = capsys.readouterr().err
    assert said in err and "Traceback" not in err
    assert not out.exists()


def test_unreachable_scheduler_is_named_before_anything_is_written(tmp_path, capsys, monkeypatch):
    """A scheduler that does not answer: one line naming it, exit 1, within the connect
    timeout, and no run folder made (nor, with --overwrite, a previous search deleted)."""
    from snake_control.cli import main
    from snake_control.experiments import executors

    monkeypatch.setattr(executors, "DASK_CONNECT_TIMEOUT_S", 1.0)
    address = f"tcp://127.0.0.1:{_closed_port()}"
    out = tmp_path / "run"
    args = ["optimize", "--out", str(out), "--budget", "2", "--popsize", "2", "--t-final", "1"]
    args += ["--bounds", "alpha=0.2:0.6", "--quiet"]
    assert main([*args, "--scheduler", address]) == 1
    err = capsys.readouterr().err
    assert f"cannot connect to the Dask scheduler at {address}" in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()
    assert main(args) == 0  # a previous search in the folder, on this machine
    before = (out / "optimize.csv").read_bytes()
    assert main([*args, "--overwrite", "--scheduler", address]) == 1
    assert (out / "optimize.csv").read_bytes() == before
