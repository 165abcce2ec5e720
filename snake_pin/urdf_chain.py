"""The checks of a URDF before Pinocchio sees it: one serial planar chain, sane numbers.

:func:`parse_urdf_text` reads the document (through :func:`snake_pin.urdf.parse_urdf_xml`,
which refuses DOCTYPEs, entities and oversized input), checks every number as urdfdom
would read it, and finds the movable chain from the URDF root to its tip
(:class:`UrdfChain`); :func:`wrap_in_plane` rotates a chain whose joint axes are parallel
but not along the root's z-axis. :mod:`snake_pin.model` then loads the checked document.
See the README, "Bring your own snake", for what is refused and why.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from .design import MAX_LINK_INERTIA, MAX_LINK_LENGTH, MAX_LINK_MASS, MAX_LINKS
from .errors import ChainError, InertiaError, JointAxisError, JointTypeError, URDFError
from .urdf import parse_urdf_xml
from .urdf_text import urdf_number

__all__ = [
    "AXIS_TOL",
    "MAX_OFFSET",
    "MAX_URDF_LINKS",
    "MAX_URDF_TREE_DEPTH",
    "UrdfChain",
    "parse_urdf_text",
    "wrap_in_plane",
]

#: Most ``<link>`` elements in a URDF (fixed ones included); at most ``MAX_LINKS``
#: (1000) of them may be moving bodies of the snake.
MAX_URDF_LINKS = 10 * MAX_LINKS
#: Most links on the path from the URDF root to any link, fixed ones included: Pinocchio's
#: parser recurses once per link, about 2.2 KB of C stack each (a chain 3,800 deep crashed
#: it, SIGSEGV, on an 8 MB stack); twice MAX_LINKS leaves room for a fixed link per body.
MAX_URDF_TREE_DEPTH = 2 * MAX_LINKS
#: Largest |component| of an ``<origin xyz>`` (joint or inertial) [m].
MAX_OFFSET = MAX_LINK_LENGTH
_AXIS_MIN, _AXIS_MAX = 1e-6, 1e3  # accepted norm of an <axis xyz> before normalising

_MOVABLE = ("revolute", "continuous")
#: Tolerance on |cross(axis, normal)| for "parallel" joint axes.
AXIS_TOL = 1e-6
_WRAP_LINK = "snake_pin_plane"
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
    return np.array([urdf_number(p, what, name, error) for p in parts])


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
    mass = urdf_number(mass_el.get("value"), f"{what} mass value", name, InertiaError)
    if mass < 0:
        raise InertiaError(f"link {name!r} has negative mass {mass} kg", name=name)
    if not (mass <= MAX_LINK_MASS):
        raise InertiaError(
            f"link {name!r} has mass {mass!r} kg, above the bound of {MAX_LINK_MASS:g} kg",
            name=name,
        )
    for key in _INERTIA_KEYS:
        value = urdf_number(inertia_el.get(key), f"{what} inertia {key}", name, InertiaError)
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
        urdf_number(limit.get(key), f"{what} {key}", name)
    lower = urdf_number(limit.get("lower", "0"), f"{what} lower", name)
    upper = urdf_number(limit.get("upper", "0"), f"{what} upper", name)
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
        ChainError: Not a single serial chain of 1 to MAX_LINKS - 1 revolute joints, or
            a link more than MAX_URDF_TREE_DEPTH links from the root.
        JointAxisError: A zero or huge joint axis, or axes not parallel to each other.
        InertiaError: Negative, huge or malformed mass or inertia, or a moving body
            without mass.
    """
    robot = parse_urdf_xml(text, source)
    if robot.tag != "robot":
        raise URDFError(f"{source}: root element is <{robot.tag}>, expected <robot>", name=source)
    link_elements, joint_elements = robot.findall("link"), robot.findall("joint")
    for what, elements in (("<link>", link_elements), ("<joint>", joint_elements)):
        if len(elements) > MAX_URDF_LINKS:
            raise URDFError(
                f"{source}: {len(elements)} {what} elements, above the limit of {MAX_URDF_LINKS}",
                name=source,
            )
    masses = _link_masses(link_elements, source)
    joints, mimic = _read_joints(joint_elements, masses, source)
    root, tree = _walk_tree(joints, masses, source)
    chain_joints, body_links = _serial_chain(root, tree.movable_children, source)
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
    axes = _parallel_axes(chain_joints, tree.rot_in_root)
    for link in body_links:
        _check_body_mass(link, tree.body_mass[link])
    chain = UrdfChain(
        root_link=root,
        body_links=tuple(body_links),
        joints=tuple(j.name for j in chain_joints),
        axis_in_root=axes,
        limits=np.array([j.limits for j in chain_joints], dtype=float).reshape(-1, 2),
    )
    return robot, chain


def _link_masses(link_elements: list[ET.Element], source: str) -> dict[str, float]:
    """The mass [kg] of each named link, in document order (names unique)."""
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
    return masses


def _read_joints(
    joint_elements: list[ET.Element], masses: dict[str, float], source: str
) -> tuple[list[_Joint], list[str]]:
    """The joints in document order (each child link with one parent joint), and the names
    of those with a <mimic> (refused once the chain is known: a tree says more)."""
    joints: list[_Joint] = []
    children: set[str] = set()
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
        parent, child = _joint_ends(el, name, masses)
        _check_joint_type(jtype, name)
        if el.find("mimic") is not None:
            mimic.append(name)
        if child in children:
            raise ChainError(f"link {child!r} has two parent joints", name=child)
        xyz, rot = _origin_of(el, f"joint {name!r}", name)
        axis = _joint_axis(el, name)
        limits = (-math.inf, math.inf)
        if jtype in _MOVABLE:
            axis = _unit_axis(axis, name)
            limits = _joint_limits(el, name, jtype)
        joints.append(_Joint(name, str(jtype), parent, child, xyz, rot, axis, limits))
        children.add(child)
    return joints, mimic


def _joint_ends(el: ET.Element, name: str, masses: dict[str, float]) -> tuple[str, str]:
    """(parent, child) link names of a joint, both defined links."""
    parent_el, child_el = el.find("parent"), el.find("child")
    if parent_el is None or child_el is None:
        raise URDFError(f"joint {name!r} lacks a <parent> or <child>", name=name)
    ends: list[str] = []
    for role, end_el in (("parent", parent_el), ("child", child_el)):
        link = end_el.get("link")
        if link is None or link not in masses:
            raise URDFError(f"joint {name!r}: {role} link {link!r} is not defined", name=name)
        ends.append(link)
    return ends[0], ends[1]


def _check_joint_type(jtype: str | None, name: str) -> None:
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


def _joint_axis(el: ET.Element, name: str) -> np.ndarray:
    """The joint's <axis xyz> as written (the URDF default (1, 0, 0) if absent)."""
    axis_el = el.find("axis")
    if axis_el is None or axis_el.get("xyz") is None:
        if axis_el is not None:
            _floats(axis_el.get("xyz"), 3, 0.0, f"joint {name!r} axis", name)
        return np.array([1.0, 0.0, 0.0])
    return _floats(axis_el.get("xyz"), 3, 0.0, f"joint {name!r} axis", name)


def _unit_axis(axis: np.ndarray, name: str) -> np.ndarray:
    """A movable joint's axis normalised (JointAxisError if zero or huge)."""
    biggest = float(np.max(np.abs(axis)))
    norm = biggest * float(np.linalg.norm(axis / biggest)) if biggest > 0 else 0.0
    if norm < _AXIS_MIN:
        raise JointAxisError(
            f"joint {name!r} has a zero axis {axis.tolist()} (norm {norm:g})", name=name
        )
    if norm > _AXIS_MAX:
        raise JointAxisError(
            f"joint {name!r} has axis {axis.tolist()} of norm {norm:g}, above {_AXIS_MAX:g}",
            name=name,
        )
    return axis / norm


@dataclass
class _Tree:
    """The kinematic tree walked from the root, fixed joints merged into their body."""

    rot_in_root: dict[str, np.ndarray]
    body_mass: dict[str, float]
    movable_children: dict[str, list[_Joint]]


def _walk_tree(joints: list[_Joint], masses: dict[str, float], source: str) -> tuple[str, _Tree]:
    """The root link and the tree from it (ChainError: not one root, too deep, or links
    not connected to the root)."""
    child_links = {j.child for j in joints}
    roots = [link for link in masses if link not in child_links]
    if len(roots) != 1:
        raise ChainError(f"{source}: expected one root link, found {roots}", name=source)
    root = roots[0]
    children: dict[str, list[_Joint]] = {link: [] for link in masses}
    for joint in joints:
        children[joint.parent].append(joint)
    tree = _Tree({root: np.eye(3)}, {root: 0.0}, {root: []})
    body_of: dict[str, str] = {root: root}
    depth = {root: 1}
    stack = [root]
    n_visited = 0
    while stack:
        link = stack.pop()
        n_visited += 1
        body = body_of[link]
        tree.body_mass[body] += masses[link]
        for joint in children[link]:
            depth[joint.child] = depth[link] + 1
            _check_depth(depth[joint.child], joint.child, root, source)
            tree.rot_in_root[joint.child] = tree.rot_in_root[link] @ joint.rot
            if joint.type == "fixed":
                body_of[joint.child] = body
            else:
                body_of[joint.child] = joint.child
                tree.body_mass[joint.child] = 0.0
                tree.movable_children[joint.child] = []
                tree.movable_children[body].append(joint)
            stack.append(joint.child)
    if n_visited != len(masses):
        raise ChainError(
            f"{source}: some links are not connected to the root {root!r}", name=source
        )
    return root, tree


def _check_depth(depth: int, link: str, root: str, source: str) -> None:
    if depth > MAX_URDF_TREE_DEPTH:
        raise ChainError(
            f"{source}: link {link!r} is {depth} links from the root {root!r}, above the limit "
            f"of {MAX_URDF_TREE_DEPTH} (Pinocchio's parser recurses once per link)",
            name=link,
        )


def _serial_chain(
    root: str, movable_children: dict[str, list[_Joint]], source: str
) -> tuple[list[_Joint], list[str]]:
    """The movable joints and the bodies from the root to the tip (ChainError: a branch, or
    no movable joint)."""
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
    return chain_joints, body_links


def _parallel_axes(chain_joints: list[_Joint], rot_in_root: dict[str, np.ndarray]) -> np.ndarray:
    """Each joint axis in the root link frame (JointAxisError unless all are parallel)."""
    axes = np.array([rot_in_root[j.parent] @ j.rot @ j.axis for j in chain_joints])
    reference = axes[0]
    for joint, axis in zip(chain_joints[1:], axes[1:], strict=True):
        if np.linalg.norm(np.cross(axis, reference)) > AXIS_TOL:
            raise JointAxisError(
                f"joint {joint.name!r}: axis {np.round(axis, 6).tolist()} (in the root link frame) "
                f"is not parallel to the axis {np.round(reference, 6).tolist()} of joint "
                f"{chain_joints[0].name!r}; a planar snake needs all joint axes parallel",
                name=joint.name,
            )
    return axes


def _check_body_mass(link: str, mass: float) -> None:
    if not (mass > 0.0):
        raise InertiaError(
            f"link {link!r} (with what is fixed to it) has no mass; every moving body of a "
            "snake needs mass > 0",
            name=link,
        )
    if not (mass <= MAX_LINK_MASS):
        raise InertiaError(
            f"link {link!r} with what is fixed to it has mass {mass!r} kg, above the bound of "
            f"{MAX_LINK_MASS:g} kg",
            name=link,
        )


def wrap_in_plane(robot: ET.Element, chain: UrdfChain) -> str:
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
