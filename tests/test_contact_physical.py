"""The physical contact model (issue 19, item 9): capsule links, the obstacle's normal, a
Coulomb cone solved by Pinocchio's ADMM / PGS, in a time-stepping plant.

Each check is against an independent computation: the contact point's Jacobian against
central finite differences of the material point's position (from the Snake's link
positions and angles, not Pinocchio's frame Jacobian); a held link against static
equilibrium; a sliding contact against the closed-form Coulomb solution on the finite-
difference Delassus matrix and the linear-momentum balance; the frictionless impulses
against the repo's exact LCP (:func:`snake_pin.contact.lcp.solve_lcp`); the Delassus matrix
against Pinocchio's ``computeDelassusMatrix``; a throw against the energy (no ground, no
torque, frictionless pegs) and mirror symmetry.
"""

from __future__ import annotations

import numpy as np
import pytest
from controllers import ZeroTorque
from test_contact_energy import THREE  # the 3-link Liljebäck snake

import snake_pin
from snake_control.config import PAPER, build_run
from snake_control.config.obstacles import ObstaclesConfig
from snake_control.errors import ExperimentError
from snake_pin.contact import Peg, PegField, PhysicalContact, solve_lcp
from snake_pin.contact.geometry import link_segments
from snake_pin.contact.physical import (
    PinocchioConeSolver,
    capsule_contacts,
    contact_point_jacobian,
)
from snake_pin.contact.stepping import contact_step
from snake_pin.environments.viscous import ViscousGround
from snake_pin.errors import ContactModelError, SimulationError

W = 0.021  # [m] capsule half-width
R = 0.05  # [m] peg radius
H = 1e-3  # [s] step of the step-level checks
TIGHT = PhysicalContact(link_half_width=W, time_step=H, tolerance=1e-13, max_iterations=20000)
FD_STEP = 1e-6  # central differences: error ~ FD_STEP^2 |p'''| ~ 1e-12 m/rad


@pytest.fixture(scope="module")
def plant():
    return snake_pin.Snake.from_design(THREE, ViscousGround(c_t=0.0, c_n=0.0))


def material_point(plant, x, x_ref, link, point_ref):
    """The world position at x of the material point of ``link`` that is at point_ref at
    x_ref (from link positions and angles only)."""
    c0, th0 = plant.link_positions(x_ref)[link], plant.link_angles(x_ref)[link]
    c, th = plant.link_positions(x)[link], plant.link_angles(x)[link]
    d = th - th0
    rot = np.array([[np.cos(d), -np.sin(d)], [np.sin(d), np.cos(d)]])
    return c + rot @ (np.asarray(point_ref) - c0)


def fd_jacobian(plant, x, contacts):
    """J (3m, N+2) rows (t_c, 0, n) by central differences of the material points."""
    m = len(contacts.link)
    J = np.zeros((3 * m, x.size))
    for k in range(m):
        link, p = int(contacts.link[k]), contacts.point[k]
        n = contacts.normal[k]
        t = np.array([-n[1], n[0]])
        for j in range(x.size):
            e = np.zeros(x.size)
            e[j] = FD_STEP
            dp = (material_point(plant, x + e, x, link, p)
                  - material_point(plant, x - e, x, link, p)) / (2 * FD_STEP)  # fmt: skip
            J[3 * k, j], J[3 * k + 2, j] = t @ dp, n @ dp
    return J


def one_peg_contact(plant, x, peg):
    field = PegField((peg,), mu=0.2)
    seg = link_segments(plant, x)
    contacts, _ = capsule_contacts(seg, field.centres, field.radii, W, 1e-3)
    return field, seg, contacts


def test_the_contact_jacobian_is_the_material_points_velocity(plant):
    x = plant.layout.join(np.array([0.4, -0.3]), 0.7, np.array([0.1, -0.2]))
    seg = link_segments(plant, x)
    head_end = seg.centre[2] + seg.half[2] * seg.tangent[2]
    u = np.array([np.cos(0.9), np.sin(0.9)])
    field = PegField((Peg(*(head_end + (R + W) * u), R), Peg(*(seg.centre[0] + 0.08 * (
        np.array([-seg.tangent[0, 1], seg.tangent[0, 0]]))), R)))  # fmt: skip
    contacts, _ = capsule_contacts(seg, field.centres, field.radii, W, 0.02)
    assert sorted(contacts.link.tolist()) == [0, 2]
    np.testing.assert_allclose(
        contact_point_jacobian(plant, x, contacts), fd_jacobian(plant, x, contacts), atol=1e-8
    )


def test_a_link_pressed_on_a_peg_is_held_by_that_force_along_the_obstacle_normal(plant):
    """A force F [N] on the head's end cap, towards a peg touching it off the link's normal:
    static equilibrium needs the contact force -F, along the OBSTACLE's normal."""
    x = plant.layout.join(np.array([0.2, -0.1]), 0.3, np.zeros(2))
    seg = link_segments(plant, x)
    end = seg.centre[2] + seg.half[2] * seg.tangent[2]
    angle = 0.3 + 0.7  # [rad]: 0.7 rad off the link's axis, so not along its normal
    u = np.array([np.cos(angle), np.sin(angle)])  # from the end point towards the peg
    field, seg, contacts = one_peg_contact(plant, x, Peg(*(end + (R + W) * u), R))
    assert contacts.link.tolist() == [2]
    np.testing.assert_allclose(contacts.normal[0], -u, atol=1e-12)
    np.testing.assert_allclose(contacts.point[0], end + W * u, atol=1e-12)
    np.testing.assert_allclose(contacts.gap, [0.0], atol=1e-12)
    F = 7.0  # [N]
    J = fd_jacobian(plant, x, contacts)
    Q = J[2] * (-F)  # the generalised force of F u = -F n at the contact point
    M = plant.mass_matrix(x)
    v_free = H * np.linalg.solve(M, Q)
    solver = PinocchioConeSolver(plant, field.mu, TIGHT)
    res = contact_step(plant, solver, field, x, v_free, M, H)
    np.testing.assert_allclose(res.impulse[0], [0.0, 0.0, F * H], atol=1e-10)
    np.testing.assert_allclose(res.force_world[2], F * contacts.normal[0], atol=1e-7)
    np.testing.assert_allclose(res.force_world[:2], 0.0, atol=1e-12)
    e_y = np.array([-seg.tangent[2, 1], seg.tangent[2, 0]])
    np.testing.assert_allclose(res.force[2], F * contacts.normal[0] @ e_y, atol=1e-7)
    np.testing.assert_allclose(res.xdot, 0.0, atol=1e-9)  # held


@pytest.mark.parametrize("solver", ["admm", "pgs"])
def test_a_sliding_contact_is_on_the_cone_and_decelerates_by_mu_n(plant, solver):
    """The straight snake slides along +x at v0 over a peg under its middle link, pressed
    on it by F: the Coulomb solution on the cone's edge, lambda_t = mu lambda_n against the
    slip, lambda_n from sigma_n = 0 on the (finite-difference) Delassus G; the CM's x speed
    changes by -mu lambda_n / m_total (linear momentum)."""
    mu, v0, F = 0.2, 0.5, 10.0  # [-], [m/s], [N]
    x = plant.straight_state(0.0, (0.0, 0.0))
    xdot = np.zeros_like(x)
    xdot[plant.layout.p] = (v0, 0.0)
    field = PegField((Peg(0.0, -(R + W), R),), mu=mu)
    seg = link_segments(plant, x)
    contacts, _ = capsule_contacts(seg, field.centres, field.radii, W, 1e-3)
    assert contacts.link.tolist() == [1]
    J = fd_jacobian(plant, x, contacts)
    M = plant.mass_matrix(x)
    v_free = xdot + H * np.linalg.solve(M, J[2] * (-F))
    G = J @ np.linalg.solve(M, J.T)
    g = J @ v_free
    slip = np.sign(g[0])  # the tangential velocity's sign (it stays sliding)
    lam_n = -g[2] / (G[2, 2] - mu * slip * G[2, 0])
    params = PhysicalContact(link_half_width=W, time_step=H, solver=solver,
                             tolerance=1e-13, max_iterations=20000)  # fmt: skip
    res = contact_step(plant, PinocchioConeSolver(plant, mu, params), field, x, v_free, M, H)
    lam = res.impulse[0]
    np.testing.assert_allclose(lam[2], lam_n, rtol=1e-7)
    np.testing.assert_allclose(lam[0], -slip * mu * lam_n, rtol=1e-7)
    np.testing.assert_allclose(lam[1], 0.0, atol=1e-12)
    assert slip == -1.0  # sigma_t = t_c . v = -v_x with t_c = (-n_y, n_x) = (-1, 0)
    # the world x impulse is -lambda_t = -mu lambda_n: the CM decelerates by mu N / m
    dv = res.xdot[plant.layout.p][0] - v_free[plant.layout.p][0]
    np.testing.assert_allclose(dv / H, -mu * (lam_n / H) / plant.total_mass, rtol=1e-7)


#: Agreement with the exact LCP [N s]: ADMM to 1e-8; Pinocchio 4.1's PGS stops after 1
#: iteration, reporting convergence, at 1.4e-7 N s off (measured, tolerance 1e-14; at a
#: tolerance of 1e-10 it stops after 0 iterations 4.5e-3 N s off): its stopping test is not
#: the complementarity of this problem.
LCP_ATOL = {"admm": 1e-8, "pgs": 1e-6}


@pytest.mark.parametrize("solver", ["admm", "pgs"])
def test_frictionless_impulses_are_the_exact_lcps(plant, solver):
    """mu = 0, no ground: Pinocchio's solver gives the impulses of the LCP on the normal
    rows of G (the repo's exact enumeration, solve_lcp)."""
    x = plant.layout.join(np.array([0.5, -0.6]), 0.2, np.zeros(2))
    seg = link_segments(plant, x)
    normals = np.column_stack([-seg.tangent[:, 1], seg.tangent[:, 0]])
    sides = (1.0, -1.0, 1.0)
    offsets = (0.0, 0.002, -0.001)  # [m] gaps: touching, open, overlapping
    pegs = tuple(
        Peg(*(seg.centre[i] + s * (R + W + o) * normals[i]), R)
        for i, (s, o) in enumerate(zip(sides, offsets, strict=True))
    )
    field = PegField(pegs, mu=0.0, allow_narrow_gaps=True)
    contacts, _ = capsule_contacts(seg, field.centres, field.radii, W, 0.01)
    assert sorted(contacts.link.tolist()) == [0, 1, 2]
    xdot = np.array([1.0, -2.0, 0.5, 0.3, 0.8])  # towards some of the pegs
    M = plant.mass_matrix(x)
    params = PhysicalContact(link_half_width=W, time_step=H, solver=solver,
                             tolerance=1e-14, max_iterations=50000)  # fmt: skip
    res = contact_step(plant, PinocchioConeSolver(plant, 0.0, params), field, x, xdot, M, H)
    J = fd_jacobian(plant, x, contacts)[2::3]
    b = np.where(
        contacts.gap >= 0,
        contacts.gap / H,
        np.maximum(params.correction_rate * contacts.gap, -params.max_correction_speed),
    )
    lcp = solve_lcp(J @ np.linalg.solve(M, J.T), J @ xdot + b)  # fmt: skip
    assert np.count_nonzero(lcp.x > 1e-9) >= 2  # a real multi-contact case
    np.testing.assert_allclose(res.impulse[:, 2], lcp.x, atol=LCP_ATOL[solver])
    np.testing.assert_allclose(res.impulse[:, :2], 0.0, atol=1e-11)  # PGS: mu = 1e-12


#: The throw of tests/test_contact_energy.py: two pegs above the tail and the head link.
PEGS = ((-0.15, 0.08, 0.05), (0.16, 0.085, 0.05))
Q0, THETA_N0, P0 = (0.1, -0.1), 0.0, (0.0, 0.0)
QDOT0, THETA_N_DOT0, P_DOT0 = (0.5, -0.8), 0.6, (0.05, 0.4)
T_THROW = 0.3  # [s]
H_THROW = 1e-4  # [s]
#: Penetration bound [m] (measured: 2.6e-6 m): a contact closes its gap exactly at the
#: velocity level; what is left is the geometry's curvature over a step and the start of
#: a contact inside the activation distance.
PENETRATION_TOL = 1e-5
#: Energy bound [J] on a growth above T(0) = 0.2445 J (measured: none at the samples;
#: T(0.3 s) = 0.0968 J): semi-implicit Euler's free flight oscillates by O(h |T'|).
ENERGY_TOL = 1e-4


def throw(plant, mirror=False, solver="admm"):
    s = -1.0 if mirror else 1.0
    L = plant.layout
    x0 = L.join(s * np.array(Q0), s * THETA_N0, np.array([P0[0], s * P0[1]]))
    xdot0 = L.join(s * np.array(QDOT0), s * THETA_N_DOT0, np.array([P_DOT0[0], s * P_DOT0[1]]))
    field = PegField(tuple(Peg(x, s * y, r) for x, y, r in PEGS), mu=0.0)
    contact = PhysicalContact(link_half_width=W, time_step=H_THROW, solver=solver)
    return snake_pin.simulate(plant, ZeroTorque(), x0, xdot0, T_THROW,
                              obstacles=field, contact=contact, dt_sample=0.01)  # fmt: skip


@pytest.fixture(scope="module")
def thrown(plant):
    return throw(plant)


def test_a_frictionless_throw_keeps_out_of_the_pegs_and_gains_no_energy(plant, thrown):
    traj = thrown
    c = traj.contact
    assert np.max(np.abs(c.contact_force)) > 0.1  # it hits
    assert c.max_penetration <= PENETRATION_TOL
    energy = [plant.kinetic_energy(x, v) for x, v in zip(traj.x, traj.xdot, strict=True)]
    assert max(energy) <= energy[0] + ENERGY_TOL
    assert energy[-1] < energy[0] - 0.01  # the inelastic contacts take energy
    assert traj.meta.extra["contact_model"]["time_step"] == H_THROW


def test_the_mirrored_throw_is_the_mirrored_trajectory(plant, thrown):
    a, b = thrown, throw(plant, mirror=True)
    flip = np.array([-1.0, -1.0, -1.0, 1.0, -1.0])  # q, theta_N, p_y change sign
    np.testing.assert_allclose(b.x, a.x * flip, atol=1e-7)
    np.testing.assert_allclose(b.xdot, a.xdot * flip, atol=1e-5)
    np.testing.assert_allclose(b.contact.contact_force, -a.contact.contact_force, atol=1e-4)


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"link_half_width": 0.0}, "link_half_width"),
        ({"link_half_width": float("nan")}, "link_half_width"),
        ({"time_step": -1e-3}, "time_step"),
        ({"solver": "lemke"}, "solver"),
        ({"tolerance": "tight"}, "tolerance"),
        ({"max_iterations": 1.5}, "max_iterations"),
        ({"correction_rate": 0.0}, "correction_rate"),
        ({"activation_distance": float("inf")}, "activation_distance"),
    ],
)
def test_a_bad_parameter_is_a_named_error(changes, field):
    with pytest.raises(ContactModelError) as info:
        PhysicalContact(**changes)
    assert info.value.field == field


def test_simulate_refuses_a_contact_model_without_obstacles_or_of_another_type(plant):
    x = plant.straight_state()
    with pytest.raises(SimulationError, match="needs obstacles"):
        snake_pin.simulate(plant, ZeroTorque(), x, 0 * x, 0.01, contact=PhysicalContact())
    field = PegField((Peg(5.0, 5.0, 0.05),))
    with pytest.raises(SimulationError, match="PhysicalContact"):
        snake_pin.simulate(plant, ZeroTorque(), x, 0 * x, 0.01, obstacles=field, contact="x")


def test_the_configuration_reaches_the_physical_model():
    assert ObstaclesConfig(field="structured").contact() is None  # the paper's by default
    assert ObstaclesConfig(model="physical").contact() is None  # no obstacles
    with pytest.raises(ExperimentError, match="obstacles.model must be one of") as info:
        ObstaclesConfig(field="structured", model="nope")
    assert info.value.parameter == "obstacles.model"
    with pytest.raises(ExperimentError) as info:
        ObstaclesConfig(field="structured", model="physical", link_half_width=-1.0)
    assert info.value.parameter == "obstacles.link_half_width"
    with pytest.raises(ExperimentError) as info:
        ObstaclesConfig(field="structured", model="physical", time_step=0.5)
    assert info.value.parameter == "obstacles.time_step"
    config = PAPER.replace({
        "robot.design": THREE, "environment.kind": "isotropic", "environment.mu": 0.3,
        "controller.kind": "obstacle_aided", "obstacles.pegs": ((0.0, 0.2, 0.05),),
        "obstacles.model": "physical", "obstacles.link_half_width": 0.015,
        "obstacles.time_step": 2e-4, "obstacles.contact_solver": "pgs",
        "solver.t_final": 0.01, "solver.dt_sample": 0.005,
    })  # fmt: skip
    traj = build_run(config).simulate()
    record = traj.meta.extra["contact_model"]
    assert (record["link_half_width"], record["time_step"], record["solver"]) == (
        0.015,
        2e-4,
        "pgs",
    )
    assert record["n_steps"] == 50
    assert traj.contact.contact_force.shape == (3, 3)


def test_the_command_line_sets_the_physical_model_of_a_scenario(tmp_path, capsys):
    from snake_control.cli import main

    out = tmp_path / "run"
    argv = ["simulate", "--scenario", "liljeback2010-structured", "--t-final", "0.01",
            "--set", "obstacles.model=physical", "--set", "obstacles.time_step=2e-4",
            "--out", str(out), "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    traj = snake_pin.Trajectory.load(out / "trajectory.npz")
    assert traj.meta.extra["contact_model"]["time_step"] == 2e-4
    assert traj.meta.extra["contact_model"]["n_steps"] == 50
    bad = [*argv[:-3], "--out", str(tmp_path / "bad"), "--no-progress"]
    bad[bad.index("obstacles.model=physical")] = "obstacles.model=nope"
    assert main(bad) == 1
    assert "obstacles.model must be one of" in capsys.readouterr().err


def test_the_delassus_matrix_is_pinocchios(plant):
    """G = J M^-1 J^T (paper coordinates, frame Jacobians) against Pinocchio's own
    ``computeDelassusMatrix`` of a ``RigidConstraintModel`` CONTACT_3D at the contact point,
    axes (t_c, e_z, n), on Pinocchio's (q, v)."""
    import pinocchio as pin

    from snake_pin.contact.physical import delassus

    x = plant.layout.join(np.array([0.4, -0.3]), 0.7, np.array([0.1, -0.2]))
    seg = link_segments(plant, x)
    normal = np.array([-seg.tangent[1, 1], seg.tangent[1, 0]])
    u = np.array([np.cos(0.4), np.sin(0.4)])
    field = PegField((Peg(*(seg.centre[1] - (R + W) * normal), R),
                      Peg(*(seg.centre[2] + seg.half[2] * seg.tangent[2] + (R + W) * u), R)),
                     allow_narrow_gaps=True)  # fmt: skip
    contacts, _ = capsule_contacts(seg, field.centres, field.radii, W, 1e-3)
    assert contacts.link.tolist() == [1, 2]
    G, _ = delassus(plant.mass_matrix(x), contact_point_jacobian(plant, x, contacts))
    model, data = plant.model, plant.data
    q, _ = plant.to_pinocchio(x)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    models, datas = pin.StdVec_RigidConstraintModel(), pin.StdVec_RigidConstraintData()
    for k, link in enumerate(contacts.link):
        joint = model.frames[plant.chain.cm_frame_ids[int(link)]].parentJoint
        n = np.array([*contacts.normal[k], 0.0])
        axes = np.column_stack([[-n[1], n[0], 0.0], [0.0, 0.0, 1.0], n])  # t_c x e_z = n
        where = data.oMi[joint].inverse() * pin.SE3(axes, np.array([*contacts.point[k], 0.0]))
        c = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, joint, where,
                                     pin.ReferenceFrame.LOCAL)  # fmt: skip
        models.append(c)
        datas.append(c.createData())
    D = pin.computeDelassusMatrix(model, data, q, models, datas)
    np.testing.assert_allclose(G, D, atol=1e-12)


@pytest.mark.slow
def test_the_contact_model_study_runs_and_writes_its_tables(tmp_path):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "study_contact_models.py"
    spec = importlib.util.spec_from_file_location("study_contact_models", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--t-final", "0.02", "--out", str(tmp_path)]) == 0
    table = (tmp_path / "contact_models.csv").read_text().splitlines()
    assert len(table) == 1 + len(module.RUNS)
    assert table[0].startswith("run,status,t_final_s,distance_x_m")
