"""Command-line usability (issue 21): design options for simulate, unknown options, negative
pairs, help text, and run folders that are never silently overwritten or mixed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from snake_control.cli import build_parser, main
from snake_control.errors import PathError
from snake_control.paths import parse_path

MANIFEST = ".snake_pin_run"  # snake_pin.run_folder.MANIFEST (imported in the tests: new)

REPO = Path(__file__).resolve().parents[1]
QUICK = ["--t-final", "0.2", "--dt-sample", "0.1", "--no-progress"]


def _main(capsys, *argv):
    capsys.readouterr()
    status = main([str(a) for a in argv])
    out = capsys.readouterr()
    return status, out.out, out.err


# ----------------------------------------------------------------------------
# 5: simulate takes the design options of 'snake-pin urdf'
# ----------------------------------------------------------------------------
def _design(*argv):
    from snake_control.cli.simulate import design_of

    return design_of(build_parser().parse_args(["simulate", *argv, "--out", "x"]))


def test_simulate_takes_design_options_on_a_shipped_base():
    d = _design("--design", "paper", "--n-links", "8")
    assert d.n_links == 8 and d.link_mass == (0.3,) * 8 and d.link_length == (0.14,) * 8
    d = _design("--design", "paper", "--link-mass", "0.1,0.2,0.3,0.4")
    assert d.n_links == 4 and d.link_mass == (0.1, 0.2, 0.3, 0.4)
    d = _design("--n-links", "3", "--link-length", "0.1", "--link-mass", "0.2",
                "--link-inertia", "0.001")  # fmt: skip
    assert d.n_links == 3 and d.link_inertia == (0.001,) * 3


def test_urdf_and_simulate_share_one_design_option_definition():
    def flags(command):
        sub = build_parser()._subparsers._group_actions[0].choices[command]  # type: ignore[union-attr]
        return {a.option_strings[0]: (a.type, a.metavar) for a in sub._actions if a.option_strings}

    urdf, simulate = flags("urdf"), flags("simulate")
    for flag in ("--n-links", "--link-length", "--link-mass", "--link-inertia", "--c-t", "--c-n"):
        assert urdf[flag] == simulate[flag], flag


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--design", "tapered6", "--n-links", "8"], "--link-length"),
        (["--n-links", "3"], "--link-length"),
        (["--urdf", "x.urdf", "--n-links", "3"], "--urdf"),
        (["--design", "paper", "--link-mass", "-1"], "--link-mass"),
    ],
)
def test_simulate_design_option_errors_are_usage_errors(capsys, tmp_path, argv, fragment):
    status, _, err = _main(capsys, "simulate", *argv, *QUICK, "--out", tmp_path / "never")
    assert status == 2 and fragment in err and len(err.splitlines()) == 1
    assert "unrecognized" not in err and not (tmp_path / "never").exists()


def test_unknown_option_points_to_the_subcommand_help(capsys, tmp_path):
    status, _, err = _main(capsys, "simulate", "--design", "paper", "--n-linkz", "8", "--out",
                           tmp_path / "x")  # fmt: skip
    assert status == 2
    assert "--n-linkz" in err and "see 'snake-pin simulate --help'" in err


# ----------------------------------------------------------------------------
# 6: negative pairs
# ----------------------------------------------------------------------------
def test_negative_pairs_are_values_not_options(capsys, tmp_path):
    from snake_control.cli import join_negative_values

    argv = join_negative_values(["simulate", "--design", "paper", "--p0", "-1,2", "--current",
                                 "-0.1,-1e-3", "--theta0", "-1", "--out", "x"])  # fmt: skip
    args = build_parser().parse_args(argv)
    assert args.p0 == (-1.0, 2.0) and args.current == (-0.1, -1e-3) and args.theta0 == -1.0
    # end to end: --p0 -1,2 parses; the run then stops at a later usage error of its own
    status, _, err = _main(capsys, "simulate", "--design", "paper", "--p0", "-1,2",
                           "--look-ahead", "1e-9", "--out", tmp_path / "never")  # fmt: skip
    assert status == 2 and "expected one argument" not in err and "--look-ahead" in err


# ----------------------------------------------------------------------------
# 8: help and messages
# ----------------------------------------------------------------------------
def test_simulate_help_keeps_its_line_breaks(capsys):
    _, out, _ = _main(capsys, "simulate", "--help")
    lines = out.splitlines()
    assert any(line.rstrip().endswith("--eps 1e-3 \\") for line in lines)
    i = next(k for k, line in enumerate(lines) if line.startswith("model error"))
    assert lines[i - 1].strip() == ""


def test_top_level_help_lists_show_video(capsys):
    _, out, _ = _main(capsys, "--help")
    assert "show " in out and "--video" in out


def test_path_kind_errors_list_every_kind():
    from snake_control.paths import PATH_KINDS

    for text in ("bogus:1,2", "no-colon"):
        with pytest.raises(PathError) as info:
            parse_path(text)
        for kind in PATH_KINDS:
            assert kind in str(info.value)
    assert "spline-closed" in PATH_KINDS


def test_run_counts_are_pluralised():
    for name in ("study_gait_speed.py", "study_head_gain.py", "study_model_error.py"):
        text = (REPO / "examples" / name).read_text(encoding="utf-8")
        assert "{len(table)} runs (" not in text  # "1 runs"


# ----------------------------------------------------------------------------
# 1: runs are never silently overwritten or mixed
# ----------------------------------------------------------------------------
def test_run_folder_rules(tmp_path):
    from snake_pin.errors import RunFolderError
    from snake_pin.run_folder import prepare_run_folder, record_outputs

    run = prepare_run_folder(tmp_path / "run")
    (run / "summary.json").write_text("{}")
    record_outputs(run, [run / "summary.json"])
    with pytest.raises(RunFolderError, match="--overwrite"):
        prepare_run_folder(run)
    (run / "replay.html").write_text("a replay")  # not listed: no run wrote it
    with pytest.raises(RunFolderError, match="replay.html"):
        prepare_run_folder(run, overwrite=True)
    assert (run / "replay.html").read_text() == "a replay" and (run / "summary.json").exists()
    record_outputs(run, [run / "replay.html"])  # e.g. 'snake-pin show --html' into the run
    prepare_run_folder(run, overwrite=True)
    assert list(run.iterdir()) == []
    with pytest.raises(RunFolderError):
        record_outputs(run, [tmp_path / "elsewhere.txt"])
    # a manifest never makes it delete outside its folder
    (tmp_path / "keep.txt").write_text("keep")
    (run / MANIFEST).write_text(json.dumps({"outputs": ["../keep.txt", "/etc/passwd"]}))
    prepare_run_folder(run, overwrite=True)
    assert (tmp_path / "keep.txt").read_text() == "keep"
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(RunFolderError, match="notes.txt"):
        prepare_run_folder(foreign, overwrite=True)
    assert (foreign / "notes.txt").read_text() == "mine"


def test_overwrite_after_a_run_killed_while_it_wrote_an_output(tmp_path):
    """SIGKILL inside an atomic write leaves its temporary file ``.<name>.<random>.tmp``: a
    file of the run (one of its listed outputs), removed by --overwrite; the temporary
    file of a name the manifest does not list is still someone else's."""
    from snake_pin.errors import RunFolderError
    from snake_pin.run_folder import prepare_run_folder, record_outputs

    run = prepare_run_folder(tmp_path / "run")
    record_outputs(run, [run / "optimize.csv"])
    code = (
        "import os, signal, sys\n"
        "from snake_pin.io import atomic_write\n"
        "def write(fh):\n"
        "    fh.write('run_id\\n'); fh.flush(); os.kill(os.getpid(), signal.SIGKILL)\n"
        "atomic_write(sys.argv[1], write)\n"
    )
    killed = subprocess.run(
        [sys.executable, "-c", code, str(run / "optimize.csv")], timeout=60, cwd=tmp_path
    )
    assert killed.returncode == -9
    left = sorted(p.name for p in run.iterdir() if p.name != MANIFEST)
    assert len(left) == 1 and left[0].startswith(".optimize.csv.") and left[0].endswith(".tmp")
    prepare_run_folder(run, overwrite=True)
    assert list(run.iterdir()) == []
    record_outputs(run, [run / "optimize.csv"])
    (run / ".notes.txt.abc.tmp").write_text("not the run's")
    with pytest.raises(RunFolderError, match="notes.txt"):
        prepare_run_folder(run, overwrite=True)


@pytest.mark.slow
def test_simulate_refuses_a_previous_run_and_overwrite_replaces_it(capsys, tmp_path):
    from snake_pin.run_folder import record_outputs

    out = tmp_path / "run"
    status, _, err = _main(capsys, "simulate", "--design", "paper", *QUICK, "--out", out)
    assert status == 0, err
    first = (out / "trajectory.npz").read_bytes()
    status, _, err = _main(capsys, "simulate", "--design", "paper", *QUICK, "--out", out)
    assert status == 1 and str(out) in err and "--overwrite" in err
    assert len(err.splitlines()) == 1 and (out / "trajectory.npz").read_bytes() == first
    (out / "run.gif").write_bytes(b"GIF89a")  # a video of the old run, listed like show's
    record_outputs(out, [out / "run.gif"])
    status, _, err = _main(capsys, "simulate", "--design", "paper", *QUICK, "--alpha", "20",
                           "--out", out, "--overwrite")  # fmt: skip
    assert status == 0, err
    assert not (out / "run.gif").exists()
    listed = json.loads((out / MANIFEST).read_text())["outputs"]
    assert {"trajectory.npz", "summary.json", "fig7_path.png"} <= set(listed)
    assert sorted(p.name for p in out.iterdir()) == sorted([MANIFEST, *listed])


@pytest.mark.slow
def test_paper_section6_follows_the_same_rule(tmp_path):
    out = tmp_path / "ci"
    cmd = [sys.executable, str(REPO / "examples" / "paper_section6.py"), "--t-final", "0.2",
           "--no-progress", "--out", str(out)]  # fmt: skip
    first = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=REPO)
    assert first.returncode == 0, first.stderr
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=REPO)
    assert again.returncode == 1 and "--overwrite" in again.stderr
    third = subprocess.run(cmd + ["--overwrite"], capture_output=True, text=True, timeout=300,
                           cwd=REPO)  # fmt: skip
    assert third.returncode == 0, third.stderr
    assert (out / MANIFEST).is_file()


@pytest.mark.slow
def test_a_replay_written_into_a_run_folder_goes_with_the_run(capsys, tmp_path):
    pytest.importorskip("meshcat")
    out = tmp_path / "run"
    assert _main(capsys, "simulate", "--design", "paper", *QUICK, "--out", out)[0] == 0
    status, _, err = _main(capsys, "show", out / "trajectory.npz", "--html", out / "replay.html")
    assert status == 0, err
    assert "replay.html" in json.loads((out / MANIFEST).read_text())["outputs"]
    status, _, err = _main(capsys, "simulate", "--design", "paper", *QUICK, "--out", out,
                           "--overwrite")  # fmt: skip
    assert status == 0, err
    assert not (out / "replay.html").exists()


@pytest.mark.slow
def test_the_live_viewer_prints_its_url_once(tmp_path):
    """Issue 21 item 8: meshcat's own 'You can open the visualizer...' line and show's
    'meshcat viewer: open URL' gave the URL twice."""
    pytest.importorskip("meshcat")
    import numpy as np

    import snake_pin

    snake = snake_pin.load("paper")
    t = np.linspace(0.0, 1.0, 11)
    x = np.tile(snake.straight_state(0.0), (t.size, 1))
    traj = snake_pin.Trajectory(t=t, x=x, xdot=np.zeros_like(x), z=np.zeros((t.size, 0)))
    path = traj.save(tmp_path / "still.npz")
    run = subprocess.run(
        [sys.executable, "-m", "snake_control.cli", "show", str(path), "--design", "paper",
         "--speed", "100", "--wait", "0"],
        capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert run.stdout.count("http://") == 1, run.stdout
    assert "meshcat viewer: open http://127.0.0.1:" in run.stdout
