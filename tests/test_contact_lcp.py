"""The exact LCP solvers against brute force, and the P-matrix test against principal minors."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from snake_pin.contact import is_p_matrix, lemke, solve_lcp
from snake_pin.errors import ContactError


def brute_force(A, a):
    """Every complementary basis (independent of snake_pin): the solutions found."""
    m = len(a)
    found = []
    for support in itertools.product((False, True), repeat=m):
        s = np.array(support)
        x = np.zeros(m)
        if s.any():
            x[s] = np.linalg.solve(A[np.ix_(s, s)], -a[s])
        y = a + A @ x
        if np.all(x >= -1e-10) and np.all(y >= -1e-10):
            found.append(x)
    return found


def random_p_matrix(rng, m, skew=0.5):
    """A + A^T > 0 (so a P-matrix): SPD plus a skew part."""
    B = rng.normal(size=(m, m))
    S = rng.normal(size=(m, m))
    return B @ B.T + 0.1 * np.eye(m) + skew * (S - S.T)


@pytest.mark.parametrize("m", [1, 2, 3, 5, 8])
def test_enumeration_matches_brute_force_on_random_p_matrices(m):
    rng = np.random.default_rng(m)
    for _ in range(10):
        A = random_p_matrix(rng, m)
        a = rng.normal(size=m)
        sols = brute_force(A, a)
        assert len(sols) == 1  # a P-matrix: exactly one solution
        got = solve_lcp(A, a)
        np.testing.assert_allclose(got.x, sols[0], atol=1e-10)
        np.testing.assert_allclose(got.y, a + A @ got.x, atol=1e-11)
        assert got.x.min() >= 0 and got.y.min() >= -1e-12
        assert abs(got.x @ got.y) < 1e-10


@pytest.mark.parametrize("m", [3, 6, 12])
def test_lemke_matches_brute_force(m):
    rng = np.random.default_rng(100 + m)
    for _ in range(5):
        A = random_p_matrix(rng, m)
        a = rng.normal(size=m)
        x, y = lemke(A, a)
        if m <= 8:
            np.testing.assert_allclose(x, brute_force(A, a)[0], atol=1e-9)
        assert x.min() >= 0 and y.min() >= -1e-10 and abs(x @ y) < 1e-9
        np.testing.assert_allclose(y, a + A @ x, atol=1e-10)
    sol = solve_lcp(A, a)  # m = 12 > ENUMERATION_MAX goes to Lemke
    assert sol.method == ("lemke" if m > 10 else "enumeration")


def test_known_cases():
    # one contact pressed: 4 x - 2 = 0
    sol = solve_lcp([[4.0]], [-2.0])
    np.testing.assert_allclose(sol.x, [0.5], rtol=1e-15)
    np.testing.assert_allclose(sol.y, [0.0], atol=1e-15)
    # a >= 0: nothing pressed
    sol = solve_lcp(np.eye(3), [1.0, 0.0, 2.0])
    assert sol.method == "trivial" and not sol.x.any()
    # identity: x = max(-a, 0), y = max(a, 0)
    a = np.array([-1.0, 2.0, -3.0, 0.5])
    sol = solve_lcp(np.eye(4), a)
    np.testing.assert_allclose(sol.x, np.maximum(-a, 0), atol=1e-15)
    np.testing.assert_allclose(sol.y, np.maximum(a, 0), atol=1e-15)


def test_bad_input_is_a_named_error():
    with pytest.raises(ContactError):
        solve_lcp(np.eye(2), [1.0, np.nan])
    with pytest.raises(ContactError):
        solve_lcp(np.eye(3), [1.0, 2.0])


def all_principal_minors_positive(A):
    m = len(A)
    return all(
        np.linalg.det(A[np.ix_(s, s)]) > 0
        for k in range(1, m + 1)
        for s in itertools.combinations(range(m), k)
    )


def test_p_matrix_test_matches_principal_minors():
    rng = np.random.default_rng(7)
    seen = {True: 0, False: 0}
    for _ in range(300):
        m = int(rng.integers(1, 6))
        A = rng.normal(size=(m, m)) + rng.uniform(0, 2.5) * np.eye(m)
        expected = all_principal_minors_positive(A)
        assert is_p_matrix(A) == expected
        seen[expected] += 1
    assert min(seen.values()) > 20  # both kinds were tested
    # a P-matrix whose symmetric part is indefinite (the recursive branch)
    A = np.array([[1.0, -3.0], [0.0, 1.0]])
    assert all_principal_minors_positive(A) and is_p_matrix(A)
    assert not is_p_matrix(np.array([[1.0, 2.0], [2.0, 1.0]]))


@pytest.mark.parametrize("m", [2, 4, 7])
def test_a_guessed_support_changes_nothing(m):
    """The flow LCP tries the last solve's support first: any guess, right or wrong, gives
    the one solution brute force finds (a P-matrix)."""
    rng = np.random.default_rng(10 + m)
    for _ in range(10):
        A = random_p_matrix(rng, m)
        a = rng.normal(size=m)
        (expected,) = brute_force(A, a)
        for guess in (expected > 0, ~(expected > 0), rng.random(m) < 0.5):
            got = solve_lcp(A, a, guess)
            np.testing.assert_allclose(got.x, expected, atol=1e-10)
            assert got.y.min() >= -1e-12 and abs(got.x @ got.y) < 1e-10
