"""The snake's visual geometry: loading the URDF's visual model for display."""

from __future__ import annotations

import os
from pathlib import Path

import pinocchio as pin

from ..errors import MeshError

__all__: list[str] = []


def _default_package_dirs(snake) -> list[str]:
    """The URDF's folder and its ancestors (up to 5 levels): ``package://NAME/...``
    resolves when NAME sits in one of them (ROS and example-robot-data layouts)."""
    source = Path(str(getattr(snake, "source", "")))
    if source.suffix and source.is_file():
        d = source.resolve().parent
        return [str(p) for p in [d, *d.parents][:6]]
    return []


def _visual_model(snake, package_dirs) -> pin.GeometryModel:
    """The visual GeometryModel of the snake's URDF (raises MeshError on a missing mesh)."""
    if package_dirs is None:
        dirs = _default_package_dirs(snake)
    elif isinstance(package_dirs, (str, os.PathLike)):
        dirs = [str(package_dirs)]
    else:
        dirs = [str(p) for p in package_dirs]
    try:
        return pin.buildGeomFromUrdfString(
            snake.model, snake.snake_model.urdf_text, pin.GeometryType.VISUAL, package_dirs=dirs
        )
    except (ValueError, RuntimeError, OSError) as exc:
        raise MeshError(
            f"cannot load the visual geometry of {snake.source}: {exc} "
            f"(searched package_dirs={dirs or 'none'}; pass package_dirs=[...] with the "
            "folder(s) holding the meshes or the ROS packages they refer to)",
            name=str(exc),
        ) from None
