"""Shipped snake designs, loadable by name like ``example_robot_data.load``.

The repository's ``urdf/`` folder holds the URDF generated from each design
(``urdf/<name>.urdf``); a test checks they match the generator. ``erd:NAME``
names a URDF of example-robot-data (e.g. ``erd:double_pendulum``).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from .design import PAPER_DESIGN, SnakeDesign
from .errors import DesignError, DesignNotFoundError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from .dynamics import Snake

__all__ = ["ERD_PREFIX", "SHIPPED_DESIGNS", "erd_names", "erd_urdf_path", "get_design", "load"]

#: Prefix of the names of example-robot-data URDFs: ``erd:double_pendulum``.
ERD_PREFIX = "erd:"

#: The shipped designs by name.
SHIPPED_DESIGNS: dict[str, SnakeDesign] = {
    # Section VI of the paper: N = 4, 2l = 0.14 m, m = 0.3 kg, J = 0.0016 kg m^2.
    "paper": PAPER_DESIGN,
    # A uniform 10-link snake with the paper's links.
    "uniform10": SnakeDesign(
        n_links=10,
        link_length=0.14,  # [m]
        link_mass=0.3,  # [kg]
        link_inertia=0.0016,  # [kg m^2]
        c_t=1.0,  # [N s/m]
        c_n=10.0,  # [N s/m]
        name="uniform10",
    ),
    # A tapered 6-link snake with a heavier head module (tail first).
    "tapered6": SnakeDesign(
        n_links=6,
        link_length=(0.10, 0.12, 0.14, 0.14, 0.14, 0.16),  # [m]
        link_mass=(0.15, 0.2, 0.3, 0.3, 0.3, 0.45),  # [kg]
        link_inertia=(0.0006, 0.0009, 0.0016, 0.0016, 0.0016, 0.0025),  # [kg m^2]
        c_t=(0.6, 0.8, 1.0, 1.0, 1.0, 1.2),  # [N s/m]
        c_n=(6.0, 8.0, 10.0, 10.0, 10.0, 12.0),  # [N s/m]
        name="tapered6",
    ),
    # Liljeback et al., T-RO 2010, VIII-B (the authors' robot): n = 10 identical links,
    # 2l = 0.14 m, m = 1 kg, J = 0.0016 kg m^2. Its runs use the isotropic Coulomb ground
    # (environment "isotropic"); the viscous c_t, c_n are not the paper's (the paper robot's).
    "liljeback2010": SnakeDesign(
        n_links=10,
        link_length=0.14,  # [m]
        link_mass=1.0,  # [kg]
        link_inertia=0.0016,  # [kg m^2]
        c_t=1.0,  # [N s/m]
        c_n=10.0,  # [N s/m]
        name="liljeback2010",
    ),
    # Transeth et al. 2008's robot, as Liljeback 2010 VIII-A uses it: n = 11, l = 0.061 m,
    # m = 0.682 kg, J = 0.0013 kg m^2 (the stated J, not m l^2 / 3: ambiguity 17 of
    # OBSTACLES.md); viscous c_t, c_n likewise not the paper's.
    "transeth2008": SnakeDesign(
        n_links=11,
        link_length=0.122,  # [m]
        link_mass=0.682,  # [kg]
        link_inertia=0.0013,  # [kg m^2]
        c_t=1.0,  # [N s/m]
        c_n=10.0,  # [N s/m]
        name="transeth2008",
    ),
}


def get_design(name: str) -> SnakeDesign:
    """The shipped :class:`SnakeDesign` called ``name``.

    Raises:
        DesignNotFoundError: Unknown name (the message lists the valid ones).
    """
    try:
        return SHIPPED_DESIGNS[name]
    except (KeyError, TypeError):
        raise DesignNotFoundError(name, sorted(SHIPPED_DESIGNS)) from None


def _erd_loaders() -> dict:
    """example-robot-data's loader classes by robot name, those with a URDF only."""
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # the loaders package is a dependency; without it, no erd: names
        return {}
    return {k: v for k, v in ROBOTS.items() if getattr(v, "urdf_filename", "")}


def erd_names() -> list[str]:
    """The ``erd:NAME`` names of example-robot-data's URDFs (sorted)."""
    return [ERD_PREFIX + k for k in sorted(_erd_loaders())]


def erd_urdf_path(robot: str) -> Path:
    """The URDF file of example-robot-data's robot ``robot`` (e.g. ``"double_pendulum"``).

    Found with ``example_robot_data.getModelPath`` from the loader's class attributes
    (the robot itself is not built).

    Raises:
        DesignNotFoundError: Unknown robot or its file is not installed (lists the names).
    """
    loader = _erd_loaders().get(robot)
    if loader is not None:
        from example_robot_data.robots_loader import getModelPath

        rel = "/".join((loader.path, loader.urdf_subpath, loader.urdf_filename))
        try:
            return Path(getModelPath(rel)).resolve() / rel
        except OSError:  # the loaders know it, example-robot-data lacks the file
            pass
    raise DesignNotFoundError(ERD_PREFIX + robot, erd_names())


def load(
    name: str, *, c_t: ArrayLike | None = None, c_n: ArrayLike | None = None, head: str = "tip"
) -> Snake:
    """Load a shipped design, or example-robot-data's URDF ``erd:NAME``, as a Snake.

    Args:
        name: A shipped design (``"paper"``, ...) or ``"erd:NAME"``.
        c_t, c_n: Friction [N s/m], one number or one per link (tail first): override the
            design's or the URDF's (required for a URDF without ``<viscous_friction>``).
        head: ``"tip"`` or ``"root"``: which end of a URDF chain is the head
            (a shipped design's head is its last link).

    Raises:
        DesignNotFoundError: Unknown name (the message lists the valid ones).
        DesignError: ``head="root"`` for a shipped design, or invalid friction.
        URDFError, FrictionError: see :meth:`Snake.from_urdf`.

    Example:
        >>> import snake_pin
        >>> snake_pin.load("paper").n_links
        4
        >>> snake_pin.load("erd:double_pendulum", c_t=1.0, c_n=1.0).n_links
        3
    """
    from .dynamics import Snake

    if isinstance(name, str) and name.startswith(ERD_PREFIX):
        path = erd_urdf_path(name[len(ERD_PREFIX) :])
        return Snake.from_urdf(path, c_t=c_t, c_n=c_n, head=head)
    design = get_design(name)
    if head != "tip":
        raise DesignError("head", head, "only a URDF (erd:NAME) has a choice of head")
    friction = {k: v for k, v in (("c_t", c_t), ("c_n", c_n)) if v is not None}
    return Snake.from_design(design.replace(**friction) if friction else design)
