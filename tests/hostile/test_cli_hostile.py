"""Hostile inputs to ``snake-pin`` (issue 13): each fails at once with one line.

Each must exit 1 or 2 with ONE line ``snake-pin: error: ...`` on stderr, nothing on
stdout and nothing written. The default set runs every case in this process through
``main(argv)`` (the same code, minus the interpreter start, which dominated: 20 starts were
28 s); the slow set runs each as the shell does, in a subprocess with ``timeout=60``, where
a hang or a MemoryError would time out or print a traceback.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from test_cli import main_in

import snake_pin
from snake_control.cli.common import MAX_FRAMES, MAX_LINKS, MAX_SAMPLES, MAX_URDF_BYTES

REPO = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "snake_control.cli"]

SIM = ["simulate", "--design", "paper", "--no-progress", "--out", "{out}/never"]
DESIGN = ["--link-length", 0.1, "--link-mass", 0.3, "--link-inertia", 0.001]

CASES = {
    # name: (argv, exit status, fragments of the message)
    "t_final_1e12": (SIM + ["--t-final", "1e12"], 2, ("--t-final", "(0, 1e+06] [s]")),
    "t_final_1e308": (SIM + ["--t-final", "1e308"], 2, ("--t-final", "(0, 1e+06] [s]")),
    "samples_1e7": (
        SIM + ["--t-final", "1e6", "--dt-sample", "0.01"],
        2,
        ("samples", "10,000,000"),
    ),
    "t_final_nan": (SIM + ["--t-final", "nan"], 2, ("--t-final",)),
    # it used to start and stall at t = 0; beyond snake_control.gaits.MAX_ALPHA now
    "alpha_1e300": (SIM + ["--alpha", "1e300"], 2, ("--alpha", "1000")),
    "dt_sample_tiny": (SIM + ["--dt-sample", "1e-300"], 2, ("--dt-sample", "samples")),
    "rtol_1e-300": (SIM + ["--rtol", "1e-300"], 2, ("--rtol", "[1e-13, 1]")),
    "atol_1e-300": (SIM + ["--atol", "1e-300"], 2, ("--atol", "[1e-20, 1]")),
    "show_speed_1e-9": (["show", "{files}/paper.npz", "--speed", "1e-9"], 2, ("--speed", "frames")),
    "show_speed_nan": (["show", "{files}/paper.npz", "--speed", "nan"], 2, ("--speed",)),
    "show_fps_1e6": (["show", "{files}/paper.npz", "--fps", "1000000"], 2, ("--fps", "240")),
    "show_fps_1e6_html": (
        ["show", "{files}/paper.npz", "--fps", "1000000", "--html", "{out}/r.html"],
        2,
        ("--fps", "240"),
    ),
    "show_wait_1e308": (["show", "{files}/paper.npz", "--wait", "1e308"], 2, ("--wait",)),
    "n_links_1e9": (["urdf", "--n-links", "1000000000", *DESIGN], 2, ("--n-links", "1,000")),
    "per_link_list_too_long": (
        ["urdf", "--link-length", ",".join(["0.1"] * (MAX_LINKS + 1)), *DESIGN[2:]],
        2,
        ("--link-length", "at most 1,000"),
    ),
    "info_dev_zero": (["info", "/dev/zero"], 1, ("/dev/zero", "not a regular file")),
    "info_folder": (["info", "{files}"], 1, ("not a regular file",)),
    "info_huge_urdf": (["info", "{files}/huge.urdf"], 1, ("huge.urdf", "10,000,000 bytes")),
    "simulate_huge_urdf": (
        ["simulate", "--urdf", "{files}/huge.urdf", "--out", "{out}/never"],
        1,
        ("huge.urdf", "bytes"),
    ),
    "show_urdf_dev_zero": (
        ["show", "{files}/paper.npz", "--urdf", "/dev/zero", "--html", "{out}/r.html"],
        1,
        ("/dev/zero", "not a regular file"),
    ),
}


def test_the_limits_are_what_the_help_says():
    assert (MAX_SAMPLES, MAX_LINKS, MAX_URDF_BYTES) == (10_000_000, 1_000, 10_000_000)
    assert MAX_FRAMES == snake_pin.viz.MAX_FRAMES == 100_000  # show's and the viewers' limit


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile_inputs")
    t = np.linspace(0.0, 1.0, 11)
    x = np.zeros((t.size, 6))
    paper = snake_pin.load("paper")
    meta = snake_pin.simulation.TrajectoryMeta(plant=snake_pin.simulation.plant_record(paper))
    snake_pin.Trajectory(t, x, np.zeros_like(x), np.zeros((t.size, 0)), meta=meta).save(
        d / "paper.npz"
    )
    with open(d / "huge.urdf", "wb") as f:  # sparse: no 10 MB written to disk
        f.truncate(MAX_URDF_BYTES + 1)
    return d


class _Completed:
    """What ``main(argv)`` returned and printed, shaped like ``subprocess.CompletedProcess``."""

    def __init__(self, returncode: int, stdout: str, stderr: str):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def _run_in_process(argv, out: Path):
    """``main(argv)`` with the working directory ``out``; (result, seconds)."""
    start = time.perf_counter()
    result = _Completed(*main_in(out, argv))
    return result, time.perf_counter() - start


def _run(argv, out: Path):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    start = time.perf_counter()
    proc = subprocess.run(
        CLI + argv,
        capture_output=True,
        text=True,
        timeout=60,
        stdin=subprocess.DEVNULL,
        env=env,
        cwd=out,
    )
    return proc, time.perf_counter() - start


@pytest.fixture(
    scope="module", params=["in_process", pytest.param("subprocess", marks=pytest.mark.slow)]
)
def results(request, files, tmp_path_factory):
    """Every case: ``{name: (proc, s, out)}``; in this process, or as subprocesses two at a
    time (interpreter start-up dominates)."""
    outs = {name: tmp_path_factory.mktemp(name) for name in CASES}

    def one(name, run=_run):
        argv = [str(a).format(out=outs[name], files=files) for a in CASES[name][0]]
        return (*run(argv, outs[name]), outs[name])

    if request.param == "in_process":
        return {name: one(name, _run_in_process) for name in CASES}
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {name: pool.submit(one, name) for name in CASES}
        return {name: f.result() for name, f in futures.items()}


@pytest.mark.parametrize("name", sorted(CASES))
def test_hostile_input_fails_at_once_with_one_line(results, name):
    proc, seconds, out = results[name]
    status, fragments = CASES[name][1:]
    report = f"{name}: exit {proc.returncode} in {seconds:.1f} s\n{proc.stdout}\n{proc.stderr}"
    assert proc.returncode == status, report
    assert "Traceback" not in proc.stderr, report
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("snake-pin: error: "), report
    for fragment in fragments:
        assert fragment in lines[0], f"{fragment!r} not in the message\n{report}"
    assert proc.stdout == "", report
    assert list(out.iterdir()) == [], report  # nothing written


# Runs that start and cannot finish (they used to hang at t = 0): the solver's stall is
# detected. Each prints its "simulating ..." line, then ONE error line; no file is written.
STALLS = {
    "k_p_1e300": SIM + ["--k-p", "1e300"],
}


@pytest.mark.parametrize(
    "run",
    [_run_in_process, pytest.param(_run, marks=pytest.mark.slow)],
    ids=["in_process", "shell"],
)
@pytest.mark.parametrize("name", sorted(STALLS))
def test_a_run_that_cannot_advance_stops_with_one_line(name, run, tmp_path):
    argv = [str(a).format(out=tmp_path, files=tmp_path) for a in STALLS[name]]
    proc, seconds = run(argv, tmp_path)
    report = f"{name}: exit {proc.returncode} in {seconds:.1f} s\n{proc.stdout}\n{proc.stderr}"
    assert proc.returncode == 1, report
    assert "Traceback" not in proc.stderr, report
    lines = proc.stderr.strip().splitlines()
    assert lines[0].startswith("simulating <design paper_snake> (4 links) for 400 s"), report
    assert len(lines) == 2 and lines[1].startswith(
        "snake-pin: error: solver LSODA stalled at t = 0 s"
    )
    # --out is made before the run (to fail before a long run, not after it); it stays empty
    assert proc.stdout == "" and list(tmp_path.rglob("*")) == [tmp_path / "never"], report
