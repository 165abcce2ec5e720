"""The paper's Section VI scenario: named constants read from the one preset
:data:`snake_control.config.PAPER`.

The paper gives the robot, the gait, the gains and Delta, but no initial
state; the project's reference run (``../shared/paper/NOTES.md``) starts from
the straight snake at rest heading straight away from the path (the x-axis),
CM at (0, 1) m, compensator at zero, and runs 400 s. Those values are the defaults
of the configuration tree (:mod:`snake_control.config`); the constants below are read
from it, not written a second time. Only the settle times of the figures live here.
"""

from __future__ import annotations

from snake_pin import Snake

from .config import PAPER
from .path_following import PathFollowingController

__all__ = [
    "ALPHA",
    "DELTA",
    "DT_SAMPLE",
    "HEAD_SETTLE",
    "JOINT_SETTLE",
    "K_D",
    "K_P",
    "K_THETA_D",
    "K_THETA_P",
    "LOOK_AHEAD",
    "OMEGA",
    "P0",
    "THETA_N0",
    "T_FINAL",
    "paper_controller",
]

_C = PAPER.controller
ALPHA = _C.gait.alpha  # [rad] gait amplitude (30 deg)
OMEGA = _C.gait.omega  # [rad/s] gait frequency (pi)
DELTA = _C.gait.delta  # [rad] phase shift between joints (120 deg)
K_P, K_D = _C.tracking.k_p, _C.tracking.k_d  # [1/s^2], [1/s] joint tracking gains (5, 5)
K_THETA_P = _C.heading.k_theta_p  # [1/s^2] head-angle gain (500)
K_THETA_D = _C.heading.k_theta_d  # [1/s] head-angle gain (500)
LOOK_AHEAD = _C.guidance.look_ahead  # [m] LOS look-ahead distance Delta (3)

THETA_N0 = PAPER.start.theta_n0  # [rad] initial head angle (pi/2)
P0: tuple[float, float] = (PAPER.start.p0[0], PAPER.start.p0[1])  # [m] initial CM (0, 1)
T_FINAL = PAPER.solver.t_final  # [s] duration of the reference run (400)
DT_SAMPLE = PAPER.solver.dt_sample  # [s] sampling of the saved trajectory
JOINT_SETTLE = 10.0  # [s] joint errors are judged after this time
HEAD_SETTLE = 20.0  # [s] head-angle errors are judged after this time


def paper_controller(model: Snake) -> PathFollowingController:
    """The path-following controller with the paper's gait, gains and Delta, built on
    ``model`` (the controller's model of the robot): ``PAPER.controller.build(model)``."""
    return PAPER.controller.build(model)
