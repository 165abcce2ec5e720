"""What a gait optimisation searches and what it minimises: bounds, limits, objectives.

:class:`SearchSpace` holds the gait variables searched and their :class:`Bounds`;
:class:`Limits` the joint-angle and torque limits a gait must respect;
:class:`Objective` the quantity minimised, and :func:`score` turns one table row
into that number. Every name the optimiser shares with the experiment engine is in
the two tables :data:`VARIABLES` and :data:`MEASURES` (renaming a spec field or a
column is a one-line change there).

The objectives (see :func:`score`):

- ``"speed"``: maximise the forward speed, i.e. minimise -v, with v the mean speed
  of the CM along the run's straight path after the settle time [m/s]
  (:func:`snake_control.metrics.mean_forward_speed`).
- ``"cot"``: minimise the cost of transport after the settle time subject to
  |v - v*| <= tol (``target_speed`` v*, ``speed_tolerance`` tol [m/s]).
- ``"pareto"``: both, by the epsilon-constraint method (see
  :func:`snake_control.optimize.optimize`).

Constraints (joint angle, torque, the speed band of "cot") are handled by ranking
(Deb's feasibility rule, which CMA-ES's rank-based update sees exactly): a feasible
gait scores its objective; an infeasible one scores :data:`INFEASIBLE` plus its
total relative violation, so it ranks behind every feasible gait and the search
first reduces the violation; a failed run (diverged, error, speed not measurable)
scores :data:`FAILED`, behind everything.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .errors import OptimizeError

__all__ = [
    "DEFAULT_BOUNDS",
    "FAILED",
    "INFEASIBLE",
    "MEASURES",
    "OBJECTIVES",
    "UNITS",
    "VARIABLES",
    "VARIABLE_BOUNDS",
    "Bounds",
    "Limits",
    "Objective",
    "SearchSpace",
    "Score",
    "score",
]

#: The optimiser's variables and the RunSpec field (the sweep's parameter) each one sets.
#: The one place where the optimiser names the engine's parameters.
VARIABLES = {
    "alpha": "controller.gait.alpha",
    "omega": "controller.gait.omega",
    "delta": "controller.gait.delta",
    "amplitude_slope": "controller.gait.amplitude_slope",
}

#: Units of the variables (amplitude_slope s: the joint amplitudes are
#: alpha (1 + s (2 i / (N - 2) - 1)), i = 0..N-2 tail first; see LateralUndulation).
UNITS = {"alpha": "rad", "omega": "rad/s", "delta": "rad", "amplitude_slope": "-"}

#: What the optimiser reads from a row, by the engine's column names.
MEASURES = {
    "status": "status",
    "speed": "mean_forward_speed_after_settle_m_per_s",
    "cot": "cost_of_transport_after_settle_dimensionless",
    "joint_angle": "max_abs_joint_angle_after_settle_rad",
    "torque": "max_abs_joint_torque_after_settle_N_m",
}

#: The objectives :class:`Objective` accepts.
OBJECTIVES = ("speed", "cot", "pareto")

#: Score offset of a gait that violates a constraint (plus its relative violation, capped
#: at 1e5) and the score of a failed run: both rank behind every feasible gait.
INFEASIBLE = 1e6
FAILED = 2e6


def _finite(name: str, value) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError, OverflowError):
        raise OptimizeError(f"{name} must be a number, got {value!r}", name) from None
    if not math.isfinite(out):
        raise OptimizeError(f"{name} must be finite, got {value!r}", name)
    return out


@dataclass(frozen=True)
class Bounds:
    """The interval [low, high] of one variable (in its unit, see :data:`UNITS`).

    Raises:
        OptimizeError: low or high NaN, infinite or not a number, or low >= high.
    """

    low: float
    high: float

    def __post_init__(self) -> None:
        low = _finite("low", self.low)
        high = _finite("high", self.high)
        if not (low < high):
            raise OptimizeError(f"bounds need low < high, got [{low!r}, {high!r}]", "bounds")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)


#: Default bounds, and the default search space: alpha 5..60 deg, omega 0.5..2 pi rad/s,
#: delta 10..180 deg (the amplitude profile is searched only when asked for).
DEFAULT_BOUNDS = {
    "alpha": Bounds(math.radians(5.0), math.radians(60.0)),
    "omega": Bounds(0.5, 2.0 * math.pi),
    "delta": Bounds(math.radians(10.0), math.radians(180.0)),
}

#: Bounds of every variable when it is searched without bounds of its own (``--vary``):
#: :data:`DEFAULT_BOUNDS` and amplitude_slope -0.5..0.5 (the end joints' amplitudes
#: between half and 1.5 times alpha).
VARIABLE_BOUNDS = {**DEFAULT_BOUNDS, "amplitude_slope": Bounds(-0.5, 0.5)}


@dataclass(frozen=True)
class SearchSpace:
    """The gait variables searched and their bounds; the others stay at the base spec's.

    Attributes:
        bounds: Variable name (a key of :data:`VARIABLES`: "alpha" [rad], "omega" [rad/s],
            "delta" [rad], "amplitude_slope" [-]) -> :class:`Bounds` (or a (low, high)
            pair), stored as a tuple of (name, Bounds) pairs in the order of
            :data:`VARIABLES`.

    Raises:
        OptimizeError: No variable (an empty search space), an unknown variable, or bad
            bounds (see :class:`Bounds`); alpha's low bound below 0; amplitude_slope's
            bounds not inside (-1, 1).

    Example:
        >>> space = SearchSpace({"alpha": (0.1, 0.8), "delta": (0.5, 3.0)})
        >>> space.names
        ('alpha', 'delta')
    """

    bounds: Mapping | tuple = tuple(DEFAULT_BOUNDS.items())

    def __post_init__(self) -> None:
        given = dict(self.bounds) if not isinstance(self.bounds, Mapping) else self.bounds
        if not given:
            raise OptimizeError(
                "the search space is empty: give bounds for >= 1 variable", "bounds"
            )
        unknown = [k for k in given if k not in VARIABLES]
        if unknown:
            raise OptimizeError(
                f"unknown variable {unknown[0]!r}; one of {', '.join(VARIABLES)}", str(unknown[0])
            )
        pairs = []
        for name in VARIABLES:
            if name in given:
                b = given[name]
                if not isinstance(b, Bounds):
                    try:
                        low, high = b
                    except (TypeError, ValueError):
                        raise OptimizeError(
                            f"bounds of {name} must be (low, high), got {b!r}", name
                        ) from None
                    try:
                        b = Bounds(low, high)
                    except OptimizeError as exc:
                        raise OptimizeError(f"{name}: {exc}", name) from None
                pairs.append((name, b))
        if dict(pairs).get("alpha", Bounds(0.0, 1.0)).low < 0:
            raise OptimizeError("alpha's low bound must be >= 0 [rad]", "alpha")
        slope = dict(pairs).get("amplitude_slope", Bounds(0.0, 0.5))
        if not (-1.0 < slope.low and slope.high < 1.0):
            raise OptimizeError(
                f"amplitude_slope's bounds must be inside (-1, 1) (the joint amplitudes "
                f"alpha (1 + s (2 i / (N - 2) - 1)) stay >= 0), got [{slope.low!r}, "
                f"{slope.high!r}]",
                "amplitude_slope",
            )
        object.__setattr__(self, "bounds", tuple(pairs))

    @property
    def names(self) -> tuple[str, ...]:
        """The variables searched, in the order of :data:`VARIABLES`."""
        return tuple(name for name, _ in self.bounds)

    @property
    def low(self) -> np.ndarray:
        """Lower bounds, one per variable."""
        return np.array([b.low for _, b in self.bounds])

    @property
    def high(self) -> np.ndarray:
        """Upper bounds, one per variable."""
        return np.array([b.high for _, b in self.bounds])

    def to_unit(self, values: Mapping) -> np.ndarray:
        """The point ``values`` (variable -> value) in [0, 1]^n (values clipped to the bounds).

        Raises:
            OptimizeError: A variable of the space missing from ``values``, or not finite.
        """
        try:
            x = np.array([_finite(n, values[n]) for n in self.names])
        except KeyError as exc:
            raise OptimizeError(
                f"the start point lacks {exc.args[0]!r}", str(exc.args[0])
            ) from None
        return np.clip((x - self.low) / (self.high - self.low), 0.0, 1.0)

    def from_unit(self, u) -> dict[str, float]:
        """The variables (name -> value in its unit) of the unit-cube point ``u``."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        x = self.low + u * (self.high - self.low)
        return {n: float(v) for n, v in zip(self.names, x, strict=True)}


@dataclass(frozen=True)
class Limits:
    """Limits a gait must respect, measured after the settle time (None: no limit).

    Attributes:
        max_joint_angle: Largest |q_i| over the joints and samples [rad] (> 0).
        max_torque: Largest |tau_i| of the joint torques applied [N m] (> 0).
    """

    max_joint_angle: float | None = None  # [rad]
    max_torque: float | None = None  # [N m]

    def __post_init__(self) -> None:
        for name in ("max_joint_angle", "max_torque"):
            value = getattr(self, name)
            if value is not None:
                value = _finite(name, value)
                if not (value > 0):
                    raise OptimizeError(f"{name} must be > 0, got {value!r}", name)
                object.__setattr__(self, name, value)


@dataclass(frozen=True)
class Objective:
    """What is minimised (see the module docstring).

    Attributes:
        kind: "speed", "cot" or "pareto".
        target_speed: v* of "cot" [m/s] (> 0; required for "cot").
        speed_tolerance: tol of "cot" and of the fronts's targets [m/s] (> 0; default
            10 % of v*, or 0.005 m/s for "pareto").
        n_front: Number of epsilon-constraint targets of "pareto" (>= 1).
    """

    kind: str = "speed"
    target_speed: float | None = None  # [m/s]
    speed_tolerance: float | None = None  # [m/s]
    n_front: int = 4

    def __post_init__(self) -> None:
        if self.kind not in OBJECTIVES:
            raise OptimizeError(
                f"unknown objective {self.kind!r}; one of {', '.join(OBJECTIVES)}", "objective"
            )
        if self.kind == "cot" and self.target_speed is None:
            raise OptimizeError("the objective 'cot' needs a target_speed [m/s]", "target_speed")
        for name in ("target_speed", "speed_tolerance"):
            value = getattr(self, name)
            if value is not None:
                value = _finite(name, value)
                if not (value > 0):
                    raise OptimizeError(f"{name} must be > 0 [m/s], got {value!r}", name)
                object.__setattr__(self, name, value)
        if isinstance(self.n_front, bool) or not isinstance(self.n_front, int) or self.n_front < 1:
            raise OptimizeError(f"n_front must be an integer >= 1, got {self.n_front!r}", "n_front")

    def tolerance(self, target: float) -> float:
        """The speed band's half width at ``target`` [m/s]."""
        if self.speed_tolerance is not None:
            return self.speed_tolerance
        return 0.1 * target if self.kind == "cot" else 0.005


@dataclass(frozen=True)
class Score:
    """One evaluated gait's score (what CMA-ES minimises) and why.

    Attributes:
        value: The score (lower is better).
        feasible: The run is ok and meets every constraint.
        violation: Total relative violation of the constraints (0 when feasible).
    """

    value: float
    feasible: bool
    violation: float


def _number(row: Mapping, measure: str) -> float | None:
    value = row.get(MEASURES[measure])
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _excess(value: float | None, limit: float | None) -> float:
    """Relative excess of ``value`` over ``limit`` (inf when not measured)."""
    if limit is None:
        return 0.0
    if value is None:
        return math.inf
    return max(0.0, (value - limit) / limit)


def score(
    row: Mapping, limits: Limits, target: float | None = None, tolerance: float = 0.0
) -> Score:
    """The score of one row: -speed (``target`` None) or CoT in the band |v - target| <= tolerance.

    Args:
        row: A table row (a mapping of the engine's columns, :data:`MEASURES`).
        limits: The joint-angle and torque limits.
        target: None: maximise the speed; else the target speed v* [m/s] of a CoT score.
        tolerance: The band's half width [m/s].

    Returns:
        The :class:`Score` (see the module docstring for the ranking).
    """
    speed = _number(row, "speed")
    if row.get(MEASURES["status"]) != "ok" or speed is None:
        return Score(FAILED, False, math.inf)
    violation = _excess(_number(row, "joint_angle"), limits.max_joint_angle)
    violation += _excess(_number(row, "torque"), limits.max_torque)
    if target is None:
        value = -speed
    else:
        violation += max(0.0, abs(speed - target) - tolerance) / target
        cot = _number(row, "cot")
        if cot is None:  # no distance travelled
            return Score(FAILED, False, math.inf)
        value = cot
    if violation > 0:
        return Score(INFEASIBLE + min(violation, 1e5), False, violation)
    return Score(value, True, 0.0)
