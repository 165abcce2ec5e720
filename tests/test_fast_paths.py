"""The fast paths of the model against Pinocchio's per-frame computation, to 1e-12.

Snake's simulation path does not go through Pinocchio's frame Jacobians: the link CM
kinematics and the friction are closed-form planar sums (snake_pin.state.PlanarChain, in
numpy, and the generated scalar code of snake_pin.linearization.scalar_linearization),
and the dynamics use the CM-reduced form of Pinocchio's CRBA and nonlinear effects
without forming T^-1. Each is checked here against the straightforward path: Pinocchio's
frame placements, velocities and LOCAL Jacobians of the CM frames, T^-1 built in closed
form, M_x = T^-T M T^-1, the drift from Pinocchio's CM acceleration.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import snake_pin
from snake_control import PathFollowingController
from snake_control.heading import compensator_acceleration
from snake_pin import Snake, SnakeDesign
from snake_pin.linearization import partial_linearization_terms

TOL = 1e-12  # relative to max(1, the largest expected entry)
N_STATES = 8


@pytest.fixture(scope="module")
def snakes(tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "tapered6.urdf"
    path.write_text(snake_pin.urdf_string(snake_pin.get_design("tapered6")))
    return {
        "uniform2": Snake.from_design(SnakeDesign(2, 0.2, 0.5, 0.002, c_t=1.0, c_n=5.0)),
        "uniform4": Snake.from_design(snake_pin.PAPER_DESIGN),
        "uniform10": Snake.from_design(snake_pin.get_design("uniform10")),
        "tapered6": Snake.from_design(snake_pin.get_design("tapered6")),
        "tapered6_head_root": Snake.from_urdf(path, head="root"),
    }


NAMES = ("uniform2", "uniform4", "uniform10", "tapered6", "tapered6_head_root")


def close(actual, expected, tol=TOL, what=""):
    expected = np.asarray(expected, dtype=float)
    scale = max(1.0, float(np.max(np.abs(expected)))) if expected.size else 1.0
    np.testing.assert_allclose(
        np.asarray(actual, dtype=float), expected, rtol=0, atol=tol * scale, err_msg=what
    )


def as_xy(z: np.ndarray) -> np.ndarray:
    return np.column_stack([z.real, z.imag])


def straightforward(snake: Snake, x, xdot):
    """The old path: T, T^-1, per-frame Jacobians, M_x = T^-T M T^-1, h_x with the drift."""
    smap = snake.map
    q = smap.configuration(x)
    T = smap.velocity_matrix(q)
    Ti = smap.velocity_matrix_inverse(q, T)
    v = Ti @ xdot
    J = snake.cm_jacobians(q)  # computeJointJacobians + one getFrameJacobian per link
    fric_v = snake.friction_force_pin(q, v, J)
    model, data = snake.model, snake.model.createData()
    M = pin.crba(model, data, q)
    nle = pin.nonLinearEffects(model, data, q, v)
    pin.centerOfMass(model, data, q, v, np.zeros(model.nv))
    drift = np.zeros(snake.layout.size)
    drift[snake.layout.p] = data.acom[0][:2]
    Mx = Ti.T @ M @ Ti
    hx = Ti.T @ (nle - fric_v) - Mx @ drift
    return {"q": q, "v": v, "T": T, "Ti": Ti, "M": M, "Mx": Mx, "hx": hx, "fric_x": Ti.T @ fric_v,
            "drift": drift}  # fmt: skip


@pytest.mark.parametrize("name", NAMES)
def test_planar_kinematics_equal_pinocchio_frames(name, snakes, rng, random_state):
    snake = snakes[name]
    chain = snake.map.chain
    model, data = snake.model, snake.model.createData()
    frames = snake.snake_model.cm_frame_ids
    for _ in range(N_STATES):
        x, xdot = random_state(rng, snake.n_links)
        q, v = snake.to_pinocchio(x, xdot)
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        positions = [data.oMf[f].translation[:2] for f in frames]
        world = [pin.getFrameVelocity(model, data, f, pin.LOCAL_WORLD_ALIGNED).linear[:2]
                 for f in frames]  # fmt: skip
        local = [pin.getFrameVelocity(model, data, f, pin.LOCAL).linear[:2] for f in frames]
        close(as_xy(chain.positions(x)), positions, what="positions")
        close(as_xy(chain.velocities(x, xdot)), world, what="velocities")
        close(as_xy(chain.tangent_velocities(x, xdot)), local, what="(v_t, v_n)")
        angles = [
            np.arctan2(data.oMf[f].rotation[1, 0], data.oMf[f].rotation[0, 0]) for f in frames
        ]
        close(np.angle(np.exp(1j * (chain.angles(x) - angles))), 0.0, what="angles")


@pytest.mark.parametrize("name", NAMES)
def test_friction_paths_equal_the_per_frame_jacobians(name, snakes, rng, random_state):
    """numpy (PlanarChain.friction), generated scalar code and Snake.friction_force."""
    snake = snakes[name]
    chain = snake.map.chain
    n = snake.n_links
    for _ in range(N_STATES):
        x, xdot = random_state(rng, n)
        ref = straightforward(snake, x, xdot)["fric_x"]
        Q, total = chain.friction(x, xdot, snake._neg_c)
        close(np.r_[chain.U.T @ Q, total.real, total.imag], ref, what="numpy friction")
        Q, total = snake._scalar_friction(x.tolist(), xdot.tolist())
        close(np.r_[chain.U.T @ np.array(Q), total.real, total.imag], ref, what="scalar")
        close(snake.friction_force(x, xdot), ref, what="friction_force")
        # and in Pinocchio's velocity coordinates, as applied to ABA: F_v = T^T F_x
        q, v = snake.to_pinocchio(x, xdot)
        close(snake.map.P.T @ chain.friction(x, xdot, snake._neg_c)[0],
              snake.friction_force_pin(q, v)[2:]
              - snake.map.velocity_matrix(q)[snake.layout.p, 2:].T @ ref[-2:],
              what="P^T Q")  # fmt: skip


@pytest.mark.parametrize("name", NAMES)
def test_state_maps_without_the_inverse(name, snakes, rng, random_state):
    snake = snakes[name]
    smap = snake.map
    for _ in range(N_STATES):
        x, xdot = random_state(rng, snake.n_links)
        ref = straightforward(snake, x, xdot)
        q0, c, s = smap.shape_configuration(x)
        close(q0[2:], ref["q"][2:], what="configuration")
        assert q0[0] == q0[1] == 0.0
        assert (c, s) == (q0[2], q0[3])
        M = pin.crba(snake.model, snake.model.createData(), q0, pin.Convention.WORLD)
        close(M, ref["M"], what="M at the origin, WORLD convention")
        close(smap.velocity_from_momentum(xdot, M[:2, 2:], c, s), ref["v"], what="v")
        close(smap.G_inv @ smap.G, np.eye(snake.n_links), what="G")


@pytest.mark.parametrize("name", NAMES)
def test_dynamics_equal_the_straightforward_path(name, snakes, rng, random_state):
    snake = snakes[name]
    k = snake.n_joints
    for _ in range(N_STATES):
        x, xdot = random_state(rng, snake.n_links)
        ref = straightforward(snake, x, xdot)
        close(snake.mass_matrix(x), ref["Mx"], what="mass matrix")
        close(snake.bias(x, xdot), ref["hx"], what="bias")
        close(snake.coriolis(x, xdot), ref["hx"] + ref["fric_x"], what="coriolis")
        tau = rng.normal(0.0, 1.0, k)
        q, v = ref["q"], ref["v"]
        vdot = snake.aba_pin(q, v, tau)  # ABA with the per-frame friction
        close(snake.forward_dynamics(x, xdot, tau), ref["T"] @ vdot + ref["drift"], what="ABA")


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("path", ["scalar", "numpy"])
def test_linearization_paths_equal_the_straightforward_path(name, path, snakes, rng, random_state):
    snake = snakes[name]
    k = snake.n_joints
    for _ in range(N_STATES):
        x, xdot = random_state(rng, snake.n_links)
        ref = straightforward(snake, x, xdot)
        pl_ref = partial_linearization_terms(ref["Mx"], ref["hx"], k)
        pl = snake.partial_linearization(x, xdot)
        fl = (
            snake.factored_linearization(x, xdot)
            if path == "scalar"
            else (snake._factored_np(x, xdot))
        )
        assert isinstance(fl.beta, list) == (path == "scalar")
        for key in ("alpha", "zeta", "beta", "f", "coupling"):
            close(getattr(pl, key), getattr(pl_ref, key), what=key)
        # the numpy route of partial_linearization (the one of long snakes)
        for value, key in zip(snake._linearization_terms(x, xdot), ("alpha", "zeta", "beta", "f")):
            close(value, getattr(pl_ref, key), what=f"numpy {key}")
        close(fl.beta, pl_ref.beta, what="factored beta")
        close(fl.f, pl_ref.f, what="factored f")
        vartheta = rng.normal(0.0, 5.0, k)
        arg = vartheta.tolist() if path == "scalar" else vartheta
        close(fl.torques(arg), pl_ref.torques(vartheta), what="torques")
        full = fl.partial_linearization()
        close(full.alpha, pl_ref.alpha, what="alpha from the factored form")
        close(full.zeta, pl_ref.zeta, what="zeta from the factored form")


@pytest.fixture(scope="module")
def long_snake():
    return Snake.from_design(
        SnakeDesign(snake_pin.dynamics.SCALAR_MAX_LINKS + 1, 0.14, 0.3, 0.0016)
    )


def test_the_numpy_path_serves_long_snakes(long_snake):
    snake = long_snake
    assert snake._scalar is None
    x = snake.straight_state(0.3)
    x[: snake.n_joints] = 0.2 * np.sin(np.arange(snake.n_joints))
    xdot = np.linspace(-1.0, 1.0, snake.layout.size)
    fl = snake.factored_linearization(x, xdot)
    ref = straightforward(snake, x, xdot)
    pl_ref = partial_linearization_terms(ref["Mx"], ref["hx"], snake.n_joints)
    close(fl.beta, pl_ref.beta)
    close(fl.f, pl_ref.f)
    close(fl.torques(np.ones(snake.n_joints)), pl_ref.torques(np.ones(snake.n_joints)))
    close(snake.partial_linearization(x, xdot).alpha, pl_ref.alpha)
    tau = np.linspace(-1.0, 1.0, snake.n_joints)
    vdot = snake.aba_pin(ref["q"], ref["v"], tau)
    close(snake.forward_dynamics(x, xdot, tau), ref["T"] @ vdot + ref["drift"], what="ABA")
    close(snake.friction_force(x, xdot), ref["fric_x"], what="friction")


def test_bad_input_to_the_factored_path():
    snake = snakes_paper = Snake.from_design(snake_pin.PAPER_DESIGN)
    x, xdot = snake.straight_state(0.0), np.zeros(6)
    with pytest.raises(snake_pin.StateError):
        snake.factored_linearization(np.r_[x[:-1], np.nan], xdot)
    with pytest.raises(snake_pin.StateError):
        snakes_paper.factored_linearization(x, np.zeros(5))
    out = snake.factored_linearization(list(x), [0.0] * 6)  # lists are accepted
    assert len(out.beta) == 3


@pytest.mark.parametrize("name", ["uniform4", "tapered6", "tapered6_head_root", "long"])
def test_controller_equals_the_composition_of_its_parts(
    name, snakes, long_snake, rng, random_state
):
    """The controller's fused law (scalar and numpy paths) against gait.evaluate,
    compensator_acceleration (29), JointTracking.vartheta (24) and the partial
    linearisation's torques (14)."""
    snake = long_snake if name == "long" else snakes[name]
    ctrl = PathFollowingController(snake.n_links)
    k = snake.n_joints
    for _ in range(N_STATES):
        x, xdot = random_state(rng, snake.n_links)
        x[:k] *= 0.5  # a snake-like shape: sum(beta) well away from zero
        z = rng.normal(0.0, 0.3, 2)
        t = rng.uniform(0.0, 10.0)
        out = ctrl.control(snake, t, x, xdot, z)
        pl = snake.partial_linearization(x, xdot)
        S, dS, ddS = ctrl.gait.evaluate(t, k)
        tr, dtr, ddtr = ctrl.guidance.reference(x[-2:], xdot[-2:], pl.f[1:])
        sigma = ctrl.heading.sigma(tr, dtr, ddtr, x[k], xdot[k])
        kp, kd = ctrl.tracking.k_p, ctrl.tracking.k_d
        ddphi = compensator_acceleration(
            pl.beta, pl.f[0], S, dS, ddS, x[:k], xdot[:k], z[0], z[1], sigma, kp, kd
        )
        vartheta = ctrl.tracking.vartheta(S + z[0], dS + z[1], ddS + ddphi, x[:k], xdot[:k])
        scale = 1e-10
        close(out.z_dot, [z[1], ddphi], tol=scale, what="z_dot")
        close(out.tau, pl.torques(vartheta), tol=scale, what="tau")
        close(out.xddot, np.r_[vartheta, pl.unactuated_acceleration(vartheta)], tol=scale)
        close(out.xddot, snake.forward_dynamics(x, xdot, out.tau), tol=1e-9, what="xddot")


def test_signals_batch_equals_signals_at_each_sample(snakes):
    snake = snakes["uniform4"]
    ctrl = PathFollowingController(4)
    traj = snake_pin.simulate(snake, ctrl, snake.straight_state(1.0, (0.0, 0.5)), np.zeros(6), 1.0,
                              dt_sample=0.1)  # fmt: skip
    for i in (0, 4, len(traj.t) - 1):
        one = ctrl.signals(snake, traj.t[i], traj.x[i], traj.xdot[i], traj.z[i])
        assert set(one) == set(traj.signals)
        for key, value in one.items():
            np.testing.assert_array_equal(traj.signals[key][i], value, err_msg=key)


def test_reused_jacobian_changes_cost_not_accuracy(snakes):
    """simulate's finite-difference Jacobian, reused for jac_reuse seconds, against the
    solver's own; with it Radau and BDF also run the x-axis path (whose d/dp_x column is
    exactly zero: scipy's numerical Jacobian grows its step there until it overflows)."""
    snake = snakes["uniform4"]
    ctrl = PathFollowingController(4)
    x0 = snake.straight_state(np.pi / 2, (0.0, 1.0))
    kw = dict(dt_sample=0.5, record_signals=False, rtol=1e-9, atol=1e-10)
    own = snake_pin.simulate(snake, ctrl, x0, np.zeros(6), 2.0, jac_reuse=None, **kw)
    for method in ("LSODA", "Radau", "BDF"):
        run = snake_pin.simulate(snake, ctrl, x0, np.zeros(6), 2.0, method=method, **kw)
        assert run.meta["n_jac"] >= 1
        assert run.meta["solver"]["jac_reuse"] == snake_pin.simulation.DEFAULT_JAC_REUSE
        np.testing.assert_allclose(run.x, own.x, rtol=0, atol=1e-6, err_msg=method)
    assert own.meta["n_jac"] == 0 and own.meta["solver"]["jac_reuse"] is None
