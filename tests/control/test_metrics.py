"""Tests of snake_control.metrics.mean_forward_speed, the one forward-speed metric."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snake_control.metrics import mean_forward_speed, path_following_summary
from snake_pin import SnakePinError, StateLayout, Trajectory, TrajectoryMeta

N_LINKS = 4
V = 0.1  # [m/s] the CM's speed along the path
A = 0.03  # [m] amplitude of the gait's oscillation along the path
W = math.pi  # [rad/s] its frequency
B = 0.2  # [m] amplitude of the oscillation across the path


def synthetic(direction=(1.0, 0.0), t_final=40.0, dt=0.05, meta_direction=None, signals=None):
    """A run whose CM moves as p(t) = p0 + (V t + A sin(W t)) d + B cos(W t) n."""
    t = np.linspace(0.0, t_final, round(t_final / dt) + 1)
    d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    n = np.array([-d[1], d[0]])
    p0 = np.array([0.2, 1.0])
    lay = StateLayout(N_LINKS)
    x = np.zeros((t.size, lay.size))
    x[:, lay.q] = 0.3 * np.sin(W * t)[:, None]  # joints: irrelevant to the speed
    x[:, lay.p] = p0 + np.outer(V * t + A * np.sin(W * t), d) + np.outer(B * np.cos(W * t), n)
    meta = TrajectoryMeta()
    if meta_direction is not None:
        meta = TrajectoryMeta(controller={"guidance": {"direction": list(meta_direction)}})
    return Trajectory(
        t=t, x=x, xdot=np.zeros_like(x), z=np.zeros((t.size, 2)), signals=signals or {}, meta=meta
    )


def exact(t_a, t_b):
    """Displacement along the path over time, from the closed form of p(t)."""
    return (V * (t_b - t_a) + A * (math.sin(W * t_b) - math.sin(W * t_a))) / (t_b - t_a)


def test_whole_run_of_full_periods_is_the_drift_speed():
    traj = synthetic()  # 40 s = 20 periods: the oscillation cancels
    assert mean_forward_speed(traj) == pytest.approx(V, rel=1e-12)


def test_window_uses_its_first_and_last_samples():
    traj = synthetic()
    # samples every 0.05 s: the window [10.23, 17.52] holds 10.25 .. 17.50
    got = mean_forward_speed(traj, t_start=10.23, t_end=17.52)
    assert got == pytest.approx(exact(10.25, 17.5), rel=1e-12)
    assert abs(got - V) > 1e-3  # the oscillation does count over a partial period
    # open-ended windows
    assert mean_forward_speed(traj, t_start=10.23) == pytest.approx(exact(10.25, 40.0), rel=1e-12)
    assert mean_forward_speed(traj, t_end=17.52) == pytest.approx(exact(0.0, 17.5), rel=1e-12)


@pytest.mark.parametrize("scale", [1.0, 2.5])
def test_along_an_inclined_path_motion_across_it_does_not_count(scale):
    angle = math.radians(30.0)
    d = (math.cos(angle), math.sin(angle))
    traj = synthetic(direction=d, meta_direction=(scale * d[0], scale * d[1]))
    assert mean_forward_speed(traj) == pytest.approx(V, rel=1e-12)
    got = mean_forward_speed(traj, t_start=3.01, t_end=8.72)
    assert got == pytest.approx(exact(3.05, 8.7), rel=1e-12)
    # the same run measured against the world x-axis (no direction recorded) is slower
    plain = synthetic(direction=d)
    assert mean_forward_speed(plain) == pytest.approx(V * math.cos(angle), rel=1e-12)


def test_backwards_and_too_short():
    traj = synthetic(meta_direction=(-1.0, 0.0))
    assert mean_forward_speed(traj) == pytest.approx(-V, rel=1e-12)
    assert mean_forward_speed(traj, t_start=39.99) is None  # one sample
    assert mean_forward_speed(traj, t_start=50.0) is None  # none
    assert mean_forward_speed(traj, t_start=20.0, t_end=10.0) is None
    with pytest.raises(SnakePinError, match="path direction"):
        mean_forward_speed(synthetic(meta_direction=(0.0, 0.0)))


def test_the_summary_reports_the_same_metric():
    t_n = 801
    signals = {
        k: np.zeros(t_n) for k in ("theta_error", "cross_track_error", "sum_beta", "f_theta")
    }
    signals["q_error"] = np.zeros((t_n, N_LINKS - 1))
    signals["cross_track_error"] = np.ones(t_n)
    traj = synthetic(signals=signals)
    summary = path_following_summary(traj)
    assert summary["mean_forward_speed_m_per_s"] == pytest.approx(V, rel=1e-12)
    assert summary["forward_distance_m"] == pytest.approx(V * 40.0, rel=1e-12)
