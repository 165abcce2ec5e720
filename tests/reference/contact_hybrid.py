"""The oracle's own hybrid plant (Liljebäck et al., T-RO 2010, Sec. VI), numpy and scipy only.

:func:`simulate_hybrid` integrates the flow (68)-(69) of :class:`ContactReference` (the LCP
(53) in the right-hand side, scipy's DOP853) between the events (61)-(62) located by
``solve_ivp``'s event functions, and applies the jump maps (65)-(66) with the impulse LCP
(58). It is the yardstick for ``snake_pin.simulate(..., obstacles=...)`` and for the energy
and symmetry checks of ``test_contact_reference.py``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.integrate import solve_ivp

from .contact_closed_form import ContactReference

__all__ = ["RefImpactEvent", "RefRun", "simulate_hybrid"]


class RefRun(NamedTuple):
    """A run of :func:`simulate_hybrid`, sampled at ``t`` (K,): ``theta`` (K, N), ``p``
    (K, 2), ``thetadot`` (K, N), ``pdot`` (K, 2), ``alpha`` (K, N), the kinetic energy ``T``
    (K,) [J], the contact work ``work`` (K,) [J] = int lam . v_n dt and its parts on links
    moving away (``work_away``, v_n > 0) and towards their pegs (``work_towards``);
    ``impacts`` [:class:`RefImpactEvent`] and ``detach`` [(t, link)] (links 0-based)."""

    t: np.ndarray
    theta: np.ndarray
    p: np.ndarray
    thetadot: np.ndarray
    pdot: np.ndarray
    alpha: np.ndarray
    T: np.ndarray
    work: np.ndarray
    work_away: np.ndarray
    work_towards: np.ndarray
    impacts: list
    detach: list


class RefImpactEvent(NamedTuple):
    """One impulse LCP of :func:`simulate_hybrid`: time ``t`` [s], the ``new_links`` that
    impacted, all contact ``links`` after it and their ``impulse`` [N s], the change of
    kinetic energy ``dT`` [J] (<= 0)."""

    t: float
    new_links: np.ndarray
    links: np.ndarray
    impulse: np.ndarray
    dT: float


class _Hybrid:
    """The events (61)-(62) and jump maps (65)-(66) of :func:`simulate_hybrid`."""

    def __init__(self, ref, pegs, mu_o, ground, tau, detach_tolerance):
        self.ref, self.n = ref, ref.n_links
        self.pegs = np.asarray(pegs, dtype=float).reshape(-1, 3)
        self.mu_o, self.ground, self.tau, self.tol = mu_o, ground, tau, detach_tolerance
        self.alpha = np.zeros(self.n, dtype=int)

    def split(self, z):
        n = self.n
        return z[:n], z[n : n + 2], z[n + 2 : 2 * n + 2], z[2 * n + 2 : 2 * n + 4]

    def rhs(self, t, z):
        th, pp, thd, pd = self.split(z)
        tau = self.tau(t, th, pp, thd, pd)
        sol = self.ref.flow(th, pp, thd, pd, tau, self.alpha, self.mu_o, self.ground)
        if not sol.p_matrix:
            raise RuntimeError(f"the flow LCP matrix is not a P-matrix at t = {t}")
        v_n = (self.ref.selector(self.alpha) @ self.ref.normal_matrix(th)) @ np.concatenate(
            (thd, pd)
        )
        w = sol.lam * v_n
        return np.concatenate((thd, pd, sol.qddot, [w.sum(), w[v_n > 0].sum(), w[v_n <= 0].sum()]))

    def gaps_sides(self, z):
        """gap (N, k) [m] = dist(c_j, L_i) - R_j and side (N, k) = alpha-tilde of peg j,
        and v_n (N,) [m/s] (memoized on z: solve_ivp calls every event at the same z)."""
        key = z.tobytes()
        if key != getattr(self, "_key", None):
            self._key, self._memo = key, (*self._gaps_sides(z), self._v_n(z))
        return self._memo

    def _gaps_sides(self, z):
        th, pp, _, _ = self.split(z)
        r = self.ref.cm_positions(th, pp)
        tan = np.column_stack((np.cos(th), np.sin(th)))
        nrm = np.column_stack((-np.sin(th), np.cos(th)))
        d = self.pegs[None, :, :2] - r[:, None, :]  # (N, k, 2) CM to peg centre
        along = np.einsum("ia,ija->ij", tan, d)
        s = np.clip(along, -self.ref.half_lengths[:, None], self.ref.half_lengths[:, None])
        dist = np.linalg.norm(d - s[:, :, None] * tan[:, None, :], axis=2)  # as (31)
        side = -np.sign(np.einsum("ia,ija->ij", nrm, d))
        return dist - self.pegs[None, :, 2], side

    def v_n(self, z):
        return self.gaps_sides(z)[2]

    def _v_n(self, z):
        th, _, thd, pd = self.split(z)
        return self.ref.normal_matrix(th) @ np.concatenate((thd, pd))

    def events(self):
        out = []
        for i in range(self.n):
            if self.alpha[i] == 0:
                for j in range(self.pegs.shape[0]):
                    out.append(self._impact_event(i, j))
            else:
                out.append(self._detach_event(i))
        return out

    def _impact_event(self, i, j):
        def e(_t, z):  # (61): touching AND moving towards (side v_n < 0), x 1 s
            gap, side, v_n = self.gaps_sides(z)
            return max(gap[i, j], side[i, j] * v_n[i] * 1.0)

        e.terminal, e.direction, e.kind = True, -1.0, ("impact", i)
        return e

    def _detach_event(self, i):
        def e(_t, z):  # (62) with the hysteresis of ambiguity 8
            return self.gaps_sides(z)[0][i].min() - self.tol

        e.terminal, e.direction, e.kind = True, 1.0, ("detach", i)
        return e

    def impact(self, t, z):
        """(59) for every link touching a peg and moving towards it (ambiguity 9), repeated
        while the impulse makes another touching link move towards its peg."""
        z = z.copy()
        n, log = self.n, []
        for _ in range(n):
            gap, side, v_n = self.gaps_sides(z)
            touching = (self.alpha[:, None] == 0) & (gap <= 1e-12) & (side * v_n[:, None] < 0)
            new = np.flatnonzero(touching.any(axis=1))
            if new.size == 0:
                break
            for i in new:
                j = int(np.argmin(np.where(touching[i], gap[i], np.inf)))
                self.alpha[i] = int(side[i, j])
            th, _, thd, pd = self.split(z)
            imp = self.ref.impact(th, thd, pd, self.alpha)
            T0 = self.ref.kinetic_energy(th, thd, pd)
            z[n + 2 : 2 * n + 4] = imp.qdot_plus
            dT = self.ref.kinetic_energy(th, imp.qdot_plus[:n], imp.qdot_plus[n:]) - T0
            log.append(RefImpactEvent(t, new, imp.links, imp.impulse, dT))
        return z, log


def simulate_hybrid(
    ref: ContactReference,
    theta0,
    p0,
    thetadot0,
    pdot0,
    pegs,
    t_final: float,
    *,
    alpha0=None,
    mu_o: float = 0.0,
    ground=None,
    tau=None,
    impacts: bool = True,
    detach_tolerance: float = 1e-4,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    t_eval=None,
) -> RefRun:
    """The hybrid plant (60)-(70) of the oracle, integrated with scipy's DOP853.

    ``pegs`` (k, 3): ``(x, y, R)`` [m]. Flow: the LCP (53) with the current alpha. Impact of
    link i (61): ``max(gap_ij, alpha-tilde_ij v_n,i x 1 s)`` falls through 0 while
    alpha_i = 0; jump: alpha_i = alpha-tilde (the peg touched), one impulse LCP (58) for all
    touching links moving towards their pegs, repeated (ambiguity 9). Detach (62): the
    smallest gap of a contact link rises through ``detach_tolerance`` (ambiguity 8); alpha_i
    = 0, velocities continuous. ``impacts=False`` leaves out the impact events (links not in
    contact move freely). ``tau(t, theta, p, thetadot, pdot)`` gives the joint torques
    (default zero); ``alpha0`` the initial contact set (default none). Samples: ``t_eval``
    (default the solver's steps).
    """
    n = ref.n_links
    zero = np.zeros(n - 1)
    plant = _Hybrid(ref, pegs, mu_o, ground, tau or (lambda *_: zero), detach_tolerance)
    if alpha0 is not None:
        plant.alpha[:] = np.asarray(alpha0, dtype=int)
    z = np.concatenate((theta0, p0, thetadot0, pdot0, np.zeros(3)))
    impact_log = []
    if impacts:
        z, impact_log = plant.impact(0.0, z)
    ts, zs, alphas, detach, t0 = [], [], [], [], 0.0
    while True:
        events = [e for e in plant.events() if impacts or e.kind[0] == "detach"]
        sol = solve_ivp(plant.rhs, (t0, t_final), z, method="DOP853", rtol=rtol, atol=atol,
                        events=events or None, dense_output=True)  # fmt: skip
        if not sol.success:
            raise RuntimeError(sol.message)
        t1 = float(sol.t[-1])
        if t_eval is None:
            seg_t = sol.t
        else:
            te = np.asarray(t_eval, dtype=float)
            seg_t = te[(te >= t0) & ((te < t1) | ((te <= t1) & (sol.status == 0)))]
        ts.append(seg_t)
        zs.append(sol.sol(seg_t).T if seg_t.size else np.zeros((0, z.size)))
        alphas.append(np.tile(plant.alpha, (seg_t.size, 1)))
        if sol.status != 1:
            break
        k = next(k for k, ev in enumerate(sol.t_events) if len(ev))
        kind, link = events[k].kind
        t0, z = float(sol.t_events[k][0]), sol.y_events[k][0].copy()
        if kind == "detach":
            plant.alpha[link] = 0
            detach.append((t0, link))
        else:
            z, log = plant.impact(t0, z)
            impact_log += log
    t = np.concatenate(ts)
    Z = np.concatenate(zs)
    th, pp, thd, pd = plant.split(Z.T)
    T = np.array([ref.kinetic_energy(a, b, c) for a, b, c in zip(th.T, thd.T, pd.T)])
    return RefRun(t, th.T, pp.T, thd.T, pd.T, np.concatenate(alphas), T, Z[:, -3], Z[:, -2],
                  Z[:, -1], impact_log, detach)  # fmt: skip
