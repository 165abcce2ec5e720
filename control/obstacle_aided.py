"""The hybrid obstacle-aided controller of Liljebäck et al. (T-RO 2010), Section VII.

Equation numbers are those of ``OBSTACLES.md`` (the reading notes of the paper), Sec. 4.
Joint i of the notes (phi_i = theta_i - theta_{i+1}, link 1 the tail) is the project's
q_i, and the notes' u_i is the project's tau_i (see :mod:`snake_control.joint_pd`).

* **Leader-follower (71)-(74).** Delta y = y_n - p_y (71) from the link angles alone;
  the head-link reference theta_n,ref in {theta_left, theta_right} switches when Delta y
  leaves [-Delta y_max, Delta y_max] (72), (83); phi_{n-1},ref = theta_{n-1} -
  theta_n,ref (73); phi_i,ref(t) = phi_{n-1}(t - (n - i - 1) Delta t), Delta t = 2l / v_ref
  (74), the MEASURED head joint angle delayed, read from a :class:`DelayLine` in z
  (its pre-fill is ambiguity 11's: phi_{n-1}(-(n-i-1) Delta t) = phi_i(0); it records
  in both modes).
* **Jam detection (84)-(86).** Joint i is off its reference when |phi_i - phi_bar_i,ref| >
  Delta phi_max with the SATURATED leader-follower reference (ambiguity 13); the robot is
  jammed when two or more joints are; a jam lasting t_jam,max starts a resolution of
  t_resolution,max.
* **Jam resolution (75)-(79).** phi_{n-1},ref = phi_{n-1}; phi_i,ref = phi_i +
  k_theta (-f_jam,i cos theta_i + f_jam,i+1 cos theta_{i+1}) with the current phi, theta
  (ambiguity 14) and f_jam the signed contact forces (ambiguity 6) measured at the jump
  that started it.
* **PD (80)-(81)** on the reference of the mode, saturated at phi_max.
* **Hybrid state (82)** in z: theta_n_ref [rad], f_jam (N) [N], jam, the timer tau [s]
  (here ``timer``: the only flowing entry, zdot = 1 (91)), the mode z in {0, 1} (here
  ``mode``), then the delay line. :meth:`ObstacleAidedController.jump` applies the jump
  map (88)-(89) on D_c (87), checked after every accepted step (ambiguity 16: a switch is
  late by at most one solver step; ``max_step`` bounds it), and records the delay line.

Defaults: Section VIII-B (n = 10, 2l = 0.14 m; theta_left/right = +-50 deg, Delta y_max =
0.14 m, v_ref = 0.2 m/s, Delta phi_max = 20 deg, t_jam,max = t_resolution,max = 0.5 s,
k_theta = 0.05 rad/N, phi_max = 50 deg, k_P = 20 N m/rad, k_D = 5 N m s/rad), SI with
radians (ambiguity 15); initial state of ambiguity 12 (z = 0, jam = 0, tau = 0,
f_jam = 0, theta_n,ref = theta_right).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np

from snake_pin import Controller, ControlOutput, Measurements, Snake, StateLayout
from snake_pin.controller import CompiledLaw
from snake_pin.errors import ControllerError

from .delay_line import DelayLine
from .joint_pd import JointPD, SerpenoidPD, finite_number, positive_number
from .obstacle_kernels import (
    ObstacleAidedLaw,
    head_offset,
    jammed_count,
    obstacle_aided_law,
    supervisor_sets,
)

__all__ = [
    "JamDetection",
    "JamResolution",
    "JointPD",
    "LeaderFollower",
    "ObstacleAidedController",
    "ObstacleAidedLayout",
    "SerpenoidPD",
    "delta_y",
]

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class LeaderFollower:
    """Parameters of the leader-follower scheme (71)-(74).

    Attributes:
        theta_left: Head-link reference steering left [rad] (0 < theta_left <= pi).
        theta_right: Head-link reference steering right [rad] (-pi <= theta_right < 0).
        delta_y_max: Lateral head offset that switches the reference [m] (> 0).
        v_ref: Backward propagation speed of the head's shape [m/s] (> 0); the delay per
            joint is Delta t = 2l / v_ref.
        start: The initial head reference, ``"right"`` (ambiguity 12) or ``"left"``.
    """

    theta_left: float = 50.0 * _DEG  # [rad]
    theta_right: float = -50.0 * _DEG  # [rad]
    delta_y_max: float = 0.14  # [m]
    v_ref: float = 0.2  # [m/s]
    start: str = "right"

    def __post_init__(self) -> None:
        left = finite_number("theta_left", self.theta_left, "rad")
        right = finite_number("theta_right", self.theta_right, "rad")
        if not (0 < left <= math.pi) or not (-math.pi <= right < 0):
            raise ControllerError(
                f"theta_left must be in (0, pi] and theta_right in [-pi, 0) [rad], got "
                f"{left} and {right}"
            )
        object.__setattr__(self, "theta_left", left)
        object.__setattr__(self, "theta_right", right)
        object.__setattr__(self, "delta_y_max",
                           positive_number("delta_y_max", self.delta_y_max, "m"))  # fmt: skip
        object.__setattr__(self, "v_ref", positive_number("v_ref", self.v_ref, "m/s"))
        if self.start not in ("left", "right"):
            raise ControllerError(f"start must be 'left' or 'right', got {self.start!r}")


@dataclass(frozen=True)
class JamDetection:
    """Parameters of the jam detection (84)-(86).

    Attributes:
        delta_phi_max: Joint error beyond which a joint counts as jammed [rad] (> 0).
        t_jam_max: How long a jam lasts before a resolution starts [s] (> 0).
        t_resolution_max: How long a resolution lasts [s] (> 0).
    """

    delta_phi_max: float = 20.0 * _DEG  # [rad]
    t_jam_max: float = 0.5  # [s]
    t_resolution_max: float = 0.5  # [s]

    def __post_init__(self) -> None:
        for name, unit in (("delta_phi_max", "rad"), ("t_jam_max", "s"),
                           ("t_resolution_max", "s")):  # fmt: skip
            object.__setattr__(self, name, positive_number(name, getattr(self, name), unit))


@dataclass(frozen=True)
class JamResolution:
    """Parameter of the jam resolution (77)-(79).

    Attributes:
        k_theta: Gradient gain k_theta [rad/N] (>= 0; 0 leaves the references at phi).
    """

    k_theta: float = 0.05  # [rad/N]

    def __post_init__(self) -> None:
        k_theta = positive_number("k_theta", self.k_theta, "rad/N", zero=True)
        object.__setattr__(self, "k_theta", k_theta)


def delta_y(theta: np.ndarray, half_length: float) -> np.ndarray:
    """Delta y = y_n - p_y (71) [m]: sum_{j=1}^{n-1} (l / n) j (sin theta_j + sin
    theta_{j+1}), for link angles theta (..., n) [rad] (tail first) of identical links of
    half-length l [m]; shape (...)."""
    theta = np.asarray(theta, dtype=float)
    rows = theta.reshape(-1, theta.shape[-1])
    out = np.array([head_offset(np.ascontiguousarray(r), float(half_length)) for r in rows])
    return out.reshape(theta.shape[:-1])


class ObstacleAidedLayout(NamedTuple):
    """Where each part of the hybrid state (82) sits in z (N links).

    Attributes:
        theta_n_ref: Index of theta_n,ref [rad].
        f_jam: Slice of f_jam (N) [N], signed along each link's local +y, tail first.
        jam: Index of jam (0 or 1).
        timer: Index of the timer tau [s].
        mode: Index of the mode z (0 leader-follower, 1 jam resolution).
        history: Slice of the delay line of phi_{n-1} (:class:`DelayLine`).
    """

    theta_n_ref: int
    f_jam: slice
    jam: int
    timer: int
    mode: int
    history: slice

    @classmethod
    def of(cls, n_links: int, history_size: int) -> ObstacleAidedLayout:
        """The layout for N links and a delay line of ``history_size`` entries."""
        n = n_links
        return cls(0, slice(1, 1 + n), 1 + n, 2 + n, 3 + n, slice(4 + n, 4 + n + history_size))


class ObstacleAidedController(Controller):
    """The hybrid controller of Section VII: leader-follower, jam detection, jam resolution,
    saturated PD. It reads the plant's measured contact forces (``reads_measurements``).

    Args:
        n_links: Number of links N (>= 3), identical links.
        link_length: Full link length 2l [m] (> 0).
        leader: :class:`LeaderFollower` parameters.
        detection: :class:`JamDetection` parameters.
        resolution: :class:`JamResolution` parameters.
        pd: :class:`JointPD` gains and saturation (default k_P = 20, k_D = 5, phi_max =
            50 deg).
        history_dt: Grid interval h of the delay line [s], 0 < h <= Delta t / 2 (default
            Delta t / 4 = 0.175 s with the defaults; its error: :mod:`.delay_line`).

    Example:
        >>> ctrl = ObstacleAidedController()
        >>> z0 = ctrl.initial_state()
    """

    reads_measurements = True

    def __init__(self, n_links: int = 10, link_length: float = 0.14,
                 leader: LeaderFollower | None = None, detection: JamDetection | None = None,
                 resolution: JamResolution | None = None, pd: JointPD | None = None,
                 history_dt: float | None = None):  # fmt: skip
        if isinstance(n_links, bool) or not isinstance(n_links, (int, np.integer)) or n_links < 3:
            raise ControllerError(f"n_links must be an integer >= 3, got {n_links!r}")
        self.n_links = int(n_links)
        self.link_length = positive_number("link_length", link_length, "m")
        self.leader = LeaderFollower() if leader is None else leader
        self.detection = JamDetection() if detection is None else detection
        self.resolution = JamResolution() if resolution is None else resolution
        self.pd = JointPD(20.0, 5.0, 50.0 * _DEG) if pd is None else pd
        for name, obj, cls in (("leader", self.leader, LeaderFollower),
                               ("detection", self.detection, JamDetection),
                               ("resolution", self.resolution, JamResolution),
                               ("pd", self.pd, JointPD)):  # fmt: skip
            if not isinstance(obj, cls):
                raise ControllerError(f"{name} must be a {cls.__name__}, got {type(obj).__name__}")
        self.layout = StateLayout(self.n_links)
        self.delay = self.link_length / self.leader.v_ref  # Delta t [s]
        h = self.delay / 4 if history_dt is None else history_dt
        h = positive_number("history_dt", h, "s")
        if not (h <= self.delay / 2):
            raise ControllerError(
                f"history_dt must be <= Delta t / 2 = {self.delay / 2:g} s (2l / v_ref / 2), "
                f"got {h}"
            )
        n_j = self.n_links - 1
        self.line = DelayLine(h, (n_j - 1) * self.delay, self.delay, n_j)
        self.z_layout = ObstacleAidedLayout.of(self.n_links, self.line.size)
        self.state_names = (
            "theta_n_ref", *(f"f_jam_{i}" for i in range(1, self.n_links + 1)),
            "jam", "timer", "mode", *self.line.state_names("phi_head"),
        )  # fmt: skip
        self._z_dot = np.zeros(len(self.state_names))
        self._z_dot[self.z_layout.timer] = 1.0  # (91): only the timer flows
        zl = self.z_layout
        phi_max = math.inf if self.pd.phi_max is None else float(self.pd.phi_max)
        self._record = ObstacleAidedLaw(
            self.n_links, zl.theta_n_ref, zl.f_jam.start, zl.mode, zl.history.start,
            int(self.line.n_samples), float(self.line.dt), float(self.delay),
            float(self.resolution.k_theta), float(self.pd.k_p), float(self.pd.k_d), phi_max,
            zl.jam, zl.timer, float(self.half_length),
        )  # fmt: skip

    @classmethod
    def for_snake(cls, snake: Snake, **kwargs) -> ObstacleAidedController:
        """The controller for a snake of identical links (N and 2l read off it)."""
        lengths = np.asarray(snake.link_lengths, dtype=float)
        if not np.allclose(lengths, lengths[0], rtol=1e-12, atol=0.0):
            raise ControllerError(f"the controller needs identical links, got lengths {lengths}")
        return cls(snake.n_links, float(lengths[0]), **kwargs)

    @property
    def half_length(self) -> float:
        """Half link length l [m]."""
        return 0.5 * self.link_length

    def initial_state(self, x0=None, xdot0=None) -> np.ndarray:
        """z(0) of ambiguity 12 (mode 0, jam 0, tau 0, f_jam 0, theta_n,ref = theta_right
        unless ``leader.start`` says left) with the delay line pre-filled from x0 (and
        xdot0) if given (ambiguity 11). Without x0 (what ``simulate`` asks for) the line is
        primed by the first :meth:`jump` from the state after the first accepted step
        (error |phi(t_1) - phi(0)|, ~0 for a start at rest and LSODA's tiny first step);
        until then the references read the current shape as the pre-fill."""
        z = np.zeros(len(self.state_names))
        lead = self.leader
        z[self.z_layout.theta_n_ref] = (
            lead.theta_right if lead.start == "right" else lead.theta_left
        )
        if x0 is None:
            z[self.z_layout.history] = self.line.unprimed()
            return z
        q = self.layout.joint_angles(np.asarray(x0, dtype=float))
        rate = 0.0 if xdot0 is None else float(self.layout.joint_angles(np.asarray(xdot0))[-1])
        z[self.z_layout.history] = self.line.primed(q[::-1], q[-1], rate)
        return z

    # -- the laws ----------------------------------------------------------------------
    def delta_y(self, x: np.ndarray) -> np.ndarray:
        """Delta y (71) [m] of states x (..., N+2)."""
        return delta_y(self.layout.link_angles(x), self.half_length)

    def references(self, t: float, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """phi_ref [rad] (N-1,) of the active mode (92), unsaturated: (73)-(74) in mode 0,
        (79) in mode 1."""
        return self._law(t, x, np.zeros_like(x), z)[0]

    def _law(self, t, x, xdot, z) -> tuple[np.ndarray, np.ndarray]:
        n_j = self.layout.n_joints
        ref, tau = np.empty(n_j), np.empty(n_j)
        obstacle_aided_law(float(t), np.asarray(x, dtype=float), np.asarray(xdot, dtype=float),
                           np.asarray(z, dtype=float), self._record, ref, tau)  # fmt: skip
        return ref, tau

    def jammed_joints(self, q: np.ndarray, phi_ref: np.ndarray) -> int:
        """How many joints q (N-1,) [rad] are off their saturated reference (from the raw
        phi_ref (N-1,) [rad]) by more than Delta phi_max (84); jammed iff two or more."""
        return int(jammed_count(np.asarray(q, dtype=float), np.asarray(phi_ref, dtype=float),
                                self._record.phi_max, self.detection.delta_phi_max))  # fmt: skip

    def compiled_law(self) -> CompiledLaw:
        """The law of :meth:`control` (which reads no measurement) on its typed record
        (:class:`~snake_control.obstacle_kernels.ObstacleAidedLaw`); it reads no model."""
        return CompiledLaw(self._record, None)

    def control(self, t: float, x: np.ndarray, xdot: np.ndarray, z: np.ndarray,
                measurements: Measurements | None = None) -> ControlOutput:  # fmt: skip
        """u = kappa(x, eta) (92) [N m] and zdot (91); the measurements are not used here
        (only the jump map reads f_c)."""
        _, tau = self._law(t, x, xdot, z)
        return ControlOutput(tau, self._z_dot.copy())

    def supervisor_jump(self, x: np.ndarray, z: np.ndarray, t: float,
                        contact_force: np.ndarray) -> np.ndarray | None:  # fmt: skip
        """The jump map G_c (88)-(89) if (x, eta) is in D_c (87), else None; the delay line
        is not touched. ``contact_force`` (N,) [N] is the signed measured f_c."""
        zl, det, lead = self.z_layout, self.detection, self.leader
        in_dir, in_jam, in_res, dy = supervisor_sets(
            float(t), np.asarray(x, dtype=float), np.asarray(z, dtype=float), self._record,
            lead.theta_left, lead.delta_y_max, det.delta_phi_max, det.t_jam_max,
            det.t_resolution_max,
        )  # fmt: skip
        mode, jam = z[zl.mode] > 0.5, z[zl.jam] > 0.5
        if not (in_dir or in_jam or in_res):
            return None
        z = np.array(z, dtype=float)
        if in_dir:
            z[zl.theta_n_ref] = lead.theta_left if dy < -lead.delta_y_max else lead.theta_right
        z[zl.f_jam] = contact_force
        z[zl.jam] = 1.0 if (in_jam and not jam) else (0.0 if (in_jam or in_res) else float(jam))
        if in_jam or in_res:
            z[zl.timer] = 0.0
        z[zl.mode] = 1.0 if (in_res and not mode) else 0.0
        return z

    def jump(self, t: float, x: np.ndarray, xdot: np.ndarray, z: np.ndarray,
             measurements: Measurements | None = None) -> np.ndarray | None:  # fmt: skip
        """After an accepted step at t [s]: the controller's jump G_c (88)-(89) where
        (x, eta) is in D_c, and the delay line's record of the measured phi_{n-1}; the
        new z, or None if neither changed.

        Raises:
            ControllerError: ``measurements`` missing or its contact force not (N,) finite.
        """
        force = self._contact_force(measurements)
        lay, zl = self.layout, self.z_layout
        new = self.supervisor_jump(x, z, t, force)
        head, rate = float(lay.joint_angles(x)[-1]), float(lay.joint_angles(xdot)[-1])
        part: np.ndarray = z[zl.history]
        primed: np.ndarray | None = None
        if self.line.newest(part) < 0:  # ambiguity 11's pre-fill from the current shape
            part = primed = self.line.primed(lay.joint_angles(x)[::-1], head, rate)
        recorded = self.line.record(part, t, head, rate)
        changed = recorded if recorded is not None else primed
        if changed is None:
            return new
        new = np.array(z, dtype=float) if new is None else new
        new[zl.history] = changed
        return new

    def _contact_force(self, measurements) -> np.ndarray:
        if not isinstance(measurements, Measurements):
            raise ControllerError(
                "ObstacleAidedController reads the plant's contact forces: call jump(..., "
                f"measurements=snake_pin.Measurements(contact_force)), got {measurements!r}"
            )
        force = np.asarray(measurements.contact_force, dtype=float)
        if force.shape != (self.n_links,) or not np.all(np.isfinite(force)):
            raise ControllerError(
                f"measurements.contact_force must be {self.n_links} finite forces [N], got "
                f"{measurements.contact_force!r}"
            )
        return force

    # -- records -----------------------------------------------------------------------
    def signals_batch(
        self, t: np.ndarray, x: np.ndarray, xdot: np.ndarray, z: np.ndarray
    ) -> dict[str, np.ndarray]:
        """Named signals at the sample times t (T,) [s] from the recorded x, xdot (T, N+2)
        and z (T, n_z). They are what the controller computed, but for the measured contact
        force, which it cannot see here (the trajectory's contact record has it): f_jam is
        the value held in z.

        Returns:
            theta_n_ref [rad], mode, jam, timer (tau of (82)) [s], delta_y [m] (T,);
            jammed_joints (T,) (how many joints are off their saturated reference by more
            than Delta phi_max; meaningful in mode 0); phi_ref and phi_ref_saturated [rad]
            of the active mode, tau (the torques u (81), as every controller's) [N m]
            (T, N-1); f_jam [N] (T, N).
        """
        t = np.asarray(t, dtype=float)
        x, xdot = np.atleast_2d(x), np.atleast_2d(xdot)
        z = np.asarray(z, dtype=float).reshape(len(t), -1)
        zl, lay = self.z_layout, self.layout
        phi_ref = np.array(
            [self.references(ti, xi, zi) for ti, xi, zi in zip(t, x, z, strict=True)]
        )
        phi_ref = phi_ref.reshape(len(t), lay.n_joints)
        q = lay.joint_angles(x)
        jammed = [float(self.jammed_joints(qi, ri)) for qi, ri in zip(q, phi_ref, strict=True)]
        return {
            "theta_n_ref": z[:, zl.theta_n_ref].copy(),
            "mode": z[:, zl.mode].copy(),
            "jam": z[:, zl.jam].copy(),
            "timer": z[:, zl.timer].copy(),
            "delta_y": self.delta_y(x),
            "jammed_joints": np.array(jammed),
            "phi_ref": phi_ref,
            "phi_ref_saturated": self.pd.saturate(phi_ref),
            "tau": self.pd.torques(phi_ref, q, lay.joint_angles(xdot)),
            "f_jam": z[:, zl.f_jam].copy(),
        }

    def describe(self) -> dict:
        """The parameters (SI, radians) as a JSON-friendly dict."""
        return {
            "type": type(self).__name__,
            "n_links": self.n_links,
            "link_length": self.link_length,
            "leader": asdict(self.leader),
            "detection": asdict(self.detection),
            "resolution": asdict(self.resolution),
            "pd": asdict(self.pd),
            "history_dt": self.line.dt,
        }
