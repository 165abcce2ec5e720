"""Self-checks of the contact oracle (tests/reference/contact_closed_form.py).

Every check is against a fact the oracle does not share code with: finite differences of the
CM positions, virtual work, a generic QP / root finder for the LCP, the literal book matrices,
the x-coordinate ReferenceSnake, hand-derived equilibria, energy identities.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import nnls, root

from .closed_form import ReferenceSnake
from .contact_closed_form import (
    ContactReference,
    GroundIsotropicCoulomb,
    GroundViscous,
    alpha_tilde,
    book_matrices,
    is_p_matrix,
    segment_circle_distance,
    solve_lcp_enumeration,
    t_matrix,
    to_theta_p,
    to_x,
)
from .contact_hybrid import simulate_hybrid

H = 1e-6  # finite-difference step

#: The robot of VIII-B (n = 10, l = 0.07 m, m = 1 kg, J = 0.0016 kg m^2) and a non-uniform one.
PAPER = ContactReference.identical(10, 0.07, 1.0, 0.0016)
NONUNIFORM = ContactReference(
    half_lengths=(0.05, 0.06, 0.08, 0.07, 0.045, 0.09),
    masses=(0.4, 0.7, 1.3, 0.9, 0.5, 1.1),
    inertias=(0.0005, 0.0011, 0.0030, 0.0016, 0.0004, 0.0031),
)
ROBOTS = {"paper": PAPER, "nonuniform": NONUNIFORM}


@pytest.fixture(params=sorted(ROBOTS))
def ref(request) -> ContactReference:
    return ROBOTS[request.param]


def random_q(rng, n):
    """(theta, p, thetadot, pdot): angles in [-pi, pi], p in [-1, 1] m, rates ~ N(0, 1)."""
    return (
        rng.uniform(-np.pi, np.pi, n),
        rng.uniform(-1.0, 1.0, 2),
        rng.normal(0.0, 1.0, n),
        rng.normal(0.0, 1.0, 2),
    )


def random_alpha(rng, n):
    alpha = rng.choice(np.array([-1, 0, 1]), n)
    if not np.any(alpha):
        alpha[rng.integers(n)] = -1
    return alpha


def normals(theta):
    return np.column_stack((-np.sin(theta), np.cos(theta)))


def tangents(theta):
    return np.column_stack((np.cos(theta), np.sin(theta)))


# --------------------------------------------------------------------------- the book's forms
def test_identical_links_match_the_book_literally():
    """K = -l N^T, and (24), (25), (37), (39) as printed equal the oracle's general forms."""
    rng = np.random.default_rng(0)
    n, l, m, J = 10, 0.07, 1.0, 0.0016
    for _ in range(3):
        theta, _, thd, _ = random_q(rng, n)
        book = book_matrices(n, l, m, J, theta, thd)
        np.testing.assert_allclose(PAPER.K, -l * book.N.T, rtol=0, atol=1e-15)
        np.testing.assert_allclose(PAPER.mass_matrix(theta)[:n, :n], book.M_theta, atol=1e-15)
        np.testing.assert_allclose(PAPER.normal_matrix(theta), book.C, atol=1e-15)
        np.testing.assert_allclose(PAPER.normal_matrix_dot(theta, thd), book.C_dot, atol=1e-14)
        coriolis = PAPER.f_u(theta, thd, np.zeros(2), np.zeros(n - 1))[:n]
        np.testing.assert_allclose(coriolis, book.W @ thd**2, atol=1e-14)


def test_dynamics_match_the_x_coordinate_reference(ref):
    """M, the viscous ground and xddot equal ReferenceSnake's (x coordinates, other code)."""
    rng = np.random.default_rng(1)
    n = ref.n_links
    c_t, c_n = rng.uniform(0.5, 2.0, n), rng.uniform(5.0, 15.0, n)
    other = ReferenceSnake(2 * ref.half_lengths, ref.masses, ref.inertias, c_t, c_n)
    T = t_matrix(n)
    for _ in range(3):
        x, xdot, tau = rng.normal(size=n + 2), rng.normal(size=n + 2), rng.normal(size=n - 1)
        theta = to_theta_p(x)[:n]
        np.testing.assert_allclose(
            T.T @ ref.mass_matrix(theta) @ T, other.mass_matrix(x), atol=1e-14
        )
        xdd = ref.forward_dynamics_x(x, xdot, tau, GroundViscous(c_t, c_n))
        np.testing.assert_allclose(
            xdd, other.forward_dynamics(x, xdot, tau), rtol=1e-11, atol=1e-11
        )
        np.testing.assert_allclose(to_x(to_theta_p(x)), x, atol=1e-15)


# --------------------------------------------------------------------------- C and dC/dt
def test_normal_matrix_is_the_normal_cm_velocity(ref):
    """C(q) qdot = d/dt of the CM positions (central differences) along each link normal."""
    rng = np.random.default_rng(2)
    for _ in range(5):
        theta, p, thd, pd = random_q(rng, ref.n_links)
        v_fd = (
            ref.cm_positions(theta + H * thd, p + H * pd)
            - ref.cm_positions(theta - H * thd, p - H * pd)
        ) / (2 * H)
        expected = np.sum(normals(theta) * v_fd, axis=1)
        C = ref.normal_matrix(theta)
        np.testing.assert_allclose(C @ np.concatenate((thd, pd)), expected, rtol=0, atol=1e-8)


def test_normal_matrix_dot_is_the_rate_of_c(ref):
    """(dC/dt) qdot = d/dt C(q(t)) qdot along q(t) = q + t qdot (central differences)."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        theta, _, thd, pd = random_q(rng, ref.n_links)
        qdot = np.concatenate((thd, pd))
        dC = (ref.normal_matrix(theta + H * thd) - ref.normal_matrix(theta - H * thd)) / (2 * H)
        np.testing.assert_allclose(
            ref.normal_matrix_dot(theta, thd), dC, rtol=0, atol=1e-8 * max(1, np.abs(dC).max())
        )
        np.testing.assert_allclose(ref.normal_matrix_dot(theta, thd) @ qdot, dC @ qdot, atol=1e-8)


def _virtual_work(ref, theta, p, forces):
    """Generalized force sum_i f_i . d r_i / d q_k by central differences of the CMs."""
    n = ref.n_links
    out = np.zeros(n + 2)
    for k in range(n + 2):
        e = np.zeros(n + 2)
        e[k] = H
        dr = ref.cm_positions(theta + e[:n], p + e[n:]) - ref.cm_positions(theta - e[:n], p - e[n:])
        out[k] = np.sum(forces * dr) / (2 * H)
    return out


def test_contact_forces_by_virtual_work(ref):
    """C̄^T lambda and -mu_o Lambda lambda are the generalized forces of alpha_i lambda_j n_i and
    -mu_o lambda_j sgn(v_t,i) t_i at the CMs; B(theta) f likewise for any CM forces f."""
    rng = np.random.default_rng(4)
    n = ref.n_links
    for _ in range(4):
        theta, p, thd, pd = random_q(rng, n)
        alpha = random_alpha(rng, n)
        links = np.flatnonzero(alpha)
        lam = rng.uniform(0.0, 50.0, links.size)
        Cbar = ref.selector(alpha) @ ref.normal_matrix(theta)
        f_normal = np.zeros((n, 2))
        f_normal[links] = (alpha[links] * lam)[:, None] * normals(theta)[links]
        np.testing.assert_allclose(Cbar.T @ lam, _virtual_work(ref, theta, p, f_normal), atol=1e-7)
        v_t = ref.tangential_velocities(theta, thd, pd)
        f_fric = np.zeros((n, 2))
        f_fric[links] = -0.3 * (lam * np.sign(v_t[links]))[:, None] * tangents(theta)[links]
        Lam = ref.friction_matrix(theta, thd, pd, alpha)
        np.testing.assert_allclose(
            -0.3 * Lam @ lam, _virtual_work(ref, theta, p, f_fric), atol=1e-7
        )
        f = rng.normal(size=(n, 2))
        B = ref.force_map(theta)
        np.testing.assert_allclose(B @ np.concatenate((f[:, 0], f[:, 1])),
                                   _virtual_work(ref, theta, p, f), atol=1e-8)  # fmt: skip


# --------------------------------------------------------------------------- LCP solver
def _random_spd(rng, m):
    R = rng.normal(size=(m, m))
    return R @ R.T + 0.1 * np.eye(m)


def _check_complementarity(A, a, x, tol):
    y = a + A @ x
    assert x.min() >= -tol and y.min() >= -tol
    assert np.abs(x * y).max() <= tol


@pytest.mark.parametrize("m", [1, 2, 4, 7])
def test_enumeration_against_a_qp(m):
    """Symmetric PD A: the LCP is min 1/2 x'Ax + a'x, x >= 0, i.e. NNLS with A = L L^T."""
    rng = np.random.default_rng(5 + m)
    for _ in range(10):
        A, a = _random_spd(rng, m), rng.normal(size=m)
        sol = solve_lcp_enumeration(A, a)
        _check_complementarity(A, a, sol.x, 1e-11)
        L = np.linalg.cholesky(A)
        x_qp, _ = nnls(L.T, -np.linalg.solve(L, a))
        np.testing.assert_allclose(sol.x, x_qp, rtol=1e-9, atol=1e-10)
        assert sol.n_solutions == 1


@pytest.mark.parametrize("m", [2, 3, 5])
def test_enumeration_against_a_root_finder(m):
    """Non-symmetric P-matrix: Fischer-Burmeister root finding from random starts."""
    rng = np.random.default_rng(15 + m)
    for _ in range(6):
        S = rng.normal(size=(m, m))
        A, a = _random_spd(rng, m) + (S - S.T), rng.normal(size=m)
        assert is_p_matrix(A)
        sol = solve_lcp_enumeration(A, a)

        def fb(x, A=A, a=a):
            y = a + A @ x
            return x + y - np.sqrt(x**2 + y**2)

        r = root(fb, rng.uniform(0.0, 1.0, m), method="lm", options={"xtol": 1e-15, "ftol": 1e-15})
        assert np.abs(fb(r.x)).max() < 1e-7  # LM stalls near the kink of FB at x = y = 0
        np.testing.assert_allclose(sol.x, r.x, rtol=1e-6, atol=1e-7)


def test_p_matrix_by_principal_minors():
    """Known cases, and for symmetric matrices P <=> positive definite."""
    assert is_p_matrix(np.array([[1.0, 2.0], [0.0, 1.0]]))  # non-symmetric P, not PD-symmetric
    assert not is_p_matrix(np.array([[1.0, 2.0], [2.0, 1.0]]))  # det < 0
    assert not is_p_matrix(np.array([[0.0, 1.0], [-1.0, 1.0]]))  # a_11 = 0
    rng = np.random.default_rng(6)
    for _ in range(30):
        B = rng.normal(size=(4, 4))
        A = B + B.T + rng.uniform(-1.0, 4.0) * np.eye(4)
        assert is_p_matrix(A) == bool(np.linalg.eigvalsh(A).min() > 0)


# --------------------------------------------------------------------------- Prop. 16, Prop. 13
def test_frictionless_lcp_matrix_is_symmetric_positive_definite(ref):
    """A = C̄ M^-1 C̄^T of (48) is SPD (Prop. 16) and C̄ has rank m (Property 13)."""
    rng = np.random.default_rng(7)
    n = ref.n_links
    for draw in range(20):
        theta, p, thd, pd = random_q(rng, n)
        alpha = random_alpha(rng, n) if draw else np.ones(n, dtype=int)
        sol = ref.flow(theta, p, thd, pd, np.zeros(n - 1), alpha, 0.0)
        np.testing.assert_allclose(sol.A, sol.A.T, rtol=0, atol=1e-12 * np.abs(sol.A).max())
        assert np.linalg.eigvalsh(0.5 * (sol.A + sol.A.T)).min() > 0
        Cbar = ref.selector(alpha) @ ref.normal_matrix(theta)
        assert np.linalg.matrix_rank(Cbar) == np.count_nonzero(alpha)
        assert sol.p_matrix


# --------------------------------------------------------------------------- known force
@pytest.mark.parametrize("mu_o", [0.0, 0.3])
def test_link_pressed_by_a_known_force(ref, mu_o):
    """At rest, forces -alpha_i F_i n_i at the contact CMs are held by lambda = F exactly.

    Hand derivation: with lambda = F the contact forces cancel the applied ones, so
    qddot = 0 and a_n = (dC/dt) qdot = 0 at rest; (lambda, a_n) = (F, 0) is complementary
    and, A being a P-matrix, the only solution. v_t = 0 so the obstacle friction is 0
    (sgn(0) = 0), and the raw Coulomb ground is 0 at rest.
    """
    rng = np.random.default_rng(8)
    n = ref.n_links
    ground = GroundIsotropicCoulomb(mu=0.3, eps=0.0)
    for case in range(4):
        theta = np.zeros(n) if case == 0 else rng.uniform(-1.0, 1.0, n)
        alpha = np.zeros(n, dtype=int)
        if case == 1:
            alpha[n // 2] = 1  # one link on one peg (the straight snake pushed sideways)
        else:
            alpha = rng.choice(np.array([-1, 1]), n)
        links = np.flatnonzero(alpha)
        F = rng.uniform(1.0, 100.0, links.size)
        f_ext = np.zeros((n, 2))
        f_ext[links] = -(alpha[links] * F)[:, None] * normals(theta)[links]
        zero = np.zeros(n)
        sol = ref.flow(theta, np.zeros(2), zero, np.zeros(2), np.zeros(n - 1), alpha, mu_o,
                       ground, f_ext)  # fmt: skip
        np.testing.assert_allclose(sol.lam, F, rtol=1e-11)
        np.testing.assert_allclose(sol.qddot, 0.0, atol=1e-9)
        np.testing.assert_allclose(sol.a_n, 0.0, atol=1e-10)


def test_link_pulled_off_leaves_with_no_force():
    """The same force reversed (pulling the link off its peg) gives lambda = 0, a_n > 0."""
    n = PAPER.n_links
    alpha = np.zeros(n, dtype=int)
    alpha[3] = 1
    f_ext = np.zeros((n, 2))
    f_ext[3] = (0.0, 10.0)  # +y, away from the peg below
    z = np.zeros(n)
    sol = PAPER.flow(z, np.zeros(2), z, np.zeros(2), np.zeros(n - 1), alpha, 0.0, None, f_ext)
    np.testing.assert_allclose(sol.lam, 0.0, atol=0)
    assert sol.a_n[0] > 0
    free = np.linalg.solve(PAPER.mass_matrix(z), PAPER.f_u(z, z, np.zeros(2), z[:-1], None, f_ext))
    np.testing.assert_allclose(sol.qddot, free, rtol=1e-14)


# --------------------------------------------------------------------------- impacts (58)-(59)
def test_impact_is_inelastic_and_dissipative(ref):
    """v_n+ >= 0, zero where the impulse acts; Delta T = -1/2 lambda' A lambda <= 0."""
    rng = np.random.default_rng(9)
    n = ref.n_links
    for _ in range(30):
        theta, _, thd, pd = random_q(rng, n)
        alpha = random_alpha(rng, n)
        imp = ref.impact(theta, thd, pd, alpha)
        assert imp.impulse.min() >= 0.0 and imp.v_n_plus.min() >= -1e-12
        np.testing.assert_allclose(imp.v_n_plus[imp.impulse > 1e-12], 0.0, atol=1e-12)
        np.testing.assert_allclose(imp.impulse * imp.v_n_plus, 0.0, atol=1e-12)
        T0 = ref.kinetic_energy(theta, thd, pd)
        T1 = ref.kinetic_energy(theta, imp.qdot_plus[:n], imp.qdot_plus[n:])
        Cbar = ref.selector(alpha) @ ref.normal_matrix(theta)
        A = Cbar @ np.linalg.solve(ref.mass_matrix(theta), Cbar.T)
        assert T1 <= T0 * (1 + 1e-14)
        np.testing.assert_allclose(T1 - T0, -0.5 * imp.impulse @ A @ imp.impulse, atol=1e-12 * T0)


# --------------------------------------------------------------------------- ground (10)-(15)
def test_isotropic_coulomb_ground():
    """|f_i| = mu m_i g when moving, 0 at rest; (14) is the integral (13); eps -> 0 converges."""
    ref = NONUNIFORM
    n = ref.n_links
    raw = GroundIsotropicCoulomb(mu=0.3, eps=0.0)
    rng = np.random.default_rng(10)
    theta = rng.uniform(-1, 1, n)
    v = rng.normal(size=(n, 2))
    v[2] = 0.0
    f = raw.link_forces(ref, theta, v)
    expected = 0.3 * 9.81 * ref.masses
    expected[2] = 0.0
    np.testing.assert_allclose(np.linalg.norm(f, axis=1), expected, rtol=1e-14)
    np.testing.assert_allclose(np.sum(f * v, axis=1), -expected * np.linalg.norm(v, axis=1))
    w = rng.normal(size=n)
    for i in range(n):  # (13): dtau = s (-mu g sgn(s w)) dm, dm = m/(2l) ds
        l, m = ref.half_lengths[i], ref.masses[i]

        def dtau(s, w_i=w[i], l=l, m=m):
            return -s * 0.3 * 9.81 * np.sign(s * w_i) * m / (2 * l)

        integral, _ = quad(dtau, -l, l, points=[0.0])
        np.testing.assert_allclose(raw.link_torques(ref, w)[i], integral, rtol=1e-12)
    errors = []
    for eps in (1e-2, 1e-3, 1e-4):
        smooth = GroundIsotropicCoulomb(mu=0.3, eps=eps)
        errors.append(np.abs(smooth.link_forces(ref, theta, v) - f).max())
        bound = 10 * (eps / ref.half_lengths.min() / np.abs(w).min()) ** 2
        np.testing.assert_allclose(
            smooth.link_torques(ref, w), raw.link_torques(ref, w), rtol=bound
        )
    assert errors[0] > 50 * errors[1] > 2500 * errors[2]  # O(eps^2) away from rest


# --------------------------------------------------------------------------- geometry
def test_segment_circle_distance_by_sampling():
    rng = np.random.default_rng(11)
    s = np.linspace(-1.0, 1.0, 20001)
    for _ in range(20):
        c, l, th, peg = (
            rng.normal(size=2),
            rng.uniform(0.02, 0.2),
            rng.uniform(-4, 4),
            rng.normal(size=2),
        )
        pts = c + np.outer(s * l, (np.cos(th), np.sin(th)))
        brute = np.linalg.norm(pts - peg, axis=1).min()
        dist = segment_circle_distance(c, l, th, peg)
        np.testing.assert_allclose(dist, brute, rtol=0, atol=1e-6)


def test_alpha_tilde_uses_the_intersecting_peg():
    """(32): a peg below a horizontal link (-y side) gives alpha = +1; with two pegs the one
    touching the link wins over a nearer centre that does not (ambiguity 7)."""
    c, l = np.zeros(2), 0.07
    assert alpha_tilde(c, l, 0.0, [(0.0, -0.05, 0.06)]) == 1
    assert alpha_tilde(c, l, 0.0, [(0.02, 0.05, 0.06)]) == -1
    assert alpha_tilde(c, l, np.pi, [(0.02, 0.05, 0.06)]) == 1  # link reversed: its +y is -y
    # nearer centre above (not touching, R small); farther touching peg below near the end
    pegs = [(0.0, 0.03, 0.01), (0.065, -0.05, 0.06)]
    assert segment_circle_distance(c, l, 0.0, pegs[0][:2]) > pegs[0][2]
    assert segment_circle_distance(c, l, 0.0, pegs[1][:2]) <= pegs[1][2]
    assert alpha_tilde(c, l, 0.0, pegs) == 1


# --------------------------------------------------------------------------- energy (item 8)
def _peg_start(seed: int):
    """The VIII-B robot in a wave, pegs of R = 5 cm tangent at the CMs of links 3, 6, 9
    (1-based) on random sides, velocities after the impulse LCP (so v_n >= 0)."""
    rng = np.random.default_rng(seed)
    n = PAPER.n_links
    theta = 0.6 * np.sin(0.9 * np.arange(n)) + rng.normal(0.0, 0.05, n)
    p = np.zeros(2)
    links = [2, 5, 8]
    alpha = np.zeros(n, dtype=int)
    alpha[links] = rng.choice(np.array([-1, 1]), len(links))
    r, nrm = PAPER.cm_positions(theta, p), normals(theta)
    pegs = [(*(r[i] - alpha[i] * 0.05 * nrm[i]), 0.05) for i in links]
    imp = PAPER.impact(theta, rng.normal(0.0, 1.0, n), rng.normal(0.0, 0.2, 2), alpha)
    return theta, p, imp.qdot_plus[:n], imp.qdot_plus[n:], alpha, pegs


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_frictionless_energy_changes_only_by_contact_work(seed):
    """mu_o = 0, no ground, no torque: T(t) - T(0) = int lam . v_n dt (to 1e-9 T(0)).

    (53) constrains the normal ACCELERATION, so a contact that is moving away (v_n > 0) stays
    in the LCP until the geometric detach (62) and can be pushed (lam > 0, a_n = 0): that
    work is not zero in the paper's model. From a post-impact state (v_n >= 0) a_n >= 0 keeps
    v_n >= 0, so the work is >= 0: the model can only ADD energy this way. Measured on this
    setup over 0.3 s with the detach tolerance 1e-4 m (ambiguity 8), 12 starts: W / T(0) is
    at most 7.1e-4, median 8.2e-5 (1e-5 m: max 7.1e-4, median 1.5e-5; 1e-3 m: max 3.6e-3,
    median 1.5e-4); the identity itself holds to 6e-12 T(0).
    """
    theta, p, thd, pd, alpha, pegs = _peg_start(seed)
    run = simulate_hybrid(PAPER, theta, p, thd, pd, pegs, 0.3, alpha0=alpha, impacts=False)
    T0 = run.T[0]
    np.testing.assert_allclose(run.T - T0, run.work, rtol=0, atol=1e-9 * T0)
    assert run.work_towards.min() >= -1e-12 * T0  # no contact moves towards its peg
    assert run.work.min() >= -1e-12 * T0
    assert run.work[-1] <= 1e-3 * T0
    assert run.detach  # the contacts do leave (the hysteresis is crossed)


# --------------------------------------------------------------------------- hybrid runs (60)-(70)
PEG_R = 0.05  # [m]
#: Three pegs below the CMs of links 2, 6, 9 (1-based) of the straight VIII-B snake at y = 0,
#: their edges 4 cm below it; gaps between them 0.32-0.46 m > 2l (A4).
SIDEWAYS_PEGS = [(-0.49, -0.04 - PEG_R, PEG_R), (0.07, -0.04 - PEG_R, PEG_R),
                 (0.49, -0.04 - PEG_R, PEG_R)]  # fmt: skip


def sideways_start(n: int = 10):
    """The near-straight snake moving towards the pegs (-y) at 0.3 m/s: x0, xdot0."""
    rng = np.random.default_rng(0)
    x0 = np.zeros(n + 2)
    x0[: n - 1] = rng.normal(0.0, 0.02, n - 1)
    x0[n - 1] = 0.03
    xdot0 = np.zeros(n + 2)
    xdot0[n], xdot0[n + 1] = 0.05, -0.3
    xdot0[:n] = rng.normal(0.0, 0.1, n)
    return x0, xdot0


def test_hybrid_run_energy_impacts_and_contacts():
    """Frictionless pegs, no ground, no torque, 0.2 s with impacts and a detach:

    * T(t) - T(0) = contact work + the sum of the impact losses (to 1e-9 T(0));
    * each impact loses energy, and leaves every link with an impulse at v_n = 0;
    * during the flow no contact link moves into its peg (alpha_i v_n,i >= 0).
    """
    n = PAPER.n_links
    x0, xdot0 = sideways_start(n)
    qp, qd = to_theta_p(x0), to_theta_p(xdot0)
    run = simulate_hybrid(PAPER, qp[:n], qp[n:], qd[:n], qd[n:], SIDEWAYS_PEGS, 0.2)
    assert [int(e.new_links[0]) for e in run.impacts[:3]] == [1, 5, 8]
    assert run.detach and run.detach[0][1] == 1
    losses = np.array([e.dT for e in run.impacts])
    assert np.all(losses < 0)
    T0 = run.T[0]
    np.testing.assert_allclose(run.T[-1] - T0, run.work[-1] + losses.sum(), atol=1e-9 * T0)
    assert abs(run.work[-1]) < 1e-3 * T0
    v_n = np.einsum("ki,kij,kj->ki", run.alpha,
                    np.array([PAPER.normal_matrix(th) for th in run.theta]),
                    np.hstack((run.thetadot, run.pdot)))  # fmt: skip
    assert v_n.min() >= -1e-9


def test_mirrored_run_is_the_mirror_image():
    """Pegs and start mirrored about the x axis give the mirrored run (theta -> -theta,
    p_y -> -p_y, alpha -> -alpha, same impulses and impact times), with obstacle friction
    and a viscous ground."""
    n = PAPER.n_links
    x0, xdot0 = sideways_start(n)
    qp, qd = to_theta_p(x0), to_theta_p(xdot0)
    flip = np.ones(n + 2)
    flip[:n] = -1.0
    flip[n + 1] = -1.0
    pegs_m = [(x, -y, r) for x, y, r in SIDEWAYS_PEGS]
    kw = {"mu_o": 0.2, "ground": GroundViscous(0.2, 1.0)}
    t_eval = np.linspace(0.0, 0.17, 18)
    a = simulate_hybrid(PAPER, qp[:n], qp[n:], qd[:n], qd[n:], SIDEWAYS_PEGS, 0.17,
                        t_eval=t_eval, **kw)  # fmt: skip
    qm, qdm = flip * qp, flip * qd
    b = simulate_hybrid(PAPER, qm[:n], qm[n:], qdm[:n], qdm[n:], pegs_m, 0.17, t_eval=t_eval,
                        **kw)  # fmt: skip
    np.testing.assert_allclose(b.theta, -a.theta, atol=1e-9)
    np.testing.assert_allclose(b.p, a.p * (1.0, -1.0), atol=1e-9)
    np.testing.assert_array_equal(b.alpha, -a.alpha)
    assert len(a.impacts) == len(b.impacts) >= 2
    for ea, eb in zip(a.impacts, b.impacts):
        np.testing.assert_allclose(eb.t, ea.t, atol=1e-9)
        np.testing.assert_allclose(eb.impulse, ea.impulse, rtol=1e-7, atol=1e-10)
