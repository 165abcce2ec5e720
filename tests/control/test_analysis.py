"""Tests of snake_control.analysis: the matrices (42) and the exact reduced loop, gains, bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from snake_control.analysis import (
    HURWITZ_RTOL,
    analyze,
    analyze_range,
    exact_input_matrix,
    exact_reduced_eigenvalues,
    exact_reduced_matrix,
    head_error_lyapunov,
    head_error_matrix,
    hinf_norm,
    is_hurwitz,
    l2_gain_bound,
    lyapunov_p_hat,
    paper_a_hat,
    paper_b_hat,
    paper_c_hat,
    range_table,
    theta_error_ultimate_bound,
    ultimate_bound,
)
from snake_pin.errors import ControllerError

PAPER_GAINS = (5.0, 5.0, 500.0, 500.0)  # k_p, k_d, k_theta_p, k_theta_d of Sec. VI


def sweep_max(a, b, c, omegas):
    """max over omegas of sigma_max(C (j w I - A)^-1 B), by brute force."""
    n = a.shape[0]
    return max(
        np.linalg.svd(c @ np.linalg.solve(1j * w * np.eye(n) - a, b), compute_uv=False)[0]
        for w in omegas
    )


# --------------------------------------------------------------------------- (42)


def test_paper_a_hat_entries():
    a = paper_a_hat(2.0, 3.0, 7.0, 11.0, -1.6)
    expected = np.array(
        [
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [-7.0, -2.0, -11.0, -3.0],
            [7.0 / -1.6, -2.0, 11.0 / -1.6, -3.0],
        ]
    )
    np.testing.assert_array_equal(a, expected)
    np.testing.assert_array_equal(paper_b_hat(), [[0.0], [0.0], [0.0], [1.0]])
    np.testing.assert_array_equal(paper_c_hat(), [[1.0, 1.0, 1.0, 1.0]])


def paper_characteristic_roots(k_p, k_d, k_tp, k_td, sum_beta):
    """Roots of det(sI - A_hat) by hand: with x = (theta~, phi, theta~', phi'), (42) is
    theta~'' = -k_tp theta~ - k_td theta~' - k_p phi - k_d phi' and
    phi'' = (k_tp theta~ + k_td theta~') / b - k_p phi - k_d phi', so
    det = (s^2 + k_td s + k_tp)(s^2 + k_d s + k_p) + (k_d s + k_p)(k_td s + k_tp) / b."""
    pq = np.polymul([1.0, k_td, k_tp], [1.0, k_d, k_p])
    r = np.polymul([k_d, k_p], [k_td, k_tp]) / sum_beta
    return np.sort_complex(np.roots(np.polyadd(pq, r)))


@pytest.mark.parametrize("sum_beta", [-2.0, -1.5, -1.2])
def test_paper_a_hat_hurwitz_below_minus_one(sum_beta):
    eig = np.sort_complex(np.linalg.eigvals(paper_a_hat(*PAPER_GAINS, sum_beta)))
    expected = paper_characteristic_roots(*PAPER_GAINS, sum_beta)
    np.testing.assert_allclose(eig, expected, rtol=1e-10)
    assert np.all(expected.real < 0)
    assert is_hurwitz(paper_a_hat(*PAPER_GAINS, sum_beta))


@pytest.mark.parametrize("sum_beta", [-0.9, -0.5, -0.1])
def test_paper_a_hat_not_hurwitz_above_minus_one(sum_beta):
    a = paper_a_hat(*PAPER_GAINS, sum_beta)
    eig = np.linalg.eigvals(a)
    # constant coefficient of the characteristic polynomial is (1 + 1/b) k_p k_theta_p < 0:
    # a real positive eigenvalue
    real_pos = eig[(np.abs(eig.imag) < 1e-9) & (eig.real > 0)]
    assert real_pos.size == 1
    np.testing.assert_allclose(np.prod(eig).real, (1 + 1 / sum_beta) * 5.0 * 500.0, rtol=1e-9)
    assert not is_hurwitz(a)


def test_paper_a_hat_at_minus_one_is_exact_and_marginal():
    np.testing.assert_array_equal(
        paper_a_hat(*PAPER_GAINS, -1.0), exact_reduced_matrix(*PAPER_GAINS, -1.0)
    )
    assert not is_hurwitz(paper_a_hat(*PAPER_GAINS, -1.0))


def test_paper_a_hat_hurwitz_iff_sum_beta_below_minus_one_random_gains():
    rng = np.random.default_rng(1)
    for _ in range(200):
        gains = tuple(10.0 ** rng.uniform(-1, 3, 4))
        b_stable = -1.0 - 10.0 ** rng.uniform(-1, 1)
        b_unstable = -rng.uniform(0.05, 0.95)
        assert is_hurwitz(paper_a_hat(*gains, b_stable)), (gains, b_stable)
        assert not is_hurwitz(paper_a_hat(*gains, b_unstable)), (gains, b_unstable)


# --------------------------------------------------------------------------- exact model


def closed_loop_by_substitution(rng, gains, n_links):
    """Accelerations from (16), (24), (29), (32) by direct substitution on the manifold.

    Returns (x_hat, w, x_hat_dot, f_theta, sum_beta), with w = [f_thetaN, sum beta_i S_i'',
    theta_ref''] and f_theta the left side of (33).
    """
    k_p, k_d, k_tp, k_td = gains
    n_j = n_links - 1
    beta = -rng.uniform(0.1, 1.0, n_j)
    s, s_d, s_dd = rng.normal(size=(3, n_j))
    phi, phi_d = rng.normal(size=2)
    f_thn, th_ref, th_ref_d, th_ref_dd, th_n, th_n_d = rng.normal(size=6)
    q, q_d = s + phi, s_d + phi_d  # on the manifold q_tilde = 0
    tt, tt_d = th_ref - th_n, th_ref_d - th_n_d
    sigma = th_ref_dd + k_td * tt_d + k_tp * tt  # (32), k_theta_d on theta_tilde'
    summand = s_dd + k_d * s_d + k_p * s - k_p * q - k_d * q_d + 2 * k_p * phi + 2 * k_d * phi_d
    phi_dd = (-f_thn - np.sum(beta * summand) + sigma) / np.sum(beta)  # (29)
    q_ref, q_ref_d, q_ref_dd = s + phi, s_d + phi_d, s_dd + phi_dd  # (27)
    vartheta = q_ref_dd + k_d * (q_ref_d - q_d) + k_p * (q_ref - q)  # (24)
    th_n_dd = f_thn + np.sum(beta * vartheta)  # (16)
    # (28) written out must agree with (16)
    th_n_dd_28 = (
        f_thn
        + np.sum(beta * (s_dd + k_d * s_d + k_p * s - k_p * q - k_d * q_d))
        + np.sum(beta * (phi_dd + k_p * phi + k_d * phi_d))
    )
    assert th_n_dd == pytest.approx(th_n_dd_28, rel=1e-12, abs=1e-12)
    tt_dd = th_ref_dd - th_n_dd
    x = np.array([tt, phi, tt_d, phi_d])
    w = np.array([f_thn, np.sum(beta * s_dd), th_ref_dd])
    x_dot = np.array([tt_d, phi_d, tt_dd, phi_dd])
    f_theta = tt_dd + k_td * tt_d + k_tp * tt
    return x, w, x_dot, f_theta, float(np.sum(beta)), phi, phi_d


@pytest.mark.parametrize("n_links", [2, 4, 7])
def test_exact_reduced_matrix_matches_direct_substitution(n_links):
    rng = np.random.default_rng(n_links)
    for _ in range(20):
        gains = tuple(rng.uniform(0.5, 50.0, 4))
        x, w, x_dot, f_theta, b, phi, phi_d = closed_loop_by_substitution(rng, gains, n_links)
        a = exact_reduced_matrix(*gains, b)
        np.testing.assert_allclose(a @ x + exact_input_matrix(b) @ w, x_dot, rtol=1e-11, atol=1e-11)
        # the same with u = f_Phi2 of (36) through B_hat = e_4
        f_phi2 = (-w[0] - w[1] + w[2]) / b
        np.testing.assert_allclose(a @ x + paper_b_hat()[:, 0] * f_phi2, x_dot, atol=1e-11)
        # exact perturbation of (33): f_Theta = (sum beta)(k_p phi_o + k_d phi_o')
        assert f_theta == pytest.approx(b * (gains[0] * phi + gains[1] * phi_d), abs=1e-11)
        # the paper's (42) reproduces the substitution only if sum beta = -1
        if abs(b + 1.0) > 1e-3 and abs(gains[0] * phi + gains[1] * phi_d) > 1e-3:
            x_dot_paper = paper_a_hat(*gains, b) @ x + exact_input_matrix(b) @ w
            assert abs(x_dot_paper[2] - x_dot[2]) > 1e-6


def test_exact_reduced_matrix_entries_and_double_zero():
    k_p, k_d, k_tp, k_td = PAPER_GAINS
    b = -1.5
    a = exact_reduced_matrix(k_p, k_d, k_tp, k_td, b)
    np.testing.assert_array_equal(a[2], [-k_tp, b * k_p, -k_td, b * k_d])
    np.testing.assert_array_equal(a[3], [k_tp / b, -k_p, k_td / b, -k_d])
    np.testing.assert_allclose(a[2] + b * a[3], 0.0, atol=1e-12)
    eig = np.sort_complex(np.linalg.eigvals(a))
    closed = np.sort_complex(exact_reduced_eigenvalues(k_p, k_d, k_tp, k_td, b))
    np.testing.assert_allclose(closed[2:], [0.0, 0.0])
    np.testing.assert_allclose(eig[2:], 0.0, atol=1e-5)
    np.testing.assert_allclose(eig[:2], closed[:2], rtol=1e-9)
    # nonzero ones: roots of s^2 + 505 s + 505
    np.testing.assert_allclose(np.sort(closed[:2].real), np.sort(np.roots([1, 505, 505])))
    # Jordan block: rank 3, so the zero eigenvalue has geometric multiplicity 1
    assert np.linalg.matrix_rank(a) == 3
    assert not is_hurwitz(a)
    # theta_tilde + b phi_o is a double integrator: l A = 0 and m A = l
    left = np.array([0.0, 0.0, 1.0, b])
    np.testing.assert_allclose(left @ a, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.array([1.0, b, 0.0, 0.0]) @ a, left, atol=1e-12)


def test_exact_input_matrix_values():
    np.testing.assert_allclose(
        exact_input_matrix(-2.0),
        [[0, 0, 0], [0, 0, 0], [0, 0, 0], [0.5, 0.5, -0.5]],
    )


# --------------------------------------------------------------------------- Lyapunov, gains


@pytest.mark.parametrize("sum_beta", [-1.2, -1.5, -2.0, -4.0])
def test_lyapunov_p_hat_solves_47(sum_beta):
    a = paper_a_hat(*PAPER_GAINS, sum_beta)
    p = lyapunov_p_hat(a)
    np.testing.assert_allclose(a.T @ p + p @ a, -np.eye(4), atol=1e-10)
    np.testing.assert_array_equal(p, p.T)
    assert np.min(np.linalg.eigvalsh(p)) > 0.0


def test_lyapunov_p_hat_rejects_non_hurwitz():
    with pytest.raises(ControllerError, match="Hurwitz"):
        lyapunov_p_hat(paper_a_hat(*PAPER_GAINS, -0.5))
    with pytest.raises(ControllerError, match="Hurwitz"):
        lyapunov_p_hat(exact_reduced_matrix(*PAPER_GAINS, -1.5))
    with pytest.raises(ControllerError):
        lyapunov_p_hat(np.eye(2), q=-np.eye(2))


def test_is_hurwitz_tolerance():
    assert is_hurwitz(np.diag([-1.0, -2.0]))
    assert not is_hurwitz(np.diag([-1.0, 0.0]))
    assert not is_hurwitz(np.diag([-1.0, -0.5 * HURWITZ_RTOL]))
    assert is_hurwitz(np.diag([-1.0, -2.0 * HURWITZ_RTOL]))


def test_hinf_norm_known_systems():
    gain, freq = hinf_norm([[-1.0]], [[1.0]], [[1.0]])
    assert gain == pytest.approx(1.0, rel=1e-9)
    assert freq == pytest.approx(0.0, abs=1e-6)
    z = 0.1  # 1 / (s^2 + 2 z s + 1): peak 1 / (2 z sqrt(1 - z^2)) at sqrt(1 - 2 z^2)
    gain, freq = hinf_norm([[0.0, 1.0], [-1.0, -2 * z]], [0.0, 1.0], [1.0, 0.0])
    assert gain == pytest.approx(1 / (2 * z * math.sqrt(1 - z * z)), rel=1e-9)
    assert freq == pytest.approx(math.sqrt(1 - 2 * z * z), rel=1e-4)


@pytest.mark.parametrize("sum_beta", [-1.05, -1.2, -1.5, -2.0, -5.0])
def test_gamma_bound_vs_true_gain(sum_beta):
    a, b, c = paper_a_hat(*PAPER_GAINS, sum_beta), paper_b_hat(), paper_c_hat()
    gain, freq = hinf_norm(a, b, c)
    omegas = np.concatenate(([0.0], np.logspace(-4, 4, 20001)))
    swept = sweep_max(a, b, c, omegas)
    assert gain >= swept * (1 - 1e-9)
    assert gain == pytest.approx(swept, rel=1e-3)
    assert gain == pytest.approx(sweep_max(a, b, c, [freq]), rel=1e-9)
    bound = l2_gain_bound(a, b, c)
    eig_p = np.linalg.eigvalsh(lyapunov_p_hat(a))
    assert bound == pytest.approx(2 * eig_p[-1] ** 2 * 1.0 * 2.0 / eig_p[0], rel=1e-12)
    assert bound >= gain
    assert bound > 1e3 * gain  # (46) is very conservative here


def test_l2_gain_bound_rejects_bad_shapes():
    a = paper_a_hat(*PAPER_GAINS, -1.5)
    with pytest.raises(ControllerError):
        l2_gain_bound(a, np.ones(3), paper_c_hat())
    with pytest.raises(ControllerError):
        hinf_norm(a, paper_b_hat(), np.ones((1, 5)))
    with pytest.raises(ControllerError):
        hinf_norm(exact_reduced_matrix(*PAPER_GAINS, -1.5), paper_b_hat(), paper_c_hat())


# --------------------------------------------------------------------------- Theorem II


def test_head_error_lyapunov_solves_52():
    for k_tp, k_td in [(500.0, 500.0), (3.0, 0.7), (20.0, 90.0)]:
        a = head_error_matrix(k_tp, k_td)
        p = head_error_lyapunov(k_tp, k_td)
        q = np.diag([k_tp, k_td])
        np.testing.assert_allclose(a.T @ p + p @ a, -q, atol=1e-10 * k_tp)
        np.testing.assert_allclose(p, scipy.linalg.solve_continuous_lyapunov(a.T, -q), rtol=1e-10)
    np.testing.assert_allclose(head_error_lyapunov(500.0, 500.0), [[500.5, 0.5], [0.5, 0.501]])


def test_ultimate_bound_formulas():
    ub = ultimate_bound(500.0, 500.0, 5.0, 5.0, 2.0, gamma_young=1e-6)
    eig_p = np.linalg.eigvalsh(head_error_lyapunov(500.0, 500.0))
    k_star = 2 * eig_p[-1] * 5.0
    assert ub.k_p_star == pytest.approx(k_star) and ub.k_d_star == pytest.approx(k_star)
    assert ub.alpha_star == pytest.approx(-500.0 + 1e-6 * 2 * k_star**2)
    assert ub.alpha_star_negative
    assert ub.lam == pytest.approx(-ub.alpha_star / eig_p[-1])
    assert ub.r == pytest.approx(2.0 / math.sqrt(2 * eig_p[0] * 1e-6 * ub.lam))
    # a smaller lambda gives a larger bound (66)
    assert ultimate_bound(500.0, 500.0, 5.0, 5.0, 2.0, 1e-6, ub.lam / 4).r == pytest.approx(
        2 * ub.r
    )
    # too large gamma: alpha* >= 0, no bound
    bad = ultimate_bound(500.0, 500.0, 5.0, 5.0, 2.0, gamma_young=1e-4)
    assert not bad.alpha_star_negative and bad.alpha_star > 0 and math.isinf(bad.r)
    with pytest.raises(ControllerError):
        ultimate_bound(500.0, 500.0, 5.0, 5.0, 2.0, 1e-6, 2 * ub.lam)
    # sum_beta scales the perturbation: sum_beta = -2 is like doubling k_p, k_d
    np.testing.assert_allclose(
        ultimate_bound(500.0, 500.0, 5.0, 5.0, 1.0, sum_beta=-2.0).r,
        ultimate_bound(500.0, 500.0, 10.0, 10.0, 1.0).r,
    )


def test_ultimate_bound_automatic_gamma_is_optimal():
    best = ultimate_bound(50.0, 80.0, 2.0, 3.0, 1.0)
    assert best.alpha_star == pytest.approx(-best.q_eig_min / 2)
    for factor in (0.5, 0.9, 1.1, 1.5):
        other = ultimate_bound(50.0, 80.0, 2.0, 3.0, 1.0, gamma_young=best.gamma_young * factor)
        assert other.r > best.r


def test_ultimate_bound_monotonicity_in_k_theta():
    ks = np.geomspace(50.0, 500.0, 6)
    # holding the paper's k_p*, k_d* of (58) fixed: the bound (66) shrinks
    starred = [ultimate_bound(k, k, 5.0, 5.0, 1.0, starred=True).r for k in ks]
    assert np.all(np.diff(starred) < 0)
    # holding the physical k_p, k_d fixed (k_p* = 2 lambda_max(P) k_p grows): it GROWS
    physical = [ultimate_bound(k, k, 5.0, 5.0, 1.0).r for k in ks]
    assert np.all(np.diff(physical) > 0)
    f = math.sqrt(50.0)
    refined = [theta_error_ultimate_bound(k, k, f, method="refined") for k in ks]
    l1 = [theta_error_ultimate_bound(k, k, f, method="l1") for k in ks]
    lyap = [theta_error_ultimate_bound(k, k, f) for k in ks]
    assert np.all(np.diff(refined) < 0)
    assert np.all(np.diff(l1) < 0)
    assert np.all(np.diff(lyap) > 0)  # lambda_max(P) cross term: grows like sqrt(k)
    assert np.all(np.array(l1) <= np.array(refined))
    assert np.all(np.array(refined) <= np.array(lyap))


def test_theta_error_ultimate_bound_values():
    k_tp, k_td, f = 10.0, 7.0, 0.3
    p = head_error_lyapunov(k_tp, k_td)
    eig_p = np.linalg.eigvalsh(p)
    expected = 2 * eig_p[-1] * f / 7.0 * math.sqrt(eig_p[-1] / eig_p[0])
    assert theta_error_ultimate_bound(k_tp, k_td, f) == pytest.approx(expected, rel=1e-12)
    refined = 2 * np.linalg.norm(p[:, 1]) * f / 7.0 * math.sqrt(eig_p[-1] / eig_p[0])
    assert theta_error_ultimate_bound(k_tp, k_td, f, method="refined") == pytest.approx(refined)
    # overdamped: h_1 >= 0 so ||h_1||_1 = 1/k_tp and ||h_2||_1 = 2 max h_1
    s1, s2 = np.roots([1.0, k_td, k_tp]).real
    t_star = math.log(s2 / s1) / (s1 - s2)
    h1_max = (math.exp(s1 * t_star) - math.exp(s2 * t_star)) / (s1 - s2)
    exact = f * math.hypot(1.0 / k_tp, 2 * h1_max)
    assert theta_error_ultimate_bound(k_tp, k_td, f, method="l1") == pytest.approx(exact, rel=1e-8)
    assert theta_error_ultimate_bound(k_tp, k_td, 0.0) == 0.0


def test_l1_bound_underdamped_against_dense_quadrature_and_bang_bang():
    """Underdamped head loop: ||h_i||_1 by dense quadrature; F ||h_1||_1 is attained."""
    k_tp, k_td, f = 100.0, 4.0, 1.0
    a = head_error_matrix(k_tp, k_td)
    t = np.linspace(0.0, 25.0, 500001)
    # exp(A t) e_2 from the eigen-decomposition (independent of the module's formula)
    lam, vec = np.linalg.eig(a)
    coef = np.linalg.solve(vec, [0.0, 1.0])
    h = (np.exp(np.outer(t, lam)) * coef) @ vec.T
    l1 = np.trapezoid(np.abs(h.real), t, axis=0)
    bound = theta_error_ultimate_bound(k_tp, k_td, f, method="l1")
    assert bound == pytest.approx(f * np.linalg.norm(l1), rel=1e-6)
    # bang-bang input f(t) = F sign(h_1(T - t)) drives theta_tilde(T) to F ||h_1||_1;
    # simulate it exactly with a zero-order hold (switching errors are O(dt^2) as h_1 ~ 0)
    big_t, dt = 25.0, 1e-3
    phi = scipy.linalg.expm(a * dt)
    gam = np.linalg.solve(a, (phi - np.eye(2)) @ [0.0, 1.0])
    mid = np.arange(int(round(big_t / dt))) * dt + 0.5 * dt
    h1_mid = ((np.exp(np.outer(big_t - mid, lam)) * coef) @ vec.T)[:, 0].real
    x = np.zeros(2)
    for u in f * np.sign(h1_mid):
        x = phi @ x + gam * u
    assert x[0] == pytest.approx(f * l1[0], rel=1e-4)
    assert x[0] <= bound


# --------------------------------------------------------------------------- report


def test_analyze_report_values():
    rep = analyze(*PAPER_GAINS, -1.5)
    assert rep.paper_is_hurwitz and not rep.exact_is_hurwitz
    np.testing.assert_allclose(rep.a_paper, paper_a_hat(*PAPER_GAINS, -1.5))
    np.testing.assert_allclose(rep.a_exact, exact_reduced_matrix(*PAPER_GAINS, -1.5))
    np.testing.assert_allclose(rep.eig_exact[:2], 0.0)
    expected = paper_characteristic_roots(*PAPER_GAINS, -1.5)
    np.testing.assert_allclose(np.sort_complex(rep.eig_paper), expected, rtol=1e-10)
    assert rep.eig_paper.real.max() == pytest.approx(expected.real.max(), rel=1e-10)
    assert rep.hinf_paper == pytest.approx(hinf_norm(rep.a_paper, rep.b_hat, rep.c_hat)[0])
    assert rep.gamma_bound_paper == pytest.approx(l2_gain_bound(rep.a_paper, rep.b_hat, rep.c_hat))
    assert rep.gamma_bound_paper > rep.hinf_paper
    assert rep.p_hat_exact is None and rep.hinf_exact is None and rep.gamma_bound_exact is None
    with pytest.raises(ValueError):
        rep.a_paper[0, 0] = 1.0  # read-only
    text = rep.summary()
    assert "sum_beta=-1.5" in text and "Hurwitz" in text and "yes" in text


def test_analyze_not_hurwitz_report():
    rep = analyze(*PAPER_GAINS, -0.5)
    assert not rep.paper_is_hurwitz
    assert rep.p_hat_paper is None and rep.gamma_bound_paper is None and rep.hinf_paper is None
    expected = paper_characteristic_roots(*PAPER_GAINS, -0.5)
    np.testing.assert_allclose(np.sort_complex(rep.eig_paper), expected, rtol=1e-10)
    assert expected.real.max() > 1.0  # a real unstable root (5.75 1/s)


def test_analyze_range_and_table():
    betas = [-0.5, -1.0, -1.2, -2.0]
    reports = analyze_range(*PAPER_GAINS, betas)
    assert [r.sum_beta for r in reports] == betas
    assert [r.paper_is_hurwitz for r in reports] == [False, False, True, True]
    table = range_table(reports)
    assert len(table.splitlines()) == 2 + len(betas)
    assert "-1.2" in table.splitlines()[4]


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "args",
    [
        (0.0, 5.0, 500.0, 500.0, -1.5),
        (5.0, -1.0, 500.0, 500.0, -1.5),
        (5.0, 5.0, math.nan, 500.0, -1.5),
        (5.0, 5.0, 500.0, math.inf, -1.5),
        (5.0, 5.0, 500.0, 500.0, 0.0),
        (5.0, 5.0, 500.0, 500.0, 1.0),
        (5.0, 5.0, 500.0, 500.0, math.nan),
        (5.0, 5.0, 500.0, "500", -1.5),
        (True, 5.0, 500.0, 500.0, -1.5),
    ],
)
def test_bad_input_raises(args):
    for func in (paper_a_hat, exact_reduced_matrix, exact_reduced_eigenvalues, analyze):
        with pytest.raises(ControllerError):
            func(*args)


def test_bad_input_other_functions():
    with pytest.raises(ControllerError):
        exact_input_matrix(0.0)
    with pytest.raises(ControllerError):
        analyze_range(*PAPER_GAINS, [])
    with pytest.raises(ControllerError):
        analyze_range(*PAPER_GAINS, [-1.5, 0.0])
    with pytest.raises(ControllerError):
        lyapunov_p_hat(np.ones((2, 3)))
    with pytest.raises(ControllerError):
        lyapunov_p_hat([[math.nan, 0.0], [0.0, -1.0]])
    with pytest.raises(ControllerError):
        head_error_lyapunov(0.0, 1.0)
    with pytest.raises(ControllerError):
        ultimate_bound(500.0, 500.0, 5.0, 5.0, -1.0)
    with pytest.raises(ControllerError):
        ultimate_bound(500.0, 500.0, 5.0, 5.0, 1.0, sum_beta=0.0)
    with pytest.raises(ControllerError):
        ultimate_bound(500.0, 500.0, 5.0, 5.0, 1.0, gamma_young=0.0)
    with pytest.raises(ControllerError):
        theta_error_ultimate_bound(1.0, 1.0, -1.0)
    with pytest.raises(ControllerError):
        theta_error_ultimate_bound(1.0, 1.0, 1.0, method="nope")
    with pytest.raises(ControllerError):
        is_hurwitz(np.eye(2), rtol=-1.0)
