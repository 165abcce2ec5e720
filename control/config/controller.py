"""The controller of a run: :class:`ControllerConfig` (gait, tracking, heading) and its
:class:`GuidanceConfig` (law and path).

The gait, tracking and heading nodes are the controllers' own frozen, validated
dataclasses (:class:`~snake_control.gaits.LateralUndulation`,
:class:`~snake_control.joint_tracking.JointTracking`,
:class:`~snake_control.heading.HeadingController`): their defaults, the paper's, are the
tree's. The guidance's defaults are those of :class:`~snake_control.guidance.LOSGuidance`,
:class:`~snake_control.guidance.IntegralLOS` and :class:`~snake_control.paths.Waypoints`.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass, field

from snake_pin import Snake
from snake_pin.errors import SnakePinError

from ..errors import ExperimentError
from ..gaits import LateralUndulation
from ..guidance import IntegralLOS, LOSGuidance
from ..heading import HeadingController
from ..joint_pd import SerpenoidPD
from ..joint_tracking import JointTracking
from ..path_following import PathFollowingController
from ..paths import Path, Waypoints, parse_path, path_from_dict
from ._check import bounded_path, choice, flag, number, renamed, shorten, shown
from .obstacle_controller import ObstacleAidedConfig

__all__ = ["CONTROLLER_KINDS", "GUIDANCE_KINDS", "ControllerConfig", "GuidanceConfig"]

#: The controllers a run can use: the paper's path following (gait, tracking, heading,
#: guidance), Liljebäck 2010's obstacle-aided controller, and its open-loop serpenoid
#: through the saturated PD (99).
CONTROLLER_KINDS = ("path_following", "obstacle_aided", "serpenoid")

#: The guidance laws: "los" (26) and "ilos" (integral LOS).
GUIDANCE_KINDS = ("los", "ilos")

_DEFAULT_PATH = "line:0,0,1,0"  # the paper's: the world x-axis, travelled in +x


def _path(value) -> Path:
    """A Path from a Path, its command-line text, or its ``describe()`` (a mapping, as a
    trajectory records it, or its JSON text)."""
    if isinstance(value, Path):
        return value
    key = "controller.guidance.path"
    if isinstance(value, Mapping):
        try:
            return path_from_dict(dict(value))
        except (SnakePinError, ValueError, TypeError) as exc:
            message = f"invalid {key}={shown(value)}: {shorten(str(exc))}"
            raise ExperimentError(message, key) from None
    if not isinstance(value, str):
        raise ExperimentError(
            f"{key} must be a path text like 'circle:0,0,2', got {shown(value)}", key
        )
    bounded_path(key, value)
    try:
        if value.lstrip().startswith("{"):
            return path_from_dict(json.loads(value))
        return parse_path(value)
    except (SnakePinError, ValueError, TypeError, KeyError) as exc:
        raise ExperimentError(f"invalid {key}={shown(value)}: {shorten(str(exc))}", key) from None


@dataclass(frozen=True)
class GuidanceConfig:
    """The guidance law and its path.

    Attributes:
        kind: "los" (26) or "ilos" (integral LOS).
        look_ahead: Delta [m] (> 0).
        sigma: The ILOS integral gain [m/s] (>= 0; None: IntegralLOS's default); ignored
            by "los".
        path: A :class:`snake_control.paths.Path`, its text (``line:X,Y,DX,DY``,
            ``circle:X,Y,R[,cw]``, ``waypoints:X,Y;...``, ``spline:...``) or its
            ``describe()`` record (a mapping or its JSON text).
        accept_radius: Way-point circle of acceptance [m] (> 0; None: the path's own, set
            to it on a way-point path); ignored by another path, likewise ``loop``.
        loop: Start the way-points again after the last one (None: the path's own).
    """

    kind: str = "los"
    look_ahead: float = LOSGuidance.look_ahead  # [m]
    sigma: float | None = None  # [m/s]
    path: str | Path = _DEFAULT_PATH
    accept_radius: float | None = None  # [m]
    loop: bool | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        choice("controller.guidance.kind", self.kind, GUIDANCE_KINDS)
        set_(self, "look_ahead", number("controller.guidance.look_ahead", self.look_ahead,
                                        "m", positive=True))  # fmt: skip
        if self.sigma is not None:
            set_(self, "sigma", number("controller.guidance.sigma", self.sigma, "m/s",
                                       nonneg=True))  # fmt: skip
        if self.accept_radius is not None:
            radius = number("controller.guidance.accept_radius", self.accept_radius, "m",
                            positive=True)  # fmt: skip
            set_(self, "accept_radius", radius)
        if self.loop is not None:
            set_(self, "loop", flag("controller.guidance.loop", self.loop))
        if not isinstance(self.path, str) or self.path.lstrip().startswith("{"):
            set_(self, "path", _path(self.path))  # a record is kept as the Path it describes
        path = self.build().path  # the path and the law are valid
        if isinstance(path, Waypoints):  # the values the run uses: equal runs compare equal
            set_(self, "accept_radius", path.accept_radius)
            set_(self, "loop", path.loop)

    def path_object(self) -> Path:
        """The path, with ``accept_radius`` and ``loop`` applied to way-points."""
        path = _path(self.path)
        if isinstance(path, Waypoints):
            changes: dict = {}
            if self.accept_radius is not None:
                changes["accept_radius"] = self.accept_radius
            if self.loop is not None:
                changes["loop"] = self.loop
            if changes:
                path = dataclasses.replace(path, **changes)
        return path

    def build(self) -> LOSGuidance:
        """The :class:`LOSGuidance` or :class:`IntegralLOS` on :meth:`path_object`."""
        path = self.path_object()
        try:
            if self.kind == "ilos":
                sigma = IntegralLOS.integral_gain if self.sigma is None else self.sigma
                return IntegralLOS(look_ahead=self.look_ahead, integral_gain=sigma, path=path)
            return LOSGuidance(look_ahead=self.look_ahead, path=path)
        except SnakePinError as exc:
            raise renamed(exc, "controller.guidance", self.kind) from None


_NODES = {"gait": LateralUndulation, "tracking": JointTracking, "heading": HeadingController}


@dataclass(frozen=True)
class ControllerConfig:
    """The controller: by default the paper's path following, gait (23), joint tracking
    (24), heading (29)/(32) and guidance (26), with the paper's Section VI values.

    Attributes:
        kind: One of :data:`CONTROLLER_KINDS`: "path_following" (the nodes gait,
            tracking, heading, guidance), "obstacle_aided" (the node obstacle_aided) or
            "serpenoid" (the node serpenoid). The nodes of the other kinds are kept but not
            built.
        gait: Lateral undulation alpha [rad], omega [rad/s], delta [rad].
        tracking: Joint tracking k_p [1/s^2], k_d [1/s].
        heading: Head-angle k_theta_p [1/s^2], k_theta_d [1/s], wrap.
        guidance: The guidance law and its path.
        obstacle_aided: Liljebäck 2010's Section VII controller (VIII-B's values).
        serpenoid: The open-loop serpenoid (99) through the PD (81) (VIII-B-2's values).
    """

    kind: str = "path_following"
    gait: LateralUndulation = field(default_factory=LateralUndulation)
    tracking: JointTracking = field(default_factory=JointTracking)
    heading: HeadingController = field(default_factory=HeadingController)
    guidance: GuidanceConfig = field(default_factory=GuidanceConfig)
    obstacle_aided: ObstacleAidedConfig = field(default_factory=ObstacleAidedConfig)
    serpenoid: SerpenoidPD = field(default_factory=SerpenoidPD)

    def __post_init__(self) -> None:
        choice("controller.kind", self.kind, CONTROLLER_KINDS)
        nodes = (*_NODES.items(), ("guidance", GuidanceConfig),
                 ("obstacle_aided", ObstacleAidedConfig), ("serpenoid", SerpenoidPD))  # fmt: skip
        for name, cls in nodes:
            value = getattr(self, name)
            if not isinstance(value, cls):
                raise ExperimentError(
                    f"controller.{name} must be a {cls.__name__}, got {shown(value)}",
                    f"controller.{name}",
                )

    def build(self, model: Snake):
        """The controller of :attr:`kind` on ``model`` (the controller's model): a
        :class:`PathFollowingController`, an ObstacleAidedController or the SerpenoidPD."""
        if self.kind == "obstacle_aided":
            return self.obstacle_aided.build(model)
        if self.kind == "serpenoid":
            return self.serpenoid
        return PathFollowingController(
            model,
            gait=self.gait,
            tracking=self.tracking,
            heading=self.heading,
            guidance=self.guidance.build(),
        )
