"""Where the gait search starts: the averaged model's optimum where it applies.

On viscous anisotropic ground the averaged model of :mod:`snake_control.averaging`
predicts the mean forward speed V = alpha^2 f(delta, omega) to second order in alpha,
increasing in alpha (as alpha^2) and in omega (as omega, plus the links' inertia), with
one maximising phase offset delta* = :func:`snake_control.averaging.optimal_delta`.
So the speed objective (and the speed stage of "pareto") starts its CMA-ES mean at:

* delta: delta*(N, omega) of the base run's design and ground, clipped to its bounds;
* alpha: the largest inside its bounds whose largest joint amplitude
  alpha (1 + |amplitude_slope|) stays within the joint-angle limit;
* omega: the largest inside its bounds (the averaged model does not predict torques:
  the torque limit is left to the search's ranking);
* amplitude_slope: the centre of its bounds (the averaged model is not used for it).

Elsewhere (Coulomb ground, water, isotropic friction, the cost-of-transport objective,
a gait the averaged model predicts not to move forward) every variable starts at the
centre of its bounds. A variable given in ``start`` overrides both. The search records
the start and why in :class:`StartPoint` (``OptimizeResult.start``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from snake_pin.errors import SnakePinError

from .errors import OptimizeError
from .experiments import RunSpec
from .optimize_space import VARIABLES, Limits, Objective, SearchSpace

__all__ = ["ORIGINS", "StartPoint", "averaged_applies", "check_start", "start_point"]

#: Where a start variable comes from: given by the user, the averaged model's optimum, the
#: centre of its bounds.
ORIGINS = ("given", "averaged", "centre")


@dataclass(frozen=True)
class StartPoint:
    """The initial mean of the first CMA-ES stage and where each variable comes from.

    Attributes:
        values: Variable -> start value ([rad], [rad/s], [-]) within its bounds.
        origins: Variable -> "given", "averaged" or "centre" (:data:`ORIGINS`).
        reason: Why the averaged model was used or not (one sentence).
        predicted_speed: The averaged model's mean forward speed at the start gait [m/s];
            None where the model does not apply.
    """

    values: dict
    origins: dict
    reason: str
    predicted_speed: float | None = None

    def unit(self, space: SearchSpace) -> np.ndarray:
        """The start in the unit cube of ``space``."""
        return space.to_unit(self.values)


def check_start(space: SearchSpace, start: Mapping | None) -> dict[str, float]:
    """The user's start values, checked: known variables, numbers inside their bounds.

    Raises:
        OptimizeError: A variable not searched, or a value outside its bounds or not a number.
    """
    if start is None:
        return {}
    if not isinstance(start, Mapping):
        raise OptimizeError(f"start must be a mapping variable -> value, got {start!r}", "start")
    bounds = dict(space.bounds)
    out = {}
    for name, value in start.items():
        if name not in bounds:
            raise OptimizeError(
                f"start {name!r} is not a variable of the search space ({', '.join(space.names)})",
                str(name),
            )
        b = bounds[name]
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise OptimizeError(f"start {name}={value!r} is not a number", name) from None
        if not (b.low <= v <= b.high):  # NaN fails too
            raise OptimizeError(
                f"start {name}={value!r} is outside its bounds [{b.low!r}, {b.high!r}]", name
            )
        out[name] = v
    return out


def averaged_applies(base: RunSpec, objective: Objective) -> str | None:
    """None if the averaged model sets the start for ``base`` and ``objective``, else why not."""
    if objective.kind == "cot":
        return "the averaged model predicts the speed, not the cost of transport"
    if base.environment != "viscous":
        return f"the averaged model's optimum is for viscous ground, not {base.environment!r}"
    return None


def _averaged(base, space, limits, fixed) -> tuple[dict[str, float], float, str]:
    """The averaged model's start for the variables not in ``fixed`` (see the module)."""
    from .averaging import optimal_delta, predicted_speed
    from .gaits import LateralUndulation

    bounds = dict(space.bounds)
    gait = {"alpha": base.alpha, "omega": base.omega, "delta": base.delta}
    gait["amplitude_slope"] = float(getattr(base, "amplitude_slope", 0.0))
    gait.update(fixed)
    chosen: dict[str, float] = {}
    if "amplitude_slope" in bounds and "amplitude_slope" not in fixed:
        b = bounds["amplitude_slope"]  # the centre (start_point records it so)
        gait["amplitude_slope"] = 0.5 * (b.low + b.high)
    if "omega" in bounds and "omega" not in fixed:
        chosen["omega"] = gait["omega"] = bounds["omega"].high  # V grows with omega
    if "alpha" in bounds and "alpha" not in fixed:
        b = bounds["alpha"]
        alpha = b.high  # V ~ alpha^2; the largest joint amplitude within the limit
        if limits.max_joint_angle is not None:
            alpha = min(alpha, limits.max_joint_angle / (1.0 + abs(gait["amplitude_slope"])))
        chosen["alpha"] = gait["alpha"] = max(alpha, b.low)
    design, ground = base.snake_design(), base.plant_environment()
    if "delta" in bounds and "delta" not in fixed:
        b = bounds["delta"]
        best = optimal_delta(design, ground, gait["omega"])
        chosen["delta"] = gait["delta"] = min(max(best, b.low), b.high)
    v = predicted_speed(design, ground, LateralUndulation(**gait))
    rules = {"alpha": "alpha the largest within its bounds and the joint-angle limit",
             "omega": "omega the largest within its bounds",
             "delta": f"delta = optimal_delta(N={design.n_links})"}  # fmt: skip
    why = "viscous ground: the averaged model (V ~ alpha^2 omega f(delta)) sets " + "; ".join(
        rules[k] for k in chosen
    )
    return chosen, v, f"{why} (predicted {v:.4g} m/s)"


def start_point(
    base: RunSpec,
    space: SearchSpace,
    objective: Objective,
    limits: Limits,
    start: Mapping | None = None,
) -> StartPoint:
    """The start of the first stage (see the module docstring).

    Args:
        base: The base run (its design, ground and the gait variables not searched).
        space: The variables searched and their bounds.
        objective: The objective ("speed" and "pareto" use the averaged model).
        limits: The joint-angle limit bounds the start's largest joint amplitude.
        start: The user's start values (variable -> value inside its bounds), or None.

    Raises:
        OptimizeError: ``start`` names a variable not searched, or a value outside its
            bounds or not a number.
    """
    fixed = check_start(space, start)
    values, origins = dict(fixed), dict.fromkeys(fixed, "given")
    why = averaged_applies(base, objective)
    speed = None
    if why is None and len(fixed) < len(space.names):
        try:
            chosen, speed, why = _averaged(base, space, limits, fixed)
        except SnakePinError as exc:  # e.g. AveragingError: no tangential drag
            chosen, speed, why = {}, None, f"the averaged model does not apply ({exc})"
        else:
            if not chosen:
                why = "the averaged model sets alpha, omega and delta only"
            elif not (speed > 0):
                why = f"the averaged model predicts no forward motion ({speed:.3g} m/s) there"
        if chosen and speed is not None and speed > 0:
            values.update(chosen)
            origins.update(dict.fromkeys(chosen, "averaged"))
        else:
            speed = None
    elif why is None:
        why = "every variable given"
    for name, b in space.bounds:
        if name not in values:
            values[name], origins[name] = 0.5 * (b.low + b.high), "centre"
    order = {name: i for i, name in enumerate(VARIABLES)}
    values = dict(sorted(values.items(), key=lambda kv: order[kv[0]]))
    origins = {name: origins[name] for name in values}
    return StartPoint(values, origins, why, speed)
