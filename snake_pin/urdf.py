"""Parametric URDF of a planar snake, and viscous friction carried in the URDF.

The generated URDF is a serial chain ``link_1`` (tail, the URDF root) ...
``link_N`` (head) with revolute joints ``joint_1`` ... ``joint_{N-1}`` about
+z. Each link frame sits at the link's tail end with its x-axis along the
link; the CM is at x = l (half the link length). Joint i sits at the head end
of link i.

Friction is not part of standard URDF. snake_pin writes one extra element per
link under ``<robot>``::

    <viscous_friction link="link_1" c_t="1.0" c_n="10.0"/>

(c_t, c_n in [N s/m]). URDF parsers, Pinocchio's included, skip unknown
elements, so the file stays a valid URDF for every other tool;
:func:`read_friction` reads the elements back.

Reading a URDF safely: :func:`read_urdf_text` reads a file (a regular file of at
most ``MAX_URDF_BYTES``, UTF-8) and :func:`parse_urdf_xml` parses the text with
the limits below; both raise :class:`~snake_pin.errors.URDFError` on hostile or
broken input, never an OSError, a UnicodeDecodeError or a MemoryError. A DOCTYPE
(hence any entity declaration) is refused: a URDF needs none, and ElementTree
would expand entities that Pinocchio's parser (urdfdom) does not, so the checks
and the loaded model would see different documents.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

import numpy as np
from numpy.typing import ArrayLike

from .design import MAX_FRICTION, SnakeDesign
from .environments import ViscousGround
from .errors import ForceModelError, FrictionError, URDFError
from .inputs import decode_utf8, read_bounded_text
from .io import atomic_write_text
from .urdf_text import (
    MAX_URDF_ATTRIBUTES,
    MAX_URDF_ATTRIBUTES_PER_TAG,
    MAX_URDF_NAMES,
    MAX_URDF_STRING_CHARS,
    BoundedTreeBuilder,
    urdf_number,
)

if TYPE_CHECKING:
    import yourdfpy

__all__ = [
    "MAX_URDF_BYTES",
    "MAX_URDF_TAGS",
    "MAX_URDF_DEPTH",
    "MAX_URDF_ATTRIBUTES_PER_TAG",
    "MAX_URDF_ATTRIBUTES",
    "MAX_URDF_STRING_CHARS",
    "MAX_URDF_NAMES",
    "read_urdf_text",
    "parse_urdf_xml",
    "FRICTION_TAG",
    "design_to_urdf",
    "urdf_string",
    "write_urdf",
    "read_friction",
    "viscous_ground_of_urdf",
    "link_name",
    "joint_name",
]

#: Name of the custom URDF element that carries a link's viscous friction.
FRICTION_TAG = "viscous_friction"

#: Largest URDF accepted: 10 MB (bytes of a file, characters of a text).
MAX_URDF_BYTES = 10_000_000
#: Most markup in a URDF: '<' characters, i.e. tags, comments and instructions
#: (bounds the element tree's memory; a 1000-link snake needs about 20,000).
MAX_URDF_TAGS = 200_000
#: Deepest element nesting in a URDF (robot/link/visual/geometry/mesh is 5).
MAX_URDF_DEPTH = 32


def _urdf_error(message: str, source: str) -> URDFError:
    return URDFError(message, name=source)


def _decode(data: bytes, source: str) -> str:
    return decode_utf8(data, source, "URDF", _urdf_error)


def read_urdf_text(path: str | os.PathLike[str]) -> str:
    """Read a URDF file as text, refusing anything that is not a sane URDF file.

    The file is checked before it is read: it must be a regular file (not a
    directory, a FIFO, ``/dev/zero`` or another device) of at most
    ``MAX_URDF_BYTES`` (10 MB). It is read with at most that many bytes and
    decoded as UTF-8 (a leading byte-order mark is dropped); the reader is
    :func:`snake_pin.inputs.read_bounded_text`, shared with the sweep files.

    Args:
        path: The URDF file (symbolic links are followed).

    Returns:
        The document as a string.

    Raises:
        URDFError: The file is missing or unreadable, not a regular file, larger
            than ``MAX_URDF_BYTES``, or not UTF-8; ``name`` is the path.
    """
    return read_bounded_text(path, MAX_URDF_BYTES, "URDF", _urdf_error)


class _DoctypeFound(Exception):
    pass


class _NoDoctypeBuilder(BoundedTreeBuilder):
    """The bounded builder, which also stops the parse at a DOCTYPE, before its entities."""

    def doctype(self, name: str, pubid: str | None, system: str | None) -> NoReturn:
        raise _DoctypeFound(name)


def parse_urdf_xml(text: str | bytes, source: str = "<string>") -> ET.Element:
    """Parse URDF text into its root element, within bounded time and memory.

    Refused (``URDFError``, ``name`` = ``source``): bytes that are not UTF-8, more
    than ``MAX_URDF_BYTES`` characters, more than ``MAX_URDF_TAGS`` tags, nesting
    deeper than ``MAX_URDF_DEPTH``, more than ``MAX_URDF_ATTRIBUTES_PER_TAG``
    attributes on an element or ``MAX_URDF_ATTRIBUTES`` in all, a name, attribute
    value or text node longer than ``MAX_URDF_STRING_CHARS``, more than
    ``MAX_URDF_NAMES`` distinct names (see :mod:`snake_pin.urdf_text`), a DOCTYPE or
    entity declaration, and anything that is not well-formed XML.

    Args:
        text: The document (bytes are decoded as UTF-8).
        source: Where it came from, for error messages.

    Returns:
        The root element (not checked to be ``<robot>``).
    """
    if isinstance(text, (bytes, bytearray)):
        if len(text) > MAX_URDF_BYTES:
            raise URDFError(
                f"{source}: the URDF is {len(text)} bytes, above the limit of "
                f"{MAX_URDF_BYTES} bytes",
                name=source,
            )
        text = _decode(bytes(text), source)
    if not isinstance(text, str):
        raise URDFError(
            f"{source}: expected the URDF as a string, got {type(text).__name__}", name=source
        )
    if len(text) > MAX_URDF_BYTES:
        raise URDFError(
            f"{source}: the URDF is {len(text)} characters, above the limit of {MAX_URDF_BYTES}",
            name=source,
        )
    n_tags = text.count("<")
    if n_tags > MAX_URDF_TAGS:
        raise URDFError(
            f"{source}: the URDF has {n_tags} tags ('<'), above the limit of {MAX_URDF_TAGS}",
            name=source,
        )
    parser = ET.XMLParser(target=_NoDoctypeBuilder(source))
    try:
        parser.feed(text)
        root = parser.close()
    except _DoctypeFound as exc:
        raise URDFError(
            f"{source}: the URDF has a DOCTYPE ({exc}); DOCTYPE and entity declarations are "
            "not accepted (a URDF needs none, and Pinocchio's parser would not read the "
            "entities as the checks do)",
            name=source,
        ) from None
    except ET.ParseError as exc:
        raise URDFError(f"{source}: not valid XML: {exc}", name=source) from None
    except UnicodeError as exc:  # e.g. a lone surrogate in a str
        # A plain UnicodeError (not a decode/encode error) has no .reason.
        reason = getattr(exc, "reason", exc)
        raise URDFError(f"{source}: not valid text: {reason}", name=source) from None
    stack = [(root, 1)]
    while stack:
        el, depth = stack.pop()
        if depth > MAX_URDF_DEPTH:
            raise URDFError(
                f"{source}: element <{el.tag}> is nested {depth} deep, above the limit of "
                f"{MAX_URDF_DEPTH}",
                name=source,
            )
        stack.extend((child, depth + 1) for child in el)
    return root


_BODY_RGBA = (0.15, 0.55, 0.25, 1.0)  # green body links
_HEAD_RGBA = (0.85, 0.35, 0.10, 1.0)  # orange head


def link_name(i: int) -> str:
    """Name of link ``i`` (1-based, tail first) in a generated URDF."""
    return f"link_{i}"


def joint_name(i: int) -> str:
    """Name of joint ``i`` (1-based, between link i and link i+1) in a generated URDF."""
    return f"joint_{i}"


def _origin(x: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[0, 3] = x
    return T


def design_to_urdf(design: SnakeDesign) -> yourdfpy.URDF:
    """Build the URDF of a design as a yourdfpy object (friction not included).

    Args:
        design: The snake design.

    Returns:
        A validated :class:`yourdfpy.URDF` (no scene graph, no meshes).

    Raises:
        URDFError: If yourdfpy's validation rejects the generated robot.
    """
    import yourdfpy  # imported here: it pulls in trimesh, slow to import (~1.5 s)

    n = design.n_links
    links = [_link(yourdfpy, design, i) for i in range(1, n + 1)]
    joints = [
        yourdfpy.Joint(
            name=joint_name(i),
            type="continuous",
            parent=link_name(i),
            child=link_name(i + 1),
            origin=_origin(design.link_length[i - 1]),
            axis=np.array([0.0, 0.0, 1.0]),
        )
        for i in range(1, n)
    ]
    robot = yourdfpy.Robot(name=design.name, links=links, joints=joints)
    urdf = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)
    if not urdf.validate():
        raise URDFError(f"generated URDF of {design.name!r} failed validation: {urdf.errors}")
    return urdf


def _link(yourdfpy, design: SnakeDesign, i: int):
    """Link ``i`` (1-based, tail first) of a design's URDF: its inertial at the link's
    middle (link frame, x along the link) and its visuals."""
    length = design.link_length[i - 1]
    inertia = design.link_inertia[i - 1]
    rgba = _HEAD_RGBA if i == design.n_links else _BODY_RGBA
    material = yourdfpy.Material(
        name="head" if i == design.n_links else "body", color=yourdfpy.Color(rgba=np.array(rgba))
    )
    visuals = [
        yourdfpy.Visual(
            name=f"{link_name(i)}_visual" + (f"_{k}" if k else ""),
            origin=origin,
            geometry=geometry,
            material=material,
        )
        for k, (geometry, origin) in enumerate(_shapes(yourdfpy, design, length))
    ]
    return yourdfpy.Link(
        name=link_name(i),
        inertial=yourdfpy.Inertial(
            origin=_origin(length / 2),
            mass=design.link_mass[i - 1],
            # Only izz acts in planar motion; the out-of-plane terms are set
            # to the same value so the tensor is physically consistent.
            inertia=np.diag([inertia, inertia, inertia]),
        ),
        visuals=visuals,
    )


def _shapes(yourdfpy, design: SnakeDesign, length: float) -> list:
    """The (geometry, origin) pairs of a link ``length`` [m] long, in its frame: a box, or a
    capsule drawn as a cylinder along x with a sphere at each end."""
    width = design.link_width
    if design.visual == "box":
        return [
            (
                yourdfpy.Geometry(box=yourdfpy.Box(size=np.array([length, width, width]))),
                _origin(length / 2),
            ),
        ]
    # URDF has no capsule primitive: a cylinder along x with a sphere at each
    # end, the whole exactly one link long.
    radius = min(width, length) / 2
    along_x = _origin(length / 2)
    along_x[:3, :3] = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    body = max(length - 2 * radius, 1e-6)
    return [
        (
            yourdfpy.Geometry(cylinder=yourdfpy.Cylinder(radius=radius, length=body)),
            along_x,
        ),
        (yourdfpy.Geometry(sphere=yourdfpy.Sphere(radius=radius)), _origin(radius)),
        (
            yourdfpy.Geometry(sphere=yourdfpy.Sphere(radius=radius)),
            _origin(length - radius),
        ),
    ]


def urdf_string(design: SnakeDesign) -> str:
    """The URDF of a design as XML text, with its friction elements.

    Args:
        design: The snake design.

    Returns:
        The URDF document, deterministic for a given design.
    """
    robot = ET.fromstring(design_to_urdf(design).write_xml_string())
    for i in range(1, design.n_links + 1):
        ET.SubElement(
            robot,
            FRICTION_TAG,
            attrib={
                "link": link_name(i),
                "c_t": repr(design.c_t[i - 1]),
                "c_n": repr(design.c_n[i - 1]),
            },
        )
    ET.indent(robot)
    return (
        '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
    )


def write_urdf(design: SnakeDesign, path: str | os.PathLike[str]) -> Path:
    """Write the URDF of a design (with friction) to ``path`` and return the path."""
    path = Path(path)
    atomic_write_text(path, urdf_string(design))
    return path


def read_friction(source: str | os.PathLike[str] | ET.Element) -> dict[str, tuple[float, float]]:
    """Read the ``<viscous_friction>`` elements of a URDF.

    Args:
        source: Path of a URDF file, or its parsed ``<robot>`` element.

    Returns:
        ``{link_name: (c_t, c_n)}`` in [N s/m]; empty when the URDF has none.

    Raises:
        FrictionError: If an element lacks an attribute, or a value is not a decimal
            number as urdfdom reads one (:func:`snake_pin.urdf_text.urdf_number`: no
            ``inf``, ``nan``, hex or ``1_0``) in [0, MAX_FRICTION] (1e9 N s/m), or a link
            appears twice.
        URDFError: If the file cannot be read or parsed (see :func:`read_urdf_text`
            and :func:`parse_urdf_xml`).
    """
    if isinstance(source, ET.Element):
        robot = source
    else:
        robot = parse_urdf_xml(read_urdf_text(source), str(source))
    out: dict[str, tuple[float, float]] = {}
    for el in robot.findall(FRICTION_TAG):
        link = el.get("link")
        if link is None:
            raise FrictionError(f"<{FRICTION_TAG}> element without a 'link' attribute")
        if link in out:
            raise FrictionError(f"<{FRICTION_TAG}> given twice for link {link!r}")
        values = []
        for key in ("c_t", "c_n"):
            what = f"<{FRICTION_TAG} link={link!r}> {key}"
            value = urdf_number(el.get(key), what, link, FrictionError)
            if not (0 <= value <= MAX_FRICTION):
                raise FrictionError(
                    f"<{FRICTION_TAG} link={link!r}>: {key}={value} must be in "
                    f"[0, {MAX_FRICTION:g}] N s/m"
                )
            values.append(value)
        out[link] = (values[0], values[1])
    return out


def viscous_ground_of_urdf(
    text: str,
    link_names: Sequence[str],
    masses: np.ndarray,
    source: str = "<string>",
    c_t: ArrayLike | None = None,
    c_n: ArrayLike | None = None,
) -> ViscousGround:
    """The viscous ground of a URDF's links: c_t, c_n [N s/m] as given, else (each one
    not given) from its ``<viscous_friction>`` elements.

    Args:
        text: The URDF document.
        link_names: Its snake's links, tail (1) to head (N).
        masses: Their masses [kg], tail to head.
        source: Where the URDF came from, for messages.
        c_t, c_n: Tangential and normal coefficients [N s/m] (a scalar or one per link),
            or None to read them.

    Raises:
        FrictionError: A coefficient is neither given nor in the URDF, or is invalid.
    """
    if c_t is None or c_n is None:
        stored = read_friction(parse_urdf_xml(text, source=source))
        missing = [name for name in link_names if name not in stored]
        if missing:
            problem = f"{source}: no <viscous_friction> for link(s) {', '.join(missing)}"
            raise FrictionError(
                f"{problem}; pass c_t=... and c_n=... [N s/m] (0 for frictionless)",
                problem=problem, needs=("c_t", "c_n"),
            )  # fmt: skip
        if c_t is None:
            c_t = [stored[name][0] for name in link_names]
        if c_n is None:
            c_n = [stored[name][1] for name in link_names]
    try:
        env = ViscousGround(c_t=_as_field(c_t), c_n=_as_field(c_n))
        env.tables(len(link_names), masses)  # the length check
    except ForceModelError as exc:
        raise FrictionError(f"{exc} (links, tail first: {', '.join(link_names)})") from None
    return env


def _as_field(value):
    arr = np.asarray(value, dtype=float) if not isinstance(value, (int, float)) else value
    return arr if isinstance(arr, (int, float)) or arr.ndim == 0 else tuple(arr.tolist())
