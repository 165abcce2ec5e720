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
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .design import SnakeDesign
from .errors import FrictionError, URDFError

__all__ = [
    "FRICTION_TAG",
    "design_to_urdf",
    "urdf_string",
    "write_urdf",
    "read_friction",
    "link_name",
    "joint_name",
]

#: Name of the custom URDF element that carries a link's viscous friction.
FRICTION_TAG = "viscous_friction"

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


def design_to_urdf(design: SnakeDesign):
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
    links, joints = [], []
    width = design.link_width
    for i in range(1, n + 1):
        length = design.link_length[i - 1]
        inertia = design.link_inertia[i - 1]
        rgba = _HEAD_RGBA if i == n else _BODY_RGBA
        material = yourdfpy.Material(
            name="head" if i == n else "body", color=yourdfpy.Color(rgba=np.array(rgba))
        )
        if design.visual == "box":
            shapes = [
                (
                    yourdfpy.Geometry(box=yourdfpy.Box(size=np.array([length, width, width]))),
                    _origin(length / 2),
                ),
            ]
        else:
            # URDF has no capsule primitive: a cylinder along x with a sphere at each
            # end, the whole exactly one link long.
            radius = min(width, length) / 2
            along_x = _origin(length / 2)
            along_x[:3, :3] = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
            body = max(length - 2 * radius, 1e-6)
            shapes = [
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
        visuals = [
            yourdfpy.Visual(
                name=f"{link_name(i)}_visual" + (f"_{k}" if k else ""),
                origin=origin,
                geometry=geometry,
                material=material,
            )
            for k, (geometry, origin) in enumerate(shapes)
        ]
        links.append(
            yourdfpy.Link(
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
        )
    for i in range(1, n):
        joints.append(
            yourdfpy.Joint(
                name=joint_name(i),
                type="continuous",
                parent=link_name(i),
                child=link_name(i + 1),
                origin=_origin(design.link_length[i - 1]),
                axis=np.array([0.0, 0.0, 1.0]),
            )
        )
    robot = yourdfpy.Robot(name=design.name, links=links, joints=joints)
    urdf = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)
    if not urdf.validate():
        raise URDFError(f"generated URDF of {design.name!r} failed validation: {urdf.errors}")
    return urdf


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


def write_urdf(design: SnakeDesign, path: str | os.PathLike) -> Path:
    """Write the URDF of a design (with friction) to ``path`` and return the path."""
    path = Path(path)
    path.write_text(urdf_string(design), encoding="utf-8")
    return path


def read_friction(source: str | os.PathLike | ET.Element) -> dict[str, tuple[float, float]]:
    """Read the ``<viscous_friction>`` elements of a URDF.

    Args:
        source: Path of a URDF file, or its parsed ``<robot>`` element.

    Returns:
        ``{link_name: (c_t, c_n)}`` in [N s/m]; empty when the URDF has none.

    Raises:
        FrictionError: If an element lacks an attribute, or a value is not a
            finite number >= 0, or a link appears twice.
        URDFError: If the file cannot be parsed.
    """
    if isinstance(source, ET.Element):
        robot = source
    else:
        try:
            robot = ET.parse(source).getroot()
        except (OSError, ET.ParseError) as exc:
            raise URDFError(f"cannot read URDF {source}: {exc}", name=str(source)) from None
    out: dict[str, tuple[float, float]] = {}
    for el in robot.findall(FRICTION_TAG):
        link = el.get("link")
        if link is None:
            raise FrictionError(f"<{FRICTION_TAG}> element without a 'link' attribute")
        if link in out:
            raise FrictionError(f"<{FRICTION_TAG}> given twice for link {link!r}")
        values = []
        for key in ("c_t", "c_n"):
            raw = el.get(key)
            try:
                value = float(raw)
            except (TypeError, ValueError):
                raise FrictionError(
                    f"<{FRICTION_TAG} link={link!r}>: {key}={raw!r} is not a number"
                ) from None
            if not np.isfinite(value) or value < 0:
                raise FrictionError(f"<{FRICTION_TAG} link={link!r}>: {key}={value} must be >= 0")
            values.append(value)
        out[link] = (values[0], values[1])
    return out
