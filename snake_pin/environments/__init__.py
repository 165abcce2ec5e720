"""Environments: the forces of the ground or the water on a planar snake's links.

* :class:`ViscousGround`: anisotropic viscous friction, the paper's (10)-(11) (default);
* :class:`CoulombGround`: anisotropic Coulomb friction with a smooth sign (dry ground);
* :class:`IsotropicCoulombGround`: Liljebaeck 2010's isotropic Coulomb friction and its
  rotational torque (10)-(15), smoothed;
* :class:`Water`: linear and quadratic drag, added mass and fluid torques, with a current.

Environments add (``a + b``). Each is a frozen, validated dataclass; the arithmetic is in
the compiled kernels of :mod:`snake_pin.kernels`.
"""

from ..errors import ForceModelError
from .base import Environment, EnvironmentTables, SumEnvironment, per_link
from .coulomb import STANDARD_GRAVITY, CoulombGround
from .isotropic_coulomb import IsotropicCoulombGround
from .viscous import ViscousGround
from .water import Water

__all__ = [
    "ENVIRONMENTS",
    "STANDARD_GRAVITY",
    "CoulombGround",
    "Environment",
    "EnvironmentTables",
    "IsotropicCoulombGround",
    "SumEnvironment",
    "ViscousGround",
    "Water",
    "environment_from_dict",
    "per_link",
]

#: The environment classes by name (what ``describe()["type"]`` says).
ENVIRONMENTS: dict[str, type[Environment]] = {
    "ViscousGround": ViscousGround,
    "CoulombGround": CoulombGround,
    "IsotropicCoulombGround": IsotropicCoulombGround,
    "Water": Water,
}


def environment_from_dict(data: dict) -> Environment:
    """Rebuild an environment from its ``describe()`` dict (e.g. a trajectory's record).

    Raises:
        ForceModelError: Unknown type or invalid parameters.
    """
    if not isinstance(data, dict) or not isinstance(data.get("type"), str):
        raise ForceModelError(f"an environment record needs a 'type' (a name), got {data!r:.200}")
    kind = data["type"]
    params = {k: v for k, v in data.items() if k != "type"}
    if kind == "SumEnvironment":
        parts = params.get("parts")
        if not isinstance(parts, list):
            raise ForceModelError("a SumEnvironment record needs a list 'parts'")
        return SumEnvironment(tuple(environment_from_dict(part) for part in parts))
    cls = ENVIRONMENTS.get(kind)
    if cls is None:
        raise ForceModelError(f"unknown environment {kind!r}; known: {', '.join(ENVIRONMENTS)}")
    try:
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in params.items()})
    except TypeError as exc:
        raise ForceModelError(f"bad parameters for {kind}: {exc}") from None
