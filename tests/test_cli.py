"""Tests of the ``snake-pin`` command line, driven as a user drives it.

The paths where the shell matters run in a subprocess, ``python -m snake_control.cli
...`` (plus one run of the installed ``snake-pin`` console script when it is on PATH): a
short simulation (5 s simulated) and its HTML replay, Ctrl-C, and a rejected URDF.
Starting Python and importing snake_pin takes seconds, so those commands are started
together, in parallel, by the module fixture ``runs``; each test then checks one result.
The other commands of ``runs`` (the URDF written, info, help, and errors of each kind) and
the remaining error paths call ``main(argv)`` in this process (the same code, minus the
interpreter start) and check the same things: exit status, one ``snake-pin: error:``
line, no traceback. The slow set runs the README's commands as written, in a shell.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import snake_pin
from snake_control.cli import main

# meshcat's server module imports a deprecated pyzmq module (not our code)
pytestmark = pytest.mark.filterwarnings("ignore:zmq.eventloop.ioloop is deprecated")

REPO = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "snake_control.cli"]
FIGURES = (
    "fig3_compensator.png",
    "fig4_joints.png",
    "fig5_link_angles.png",
    "fig6_head_angle.png",
    "fig7_path.png",
)
SUBCOMMANDS = ("urdf", "info", "simulate", "show")


@dataclass
class Run:
    args: list
    returncode: int
    stdout: str
    stderr: str

    def __str__(self) -> str:
        return (
            f"snake-pin {' '.join(map(str, self.args))} -> {self.returncode}\n"
            f"--- stdout\n{self.stdout[-2000:]}\n--- stderr\n{self.stderr[-2000:]}"
        )


def cli(*args, command=None, timeout: float = 300) -> Run:
    """Run the CLI with ``args`` in a subprocess (stdin closed, not a terminal)."""
    cmd = (command or CLI) + [str(a) for a in args]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.run(
        cmd,
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
        env=env,
        cwd=REPO,
    )
    return Run(list(args), proc.returncode, proc.stdout, proc.stderr)


def main_in(folder, args) -> tuple[int, str, str]:
    """``main(args)`` in this process with the working directory ``folder``: (exit status,
    stdout, stderr)."""
    stdout, stderr, cwd = io.StringIO(), io.StringIO(), os.getcwd()
    try:
        os.chdir(folder)
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            status = main([str(a) for a in args])
    finally:
        os.chdir(cwd)
    return status, stdout.getvalue(), stderr.getvalue()


def main_in_repo(*args) -> Run:
    """``main(args)`` in this process, in the repo folder like :func:`cli`; its Run."""
    return Run(list(args), *main_in(REPO, args))


#: The shipped designs as an unknown-design error lists them.
_SHIPPED = "liljeback2010, paper, tapered6, transeth2008, uniform10"


def assert_one_line_error(run: Run, status: int, *fragments: str) -> str:
    """The run failed with ``status`` and ONE stderr line ``snake-pin: error: ...``."""
    assert run.returncode == status, str(run)
    assert "Traceback" not in run.stderr, str(run)
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1, str(run)
    assert lines[0].startswith("snake-pin: error: "), str(run)
    for fragment in fragments:
        assert fragment in lines[0], f"{fragment!r} not in the message\n{run}"
    return lines[0]


def _erd(rel: str) -> Path:
    example_robot_data = pytest.importorskip("example_robot_data")
    return Path(example_robot_data.getModelPath(rel) + rel)


UR5 = "/ur_description/urdf/ur5_robot.urdf"
PENDULUM = "/double_pendulum_description/urdf/double_pendulum.urdf"
ERD_PENDULUM = "erd:double_pendulum"  # the same file, by name


def _sigint_run(out: Path) -> Run:
    """Start a long simulation (4,000 s: several seconds of integration), press Ctrl-C
    once it runs."""
    args = ["simulate", "--design", "paper", "--t-final", "4000", "--no-progress", "--out",
            str(out)]  # fmt: skip
    proc = subprocess.Popen(
        CLI + args,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    first = proc.stderr.readline()  # "simulating ..." printed just before the run starts
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    return Run(args, proc.returncode, stdout, first + stderr)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Input files made in-process: a corrupt npz, an npz that is no trajectory, and a
    trajectory of a snake that is not shipped (nothing tells which one it was)."""
    d = tmp_path_factory.mktemp("cli_inputs")
    (d / "corrupt.npz").write_bytes(b"PK\x03\x04 this is not a zip archive")
    np.savez(d / "other.npz", a=np.arange(3))
    t = np.linspace(0.0, 1.0, 11)
    x = np.zeros((t.size, 6))
    x[:, 4] = 0.1 * t  # p_x
    traj = snake_pin.Trajectory(
        t=t,
        x=x,
        xdot=np.zeros_like(x),
        z=np.zeros((t.size, 0)),
        meta=snake_pin.TrajectoryMeta(plant={"source": "<design custom>"}),
    )
    traj.save(d / "custom.npz")
    return d


def _console_script() -> Run | None:
    exe = shutil.which("snake-pin")
    return None if exe is None else cli("urdf", "--design", "paper", command=[exe])


@pytest.fixture(scope="module")
def runs(tmp_path_factory, files):
    """Start the subprocess commands of this module in parallel; ``{name: Run or tuple}``."""
    out = tmp_path_factory.mktemp("cli_out")
    t6 = out / "tapered6"
    ur5 = _erd(UR5)
    mine = out / "mine.urdf"
    design = ["--link-length", "0.1,0.12,0.14", "--link-mass", "0.2,0.3,0.4"]
    design += ["--link-inertia", 0.0016, "--c-t", "0.5,1,1.5", "--c-n", 10, "--name", "mysnake"]
    shell = {
        # slowest first: a 5 s simulation of the non-uniform design, then its replay
        "simulate": lambda: (
            cli("simulate", "--design", "tapered6", "--t-final", 5, "--out", t6),
            cli("show", t6 / "trajectory.npz", "--html", out / "replay.html", "--speed", 2),
        ),
        "sigint": lambda: _sigint_run(out / "interrupted"),
        "console_script": _console_script,
        "info_ur5": lambda: cli("info", ur5),  # an error as the shell sees it
    }
    here = {
        "urdf_paper_stdout": lambda: main_in_repo("urdf", "--design", "paper"),
        "round_trip": lambda: (
            main_in_repo("urdf", "--n-links", 3, *design, "-o", mine),
            main_in_repo("info", mine, "--json"),
        ),
        "info_paper_json": lambda: main_in_repo("info", REPO / "urdf" / "paper.urdf", "--json"),
        # the README's line, by name: the file is example-robot-data's
        "info_pendulum": lambda: main_in_repo(
            "info", "erd:double_pendulum", "--c-t", 1, "--c-n", 1, "--json"
        ),
        "help": lambda: main_in_repo("--help"),
        # errors of each kind
        "no_friction": lambda: main_in_repo("info", ERD_PENDULUM),
        "show_corrupt": lambda: main_in_repo(
            "show", files / "corrupt.npz", "--html", out / "b.html"
        ),
        "not_a_number": lambda: main_in_repo(
            "urdf", "--n-links", 3, "--link-length", 0.1, "--link-mass", "heavy"
        ),
        "bad_gain": lambda: main_in_repo(
            "simulate", "--design", "paper", "--k-theta-p", 0, "--out", out
        ),
    }
    workers = max(2, min(8, 2 * (os.cpu_count() or 1)))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {name: pool.submit(job) for name, job in shell.items()}
        results = {name: job() for name, job in here.items()}  # meanwhile, in this thread
        results.update({name: f.result() for name, f in futures.items()})
    results["out"] = out
    return results


def in_process(capsys, *args) -> Run:
    """Run ``main(args)`` in this process; the Run of what it printed and returned."""
    capsys.readouterr()
    status = main([str(a) for a in args])
    captured = capsys.readouterr()
    return Run(list(args), status, captured.out, captured.err)


# ----------------------------------------------------------------------------
# help
# ----------------------------------------------------------------------------
def test_main_help_lists_the_commands(runs):
    run = runs["help"]
    assert run.returncode == 0, str(run)
    assert run.stderr == ""
    for name in SUBCOMMANDS:
        assert name in run.stdout
    assert "example" in run.stdout.lower()


@pytest.mark.parametrize("command", SUBCOMMANDS)
def test_help_of_each_command_has_an_example(capsys, command):
    run = in_process(capsys, command, "--help")
    assert run.returncode == 0, str(run)
    assert run.stdout.startswith(f"usage: snake-pin {command}")
    assert "example" in run.stdout.lower(), str(run)
    assert f"snake-pin {command} " in run.stdout.split("xample", 1)[1]  # a command line


def test_simulate_help_states_units_and_defaults(capsys):
    text = in_process(capsys, "simulate", "--help").stdout
    for fragment in ("[deg]", "[rad/s]", "[m]", "[s]", "[1/s^2]", "default pi/2", "default 0,1"):
        assert fragment in text, fragment


# ----------------------------------------------------------------------------
# urdf
# ----------------------------------------------------------------------------
def test_urdf_of_a_shipped_design_to_stdout_is_urdf_string(runs):
    run = runs["urdf_paper_stdout"]
    assert run.returncode == 0, str(run)
    assert run.stdout == snake_pin.urdf_string(snake_pin.get_design("paper"))


def test_urdf_of_a_shipped_design_to_a_file_is_urdf_string(capsys, tmp_path):
    path = tmp_path / "t6.urdf"
    run = in_process(capsys, "urdf", "--design", "tapered6", "-o", path)
    assert run.returncode == 0, str(run)
    text = path.read_text(encoding="utf-8")
    assert text == snake_pin.urdf_string(snake_pin.get_design("tapered6"))
    assert text == (REPO / "urdf" / "tapered6.urdf").read_text(encoding="utf-8")


def test_urdf_list_names_every_shipped_design(capsys):
    run = in_process(capsys, "urdf", "--list")
    assert run.returncode == 0, str(run)
    for name, design in snake_pin.SHIPPED_DESIGNS.items():
        assert name in run.stdout
        assert design.name in run.stdout


def test_a_command_line_design_round_trips_through_info(runs):
    write, info = runs["round_trip"]
    assert write.returncode == 0, str(write)
    assert info.returncode == 0, str(info)
    data = json.loads(info.stdout)
    assert data["robot_name"] == "mysnake"
    assert data["n_links"] == 3
    links = data["links"]
    assert [link["length_m"] for link in links] == [0.1, 0.12, 0.14]
    assert [link["mass_kg"] for link in links] == [0.2, 0.3, 0.4]
    assert [link["inertia_kg_m2"] for link in links] == [0.0016] * 3
    assert [link["c_t_N_s_per_m"] for link in links] == [0.5, 1.0, 1.5]
    assert [link["c_n_N_s_per_m"] for link in links] == [10.0] * 3
    assert data["total_mass_kg"] == pytest.approx(0.9)


def test_n_links_is_inferred_from_the_lists(capsys, tmp_path):
    path = tmp_path / "two.urdf"
    run = in_process(
        capsys,
        "urdf",
        "--link-length",
        "0.1,0.2",
        "--link-mass",
        0.3,
        "--link-inertia",
        0.001,
        "-o",
        path,
    )
    assert run.returncode == 0, str(run)
    assert snake_pin.Snake.from_urdf(path).link_lengths.tolist() == pytest.approx([0.1, 0.2])


# ----------------------------------------------------------------------------
# info
# ----------------------------------------------------------------------------
def test_info_of_a_shipped_urdf_matches_the_model(runs):
    run = runs["info_paper_json"]
    assert run.returncode == 0, str(run)
    data = json.loads(run.stdout)
    snake = snake_pin.Snake.from_urdf(REPO / "urdf" / "paper.urdf")
    pl = snake.partial_linearization(snake.straight_state(), np.zeros(snake.layout.size))
    assert data["sum_beta_straight"] == pytest.approx(pl.sum_beta, rel=1e-12)
    assert data["beta_straight"] == pytest.approx(pl.beta.tolist(), rel=1e-12)
    assert [link["name"] for link in data["links"]] == list(snake.link_names)
    assert [j["name"] for j in data["joints"]] == list(snake.joint_names)
    assert [link["mass_kg"] for link in data["links"]] == pytest.approx(snake.link_masses)
    assert [link["length_m"] for link in data["links"]] == pytest.approx(snake.link_lengths)
    assert [link["inertia_kg_m2"] for link in data["links"]] == pytest.approx(snake.link_inertias)
    assert data["head_link"] == snake.head_link == "link_4"
    assert data["total_mass_kg"] == pytest.approx(1.2)


def test_info_text_lists_links_joints_mass_and_sum_beta(capsys):
    run = in_process(capsys, "info", REPO / "urdf" / "tapered6.urdf")
    assert run.returncode == 0, str(run)
    text = run.stdout
    snake = snake_pin.load("tapered6")
    for name in snake.link_names + snake.joint_names:
        assert name in text
    for unit in ("length [m]", "mass [kg]", "inertia [kg m^2]", "c_t [N s/m]", "c_n [N s/m]"):
        assert unit in text
    assert "total mass: 1.7 kg" in text
    assert "head link:  link_6" in text
    pl = snake.partial_linearization(snake.straight_state(), np.zeros(snake.layout.size))
    assert f"sum(beta):  {pl.sum_beta:.6g}" in text


def test_info_of_a_shipped_design_name(capsys):
    run = in_process(capsys, "info", "uniform10", "--json")
    assert run.returncode == 0, str(run)
    data = json.loads(run.stdout)
    assert data["n_links"] == 10
    assert data["source"] == "<design uniform10>"


def test_info_head_root_reverses_the_chain(capsys):
    run = in_process(capsys, "info", REPO / "urdf" / "paper.urdf", "--head", "root", "--json")
    assert run.returncode == 0, str(run)
    data = json.loads(run.stdout)
    assert data["head_link"] == "link_1"
    assert [link["name"] for link in data["links"]] == ["link_4", "link_3", "link_2", "link_1"]


def test_info_of_the_double_pendulum_with_friction(runs):
    run = runs["info_pendulum"]
    assert run.returncode == 0, str(run)
    data = json.loads(run.stdout)
    assert data["n_links"] == 3
    assert data["n_joints"] == 2
    assert {link["c_t_N_s_per_m"] for link in data["links"]} == {1.0}
    assert data["sum_beta_straight"] < 0
    assert data["source"] == str(_erd(PENDULUM).resolve())


# ----------------------------------------------------------------------------
# errors: one line, no traceback, exit 2 for usage errors and 1 otherwise
# ----------------------------------------------------------------------------
SUBPROCESS_ERRORS = {
    "info_ur5": (1, ("shoulder_lift_joint", "not parallel")),
    "no_friction": (1, ("viscous_friction", "--c-t", "--c-n", "base_link")),
    "show_corrupt": (1, ("corrupt.npz", "not an .npz")),
    "not_a_number": (2, ("--link-mass", "heavy")),
    "bad_gain": (2, ("--k-theta-p", "> 0")),
}


@pytest.mark.parametrize("name", sorted(SUBPROCESS_ERRORS))
def test_error_in_a_subprocess_is_one_line_without_traceback(runs, name):
    status, fragments = SUBPROCESS_ERRORS[name]
    assert_one_line_error(runs[name], status, *fragments)
    assert runs[name].stdout == ""


def _design(*extra):
    return ["urdf", "--link-length", 0.1, "--link-inertia", 0.001, *extra]


ERRORS = {
    # name: (argv, exit status, fragments of the message); {out}, {files} are folders
    "missing_urdf": (["info", "{out}/nosuch.urdf"], 1, ("nosuch.urdf", "No such file")),
    "missing_urdf_simulate": (
        ["simulate", "--urdf", "{out}/nosuch.urdf", "--out", "{out}/never"],
        1,
        ("nosuch.urdf", "No such file"),
    ),
    "unknown_design": (
        ["urdf", "--design", "nosuch"],
        2,
        ("nosuch", _SHIPPED),
    ),
    "unknown_design_simulate": (
        ["simulate", "--design", "nosuch", "--out", "{out}/never"],
        2,
        ("nosuch", _SHIPPED),
    ),
    "unknown_design_show": (
        ["show", "{files}/custom.npz", "--design", "nosuch", "--html", "{out}/e.html"],
        2,
        ("nosuch", _SHIPPED),
    ),
    "unknown_info_target": (
        ["info", "nosuch"],
        1,
        ("nosuch", _SHIPPED),
    ),
    "unknown_erd": (["info", "erd:nosuch"], 1, ("erd:nosuch", "erd:double_pendulum")),
    "unknown_erd_simulate": (
        ["simulate", "--urdf", "erd:nosuch", "--out", "{out}/never"],
        1,
        ("erd:nosuch", "erd:ur5"),
    ),
    "scalars_without_n_links": (_design("--link-mass", 1), 2, ("--n-links", "one number")),
    "friction_for_a_design_show": (
        ["show", "{files}/custom.npz", "--design", "paper", "--c-n", 1, "--html", "{out}/g.html"],
        2,
        ("--c-n", "URDF"),
    ),
    "list_length": (
        _design("--n-links", 4, "--link-mass", "0.2,0.3"),
        2,
        ("--link-mass", "4 numbers", "0.2,0.3"),
    ),
    "list_lengths_differ": (
        _design("--link-mass", "0.2,0.3", "--c-n", "1,2,3"),
        2,
        ("--n-links", "2, 3"),
    ),
    "negative_mass": (
        _design("--n-links", 3, "--link-mass=0.2,-0.3,0.4"),
        2,
        ("--link-mass", "> 0", "-0.3"),
    ),
    "one_link": (_design("--n-links", 1, "--link-mass", 1), 2, ("--n-links", ">= 2")),
    "missing_design_option": (["urdf", "--n-links", 3, "--link-mass", 1], 2, ("--link-length",)),
    "design_and_options": (
        ["urdf", "--design", "paper", "--n-links", 3],
        2,
        ("--design", "--n-links"),
    ),
    "nothing_to_write": (["urdf"], 2, ("--design", "--list")),
    "not_a_number_simulate": (
        ["simulate", "--design", "paper", "--alpha", "x", "--out", "{out}/never"],
        2,
        ("--alpha",),
    ),
    "not_finite": (
        ["simulate", "--design", "paper", "--t-final", "inf", "--out", "{out}/never"],
        2,
        ("--t-final",),
    ),
    "bad_p0": (
        ["simulate", "--design", "paper", "--p0", "1", "--out", "{out}/never"],
        2,
        ("--p0", "X,Y"),
    ),
    "negative_look_ahead": (
        ["simulate", "--design", "paper", "--look-ahead=-3", "--out", "{out}/never"],
        2,
        ("--look-ahead", "> 0"),
    ),
    "zero_k_p": (
        ["simulate", "--design", "paper", "--k-p", 0, "--out", "{out}/never"],
        2,
        ("--k-p", "> 0"),
    ),
    "friction_for_a_design": (  # info has no environment: --c-t is the URDF's friction
        ["info", "paper", "--c-t", 1],
        2,
        ("--c-t", "URDF"),
    ),
    "viscous_friction_on_coulomb_ground": (
        [
            "simulate",
            "--design",
            "paper",
            "--environment",
            "coulomb",
            "--c-t",
            1,
            "--out",
            "{out}/n",
        ],
        2,
        ("--c-t", "viscous or water"),
    ),
    "head_for_a_design": (["info", "paper", "--head", "root"], 2, ("--head", "URDF")),
    "design_and_urdf": (
        ["simulate", "--design", "paper", "--urdf", "x.urdf", "--out", "{out}/never"],
        2,
        ("--urdf", "--design"),
    ),
    "no_source": (["simulate", "--out", "{out}/never"], 2, ("--design", "--urdf")),
    "no_out": (["simulate", "--design", "paper"], 2, ("--out",)),
    "show_missing": (["show", "{out}/nosuch.npz", "--html", "{out}/a.html"], 1, ("nosuch.npz",)),
    "show_not_a_trajectory": (
        ["show", "{files}/other.npz", "--html", "{out}/c.html"],
        1,
        ("other.npz", "not a snake-pin trajectory"),
    ),
    "show_without_inferable_design": (
        ["show", "{files}/custom.npz", "--html", "{out}/d.html"],
        1,
        ("'<design custom>'", "--design", "--urdf"),
    ),
    "show_with_a_design_of_another_size": (
        ["show", "{files}/custom.npz", "--design", "tapered6", "--html", "{out}/f.html"],
        1,
        ("4-link", "tapered6", "6 links"),
    ),
    "show_bad_speed": (["show", "{files}/custom.npz", "--speed", 0], 2, ("--speed",)),
    "unwritable": (["urdf", "--design", "paper", "-o", "{out}/no/dir.urdf"], 1, ("No such file",)),
    "no_command": ([], 2, ("COMMAND",)),
    "bad_command": (["simulation"], 2, ("simulation", "simulate")),
}


@pytest.mark.parametrize("name", sorted(ERRORS))
def test_error_is_one_line_without_traceback(capsys, tmp_path, files, name):
    argv, status, fragments = ERRORS[name]
    argv = [str(a).format(out=tmp_path, files=files) for a in argv]
    run = in_process(capsys, *argv)
    assert_one_line_error(run, status, *fragments)
    assert run.stdout == ""
    # nothing written by a failed command
    assert not (tmp_path / "never").exists()
    assert not list(tmp_path.glob("*.html"))


def test_ctrl_c_exits_130_with_one_line(runs):
    run = runs["sigint"]
    assert run.returncode == 130, str(run)
    assert "Traceback" not in run.stderr, str(run)
    assert run.stderr.strip().splitlines()[-1] == "snake-pin: interrupted"


# ----------------------------------------------------------------------------
# simulate and show
# ----------------------------------------------------------------------------
def test_simulate_tapered6_writes_trajectory_figures_and_a_sane_summary(runs):
    run = runs["simulate"][0]
    assert run.returncode == 0, str(run)
    assert "Traceback" not in run.stderr
    assert "100%" in run.stderr and "5.0/5 s" in run.stderr  # the progress bar (tqdm)
    out = runs["out"] / "tapered6"
    for name in ("trajectory.npz", "summary.json") + FIGURES:
        assert (out / name).stat().st_size > 0, name
    traj = snake_pin.Trajectory.load(out / "trajectory.npz")
    assert traj.n_links == 6
    assert traj.t[-1] == pytest.approx(5.0)
    assert traj.meta.plant["source"] == "<design tapered6>"
    assert traj.x[0].tolist() == pytest.approx([0, 0, 0, 0, 0, np.pi / 2, 0, 1])

    summary = json.loads((out / "summary.json").read_text(), parse_constant=_no_constant)
    assert summary["t_final_s"] == pytest.approx(5.0)
    assert summary["initial_cross_track_error_m"] == pytest.approx(1.0)
    assert abs(summary["final_cross_track_error_m"]) < 1.5
    assert summary["max_abs_phi_o_rad"] < 1.5
    assert summary["sum_beta_max"] < -1.0
    # joint errors decay at the rate of s^2 + k_d s + k_p (25), k_p = k_d = 5
    assert summary["joint_error_decay_rate_per_s"] == pytest.approx(
        summary["predicted_joint_error_decay_rate_per_s"], rel=0.2
    )
    assert summary["solver"]["method"] == "LSODA"
    assert summary["rhs_evaluations"] > 0
    assert summary["controller"]["gait"]["alpha"] == pytest.approx(np.radians(30))
    assert summary["controller"]["heading"]["k_theta_p"] == 500.0
    # the head-angle error is bounded and converging (1.89 rad at t = 0)
    e = np.abs(traj.signals["theta_error"])
    assert e[0] == pytest.approx(np.pi / 2 + np.arctan(1 / 3))
    assert np.all(e < 2.0)
    assert e[traj.t >= 4.0].max() < 0.1


def _no_constant(name):
    raise AssertionError(f"summary.json is not strict JSON: {name}")


def test_show_html_exports_the_animation(runs):
    run = runs["simulate"][1]
    assert run.returncode == 0, str(run)
    html = runs["out"] / "replay.html"
    assert html.stat().st_size > 0
    text = html.read_text(encoding="utf-8")
    assert "MeshCat.Viewer" in text
    assert "handle_command_bytearray" in text
    assert "tapered6" in run.stdout  # the snake was inferred from the trajectory


def _replay_of(tmp_path, source, link_names, n_links: int, head: str = "tip") -> Path:
    """A short synthetic trajectory whose meta says it was simulated with ``source``: a URDF
    path, or a Snake (whose own record is used)."""
    t = np.linspace(0.0, 1.0, 11)
    x = np.zeros((t.size, n_links + 2))
    x[:, n_links] = 0.1 * t  # p_x [m]
    traj = snake_pin.Trajectory(
        t=t,
        x=x,
        xdot=np.zeros_like(x),
        z=np.zeros((t.size, 0)),
        meta=snake_pin.TrajectoryMeta(
            plant=snake_pin.simulation.plant_record(source)
            if isinstance(source, snake_pin.Snake)
            else {
                "source": source,
                "urdf_path": source,
                "head": head,
                "link_names": list(link_names),
            }
        ),
    )
    return traj.save(tmp_path / "run.npz")


@pytest.mark.parametrize("head", ["tip", "root"])
def test_show_infers_the_urdf_a_trajectory_was_simulated_with(capsys, tmp_path, head):
    urdf = snake_pin.write_urdf(snake_pin.PAPER_DESIGN, tmp_path / "mine.urdf")
    names = snake_pin.Snake.from_urdf(urdf, head=head).link_names
    npz = _replay_of(tmp_path, str(urdf), names, 4, head=head)
    run = in_process(capsys, "show", npz, "--html", tmp_path / "r.html")
    assert run.returncode == 0, str(run)
    assert str(urdf) in run.stdout
    assert (tmp_path / "r.html").stat().st_size > 0


def test_show_finds_meshes_with_package_dir(capsys, tmp_path):
    pendulum = _erd(PENDULUM)
    names = snake_pin.Snake.from_urdf(pendulum, c_t=1.0, c_n=1.0).link_names
    html = tmp_path / "r.html"
    # package://example-robot-data/... resolves in example-robot-data's own install.
    npz = _replay_of(tmp_path, str(pendulum), names, 3)
    run = in_process(capsys, "show", npz, "--html", html)
    assert run.returncode == 0, str(run)
    assert html.stat().st_size > 0
    # Another package name needs --package-dir (the recorded URDF's folder is not searched).
    copy = tmp_path / "pendulum.urdf"
    copy.write_text(
        pendulum.read_text().replace("package://example-robot-data/", "package://mine/")
    )
    npz = _replay_of(tmp_path, str(copy), names, 3)
    run = in_process(capsys, "show", npz, "--html", html)
    assert_one_line_error(run, 1, "base_link.stl", "--package-dir")
    (tmp_path / "pkgs").mkdir()
    (tmp_path / "pkgs" / "mine").symlink_to(pendulum.resolve().parents[3])  # share/e-r-d
    run = in_process(capsys, "show", npz, "--html", html, "--package-dir", tmp_path / "pkgs")
    assert run.returncode == 0, str(run)
    assert html.stat().st_size > 0


# ----------------------------------------------------------------------------
# main() in-process and the installed console script
# ----------------------------------------------------------------------------
def test_main_returns_the_exit_status(capsys):
    assert main(["urdf", "--list"]) == 0
    assert main(["--help"]) == 0
    assert main(["urdf", "--design", "nosuch"]) == 2
    assert main(["info", "nosuch"]) == 1
    assert main(["simulate", "--design", "paper", "--k-p", "-1", "--out", "x"]) == 2


def test_installed_console_script(runs):
    run = runs["console_script"]
    if run is None:
        pytest.skip("the snake-pin console script is not on PATH (pip install -e .)")
    assert run.returncode == 0, str(run)
    assert run.stdout == snake_pin.urdf_string(snake_pin.PAPER_DESIGN)


# ----------------------------------------------------------------------------
# sweep
# ----------------------------------------------------------------------------
def test_sweep_writes_the_table_and_resumes(capsys, tmp_path):
    toml = Path(__file__).resolve().parents[1] / "examples" / "sweeps" / "small.toml"
    run = in_process(capsys, "sweep", toml, "--out", tmp_path, "--quiet")
    assert run.returncode == 0, str(run)
    from snake_control.experiments import read_csv

    table = read_csv(tmp_path / "small.csv")
    assert len(table) == 2
    assert sorted(table["controller.heading.k_theta_p"]) == [100.0, 500.0]
    assert list(table["status"]) == ["ok", "ok"]
    assert "2 runs (2 new, 0 resumed)" in run.stdout
    run = in_process(capsys, "sweep", toml, "--out", tmp_path, "--quiet")
    assert "2 runs (0 new, 2 resumed)" in run.stdout


def test_sweep_errors_are_one_line(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid]\nk_nonsense = [1.0, 2.0]\n")
    run = in_process(capsys, "sweep", bad, "--out", tmp_path)
    assert_one_line_error(run, 1, "k_nonsense")
    bad.write_text("[base]\nt_final = 1.0\n")  # an old flat name: its dotted key
    run = in_process(capsys, "sweep", bad, "--out", tmp_path)
    assert_one_line_error(run, 1, "its dotted key is 'solver.t_final'")
    run = in_process(capsys, "sweep", tmp_path / "missing.toml", "--out", tmp_path)
    assert_one_line_error(run, 1, "missing.toml")
    run = in_process(capsys, "sweep", bad, "--out", tmp_path, "--workers", "0")
    assert run.returncode == 2


# ----------------------------------------------------------------------------
# show: the live viewer's waits and its meshcat server
# ----------------------------------------------------------------------------
def _children(pid: int) -> list[int]:
    """Child processes of ``pid`` (Linux /proc)."""
    kids = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        text = (task / "children").read_text()
        kids += [int(k) for k in text.split()]
    return kids


def _alive(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "\nState:\tZ" not in status  # a zombie is dead


def _port_open(url: str) -> bool:
    import socket
    from urllib.parse import urlparse

    u = urlparse(url)
    with socket.socket() as s:
        s.settimeout(2.0)
        return s.connect_ex((u.hostname, u.port)) == 0


def _start_viewer(tmp_path, *extra, stdin=subprocess.DEVNULL):
    """Start ``show`` with a live viewer; return (process, server pid, viewer URL)."""
    pytest.importorskip("meshcat")
    if not Path("/proc/self/task").is_dir():
        pytest.skip("needs Linux /proc")
    paper = snake_pin.load("paper")
    npz = _replay_of(tmp_path, paper, paper.link_names, 4)
    proc = subprocess.Popen(
        CLI + ["show", str(npz), *map(str, extra)],
        stdin=stdin,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )
    seen = []
    while not (seen and seen[-1].startswith("meshcat viewer: open http")):
        seen.append(proc.stdout.readline())  # meshcat prints its own lines first
        if not seen[-1] or len(seen) > 10:
            proc.kill()
            pytest.fail("no viewer URL: " + "".join(seen) + proc.communicate()[1])
    url = seen[-1].split()[3]
    (server,) = _children(proc.pid)
    assert _alive(server) and _port_open(url)
    return proc, server, url


@pytest.mark.slow
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP"])
def test_show_closes_its_meshcat_server_on_sigterm_and_sighup(tmp_path, sig):
    proc, server, url = _start_viewer(tmp_path, "--wait", 60)
    proc.send_signal(getattr(signal, sig))
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 128 + getattr(signal, sig), stderr
    assert "Traceback" not in stderr
    assert stderr.strip().splitlines()[-1] == f"snake-pin: terminated by {sig}"
    deadline = time.monotonic() + 10
    while _alive(server) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(server), "the meshcat server outlived the command"
    assert not _port_open(url), "the viewer's port is still open"


@pytest.mark.slow
def test_show_on_a_terminal_says_what_enter_does(tmp_path):
    import pty

    master, slave = pty.openpty()
    try:
        proc, server, url = _start_viewer(tmp_path, "--speed", 10, stdin=slave)
        prompt = proc.stdout.readline()
        assert "press Enter to start the replay" in prompt and "Ctrl-C" in prompt
        os.write(master, b"\n")
        lines = [proc.stdout.readline() for _ in range(2)]
        assert lines[0].startswith("replaying design"), lines
        assert lines[1].strip() == (
            "replay finished; press Enter to close the viewer (Ctrl-C also works)"
        )
        assert proc.poll() is None  # waiting for Enter
        os.write(master, b"\n")
        proc.communicate(timeout=60)
    finally:
        os.close(master)
        os.close(slave)
    assert proc.returncode == 0
    assert not _alive(server) and not _port_open(url)
    assert "press Enter to continue" not in (lines[0] + lines[1])


# ----------------------------------------------------------------------------
# the option tables
# ----------------------------------------------------------------------------
def test_every_table_option_is_in_simulate_help_with_unit_and_default(capsys):
    from snake_control.cli.options import CONTROLLER_OPTIONS, RUN_OPTIONS, SOLVER_OPTIONS

    text = " ".join(in_process(capsys, "simulate", "--help").stdout.split())
    for o in CONTROLLER_OPTIONS + RUN_OPTIONS + SOLVER_OPTIONS:
        assert o.flag in text, o.flag
        assert (f"[{o.unit}]" if o.unit else "(default") in text.split(o.flag, 2)[-1][:300]


def test_table_defaults_units_and_solver_list_come_from_their_sources():
    from snake_control import scenario
    from snake_control.cli import build_parser
    from snake_control.cli.options import CONTROLLER_OPTIONS, SOLVER_OPTIONS, values
    from snake_pin.simulation import DEFAULT_RTOL, SOLVERS

    args = build_parser().parse_args(["simulate", "--design", "paper", "--out", "x"])
    c = values(args, CONTROLLER_OPTIONS)
    assert c["alpha"] == pytest.approx(scenario.ALPHA)
    assert c["delta"] == pytest.approx(scenario.DELTA)
    assert c["k_theta_p"] == scenario.K_THETA_P and c["look_ahead"] == scenario.LOOK_AHEAD
    assert values(args, SOLVER_OPTIONS)["rtol"] == DEFAULT_RTOL
    args = build_parser().parse_args(
        ["simulate", "--design", "paper", "--out", "x", "--alpha", "10", "--method", "RK23"]
    )
    assert values(args, CONTROLLER_OPTIONS)["alpha"] == pytest.approx(np.radians(10))
    (method,) = (o for o in SOLVER_OPTIONS if o.flag == "--method")
    assert method.choices == SOLVERS
    assert values(args, SOLVER_OPTIONS)["method"] == "RK23"


def test_simulate_an_erd_urdf_by_name(capsys, tmp_path):
    run = in_process(
        capsys,
        "simulate",
        "--urdf",
        "erd:double_pendulum",
        "--c-t",
        1,
        "--c-n",
        10,
        "--t-final",
        1,
        "--no-progress",
        "--out",
        tmp_path,
    )
    assert run.returncode == 0, str(run)
    traj = snake_pin.Trajectory.load(tmp_path / "trajectory.npz")
    assert traj.n_links == 3
    assert traj.meta.plant["source"].endswith("double_pendulum.urdf")
    assert "robot" in traj.meta.plant["urdf_text"]  # the URDF itself travels with the run


def test_readme_command_lines_use_files_that_exist_or_erd_names():
    """Issue 12: no README command names a URDF that neither the repo nor a prior line makes."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    assert "snake-pin info erd:double_pendulum --c-t 1 --c-n 1" in text
    assert "double_pendulum.urdf" not in text
