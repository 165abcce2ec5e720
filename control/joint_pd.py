"""The saturated joint PD (80)-(81) of Liljebäck et al. (T-RO 2010) and the open-loop
serpenoid gait (99) that drives it in Sections VIII-A and VIII-B-2.

Joint i of the notes (phi_i = theta_i - theta_{i+1}, i = 1..n-1, link 1 the tail) is the
project's q_i (:mod:`snake_pin.state`), and the notes' torque u_i (link i+1 on link i,
entering the link equations as D^T u) is the project's tau_i on q_i: with theta = H [q;
theta_N] the generalised force of D^T u is H^T D^T u = [u; 0], since D H = [I, 0]. So

    phi_bar_i,ref = max(min(phi_i,ref, phi_max), -phi_max)              (80)
    tau_i = u_i = k_P (phi_bar_i,ref - phi_i) - k_D phidot_i             (81)

and u_i > 0 accelerates q_i up (``tests/control/test_obstacle_aided.py`` checks it on
``Snake.forward_dynamics``). Units: SI with angles in radians (ambiguity 15 of the notes).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from snake_pin import Controller, ControlOutput, StateLayout
from snake_pin.controller import CompiledLaw
from snake_pin.errors import ControllerError

__all__ = ["JointPD", "SerpenoidPD", "finite_number", "positive_number"]


def finite_number(name: str, value, unit: str) -> float:
    """``value`` as a finite float, or ControllerError naming ``name`` [unit]."""
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise ControllerError(f"{name} must be a number [{unit}], got {value!r}")
    try:
        value = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ControllerError(f"{name} must be a finite number [{unit}], got {value!r}") from None
    if not math.isfinite(value):
        raise ControllerError(f"{name} must be finite [{unit}], got {value}")
    return value


def positive_number(name: str, value, unit: str, *, zero: bool = False) -> float:
    """``value`` as a finite float > 0 (>= 0 with ``zero``), or ControllerError (NaN fails)."""
    value = finite_number(name, value, unit)
    if not (value > 0 or (zero and value == 0)):
        raise ControllerError(f"{name} must be {'>=' if zero else '>'} 0 [{unit}], got {value}")
    return value


@dataclass(frozen=True)
class JointPD:
    """The saturated joint PD (80)-(81), without a velocity reference.

    Attributes:
        k_p: Proportional gain k_P [N m/rad] (> 0).
        k_d: Derivative gain k_D [N m s/rad] (>= 0).
        phi_max: Saturation phi_max of the references [rad] (> 0), or None (no saturation).
    """

    k_p: float = 20.0  # [N m/rad]
    k_d: float = 5.0  # [N m s/rad]
    phi_max: float | None = None  # [rad]

    def __post_init__(self) -> None:
        object.__setattr__(self, "k_p", positive_number("k_p", self.k_p, "N m/rad"))
        object.__setattr__(self, "k_d", positive_number("k_d", self.k_d, "N m s/rad", zero=True))
        if self.phi_max is not None:
            object.__setattr__(self, "phi_max", positive_number("phi_max", self.phi_max, "rad"))

    def saturate(self, phi_ref: np.ndarray) -> np.ndarray:
        """phi_bar_ref (80) [rad] of references phi_ref [rad] (any shape)."""
        if self.phi_max is None:
            return np.asarray(phi_ref, dtype=float)
        return np.clip(phi_ref, -self.phi_max, self.phi_max)

    def torques(self, phi_ref: np.ndarray, phi: np.ndarray, phi_dot: np.ndarray) -> np.ndarray:
        """u (81) [N m] from the raw references phi_ref [rad] (saturated here), the joint
        angles phi [rad] and rates phi_dot [rad/s] (any matching shape, last axis joints)."""
        return self.k_p * (self.saturate(phi_ref) - phi) - self.k_d * phi_dot


@dataclass(frozen=True)
class SerpenoidPD(Controller):
    """Open-loop serpenoid gait (99) through the saturated PD (81).

    phi_i,ref(t) = alpha sin(omega t + (i - 1) delta + phase), i = 1..n-1 (joint 1 at the
    tail), and tau = u of (80)-(81). Stateless (no z); it fits any number of links. The
    defaults are those of VIII-B-2 (alpha = 40 deg, omega = 40 deg/s, delta = 40 deg,
    k_P = 20, k_D = 5, no saturation); VIII-A uses omega = 80 deg/s, delta = 50 deg.

    Attributes:
        alpha: Amplitude [rad] (>= 0).
        omega: Angular frequency [rad/s].
        delta: Phase shift between consecutive joints [rad].
        k_p: PD gain k_P [N m/rad] (> 0).
        k_d: PD gain k_D [N m s/rad] (>= 0).
        phi_max: Saturation (80) [rad] (> 0), or None.
        phase: Phase of joint 1 at t = 0 [rad] (not in (99), which has 0: see ambiguity 17
            of the notes for VIII-A's start at omega t ~ 270 deg).

    Example:
        >>> gait = SerpenoidPD()
        >>> gait.references(0.0, n_joints=3).shape
        (3,)
    """

    alpha: float = math.radians(40.0)  # [rad]
    omega: float = math.radians(40.0)  # [rad/s]
    delta: float = math.radians(40.0)  # [rad]
    k_p: float = 20.0  # [N m/rad]
    k_d: float = 5.0  # [N m s/rad]
    phi_max: float | None = None  # [rad]
    phase: float = 0.0  # [rad]

    def __post_init__(self) -> None:
        object.__setattr__(self, "alpha", positive_number("alpha", self.alpha, "rad", zero=True))
        for name, unit in (("omega", "rad/s"), ("delta", "rad"), ("phase", "rad")):
            object.__setattr__(self, name, finite_number(name, getattr(self, name), unit))
        pd = JointPD(self.k_p, self.k_d, self.phi_max)  # validates the gains
        for name in ("k_p", "k_d", "phi_max"):
            object.__setattr__(self, name, getattr(pd, name))

    @property
    def pd(self) -> JointPD:
        """The joint PD (80)-(81) with this controller's gains."""
        return JointPD(self.k_p, self.k_d, self.phi_max)

    def references(self, t, n_joints: int) -> np.ndarray:
        """phi_ref (99) [rad], unsaturated, at time(s) t [s]: (n_joints,) or (T, n_joints)."""
        t = np.asarray(t, dtype=float)
        i = np.arange(n_joints)  # i - 1 of the notes
        return self.alpha * np.sin(self.omega * t[..., None] + i * self.delta + self.phase)

    def compiled_law(self) -> CompiledLaw:
        """The law of :meth:`control` on its typed record
        (:class:`~snake_control.obstacle_kernels.SerpenoidLaw`); it reads no model."""
        from .obstacle_kernels import SerpenoidLaw

        phi_max = math.inf if self.phi_max is None else self.phi_max
        record = SerpenoidLaw(self.alpha, self.omega, self.delta, self.phase, self.k_p,
                              self.k_d, phi_max)  # fmt: skip
        return CompiledLaw(record, None)

    def control(self, t: float, x: np.ndarray, xdot: np.ndarray, z: np.ndarray) -> ControlOutput:
        """Joint torques tau = u (81) [N m] at time t [s]; no controller state."""
        layout = StateLayout(len(x) - 2)
        q, qdot = layout.joint_angles(x), layout.joint_angles(xdot)
        tau = self.pd.torques(self.references(t, layout.n_joints), q, qdot)
        return ControlOutput(tau, np.zeros(0))

    def signals_batch(
        self, t: np.ndarray, x: np.ndarray, xdot: np.ndarray, z: np.ndarray
    ) -> dict[str, np.ndarray]:
        """phi_ref (99) and its saturation phi_bar_ref (80) [rad] and tau (81) [N m], each
        (T, N-1), at the sample times t (T,) [s] of states x, xdot (T, N+2)."""
        x, xdot = np.atleast_2d(x), np.atleast_2d(xdot)
        layout = StateLayout(x.shape[1] - 2)
        phi_ref = self.references(t, layout.n_joints)
        pd = self.pd
        tau = pd.torques(phi_ref, layout.joint_angles(x), layout.joint_angles(xdot))
        return {"phi_ref": phi_ref, "phi_ref_saturated": pd.saturate(phi_ref), "tau": tau}

    def describe(self) -> dict:
        """The parameters (SI, radians) as a JSON-friendly dict."""
        return {"type": type(self).__name__, **asdict(self)}
