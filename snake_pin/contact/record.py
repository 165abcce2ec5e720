"""The contact record of a hybrid run, kept in its Trajectory and its ``.npz`` file."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

__all__ = ["IMPACT_COLUMNS", "ContactRecord"]

#: Columns of :attr:`ContactRecord.impacts`.
IMPACT_COLUMNS = ("t [s]", "link (0-based)", "impulse [N s]")


@dataclass
class ContactRecord:
    """What the contacts did over a hybrid run.

    Attributes:
        alpha: Side variables at the samples (T, N) int8 in {-1, 0, 1} (the value of
            the flow the sample lies in; at a jump time, the post-jump value).
        contact_force: Signed contact force f_c (T, N) [N] along each link's local +y
            (alpha_i lambda_j(i), 0 without contact; ambiguity 6), from the flow LCP.
        impacts: (K, 3): one row per impacted link of each impact: t [s], link (0-based),
            impulse [N s] (the links of one simultaneous impact share t).
        field: The PegField's description (``PegField.describe()``).
        max_residual: Largest complementarity residual of the flow LCP at the accepted
            steps (max |lambda a_n| and negativity) [N m/s^2 or N, m/s^2].
        max_penetration: Largest depth of a link into a peg (R - distance from the peg
            centre to the link segment) at the accepted steps [m].
        penetration_time: Total time with a link deeper than the detach tolerance in a
            peg, from the accepted steps [s].
        n_detaches: Number of detach events.
    """

    alpha: np.ndarray
    contact_force: np.ndarray
    impacts: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    field: dict = field(default_factory=dict)
    max_residual: float = 0.0
    max_penetration: float = 0.0
    penetration_time: float = 0.0
    n_detaches: int = 0

    @property
    def n_impacts(self) -> int:
        """Number of impact events (simultaneous impacts count once)."""
        return int(np.unique(self.impacts[:, 0]).size) if len(self.impacts) else 0

    def arrays(self) -> dict[str, np.ndarray]:
        """The record as the arrays of a trajectory file (names ``contact_*``)."""
        summary = {
            "field": self.field,
            "max_residual": self.max_residual,
            "max_penetration": self.max_penetration,
            "penetration_time": self.penetration_time,
            "n_detaches": self.n_detaches,
        }
        return {
            "contact_alpha": np.asarray(self.alpha, dtype=np.int8),
            "contact_force": np.asarray(self.contact_force, dtype=float),
            "contact_impacts": np.asarray(self.impacts, dtype=float).reshape(-1, 3),
            "contact_summary": np.array(json.dumps(summary, allow_nan=True)),
        }

    @classmethod
    def from_arrays(cls, data: dict) -> ContactRecord:
        """The record of :meth:`arrays` (ValueError on a malformed summary)."""
        summary = json.loads(str(data["contact_summary"]))
        if not isinstance(summary, dict) or not isinstance(summary.get("field"), dict):
            raise ValueError("contact_summary must be a JSON object with a 'field'")
        return cls(
            alpha=np.asarray(data["contact_alpha"], dtype=np.int8),
            contact_force=np.asarray(data["contact_force"], dtype=float),
            impacts=np.asarray(data["contact_impacts"], dtype=float).reshape(-1, 3),
            field=summary["field"],
            max_residual=float(summary.get("max_residual", 0.0)),
            max_penetration=float(summary.get("max_penetration", 0.0)),
            penetration_time=float(summary.get("penetration_time", 0.0)),
            n_detaches=int(summary.get("n_detaches", 0)),
        )
