"""The snake's visual geometry, with every mesh path confined to the URDF's own folders.

A URDF names its meshes; the viewer reads those files and the HTML export
inlines their bytes into the page. So that a URDF cannot make either read a
file elsewhere on the machine (``package://robot/../../../home/me/.ssh/id``,
``/etc/...``, ``file:///...``), every ``<mesh filename>`` of a visual is
resolved here, in Python, with ``Path.resolve()`` (symbolic links and ``..``
followed) and must land inside an allowed root:

* ``package://NAME/rest`` (and ``model://``): ``ROOT/NAME/rest`` for the
  first package root ROOT that holds it, inside the package folder ROOT/NAME
  (itself possibly a link to a package elsewhere). The package roots are the
  ``package_dirs`` given, else the URDF's folder and its ancestors up to 5
  levels (never the filesystem root).
* a relative path: in the URDF's folder, then in each of the ``package_dirs``
  given, inside that folder.
* an absolute path or ``file://`` URI: inside the URDF's folder or one of the
  ``package_dirs`` given.
* a Collada texture: inside the folder that allowed its mesh, the URDF's
  folder or the ``package_dirs`` given.

Anything else is a :class:`~snake_pin.errors.MeshError` naming the path. The
URDF handed to Pinocchio then carries the checked absolute paths, so
Pinocchio's own search (``ROS_PACKAGE_PATH`` included) never picks another
file, and Collada texture images are checked the same way before meshcat
reads them.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path
from urllib.parse import unquote

import pinocchio as pin

from ..errors import MeshError

__all__ = ["resolve_mesh_path"]

_PACKAGE_SCHEMES = ("package", "model")
_HINT = "pass package_dirs=[...] with the folder(s) holding the meshes or the ROS packages"


def _urdf_dir(snake) -> Path | None:
    """The resolved folder of the snake's URDF file, or None if not loaded from a file."""
    source = Path(str(getattr(snake, "source", "")))
    if source.suffix and source.is_file():
        return source.resolve().parent
    return None


def _default_package_dirs(snake) -> list[str]:
    """The URDF's folder and its ancestors (up to 5 levels, never the filesystem root):
    ``package://NAME/...`` resolves when NAME sits in one of them (ROS and
    example-robot-data layouts)."""
    d = _urdf_dir(snake)
    if d is None:
        return []
    return [str(p) for p in [d, *d.parents][:6] if p != Path(p.anchor)]


def resolve_mesh_path(
    filename: str, urdf_dir: Path | None, package_roots=(), named_dirs=()
) -> tuple[Path, Path]:
    """Resolve one URDF mesh filename to an existing file inside the allowed roots.

    Args:
        filename: The ``<mesh filename>`` as written in the URDF.
        urdf_dir: Folder of the URDF file, or None for a URDF not read from a file.
        package_roots: Folders searched for ``package://NAME/...``, in order;
            the file must lie inside the package folder ``ROOT/NAME``.
        named_dirs: Folders the caller named (``package_dirs``): relative and
            absolute paths may also lie inside them.

    Returns:
        ``(path, root)``: the resolved file and the folder that allowed it.

    Raises:
        MeshError: The path leaves its roots, uses another URI scheme, or no
            root holds it.
    """
    base = ([] if urdf_dir is None else [urdf_dir.resolve()]) + [
        Path(p).resolve() for p in named_dirs
    ]
    outside: list[Path] = []

    def first(candidates):
        for resolved, allowed in candidates:
            root = next((r for r in allowed if resolved.is_relative_to(r)), None)
            if root is None:
                outside.append(resolved)
            elif resolved.is_file():
                return resolved, root
        return None

    scheme, sep, rest = filename.partition("://")
    name = ""
    if not sep:
        path = Path(filename)
        if path.is_absolute():
            hit = first([(path.resolve(), base)])
        else:
            hit = first([((r / path).resolve(), [r]) for r in base])
        where = base
    elif scheme in _PACKAGE_SCHEMES:
        name, _, inner = rest.partition("/")
        if name in ("", ".", "..") or "\\" in name:
            raise MeshError(
                f"mesh path {filename!r} does not name a package (package://NAME/...)",
                name=filename,
            )
        pkg = [Path(p).resolve() for p in package_roots]
        hit = first([((r / name / inner).resolve(), [(r / name).resolve()]) for r in pkg])
        where = pkg
    elif scheme == "file":
        path = Path(unquote(rest))
        if not path.is_absolute() and urdf_dir is not None:
            path = urdf_dir / path
        hit = first([(path.resolve(), base)])
        where = base
    else:
        raise MeshError(
            f"mesh path {filename!r}: URI scheme {scheme!r} is not supported "
            "(use package://, file:// or a path)",
            name=filename,
        )
    if hit is not None:
        return hit
    if outside:
        inside = (
            f"its package folder {name!r} in the package roots"
            if scheme in _PACKAGE_SCHEMES
            else "the URDF's folder and package_dirs"
        )
        raise MeshError(
            f"mesh path {filename!r} resolves to {outside[0]}, outside {inside} "
            f"{[str(r) for r in where] or 'none'}; meshes must live under them",
            name=filename,
        )
    raise MeshError(
        f"cannot find mesh {filename!r} (searched {[str(r) for r in where] or 'no folder'}; "
        f"{_HINT} it refers to)",
        name=filename,
    )


def _check_dae_textures(dae: Path, roots) -> None:
    """Texture images of a Collada file, which meshcat inlines, must lie inside ``roots``."""
    if dae.suffix.lower() != ".dae":
        return
    try:
        tree = ET.parse(dae)
    except (ET.ParseError, OSError):
        return  # meshcat reports an unreadable mesh itself
    for element in tree.iter():
        if element.tag.endswith("init_from") and element.text:
            image = Path(unquote(element.text.strip().removeprefix("file://")))
            resolved = (dae.parent / image).resolve()
            if not any(resolved.is_relative_to(r) for r in roots):
                raise MeshError(
                    f"texture {element.text.strip()!r} of mesh {dae} resolves to {resolved}, "
                    "outside the URDF's folder and package roots",
                    name=element.text.strip(),
                )


def _confined_urdf(snake, package_dirs) -> tuple[str, list[Path]]:
    """The snake's URDF text with every visual mesh path checked and made absolute.

    Returns:
        ``(urdf_text, roots)``: the rewritten URDF and every allowed root.
    """
    text = snake.snake_model.urdf_text
    urdf_dir = _urdf_dir(snake)
    named: list[str] = []
    if package_dirs is None:
        pkg = _default_package_dirs(snake)
    else:
        given = [package_dirs] if isinstance(package_dirs, (str, os.PathLike)) else package_dirs
        pkg = named = [str(p) for p in given]
    base = ([] if urdf_dir is None else [urdf_dir]) + [Path(p).resolve() for p in named]
    roots = list(base)
    root = ET.fromstring(text)
    changed = False
    for link in root.iter("link"):
        for visual in link.iter("visual"):
            for mesh in visual.iter("mesh"):
                filename = mesh.get("filename")
                if filename is None:
                    continue
                try:
                    path, allowed = resolve_mesh_path(filename, urdf_dir, pkg, named)
                except MeshError as exc:
                    raise MeshError(
                        f"link {link.get('name')!r} of {snake.source}: {exc}", name=exc.name
                    ) from None
                _check_dae_textures(path, [allowed, *base])
                if allowed not in roots:
                    roots.append(allowed)
                mesh.set("filename", str(path))
                changed = True
    return (ET.tostring(root, encoding="unicode") if changed else text), roots


def _visual_model(snake, package_dirs) -> pin.GeometryModel:
    """The visual GeometryModel of the snake's URDF, every mesh inside the allowed roots.

    Raises:
        MeshError: A mesh is missing, unreadable or outside the URDF's folder
            and package roots.
    """
    text, roots = _confined_urdf(snake, package_dirs)
    try:
        model = pin.buildGeomFromUrdfString(
            snake.model, text, pin.GeometryType.VISUAL, package_dirs=[]
        )
    except (ValueError, RuntimeError, OSError) as exc:
        raise MeshError(
            f"cannot load the visual geometry of {snake.source}: {exc} "
            f"(searched package_dirs={[str(r) for r in roots] or 'none'}; {_HINT} they refer to)",
            name=str(exc),
        ) from None
    for g in model.geometryObjects:  # what Pinocchio resolved is what was checked
        if g.meshPath and Path(g.meshPath).is_absolute():
            if not any(Path(g.meshPath).resolve().is_relative_to(r) for r in roots):
                raise MeshError(
                    f"mesh {g.meshPath} of {snake.source} is outside the URDF's folder and "
                    "package roots",
                    name=g.meshPath,
                )
    return model
