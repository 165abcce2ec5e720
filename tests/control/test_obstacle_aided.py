"""The obstacle-aided controller (Liljebäck et al. 2010, Sec. VII) and the serpenoid PD
(99)+(81), each law against a hand computation from the formulas of OBSTACLES.md, the
project's dynamics for the sign of (81), and a closed-loop run without obstacles."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

import snake_pin
from snake_control.delay_line import DelayLine
from snake_control.obstacle_aided import (
    JamDetection,
    JointPD,
    LeaderFollower,
    ObstacleAidedController,
    SerpenoidPD,
    delta_y,
)
from snake_pin import ControllerError, Measurements, SnakeDesign
from snake_pin.closed_loop import controller_law
from snake_pin.contact.geometry import link_segments
from snake_pin.environments.viscous import ViscousGround

N, L = 10, 0.07  # the robot of VIII-B: n = 10 links of half-length l = 0.07 m
DEG = math.pi / 180
THETA_0 = np.deg2rad([7, -32, -57, -46, -8, 33, 53, 45, 12, -23])  # VIII-B, tail -> head
NO_CONTACT = Measurements(np.zeros(N))


def paper_state(theta, p=(0.0, 0.0)) -> np.ndarray:
    """x = [q, theta_N, p] of absolute link angles theta (q_i = theta_i - theta_{i+1})."""
    theta = np.asarray(theta, dtype=float)
    return np.r_[theta[:-1] - theta[1:], theta[-1], p]


@pytest.fixture(scope="module")
def snake():
    design = SnakeDesign(N, 2 * L, 1.0, 0.0016)
    return snake_pin.Snake.from_design(design, ViscousGround(c_t=1.0, c_n=10.0))


@pytest.fixture(scope="module")
def ctrl():
    return ObstacleAidedController()


# -- (81): the sign and the meaning of tau --------------------------------------------
def test_tau_is_the_notes_u_and_positive_u_raises_phi(snake, rng):
    """At rest (no friction), M_theta theta_ddot = D^T u (23)-(24) in the notes' closed form,
    with the project's tau = u; so u_i > 0 accelerates phi_i = q_i upwards."""
    n, l, m, J = N, L, 1.0, 0.0016
    A = np.eye(n - 1, n) + np.eye(n - 1, n, 1)
    D = np.eye(n - 1, n) - np.eye(n - 1, n, 1)
    V = A.T @ np.linalg.solve(D @ D.T, A)
    for _ in range(3):
        theta = rng.uniform(-1.0, 1.0, n)
        x = paper_state(theta, rng.uniform(-1, 1, 2))
        S, C = np.diag(np.sin(theta)), np.diag(np.cos(theta))
        M_theta = J * np.eye(n) + m * l**2 * (S @ V @ S + C @ V @ C)
        for i in range(n - 1):
            u = np.zeros(n - 1)
            u[i] = 1.0
            xddot = snake.forward_dynamics(x, np.zeros(n + 2), u)
            theta_ddot = snake.layout.link_angles(xddot)
            np.testing.assert_allclose(M_theta @ theta_ddot, D.T @ u, atol=1e-10)
            np.testing.assert_allclose(snake.layout.cm_position(xddot), 0.0, atol=1e-10)
            assert snake.layout.joint_angles(xddot)[i] > 0


def test_serpenoid_pd_against_the_formulas():
    gait = SerpenoidPD(alpha=0.7, omega=1.3, delta=0.9, k_p=20.0, k_d=5.0, phi_max=0.5)
    t = 2.3
    x = np.r_[np.linspace(-0.4, 0.4, N - 1), 0.3, 1.0, -2.0]
    xdot = np.r_[np.linspace(0.2, -0.1, N - 1), 0.5, 0.1, 0.1]
    ref = [0.7 * math.sin(1.3 * t + (i - 1) * 0.9) for i in range(1, N)]  # (99), 1-based
    u = [20.0 * (max(min(r, 0.5), -0.5) - x[i]) - 5.0 * xdot[i] for i, r in enumerate(ref)]
    out = gait.control(t, x, xdot, np.zeros(0))
    np.testing.assert_allclose(out.tau, u, rtol=1e-13, atol=1e-13)
    assert out.z_dot.shape == (0,)
    signals = gait.signals_batch(np.array([t]), x[None], xdot[None], None)
    np.testing.assert_allclose(signals["tau"][0], u, rtol=1e-13)
    free = SerpenoidPD(alpha=0.7, omega=1.3, delta=0.9, phase=0.4)  # no saturation
    expected = [0.7 * math.sin(1.3 * t + (i - 1) * 0.9 + 0.4) for i in range(1, N)]
    np.testing.assert_allclose(free.references(t, N - 1), expected, rtol=1e-14)


def test_serpenoid_pd_settles_on_the_saturated_references(snake):
    """With omega = 0 the references are constant; at rest the ground exerts nothing, so
    the PD's equilibrium u = 0 (81) is phi = clip(alpha sin((i-1) delta), +-phi_max)."""
    gait = SerpenoidPD(alpha=0.7, omega=0.0, delta=0.9, phi_max=0.5)
    traj = snake_pin.simulate(snake, gait, snake.straight_state(), np.zeros(N + 2), 4.0)
    expected = np.clip(0.7 * np.sin(np.arange(N - 1) * 0.9), -0.5, 0.5)
    # slow pole k_P / k_D = 4 1/s: exp(-16) of the initial error after 4 s
    np.testing.assert_allclose(traj.x[-1, : N - 1], expected, rtol=0, atol=1e-5)


@pytest.mark.parametrize(("delta_sign", "forward"), [(1.0, True), (-1.0, False)])
def test_serpenoid_99_wave_runs_head_to_tail_and_propels_towards_the_head(
    snake, delta_sign, forward
):
    """(99) with delta > 0 puts joint i + 1 (nearer the head) ahead in phase, so the wave
    runs from the head to the tail, which on an anisotropic ground (c_n > c_t) drives the
    CM towards the head: along +x from a straight snake with theta_N = 0 (link 1 the
    tail, at -x). The reversed wave (delta < 0) drives it backwards. This is what would
    catch a phase or joint-order sign error between the notes' phi_i and the project's q_i.
    """
    gait = SerpenoidPD(delta=delta_sign * 40 * DEG)  # VIII-B-2: 40 deg, 40 deg/s, 40 deg
    x0 = snake.straight_state()
    cm_x = link_segments(snake, x0).centre[:, 0]
    assert np.all(np.diff(cm_x) > 0)  # link 1 (tail) at -x, link N (head) at +x
    traj = snake_pin.simulate(snake, gait, x0, np.zeros(N + 2), 9.0, dt_sample=0.5)
    p_x = traj.p[:, 0]
    # one gait period (360 deg / 40 deg/s = 9 s): several cm, the sign set by the wave
    assert (p_x[-1] > 0.02) if forward else (p_x[-1] < -0.02)


@pytest.mark.parametrize("bad", [{"alpha": -0.1}, {"k_p": 0.0}, {"k_d": float("nan")},
                                 {"phi_max": 0.0}, {"omega": float("inf")}])  # fmt: skip
def test_serpenoid_refuses_bad_values(bad):
    with pytest.raises(ControllerError):
        SerpenoidPD(**bad)


# -- (71) ------------------------------------------------------------------------------
def test_delta_y_against_N_transpose_and_the_link_positions(snake, rng):
    n = N
    A = np.eye(n - 1, n) + np.eye(n - 1, n, 1)
    D = np.eye(n - 1, n) - np.eye(n - 1, n, 1)
    Nmat = A.T @ np.linalg.solve(D @ D.T, D)  # (26)
    assert delta_y(THETA_0, L) == pytest.approx(0.105, abs=5e-4)  # the notes' Delta y(0)
    for _ in range(5):
        theta = rng.uniform(-1.2, 1.2, n)
        x = paper_state(theta, rng.uniform(-1, 1, 2))
        expected = -L * (Nmat.T @ np.sin(theta))[-1]  # (8): y = -l N^T sin theta + e p_y
        head = snake.link_positions(x)[-1, 1] - snake.layout.cm_position(x)[1]
        assert delta_y(theta, L) == pytest.approx(expected, abs=1e-14)
        assert delta_y(theta, L) == pytest.approx(head, abs=1e-12)
        assert float(ObstacleAidedController().delta_y(x)) == pytest.approx(head, abs=1e-12)


# -- the delay line (74) and its pre-fill (ambiguity 11) --------------------------------
def phi_head(t):
    """An analytic head-joint angle phi_{n-1}(t) [rad] and its rate."""
    return 0.5 * np.sin(1.6 * t + 0.3) + 0.1, 0.8 * np.cos(1.6 * t + 0.3)


def test_delay_line_reads_back_an_analytic_signal_within_the_hermite_bound(rng):
    line = DelayLine(dt=0.175, horizon=5.6, spacing=0.7, n_prefill=9)
    part = line.primed(np.zeros(9), *phi_head(0.0))
    t = 0.0
    while t < 8.0:
        t += rng.uniform(0.001, 0.05)
        new = line.record(part, t, *phi_head(t))
        part = part if new is None else new
    s = t - rng.uniform(0.7, 5.6, 50)
    # cubic Hermite: |error| <= H^4 / 384 max|phi''''|, H <= h + step (recording) and h
    bound = ((0.175 + 0.05) ** 4 + 0.175**4) / 384 * 0.5 * 1.6**4
    err = np.abs(line.value_at(part, s) - phi_head(s)[0])
    assert err.max() < bound
    assert bound < 1e-4


def reference_state(t, ctrl):
    """A state whose head joint follows phi_head and whose other joints sit exactly on
    phi_head(t - (n-i-1) Delta t) (for t >= (n-2) Delta t: no jam)."""
    d = ctrl.delay * np.arange(N - 2, 0, -1)
    q = np.r_[phi_head(t - d)[0], phi_head(t)[0]]
    qdot = np.r_[phi_head(t - d)[1], phi_head(t)[1]]
    return np.r_[q, 0.0, 0.0, 0.0], np.r_[qdot, 0.0, 0.0, 0.0]


def test_leader_follower_delays_the_measured_head_joint_fed_through_jump(ctrl, rng):
    x0, xdot0 = reference_state(0.0, ctrl)
    z = ctrl.initial_state(x0, xdot0)
    # ambiguity 11: at t = 0 every follower reference is its own joint angle
    np.testing.assert_allclose(ctrl.references(0.0, x0, z)[:-1], x0[: N - 2], rtol=0, atol=1e-15)
    # halfway between two pre-fill nodes: the mean of the two joints
    half = ctrl.references(0.35, x0, z)[:-1]
    np.testing.assert_allclose(half, 0.5 * (x0[: N - 2] + x0[1 : N - 1]), atol=1e-15)
    t = 0.0
    while t < 7.0:
        t += rng.uniform(0.001, 0.03)
        x, xdot = reference_state(t, ctrl)
        new = ctrl.jump(t, x, xdot, z, measurements=NO_CONTACT)
        z = z if new is None else new
    x, _ = reference_state(t, ctrl)
    assert z[ctrl.z_layout.mode] == 0
    ref = ctrl.references(t, x, z)
    np.testing.assert_allclose(ref[:-1], x[: N - 2], atol=5e-5)  # phi_{n-1}(t - d_i)
    theta = ctrl.layout.link_angles(x)
    assert ref[-1] == pytest.approx(theta[-2] - z[ctrl.z_layout.theta_n_ref], abs=1e-15)  # (73)


def test_an_unprimed_line_is_primed_by_the_first_jump(ctrl):
    x0 = paper_state(THETA_0)
    z = ctrl.initial_state()
    np.testing.assert_allclose(ctrl.references(0.0, x0, z)[:-1], x0[: N - 2], atol=1e-15)
    z1 = ctrl.jump(1e-6, x0, np.zeros(N + 2), z, measurements=NO_CONTACT)
    np.testing.assert_allclose(
        z1[ctrl.z_layout.history], ctrl.initial_state(x0)[ctrl.z_layout.history]
    )


# -- jam detection (84) with the saturated reference (ambiguity 13) ---------------------
def test_jam_needs_two_joints_off_their_saturated_reference():
    ctrl = ObstacleAidedController()
    zl = ctrl.z_layout
    force = np.linspace(-3, 3, N)
    x = paper_state(np.zeros(N))
    z = ctrl.initial_state(x)
    # straight snake, theta_n,ref = -50 deg: raw head reference 50 deg, saturated 50 deg
    assert ctrl.references(0.0, x, z)[-1] == pytest.approx(50 * DEG)
    off = np.zeros(N - 1)
    off[-1] = 50 * DEG  # head joint exactly at its reference: 0 jammed joints
    one, two = off.copy(), off.copy()
    one[2] = 21 * DEG
    two[2], two[5] = 21 * DEG, -21 * DEG
    for offsets, jammed in ((off, False), (one, False), (two, True)):
        xs = x.copy()
        xs[: N - 1] = offsets
        xs[N - 1] = -offsets[-1]  # keeps theta_{n-1} = 0: the head reference stays 50 deg
        new = ctrl.supervisor_jump(xs, z, 0.0, force)  # follower references: 0 (pre-fill)
        assert (new is not None) == jammed
        if jammed:
            assert new[zl.jam] == 1 and new[zl.timer] == 0 and new[zl.mode] == 0
            np.testing.assert_array_equal(new[zl.f_jam], force)
    # the raw head reference beyond phi_max does not count (ambiguity 13): theta_{n-1} =
    # 30 deg asks 80 deg, saturated to 50 deg, where the head joint is; one more joint off
    xs = x.copy()
    xs[N - 2], xs[N - 1], xs[3] = 50 * DEG, -20 * DEG, 25 * DEG
    assert ctrl.references(0.0, xs, z)[-1] == pytest.approx(80 * DEG)
    assert ctrl.supervisor_jump(xs, z, 0.0, force) is None


# -- jam resolution (79) ---------------------------------------------------------------
def test_resolution_reference_is_79_with_the_frozen_force(ctrl, rng):
    zl = ctrl.z_layout
    theta = rng.uniform(-1, 1, N)
    x = paper_state(theta)
    xdot = np.r_[rng.normal(0, 0.3, N - 1), 0.0, 0.0, 0.0]
    z = ctrl.initial_state(x)
    f = rng.normal(0, 5.0, N)
    z[zl.mode], z[zl.f_jam] = 1.0, f
    phi = x[: N - 1]
    expected = [phi[i] + 0.05 * (-f[i] * math.cos(theta[i]) + f[i + 1] * math.cos(theta[i + 1]))
                for i in range(N - 2)] + [phi[-1]]  # fmt: skip
    np.testing.assert_allclose(ctrl.references(0.3, x, z), expected, rtol=1e-13, atol=1e-15)
    sat = np.clip(expected, -50 * DEG, 50 * DEG)
    u = 20.0 * (sat - phi) - 5.0 * xdot[: N - 1]
    out = ctrl.control(0.3, x, xdot, z, measurements=NO_CONTACT)
    np.testing.assert_allclose(out.tau, u, rtol=1e-12, atol=1e-13)
    assert out.tau[-1] == pytest.approx(-5.0 * xdot[N - 2])  # pure damping at the head
    dz = np.zeros(len(z))
    dz[zl.timer] = 1.0
    np.testing.assert_array_equal(out.z_dot, dz)  # (91)


# -- the jump map (88)-(89) --------------------------------------------------------------
def test_head_reference_switches_on_delta_y(ctrl):
    zl, lead = ctrl.z_layout, ctrl.leader
    left = paper_state(np.full(N, 0.5))  # all links at +0.5 rad: Delta y > 0.14 m?
    dy = float(ctrl.delta_y(left))
    assert dy > lead.delta_y_max
    z = ctrl.initial_state(left)
    assert z[zl.theta_n_ref] == lead.theta_right  # ambiguity 12
    assert ctrl.supervisor_jump(left, z, 0.0, np.zeros(N)) is None  # right and dy > 0
    z[zl.theta_n_ref] = lead.theta_left
    assert ctrl.supervisor_jump(left, z, 0.0, np.zeros(N))[zl.theta_n_ref] == lead.theta_right
    right = paper_state(np.full(N, -0.5))
    z[zl.theta_n_ref] = lead.theta_right
    assert ctrl.supervisor_jump(right, z, 0.0, np.zeros(N))[zl.theta_n_ref] == lead.theta_left
    z[zl.mode] = 1.0  # no direction change during a resolution
    assert ctrl.supervisor_jump(right, z, 0.0, np.zeros(N)) is None


def jammed_state():
    """(x, z0): a snake whose joints 3 and 6 are held 0.5 rad off their references (0,
    from the pre-fill and the head joint's history), the head joint on its reference
    (theta_{n-1} = -50 deg = theta_right): jammed for as long as it stays there."""
    clean = paper_state(np.full(N, -50 * DEG))
    x = clean.copy()
    x[2], x[5] = 0.5, -0.5
    return x, clean


def calm_controller():
    """The defaults, but a Delta y_max no state here reaches (no direction change)."""
    return ObstacleAidedController(leader=LeaderFollower(delta_y_max=10.0))


def run_supervisor(ctrl, x, z, forces, t_end, dt=1e-3):
    """jump() after 'steps' of dt with the timer flowing (91) in between: [(t, z)]."""
    out = []
    for k in range(round(t_end / dt)):
        t = (k + 1) * dt
        z = z.copy()
        z[ctrl.z_layout.timer] += dt
        new = ctrl.jump(t, x, np.zeros(N + 2), z, measurements=Measurements(forces(t)))
        z = z if new is None else new
        out.append((t, z))
    return out


def test_jam_resolution_cycle_and_its_one_second_spacing():
    ctrl = calm_controller()
    zl = ctrl.z_layout
    x, clean = jammed_state()
    record = run_supervisor(ctrl, x, ctrl.initial_state(clean), lambda t: np.full(N, t), 4.2)
    t = np.array([r[0] for r in record])
    mode = np.array([r[1][zl.mode] for r in record])
    jam = np.array([r[1][zl.jam] for r in record])
    starts = t[1:][np.diff(mode) > 0]
    ends = t[1:][np.diff(mode) < 0]
    # jam at the first step (t = 1 ms); resolution at the first step with tau > 0.5 s,
    # for 0.5 s; the jam is found again at the next step and 0.5 s later resolved again:
    # t_jam,max + t_resolution,max + one or two steps of 1 ms apart
    assert jam[0] == 1 and mode[0] == 0
    assert len(starts) == 4
    assert np.all(np.abs(starts - (0.5 + 1.0 * np.arange(4))) <= 3e-3 * np.arange(1, 5))
    np.testing.assert_allclose(np.diff(starts), 1.0, atol=2.5e-3)  # Fig. 13's ~1.0 s
    np.testing.assert_allclose(ends - starts[: len(ends)], 0.5, atol=1.5e-3)
    # f_jam: the force measured at the jump that started the resolution, frozen during it
    for s in starts:
        inside = [r[1] for r in record if s <= r[0] < s + 0.5]
        assert all(np.array_equal(z[zl.f_jam], np.full(N, s)) for z in inside)
    assert np.all(jam[mode > 0] == 0)  # (89): jam+ = 0 on D_res
    assert np.all(np.array([r[1][zl.theta_n_ref] for r in record]) == ctrl.leader.theta_right)


def test_jam_clears_and_resets_the_timer():
    ctrl = calm_controller()
    zl = ctrl.z_layout
    _, clean = jammed_state()
    z = ctrl.initial_state(clean)
    z[zl.jam], z[zl.timer] = 1.0, 0.2
    new = ctrl.supervisor_jump(clean, z, 0.0, np.zeros(N))
    assert new[zl.jam] == 0 and new[zl.timer] == 0 and new[zl.mode] == 0


def test_jump_needs_the_measurements(ctrl):
    x = paper_state(THETA_0)
    with pytest.raises(ControllerError, match="measurements"):
        ctrl.jump(0.1, x, np.zeros(N + 2), ctrl.initial_state(x))
    with pytest.raises(ControllerError, match="contact_force"):
        ctrl.jump(0.1, x, np.zeros(N + 2), ctrl.initial_state(x),
                  measurements=Measurements(np.zeros(3)))  # fmt: skip


@pytest.mark.parametrize("make", [
    lambda: LeaderFollower(theta_left=-0.1),
    lambda: LeaderFollower(delta_y_max=0.0),
    lambda: LeaderFollower(v_ref=float("nan")),
    lambda: LeaderFollower(start="up"),
    lambda: JamDetection(t_jam_max=-1.0),
    lambda: JointPD(k_p=-1.0),
    lambda: ObstacleAidedController(n_links=2),
    lambda: ObstacleAidedController(history_dt=0.5),
    lambda: ObstacleAidedController(pd="stiff"),
])  # fmt: skip
def test_bad_parameters_are_named_errors(make):
    with pytest.raises(ControllerError):
        make()


def test_state_names_and_description(ctrl):
    assert len(ctrl.state_names) == len(ctrl.initial_state()) == len(set(ctrl.state_names))
    assert ctrl.state_names[:1] == ("theta_n_ref",) and "mode" in ctrl.state_names
    d = ctrl.describe()
    assert d["leader"]["theta_left"] == pytest.approx(50 * DEG)
    assert d["detection"]["t_jam_max"] == 0.5 and d["pd"]["phi_max"] == pytest.approx(50 * DEG)


# -- closed loop without obstacles -----------------------------------------------------
def test_closed_loop_switches_heads_and_moves_forward(snake):
    ctrl = ObstacleAidedController.for_snake(snake)
    x0 = paper_state(THETA_0)
    traj = snake_pin.simulate(snake, ctrl, x0, np.zeros(N + 2), 2.5, dt_sample=0.05)
    sig = traj.signals
    switches = traj.t[1:][np.diff(sig["theta_n_ref"]) != 0]
    assert len(switches) >= 1 and sig["theta_n_ref"][-1] == ctrl.leader.theta_left
    # the switch happened where Delta y crossed -Delta y_max
    k = int(np.searchsorted(traj.t, switches[0]))
    assert sig["delta_y"][k - 1] >= -0.14 - 1e-3 and sig["delta_y"][k] < -0.14 + 5e-3
    assert np.all(sig["mode"] == 0)  # nothing jams without obstacles
    # no jam-state change: the timer (91) ran from 0 through the direction changes
    np.testing.assert_allclose(sig["timer"], traj.t, rtol=0, atol=1e-9)
    assert traj.x[-1, N] > 0.1  # p_x: forward along +x


def test_simulate_passes_zero_contact_forces_to_a_controller_that_reads_them(snake):
    """Without obstacles simulate gives control and jump Measurements of zero force (N,)."""
    seen = []

    class Probe(snake_pin.Controller):
        reads_measurements = True

        def control(self, t, x, xdot, z, measurements=None):
            seen.append(("control", measurements))
            return snake_pin.ControlOutput(np.zeros(N - 1), np.zeros(0))

        def jump(self, t, x, xdot, z, measurements=None):
            seen.append(("jump", measurements))
            return None

    snake_pin.simulate(snake, Probe(), snake.straight_state(), np.zeros(N + 2), 0.05)
    assert {kind for kind, _ in seen} == {"control", "jump"}
    for _, m in seen:
        assert isinstance(m, Measurements)
        np.testing.assert_array_equal(m.contact_force, np.zeros(N))
        assert not m.contact_force.flags.writeable


@numba.njit(cache=False)
def _compiled_law(law, t, x, xdot, z):
    return controller_law(law, t, x, xdot, z, 0)  # neither law reads the model's terms


@pytest.mark.parametrize(
    "controller",
    [ObstacleAidedController(), SerpenoidPD(), SerpenoidPD(phi_max=0.3, phase=0.7)],
    ids=["obstacle_aided", "serpenoid", "serpenoid_saturated"],
)
def test_the_compiled_law_is_control(controller, rng):
    """What the hybrid plant's fused path evaluates (the law registered for the record of
    compiled_law) is control(), to the bit, in both modes of the obstacle-aided one."""
    law = controller.compiled_law()
    assert law.model is None
    n_z = len(controller.state_names)
    for k in range(40):
        x = paper_state(THETA_0 + 0.3 * rng.standard_normal(N), rng.standard_normal(2))
        xdot = rng.standard_normal(N + 2)
        z = controller.initial_state(x) if n_z else np.zeros(0)
        if n_z and k % 2:  # mode 1 (jam resolution) with some frozen force
            layout = controller.z_layout
            z[layout.mode] = 1.0
            z[layout.f_jam] = 50.0 * rng.standard_normal(N)
        t = 3.0 * rng.random()
        expect = controller.control(t, x, xdot, z)
        tau, z_dot = _compiled_law(law.record, t, x, xdot, z)
        np.testing.assert_array_equal(tau, expect[0])
        np.testing.assert_array_equal(z_dot, expect[1])
