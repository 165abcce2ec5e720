"""Shipped snake designs, loadable by name like ``example_robot_data.load``.

The repository's ``urdf/`` folder holds the URDF generated from each design
(``urdf/<name>.urdf``); a test checks they match the generator.
"""

from __future__ import annotations

from .design import PAPER_DESIGN, SnakeDesign
from .errors import DesignNotFoundError

__all__ = ["SHIPPED_DESIGNS", "get_design", "load"]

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


def load(name: str):
    """Load a shipped design as a :class:`snake_pin.Snake`.

    Example:
        >>> import snake_pin
        >>> snake_pin.load("paper").n_links
        4
    """
    from .dynamics import Snake

    return Snake.from_design(get_design(name))
