"""From a URDF to a Pinocchio model of a planar snake.

:func:`build_snake_model` checks a URDF (before Pinocchio sees it), loads it
with a planar floating base (``pin.JointModelPlanar``) as root joint, orders
the chain tail to head, and adds an operational frame ``<link>_cm`` at the
centre of mass of every link, with its x-axis along the link's forward
tangent and its z-axis normal to the plane of motion. In that frame's LOCAL
Jacobian the first two rows give the CM velocity (v_t, v_n) along and normal
to the link.

What loads (see the README, "Bring your own snake"):

* a serial chain of revolute or continuous joints (fixed joints are allowed;
  the links they attach are merged into their parent, as Pinocchio does);
* all joint axes parallel. If they are not along the root link's z-axis, the
  URDF is wrapped in a massless root link rotated so that they are;
* every moving body with mass > 0 and moment of inertia about the joint axis > 0.

The head is the chain's tip (the link farthest from the URDF root) by
default, or the URDF root with ``head="root"``.

Forward tangent of link i (the direction of theta_i): for an interior link,
from its tail-side joint to its head-side joint; for the tail link, from its
CM to its joint; for the head link, from its joint to its CM. The length
reported for an interior link is its joint-to-joint distance; for an end
link, twice its joint-to-CM distance.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .errors import ChainError, InertiaError, JointAxisError, JointTypeError, URDFError

__all__ = ["SnakeModel", "build_snake_model", "parse_urdf_text"]

_MOVABLE = ("revolute", "continuous")
_AXIS_TOL = 1e-6  # tolerance on |cross(axis, normal)| for "parallel"
_TANGENT_TOL = 1e-9  # [m] shortest in-plane offset that defines a link direction
_WRAP_LINK = "snake_pin_plane"


def _rpy_matrix(rpy) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _floats(text: str | None, n: int, default: float, what: str) -> np.ndarray:
    if text is None:
        return np.full(n, default)
    try:
        values = np.array([float(v) for v in text.split()])
    except ValueError:
        raise URDFError(f"{what}: {text!r} is not a list of {n} numbers", name=what) from None
    if values.shape != (n,) or not np.all(np.isfinite(values)):
        raise URDFError(f"{what}: {text!r} is not a list of {n} finite numbers", name=what)
    return values


def _origin_of(el: ET.Element | None, what: str) -> tuple[np.ndarray, np.ndarray]:
    origin = None if el is None else el.find("origin")
    if origin is None:
        return np.zeros(3), np.eye(3)
    xyz = _floats(origin.get("xyz"), 3, 0.0, f"{what} origin xyz")
    rpy = _floats(origin.get("rpy"), 3, 0.0, f"{what} origin rpy")
    return xyz, _rpy_matrix(rpy)


@dataclass(frozen=True)
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    xyz: np.ndarray
    rot: np.ndarray
    axis: np.ndarray


@dataclass(frozen=True)
class UrdfChain:
    """What the XML check found: the movable chain from the URDF root to its tip.

    Attributes:
        root_link: Name of the URDF root link.
        body_links: For each moving body, root first, the URDF link carrying it.
        joints: The movable joints, root first (len(body_links) - 1).
        axis_in_root: Each joint axis expressed in the root link frame.
    """

    root_link: str
    body_links: tuple[str, ...]
    joints: tuple[str, ...]
    axis_in_root: np.ndarray


def parse_urdf_text(text: str, source: str = "<string>") -> tuple[ET.Element, UrdfChain]:
    """Parse a URDF and check that it describes a planar serial snake.

    Args:
        text: The URDF document.
        source: Where it came from, for error messages.

    Returns:
        The ``<robot>`` element and the :class:`UrdfChain` found.

    Raises:
        URDFError: Unparsable XML or a malformed element.
        JointTypeError: A prismatic, floating, planar or unknown joint.
        ChainError: Not a single serial chain of at least one revolute joint.
        JointAxisError: Joint axes not parallel to each other.
        InertiaError: Negative mass or inertia, or a moving body without mass.
    """
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise URDFError(f"{source}: not valid XML: {exc}", name=source) from None
    if robot.tag != "robot":
        raise URDFError(f"{source}: root element is <{robot.tag}>, expected <robot>", name=source)

    masses: dict[str, float] = {}
    for link in robot.findall("link"):
        name = link.get("name")
        if not name:
            raise URDFError(f"{source}: a <link> has no name", name=source)
        if name in masses:
            raise URDFError(f"{source}: link {name!r} is defined twice", name=name)
        mass = 0.0
        inertial = link.find("inertial")
        if inertial is not None:
            mass_el = inertial.find("mass")
            if mass_el is not None:
                mass = float(_floats(mass_el.get("value"), 1, 0.0, f"link {name!r} mass")[0])
            if mass < 0:
                raise InertiaError(f"link {name!r} has negative mass {mass} kg", name=name)
            inertia_el = inertial.find("inertia")
            if inertia_el is not None:
                for key in ("ixx", "iyy", "izz"):
                    value = float(_floats(inertia_el.get(key), 1, 0.0, f"link {name!r} {key}")[0])
                    if value < 0:
                        raise InertiaError(
                            f"link {name!r} has negative inertia {key}={value} kg m^2", name=name
                        )
        masses[name] = mass
    if not masses:
        raise ChainError(f"{source}: the URDF has no links", name=source)

    joints: list[_Joint] = []
    parent_of: dict[str, _Joint] = {}
    for el in robot.findall("joint"):
        name = el.get("name") or "<unnamed>"
        jtype = el.get("type")
        parent_el, child_el = el.find("parent"), el.find("child")
        if parent_el is None or child_el is None:
            raise URDFError(f"joint {name!r} lacks a <parent> or <child>", name=name)
        parent, child = parent_el.get("link"), child_el.get("link")
        for role, link in (("parent", parent), ("child", child)):
            if link not in masses:
                raise URDFError(f"joint {name!r}: {role} link {link!r} is not defined", name=name)
        if jtype not in _MOVABLE + ("fixed",):
            raise JointTypeError(
                f"joint {name!r} is {jtype!r}; a planar snake takes only revolute or continuous "
                "joints (and fixed ones)",
                name=name,
            )
        if child in parent_of:
            raise ChainError(f"link {child!r} has two parent joints", name=child)
        xyz, rot = _origin_of(el, f"joint {name!r}")
        axis = _floats(
            None if el.find("axis") is None else el.find("axis").get("xyz"),
            3,
            0.0,
            f"joint {name!r} axis",
        )
        if el.find("axis") is None:
            axis = np.array([1.0, 0.0, 0.0])  # the URDF default
        if jtype in _MOVABLE:
            norm = np.linalg.norm(axis)
            if norm < 1e-12:
                raise JointAxisError(f"joint {name!r} has a zero axis", name=name)
            axis = axis / norm
        joint = _Joint(name, jtype, parent, child, xyz, rot, axis)
        joints.append(joint)
        parent_of[child] = joint

    roots = [link for link in masses if link not in parent_of]
    if len(roots) != 1:
        raise ChainError(f"{source}: expected one root link, found {roots}", name=source)
    root = roots[0]
    children: dict[str, list[_Joint]] = {link: [] for link in masses}
    for joint in joints:
        children[joint.parent].append(joint)

    # Walk the tree from the root; merge fixed children into their body.
    rot_in_root: dict[str, np.ndarray] = {root: np.eye(3)}
    body_of: dict[str, str] = {root: root}
    body_mass: dict[str, float] = {root: 0.0}
    movable_children: dict[str, list[_Joint]] = {root: []}
    stack = [root]
    order = []
    while stack:
        link = stack.pop()
        order.append(link)
        body = body_of[link]
        body_mass[body] += masses[link]
        for joint in children[link]:
            rot_in_root[joint.child] = rot_in_root[link] @ joint.rot
            if joint.type == "fixed":
                body_of[joint.child] = body
            else:
                body_of[joint.child] = joint.child
                body_mass[joint.child] = 0.0
                movable_children[joint.child] = []
                movable_children[body].append(joint)
            stack.append(joint.child)
    if len(order) != len(masses):
        raise ChainError(
            f"{source}: some links are not connected to the root {root!r}", name=source
        )

    chain_joints: list[_Joint] = []
    body_links = [root]
    body = root
    while movable_children[body]:
        if len(movable_children[body]) > 1:
            names = ", ".join(j.name for j in movable_children[body])
            raise ChainError(
                f"link {body!r} branches into several moving joints ({names}); a snake is a "
                "serial chain",
                name=body,
            )
        joint = movable_children[body][0]
        chain_joints.append(joint)
        body = joint.child
        body_links.append(body)
    if not chain_joints:
        raise ChainError(f"{source}: no revolute or continuous joint: not a snake", name=source)

    axes = np.array([rot_in_root[j.parent] @ j.rot @ j.axis for j in chain_joints])
    reference = axes[0]
    for joint, axis in zip(chain_joints[1:], axes[1:], strict=True):
        if np.linalg.norm(np.cross(axis, reference)) > _AXIS_TOL:
            raise JointAxisError(
                f"joint {joint.name!r}: axis {np.round(axis, 6).tolist()} (in the root link frame) "
                f"is not parallel to the axis {np.round(reference, 6).tolist()} of joint "
                f"{chain_joints[0].name!r}; a planar snake needs all joint axes parallel",
                name=joint.name,
            )
    for link in body_links:
        if body_mass[link] <= 0.0:
            raise InertiaError(
                f"link {link!r} (with what is fixed to it) has no mass; every moving body of a "
                "snake needs mass > 0",
                name=link,
            )
    chain = UrdfChain(
        root_link=root,
        body_links=tuple(body_links),
        joints=tuple(j.name for j in chain_joints),
        axis_in_root=axes,
    )
    return robot, chain


def _wrap_in_plane(robot: ET.Element, chain: UrdfChain) -> str:
    """Return URDF text with a massless root rotated so the joint axes are +z."""
    axis = chain.axis_in_root[0]
    z = np.array([0.0, 0.0, 1.0])
    # rotation R with R @ axis = z (Rodrigues; axis = -z -> half turn about x)
    v = np.cross(axis, z)
    c = float(axis @ z)
    if np.linalg.norm(v) < 1e-12:
        rot = np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
        rot = np.eye(3) + vx + vx @ vx / (1.0 + c)
    # rpy of rot (R = Rz Ry Rx)
    pitch = math.asin(max(-1.0, min(1.0, -rot[2, 0])))
    roll = math.atan2(rot[2, 1], rot[2, 2])
    yaw = math.atan2(rot[1, 0], rot[0, 0])
    wrapped = ET.fromstring(ET.tostring(robot))
    wrap = ET.Element("link", {"name": _WRAP_LINK})
    fixed = ET.Element("joint", {"name": f"{_WRAP_LINK}_fixed", "type": "fixed"})
    ET.SubElement(fixed, "origin", {"xyz": "0 0 0", "rpy": f"{roll!r} {pitch!r} {yaw!r}"})
    ET.SubElement(fixed, "parent", {"link": _WRAP_LINK})
    ET.SubElement(fixed, "child", {"link": chain.root_link})
    wrapped.insert(0, fixed)
    wrapped.insert(0, wrap)
    return ET.tostring(wrapped, encoding="unicode")


@dataclass(frozen=True)
class SnakeModel:
    """A Pinocchio model of a planar snake with its chain ordered tail to head.

    Attributes:
        model: The ``pin.Model``: planar root joint (``q = [x, y, cos, sin]``,
            ``v = [v_x, v_y, omega]`` with (v_x, v_y) in the root's LOCAL frame)
            followed by the N - 1 joints. Gravity is zero: it acts normal to the plane.
        urdf_text: The URDF that was loaded (wrapped if the plane was rotated).
        link_names: URDF link of each link, tail (1) to head (N).
        joint_names: URDF joint of each joint, joint i between links i and i+1.
        link_joint_ids: Pinocchio joint id carrying each link, tail to head.
        joint_ids: Pinocchio joint id of each snake joint.
        cm_frame_ids: Id of the OP_FRAME at each link CM, tail to head.
        joint_sign: d_i in q_i = c_i + d_i * (Pinocchio angle of joint i), +-1.
        joint_offset: c_i [rad], the joint angle q_i at Pinocchio's neutral.
        head_path: Coefficients a_j with theta_N = phi_root + gamma_N + sum_j a_j q_pin_j.
        head_offset: gamma_N [rad], head angle at the neutral configuration.
        lengths: Link lengths [m] (see module docstring), tail to head.
        masses: Link masses [kg], tail to head (fixed children included).
        inertias: Link moments of inertia about their CM and the plane normal [kg m^2].
        head_is_root: True when the head is the URDF root link.
    """

    model: pin.Model
    urdf_text: str
    link_names: tuple[str, ...]
    joint_names: tuple[str, ...]
    link_joint_ids: tuple[int, ...]
    joint_ids: tuple[int, ...]
    cm_frame_ids: tuple[int, ...]
    joint_sign: np.ndarray
    joint_offset: np.ndarray
    head_path: np.ndarray
    head_offset: float
    lengths: np.ndarray
    masses: np.ndarray
    inertias: np.ndarray
    head_is_root: bool

    @property
    def n_links(self) -> int:
        """Number of links N."""
        return len(self.link_names)

    @property
    def n_joints(self) -> int:
        """Number of joints N - 1."""
        return len(self.joint_names)


def _wrap_angle(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def build_snake_model(text: str, source: str = "<string>", head: str = "tip") -> SnakeModel:
    """Check a URDF, load it into Pinocchio with a planar root and order the chain.

    Args:
        text: URDF document.
        source: Where it came from (file path), for error messages.
        head: ``"tip"`` (default): the head is the link farthest from the URDF
            root; ``"root"``: the head is the URDF root link.

    Returns:
        The :class:`SnakeModel`.

    Raises:
        URDFError: (or a subclass) if the URDF is not a planar snake.
    """
    if head not in ("tip", "root"):
        raise URDFError(f"head must be 'tip' or 'root', got {head!r}", name="head")
    robot, chain = parse_urdf_text(text, source)
    axis0 = chain.axis_in_root[0]
    if abs(abs(axis0[2]) - 1.0) > _AXIS_TOL:
        text = _wrap_in_plane(robot, chain)
    try:
        model = pin.buildModelFromXML(text, pin.JointModelPlanar())
    except Exception as exc:  # pinocchio raises plain RuntimeError/ValueError
        raise URDFError(
            f"{source}: Pinocchio could not load the URDF: {exc}", name=source
        ) from None
    model.gravity = pin.Motion.Zero()

    chain_ids = [1] + [model.getJointId(name) for name in chain.joints]
    for k, jid in enumerate(chain_ids[1:], start=1):
        if jid >= model.njoints or model.parents[jid] != chain_ids[k - 1]:
            raise ChainError(
                f"{source}: unexpected joint tree in Pinocchio", name=chain.joints[k - 1]
            )
    n = len(chain_ids)

    data = model.createData()
    q0 = pin.neutral(model)
    pin.forwardKinematics(model, data, q0)
    normal_world = np.array([0.0, 0.0, 1.0])

    # Per body, in chain order (root first): geometry in the body's joint frame.
    chain_tangent, cms, normals, lengths, inertias, masses = [], [], [], [], [], []
    for k, jid in enumerate(chain_ids):
        rot = data.oMi[jid].rotation
        normal = rot.T @ normal_world
        inertia = model.inertias[jid]
        cm = np.array(inertia.lever)
        toward_root = np.zeros(3)
        toward_tip = (
            np.array(model.jointPlacements[chain_ids[k + 1]].translation) if k < n - 1 else None
        )
        if 0 < k < n - 1:
            u = toward_tip - toward_root
        elif k == 0:
            u = toward_tip - cm
        else:
            u = cm - toward_root
        u = u - (u @ normal) * normal
        norm = np.linalg.norm(u)
        link = chain.body_links[k]
        if norm < _TANGENT_TOL:
            raise URDFError(
                f"link {link!r}: its CM lies on its joint axis, so its direction along the body "
                "is undefined (an end link needs its CM away from its joint)",
                name=link,
            )
        length = norm if 0 < k < n - 1 else 2.0 * norm
        i_axis = float(normal @ np.asarray(inertia.inertia) @ normal)
        if i_axis <= 0.0:
            raise InertiaError(
                f"link {link!r} has moment of inertia {i_axis} kg m^2 about the joint axis; "
                "it must be > 0",
                name=link,
            )
        chain_tangent.append(u / norm)
        cms.append(cm)
        normals.append(normal)
        lengths.append(length)
        inertias.append(i_axis)
        masses.append(float(inertia.mass))

    head_is_root = head == "root"
    forward_sign = -1.0 if head_is_root else 1.0
    # paper link i (1..N) -> chain index
    order = list(range(n - 1, -1, -1)) if head_is_root else list(range(n))

    # Angles of the forward tangents in the world at the neutral configuration.
    gammas = np.empty(n)
    axis_signs = np.empty(n)  # sign of chain joint k (k>=1) axis along the world normal
    for k, jid in enumerate(chain_ids):
        rot = data.oMi[jid].rotation
        t_world = rot @ (forward_sign * chain_tangent[k])
        gammas[k] = math.atan2(t_world[1], t_world[0])
        if k > 0:
            axis_local = _joint_axis(model, jid)
            axis_signs[k] = np.sign((rot @ axis_local) @ normal_world)

    link_names = tuple(chain.body_links[k] for k in order)
    link_joint_ids = tuple(chain_ids[k] for k in order)
    # Paper joint i between paper links i and i+1 = chain joint between chain bodies.
    joint_names, joint_ids, signs, offsets = [], [], [], []
    for i in range(n - 1):
        a, b = order[i], order[i + 1]  # chain indices of links i, i+1
        child = max(a, b)  # the chain joint carries the child body
        joint_names.append(chain.joints[child - 1])
        joint_ids.append(chain_ids[child])
        # Pinocchio angle rotates the child relative to the parent about +-normal:
        # theta_child - theta_parent = s_k * q_pin. q_i = theta_a - theta_b.
        s = axis_signs[child]
        signs.append(s if a == child else -s)
        offsets.append(_wrap_angle(gammas[a] - gammas[b]))
    head_chain = order[-1]
    head_path = np.zeros(n - 1)
    # theta_head = phi + gamma_head + sum over chain joints 1..head_chain of s_k q_pin_k
    for i in range(n - 1):
        child_chain = chain_ids.index(joint_ids[i])
        if child_chain <= head_chain:
            head_path[i] = axis_signs[child_chain]

    # CM frames: x along the forward tangent, z along the plane normal.
    cm_frame_ids = []
    for k in order:
        jid = chain_ids[k]
        t = forward_sign * chain_tangent[k]
        nrm = normals[k]
        rot = np.column_stack([t, np.cross(nrm, t), nrm])
        frame = pin.Frame(
            f"{chain.body_links[k]}_cm", jid, pin.SE3(rot, cms[k]), pin.FrameType.OP_FRAME
        )
        cm_frame_ids.append(model.addFrame(frame))

    return SnakeModel(
        model=model,
        urdf_text=text,
        link_names=link_names,
        joint_names=tuple(joint_names),
        link_joint_ids=link_joint_ids,
        joint_ids=tuple(joint_ids),
        cm_frame_ids=tuple(cm_frame_ids),
        joint_sign=np.array(signs, dtype=float),
        joint_offset=np.array(offsets),
        head_path=head_path,
        head_offset=float(gammas[head_chain]),
        lengths=np.array([lengths[k] for k in order]),
        masses=np.array([masses[k] for k in order]),
        inertias=np.array([inertias[k] for k in order]),
        head_is_root=head_is_root,
    )


def _joint_axis(model: pin.Model, jid: int) -> np.ndarray:
    """Axis of a revolute joint in its own frame, from its motion subspace."""
    data = model.createData()
    q = pin.neutral(model)
    v = np.zeros(model.nv)
    v[model.joints[jid].idx_v] = 1.0
    pin.forwardKinematics(model, data, q, v)
    # Only this joint moves, so the body's spatial velocity is its axis (own frame).
    axis = np.array(data.v[jid].angular)
    return axis / np.linalg.norm(axis)
