"""Named runs: the paper's Section VI and Liljebäck et al. 2010's Section VIII, as presets.

Each preset is a :class:`~snake_control.config.RunConfig` (``snake-pin simulate --scenario
NAME``); its values and their sources:

* ``paper``: :data:`~snake_control.config.PAPER` (Rezapour et al. 2014, Section VI).
* ``liljeback2010-serpenoid`` (VIII-B-2, 20 s): the ``liljeback2010`` robot on the isotropic
  Coulomb ground (mu = 0.3, g = 9.81 m/s^2), the structured field (R = 5 cm, ambiguity 1 of
  ``OBSTACLES.md``; mu_o = 0.2), the open-loop serpenoid (99) with alpha = 40 deg,
  omega = 40 deg/s, delta = 40 deg through the PD k_P = 20, k_D = 5 (no saturation), from
  VIII-B's theta_0 at p_0 = (0, 0), at rest.
* ``liljeback2010-structured`` and ``liljeback2010-unstructured`` (VIII-B-3, 30 s): the same
  robot, ground and start, the obstacle-aided controller of Section VII with VIII-B's
  values, in the structured field or the digitised unstructured one (Appendix B).
* ``transeth2008`` (VIII-A, 11 s): the ``transeth2008`` robot (n = 11) among the 7 pegs of
  Appendix A, the serpenoid with alpha = 40 deg, omega = 80 deg/s, delta = 50 deg started
  at omega t = 270 deg (ambiguity 17), from Appendix A's digitised shape; mu and mu_o are
  not given by the paper: VIII-B's 0.3 and 0.2.

The paper's ground is not smoothed (ambiguity 10); the presets use the configuration's
smoothing eps = 1e-3 m/s of v / hypot(v, eps) (``environment.eps``).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ExperimentError
from .tree import PAPER, RunConfig

__all__ = ["SCENARIOS", "scenario"]

_DEG = math.pi / 180.0


def _joints_of(theta_deg) -> tuple[tuple[float, ...], float]:
    """(q0, theta_N0) [rad] of link angles theta_1..theta_N [deg], tail first:
    q_i = theta_i - theta_{i+1} (snake_pin.state)."""
    theta = np.radians(np.asarray(theta_deg, dtype=float))
    return tuple(float(v) for v in theta[:-1] - theta[1:]), float(theta[-1])


#: VIII-B's initial link angles [deg], tail to head.
THETA0_VIII_B = (7, -32, -57, -46, -8, 33, 53, 45, 12, -23)
#: Appendix A's digitised initial link angles [deg] of VIII-A, tail to head.
THETA0_VIII_A = (-18, 22, 48, 41, 5, -31, -45, -24, 14, 46, 45)


#: The hybrid runs' solver: explicit RK45 (the paper's ode45 was at 1e-3), tighter. Measured
#: on 0.2 s of the serpenoid preset (README, "Obstacle-aided locomotion"): the steps are
#: limited by accuracy (the start's transient, the LCP's switching, the smoothed Coulomb
#: laws), not by stiffness or events, so the implicit solvers need as many evaluations or more
#: (RK45 8,856; LSODA 7,533; BDF 8,965; Radau 15,540) for the same CM to 1e-4 m.
#: The budget: the serpenoid preset needed more than simulate's default of 1,000,000
#: evaluations (it stopped at t = 19.86 of 20 s): about 50k per simulated second, so 200k per
#: second of t_final here.
_HYBRID_SOLVER = {"solver.method": "RK45", "solver.rtol": 1e-6, "solver.atol": 1e-8}
_HYBRID_RHS_PER_SECOND = 200_000


def _liljeback(field: str, controller: dict, t_final: float) -> RunConfig:
    q0, theta_n0 = _joints_of(THETA0_VIII_B)
    return PAPER.replace({
        "robot.design": "liljeback2010",
        "environment.kind": "isotropic", "environment.mu": 0.3,
        "obstacles.field": field,
        "start.q0": q0, "start.theta_n0": theta_n0, "start.p0": (0.0, 0.0),
        "solver.t_final": t_final, "solver.dt_sample": 0.01, **_HYBRID_SOLVER,
        "solver.max_rhs": int(_HYBRID_RHS_PER_SECOND * t_final),
        **controller,
    })  # fmt: skip


_SERPENOID_VIII_B = {
    "controller.kind": "serpenoid",
    "controller.serpenoid.alpha": 40 * _DEG, "controller.serpenoid.omega": 40 * _DEG,
    "controller.serpenoid.delta": 40 * _DEG,
    "controller.serpenoid.k_p": 20.0, "controller.serpenoid.k_d": 5.0,
}  # fmt: skip


def _transeth() -> RunConfig:
    q0, theta_n0 = _joints_of(THETA0_VIII_A)
    return PAPER.replace({
        "robot.design": "transeth2008",
        "environment.kind": "isotropic", "environment.mu": 0.3,
        "obstacles.field": "transeth2008",
        "controller.kind": "serpenoid",
        "controller.serpenoid.alpha": 40 * _DEG, "controller.serpenoid.omega": 80 * _DEG,
        "controller.serpenoid.delta": 50 * _DEG, "controller.serpenoid.phase": 270 * _DEG,
        "controller.serpenoid.k_p": 20.0, "controller.serpenoid.k_d": 5.0,
        "start.q0": q0, "start.theta_n0": theta_n0, "start.p0": (0.51, 0.09),
        "solver.t_final": 11.0, "solver.dt_sample": 0.01, **_HYBRID_SOLVER,
        "solver.max_rhs": int(_HYBRID_RHS_PER_SECOND * 11.0),
    })  # fmt: skip


#: The named runs (see the module docstring for each one's sources).
SCENARIOS: dict[str, RunConfig] = {
    "paper": PAPER,
    "liljeback2010-serpenoid": _liljeback("structured", _SERPENOID_VIII_B, 20.0),
    "liljeback2010-structured": _liljeback(
        "structured", {"controller.kind": "obstacle_aided"}, 30.0
    ),
    "liljeback2010-unstructured": _liljeback(
        "unstructured", {"controller.kind": "obstacle_aided"}, 30.0
    ),
    "transeth2008": _transeth(),
}


def scenario(name: str) -> RunConfig:
    """The preset ``name`` of :data:`SCENARIOS` (ExperimentError naming the known ones)."""
    if name not in SCENARIOS:
        raise ExperimentError(
            f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}", "scenario"
        )
    return SCENARIOS[name]
