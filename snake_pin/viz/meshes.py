"""The snake's visual geometry, with every mesh path confined to folders the user chose.

A URDF names its meshes; the viewer reads those files and the HTML export
inlines their bytes into the page. So that neither a URDF nor a trajectory's
record can make either read a file elsewhere on the machine
(``package://robot/../../../home/me/.ssh/id``, ``/etc/...``, ``file:///...``),
every ``<mesh filename>`` of a visual is resolved here, in Python, with
``Path.resolve()`` (symbolic links and ``..`` followed) and must land inside an
allowed root. The roots come from the caller and from this package, never from
a file's contents:

* the URDF's folder, when the snake was loaded from that file
  (:meth:`Snake.from_urdf`, ``--urdf``): a snake rebuilt from a trajectory's
  record (:meth:`TrajectoryMeta.rebuild_plant`, whose ``source`` is the label
  ``"<recorded PATH>"``) or from text has none;
* the ``package_dirs`` given (``--package-dir``);
* the package's own folders: the shipped ``urdf/`` folder and
  example-robot-data's installed ``share/example-robot-data`` (for
  ``package://example-robot-data/...`` only).

How each form resolves:

* ``package://NAME/rest`` (and ``model://``): ``ROOT/NAME/rest`` for the
  first package root ROOT that holds it, inside the package folder ROOT/NAME
  (itself possibly a link to a package elsewhere). The package roots are the
  ``package_dirs`` given, else the URDF's folder and its two parents (never the
  filesystem root); then example-robot-data's install for its own package name.
* a relative path: in the URDF's folder, then in each of the ``package_dirs``
  given and the shipped ``urdf/`` folder, inside that folder.
* an absolute path or ``file://`` URI: inside one of those folders.
* a Collada texture: inside the folder that allowed its mesh or one of those.

Anything else is a :class:`~snake_pin.errors.MeshError` naming the path as
written and the folders searched; a file that does not exist and one that exists
outside the roots get the same message, so a refusal does not tell whether a
file is there. The URDF handed to Pinocchio then carries the checked absolute
paths, so Pinocchio's own search (``ROS_PACKAGE_PATH`` included) never picks
another file, and Collada texture images are checked the same way before
meshcat reads them.
"""

from __future__ import annotations

import importlib.util
import os
import xml.etree.ElementTree as ET
from pathlib import Path
from urllib.parse import unquote

import pinocchio as pin

from ..errors import MeshError

__all__ = ["resolve_mesh_path"]

_PACKAGE_SCHEMES = ("package", "model")
_HINT = "pass package_dirs=[...] with the folder(s) holding the meshes or the ROS packages"
_PARENTS = 2  # default package roots: the URDF's folder and this many parents
_ERD_PACKAGE = "example-robot-data"


def _urdf_dir(snake) -> Path | None:
    """The resolved folder of the URDF file the snake was loaded from, or None.

    None for a label (``"<string>"``, ``"<design NAME>"``, ``"<recorded PATH>"`` of a
    trajectory's record): only a file the caller loaded names a folder.
    """
    text = str(getattr(snake, "source", ""))
    source = Path(text)
    if text.startswith("<") or not (source.suffix and source.is_file()):
        return None
    return source.resolve().parent


def _default_package_dirs(snake) -> list[str]:
    """The URDF's folder and its two parents (never the filesystem root):
    ``package://NAME/...`` resolves when NAME sits in one of them (ROS layouts)."""
    d = _urdf_dir(snake)
    if d is None:
        return []
    return [str(p) for p in [d, *d.parents][: _PARENTS + 1] if p != Path(p.anchor)]


def _shipped_dirs() -> list[Path]:
    """The shipped ``urdf/`` folder (beside the ``snake_pin`` package), if present."""
    folder = Path(__file__).resolve().parents[2] / "urdf"
    return [folder] if (folder / "paper.urdf").is_file() else []


def _own_packages() -> dict[str, Path]:
    """``{"example-robot-data": its installed share folder}``, if example-robot-data is
    installed: found from the location of its Python package, not from ``sys.path``."""
    spec = importlib.util.find_spec("example_robot_data")
    if spec is None or spec.origin is None:
        return {}
    site = Path(spec.origin).resolve().parents[1]  # .../site-packages
    folder = (site / ".." / ".." / ".." / "share" / _ERD_PACKAGE).resolve()
    return {_ERD_PACKAGE: folder} if (folder / "robots").is_dir() else {}


def resolve_mesh_path(
    filename: str, urdf_dir: Path | None, package_roots=(), named_dirs=(), packages=None
) -> tuple[Path, Path]:
    """Resolve one URDF mesh filename to an existing file inside the allowed roots.

    Args:
        filename: The ``<mesh filename>`` as written in the URDF.
        urdf_dir: Folder of the URDF file the caller loaded, or None (no such folder).
        package_roots: Folders searched for ``package://NAME/...``, in order;
            the file must lie inside the package folder ``ROOT/NAME``.
        named_dirs: Folders the caller named (``package_dirs``): relative and
            absolute paths may also lie inside them.
        packages: ``{NAME: folder}``: ``package://NAME/...`` also resolves inside
            ``folder`` (after the package roots).

    Returns:
        ``(path, root)``: the resolved file and the folder that allowed it.

    Raises:
        MeshError: The path uses another URI scheme, or is not a file inside the
            roots: the same message whether it is missing or lies outside them.
    """
    base = ([] if urdf_dir is None else [urdf_dir.resolve()]) + [
        Path(p).resolve() for p in named_dirs
    ]

    def first(candidates):
        for resolved, root in candidates:
            if resolved.is_relative_to(root) and resolved.is_file():
                return resolved, root
        return None

    scheme, sep, rest = filename.partition("://")
    if not sep:
        path = Path(filename)
        if path.is_absolute():
            hit = first([(path.resolve(), r) for r in base])
        else:
            hit = first([((r / path).resolve(), r) for r in base])
        where = base
    elif scheme in _PACKAGE_SCHEMES:
        name, _, inner = rest.partition("/")
        if name in ("", ".", "..") or "\\" in name:
            raise MeshError(
                f"mesh path {filename!r} does not name a package (package://NAME/...)",
                name=filename,
            )
        pkg = [(Path(p).resolve() / name) for p in package_roots]
        pkg += [Path(f).resolve() for n, f in (packages or {}).items() if n == name]
        hit = first([((r / inner).resolve(), r.resolve()) for r in pkg])
        where = pkg
    elif scheme == "file":
        path = Path(unquote(rest))
        if not path.is_absolute() and urdf_dir is not None:
            path = urdf_dir / path
        hit = first([(path.resolve(), r) for r in base])
        where = base
    else:
        raise MeshError(
            f"mesh path {filename!r}: URI scheme {scheme!r} is not supported "
            "(use package://, file:// or a path)",
            name=filename,
        )
    if hit is not None:
        return hit
    problem = (
        f"cannot find mesh {filename!r} as a file inside the allowed folders "
        f"{[str(r) for r in where] or 'none'}"
    )
    raise MeshError(f"{problem} ({_HINT} it refers to)", name=filename, problem=problem,
                    needs="package_dirs")  # fmt: skip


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
                written = os.path.normpath(dae.parent / image)  # not resolved: no link shown
                raise MeshError(
                    f"texture {element.text.strip()!r} of mesh {dae} ({written}) is outside "
                    f"the allowed folders {[str(r) for r in roots]}",
                    name=element.text.strip(),
                )


def _unsearched(snake) -> str:
    """Why the folder of a recorded URDF is not searched (empty for other snakes)."""
    if not str(getattr(snake, "source", "")).startswith("<recorded "):
        return ""
    return (
        "; the folder a trajectory's record names is never searched: load that URDF "
        "yourself (Snake.from_urdf, or show --urdf PATH) or name the folders of its meshes"
    )


def _confined_urdf(snake, package_dirs) -> tuple[str, list[Path]]:
    """The snake's URDF text with every visual mesh path checked and made absolute.

    Returns:
        ``(urdf_text, roots)``: the rewritten URDF and every allowed root.
    """
    text = snake.chain.urdf_text
    urdf_dir = _urdf_dir(snake)
    named: list[str] = []
    if package_dirs is None:
        pkg = _default_package_dirs(snake)
    else:
        given = [package_dirs] if isinstance(package_dirs, (str, os.PathLike)) else package_dirs
        pkg = named = [str(p) for p in given]
    dirs = [*named, *(str(d) for d in _shipped_dirs())]  # relative and absolute paths
    own = _own_packages()
    base = ([] if urdf_dir is None else [urdf_dir]) + [Path(p).resolve() for p in dirs]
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
                    path, allowed = resolve_mesh_path(filename, urdf_dir, pkg, dirs, own)
                except MeshError as exc:
                    where = f"link {link.get('name')!r} of {snake.source}: "
                    note = _unsearched(snake)
                    raise MeshError(f"{where}{exc}{note}", name=exc.name,
                                    problem=f"{where}{exc.problem}{note}",
                                    needs=exc.needs) from None  # fmt: skip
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
        problem = (
            f"cannot load the visual geometry of {snake.source}: {exc} "
            f"(searched package_dirs={[str(r) for r in roots] or 'none'})"
        )
        raise MeshError(f"{problem[:-1]}; {_HINT} they refer to)", name=str(exc),
                        problem=problem, needs="package_dirs") from None  # fmt: skip
    for g in model.geometryObjects:  # what Pinocchio resolved is what was checked
        if g.meshPath and Path(g.meshPath).is_absolute():
            if not any(Path(g.meshPath).resolve().is_relative_to(r) for r in roots):
                raise MeshError(
                    f"mesh {g.meshPath} of {snake.source} is outside the URDF's folder and "
                    "package roots",
                    name=g.meshPath,
                )
    return model
