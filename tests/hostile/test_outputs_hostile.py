"""Hostile output targets (issue 22, High items 3 and 7, Low item; issue 21 item 9).

Every writer (snake_pin.io) refuses a device, FIFO, socket, folder or symbolic link
before writing anything; a full disk or an unwritable folder is an OutputError naming
the user's path; ``urdf -o`` is atomic; the sweep's lock file is opened without
following a link and is removed when the sweep ends. No test writes to /dev/null or
/dev/full: the devices are made with os.mknod in tmp_path, the FIFOs with os.mkfifo.
"""

from __future__ import annotations

import contextlib
import errno
import os
import socket
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import snake_pin
from snake_control.errors import ExperimentError, TableLockedError
from snake_pin.errors import OutputError, SnakePinError
from snake_pin.io import atomic_output, atomic_write, atomic_write_text, open_regular

REPO = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "snake_control.cli"]
SMALL_TOML = REPO / "examples" / "sweeps" / "small.toml"
ROOT = hasattr(os, "geteuid") and os.geteuid() == 0
needs_root = pytest.mark.skipif(not ROOT, reason="needs root (mknod, mount)")


def _fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


def _null_device(path: Path) -> Path:
    os.mknod(path, 0o666 | stat.S_IFCHR, os.makedev(1, 3))  # a private /dev/null
    return path


def _socket(path: Path) -> Path:
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.bind(str(path))
    s.close()
    return path


def _kind(path: Path) -> int:
    return stat.S_IFMT(os.lstat(path).st_mode)


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp") or ".tmp." in p.name)


def _writers():
    def write(path):
        atomic_write(path, lambda fh: fh.write(b"new"), binary=True)

    def text(path):
        atomic_write_text(path, "new")

    def output(path):
        with atomic_output(path) as tmp:
            tmp.write_text("new")

    return {"atomic_write": write, "atomic_write_text": text, "atomic_output": output}


WRITERS = _writers()


def _targets(tmp_path: Path) -> dict[str, Path]:
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    targets = {"fifo": _fifo(tmp_path / "pipe.html"), "folder": tmp_path / "dir.html"}
    targets["folder"].mkdir()
    link = tmp_path / "link.html"
    link.symlink_to(victim)
    targets["symlink"] = link
    if len(str(tmp_path / "sock.html")) < 100:  # AF_UNIX path limit
        targets["socket"] = _socket(tmp_path / "sock.html")
    if ROOT:
        targets["char_device"] = _null_device(tmp_path / "null.html")
    return targets


@pytest.mark.parametrize("writer", sorted(WRITERS))
def test_every_writer_refuses_a_device_fifo_socket_folder_or_link(tmp_path, writer):
    targets = _targets(tmp_path)
    before = {name: (_kind(p), os.lstat(p).st_ino) for name, p in targets.items()}
    for name, target in targets.items():
        with pytest.raises(OutputError) as info:
            WRITERS[writer](target)
        assert isinstance(info.value, SnakePinError) and isinstance(info.value, OSError)
        assert info.value.path == str(target) and str(target) in str(info.value), name
        assert ".tmp" not in str(info.value)
    after = {name: (_kind(p), os.lstat(p).st_ino) for name, p in targets.items()}
    assert after == before  # each node is still what it was, the same inode
    assert (tmp_path / "victim.txt").read_text() == "precious"  # the link was not followed
    assert _leftovers(tmp_path) == []


def test_a_regular_file_and_a_new_path_are_still_written(tmp_path):
    old = tmp_path / "old.txt"
    old.write_text("old")
    old.chmod(0o640)
    atomic_write_text(old, "new")
    assert old.read_text() == "new" and stat.S_IMODE(old.stat().st_mode) == 0o640
    atomic_write_text(tmp_path / "sub" / "new.txt", "fresh")
    assert (tmp_path / "sub" / "new.txt").read_text() == "fresh"


def test_open_regular_refuses_a_planted_link_and_a_fifo(tmp_path):
    victim = tmp_path / "victim"
    link = tmp_path / "t.csv.lock"
    link.symlink_to(victim)
    for target in (link, _fifo(tmp_path / "pipe")):
        with pytest.raises(OutputError, match="symbolic link|FIFO"):
            open_regular(target, os.O_RDWR | os.O_CREAT)
    assert not victim.exists()  # the link was not followed, nothing created behind it
    fd = open_regular(tmp_path / "plain", os.O_RDWR | os.O_CREAT)
    os.close(fd)


@contextlib.contextmanager
def _tmpfs(folder: Path, options: str = "size=64k"):
    folder.mkdir()
    run = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)],
                         capture_output=True, text=True, timeout=30)  # fmt: skip
    if run.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {run.stderr.strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True, timeout=30)


def _fill(folder: Path) -> None:
    """Fill a small file system to the last byte."""
    with open(folder / "filler", "wb", buffering=0) as fh, contextlib.suppress(OSError):
        while True:
            fh.write(b"\0" * 512)


@needs_root
@pytest.mark.parametrize("writer", sorted(WRITERS))
def test_a_full_disk_names_the_target_and_keeps_the_old_file(tmp_path, writer):
    with _tmpfs(tmp_path / "small") as small:
        target = small / "out.html"
        target.write_text("old and valid")
        _fill(small)
        big = "x" * 200_000
        with pytest.raises(OutputError) as info:
            if writer == "atomic_output":
                with atomic_output(target) as tmp:
                    tmp.write_text(big)
            elif writer == "atomic_write":
                atomic_write(target, lambda fh: fh.write(big.encode()), binary=True)
            else:
                atomic_write_text(target, big)
        assert info.value.errno == errno.ENOSPC and info.value.path == str(target)
        assert str(info.value) == f"{target}: cannot write: {os.strerror(errno.ENOSPC)}"
        assert target.read_text() == "old and valid"
        assert _leftovers(small) == []


@needs_root
def test_a_read_only_folder_names_the_target(tmp_path):
    with _tmpfs(tmp_path / "ro", "ro,size=64k") as ro:
        with pytest.raises(OutputError) as info:
            atomic_write_text(ro / "out.json", "{}")
        assert info.value.errno == errno.EROFS
        assert str(info.value) == f"{ro / 'out.json'}: cannot write: {os.strerror(errno.EROFS)}"


# --------------------------------------------------------------------------- CLI


def _cli(*args, timeout: float = 120) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL, env=env, cwd=REPO)  # fmt: skip


def _refused(run: subprocess.CompletedProcess, target: Path, kind: str) -> None:
    assert run.returncode == 1, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    assert lines[0] == (
        f"snake-pin: error: {target}: is {kind}; only a regular file or a new path is written"
    )


def _trajectory(path: Path) -> Path:
    n = 11
    zeros = np.zeros((n, 6))
    names = np.array([], dtype=str)
    np.savez(path, t=np.linspace(0.0, 1.0, n), x=zeros, xdot=zeros, z=np.zeros((n, 0)),
             state_names=names, meta=np.array("{}"))  # fmt: skip
    return path


def test_urdf_o_refuses_a_fifo(tmp_path):
    target = _fifo(tmp_path / "snake.urdf")
    _refused(_cli("urdf", "--design", "paper", "-o", target), target, "a FIFO (named pipe)")
    assert stat.S_ISFIFO(os.lstat(target).st_mode)


@needs_root
def test_urdf_o_refuses_a_char_device(tmp_path):
    target = _null_device(tmp_path / "null")
    _refused(_cli("urdf", "--design", "paper", "-o", target), target, "a character device")
    assert stat.S_ISCHR(os.lstat(target).st_mode)


@pytest.mark.parametrize("option, name", [("--html", "replay.html"), ("--video", "replay.mp4")])
def test_show_refuses_a_fifo_before_rendering(tmp_path, option, name):
    traj = _trajectory(tmp_path / "ok.npz")
    target = _fifo(tmp_path / name)
    run = _cli("show", traj, "--design", "paper", option, target)
    _refused(run, target, "a FIFO (named pipe)")
    assert stat.S_ISFIFO(os.lstat(target).st_mode)


@pytest.mark.slow  # a subprocess that imports the controllers: about 5 s on a busy machine
@pytest.mark.parametrize("name", ["trajectory.npz", "summary.json", "fig7_path.png"])
def test_simulate_refuses_a_fifo_among_its_outputs_before_the_run(tmp_path, name):
    out = tmp_path / "run"
    out.mkdir()
    target = _fifo(out / name)
    run = _cli("simulate", "--design", "paper", "--t-final", "0.5", "--no-progress",
               "--out", out)  # fmt: skip
    _refused(run, target, "a FIFO (named pipe)")
    assert "simulating" not in run.stderr  # refused before the run
    assert sorted(p.name for p in out.iterdir()) == [name]  # nothing else written
    assert stat.S_ISFIFO(os.lstat(target).st_mode)


def test_sweep_refuses_a_fifo_table_without_blocking_on_it(tmp_path):
    target = _fifo(tmp_path / "small.csv")
    run = _cli("sweep", SMALL_TOML, "--out", tmp_path, "--quiet", timeout=60)
    _refused(run, target, "a FIFO (named pipe)")
    assert stat.S_ISFIFO(os.lstat(target).st_mode)
    assert not (tmp_path / "small.csv.lock").exists()


def test_sweep_refuses_a_planted_lock_link(tmp_path):
    victim = tmp_path / "victim"
    lock = tmp_path / "small.csv.lock"
    lock.symlink_to(victim)
    run = _cli("sweep", SMALL_TOML, "--out", tmp_path, "--quiet", timeout=60)
    assert run.returncode == 1 and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert f"{lock}: is a symbolic link (to {victim}), not followed" in run.stderr
    assert not victim.exists() and lock.is_symlink()
    assert not (tmp_path / "small.csv").exists()  # refused before any run


def test_parquet_table_refuses_a_fifo_before_any_run(tmp_path):
    from snake_control.experiments import RunSpec, run_experiments

    target = _fifo(tmp_path / "t.parquet")
    with pytest.raises(OutputError, match="FIFO"):
        run_experiments([RunSpec(t_final=0.5)], out=target, progress=False)
    assert stat.S_ISFIFO(os.lstat(target).st_mode) and not (tmp_path / "t.csv").exists()


# --------------------------------------------------------------------------- urdf -o


@needs_root
def test_urdf_o_on_a_full_disk_keeps_the_valid_file(tmp_path):
    with _tmpfs(tmp_path / "small") as small:
        target = snake_pin.write_urdf(snake_pin.PAPER_DESIGN, small / "snake.urdf")
        valid = target.read_text()
        _fill(small)
        run = _cli("urdf", "--n-links", "40", "--link-length", "0.1", "--link-mass", "1",
                   "--link-inertia", "0.001", "-o", target)  # fmt: skip
        assert run.returncode == 1 and "Traceback" not in run.stderr, run.stderr
        assert run.stderr.strip() == (
            f"snake-pin: error: {target}: cannot write: {os.strerror(errno.ENOSPC)}"
        )
        assert target.read_text() == valid
        assert _leftovers(small) == []


@needs_root
def test_write_urdf_on_a_full_disk_keeps_the_valid_file(tmp_path):
    with _tmpfs(tmp_path / "small") as small:
        target = snake_pin.write_urdf(snake_pin.PAPER_DESIGN, small / "snake.urdf")
        valid = target.read_text()
        _fill(small)
        design = snake_pin.get_design("tapered6")
        with pytest.raises(OutputError, match="No space left"):
            snake_pin.write_urdf(design, target)
        assert target.read_text() == valid and _leftovers(small) == []


# --------------------------------------------------------------------------- sweep lock


def test_a_finished_sweep_leaves_no_lock_file(tmp_path):
    from snake_control.experiments import RunSpec, read_csv, run_experiments

    out = tmp_path / "t.csv"
    table = run_experiments([RunSpec(t_final=0.5)], out=out, progress=False)
    assert len(table) == 1 and len(read_csv(out)) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv"]


def test_a_failed_sweep_leaves_no_lock_file(tmp_path):
    from snake_control.experiments import RunSpec, run_experiments

    out = tmp_path / "t.csv"
    out.write_text("run_id,other\n")  # another table: refused after taking the lock
    with pytest.raises(ExperimentError, match="other columns"):
        run_experiments([RunSpec(t_final=0.5)], out=out, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv"]


def test_lock_is_removed_by_its_holder_and_one_writer_rule_holds(tmp_path):
    from snake_control.experiments.files import TableLock

    table = tmp_path / "t.csv"
    lock = tmp_path / "t.csv.lock"
    with TableLock(table):
        assert lock.is_file()
        with pytest.raises(TableLockedError, match=r"t\.csv\.lock"):
            TableLock(table).__enter__()
        assert lock.is_file()  # a refused writer removes nothing
    assert not lock.exists()
    with TableLock(table):  # and the next writer can lock again
        assert lock.is_file()
    assert not lock.exists()


def test_a_writer_that_locked_a_removed_file_retries_on_the_new_one(tmp_path, monkeypatch):
    """The race: B opens the lock file, A finishes (removes it, unlocks), B's flock then
    succeeds on the removed file. B must see that and lock the file now at the path, so
    that a third writer C is refused (not given a lock of its own)."""
    from snake_control.experiments import files

    table = tmp_path / "t.csv"
    a = files.TableLock(table).__enter__()
    real_open = files.open_regular
    opened = []

    def open_then_a_finishes(path, flags, mode=0o666):
        fd = real_open(path, flags, mode)
        opened.append(os.fstat(fd).st_ino)
        if len(opened) == 1:
            a.__exit__(None, None, None)
        return fd

    monkeypatch.setattr(files, "open_regular", open_then_a_finishes)
    b = files.TableLock(table).__enter__()
    monkeypatch.setattr(files, "open_regular", real_open)
    try:
        assert len(opened) == 2  # one retry, on a new file
        assert os.fstat(b._fd).st_ino == os.lstat(files.lock_path(table)).st_ino
        with pytest.raises(TableLockedError):
            files.TableLock(table).__enter__()
    finally:
        b.__exit__(None, None, None)
    assert not files.lock_path(table).exists()


@needs_root
@pytest.mark.slow  # matplotlib, ffmpeg and a model load: about 6 s
def test_video_on_a_full_disk_names_the_target_not_ffmpeg_s_temporary_file(tmp_path):
    pytest.importorskip("matplotlib")
    pytest.importorskip("imageio_ffmpeg")
    from snake_pin.viz import write_video

    snake = snake_pin.load("paper")
    times = np.linspace(0.0, 0.5, 6)
    xs = np.zeros((len(times), snake.layout.size))
    with _tmpfs(tmp_path / "small") as small:
        target = small / "run.mp4"
        target.write_bytes(b"old video")
        _fill(small)
        with pytest.raises(OutputError) as info:
            write_video(snake, times, xs, target, fps=10, dpi=20)
        assert str(info.value).startswith(f"{target}: cannot write: ffmpeg failed")
        assert ".tmp" not in str(info.value)
        assert target.read_bytes() == b"old video" and _leftovers(small) == []


def test_atomic_output_names_the_target_of_a_missing_folder(tmp_path):
    target = tmp_path / "missing" / "replay.html"
    with pytest.raises(OutputError) as info, atomic_output(target) as tmp:
        tmp.write_text("never")
    assert str(info.value) == f"{target}: cannot write: {os.strerror(errno.ENOENT)}"
    assert not target.parent.exists()  # its folder is not created (as open() would not)
