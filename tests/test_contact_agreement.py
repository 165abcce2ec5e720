"""snake_pin.contact against the independent closed-form oracle (issue 19, item 8).

The oracle (``tests/reference/contact_closed_form.py``) is numpy only: the book's (theta, p)
model with the LCPs solved by enumerating all complementary bases. snake_pin.contact builds
C(q) from Pinocchio's CM Jacobians and M, h from CRBA and the nonlinear effects. On random
states, torques and contact sets, with the paper robot of VIII-B and a non-uniform one, on
the viscous and the isotropic Coulomb ground, with frictionless and rough pegs:

* ``normal_jacobian`` is C(q) of (37) in the project's x;
* the ground's generalized force and the contact-free accelerations agree;
* ``flow_lcp``'s lambda, xddot and a_n agree with the oracle's LCP (53) to 1e-9 (relative to
  the size of the quantity), and a non-P-matrix A raises ``ContactError`` exactly when the
  oracle's principal minors say so;
* ``impact_lcp``'s impulse, xdot_plus and v_n_plus agree with the oracle's (58)-(59);
* ``solve_lcp`` and ``is_p_matrix`` agree with enumeration and principal minors;
* ``contact_side`` is alpha-tilde (32);
* a hybrid run (``simulate(..., obstacles=...)``: impacts, detaches, the flow LCP) follows
  the oracle's own hybrid plant (``simulate_hybrid``): same impact times, links and
  impulses, same states to 1e-8.

The module skips until ``snake_pin.contact`` exists.
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from controllers import ZeroTorque
from reference.contact_closed_form import (
    ContactReference,
    GroundIsotropicCoulomb,
    GroundViscous,
    alpha_tilde,
    is_p_matrix,
    solve_lcp_enumeration,
    to_theta_p,
    to_x,
)
from reference.contact_hybrid import simulate_hybrid

import snake_pin

contact = pytest.importorskip("snake_pin.contact")

RTOL = 1e-9

#: The robot of VIII-B: n = 10, link length 2l = 0.14 m, m = 1 kg, J = 0.0016 kg m^2.
PAPER_VIIIB = snake_pin.SnakeDesign(
    n_links=10,
    link_length=0.14,
    link_mass=1.0,
    link_inertia=0.0016,
    c_t=1.0,
    c_n=10.0,
    name="liljeback2010",
)
#: A non-uniform 6-link snake (tail first).
NONUNIFORM = snake_pin.SnakeDesign(
    n_links=6,
    link_length=(0.10, 0.12, 0.16, 0.14, 0.09, 0.18),
    link_mass=(0.4, 0.7, 1.3, 0.9, 0.5, 1.1),
    link_inertia=(0.0005, 0.0011, 0.0030, 0.0016, 0.0004, 0.0031),
    c_t=(0.6, 0.8, 1.0, 1.2, 0.9, 1.4),
    c_n=(6.0, 8.0, 11.0, 9.0, 7.0, 12.0),
    name="nonuniform6",
)
DESIGNS = {"paper_viiib": PAPER_VIIIB, "nonuniform6": NONUNIFORM}
COULOMB = {"mu": 0.3, "eps": 1e-4, "g": 9.81}
GROUNDS = ("viscous", "isotropic_coulomb")


def _contact_error() -> type[Exception]:
    cls = getattr(contact, "ContactError", None) or getattr(snake_pin.errors, "ContactError")
    return cls


def build(design_name: str, ground: str):
    """The (Snake, oracle, oracle ground law) of a design on a ground."""
    design = DESIGNS[design_name]
    ref = ContactReference(
        np.asarray(design.link_length) / 2.0,
        np.asarray(design.link_mass),
        np.asarray(design.link_inertia),
    )
    if ground == "viscous":
        snake = snake_pin.Snake.from_design(design)
        law = GroundViscous(np.asarray(design.c_t), np.asarray(design.c_n))
    else:
        if not hasattr(snake_pin, "IsotropicCoulombGround"):
            pytest.skip("snake_pin.IsotropicCoulombGround is not there yet")
        env = snake_pin.IsotropicCoulombGround(**COULOMB)
        snake = snake_pin.Snake.from_design(design, environment=env)
        law = GroundIsotropicCoulomb(**COULOMB)
    return snake, ref, law


def random_state(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """q in [-1, 1] rad, theta_N in [-pi, pi], p in [-2, 2] m, xdot ~ N(0, 1)."""
    x = np.concatenate(
        (rng.uniform(-1.0, 1.0, n - 1), rng.uniform(-np.pi, np.pi, 1), rng.uniform(-2, 2, 2))
    )
    return x, rng.normal(0.0, 1.0, n + 2)


def random_alpha(rng: np.random.Generator, n: int, draw: int) -> np.ndarray:
    """A random contact set with at least one contact; draw 0 is every link in contact."""
    if draw == 0:
        return rng.choice(np.array([-1, 1]), n)
    alpha = rng.choice(np.array([-1, 0, 1]), n)
    if not np.any(alpha):
        alpha[rng.integers(n)] = 1
    return alpha


def close(actual, expected, rtol: float = RTOL, what: str = "") -> None:
    """assert_allclose with an atol scaled to max |expected| (at least 1)."""
    expected = np.asarray(expected, dtype=float)
    scale = max(1.0, float(np.abs(expected).max(initial=0.0)))
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale, err_msg=what)


# --------------------------------------------------------------------------- kinematics, ground
@pytest.mark.parametrize("design_name", sorted(DESIGNS))
def test_normal_jacobian(design_name):
    snake, ref, _ = build(design_name, "viscous")
    rng = np.random.default_rng(1)
    for _ in range(5):
        x, _ = random_state(rng, snake.n_links)
        J = contact.normal_jacobian(snake, x)
        assert J.shape == (snake.n_links, snake.n_links + 2)
        close(J, ref.normal_jacobian_x(x), rtol=1e-12)


@pytest.mark.parametrize("design_name", sorted(DESIGNS))
@pytest.mark.parametrize("ground", GROUNDS)
def test_ground_force_and_free_dynamics(design_name, ground):
    """The ground's generalized force (Snake.friction_force) and xddot without contact."""
    snake, ref, law = build(design_name, ground)
    rng = np.random.default_rng(2)
    n = snake.n_links
    for _ in range(5):
        x, xdot = random_state(rng, n)
        tau = rng.normal(0.0, 2.0, n - 1)
        close(snake.friction_force(x, xdot), ref.ground_force_x(x, xdot, law), rtol=1e-11)
        close(
            snake.forward_dynamics(x, xdot, tau),
            ref.forward_dynamics_x(x, xdot, tau, law),
            rtol=1e-10,
        )


def test_isotropic_coulomb_slow_states():
    """Near rest the smoothed law is between viscous and Coulomb: compare at |v| ~ eps."""
    snake, ref, law = build("nonuniform6", "isotropic_coulomb")
    rng = np.random.default_rng(3)
    for scale in (1e-5, 1e-4, 1e-3):
        x, xdot = random_state(rng, snake.n_links)
        xdot *= scale
        close(snake.friction_force(x, xdot), ref.ground_force_x(x, xdot, law), rtol=1e-10)


def test_isotropic_coulomb_converges_to_the_raw_law():
    """As eps shrinks, snake_pin's smoothed ground tends to the raw (10)-(15) as eps^2."""
    snake, ref, _ = build("paper_viiib", "isotropic_coulomb")
    rng = np.random.default_rng(11)
    x, xdot = random_state(rng, snake.n_links)
    raw = ref.ground_force_x(x, xdot, GroundIsotropicCoulomb(mu=0.3, eps=0.0, g=9.81))
    errors = []
    for eps in (1e-1, 1e-2, 1e-3):
        env = snake_pin.IsotropicCoulombGround(mu=0.3, eps=eps, g=9.81)
        errors.append(np.abs(snake.with_environment(env).friction_force(x, xdot) - raw).max())
    assert errors[0] > 30 * errors[1] > 900 * errors[2]


# --------------------------------------------------------------------------- flow LCP (53)
@pytest.mark.parametrize("design_name", sorted(DESIGNS))
@pytest.mark.parametrize("ground", GROUNDS)
@pytest.mark.parametrize("mu_o", [0.0, 0.2])
def test_flow_lcp_agrees(design_name, ground, mu_o):
    snake, ref, law = build(design_name, ground)
    rng = np.random.default_rng(4 + int(10 * mu_o))
    n = snake.n_links
    compared = 0
    for draw in range(8):
        x, xdot = random_state(rng, n)
        tau = rng.normal(0.0, 2.0, n - 1)
        alpha = random_alpha(rng, n, draw)
        expected = ref.flow_x(x, xdot, tau, alpha, mu_o, law)
        if not expected.p_matrix:
            with pytest.raises(_contact_error()):
                contact.flow_lcp(snake, x, xdot, tau, alpha, mu_o)
            continue
        sol = contact.flow_lcp(snake, x, xdot, tau, alpha, mu_o)
        np.testing.assert_array_equal(sol.links, np.flatnonzero(alpha))
        what = f"draw {draw}, alpha {alpha.tolist()}"
        close(sol.lam, expected.lam, what=what)
        close(sol.xddot, expected.xddot, what=what)
        close(sol.a_n, expected.a_n, what=what)
        assert sol.residual <= RTOL * max(1.0, float(np.abs(expected.lam).max()))
        compared += 1
    assert compared >= 6  # the P-matrix failures are rare on these draws


def test_flow_lcp_not_p_matrix_raises():
    """With mu_o = 1 some random A fail the principal-minor test: ContactError exactly then."""
    snake, ref, law = build("paper_viiib", "viscous")
    rng = np.random.default_rng(10)
    n = snake.n_links
    verdicts = []
    for draw in range(20):
        x, xdot = random_state(rng, n)
        tau = rng.normal(0.0, 2.0, n - 1)
        alpha = random_alpha(rng, n, draw % 2)
        expected = ref.flow_x(x, xdot, tau, alpha, 1.0, law)
        verdicts.append(expected.p_matrix)
        if expected.p_matrix:
            close(contact.flow_lcp(snake, x, xdot, tau, alpha, 1.0).lam, expected.lam)
        else:
            with pytest.raises(_contact_error()):
                contact.flow_lcp(snake, x, xdot, tau, alpha, 1.0)
    assert any(verdicts) and not all(verdicts)


def test_flow_lcp_mixed_active_set():
    """Some contacts pressing (lambda > 0) and some leaving (a_n > 0) in one solve."""
    snake, ref, law = build("paper_viiib", "viscous")
    rng = np.random.default_rng(5)
    n = snake.n_links
    seen_both = False
    for _ in range(20):
        x, xdot = random_state(rng, n)
        alpha = random_alpha(rng, n, 1)
        expected = ref.flow_x(x, xdot, rng.normal(0.0, 2.0, n - 1), alpha, 0.0, law)
        seen_both |= bool(np.any(expected.lam > 1e-6) and np.any(expected.a_n > 1e-6))
    assert seen_both


# --------------------------------------------------------------------------- impulse LCP (58)
@pytest.mark.parametrize("design_name", sorted(DESIGNS))
def test_impact_lcp_agrees(design_name):
    snake, ref, _ = build(design_name, "viscous")
    rng = np.random.default_rng(6)
    n = snake.n_links
    for draw in range(8):
        x, xdot = random_state(rng, n)
        alpha = random_alpha(rng, n, draw)
        expected = ref.impact_x(x, xdot, alpha)
        sol = contact.impact_lcp(snake, x, xdot, alpha)
        np.testing.assert_array_equal(sol.links, np.flatnonzero(alpha))
        what = f"draw {draw}, alpha {alpha.tolist()}"
        close(sol.impulse, expected.impulse, what=what)
        close(sol.xdot_plus, expected.xdot_plus, what=what)
        close(sol.v_n_plus, expected.v_n_plus, what=what)


# --------------------------------------------------------------------------- LCP solver, P-matrix
def _random_p_matrix(rng: np.random.Generator, m: int) -> np.ndarray:
    """SPD plus a small skew part: a P-matrix (positive definite, not symmetric)."""
    R = rng.normal(size=(m, m))
    S = rng.normal(size=(m, m))
    return R @ R.T + 0.5 * np.eye(m) + 0.5 * (S - S.T)


@pytest.mark.parametrize("m", [1, 3, 6, 10, 12])
def test_solve_lcp_agrees(m):
    rng = np.random.default_rng(7 + m)
    for _ in range(3):
        A = _random_p_matrix(rng, m)
        a = rng.normal(size=m)
        expected = solve_lcp_enumeration(A, a)
        sol = contact.solve_lcp(A, a)
        close(sol.x, expected.x, what=f"method {sol.method}")
        close(sol.y, expected.y, what=f"method {sol.method}")


def test_is_p_matrix_agrees():
    rng = np.random.default_rng(8)
    verdicts = []
    for _ in range(60):
        m = int(rng.integers(1, 6))
        A = rng.normal(size=(m, m)) + rng.uniform(0.0, 2.0) * np.eye(m)
        verdict = is_p_matrix(A)
        assert bool(contact.is_p_matrix(A)) == verdict
        verdicts.append(verdict)
    assert any(verdicts) and not all(verdicts)


# --------------------------------------------------------------------------- alpha-tilde (32)
@pytest.mark.parametrize("design_name", sorted(DESIGNS))
def test_contact_side(design_name):
    """A peg overlapping link i on a random side: contact_side is alpha-tilde (32)."""
    snake, ref, _ = build(design_name, "viscous")
    rng = np.random.default_rng(9)
    n = snake.n_links
    for _ in range(10):
        x, _ = random_state(rng, n)
        qp = to_theta_p(x)
        theta, p = qp[:n], qp[n:]
        r = ref.cm_positions(theta, p)
        i = int(rng.integers(n))
        side = rng.choice([-1.0, 1.0])
        radius = 0.03
        t_i = np.array([np.cos(theta[i]), np.sin(theta[i])])
        n_i = np.array([-np.sin(theta[i]), np.cos(theta[i])])
        s = rng.uniform(-0.8, 0.8) * ref.half_lengths[i]
        centre = r[i] + s * t_i + side * 0.9 * radius * n_i
        field = contact.PegField(pegs=(contact.Peg(centre[0], centre[1], radius),))
        expected = alpha_tilde(r[i], ref.half_lengths[i], theta[i], [(*centre, radius)])
        assert expected == -int(side)
        assert contact.contact_side(snake, x, field, i) == expected


# --------------------------------------------------------------------------- hybrid run
PEG_R = 0.05  # [m]
#: Three pegs below the CMs of links 2, 6, 9 (1-based) of the straight VIII-B snake at y = 0.
SIDEWAYS_PEGS = ((-0.49, -0.04 - PEG_R, PEG_R), (0.07, -0.04 - PEG_R, PEG_R),
                 (0.49, -0.04 - PEG_R, PEG_R))  # fmt: skip


def _sideways_start(n: int):
    rng = np.random.default_rng(0)
    x0 = np.zeros(n + 2)
    x0[: n - 1] = rng.normal(0.0, 0.02, n - 1)
    x0[n - 1] = 0.03
    xdot0 = np.zeros(n + 2)
    xdot0[n], xdot0[n + 1] = 0.05, -0.3
    xdot0[:n] = rng.normal(0.0, 0.1, n)
    return x0, xdot0


@pytest.mark.parametrize(
    ("mu_o", "t_final"),
    [(0.2, 0.17), pytest.param(0.0, 0.3, marks=pytest.mark.slow),
     pytest.param(0.2, 0.3, marks=pytest.mark.slow)],
)  # fmt: skip
def test_hybrid_run_follows_the_oracle(mu_o, t_final):
    """The VIII-B snake (no ground, no torque) slid sideways into three pegs: in 0.17 s three
    impacts and a detach, in 0.3 s also repeated and simultaneous ones (slow set). States
    agree to 1e-8, alpha exactly, the recorded signed contact forces to 1e-6 of their size,
    impact times to 1e-7 s (event location on different integrators: a state error of
    1e-10 m over v_n ~ 0.02 m/s), impulses to 1e-6."""
    if "obstacles" not in inspect.signature(snake_pin.simulate).parameters:
        pytest.skip("snake_pin.simulate has no obstacles yet")
    design = snake_pin.SnakeDesign(n_links=10, link_length=0.14, link_mass=1.0,
                                   link_inertia=0.0016, c_t=0.0, c_n=0.0)  # fmt: skip
    snake = snake_pin.Snake.from_design(design)
    ref = ContactReference.identical(10, 0.07, 1.0, 0.0016)
    n = snake.n_links
    x0, xdot0 = _sideways_start(n)
    # the oracle's obstacle friction is the paper's raw sgn(v_t): no smoothing on either side
    field = contact.PegField(pegs=tuple(contact.Peg(*pg) for pg in SIDEWAYS_PEGS), mu=mu_o,
                             friction_eps=0.0)  # fmt: skip
    traj = snake_pin.simulate(snake, ZeroTorque(), x0, xdot0, t_final, obstacles=field,
                              dt_sample=0.01, rtol=1e-10, atol=1e-12, method="DOP853")  # fmt: skip
    qp, qd = to_theta_p(x0), to_theta_p(xdot0)
    run = simulate_hybrid(ref, qp[:n], qp[n:], qd[:n], qd[n:], SIDEWAYS_PEGS, t_final, mu_o=mu_o,
                          t_eval=traj.t)  # fmt: skip
    x_ref = np.array([to_x(np.concatenate((th, p))) for th, p in zip(run.theta, run.p)])
    np.testing.assert_allclose(traj.x, x_ref, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(traj.contact.alpha, run.alpha)
    f_c = np.zeros_like(run.theta)  # signed contact force alpha_i lambda_j(i) (ambiguity 6)
    for k in range(run.t.size):
        flow = ref.flow(run.theta[k], run.p[k], run.thetadot[k], run.pdot[k], np.zeros(n - 1),
                        run.alpha[k], mu_o)  # fmt: skip
        f_c[k, flow.links] = run.alpha[k, flow.links] * flow.lam
    scale = max(1.0, float(np.abs(f_c).max()))
    np.testing.assert_allclose(traj.contact.contact_force, f_c, rtol=0, atol=1e-6 * scale)
    impacts = np.asarray(traj.contact.impacts)
    ref_times = np.array([e.t for e in run.impacts])
    np.testing.assert_allclose(np.unique(impacts[:, 0]), ref_times, rtol=0, atol=1e-7)
    for e in run.impacts:  # each recorded (t, link, impulse) is the oracle's
        rows = impacts[np.abs(impacts[:, 0] - e.t) < 1e-7]
        for _, link, impulse in rows:
            k = int(np.flatnonzero(e.links == int(link))[0])
            np.testing.assert_allclose(impulse, e.impulse[k], rtol=1e-6, atol=1e-9)
        assert set(e.new_links.tolist()) <= set(rows[:, 1].astype(int).tolist())
    assert len(run.impacts) >= 3 and run.detach
