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

What is refused, and why (each with a named error, before Pinocchio when it can be):

* anything :func:`snake_pin.urdf.parse_urdf_xml` refuses: a DOCTYPE or entity
  declaration (ElementTree would expand entities that urdfdom does not), more than
  ``MAX_URDF_BYTES`` (10 MB), ``MAX_URDF_TAGS`` tags or ``MAX_URDF_DEPTH`` levels;
* a number urdfdom would not read the same way: ``inf``, ``nan``, hex, ``1_0``,
  out of float range, trailing blanks after a scalar, tabs inside a vector (urdfdom
  logs such an element as an error and drops it, e.g. a link's whole ``<inertial>``);
* more than ``MAX_URDF_LINKS`` (10,000) ``<link>`` or ``<joint>`` elements, or more than
  ``MAX_LINKS`` (1,000) moving links;
* a link mass above ``MAX_LINK_MASS`` (1e6 kg), an inertia entry beyond
  ``MAX_LINK_INERTIA`` (1e12 kg m^2), an origin component beyond ``MAX_OFFSET`` (1e3 m),
  a link longer than ``MAX_LINK_LENGTH`` (1e3 m), an axis of norm outside
  [1e-6, 1e3]: with these bounds no total or product downstream can overflow;
* a ``<mimic>`` joint (JointTypeError: the snake's joints are independent), a revolute
  joint without ``<limit>`` or with lower > upper;
* any error urdfdom logs while Pinocchio loads the checked document (its messages,
  joined into one line, become the URDFError message).

Revolute ``<limit lower upper>`` are recorded in :attr:`SnakeModel.joint_limits`
(paper sign convention) but are NOT enforced by the simulation. ``<dynamics>``
(damping, friction), ``<safety_controller>`` and ``<calibration>`` are ignored.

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
import os
import re
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .design import MAX_LINK_INERTIA, MAX_LINK_LENGTH, MAX_LINK_MASS, MAX_LINKS
from .errors import ChainError, InertiaError, JointAxisError, JointTypeError, URDFError
from .urdf import MAX_URDF_BYTES, parse_urdf_xml, read_urdf_text

__all__ = [
    "SnakeModel",
    "build_snake_model",
    "parse_urdf_text",
    "read_urdf_text",
    "MAX_LINKS",
    "MAX_URDF_LINKS",
    "MAX_URDF_BYTES",
    "MAX_OFFSET",
]

#: Most ``<link>`` elements in a URDF (fixed ones included); at most ``MAX_LINKS``
#: (1000) of them may be moving bodies of the snake.
MAX_URDF_LINKS = 10 * MAX_LINKS
#: Largest |component| of an ``<origin xyz>`` (joint or inertial) [m].
MAX_OFFSET = MAX_LINK_LENGTH
_AXIS_MIN, _AXIS_MAX = 1e-6, 1e3  # accepted norm of an <axis xyz> before normalising

_MOVABLE = ("revolute", "continuous")
_AXIS_TOL = 1e-6  # tolerance on |cross(axis, normal)| for "parallel"
_TANGENT_TOL = 1e-9  # [m] shortest in-plane offset that defines a link direction
_WRAP_LINK = "snake_pin_plane"
# A decimal number as urdfdom reads it (istringstream >> double): no inf, nan, hex,
# underscores or Unicode digits, all of which Python's float() would take.
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def _rpy_matrix(rpy) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _short(text: str, limit: int = 60) -> str:
    return repr(text if len(text) <= limit else text[:limit] + "...")


def _number(text: str | None, what: str, name: str, error=URDFError) -> float:
    """A scalar attribute, read as urdfdom does (leading blanks allowed, nothing after)."""
    if text is None:
        raise error(f"{what}: missing", name=name)
    stripped = text.lstrip(" \t\n\r")
    if not _NUMBER.fullmatch(stripped):
        raise error(f"{what}: {_short(text)} is not a decimal number", name=name)
    value = float(stripped)
    if not math.isfinite(value):
        raise error(f"{what}: {_short(text)} is out of the range of a float", name=name)
    return value


def _floats(
    text: str | None, n: int, default: float, what: str, name: str, error=URDFError
) -> np.ndarray:
    """A vector attribute of n numbers separated by spaces (as urdfdom splits it)."""
    if text is None:
        return np.full(n, default)
    parts = [p for p in text.split(" ") if p]
    if len(parts) != n:
        raise error(
            f"{what}: {_short(text)} is not a list of {n} numbers separated by spaces",
            name=name,
        )
    return np.array([_number(p, what, name, error) for p in parts])


def _origin_of(
    el: ET.Element | None, what: str, name: str, error=URDFError
) -> tuple[np.ndarray, np.ndarray]:
    origin = None if el is None else el.find("origin")
    if origin is None:
        return np.zeros(3), np.eye(3)
    xyz = _floats(origin.get("xyz"), 3, 0.0, f"{what} origin xyz", name, error)
    rpy = _floats(origin.get("rpy"), 3, 0.0, f"{what} origin rpy", name, error)
    worst = float(np.max(np.abs(xyz)))
    if not (worst <= MAX_OFFSET):
        raise error(
            f"{what} origin xyz: {worst!r} m is beyond the bound of {MAX_OFFSET:g} m",
            name=name,
        )
    return xyz, _rpy_matrix(rpy)


def _link_mass(link: ET.Element, name: str) -> float:
    """Check a link's <inertial> as urdfdom reads it; return its mass [kg] (0 if none)."""
    inertial = link.find("inertial")
    if inertial is None:
        return 0.0
    what = f"link {name!r}"
    _origin_of(inertial, f"{what} inertial", name, InertiaError)
    mass_el, inertia_el = inertial.find("mass"), inertial.find("inertia")
    if mass_el is None or inertia_el is None:
        raise InertiaError(
            f"{what}: an <inertial> needs a <mass value=...> and an <inertia ixx=... "
            "ixy=... ixz=... iyy=... iyz=... izz=...>",
            name=name,
        )
    mass = _number(mass_el.get("value"), f"{what} mass value", name, InertiaError)
    if mass < 0:
        raise InertiaError(f"link {name!r} has negative mass {mass} kg", name=name)
    if not (mass <= MAX_LINK_MASS):
        raise InertiaError(
            f"link {name!r} has mass {mass!r} kg, above the bound of {MAX_LINK_MASS:g} kg",
            name=name,
        )
    for key in _INERTIA_KEYS:
        value = _number(inertia_el.get(key), f"{what} inertia {key}", name, InertiaError)
        if key in ("ixx", "iyy", "izz") and value < 0:
            raise InertiaError(
                f"link {name!r} has negative inertia {key}={value} kg m^2", name=name
            )
        if not (abs(value) <= MAX_LINK_INERTIA):
            raise InertiaError(
                f"link {name!r} has inertia {key}={value!r} kg m^2, beyond the bound of "
                f"{MAX_LINK_INERTIA:g} kg m^2",
                name=name,
            )
    return mass


def _joint_limits(el: ET.Element, name: str, jtype: str) -> tuple[float, float]:
    """(lower, upper) [rad] of a joint, as urdfdom reads them; (-inf, inf) if continuous."""
    limit = el.find("limit")
    if limit is None:
        if jtype == "revolute":
            raise URDFError(
                f"revolute joint {name!r} has no <limit lower=... upper=... effort=... "
                "velocity=...> (URDF requires one; use type 'continuous' for a joint "
                "without limits)",
                name=name,
            )
        return -math.inf, math.inf
    what = f"joint {name!r} limit"
    for key in ("effort", "velocity"):
        if limit.get(key) is None:
            raise URDFError(f"{what}: no {key} attribute (URDF requires it)", name=name)
        _number(limit.get(key), f"{what} {key}", name)
    lower = _number(limit.get("lower", "0"), f"{what} lower", name)
    upper = _number(limit.get("upper", "0"), f"{what} upper", name)
    if jtype != "revolute":
        return -math.inf, math.inf  # continuous joints have no position limits
    if lower > upper:
        raise URDFError(f"{what}: lower={lower!r} rad is above upper={upper!r} rad", name=name)
    return lower, upper


@dataclass(frozen=True)
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    xyz: np.ndarray
    rot: np.ndarray
    axis: np.ndarray
    limits: tuple[float, float]


@dataclass(frozen=True)
class UrdfChain:
    """What the XML check found: the movable chain from the URDF root to its tip.

    Attributes:
        root_link: Name of the URDF root link.
        body_links: For each moving body, root first, the URDF link carrying it.
        joints: The movable joints, root first (len(body_links) - 1).
        axis_in_root: Each joint axis expressed in the root link frame.
        limits: (lower, upper) [rad] of each joint as written in the URDF, root first;
            (-inf, inf) for a continuous joint.
    """

    root_link: str
    body_links: tuple[str, ...]
    joints: tuple[str, ...]
    axis_in_root: np.ndarray
    limits: np.ndarray


def parse_urdf_text(text: str | bytes, source: str = "<string>") -> tuple[ET.Element, UrdfChain]:
    """Parse a URDF and check that it describes a planar serial snake.

    Every number the model uses is read as urdfdom (Pinocchio's parser) reads it,
    and bounded (see ``MAX_*``), so what passes here is what Pinocchio loads.

    Args:
        text: The URDF document (bytes are decoded as UTF-8).
        source: Where it came from, for error messages.

    Returns:
        The ``<robot>`` element and the :class:`UrdfChain` found.

    Raises:
        URDFError: Unparsable or oversized XML, a DOCTYPE, a malformed or
            out-of-bounds element.
        JointTypeError: A prismatic, floating, planar, untyped or mimic joint.
        ChainError: Not a single serial chain of 1 to MAX_LINKS - 1 revolute joints.
        JointAxisError: A zero or huge joint axis, or axes not parallel to each other.
        InertiaError: Negative, huge or malformed mass or inertia, or a moving body
            without mass.
    """
    robot = parse_urdf_xml(text, source)
    if robot.tag != "robot":
        raise URDFError(f"{source}: root element is <{robot.tag}>, expected <robot>", name=source)

    link_elements = robot.findall("link")
    joint_elements = robot.findall("joint")
    for what, elements in (("<link>", link_elements), ("<joint>", joint_elements)):
        if len(elements) > MAX_URDF_LINKS:
            raise URDFError(
                f"{source}: {len(elements)} {what} elements, above the limit of {MAX_URDF_LINKS}",
                name=source,
            )
    masses: dict[str, float] = {}
    for link_el in link_elements:
        name = link_el.get("name")
        if not name:
            raise URDFError(f"{source}: a <link> has no name", name=source)
        if name in masses:
            raise URDFError(f"{source}: link {name!r} is defined twice", name=name)
        masses[name] = _link_mass(link_el, name)
    if not masses:
        raise ChainError(f"{source}: the URDF has no links", name=source)

    joints: list[_Joint] = []
    parent_of: dict[str, _Joint] = {}
    seen: set[str] = set()
    mimic: list[str] = []
    for el in joint_elements:
        name = el.get("name")
        if not name:
            raise URDFError(f"{source}: a <joint> has no name", name=source)
        if name in seen:
            raise URDFError(f"{source}: joint {name!r} is defined twice", name=name)
        seen.add(name)
        jtype = el.get("type")
        parent_el, child_el = el.find("parent"), el.find("child")
        if parent_el is None or child_el is None:
            raise URDFError(f"joint {name!r} lacks a <parent> or <child>", name=name)
        ends: list[str] = []
        for role, end_el in (("parent", parent_el), ("child", child_el)):
            link = end_el.get("link")
            if link is None or link not in masses:
                raise URDFError(f"joint {name!r}: {role} link {link!r} is not defined", name=name)
            ends.append(link)
        parent, child = ends
        if jtype is None:
            raise JointTypeError(
                f"joint {name!r} has no type attribute; a planar snake takes revolute or "
                "continuous joints (and fixed ones)",
                name=name,
            )
        if jtype not in _MOVABLE + ("fixed",):
            raise JointTypeError(
                f"joint {name!r} is {jtype!r}; a planar snake takes only revolute or continuous "
                "joints (and fixed ones)",
                name=name,
            )
        if el.find("mimic") is not None:
            mimic.append(name)  # refused once the chain is known (a tree says more)
        if child in parent_of:
            raise ChainError(f"link {child!r} has two parent joints", name=child)
        xyz, rot = _origin_of(el, f"joint {name!r}", name)
        axis_el = el.find("axis")
        if axis_el is None:
            axis = np.array([1.0, 0.0, 0.0])  # the URDF default
        else:
            axis = _floats(axis_el.get("xyz"), 3, 0.0, f"joint {name!r} axis", name)
            if axis_el.get("xyz") is None:
                axis = np.array([1.0, 0.0, 0.0])
        limits = (-math.inf, math.inf)
        if jtype in _MOVABLE:
            biggest = float(np.max(np.abs(axis)))
            norm = biggest * float(np.linalg.norm(axis / biggest)) if biggest > 0 else 0.0
            if norm < _AXIS_MIN:
                raise JointAxisError(
                    f"joint {name!r} has a zero axis {axis.tolist()} (norm {norm:g})", name=name
                )
            if norm > _AXIS_MAX:
                raise JointAxisError(
                    f"joint {name!r} has axis {axis.tolist()} of norm {norm:g}, above "
                    f"{_AXIS_MAX:g}",
                    name=name,
                )
            axis = axis / norm
            limits = _joint_limits(el, name, jtype)
        joint = _Joint(name, jtype, parent, child, xyz, rot, axis, limits)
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
    if mimic:
        raise JointTypeError(
            f"joint {mimic[0]!r} has a <mimic>: mimic joints are not supported (each joint of "
            "a snake is actuated on its own)",
            name=mimic[0],
        )
    if len(body_links) > MAX_LINKS:
        raise ChainError(
            f"{source}: the chain has {len(body_links)} moving links, above the limit of "
            f"{MAX_LINKS}",
            name=source,
        )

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
        if not (body_mass[link] > 0.0):
            raise InertiaError(
                f"link {link!r} (with what is fixed to it) has no mass; every moving body of a "
                "snake needs mass > 0",
                name=link,
            )
        if not (body_mass[link] <= MAX_LINK_MASS):
            raise InertiaError(
                f"link {link!r} with what is fixed to it has mass {body_mass[link]!r} kg, above "
                f"the bound of {MAX_LINK_MASS:g} kg",
                name=link,
            )
    chain = UrdfChain(
        root_link=root,
        body_links=tuple(body_links),
        joints=tuple(j.name for j in chain_joints),
        axis_in_root=axes,
        limits=np.array([j.limits for j in chain_joints], dtype=float).reshape(-1, 2),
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
        urdf_text: The document Pinocchio loaded: the checked element tree,
            serialised (comments and the XML declaration dropped; wrapped if the
            plane was rotated).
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
        joint_limits: (N - 1, 2) array [rad]: [lower, upper] of each joint q_i from
            the URDF's ``<limit>`` of a revolute joint, in the paper's sign convention
            (q_i = c_i + d_i * URDF angle, so lower <= upper after the sign);
            [-inf, inf] for a continuous joint. Recorded only: the simulation does
            NOT enforce them.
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
    joint_limits: np.ndarray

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


_CAPTURE_LIMIT = 1 << 16  # bytes of urdfdom's output kept for a message
_URDFDOM_LOCATION = re.compile(r"^at line \d+ in \S+$")


def _one_line(text: str, limit: int = 600) -> str:
    line = " ".join(text.split())
    return line if len(line) <= limit else line[: limit - 3] + "..."


def _urdfdom_errors(captured: str) -> list[str]:
    """urdfdom's (console_bridge's) error messages, one string each, locations dropped."""
    messages: list[str] = []
    for raw in captured.splitlines():
        line = raw.strip()
        if line.startswith("Error:"):
            messages.append(line[len("Error:") :].strip())
        elif messages and line and not _URDFDOM_LOCATION.match(line) and not raw[:1].isalpha():
            messages[-1] += " " + line  # a message continued on the next line
    return [" ".join(m.split()) for m in messages if m.strip()]


def _call_capturing_stderr(fn, *args):
    """Call fn(*args) with the process's stderr (fd 2) sent to a temporary file.

    Returns ``(result, exception, captured_text)``; a RuntimeError or ValueError
    (what Pinocchio raises) is returned, any other exception propagates once fd 2
    is restored. urdfdom writes its messages
    straight to fd 2, so ``sys.stderr`` cannot catch them. While this runs, fd 2
    of the whole process is redirected (other threads' output lands in the file).
    If fd 2 cannot be duplicated (it is closed), fn runs without capture.
    """
    try:
        sys.stderr.flush()
    except (AttributeError, OSError, ValueError):
        pass
    try:
        saved = os.dup(2)
    except OSError:
        try:
            return fn(*args), None, ""
        except (RuntimeError, ValueError) as exc:  # what Pinocchio raises
            return None, exc, ""
    result, error = None, None
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            result = fn(*args)
        except (RuntimeError, ValueError) as exc:  # what Pinocchio raises
            error = exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        tmp.seek(0)
        captured = tmp.read(_CAPTURE_LIMIT).decode("utf-8", "replace")
    return result, error, captured


def _load_with_pinocchio(xml_text: str, source: str) -> pin.Model:
    """``pin.buildModelFromXML`` with a planar root; urdfdom's complaints become URDFError.

    urdfdom logs a malformed element on stderr and may still return a model with
    that element dropped (e.g. a link without its inertial): any error it logs is
    fatal here, and its multi-line messages are joined into one line.
    """
    model, exc, captured = _call_capturing_stderr(
        lambda: pin.buildModelFromXML(xml_text, pin.JointModelPlanar())
    )
    errors = _urdfdom_errors(captured)
    if exc is not None or errors:
        parts = errors[:5] + ([f"... and {len(errors) - 5} more"] if len(errors) > 5 else [])
        if exc is not None:
            parts.append(f"{type(exc).__name__}: {exc}")
        raise URDFError(
            _one_line(f"{source}: Pinocchio could not load the URDF: " + "; ".join(parts)),
            name=source,
        )
    if captured.strip():  # warnings only: pass them on
        try:
            sys.stderr.write(captured)
        except (AttributeError, OSError, ValueError):
            pass
    return model


def _check_body(link: str, mass: float, lever: np.ndarray, inertia: np.ndarray) -> None:
    """What Pinocchio computed for a body (fixed children merged) must be finite and bounded."""
    if not (0.0 < mass <= MAX_LINK_MASS):
        raise InertiaError(
            f"link {link!r} (with what is fixed to it) has mass {mass!r} kg in Pinocchio; it must "
            f"be in (0, {MAX_LINK_MASS:g}] kg",
            name=link,
        )
    if not np.all(np.isfinite(lever)):
        raise InertiaError(f"link {link!r} has a non-finite centre of mass {lever}", name=link)
    if not np.all(np.isfinite(inertia)) or not (np.max(np.abs(inertia)) <= MAX_LINK_INERTIA):
        raise InertiaError(
            f"link {link!r} (with what is fixed to it) has inertia tensor "
            f"{np.asarray(inertia).tolist()} kg m^2 about its CM; every entry must be finite "
            f"and within {MAX_LINK_INERTIA:g} kg m^2",
            name=link,
        )


def _neutral_kinematics(
    model: pin.Model, chain_ids: Sequence[int]
) -> tuple[list[pin.SE3], list[np.ndarray | None]]:
    """World placement and world joint axis of each chain joint at ``pin.neutral``.

    chain_ids[0] is the root joint (no axis: None); each next id is the child of
    the one before. O(N): one joint-level ``calc`` per joint.
    """
    q0 = pin.neutral(model)
    placements: list[pin.SE3] = []
    axes: list[np.ndarray | None] = []
    parent_placement = pin.SE3.Identity()
    for k, jid in enumerate(chain_ids):
        jmodel = model.joints[jid]
        jdata = jmodel.createData()
        jmodel.calc(jdata, q0)
        placement = parent_placement * model.jointPlacements[jid] * jdata.M
        placements.append(placement)
        if k == 0:
            axes.append(None)
        else:
            # A 1-dof revolute joint: its motion subspace is its axis in its own frame.
            angular = np.asarray(jdata.S).reshape(6, -1)[3:, 0]
            axes.append(placement.rotation @ (angular / np.linalg.norm(angular)))
        parent_placement = placement
    return placements, axes


def build_snake_model(text: str | bytes, source: str = "<string>", head: str = "tip") -> SnakeModel:
    """Check a URDF, load it into Pinocchio with a planar root and order the chain.

    Pinocchio is given the very document that was checked (the element tree
    serialised), never the raw text, so both read the same numbers.

    Args:
        text: URDF document (bytes are decoded as UTF-8). To read a file, use
            :func:`read_urdf_text`.
        source: Where it came from (file path), for error messages.
        head: ``"tip"`` (default): the head is the link farthest from the URDF
            root; ``"root"``: the head is the URDF root link.

    Returns:
        The :class:`SnakeModel`.

    Raises:
        URDFError: (or a subclass) if the URDF is not a planar snake, is out of
            the bounds of the module docstring, or Pinocchio's parser complains.
    """
    if head not in ("tip", "root"):
        raise URDFError(f"head must be 'tip' or 'root', got {head!r}", name="head")
    robot, chain = parse_urdf_text(text, source)
    axis0 = chain.axis_in_root[0]
    if abs(abs(axis0[2]) - 1.0) > _AXIS_TOL:
        text = _wrap_in_plane(robot, chain)
    else:
        text = ET.tostring(robot, encoding="unicode")
    model = _load_with_pinocchio(text, source)
    model.gravity = pin.Motion.Zero()

    chain_ids = [1] + [model.getJointId(name) for name in chain.joints]
    for k, jid in enumerate(chain_ids[1:], start=1):
        if jid >= model.njoints or model.parents[jid] != chain_ids[k - 1]:
            raise ChainError(
                f"{source}: unexpected joint tree in Pinocchio", name=chain.joints[k - 1]
            )
    n = len(chain_ids)

    # One kinematics pass along the chain, without a pin.Data: in Pinocchio 4.1,
    # model.createData() costs O(N^3) time and memory (0.3 s and 0.6 GB for N = 200,
    # 3.4 s and 4.2 GB for N = 400), so it cannot serve long snakes.
    placements, axes_world = _neutral_kinematics(model, chain_ids)
    normal_world = np.array([0.0, 0.0, 1.0])

    # Per body, in chain order (root first): geometry in the body's joint frame.
    chain_tangent, cms, normals, lengths, inertias, masses = [], [], [], [], [], []
    for k, jid in enumerate(chain_ids):
        link = chain.body_links[k]
        rot = placements[k].rotation
        normal = rot.T @ normal_world
        inertia = model.inertias[jid]
        cm = np.array(inertia.lever)
        _check_body(link, float(inertia.mass), cm, np.asarray(inertia.inertia))
        toward_root = np.zeros(3)
        if k < n - 1:  # toward the next joint, from the previous one (the root: its CM)
            toward_tip = np.array(model.jointPlacements[chain_ids[k + 1]].translation)
            u = toward_tip - (toward_root if k > 0 else cm)
        else:
            u = cm - toward_root
        u = u - (u @ normal) * normal
        norm = float(np.linalg.norm(u))
        if not (norm >= _TANGENT_TOL):
            if 0 < k < n - 1:
                raise URDFError(
                    f"link {link!r}: its two joints ({chain.joints[k - 1]!r} and "
                    f"{chain.joints[k]!r}) are at the same place in the plane ({norm:g} m "
                    "apart), so its length and direction along the body are undefined",
                    name=link,
                )
            raise URDFError(
                f"link {link!r}: its CM lies on its joint axis ({norm:g} m from it in the "
                "plane), so its direction along the body is undefined (an end link needs its "
                "CM away from its joint)",
                name=link,
            )
        length = norm if 0 < k < n - 1 else 2.0 * norm
        if not (length <= MAX_LINK_LENGTH):
            raise URDFError(
                f"link {link!r} is {length!r} m long, above the bound of {MAX_LINK_LENGTH:g} m",
                name=link,
            )
        i_axis = float(normal @ np.asarray(inertia.inertia) @ normal)
        if not (i_axis > 0.0):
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
    for k in range(n):
        rot = placements[k].rotation
        t_world = rot @ (forward_sign * chain_tangent[k])
        gammas[k] = math.atan2(t_world[1], t_world[0])
        if k > 0:
            axis_signs[k] = np.sign(axes_world[k] @ normal_world)

    link_names = tuple(chain.body_links[k] for k in order)
    link_joint_ids = tuple(chain_ids[k] for k in order)
    # Paper joint i between paper links i and i+1 = chain joint between chain bodies.
    joint_names, joint_ids, joint_chain, signs, offsets = [], [], [], [], []
    for i in range(n - 1):
        a, b = order[i], order[i + 1]  # chain indices of links i, i+1
        child = max(a, b)  # the chain joint carries the child body
        joint_names.append(chain.joints[child - 1])
        joint_ids.append(chain_ids[child])
        joint_chain.append(child)
        # Pinocchio angle rotates the child relative to the parent about +-normal:
        # theta_child - theta_parent = s_k * q_pin. q_i = theta_a - theta_b.
        s = axis_signs[child]
        signs.append(s if a == child else -s)
        offsets.append(_wrap_angle(gammas[a] - gammas[b]))
    head_chain = order[-1]
    head_path = np.zeros(n - 1)
    # theta_head = phi + gamma_head + sum over chain joints 1..head_chain of s_k q_pin_k
    for i in range(n - 1):
        if joint_chain[i] <= head_chain:
            head_path[i] = axis_signs[joint_chain[i]]

    # URDF limits of the Pinocchio angle -> limits of q_i = c_i + d_i * angle.
    joint_limits = np.empty((n - 1, 2))
    for i in range(n - 1):
        lower, upper = chain.limits[joint_chain[i] - 1]
        if math.isinf(lower) and math.isinf(upper):
            joint_limits[i] = (-math.inf, math.inf)
        else:
            ends = (offsets[i] + signs[i] * lower, offsets[i] + signs[i] * upper)
            joint_limits[i] = (min(ends), max(ends))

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

    masses_out = np.array([masses[k] for k in order])
    lengths_out = np.array([lengths[k] for k in order])
    for what, total, unit in (
        ("total mass", float(np.sum(masses_out)), "kg"),
        ("total length", float(np.sum(lengths_out)), "m"),
    ):
        if not (0.0 < total < math.inf):  # cannot fail within the per-link bounds
            raise URDFError(f"{source}: {what} {total!r} {unit} is not finite", name=source)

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
        lengths=lengths_out,
        masses=masses_out,
        inertias=np.array([inertias[k] for k in order]),
        head_is_root=head_is_root,
        joint_limits=joint_limits,
    )
