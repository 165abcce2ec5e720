"""Loading URDFs: what is rejected (and named) before Pinocchio, what loads and how.

* real foreign robots from example-robot-data (UR5, Panda, Talos, Solo12, ANYmal,
  the double pendulum);
* hand-made rejections, one per error;
* a hand-made "foreign" URDF of a known design (root link with another name, link
  frames rotated and off the CM, a flipped joint axis, a bent neutral pose, a payload
  on a fixed joint, a rotated plane) that must give the reference dynamics of the
  equivalent design.
"""

from __future__ import annotations

import math

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

import snake_pin
from snake_pin import (
    ChainError,
    InertiaError,
    JointAxisError,
    JointTypeError,
    Snake,
    SnakeDesign,
    SnakePinError,
    URDFError,
)


def erd_path(rel: str) -> str:
    """Absolute path of a URDF shipped by example-robot-data."""
    return example_robot_data.getModelPath(rel) + rel


@pytest.fixture
def no_pinocchio(monkeypatch):
    """Make any call into Pinocchio's URDF parser fail: the check must come before it."""

    def forbidden(*args, **kwargs):
        raise AssertionError("the URDF reached Pinocchio before being rejected")

    monkeypatch.setattr(pin, "buildModelFromXML", forbidden)


# -- foreign robots from example-robot-data -------------------------------------------

FOREIGN_REJECTED = [
    # (relative path, error, exc.name, words the message must contain)
    (
        "/ur_description/urdf/ur5_robot.urdf",
        JointAxisError,
        "shoulder_lift_joint",
        ["shoulder_lift_joint", "shoulder_pan_joint", "parallel"],
    ),
    (
        "/panda_description/urdf/panda.urdf",
        JointTypeError,
        "panda_finger_joint1",
        ["panda_finger_joint1", "prismatic"],
    ),
    (
        "/talos_data/robots/talos_reduced.urdf",
        ChainError,
        "base_link",
        ["base_link", "torso_1_joint", "leg_left_1_joint", "leg_right_1_joint"],
    ),
    (
        "/solo_description/robots/solo12.urdf",
        ChainError,
        "base_link",
        ["base_link", "FL_HAA", "FR_HAA", "HL_HAA", "HR_HAA"],
    ),
    (
        "/anymal_b_simple_description/robots/anymal.urdf",
        ChainError,
        "base",
        ["'base'", "LF_HAA", "RH_HAA"],
    ),
]


@pytest.mark.parametrize(
    ("rel", "error", "name", "words"),
    FOREIGN_REJECTED,
    ids=[r[0].split("/")[-1] for r in FOREIGN_REJECTED],
)
def test_foreign_robot_is_rejected_before_pinocchio(rel, error, name, words, no_pinocchio):
    with pytest.raises(error) as info:
        Snake.from_urdf(erd_path(rel), c_t=1.0, c_n=10.0)
    err = info.value
    assert type(err) is error
    assert isinstance(err, URDFError) and isinstance(err, SnakePinError)
    assert err.name == name
    for word in words:
        assert word in str(err), word


DOUBLE_PENDULUM = "/double_pendulum_description/urdf/double_pendulum.urdf"
DOUBLE_PENDULUM_CONTINUOUS = "/double_pendulum_description/urdf/double_pendulum_continuous.urdf"
DOUBLE_PENDULUM_SIMPLE = "/double_pendulum_description/urdf/double_pendulum_simple.urdf"


def test_double_pendulum_simple_is_rejected_its_base_cm_is_on_the_joint_axis():
    """Measured: it does NOT load (the brief expected it to).

    base_link has its CM at its frame origin and joint1 sits at (0.025, 0, 0), i.e.
    offset only ALONG the joint axis x: in the plane of motion the base link's CM
    coincides with its only joint, so it has no direction along the body (no theta,
    zero length). snake_pin documents this as unsupported (model.py) and names the link.
    """
    with pytest.raises(URDFError) as info:
        Snake.from_urdf(erd_path(DOUBLE_PENDULUM_SIMPLE), c_t=1.0, c_n=10.0)
    assert info.value.name == "base_link"
    assert "CM lies on its joint axis" in str(info.value)


@pytest.mark.parametrize("rel", [DOUBLE_PENDULUM, DOUBLE_PENDULUM_CONTINUOUS])
def test_double_pendulum_loads_as_a_three_link_snake(rel):
    """Joint axes along x: the model wraps the URDF in a rotated massless root."""
    with pytest.raises(snake_pin.FrictionError):
        Snake.from_urdf(erd_path(rel))  # no <viscous_friction>: friction must be given
    snake = Snake.from_urdf(erd_path(rel), c_t=[1.0, 2.0, 3.0], c_n=10.0)
    assert snake.n_links == 3
    assert snake.link_names == ("base_link", "link1", "link2")
    assert snake.joint_names == ("joint1", "joint2")
    np.testing.assert_allclose(snake.link_masses, [0.10159, 0.26703, 0.33238], rtol=1e-12)
    assert np.all(snake.link_inertias > 0) and np.all(snake.link_lengths > 0)
    # interior link: joint2 sits at (0.023, 0, 0.1) in link1's frame; x is the axis
    np.testing.assert_allclose(snake.link_lengths[1], 0.1, rtol=1e-12)
    # inertia about the joint axis x is ixx of each link
    np.testing.assert_allclose(snake.link_inertias, [2.636e-05, 0.00040827, 0.0011753], rtol=1e-9)
    np.testing.assert_array_equal(snake.c_t, [1.0, 2.0, 3.0])
    assert "snake_pin_plane" in snake.chain.urdf_text


def test_double_pendulum_moves_in_the_world_plane(rng):
    snake = Snake.from_urdf(erd_path(DOUBLE_PENDULUM), c_t=0.0, c_n=0.0)
    heights, normals = [], []
    for _ in range(5):
        x = np.concatenate([rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi, 1), [0.3, -0.2]])
        q, _ = snake.to_pinocchio(x)
        pin.forwardKinematics(snake.model, snake.data, q)
        pin.updateFramePlacements(snake.model, snake.data)
        frames = [snake.data.oMf[f] for f in snake.chain.cm_frame_ids]
        heights.append([f.translation[2] for f in frames])
        normals.append([f.rotation[:, 2] for f in frames])
        np.testing.assert_allclose(snake.center_of_mass(x), x[3:], rtol=0, atol=1e-14)
    np.testing.assert_allclose(heights, np.broadcast_to(heights[0], np.shape(heights)), atol=1e-14)
    np.testing.assert_allclose(
        np.reshape(normals, (-1, 3)), np.tile([0.0, 0.0, 1.0], (15, 1)), atol=1e-12
    )


def _integrate(snake, x0, xdot0, t_end, n_out=21):
    n = snake.layout.size
    zeros = np.zeros(snake.n_joints)

    def rhs(_, y):
        return np.concatenate([y[n:], snake.forward_dynamics(y[:n], y[n:], zeros)])

    t_eval = np.linspace(0.0, t_end, n_out)
    sol = solve_ivp(
        rhs, (0.0, t_end), np.concatenate([x0, xdot0]), method="DOP853",
        rtol=1e-10, atol=1e-10, t_eval=t_eval,
    )  # fmt: skip
    assert sol.success, sol.message
    return sol.y[:n].T, sol.y[n:].T


def test_double_pendulum_conserves_energy_without_friction(rng):
    snake = Snake.from_urdf(erd_path(DOUBLE_PENDULUM), c_t=0.0, c_n=0.0)
    x0 = np.array([0.4, -0.7, 0.2, 0.1, -0.1])
    xdot0 = rng.normal(0.0, 1.0, 5)
    xs, xdots = _integrate(snake, x0, xdot0, 1.0)
    energy = np.array([snake.kinetic_energy(x, xd) for x, xd in zip(xs, xdots)])
    momentum = np.array([snake.angular_momentum(x, xd) for x, xd in zip(xs, xdots)])
    assert np.ptp(xs[:, 0]) > 0.1  # the joints really moved
    np.testing.assert_allclose(energy, energy[0], rtol=1e-7)
    np.testing.assert_allclose(momentum, momentum[0], rtol=1e-7, atol=1e-9 * abs(momentum[0]))
    # with friction the same run loses exactly the friction's work (integrated with the
    # state), KE(t) - KE(0) = integral of xdot . F_fric dt
    lossy = Snake.from_urdf(erd_path(DOUBLE_PENDULUM), c_t=1.0, c_n=10.0)
    n = lossy.layout.size
    zeros = np.zeros(lossy.n_joints)

    def rhs(_, y):
        x, xdot = y[:n], y[n : 2 * n]
        work = xdot @ lossy.friction_force(x, xdot)
        return np.concatenate([xdot, lossy.forward_dynamics(x, xdot, zeros), [work]])

    sol = solve_ivp(rhs, (0.0, 1.0), np.concatenate([x0, xdot0, [0.0]]), method="DOP853",
                    rtol=1e-11, atol=1e-12, t_eval=np.linspace(0.0, 1.0, 21))  # fmt: skip
    assert sol.success, sol.message
    e_lossy = np.array(
        [lossy.kinetic_energy(x, xd) for x, xd in zip(sol.y[:n].T, sol.y[n : 2 * n].T)]
    )
    assert np.all(np.diff(e_lossy) <= 1e-12 * e_lossy[0])
    assert e_lossy[-1] < 0.5 * e_lossy[0]  # a real loss, so the balance below means something
    np.testing.assert_allclose(e_lossy - e_lossy[0], sol.y[-1], rtol=0, atol=1e-9 * e_lossy[0])


# -- hand-made URDFs: rejections --------------------------------------------------------


def _link(name, mass=0.5, izz=0.002, com=(0.05, 0.0, 0.0), ixx=0.002, iyy=0.002, inertial=True):
    if not inertial:
        return f'<link name="{name}"/>'
    return (
        f'<link name="{name}"><inertial><origin xyz="{com[0]} {com[1]} {com[2]}" rpy="0 0 0"/>'
        f'<mass value="{mass}"/><inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" '
        f'izz="{izz}"/></inertial></link>'
    )


def _joint(name, parent, child, jtype="revolute", xyz=(0.1, 0.0, 0.0), axis=(0, 0, 1)):
    limit = '<limit lower="-3" upper="3" effort="10" velocity="10"/>'
    return (
        f'<joint name="{name}" type="{jtype}"><origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" '
        f'rpy="0 0 0"/><parent link="{parent}"/><child link="{child}"/>'
        f'<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>{limit}</joint>'
    )


def _robot(*parts) -> str:
    return '<?xml version="1.0"?><robot name="handmade">' + "".join(parts) + "</robot>"


def _chain(**overrides) -> list[str]:
    """A 3-link chain a - j1 - b - j2 - c; overrides replace parts by key."""
    parts = {
        "a": _link("a"),
        "b": _link("b"),
        "c": _link("c"),
        "j1": _joint("j1", "a", "b"),
        "j2": _joint("j2", "b", "c"),
    }
    parts.update(overrides)
    return [p for p in parts.values() if p]


def _write(tmp_path, text: str, name: str = "robot.urdf"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _case(parts, error, name, words, before_pinocchio=True):
    return parts, error, name, words, before_pinocchio


_J2 = dict(name="j2", parent="b", child="c")
REJECTED = {
    # id: (parts, error, exc.name, words in the message, checked before Pinocchio)
    "prismatic": _case(
        _chain(j2=_joint(**_J2, jtype="prismatic")), JointTypeError, "j2", ["prismatic"]
    ),
    "floating": _case(
        _chain(j2=_joint(**_J2, jtype="floating")), JointTypeError, "j2", ["floating"]
    ),
    "planar": _case(_chain(j1=_joint("j1", "a", "b", "planar")), JointTypeError, "j1", ["planar"]),
    "branch": _case(
        _chain(d=_link("d"), j3=_joint("j3", "b", "d", xyz=(0.05, 0.05, 0))),
        ChainError,
        "b",
        ["j2", "j3", "branch"],
    ),
    "branch-through-fixed": _case(
        _chain(
            bx=_link("b_bracket", mass=0.1),
            jf=_joint("jf", "b", "b_bracket", "fixed"),
            d=_link("d"),
            j3=_joint("j3", "b_bracket", "d"),
        ),
        ChainError,
        "b",
        ["j2", "j3"],
    ),
    "zero-mass": _case(_chain(b=_link("b", mass=0.0)), InertiaError, "b", ["'b'", "mass"]),
    "no-inertial": _case(_chain(c=_link("c", inertial=False)), InertiaError, "c", ["'c'", "mass"]),
    "negative-mass": _case(_chain(b=_link("b", mass=-0.5)), InertiaError, "b", ["negative mass"]),
    "negative-inertia": _case(_chain(c=_link("c", ixx=-1e-3)), InertiaError, "c", ["ixx"]),
    "negative-izz": _case(_chain(a=_link("a", izz=-1e-3)), InertiaError, "a", ["izz"]),
    "zero-izz": _case(
        _chain(b=_link("b", izz=0.0)),
        InertiaError,
        "b",
        ["'b'", "moment of inertia"],
        before_pinocchio=False,
    ),
    "non-parallel-axes": _case(
        _chain(j2=_joint(**_J2, axis=(0, 1, 0))), JointAxisError, "j2", ["j2", "j1", "parallel"]
    ),
    "slightly-tilted-axis": _case(
        _chain(j2=_joint(**_J2, axis=(0, 1e-3, 1))), JointAxisError, "j2", ["j2"]
    ),
    "zero-axis": _case(
        _chain(j1=_joint("j1", "a", "b", axis=(0, 0, 0))), JointAxisError, "j1", ["zero axis"]
    ),
    "only-fixed-joints": _case(
        _chain(j1=_joint("j1", "a", "b", "fixed"), j2=_joint(**_J2, jtype="fixed")),
        ChainError,
        None,
        ["no revolute"],
    ),
    "two-parents": _case(_chain(j3=_joint("j3", "a", "c")), ChainError, "c", ["two parent"]),
    "two-roots": _case(_chain(d=_link("d")), ChainError, None, ["root"]),
    "undefined-child": _case(
        _chain(j2=_joint("j2", "b", "zz")), URDFError, "j2", ["'zz'", "not defined"]
    ),
    "end-cm-on-axis": _case(
        _chain(c=_link("c", com=(0.0, 0.0, 0.03))),
        URDFError,
        "c",
        ["'c'", "CM lies on its joint axis"],
        before_pinocchio=False,
    ),
}


@pytest.mark.parametrize("case", sorted(REJECTED))
def test_handmade_urdf_is_rejected_with_a_named_error(case, tmp_path, monkeypatch):
    parts, error, name, words, before_pinocchio = REJECTED[case]
    path = _write(tmp_path, _robot(*parts))
    if before_pinocchio:

        def forbidden(*args, **kwargs):
            raise AssertionError("the URDF reached Pinocchio before being rejected")

        monkeypatch.setattr(pin, "buildModelFromXML", forbidden)
    with pytest.raises(error) as info:
        Snake.from_urdf(path, c_t=1.0, c_n=10.0)
    err = info.value
    assert type(err) is error, type(err)
    assert isinstance(err, SnakePinError) and isinstance(err, ValueError)
    if name is not None:
        assert err.name == name
    else:
        assert err.name == str(path)  # whole-file problems name the file
    for word in words:
        assert word in str(err), word


def test_the_base_chain_of_the_rejection_cases_loads(tmp_path):
    """Guard: the cases above fail because of their one change, not the template."""
    snake = Snake.from_urdf(_write(tmp_path, _robot(*_chain())), c_t=1.0, c_n=10.0)
    assert snake.link_names == ("a", "b", "c") and snake.joint_names == ("j1", "j2")
    np.testing.assert_allclose(snake.link_masses, [0.5, 0.5, 0.5], rtol=1e-15)
    np.testing.assert_allclose(snake.link_lengths, [0.1, 0.1, 0.1], rtol=1e-12)
    # an anti-parallel axis is parallel
    flipped = _chain(j2=_joint("j2", "b", "c", axis=(0, 0, -1)))
    assert Snake.from_urdf(_write(tmp_path, _robot(*flipped)), c_t=1, c_n=1).n_links == 3
    # mass only on a fixed child is enough
    payload = _chain(
        b=_link("b", inertial=False),
        bp=_link("b_payload", mass=0.2, com=(0.0, 0.0, 0.0)),
        jf=_joint("jf", "b", "b_payload", "fixed", xyz=(0.05, 0.0, 0.0)),
    )
    snake = Snake.from_urdf(_write(tmp_path, _robot(*payload)), c_t=1, c_n=1)
    np.testing.assert_allclose(snake.link_masses, [0.5, 0.2, 0.5], rtol=1e-15)


def test_missing_file_raises_urdf_error(tmp_path):
    path = tmp_path / "nowhere" / "robot.urdf"
    with pytest.raises(URDFError) as info:
        Snake.from_urdf(path, c_t=1.0, c_n=10.0)
    assert type(info.value) is URDFError
    assert info.value.name == str(path) and str(path) in str(info.value)


@pytest.mark.parametrize(
    "text",
    [
        '<robot name="r"><link name="a"></robot>',
        "not xml at all",
        "",
        '<model name="r"><link name="a"/></model>',
        '<robot name="r"><link name="a"/><link name="a"/></robot>',
        _robot(*_chain(a=_link("a").replace('value="0.5"', 'value="heavy"'))),
    ],
    ids=["unclosed", "text", "empty", "not-robot", "duplicate-link", "mass-not-a-number"],
)
def test_malformed_urdf_raises_urdf_error(text, tmp_path):
    path = _write(tmp_path, text)
    with pytest.raises(URDFError) as info:
        Snake.from_urdf(path, c_t=1.0, c_n=10.0)
    assert info.value.name is not None


def test_invalid_head_argument(tmp_path):
    path = snake_pin.write_urdf(snake_pin.PAPER_DESIGN, tmp_path / "paper.urdf")
    with pytest.raises(URDFError) as info:
        Snake.from_urdf(path, head="middle")
    assert info.value.name == "head"


# -- hand-made foreign URDF of a known design ----------------------------------------

FOREIGN_DESIGN = SnakeDesign(
    n_links=5,
    link_length=(0.12, 0.15, 0.1, 0.18, 0.09),
    link_mass=(0.4, 0.7, 0.3, 0.9, 0.25),
    link_inertia=(0.0012, 0.004, 0.0009, 0.006, 0.0005),
    c_t=(0.5, 1.0, 1.5, 2.0, 0.7),
    c_n=(5.0, 9.0, 12.0, 7.0, 4.0),
)


def _se3(yaw=0.0, xyz=(0.0, 0.0, 0.0), rot=None) -> np.ndarray:
    T = np.eye(4)
    if rot is None:
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T[:3, :3] = rot
    T[:3, 3] = xyz
    return T


def _origin(T: np.ndarray) -> str:
    R = T[:3, :3]
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    x, y, z = (float(v) for v in T[:3, 3])
    return f'<origin xyz="{x!r} {y!r} {z!r}" rpy="{roll!r} {pitch!r} {yaw!r}"/>'


def _inertial(T_com: np.ndarray, mass: float, izz: float) -> str:
    # in-plane and product terms are arbitrary (only izz acts in planar motion)
    terms = dict(ixx=1.3, ixy=0.1, ixz=0.05, iyy=0.9, iyz=-0.05, izz=1.0)
    inertia = " ".join(f'{k}="{float(v * izz)!r}"' for k, v in terms.items())
    return (
        f'<inertial>{_origin(T_com)}<mass value="{float(mass)!r}"/><inertia {inertia}/></inertial>'
    )


def foreign_urdf(design: SnakeDesign, rotate_plane: bool = False, payload_link: int = 3) -> str:
    """A URDF of ``design`` written the way another tool might write it.

    Link i's "natural" frame N_i has its origin at the link's tail end and x along
    the link. The URDF frame is F_i = N_i G_i with G_i a yaw rotation (and an
    out-of-plane shift); the root link's frame is also shifted in the plane, far from
    its CM and its joint. Joint 2 turns about -z; the neutral pose is bent (joint
    origins carry a yaw); link ``payload_link`` carries 40 % of its mass on a fixed
    child link, placed so that the merged CM is the link midpoint and the merged
    inertia the design's. Massless fixed links hang off the head. With
    ``rotate_plane`` the whole robot hangs under a massless root whose fixed joint
    turns the plane of motion away from the root's xy-plane.
    """
    n = design.n_links
    L, m, J = design.link_length, design.link_mass, design.link_inertia
    names = ["tail_base"] + [f"seg{i}" for i in range(2, n + 1)]
    yaws = [0.4, -1.1, 2.5, 0.0, -2.9, 1.7, 0.2][:n]
    z_shift = [0.02, -0.01, 0.0, 0.03, 0.015, 0.0, -0.02][:n]
    bends = [0.3, -0.5, 0.8, -0.2, 0.1, 0.4][: n - 1]
    G = [_se3(yaws[i], (0.0, 0.0, z_shift[i])) for i in range(n)]
    G[0] = _se3(yaws[0], (-0.07, 0.11, z_shift[0]))  # root frame anywhere in the plane
    Ginv = [np.linalg.inv(g) for g in G]
    parts = []
    for i in range(n):
        mid = np.array([L[i] / 2, 0.0, 0.0])
        if i + 1 == payload_link:
            e = np.array([0.1 * L[i], 0.004, 0.0])  # own CM offset from the midpoint
            m_own, m_pay = 0.6 * m[i], 0.4 * m[i]
            shared = (J[i] - 1.5 * m[i] * (e @ e)) / 2  # parallel-axis terms removed
            assert shared > 0
            own = _se3(0.9, mid + e + [0, 0, 0.005])
            parts.append(
                f'<link name="{names[i]}">{_inertial(Ginv[i] @ own, m_own, shared)}</link>'
            )
            pay_pose = Ginv[i] @ _se3(-0.6, mid - 1.5 * e + [0, 0, -0.01])
            parts.append(
                f'<link name="{names[i]}_battery">{_inertial(_se3(), m_pay, shared)}</link>'
                f'<joint name="{names[i]}_battery_mount" type="fixed">{_origin(pay_pose)}'
                f'<parent link="{names[i]}"/><child link="{names[i]}_battery"/></joint>'
            )
        else:
            com = Ginv[i] @ _se3(-0.3, mid + [0, 0, 0.01 * (i + 1)])
            parts.append(f'<link name="{names[i]}">{_inertial(com, m[i], J[i])}</link>')
    for i in range(n - 1):
        pose = Ginv[i] @ _se3(bends[i], (L[i], 0.0, 0.0)) @ G[i + 1]
        axis = "0 0 -1" if i == 1 else "0 0 1"
        parts.append(
            f'<joint name="hinge{i + 1}" type="{"continuous" if i % 2 else "revolute"}">'
            f'{_origin(pose)}<parent link="{names[i]}"/><child link="{names[i + 1]}"/>'
            f'<axis xyz="{axis}"/><limit lower="-2" upper="2" effort="5" velocity="9"/></joint>'
        )
    parts.append(
        f'<link name="camera"/><joint name="camera_mount" type="fixed">'
        f"{_origin(Ginv[-1] @ _se3(0.0, (L[-1], 0.0, 0.02)))}"
        f'<parent link="{names[-1]}"/><child link="camera"/></joint>'
        '<link name="camera_optical"><inertial><mass value="0"/>'
        '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>'
        '<joint name="camera_optical_joint" type="fixed"><origin rpy="-1.57 0 -1.57"/>'
        '<parent link="camera"/><child link="camera_optical"/></joint>'
    )
    if rotate_plane:
        R = _se3(rot=pin.rpy.rpyToMatrix(1.2, -0.4, 0.3))
        parts.insert(
            0,
            '<link name="mount"/><joint name="mount_fixed" type="fixed">'
            f'{_origin(R @ _se3(0.0, (0.2, -0.1, 0.05)))}<parent link="mount"/>'
            f'<child link="{names[0]}"/></joint>',
        )
    # friction is keyed by the moving body, named after its URDF link nearest the root
    bodies = (["mount"] if rotate_plane else names[:1]) + names[1:]
    for i in range(n):
        c_t, c_n = design.c_t[i], design.c_n[i]
        parts.append(f'<viscous_friction link="{bodies[i]}" c_t="{c_t!r}" c_n="{c_n!r}"/>')
    return _robot(*parts)


@pytest.mark.parametrize("rotate_plane", [False, True], ids=["in-plane", "rotated-plane"])
@pytest.mark.parametrize("head", ["tip", "root"])
def test_foreign_urdf_of_a_design_gives_its_reference_dynamics(
    rotate_plane, head, tmp_path, rng, random_state, reference_of, assert_matches
):
    path = _write(tmp_path, foreign_urdf(FOREIGN_DESIGN, rotate_plane=rotate_plane))
    snake = Snake.from_urdf(path, head=head)
    reverse = head == "root"
    order = slice(None, None, -1) if reverse else slice(None)
    # with a rotated plane the tail body is the massless "mount" with tail_base fixed to it
    names = ("mount" if rotate_plane else "tail_base", "seg2", "seg3", "seg4", "seg5")
    assert snake.link_names == names[order]
    assert snake.joint_names == ("hinge1", "hinge2", "hinge3", "hinge4")[order]
    # fixed links merged: the battery's mass is back in seg3, the camera adds nothing
    np.testing.assert_allclose(
        snake.link_masses, np.array(FOREIGN_DESIGN.link_mass)[order], rtol=1e-12
    )
    np.testing.assert_allclose(
        snake.link_lengths, np.array(FOREIGN_DESIGN.link_length)[order], rtol=1e-12
    )
    np.testing.assert_allclose(
        snake.link_inertias, np.array(FOREIGN_DESIGN.link_inertia)[order], rtol=1e-10
    )
    np.testing.assert_array_equal(snake.c_n, np.array(FOREIGN_DESIGN.c_n)[order])
    assert ("snake_pin_plane" in snake.chain.urdf_text) == rotate_plane

    ref = reference_of(FOREIGN_DESIGN, reverse=reverse)
    for _ in range(5):
        x, xdot = random_state(rng, 5)
        tau = rng.normal(0.0, 1.0, 4)
        assert_matches(snake.link_positions(x), ref.link_positions(x), rtol=1e-10)
        assert_matches(snake.link_velocities(x, xdot), ref.link_velocities(x, xdot), rtol=1e-10)
        assert_matches(snake.mass_matrix(x), ref.mass_matrix(x), rtol=1e-9)
        assert_matches(snake.bias(x, xdot), ref.bias(x, xdot), rtol=1e-9)
        assert_matches(snake.forward_dynamics(x, xdot, tau), ref.forward_dynamics(x, xdot, tau))


def test_the_chain_description_has_one_name_and_the_old_ones_warn():
    import snake_pin.model as model_module
    from snake_pin.designs import get_design

    snake = snake_pin.Snake.from_design(get_design("paper"))
    assert isinstance(snake.chain, model_module.SnakeChain)
    assert snake.model is snake.chain.model  # the pin.Model
    with pytest.warns(DeprecationWarning, match="Snake.chain"):
        assert snake.snake_model is snake.chain
    for old, new in (("SnakeModel", "SnakeChain"), ("build_snake_model", "build_snake_chain")):
        with pytest.warns(DeprecationWarning, match=new):
            assert getattr(model_module, old) is getattr(model_module, new)
    with pytest.raises(AttributeError):
        model_module.NoSuchName  # noqa: B018
