"""Crafted trajectory files and outputs (issue 13, items 10-11): named errors, no traceback,
bounded work, and outputs that are replaced whole or not at all."""

from __future__ import annotations

import json
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import snake_pin
from snake_pin import SnakePinError, Trajectory

REPO = Path(__file__).resolve().parents[2]


def _npz(path: Path, **arrays) -> Path:
    np.savez(path, **arrays)
    return path


def _good(n: int = 11) -> dict:
    t = np.linspace(0.0, 1.0, n)
    return {"t": t, "x": np.zeros((n, 6)), "xdot": np.zeros((n, 6)), "z": np.zeros((n, 0)),
            "state_names": np.array([], dtype=str), "meta": np.array("{}")}  # fmt: skip


CRAFTED = {
    "x_one_dimensional": dict(_good(), x=np.zeros(11)),
    "xdot_of_another_shape": dict(_good(), xdot=np.zeros((10, 6))),
    "z_without_its_names": dict(_good(), z=np.zeros((11, 2))),
    "signal_of_another_length": dict(_good(), theta_ref=np.zeros(3)),
    "meta_not_json": dict(_good(), meta=np.array("{not json")),
    "meta_a_list": dict(_good(), meta=np.array("[1, 2]")),
    "meta_unknown_entry": dict(_good(), meta=np.array(json.dumps({"evil": 1}))),
    "controller_not_a_dict": dict(_good(), meta=np.array(json.dumps({"controller": "los"}))),
    "meta_nested_200k_deep": dict(_good(), meta=np.array("[" * 200_000 + "]" * 200_000)),
    "missing_t": {k: v for k, v in _good().items() if k != "t"},
}


@pytest.mark.parametrize("case", sorted(CRAFTED))
def test_crafted_trajectory_is_a_named_error(case, tmp_path):
    path = _npz(tmp_path / f"{case}.npz", **CRAFTED[case])
    with pytest.raises(SnakePinError, match="cannot read trajectory"):
        Trajectory.load(path)


def test_not_an_archive_and_a_truncated_one(tmp_path):
    (tmp_path / "text.npz").write_text("hello")
    good = _npz(tmp_path / "good.npz", **_good())
    data = good.read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    for name in ("text.npz", "cut.npz", "missing.npz"):
        with pytest.raises(SnakePinError, match="cannot read trajectory"):
            Trajectory.load(tmp_path / name)
    assert zipfile.is_zipfile(good) and Trajectory.load(good).t.shape == (11,)


def test_the_cli_reports_a_crafted_file_in_one_line(tmp_path, capsys):
    from snake_control.cli import main

    path = _npz(tmp_path / "bad.npz", **CRAFTED["meta_nested_200k_deep"])
    code = main(["show", str(path), "--html", str(tmp_path / "r.html")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and err[0].startswith("snake-pin: error: ")
    assert not (tmp_path / "r.html").exists()


def _fail_on_write(monkeypatch, module, name):
    """Make the writer fail halfway, as a full disk would."""
    real = getattr(module, name)

    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(module, name, broken)
    return real


def test_a_failed_trajectory_write_keeps_the_old_file(tmp_path, monkeypatch):
    snake = snake_pin.load("paper")
    traj = Trajectory(**{k: v for k, v in _good().items() if k not in ("state_names", "meta")})
    path = traj.save(tmp_path / "run.npz")
    before = path.read_bytes()
    _fail_on_write(monkeypatch, np, "savez_compressed")
    with pytest.raises(OSError):
        traj.save(path)
    assert path.read_bytes() == before  # the old file, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.npz"]  # no temporary left
    assert snake.n_links == 4


def test_figures_and_urdfs_are_written_atomically(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.figure

    urdf = snake_pin.write_urdf(snake_pin.PAPER_DESIGN, tmp_path / "paper.urdf")
    text = urdf.read_text()
    assert text == snake_pin.urdf_string(snake_pin.PAPER_DESIGN)

    def broken(self, fname, *args, **kwargs):
        Path(fname).write_bytes(b"\x89PNG half")  # a partial file, then the disk fills
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", broken)
    from snake_control.figures import plot_paper_figures

    sys.path.insert(0, str(REPO / "examples"))
    import paper_section6 as ps6

    _, _, traj = ps6.run(t_final=1.0, progress=False)
    (tmp_path / "fig3_compensator.png").write_bytes(b"old figure")
    with pytest.raises(OSError):
        plot_paper_figures(traj, tmp_path)
    assert (tmp_path / "fig3_compensator.png").read_bytes() == b"old figure"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary
