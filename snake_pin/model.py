"""From a URDF to a Pinocchio model of a planar snake.

:func:`build_snake_chain` checks a URDF (before Pinocchio sees it), loads it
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
  ``MAX_URDF_BYTES`` (10 MB), ``MAX_URDF_TAGS`` tags or ``MAX_URDF_DEPTH`` levels, and
  the markup that makes urdfdom super-linear (:mod:`snake_pin.urdf_text`: attributes per
  element and in all, long names, values and text nodes, many distinct names);
* a number urdfdom would not read the same way: ``inf``, ``nan``, hex, ``1_0``,
  out of float range, trailing blanks after a scalar, tabs inside a vector (urdfdom
  logs such an element as an error and drops it, e.g. a link's whole ``<inertial>``);
* more than ``MAX_URDF_LINKS`` (10,000) ``<link>`` or ``<joint>`` elements, more than
  ``MAX_LINKS`` (1,000) moving links, or a link more than ``MAX_URDF_TREE_DEPTH`` (2,000)
  links from the root (Pinocchio's parser recurses once per link);
* a link mass above ``MAX_LINK_MASS`` (1e6 kg), an inertia entry beyond
  ``MAX_LINK_INERTIA`` (1e12 kg m^2), an origin component beyond ``MAX_OFFSET`` (1e3 m),
  a link longer than ``MAX_LINK_LENGTH`` (1e3 m), an axis of norm outside
  [1e-6, 1e3]: with these bounds no total or product downstream can overflow;
* a ``<mimic>`` joint (JointTypeError: the snake's joints are independent), a revolute
  joint without ``<limit>`` or with lower > upper;
* any error urdfdom logs while Pinocchio loads the checked document (its messages,
  joined into one line, become the URDFError message).

Revolute ``<limit lower upper>`` are recorded in :attr:`SnakeChain.joint_limits`
(paper sign convention) but are NOT enforced by the simulation (they are reported:
``snake-pin info``, and ``joint_limit_violations`` in a run's summary). ``<dynamics>``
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
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .angles import wrap_angle
from .design import MAX_LINK_INERTIA, MAX_LINK_LENGTH, MAX_LINK_MASS, MAX_LINKS
from .errors import ChainError, InertiaError, URDFError
from .urdf import MAX_URDF_BYTES, read_urdf_text
from .urdf_chain import (
    AXIS_TOL,
    MAX_OFFSET,
    MAX_URDF_LINKS,
    UrdfChain,
    parse_urdf_text,
    wrap_in_plane,
)

_TANGENT_TOL = 1e-9  # [m] shortest in-plane offset that defines a link direction

__all__ = [
    "SnakeChain",
    "build_snake_chain",
    "parse_urdf_text",
    "read_urdf_text",
    "MAX_LINKS",
    "MAX_URDF_LINKS",
    "MAX_URDF_BYTES",
    "MAX_OFFSET",
]


@dataclass(frozen=True)
class SnakeChain:
    """The chain description of a planar snake: its Pinocchio model and the chain, ordered
    tail to head, that maps the paper's coordinates onto it.

    One name per concept: ``model`` is always a ``pin.Model``; a :class:`SnakeChain` is
    this description (``Snake.chain``, built by :func:`build_snake_chain`); a controller's
    ``model`` is its :class:`snake_pin.Snake`, its model of the robot. (``SnakeModel``
    and ``build_snake_model`` are deprecated names of this class and its builder.)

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
            NOT enforce them (``snake_control.metrics.joint_limit_violations`` measures
            a run against them).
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


def build_snake_chain(text: str | bytes, source: str = "<string>", head: str = "tip") -> SnakeChain:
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
        The :class:`SnakeChain`.

    Raises:
        URDFError: (or a subclass) if the URDF is not a planar snake, is out of
            the bounds of the module docstring, or Pinocchio's parser complains.
    """
    if head not in ("tip", "root"):
        raise URDFError(f"head must be 'tip' or 'root', got {head!r}", name="head")
    model, chain, chain_ids, loaded = _load_chain(text, source)
    n = len(chain_ids)
    # One kinematics pass along the chain, without a pin.Data: a Data costs O(N^3)
    # memory (see snake_pin.pin_data), and checking a URDF should not.
    placements, axes_world = _neutral_kinematics(model, chain_ids)
    bodies = [_body(model, chain, chain_ids, placements, k) for k in range(n)]
    head_is_root = head == "root"
    forward_sign = -1.0 if head_is_root else 1.0
    order = list(range(n - 1, -1, -1)) if head_is_root else list(range(n))  # link i -> chain k
    # Angles of the forward tangents in the world at the neutral configuration, and the
    # sign of chain joint k (k >= 1) axis along the world normal.
    gammas = np.array([_tangent_angle(placements[k].rotation @ (forward_sign * b.tangent))
                       for k, b in enumerate(bodies)])  # fmt: skip
    axis_signs = np.array([0.0] + [np.sign(axes_world[k] @ _NORMAL_WORLD) for k in range(1, n)])
    joints = _paper_joints(chain, chain_ids, order, axis_signs, gammas)
    cm_frame_ids = tuple(
        _add_cm_frame(model, chain.body_links[k], chain_ids[k], bodies[k], forward_sign)
        for k in order
    )
    masses_out = np.array([bodies[k].mass for k in order])
    lengths_out = np.array([bodies[k].length for k in order])
    for what, total, unit in (
        ("total mass", float(np.sum(masses_out)), "kg"),
        ("total length", float(np.sum(lengths_out)), "m"),
    ):
        if not (0.0 < total < math.inf):  # cannot fail within the per-link bounds
            raise URDFError(f"{source}: {what} {total!r} {unit} is not finite", name=source)
    return SnakeChain(
        model=model,
        urdf_text=loaded,
        link_names=tuple(chain.body_links[k] for k in order),
        joint_names=joints.names,
        link_joint_ids=tuple(chain_ids[k] for k in order),
        joint_ids=joints.ids,
        cm_frame_ids=cm_frame_ids,
        joint_sign=joints.signs,
        joint_offset=joints.offsets,
        head_path=joints.head_path,
        head_offset=float(gammas[order[-1]]),
        lengths=lengths_out,
        masses=masses_out,
        inertias=np.array([bodies[k].inertia for k in order]),
        head_is_root=head_is_root,
        joint_limits=joints.limits,
    )


_NORMAL_WORLD = np.array([0.0, 0.0, 1.0])


def _load_chain(text: str | bytes, source: str) -> tuple[pin.Model, UrdfChain, list[int], str]:
    """(pin.Model, UrdfChain, the Pinocchio joint id of each chain body, the text loaded):
    the checked URDF (wrapped if its plane is rotated) loaded with a planar root."""
    robot, chain = parse_urdf_text(text, source)
    axis0 = chain.axis_in_root[0]
    if abs(abs(axis0[2]) - 1.0) > AXIS_TOL:
        loaded = wrap_in_plane(robot, chain)
    else:
        loaded = ET.tostring(robot, encoding="unicode")
    model = _load_with_pinocchio(loaded, source)
    model.gravity = pin.Motion.Zero()
    chain_ids = [1] + [model.getJointId(name) for name in chain.joints]
    for k, jid in enumerate(chain_ids[1:], start=1):
        if jid >= model.njoints or model.parents[jid] != chain_ids[k - 1]:
            raise ChainError(
                f"{source}: unexpected joint tree in Pinocchio", name=chain.joints[k - 1]
            )
    return model, chain, chain_ids, loaded


class _Body(NamedTuple):
    """One chain body in its joint frame: unit tangent toward the tip, CM [m], plane
    normal, length [m], moment of inertia about the normal [kg m^2], mass [kg]."""

    tangent: np.ndarray
    cm: np.ndarray
    normal: np.ndarray
    length: float
    inertia: float
    mass: float


def _body(model, chain, chain_ids, placements, k: int) -> _Body:
    """Chain body k (root first), checked: defined direction, bounded length, inertia > 0."""
    n, link, jid = len(chain_ids), chain.body_links[k], chain_ids[k]
    normal = placements[k].rotation.T @ _NORMAL_WORLD
    inertia = model.inertias[jid]
    cm = np.array(inertia.lever)
    _check_body(link, float(inertia.mass), cm, np.asarray(inertia.inertia))
    if k < n - 1:  # toward the next joint, from the previous one (the root: its CM)
        toward_tip = np.array(model.jointPlacements[chain_ids[k + 1]].translation)
        u = toward_tip - (np.zeros(3) if k > 0 else cm)
    else:
        u = cm.copy()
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
    return _Body(u / norm, cm, normal, length, i_axis, float(inertia.mass))


def _tangent_angle(t_world: np.ndarray) -> float:
    return math.atan2(t_world[1], t_world[0])


class _PaperJoints(NamedTuple):
    """The paper's joints i = 1..N-1 (between links i and i+1) on the Pinocchio chain."""

    names: tuple[str, ...]
    ids: tuple[int, ...]
    signs: np.ndarray
    offsets: np.ndarray
    head_path: np.ndarray
    limits: np.ndarray


def _paper_joints(chain, chain_ids, order, axis_signs, gammas) -> _PaperJoints:
    """Names, ids, d_i, c_i, the head path a_j and the limits of q_i (paper's signs)."""
    n = len(chain_ids)
    names, ids, joint_chain, signs, offsets = [], [], [], [], []
    for i in range(n - 1):
        a, b = order[i], order[i + 1]  # chain indices of links i, i+1
        child = max(a, b)  # the chain joint carries the child body
        names.append(chain.joints[child - 1])
        ids.append(chain_ids[child])
        joint_chain.append(child)
        # Pinocchio angle rotates the child relative to the parent about +-normal:
        # theta_child - theta_parent = s_k * q_pin. q_i = theta_a - theta_b.
        s = axis_signs[child]
        signs.append(s if a == child else -s)
        offsets.append(float(wrap_angle(float(gammas[a] - gammas[b]))))
    head_chain = order[-1]
    # theta_head = phi + gamma_head + sum over chain joints 1..head_chain of s_k q_pin_k
    head_path = np.array(
        [axis_signs[joint_chain[i]] if joint_chain[i] <= head_chain else 0.0 for i in range(n - 1)]
    )
    # URDF limits of the Pinocchio angle -> limits of q_i = c_i + d_i * angle.
    limits = np.empty((n - 1, 2))
    for i in range(n - 1):
        lower, upper = chain.limits[joint_chain[i] - 1]
        if math.isinf(lower) and math.isinf(upper):
            limits[i] = (-math.inf, math.inf)
        else:
            ends = (offsets[i] + signs[i] * lower, offsets[i] + signs[i] * upper)
            limits[i] = (min(ends), max(ends))
    return _PaperJoints(tuple(names), tuple(ids), np.array(signs, dtype=float),
                        np.array(offsets), head_path, limits)  # fmt: skip


def _add_cm_frame(model, link: str, jid: int, body: _Body, forward_sign: float) -> int:
    """Add the OP_FRAME at a link's CM (x along the forward tangent, z along the plane
    normal) and return its id."""
    t = forward_sign * body.tangent
    rot = np.column_stack([t, np.cross(body.normal, t), body.normal])
    frame = pin.Frame(f"{link}_cm", jid, pin.SE3(rot, body.cm), pin.FrameType.OP_FRAME)
    return model.addFrame(frame)


_DEPRECATED = {"SnakeModel": "SnakeChain", "build_snake_model": "build_snake_chain"}


def __getattr__(name: str):
    """The deprecated names, with a DeprecationWarning naming the new one."""
    if name in _DEPRECATED:
        new = _DEPRECATED[name]
        warnings.warn(
            f"snake_pin.model.{name} is deprecated; use snake_pin.model.{new}",
            DeprecationWarning,
            stacklevel=2,
        )
        return globals()[new]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
