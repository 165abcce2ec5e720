"""The obstacle-aided controller of a run (Liljebäck et al. 2010, Section VII).

Its nodes are the controller's own frozen, validated dataclasses
(:class:`~snake_control.obstacle_aided.LeaderFollower`,
:class:`~snake_control.obstacle_aided.JamDetection`,
:class:`~snake_control.obstacle_aided.JamResolution` and
:class:`~snake_control.joint_pd.JointPD`), so their defaults, the paper's VIII-B values,
are the tree's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from snake_pin import Snake

from ..errors import ExperimentError
from ..joint_pd import JointPD
from ..obstacle_aided import JamDetection, JamResolution, LeaderFollower, ObstacleAidedController
from ._check import number, shown

__all__ = ["ObstacleAidedConfig", "PAPER_PD"]

#: The joint PD of VIII-B: k_P = 20 N m/rad, k_D = 5 N m s/rad, phi_max = 50 deg.
PAPER_PD = JointPD(20.0, 5.0, math.radians(50.0))


@dataclass(frozen=True)
class ObstacleAidedConfig:
    """Leader-follower, jam detection and resolution, the saturated PD (VIII-B's values).

    Attributes:
        leader: theta_left, theta_right [rad], delta_y_max [m], v_ref [m/s], start.
        detection: delta_phi_max [rad], t_jam_max [s], t_resolution_max [s].
        resolution: k_theta [rad/N].
        pd: k_p [N m/rad], k_d [N m s/rad], phi_max [rad].
        history_dt: The delay line's grid interval [s] (None: Delta t / 4).
    """

    leader: LeaderFollower = field(default_factory=LeaderFollower)
    detection: JamDetection = field(default_factory=JamDetection)
    resolution: JamResolution = field(default_factory=JamResolution)
    pd: JointPD = PAPER_PD
    history_dt: float | None = None  # [s]

    def __post_init__(self) -> None:
        for name, cls in (("leader", LeaderFollower), ("detection", JamDetection),
                          ("resolution", JamResolution), ("pd", JointPD)):  # fmt: skip
            if not isinstance(getattr(self, name), cls):
                key = f"controller.obstacle_aided.{name}"
                raise ExperimentError(
                    f"{key} must be a {cls.__name__}, got {shown(getattr(self, name))}", key
                )
        if self.history_dt is not None:
            key = "controller.obstacle_aided.history_dt"
            object.__setattr__(self, "history_dt", number(key, self.history_dt, "s",
                                                          positive=True))  # fmt: skip

    def build(self, model: Snake) -> ObstacleAidedController:
        """The controller for ``model`` (identical links: its link length is the model's)."""
        lengths = model.link_lengths
        if not all(math.isclose(float(v), float(lengths[0]), rel_tol=1e-12) for v in lengths):
            raise ExperimentError(
                "controller.kind = 'obstacle_aided' needs identical links (Liljebäck 2010), "
                f"got lengths {[round(float(v), 6) for v in lengths]} m",
                "controller.kind",
            )
        return ObstacleAidedController(
            n_links=model.n_links,
            link_length=float(lengths[0]),
            leader=self.leader,
            detection=self.detection,
            resolution=self.resolution,
            pd=self.pd,
            history_dt=self.history_dt,
        )
