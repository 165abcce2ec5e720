"""The energy budget of the hybrid plant (issue 19, item 8): with frictionless pegs (mu_o = 0),
no ground force (a viscous ground with c_t = c_n = 0) and no torque, a snake thrown at pegs
changes its kinetic energy only by the impact losses and by the work of the contact forces,

    T(t_f) - T(0) = sum_impacts dT_k + integral of sum_i f_c,i v_n,i dt,

f_c,i the record's signed contact force along link i's local +y (ContactRecord.contact_force)
and v_n,i the velocity of link i's CM along that axis, computed here from
Snake.link_velocities (world frame) rotated by the link angle, and T from the links' masses,
inertias and velocities (not from the plant's mass matrix).

The impacts: the trajectory does not sample the event times, but its impacts record holds
(t, link, impulse) and the post-jump side alpha is the one of the next sample. The state at
an impact is the sample before it, extrapolated to t_k to second order (x and xdot are
smooth before the jump), and the loss of an inelastic impact is dT = -1/2 lam^T A lam with
A = Cbar M^-1 Cbar^T (Cbar the impacting links' signed normal rows): checked against the
plant's own impact map (snake_pin.contact.impact_lcp) run on that pre-impact state.

Measured (3 links, 0.3 s, two impacts, link 3 then held on its peg by up to 0.23 N): the two
impacts take 0.0856 J and 0.1085 J of the 0.2445 J thrown; the budget closes to ~3e-13 J,
and the contact work is below 1e-14 J: zero to round-off. In (53) a contact link with
lambda > 0 has a_n = 0, so its v_n stays at the value the impact left it, 0; the work
lambda v_n is non-zero only when a link leaves the peg (lambda = 0, v_n > 0) and is pressed
again (lambda > 0) before it detaches (the gap within detach_tolerance), with v_n > 0
frozen: that did not occur in this throw. See _report for the 10-link throw's figure.
"""

from __future__ import annotations

import numpy as np
import pytest

import snake_pin
from snake_pin import SnakeDesign
from snake_pin.contact import Peg, PegField, impact_lcp, normal_jacobian
from snake_pin.environments.viscous import ViscousGround

#: A 3-link snake (identical links of 0.14 m, 1 kg, 0.0016 kg m^2; the Liljebäck links).
THREE = SnakeDesign(n_links=3, link_length=(0.14,) * 3, link_mass=(1.0,) * 3,
                    link_inertia=(0.0016,) * 3, c_t=(1.0,) * 3, c_n=(10.0,) * 3,
                    name="three", visual="box", link_width=0.042)  # fmt: skip
#: Two frictionless pegs (x, y, R) [m] above the tail and the head link.
PEGS = ((-0.15, 0.08, 0.05), (0.16, 0.085, 0.05))
#: The throw: joint angles [rad], theta_N [rad], p [m]; their rates [rad/s, m/s].
Q0, THETA_N0, P0 = (0.1, -0.1), 0.0, (0.0, 0.0)
QDOT0, THETA_N_DOT0, P_DOT0 = (0.5, -0.8), 0.6, (0.05, 0.4)
T_FINAL = 0.3  # [s]: both impacts by 0.1 s, then link 3 held on its peg
DT_SAMPLE = 1e-4  # [s]: trapezoid error ~ dt^2 |dP/dt| T_FINAL / 12
#: The solver's tolerances: the state to ~1e-10 relative, the energy to ~1e-11 J.
RTOL, ATOL = 1e-10, 1e-12
#: The budget's tolerance [J], against T(0) = 0.24 J: 4e-9 of it. Its terms: the
#: integrator's error on T (~ RTOL T ~ 1e-11 J), the trapezoid (<= 1e-14 J here, P ~ 1e-15
#: W) and, across each impact's sample interval, P dt (<= 1e-18 J); the impact losses from
#: the extrapolated state: x to O(dt^3 |x'''|) ~ 1e-12, A(x) to ~1e-11 relative.
BUDGET_ATOL = 1e-9
#: The loss formula against impact_lcp on the same pre-impact state [J] (round-off only),
#: and the recorded impulses against impact_lcp's on the extrapolated state [N s] (the
#: extrapolation's error, ~ dt^2 |xddot| / 2 on xdot-, times the effective mass ~ 1 kg).
LOSS_ATOL, IMPULSE_ATOL = 1e-12, 1e-5


class ZeroTorque(snake_pin.Controller):
    """u = 0 at every joint [N m]."""

    def __init__(self, n_joints: int):
        self.n_joints = n_joints

    def control(self, t, x, xdot, z):
        return np.zeros(self.n_joints), np.zeros(0)


@pytest.fixture(scope="module")
def plant():
    return snake_pin.Snake.from_design(THREE, ViscousGround(c_t=0.0, c_n=0.0))


@pytest.fixture(scope="module")
def thrown(plant):
    """The throw's trajectory, densely sampled."""
    L = plant.layout
    x0 = L.join(np.array(Q0), THETA_N0, np.array(P0))
    xdot0 = L.join(np.array(QDOT0), THETA_N_DOT0, np.array(P_DOT0))
    field = PegField(tuple(Peg(x, y, r) for x, y, r in PEGS), mu=0.0)
    return snake_pin.simulate(plant, ZeroTorque(plant.n_joints), x0, xdot0, T_FINAL,
                              obstacles=field, rtol=RTOL, atol=ATOL, dt_sample=DT_SAMPLE,
                              method="RK45", max_wall_time=300)  # fmt: skip


def kinetic_energy(plant, x, xdot) -> float:
    """sum_i 1/2 m_i |v_i|^2 + 1/2 J_i theta_dot_i^2 [J], from the links' CM velocities."""
    v = plant.link_velocities(x, xdot)
    w = plant.layout.link_angles(xdot)  # theta_dot_i: linear in xdot like theta_i in x
    return float(0.5 * np.sum(plant.link_masses * np.sum(v**2, axis=1))
                 + 0.5 * np.sum(plant.link_inertias * w**2))  # fmt: skip


def normal_velocities(plant, x, xdot) -> np.ndarray:
    """v_n,i (N,) [m/s]: link i's CM velocity (world) along the link's local +y."""
    v = plant.link_velocities(x, xdot)
    th = plant.link_angles(x)
    return -np.sin(th) * v[:, 0] + np.cos(th) * v[:, 1]


def impact_states(plant, traj):
    """One (t_k, x, xdot-, alpha+, links, impulses) per impact event: the sample before it
    extrapolated to t_k to second order (the acceleration by a backward difference)."""
    out = []
    t, X, XD = traj.t, traj.x, traj.xdot
    imp = traj.contact.impacts
    for tk in np.unique(imp[:, 0]):
        rows = imp[imp[:, 0] == tk]
        k = int(np.searchsorted(t, tk)) - 1  # t[k] < tk <= t[k + 1]
        h = tk - t[k]
        acc = (XD[k] - XD[k - 1]) / (t[k] - t[k - 1])
        jerk_free = X[k] + XD[k] * h + 0.5 * acc * h**2
        alpha_plus = traj.contact.alpha[k + 1].astype(int)
        out.append((tk, jerk_free, XD[k] + acc * h, alpha_plus, rows[:, 1].astype(int), rows[:, 2]))
    return out


def impact_loss(plant, x, alpha_plus, links, lam) -> float:
    """-1/2 lam^T Cbar M^-1 Cbar^T lam [J] of an inelastic impulse lam on ``links``."""
    Cbar = alpha_plus[links][:, None] * normal_jacobian(plant, x)[links]
    A = Cbar @ np.linalg.solve(plant.mass_matrix(x), Cbar.T)
    return float(-0.5 * lam @ A @ lam)


def contact_power(plant, traj) -> np.ndarray:
    """sum_i f_c,i v_n,i (T,) [W] at the samples."""
    f = traj.contact.contact_force
    return np.array([f[k] @ normal_velocities(plant, traj.x[k], traj.xdot[k])
                     for k in range(len(traj.t))])  # fmt: skip


def test_the_throw_hits_both_pegs_and_rests_on_one(thrown):
    c = thrown.contact
    assert c.n_impacts == 2 and sorted(c.impacts[:, 1].astype(int)) == [0, 2]
    assert np.abs(c.contact_force).max() > 0.1  # [N]: a contact force acts in the flow


def test_the_kinetic_energy_is_the_plants(plant, thrown):
    """The independent T is Pinocchio's (so the budget below is the plant's energy)."""
    for k in range(0, len(thrown.t), 500):
        x, xd = thrown.x[k], thrown.xdot[k]
        np.testing.assert_allclose(kinetic_energy(plant, x, xd), plant.kinetic_energy(x, xd),
                                   rtol=1e-12, atol=1e-15)  # fmt: skip


def test_the_normal_velocity_is_the_contact_jacobians_row(plant, thrown):
    """v_n from the rotated CM velocity is C(x) xdot: the sign convention of f_c."""
    for k in range(0, len(thrown.t), 500):
        x, xd = thrown.x[k], thrown.xdot[k]
        np.testing.assert_allclose(normal_velocities(plant, x, xd), normal_jacobian(plant, x) @ xd,
                                   rtol=0, atol=1e-13)  # fmt: skip


def test_each_impact_loss_is_the_impact_maps(plant, thrown):
    """The loss from the recorded impulses is the plant's impact map's T+ - T- on the
    pre-impact state, <= 0 (impacts do not raise the energy), and its impulses are the
    recorded ones."""
    for _, x, xd_minus, alpha_plus, links, lam in impact_states(plant, thrown):
        res = impact_lcp(plant, x, xd_minus, alpha_plus)
        by_map = kinetic_energy(plant, x, res.xdot_plus) - kinetic_energy(plant, x, xd_minus)
        recorded = dict(zip(res.links.tolist(), res.impulse.tolist(), strict=True))
        np.testing.assert_allclose([recorded[i] for i in links], lam, rtol=0, atol=IMPULSE_ATOL)
        by_formula = impact_loss(plant, x, alpha_plus, res.links, res.impulse)
        np.testing.assert_allclose(by_formula, by_map, rtol=0, atol=LOSS_ATOL)
        assert by_map < 0.0


def test_the_energy_changes_by_the_impact_losses_and_the_contact_work(plant, thrown):
    """T(t_f) - T(0) = sum of the impact losses + the trapezoid of sum f_c v_n; the contact
    work is reported (zero to round-off in this throw, see the module docstring)."""
    t = thrown.t
    T0 = kinetic_energy(plant, thrown.x[0], thrown.xdot[0])
    Tf = kinetic_energy(plant, thrown.x[-1], thrown.xdot[-1])
    losses = [impact_loss(plant, x, a, links, lam)
              for _, x, _, a, links, lam in impact_states(plant, thrown)]  # fmt: skip
    power = contact_power(plant, thrown)
    work = float(np.trapezoid(power, t))
    np.testing.assert_allclose(Tf - T0, sum(losses) + work, rtol=0, atol=BUDGET_ATOL)
    assert sum(losses) < -0.5 * T0  # the impacts take most of the energy
    assert abs(work) < 1e-12 * T0 / 1e-3  # measured ~1e-15 J of the 0.24 J
