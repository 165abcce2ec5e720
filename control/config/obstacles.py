"""The obstacles of the plant's world: a named peg field and/or pegs given one by one.

``obstacles.field`` names a field of :data:`snake_pin.contact.FIELD_NAMES`
("structured", "unstructured", "transeth2008"; digitised from Liljebäck et al. 2010), and
``obstacles.pegs`` adds pegs ``(x, y, R)`` [m] (WORLD). With neither, the world has no
obstacles and the run is the plain one. ``obstacles.mu`` is the obstacle friction mu_o,
``obstacles.allow_narrow_gaps`` accepts pegs closer than a link length (assumption A4
broken) and ``obstacles.detach_tolerance`` is the contact hysteresis (ambiguity 8 of
``OBSTACLES.md``); None keeps the field's own (the named fields: mu_o = 0.2, narrow gaps
allowed for the digitised unstructured field only, 1e-4 m).

``obstacles.model`` chooses the contact model: "paper" (the default, Liljebäck et al.'s
hybrid model: the force at the link CM along the link normal, event-driven) or
"physical" (:class:`snake_pin.contact.PhysicalContact`: capsule links of half-width
``obstacles.link_half_width`` [m], the obstacle's normal, a Coulomb cone solved by
Pinocchio's ``obstacles.contact_solver`` ("admm" or "pgs") in a fixed-step plant of
``obstacles.time_step`` [s]). The physical model's leaves are used only with "physical".
"""

from __future__ import annotations

from dataclasses import dataclass

from snake_pin.contact import (
    CONTACT_SOLVERS,
    FIELD_NAMES,
    Peg,
    PegField,
    PhysicalContact,
    named_field,
)
from snake_pin.errors import SnakePinError

from ..errors import ExperimentError
from ._check import choice, flag, number, shorten, shown

__all__ = ["CONTACT_MODELS", "ObstaclesConfig"]

#: The contact models of ``obstacles.model``.
CONTACT_MODELS = ("paper", "physical")
_PHYSICAL = PhysicalContact()


def _pegs(value) -> tuple[tuple[float, float, float], ...]:
    key = "obstacles.pegs"
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
        raise ExperimentError(f"{key} must be a list of (x, y, R) [m], got {shown(value)}", key)
    out = []
    for item in value:
        if isinstance(item, Peg):
            item = (item.x, item.y, item.radius)
        if isinstance(item, (str, bytes)) or not isinstance(item, (list, tuple)) or len(item) != 3:
            raise ExperimentError(f"{key}: each peg is (x, y, R) [m], got {shown(item)}", key)
        x, y, r = (number(key, v, "m") for v in item)
        out.append((x, y, r))
    return tuple(out)


@dataclass(frozen=True)
class ObstaclesConfig:
    """The plant's obstacles (none by default: the paper's Section VI).

    Attributes:
        field: A named peg field (:data:`snake_pin.contact.FIELD_NAMES`) or None.
        pegs: More pegs, each (x, y, R) [m] WORLD.
        mu: Obstacle friction mu_o [-] in [0, 1] (None: the field's, 0.2 for a named one,
            else 0).
        allow_narrow_gaps: Accept pegs closer than a link length (None: the field's own).
        detach_tolerance: Contact hysteresis [m] (None: the field's, 1e-4 m).
        model: The contact model, "paper" or "physical" (:data:`CONTACT_MODELS`).
        link_half_width: The physical model's capsule radius w [m] (> 0).
        time_step: The physical model's step [s] (> 0).
        contact_solver: The physical model's Pinocchio solver, "admm" or "pgs".
    """

    field: str | None = None
    pegs: tuple[tuple[float, float, float], ...] = ()
    mu: float | None = None  # [-]
    allow_narrow_gaps: bool | None = None
    detach_tolerance: float | None = None  # [m]
    model: str = "paper"
    link_half_width: float = _PHYSICAL.link_half_width  # [m]
    time_step: float = _PHYSICAL.time_step  # [s]
    contact_solver: str = _PHYSICAL.solver

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.field is not None:
            choice("obstacles.field", self.field, FIELD_NAMES)
        set_(self, "pegs", _pegs(self.pegs))
        if self.mu is not None:
            set_(self, "mu", number("obstacles.mu", self.mu, "-", nonneg=True))
        if self.allow_narrow_gaps is not None:
            set_(self, "allow_narrow_gaps", flag("obstacles.allow_narrow_gaps",
                                                 self.allow_narrow_gaps))  # fmt: skip
        if self.detach_tolerance is not None:
            tol = number("obstacles.detach_tolerance", self.detach_tolerance, "m", positive=True)
            set_(self, "detach_tolerance", tol)
        choice("obstacles.model", self.model, CONTACT_MODELS)
        choice("obstacles.contact_solver", self.contact_solver, CONTACT_SOLVERS)
        width = number("obstacles.link_half_width", self.link_half_width, "m", positive=True)
        set_(self, "link_half_width", width)
        set_(self, "time_step", number("obstacles.time_step", self.time_step, "s", positive=True))
        self.build()  # the field is valid
        self.contact()  # the contact model is valid

    def contact(self) -> PhysicalContact | None:
        """The physical model's :class:`snake_pin.contact.PhysicalContact`, or None (the
        paper's model, or no obstacles): ``simulate``'s ``contact`` argument.

        Raises:
            ExperimentError: A parameter the model refuses (named by its key).
        """
        if self.model != "physical" or (self.field is None and not self.pegs):
            return None
        keys = {"link_half_width": "link_half_width", "time_step": "time_step",
                "solver": "contact_solver"}  # fmt: skip
        try:
            return PhysicalContact(
                link_half_width=self.link_half_width,
                time_step=self.time_step,
                solver=self.contact_solver,
            )
        except SnakePinError as exc:
            key = f"obstacles.{keys.get(getattr(exc, 'field', None) or '', 'model')}"
            raise ExperimentError(f"invalid {key}: {shorten(str(exc))}", key) from None

    def build(self) -> PegField | None:
        """The :class:`snake_pin.contact.PegField`, or None without obstacles.

        Raises:
            ExperimentError: A peg or a parameter the field refuses (named by its key).
        """
        if self.field is None and not self.pegs:
            return None
        overrides = {
            name: getattr(self, name)
            for name in ("mu", "allow_narrow_gaps", "detach_tolerance")
            if getattr(self, name) is not None
        }
        try:
            pegs = tuple(Peg(x, y, r) for x, y, r in self.pegs)
            if self.field is None:
                return PegField(pegs, **overrides)
            base = named_field(self.field, **overrides)
            if not pegs:
                return base
            return PegField(base.pegs + pegs, mu=base.mu, allow_narrow_gaps=base.allow_narrow_gaps,
                            detach_tolerance=base.detach_tolerance, name=base.name)  # fmt: skip
        except SnakePinError as exc:
            key = f"obstacles.{getattr(exc, 'field', None) or 'pegs'}"
            key = key if key.split(".", 1)[1] in self.__dataclass_fields__ else "obstacles.pegs"
            raise ExperimentError(f"invalid {key}: {shorten(str(exc))}", key) from None
