"""Obstacle contact for planar snakes (Liljebaeck et al., T-RO 2010, Secs. V-VI).

Pegs and fields (:mod:`.obstacles`), contact geometry and the side variable
(:mod:`.geometry`), exact LCPs (:mod:`.lcp`), the flow and impulse LCPs (:mod:`.model`),
the hybrid simulation (:mod:`.hybrid`, through ``snake_pin.simulate(..., obstacles=...)``)
and its trajectory record (:mod:`.record`); the physical model (capsule links, the
obstacle's normal, a Coulomb cone through Pinocchio's conic solvers, :mod:`.physical`) and
its time-stepping plant (:mod:`.stepping`, through ``simulate(..., contact=PhysicalContact())``).
"""

from .geometry import Segments, contact_side, link_segments, peg_gaps
from .lcp import ENUMERATION_MAX, LCPSolution, is_p_matrix, lemke, solve_lcp
from .model import (
    FlowSolution,
    ImpactSolution,
    contact_jacobians,
    flow_lcp,
    impact_lcp,
    normal_drift,
    normal_jacobian,
    signed_contact_force,
)
from .obstacles import FIELD_NAMES, MAX_PEGS, Peg, PegField, named_field
from .physical import CONTACT_SOLVERS, PhysicalContact
from .record import ContactRecord

__all__ = [
    "CONTACT_SOLVERS",
    "ENUMERATION_MAX",
    "FIELD_NAMES",
    "MAX_PEGS",
    "ContactRecord",
    "FlowSolution",
    "ImpactSolution",
    "LCPSolution",
    "Peg",
    "PegField",
    "PhysicalContact",
    "Segments",
    "contact_jacobians",
    "contact_side",
    "flow_lcp",
    "impact_lcp",
    "is_p_matrix",
    "lemke",
    "link_segments",
    "named_field",
    "normal_drift",
    "normal_jacobian",
    "peg_gaps",
    "signed_contact_force",
    "solve_lcp",
]
