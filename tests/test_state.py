"""State maps between the paper's (x, xdot) and Pinocchio's (q, v); input checks.

Also what "head = root" means physically: the same URDF loaded with head="root" is the
same robot with the links numbered from the other end; its coordinates are
    theta'_i = theta_{N+1-i} + pi,  q' = -reverse(q),  theta'_N = theta_1 + pi,  p' = p,
and its joint torques tau' = -reverse(tau) (same power tau' . q'dot = tau . qdot).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import snake_pin
from snake_pin import Snake, SnakeDesign, StateError, StateLayout


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


DESIGNS = {
    "uniform2": SnakeDesign(2, 0.2, 0.5, 0.002, c_t=1.0, c_n=5.0),
    "paper": snake_pin.PAPER_DESIGN,
    "uniform10": snake_pin.get_design("uniform10"),
    "tapered6": snake_pin.get_design("tapered6"),
}


@pytest.fixture(scope="module")
def snakes():
    return {name: Snake.from_design(d) for name, d in DESIGNS.items()}


@pytest.fixture(scope="module")
def tapered_both_ways(tmp_path_factory):
    path = snake_pin.write_urdf(
        snake_pin.get_design("tapered6"), tmp_path_factory.mktemp("urdf") / "t6.urdf"
    )
    return Snake.from_urdf(path), Snake.from_urdf(path, head="root")


# -- layout -----------------------------------------------------------------------------


def test_state_layout_slices():
    lay = StateLayout(4)
    assert (lay.n_joints, lay.size) == (3, 6)
    x = np.arange(6.0)
    np.testing.assert_array_equal(x[lay.q], [0, 1, 2])
    assert x[lay.theta_n] == 3
    np.testing.assert_array_equal(x[lay.p], [4, 5])
    np.testing.assert_array_equal(x[lay.unactuated], [3, 4, 5])
    q, theta_n, p = lay.split(x)
    np.testing.assert_array_equal(lay.join(q, theta_n, p), x)
    assert Snake.from_design(DESIGNS["uniform2"]).layout == StateLayout(2)


# -- round trips ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_round_trip_x_to_pinocchio_and_back(name, snakes, rng, random_state):
    snake = snakes[name]
    lay = snake.layout
    for _ in range(10):
        x, xdot = random_state(rng, snake.n_links)
        q, v = snake.to_pinocchio(x, xdot)
        assert q.shape == (snake.model.nq,) and v.shape == (snake.model.nv,)
        np.testing.assert_allclose(np.hypot(q[2], q[3]), 1.0, rtol=1e-15)
        x2, xdot2 = snake.from_pinocchio(q, v)
        np.testing.assert_allclose(x2[lay.q], x[lay.q], rtol=0, atol=1e-12)
        np.testing.assert_allclose(x2[lay.p], x[lay.p], rtol=0, atol=1e-12)
        # theta_N comes back modulo 2 pi (documented)
        np.testing.assert_allclose(_wrap(x2[lay.theta_n] - x[lay.theta_n]), 0.0, atol=1e-12)
        np.testing.assert_allclose(xdot2, xdot, rtol=0, atol=1e-12)
        q_only, none = snake.to_pinocchio(x)
        assert none is None
        np.testing.assert_array_equal(q_only, q)


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_round_trip_pinocchio_to_x_and_back(name, snakes, rng):
    snake = snakes[name]
    model = snake.model
    for _ in range(10):
        q = pin.neutral(model)
        phi = rng.uniform(-np.pi, np.pi)
        q[:4] = [*rng.uniform(-2, 2, 2), np.cos(phi), np.sin(phi)]
        # random angles on every snake joint (continuous: cos, sin)
        for jid in snake.chain.joint_ids:
            j = model.joints[jid]
            a = rng.uniform(-1.0, 1.0)
            q[j.idx_q : j.idx_q + j.nq] = [a] if j.nq == 1 else [np.cos(a), np.sin(a)]
        v = rng.normal(0.0, 1.0, model.nv)
        x, xdot = snake.from_pinocchio(q, v)
        q2, v2 = snake.to_pinocchio(x, xdot)
        np.testing.assert_allclose(q2, q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(v2, v, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_pinocchio_center_of_mass_is_p_and_its_velocity_is_pdot(name, snakes, rng, random_state):
    """v's root linear part is LOCAL: Pinocchio's own CM velocity must equal pdot."""
    snake = snakes[name]
    for _ in range(10):
        x, xdot = random_state(rng, snake.n_links)
        q, v = snake.to_pinocchio(x, xdot)
        data = pin.Data(snake.model)
        pin.centerOfMass(snake.model, data, q, v)
        np.testing.assert_allclose(data.com[0][:2], x[-2:], rtol=0, atol=1e-12)
        np.testing.assert_allclose(data.vcom[0][:2], xdot[-2:], rtol=0, atol=1e-12)
        np.testing.assert_allclose(snake.center_of_mass(x), x[-2:], rtol=0, atol=1e-12)


def test_pinocchio_cm_velocity_with_the_head_at_the_root(tapered_both_ways, rng, random_state):
    _, root = tapered_both_ways
    data = pin.Data(root.model)
    for _ in range(10):
        x, xdot = random_state(rng, root.n_links)
        q, v = root.to_pinocchio(x, xdot)
        pin.centerOfMass(root.model, data, q, v)
        np.testing.assert_allclose(data.com[0][:2], x[-2:], rtol=0, atol=1e-12)
        np.testing.assert_allclose(data.vcom[0][:2], xdot[-2:], rtol=0, atol=1e-12)
        x2, xdot2 = root.from_pinocchio(q, v)
        np.testing.assert_allclose(xdot2, xdot, rtol=0, atol=1e-12)
        np.testing.assert_allclose(_wrap(x2 - x), 0.0, atol=1e-12)


def test_root_linear_velocity_is_in_the_local_frame(snakes, rng, random_state):
    """The root joint's world velocity (finite difference) is R(phi) v[:2], not v[:2]."""
    snake = snakes["tapered6"]
    data = pin.Data(snake.model)
    h = 1e-6
    gaps = []
    for _ in range(5):
        x, xdot = random_state(rng, snake.n_links)
        _, v = snake.to_pinocchio(x, xdot)
        positions = []
        for sign in (-1.0, 1.0):
            q_h, _ = snake.to_pinocchio(x + sign * h * xdot)
            pin.forwardKinematics(snake.model, data, q_h)
            positions.append(np.array(data.oMi[1].translation[:2]))
        world_velocity = (positions[1] - positions[0]) / (2 * h)
        q, _ = snake.to_pinocchio(x)
        c, s = q[2], q[3]
        rot = np.array([[c, -s], [s, c]])
        np.testing.assert_allclose(world_velocity, rot @ v[:2], rtol=1e-7, atol=1e-8)
        gaps.append(np.linalg.norm(world_velocity - v[:2]))
    assert max(gaps) > 0.1  # the test can tell LOCAL from WORLD


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_cm_frames_are_along_the_links(name, snakes, rng, random_state, reference_of):
    """The OP frame at each link CM: x along the forward tangent (angle theta_i), z normal."""
    snake = snakes[name]
    ref = reference_of(DESIGNS[name])
    for _ in range(5):
        x, xdot = random_state(rng, snake.n_links)
        q, _ = snake.to_pinocchio(x)
        pin.forwardKinematics(snake.model, snake.data, q)
        pin.updateFramePlacements(snake.model, snake.data)
        frames = [snake.data.oMf[f] for f in snake.chain.cm_frame_ids]
        angles = np.array([np.arctan2(f.rotation[1, 0], f.rotation[0, 0]) for f in frames])
        theta = snake.link_angles(x)
        np.testing.assert_allclose(theta, ref.link_angles(x), rtol=0, atol=1e-13)
        np.testing.assert_allclose(_wrap(angles - theta), 0.0, atol=1e-12)
        np.testing.assert_allclose(
            [f.rotation[:, 2] for f in frames], np.tile([0, 0, 1.0], (snake.n_links, 1)), atol=1e-13
        )
        np.testing.assert_allclose(
            [f.translation[:2] for f in frames], snake.link_positions(x), rtol=0, atol=1e-13
        )
        # (v_t, v_n): the world CM velocity rotated into the link frame
        vel = ref.link_velocities(x, xdot)
        c, s = np.cos(theta), np.sin(theta)
        expected = np.column_stack([c * vel[:, 0] + s * vel[:, 1], -s * vel[:, 0] + c * vel[:, 1]])
        np.testing.assert_allclose(
            snake.link_tangent_velocities(x, xdot), expected, rtol=1e-10, atol=1e-12
        )
        # the mass-weighted mean of the link CMs is p
        masses = np.asarray(DESIGNS[name].link_mass)
        np.testing.assert_allclose(
            masses @ snake.link_positions(x) / masses.sum(), x[-2:], rtol=0, atol=1e-13
        )


def test_straight_state(snakes):
    snake = snakes["tapered6"]
    x = snake.straight_state(theta_n=0.7, p=(1.0, -2.0))
    np.testing.assert_array_equal(x, [0, 0, 0, 0, 0, 0.7, 1.0, -2.0])
    np.testing.assert_allclose(snake.link_angles(x), 0.7, rtol=1e-15)
    pos = snake.link_positions(x)
    # link CMs on a line along theta_N, tail to head, spaced by half-lengths
    lengths = np.asarray(DESIGNS["tapered6"].link_length)
    steps = pos[1:] - pos[:-1]
    np.testing.assert_allclose(
        steps, np.outer((lengths[1:] + lengths[:-1]) / 2, [np.cos(0.7), np.sin(0.7)]), atol=1e-14
    )


# -- the head at the URDF root --------------------------------------------------------------


def _flip(x, n_joints, turn=np.pi):
    """x of the tip-headed snake -> x of the same pose for the root-headed one.

    theta'_N = theta_1 + pi; use turn=0 for velocities and accelerations.
    """
    q, theta_n = x[:n_joints], x[n_joints]
    return np.concatenate([-q[::-1], [theta_n + np.sum(q) + turn], x[n_joints + 1 :]])


def test_head_root_reverses_the_link_order(tapered_both_ways):
    tip, root = tapered_both_ways
    assert tip.link_names == tuple(f"link_{i}" for i in range(1, 7))
    assert root.link_names == tip.link_names[::-1]
    assert root.joint_names == tip.joint_names[::-1]
    assert root.head_link == "link_1" and tip.head_link == "link_6"
    np.testing.assert_array_equal(root.link_masses, tip.link_masses[::-1])
    np.testing.assert_array_equal(root.link_lengths, tip.link_lengths[::-1])
    np.testing.assert_array_equal(root.link_inertias, tip.link_inertias[::-1])
    np.testing.assert_array_equal(root.c_t, tip.c_t[::-1])
    np.testing.assert_array_equal(root.c_n, tip.c_n[::-1])


def test_head_root_describes_the_same_physical_robot(tapered_both_ways, rng, random_state):
    tip, root = tapered_both_ways
    k = tip.n_joints
    for _ in range(10):
        x, xdot = random_state(rng, tip.n_links)
        tau = rng.normal(0.0, 1.0, k)
        xr, xdotr = _flip(x, k), _flip(xdot, k, turn=0.0)
        # same Pinocchio model, same configuration and velocity
        q, v = tip.to_pinocchio(x, xdot)
        qr, vr = root.to_pinocchio(xr, xdotr)
        np.testing.assert_allclose(qr, q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(vr, v, rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            _wrap(root.link_angles(xr) - tip.link_angles(x)[::-1] - np.pi), 0, atol=1e-12
        )
        np.testing.assert_allclose(root.link_positions(xr), tip.link_positions(x)[::-1], atol=1e-13)
        np.testing.assert_allclose(
            root.link_velocities(xr, xdotr), tip.link_velocities(x, xdot)[::-1], atol=1e-12
        )
        np.testing.assert_allclose(
            root.kinetic_energy(xr, xdotr), tip.kinetic_energy(x, xdot), rtol=1e-13
        )
        # the same torques (tau' = -reverse(tau)) give the same motion
        xddot = tip.forward_dynamics(x, xdot, tau)
        xddotr = root.forward_dynamics(xr, xdotr, -tau[::-1])
        np.testing.assert_allclose(
            xddotr, _flip(xddot, k, turn=0.0), rtol=1e-9, atol=1e-9 * np.abs(xddot).max()
        )
        np.testing.assert_allclose(
            root.friction_force(xr, xdotr) @ xdotr, tip.friction_force(x, xdot) @ xdot, rtol=1e-12
        )


def test_head_root_matches_the_reversed_reference(
    tapered_both_ways, rng, random_state, reference_of, assert_matches
):
    _, root = tapered_both_ways
    ref = reference_of(snake_pin.get_design("tapered6"), reverse=True)
    for _ in range(10):
        x, xdot = random_state(rng, root.n_links)
        tau = rng.normal(0.0, 1.0, root.n_joints)
        assert_matches(root.link_positions(x), ref.link_positions(x))
        assert_matches(root.mass_matrix(x), ref.mass_matrix(x))
        assert_matches(root.bias(x, xdot), ref.bias(x, xdot))
        assert_matches(root.forward_dynamics(x, xdot, tau), ref.forward_dynamics(x, xdot, tau))


# -- input checks ------------------------------------------------------------------------------

NAN = float("nan")


def _bad_calls(snake):
    n = snake.layout.size
    k = snake.n_joints
    x, xdot, tau = np.zeros(n), np.ones(n), np.zeros(k)
    short, long_, nan_x = np.zeros(n - 1), np.zeros(n + 1), np.r_[np.zeros(n - 1), NAN]
    return {
        "x-short": lambda: snake.forward_dynamics(short, xdot, tau),
        "x-long": lambda: snake.mass_matrix(long_),
        "x-2d": lambda: snake.link_positions(np.zeros((1, n))),
        "x-nan": lambda: snake.forward_dynamics(nan_x, xdot, tau),
        "x-inf": lambda: snake.kinetic_energy(np.r_[np.inf, np.zeros(n - 1)], xdot),
        "x-text": lambda: snake.link_angles(["a"] * n),
        "x-none": lambda: snake.mass_matrix(None),
        "xdot-short": lambda: snake.forward_dynamics(x, short, tau),
        "xdot-nan": lambda: snake.link_velocities(x, nan_x),
        "xdot-2d": lambda: snake.bias(x, np.ones((n, 1))),
        "tau-long": lambda: snake.forward_dynamics(x, xdot, np.zeros(k + 1)),
        "tau-scalar": lambda: snake.forward_dynamics(x, xdot, 0.0),
        "tau-nan": lambda: snake.forward_dynamics(x, xdot, np.full(k, NAN)),
        "vartheta-short": lambda: snake.joint_torques(x, xdot, np.zeros(k - 1)),
        "pl-xdot-nan": lambda: snake.partial_linearization(x, nan_x),
        "to_pinocchio": lambda: snake.to_pinocchio(short),
        "from_pinocchio-q": lambda: snake.from_pinocchio(np.zeros(snake.model.nq - 1)),
        "from_pinocchio-v": lambda: snake.from_pinocchio(
            pin.neutral(snake.model), np.zeros(snake.model.nv + 1)
        ),
        "straight-theta-nan": lambda: snake.straight_state(NAN),
        "straight-p": lambda: snake.straight_state(0.0, p=(1.0, 2.0, 3.0)),
        "momentum": lambda: snake.angular_momentum(x, short),
    }


@pytest.mark.parametrize("case", sorted(_bad_calls(Snake.from_design(snake_pin.PAPER_DESIGN))))
def test_bad_input_raises_state_error(case, snakes):
    call = _bad_calls(snakes["paper"])[case]
    with pytest.raises(StateError) as info:
        call()
    assert isinstance(info.value, snake_pin.SnakePinError) and isinstance(info.value, ValueError)


def test_lists_are_accepted_as_vectors(snakes, reference_of):
    snake = snakes["paper"]
    out = snake.forward_dynamics([0.1, 0.2, 0.3, 0.0, 0.0, 0.0], [0.0] * 6, [1, 0, 0])
    expected = reference_of(snake_pin.PAPER_DESIGN).forward_dynamics(
        np.array([0.1, 0.2, 0.3, 0.0, 0.0, 0.0]), np.zeros(6), np.array([1.0, 0.0, 0.0])
    )
    assert np.abs(expected[0]) > 1.0  # the torque does accelerate the first joint
    np.testing.assert_allclose(out, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
