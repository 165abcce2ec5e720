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
frozen: that did not occur in this throw. It does in the 10-link throw of the slow test
below (structured field, 0.5 s): W = +2.07e-3 J, 0.085 % of T(0) = 2.43 J, 0.16 % of its
impact losses (1.31 J).
"""

from __future__ import annotations

import numpy as np
import pytest
from controllers import ZeroTorque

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
    return snake_pin.simulate(plant, ZeroTorque(), x0, xdot0, T_FINAL,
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
    assert abs(work) < 1e-9  # [J]: measured ~1e-15 J of the 0.24 J


#: The 10-link throw among the structured field's pegs (frictionless): VIII-B's shape, random
#: joint rates (seed 1, 1 rad/s), theta_N rate 0.5 rad/s, CM velocity (0.4, 0.3) m/s.
TEN_T_FINAL, TEN_RTOL, TEN_ATOL = 0.5, 1e-9, 1e-11  # [s], [-], [state units]


@pytest.mark.slow
def test_the_contact_work_of_a_ten_link_throw_is_measured():
    """The 10-link throw (7 impacts, 7 detaches): the budget closes and the contact work is
    NOT zero. Measured: W = +2.07e-3 J (energy added: contact links pressed again while
    moving away from their peg, v_n > 0 frozen by a_n = 0), 0.085 % of T(0) = 2.43 J and
    0.16 % of the impact losses (1.31 J); the budget's residual 4.7e-6 J. Its tolerance:
    across each event's sample interval the power jumps, so the trapezoid is off by up to
    DT_SAMPLE max|P| per event (1 event: 9e-6 J here); plus the integrator's, ~TEN_RTOL T."""
    from snake_pin.contact import named_field
    from snake_pin.designs import get_design

    plant = snake_pin.Snake.from_design(get_design("liljeback2010"), ViscousGround(0.0, 0.0))
    L = plant.layout
    theta = np.deg2rad([7, -32, -57, -46, -8, 33, 53, 45, 12, -23])  # VIII-B, tail -> head
    x0 = L.join(theta[:-1] - theta[1:], theta[-1], np.zeros(2))
    rng = np.random.default_rng(1)
    xdot0 = L.join(rng.normal(0.0, 1.0, 9), 0.5, np.array([0.4, 0.3]))
    field = PegField(named_field("structured").pegs, mu=0.0)
    traj = snake_pin.simulate(plant, ZeroTorque(), x0, xdot0, TEN_T_FINAL,
                              obstacles=field, rtol=TEN_RTOL, atol=TEN_ATOL,
                              dt_sample=DT_SAMPLE, method="RK45", max_wall_time=600)  # fmt: skip
    c = traj.contact
    assert c.n_impacts >= 3
    T0 = kinetic_energy(plant, traj.x[0], traj.xdot[0])
    Tf = kinetic_energy(plant, traj.x[-1], traj.xdot[-1])
    losses = [impact_loss(plant, x, a, links, lam)
              for _, x, _, a, links, lam in impact_states(plant, traj)]  # fmt: skip
    power = contact_power(plant, traj)
    work = float(np.trapezoid(power, traj.t))
    n_events = c.n_impacts + c.n_detaches
    atol = n_events * DT_SAMPLE * np.abs(power).max() + 10 * TEN_RTOL * T0
    np.testing.assert_allclose(Tf - T0, sum(losses) + work, rtol=0, atol=atol)
    assert max(losses) < 0.0
    assert abs(work) > 10 * atol  # measurably not zero: the paper's model's own work
