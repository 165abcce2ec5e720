"""Metrics on any path (snake_control.metrics) against closed forms on synthetic runs:
cross-track error, along-track progress (unwrapped over laps) and speed, convergence time,
ultimate error, joint work (net and positive) and the cost of transport."""

from __future__ import annotations

import math

import numpy as np
import pytest

import snake_pin
from snake_control.metrics import (
    G,
    along_track_progress,
    along_track_speed,
    convergence_time,
    cost_of_transport,
    joint_work,
    path_cross_track_error,
    path_following_summary,
    path_of,
    total_mass_of,
)
from snake_control.paths import Circle, Line, Spline, Waypoints
from snake_pin import SnakePinError, StateLayout, Trajectory, TrajectoryMeta
from snake_pin.simulation import plant_record

N_LINKS = 4
R = 1.5  # [m] circle radius
V = 0.2  # [m/s] speed along the circle
B0, TAU = 0.3, 8.0  # [m], [s] the cross-track error B0 exp(-t/TAU)
A_Q, W = 0.4, math.pi  # [rad], [rad/s] joint motion q_i = A_Q sin(W t)
K_TAU = 0.7  # [N m] torque amplitude
PHASES = np.array([0.3, 1.2, 2.5])  # [rad] torque phase lead of each joint


@pytest.fixture(scope="module")
def paper():
    return snake_pin.load("paper")


def make(t, p, *, guidance=None, plant=None, tau=None, qdot=None, signals=None):
    lay = StateLayout(N_LINKS)
    x = np.zeros((t.size, lay.size))
    xdot = np.zeros_like(x)
    x[:, lay.p] = p
    if qdot is not None:
        xdot[:, lay.q] = qdot
    sig = dict(signals or {})
    if tau is not None:
        sig["tau"] = tau
    meta = TrajectoryMeta(controller={"guidance": guidance or {}}, plant=plant or {})
    return Trajectory(t=t, x=x, xdot=xdot, z=np.zeros((t.size, 2)), signals=sig, meta=meta)


def circle_run(t, clockwise=False, center=(0.5, -0.2)):
    """CM on a circle travelled at V (the path's sense unless ``clockwise`` differs), radius
    R - e(t) with e(t) = B0 exp(-t/TAU): the path error is +e (left: inside, CCW)."""
    c = np.asarray(center)
    e = B0 * np.exp(-t / TAU)
    ang = 0.25 + V * t / R
    r = R - e
    p = c + r[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    path = Circle(center=center, radius=R, clockwise=clockwise)
    return make(t, p, guidance={"path": path.describe()}), e, path


def test_circle_error_progress_laps_and_speed():
    t = np.linspace(0.0, 2.6 * 2 * math.pi * R / V, 3001)  # 2.6 laps
    traj, e, path = circle_run(t)
    assert path_of(traj) == path
    np.testing.assert_allclose(path_cross_track_error(traj), e, atol=1e-12)
    s = along_track_progress(traj)
    np.testing.assert_allclose(s - s[0], V * t, rtol=0, atol=1e-9)  # unwrapped: 2.6 laps
    assert s[0] == pytest.approx(0.25 * R, abs=1e-12)
    assert along_track_speed(traj) == pytest.approx(V, rel=1e-12)
    assert along_track_speed(traj, t_start=10.0, t_end=20.0) == pytest.approx(V, rel=1e-9)
    # the same motion against the clockwise circle: backwards, e changes sign
    back, _, _ = circle_run(t, clockwise=True)
    np.testing.assert_allclose(path_cross_track_error(back), -e, atol=1e-12)
    assert along_track_speed(back) == pytest.approx(-V, rel=1e-12)


def test_convergence_time_and_ultimate_error():
    t = np.linspace(0.0, 60.0, 1201)  # 0.05 s
    traj, e, _ = circle_run(t)
    tol = 0.01
    t_star = TAU * math.log(B0 / tol)  # |e| = tol exactly
    got = convergence_time(t, path_cross_track_error(traj), tol)
    assert t_star <= got < t_star + 0.05 + 1e-12
    assert convergence_time(t, e, 1.0) == 0.0  # always inside
    assert convergence_time(t, e, 1e-6) is None  # still outside at the end
    bumped = e.copy()
    bumped[600] = 0.05  # a later excursion restarts the clock
    assert convergence_time(t, bumped, tol) == pytest.approx(t[601])
    signals = {k: np.zeros(t.size) for k in ("theta_error", "cross_track_error", "sum_beta")}
    signals["q_error"] = np.zeros((t.size, N_LINKS - 1))
    traj.signals = signals
    summary = path_following_summary(traj, path_tolerance=tol)
    assert summary["path_convergence_time_s"] == got
    # ultimate: max |e| over the last 20% (t >= 48 s), the first sample of the window
    assert summary["ultimate_cross_track_error_m"] == pytest.approx(
        B0 * math.exp(-48.0 / TAU), rel=1e-10
    )
    assert summary["initial_cross_track_error_m"] == pytest.approx(B0, rel=1e-12)
    assert summary["final_cross_track_error_m"] == pytest.approx(B0 * math.exp(-60 / TAU))
    assert summary["path_type"] == "Circle"
    assert summary["along_track_distance_m"] == pytest.approx(V * 60.0, rel=1e-10)
    assert summary["path_laps"] == pytest.approx(V * 60.0 / (2 * math.pi * R), rel=1e-10)
    assert summary["along_track_speed_m_per_s"] == pytest.approx(V, rel=1e-10)
    # no tau, no plant record: no energy figures
    assert (
        summary["joint_work_net_J"] is None and summary["cost_of_transport_dimensionless"] is None
    )


def test_waypoints_error_is_to_the_nearest_segment():
    """Around a corner of (0,0)-(2,0)-(2,2): the CM cuts the corner on the quarter circle of
    radius 0.5 about (1.5, 0.5); its distance to the polyline (the nearest segment) is
    0.5 - |p - corner_centre| ... computed here segment by segment."""
    wp = Waypoints(points=((0.0, 0.0), (2.0, 0.0), (2.0, 2.0)))
    t = np.linspace(0.0, 1.0, 101)
    ang = -math.pi / 2 + t * math.pi / 2
    p = np.array([1.5, 0.5]) + 0.3 * np.column_stack([np.cos(ang), np.sin(ang)])
    traj = make(t, p, guidance={"path": wp.describe()})
    e = path_cross_track_error(traj)
    # distance to segment 0 is p_y (left of +x), to segment 1 is 2 - p_x (left of +y)
    expected = np.minimum(p[:, 1], 2.0 - p[:, 0])
    np.testing.assert_allclose(e, expected, atol=1e-12)
    s = along_track_progress(traj)
    seg0 = p[:, 1] <= 2.0 - p[:, 0]
    np.testing.assert_allclose(s[seg0], p[seg0, 0], atol=1e-12)
    np.testing.assert_allclose(s[~seg0], 2.0 + p[~seg0, 1], atol=1e-12)


def test_closed_spline_laps():
    """Moving along a closed spline's own pieces for 1.5 laps: 1.5 laps of progress."""
    spline = Spline(points=((2.0, 0.0), (0.0, 1.5), (-2.0, 0.0), (0.0, -1.5)), closed=True)
    pieces = spline.kernel()[1]
    k = len(pieces)
    u = np.linspace(0.0, 1.5 * k, 1201)
    piece, frac = np.floor(u).astype(int) % k, u - np.floor(u)
    powers = frac[:, None] ** np.arange(4)
    p = np.column_stack(
        [np.sum(powers * pieces[piece, :4], 1), np.sum(powers * pieces[piece, 4:], 1)]
    )
    traj = make(np.arange(len(u)) * 0.1, p, guidance={"path": spline.describe()})
    np.testing.assert_allclose(path_cross_track_error(traj), 0.0, atol=1e-9)
    s = along_track_progress(traj)
    dense = spline.draw_points(400_000)
    length = np.hypot(*np.diff(np.vstack([dense, dense[:1]]), axis=0).T).sum()
    assert np.all(np.diff(s) > 0)  # unwrapped at the seam
    assert (s[-1] - s[0]) / length == pytest.approx(1.5, rel=1e-6)


def test_old_records_fall_back_to_point_and_direction():
    t = np.linspace(0.0, 10.0, 11)
    p = np.column_stack([0.1 * t, 0.5 + 0.02 * t])
    d = np.array([1.0, 1.0]) / math.sqrt(2)
    o = np.array([1.0, -1.0])
    old = make(t, p, guidance={"point": list(o), "direction": [1.0, 1.0]})
    assert path_of(old) == Line(point=(1.0, -1.0), direction=(1.0, 1.0))
    np.testing.assert_allclose(path_cross_track_error(old), (p - o) @ [-d[1], d[0]], atol=1e-12)
    np.testing.assert_allclose(along_track_progress(old), (p - o) @ d, atol=1e-12)
    assert along_track_speed(old) == pytest.approx((0.1 + 0.02) / math.sqrt(2), rel=1e-12)
    bare = make(t, p)  # no guidance record at all: the x-axis
    assert path_of(bare) == Line()
    np.testing.assert_allclose(path_cross_track_error(bare), p[:, 1], atol=1e-15)


def power_closed_forms(t_final):
    """Net and positive work of P_i = (A_Q W cos W t)(K_TAU cos(W t + phi_i)) over whole
    periods: P_i = (c/2)(cos phi_i + cos(2 W t + phi_i)), c = A_Q W K_TAU; its mean is
    (c/2) cos phi_i and the mean of max(P_i, 0) is (c/2)(a beta + sin beta)/pi with
    a = cos phi_i, beta = arccos(-a)."""
    c = A_Q * W * K_TAU
    a = np.cos(PHASES)
    beta = np.arccos(-a)
    net = t_final * np.sum(c / 2 * a)
    positive = t_final * np.sum(c / 2 * (a * beta + np.sin(beta)) / math.pi)
    return net, positive


def energy_run(paper, t_final=20.0, dt=1e-3):
    t = np.linspace(0.0, t_final, round(t_final / dt) + 1)
    qdot = A_Q * W * np.cos(W * t)[:, None] * np.ones(3)
    tau = K_TAU * np.cos(W * t[:, None] + PHASES)
    p = np.column_stack([0.3 + 0.05 * t, 0.02 * np.sin(W * t)])  # 0.05 m/s along x
    return make(t, p, guidance={"path": Line().describe()}, plant=plant_record(paper), tau=tau,
                qdot=qdot)  # fmt: skip


def test_joint_work_and_cost_of_transport(paper):
    traj = energy_run(paper)
    net, positive = joint_work(traj)
    net_exact, pos_exact = power_closed_forms(20.0)
    assert net_exact < pos_exact  # the third joint is driven back: it returns energy
    assert net == pytest.approx(net_exact, rel=1e-6)
    assert positive == pytest.approx(pos_exact, rel=1e-5)  # trapezoid across the kinks
    mass = total_mass_of(traj)
    assert mass == pytest.approx(paper.total_mass, rel=1e-15) and mass == pytest.approx(1.2)
    cot = cost_of_transport(traj)
    assert cot == pytest.approx(pos_exact / (1.2 * 9.81 * 0.05 * 20.0), rel=1e-5)
    assert G == 9.81
    assert cost_of_transport(traj, mass=2.4) == pytest.approx(cot / 2, rel=1e-12)
    # the summary carries the same numbers
    signals = {k: np.zeros(traj.t.size) for k in ("theta_error", "cross_track_error", "sum_beta")}
    signals["q_error"] = np.zeros((traj.t.size, N_LINKS - 1))
    traj.signals.update(signals)
    summary = path_following_summary(traj)
    assert summary["joint_work_net_J"] == net
    assert summary["joint_work_positive_J"] == positive
    assert summary["total_mass_kg"] == mass
    assert summary["cost_of_transport_dimensionless"] == cot
    assert summary["along_track_distance_m"] == pytest.approx(1.0, rel=1e-12)
    assert summary["path_laps"] is None


def test_energy_needs_tau_and_cot_needs_progress(paper):
    traj = energy_run(paper, t_final=2.0)
    del traj.signals["tau"]
    with pytest.raises(SnakePinError, match="tau"):
        joint_work(traj)
    backwards = energy_run(paper, t_final=2.0)
    backwards.x[:, -2] = 0.3 - 0.05 * backwards.t  # moving back along the path
    assert cost_of_transport(backwards) is None
    assert cost_of_transport(energy_run(paper, 2.0), mass=0.0) is None
    no_plant = energy_run(paper, 2.0)
    no_plant.meta = TrajectoryMeta(controller=no_plant.meta.controller)
    assert total_mass_of(no_plant) is None and cost_of_transport(no_plant) is None


def test_metrics_on_a_recorded_circle_run(paper):
    """A real (short) run on a circle: the path error equals the controller's recorded
    signal (the same closest point), the mass comes from the record, and the energy is
    positive (the gait works against the ground friction)."""
    from snake_control import PathFollowingController
    from snake_control.guidance import LOSGuidance

    path = Circle(radius=1.0)
    ctrl = PathFollowingController(paper, guidance=LOSGuidance(0.5, path=path))
    x0 = paper.straight_state(theta_n=math.pi / 2, p=(1.1, 0.0))
    traj = snake_pin.simulate(paper, ctrl, x0, np.zeros(paper.layout.size), t_final=20.0,
                              dt_sample=0.05)  # fmt: skip
    np.testing.assert_allclose(
        path_cross_track_error(traj), traj.signals["cross_track_error"], atol=1e-15
    )
    summary = path_following_summary(traj)
    assert summary["path_type"] == "Circle" and summary["total_mass_kg"] == pytest.approx(1.2)
    assert summary["along_track_distance_m"] > 0.3
    assert 0 < summary["joint_work_net_J"] <= summary["joint_work_positive_J"]
    assert summary["cost_of_transport_dimensionless"] > 0


@pytest.mark.parametrize("closing", [True, False])
def test_looped_waypoints_laps_and_speed(closing):
    """The CM goes round the README's 4 m square course at V for 1.6 laps: the distance is
    V t (unwrapped at every lap), path_laps 1.6, whether the points close the square or
    the loop closes it (before: the distance fell back at each lap, path_laps None)."""
    side = 4.0  # [m]
    corners = [(0.0, 0.0), (side, 0.0), (side, side), (0.0, side)]
    points = (*corners, corners[0]) if closing else tuple(corners)
    path = Waypoints(points=points, accept_radius=0.3, loop=True)
    assert path.lap_length() == pytest.approx(4 * side, rel=1e-15)
    assert Waypoints(points=points).lap_length() is None  # not looped: an open path
    t = np.linspace(0.0, 1.6 * 4 * side / V, 2001)
    s = (V * t) % (4 * side)  # arc length along the square, closed form of the CM
    leg, u = np.minimum(s // side, 3).astype(int), s % side
    start = np.array(corners)[leg]
    heading = np.array([(1, 0), (0, 1), (-1, 0), (0, -1)], dtype=float)[leg]
    traj = make(t, start + u[:, None] * heading, guidance={"path": path.describe()})
    progress = along_track_progress(traj)
    np.testing.assert_allclose(progress - progress[0], V * t, rtol=0, atol=1e-9)
    assert along_track_speed(traj) == pytest.approx(V, rel=1e-9)
    signals = {k: np.zeros(t.size) for k in ("theta_error", "cross_track_error", "sum_beta")}
    signals["q_error"] = np.zeros((t.size, N_LINKS - 1))
    traj.signals = signals
    summary = path_following_summary(traj)
    assert summary["path_laps"] == pytest.approx(1.6, rel=1e-9)
    assert summary["along_track_distance_m"] == pytest.approx(1.6 * 4 * side, rel=1e-9)
