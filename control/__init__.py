"""Controllers for snake_pin: the gait, joint tracking, heading compensator and LOS guidance
of Rezapour et al. (2014), and their stability analysis.

``control`` imports ``snake_pin``; ``snake_pin`` never imports ``control``.
Note: the distribution python-control also installs a package named
``control``; the two cannot share an environment.
"""

from .gaits import LateralUndulation
from .guidance import LOSGuidance
from .heading import HeadingController, compensator_acceleration, head_error_perturbation
from .joint_tracking import JointTracking
from .path_following import PathFollowingController

__all__ = [
    "HeadingController",
    "JointTracking",
    "LOSGuidance",
    "LateralUndulation",
    "PathFollowingController",
    "compensator_acceleration",
    "head_error_perturbation",
]
