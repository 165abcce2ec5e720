"""examples/study_guidance.py: its measurements on closed forms, and the quick study end to end."""

from __future__ import annotations

import csv
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

SCRIPT = Path(__file__).resolve().parents[2] / "examples" / "study_guidance.py"


@pytest.fixture(scope="module")
def study():
    spec = importlib.util.spec_from_file_location("study_guidance", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_lap_times_of_a_uniform_circle(study):
    # CM at angular rate w about (1, -2), starting at angle 0.3: laps of 2 pi / w each
    w = 2 * math.pi / 37.0
    t = np.arange(0.0, 200.0, 0.01)
    p = np.column_stack([1 + 2 * np.cos(0.3 + w * t), -2 + 2 * np.sin(0.3 + w * t)])
    laps = study.lap_times(t, p, (1.0, -2.0))
    # crossings of 2 pi k at t_k = (2 pi k - 0.3) / w, k = 1..5 (t < 200): four full laps
    assert len(laps) == 4
    np.testing.assert_allclose(laps, 37.0, atol=0.011)  # the 0.01 s sampling
    # clockwise: no counter-clockwise lap is counted
    assert study.lap_times(t, p[::-1], (1.0, -2.0)) == []


def test_switch_times_time_below_and_offset(study):
    t = np.arange(0.0, 10.0, 0.5)
    seg = np.where(t < 3.0, 0, np.where(t < 7.5, 1, 2))
    np.testing.assert_array_equal(study.switch_times(t, seg), [3.0, 7.5])
    e = 0.5 * np.exp(-t)  # below 1 cm from t > ln(50) = 3.91 s: the first sample is 4.0
    assert study.time_below(t, e, 0.01) == 4.0
    assert study.time_below(t, np.full_like(t, 0.02), 0.01) is None
    assert study.time_below(t, np.zeros_like(t), 0.01) == 0.0
    mean, peak = study.current_offset(t, 0.2 + 0.1 * np.sin(t), window=2.0)
    late = t >= 7.5
    assert mean == pytest.approx(np.mean(0.2 + 0.1 * np.sin(t[late])), abs=1e-15)
    assert peak == pytest.approx(np.max(0.2 + 0.1 * np.sin(t[late])), abs=1e-15)


def test_course_corner_measurements(study):
    """theta_ref's jump at the switch is gamma_new - atan(e_new / Delta) minus the old
    segment's gamma_old - atan(e_old / Delta), e from the CM and the segments' lines."""
    cfg = study.config(quick=True)
    row, traj = study.run_course("paper", cfg)
    pts = np.asarray(cfg["COURSE"])
    assert len(row["switch_times"]) >= 1
    ts = row["switch_times"][0]
    k = int(np.searchsorted(traj.t, ts))

    def los(seg, p):
        a, b = pts[seg], pts[seg + 1]
        d = (b - a) / np.hypot(*(b - a))
        e = -d[1] * (p[0] - a[0]) + d[0] * (p[1] - a[1])
        return math.atan2(d[1], d[0]) - math.atan(e / study.LOOK_AHEAD)

    theta_ref = traj.signals["theta_ref"]
    assert theta_ref[k - 1] == pytest.approx(los(0, traj.p[k - 1]), abs=1e-9)
    assert theta_ref[k] == pytest.approx(los(1, traj.p[k]), abs=1e-9)
    jump = abs(los(1, traj.p[k]) - los(0, traj.p[k - 1]))
    assert row["max_theta_ref_jump_rad"] == pytest.approx(jump, abs=1e-9)
    after = (traj.t >= ts) & (traj.t < ts + cfg["SWITCH_WINDOW"])
    assert row["peak_abs_phi_o_after_switch_rad"] == np.max(np.abs(traj.z[after, 0]))
    assert row["peak_head_error_after_switch_rad"] == np.max(
        np.abs(traj.signals["theta_error"][after])
    )


def test_quick_study_end_to_end(study, tmp_path, capsys):
    assert study.main(["--quick", "--out", str(tmp_path)]) == 0
    with open(tmp_path / "guidance.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["study"], r["guidance"], r["design"]) for r in rows] == [
        ("current", "los", "paper"),
        ("current", "ilos", "paper"),
        ("circle", "los", "paper"),
        ("course", "los", "paper"),
    ]
    assert all(r["status"] == "ok" for r in rows)
    assert [float(r["t_final_s"]) for r in rows] == [8.0, 8.0, 8.0, 8.0]
    u = float(rows[0]["speed_along_path_m_per_s"])  # LOS's offset Delta V_c / u, measured u
    assert float(rows[0]["predicted_los_offset_m"]) == pytest.approx(
        1.5 * study.CURRENT[1] / u, rel=1e-12
    )
    assert rows[1]["predicted_los_offset_m"] == ""  # LOS only
    assert rows[1]["sigma_m_per_s"] == "0.1" and rows[0]["sigma_m_per_s"] == ""
    assert float(rows[1]["y_int_final_s"]) > 0  # the current pushes +y: e > 0, y_int grows
    assert float(rows[3]["max_theta_ref_jump_rad"]) > 1.0  # the course turns 90 degrees
    png = (tmp_path / "guidance.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    out = capsys.readouterr().out
    assert "current  los  Delta=1.5" in out and "course   paper" in out
