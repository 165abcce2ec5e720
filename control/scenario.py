"""The paper's Section VI scenario: one source for its parameters.

The paper gives the robot, the gait, the gains and Delta, but no initial
state; the project's reference run (``../shared/paper/NOTES.md``) starts from
the straight snake at rest heading straight away from the path (the x-axis),
CM at (0, 1) m, compensator at zero, and runs 400 s.
"""

from __future__ import annotations

import math

from snake_pin import Snake

from .gaits import LateralUndulation
from .guidance import LOSGuidance
from .heading import HeadingController
from .joint_tracking import JointTracking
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

ALPHA = math.radians(30.0)  # [rad] gait amplitude
OMEGA = math.pi  # [rad/s] gait frequency
DELTA = math.radians(120.0)  # [rad] phase shift between joints
K_P, K_D = 5.0, 5.0  # [1/s^2], [1/s] joint tracking gains
K_THETA_P, K_THETA_D = 500.0, 500.0  # [1/s^2], [1/s] head-angle gains
LOOK_AHEAD = 3.0  # [m] LOS look-ahead distance Delta

THETA_N0 = math.pi / 2  # [rad] initial head angle
P0 = (0.0, 1.0)  # [m] initial CM position
T_FINAL = 400.0  # [s] duration of the reference run
DT_SAMPLE = 0.05  # [s] sampling of the saved trajectory
JOINT_SETTLE = 10.0  # [s] joint errors are judged after this time
HEAD_SETTLE = 20.0  # [s] head-angle errors are judged after this time


def paper_controller(model: Snake) -> PathFollowingController:
    """The path-following controller with the paper's gait, gains and Delta, built on
    ``model`` (the controller's model of the robot)."""
    return PathFollowingController(
        model,
        gait=LateralUndulation(alpha=ALPHA, omega=OMEGA, delta=DELTA),
        tracking=JointTracking(k_p=K_P, k_d=K_D),
        heading=HeadingController(k_theta_p=K_THETA_P, k_theta_d=K_THETA_D),
        guidance=LOSGuidance(look_ahead=LOOK_AHEAD),
    )
