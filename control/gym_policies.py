"""What the Gymnasium environment (snake_control.gym_env) runs and compares with.

The controllers one environment step integrates (:class:`HeldTorque`, the torque mode's
zero-order hold; :class:`GaitController`, the gait mode's tracking law), and the
model-based baseline policies: :class:`PaperTorquePolicy` (the paper's controller as a
torque-mode policy) and :class:`LOSGaitPolicy` (the paper's gait steered by the LOS
reference, gait mode).
"""

from __future__ import annotations

import math

import numpy as np

from snake_pin import Controller, ControlOutput, Snake
from snake_pin.controller import CompiledLaw

from .errors import GymEnvError
from .gym_laws import GaitLaw, HeldTorqueLaw, gait_law
from .heading import wrap_angles

__all__ = ["GaitController", "HeldTorque", "LOSGaitPolicy", "PaperTorquePolicy"]


class HeldTorque(Controller):
    """Joint torques held constant (zero-order hold): a :class:`snake_pin.Controller`.

    Args:
        tau: The torques (N - 1,) [N m].
    """

    state_names: tuple[str, ...] = ()

    def __init__(self, tau):
        self.tau = np.array(tau, dtype=float)
        self.n_links = len(self.tau) + 1
        self._z_dot = np.zeros(0)

    def initial_state(self) -> np.ndarray:
        return np.zeros(0)

    def control(self, t, x, xdot, z) -> ControlOutput:
        return ControlOutput(self.tau, self._z_dot)

    def compiled_law(self) -> CompiledLaw:
        """:func:`~snake_control.gym_laws.held_torque_law` on ``tau`` (no model)."""
        return CompiledLaw(HeldTorqueLaw(self.tau), None)


class GaitController(Controller):
    """Lateral undulation with fixed parameters tracked through the partial linearisation.

    q_ref_i = alpha sin(phase0 + omega t + (i - 1) delta) + offset; vartheta of (24) with
    ``tracking``; tau = ``model.joint_torques(x, xdot, vartheta)`` (14), clipped to
    +- the smaller of ``torque_limit`` and ``tracking.torque_limit`` (the environment's
    actuators and the tracking's own limit, if any). Its one state is the joints' work
    E = int sum_i tau_i qdot_i dt [J].

    Args:
        model: The Snake whose partial linearisation gives the torques.
        alpha: Amplitude [rad]; omega: frequency [rad/s]; offset: joint offset [rad].
        phase0: Gait phase at t = 0 [rad]; delta: phase shift between joints [rad].
        tracking: Joint tracking gains; torque_limit: actuator limit [N m].
    """

    state_names = ("work",)

    def __init__(self, model: Snake, alpha, omega, offset, phase0, delta, tracking,
                 torque_limit):  # fmt: skip
        self.model = model
        self.n_links = model.n_links
        self.alpha, self.omega, self.offset = float(alpha), float(omega), float(offset)
        self.phase = float(phase0) + float(delta) * np.arange(model.n_joints)
        gains = (float(tracking.k_p), float(tracking.k_d))
        limit = min(float(torque_limit), tracking.limit)
        self._law = GaitLaw(self.alpha, self.omega, self.offset, self.phase, *gains, limit)

    def initial_state(self) -> np.ndarray:
        return np.zeros(1)

    def control(self, t, x, xdot, z) -> ControlOutput:
        x, xdot = self.model.check_state(x, xdot)
        terms = self.model.dynamics_terms(x, xdot)
        tau, z_dot = gait_law(float(t), x, xdot, self._law, terms.alpha, terms.zeta)
        return ControlOutput(tau, z_dot)

    def compiled_law(self) -> CompiledLaw:
        """:func:`~snake_control.gym_laws.gait_law` on its record and ``model``'s terms."""
        return CompiledLaw(self._law, self.model)


class PaperTorquePolicy:
    """The paper's path-following controller as a torque-mode policy.

    At each period start it evaluates the environment's configured path-following
    controller (``env.run.controller``: the configuration's gait, gains and guidance, on
    the configuration's model of the robot, as ``snake-pin simulate`` builds it) at the
    measured state ``info["t"], info["x"], info["xdot"]`` and its state z = [phi_o,
    phi_o_dot, ...], after its ``jump`` (the way-point switch ``simulate`` makes after a
    step), returns the torques (held by the environment for the period) and advances z by
    one explicit Euler step of its own dynamics, z += T z_dot.

    Args:
        env: A torque-mode :class:`PathFollowingEnv` (or a wrapper of one).

    Example:
        >>> policy = PaperTorquePolicy(env)
        >>> obs, info = env.reset(seed=0); policy.reset()
        >>> obs, r, term, trunc, info = env.step(policy(obs, info))
    """

    def __init__(self, env):
        self.env = env.unwrapped
        if self.env.action_mode != "torque":
            raise GymEnvError("PaperTorquePolicy needs action_mode='torque'", "action_mode")
        self.controller = self.env.run.controller
        self.reset()

    def reset(self) -> None:
        """z = 0 (call at every env.reset)."""
        self.z = self.controller.initial_state()

    def __call__(self, obs, info) -> np.ndarray:
        t, x, xdot = float(info["t"]), info["x"], info["xdot"]
        switched = self.controller.jump(t, x, xdot, self.z)
        if switched is not None:
            self.z = np.asarray(switched, dtype=float)
        out = self.controller.control(t, x, xdot, self.z)
        self.z = self.z + self.env.control_period * np.asarray(out.z_dot)
        return np.array(out.tau, dtype=float)


class LOSGaitPolicy:
    """A gait-mode baseline: the paper's gait, steered by the LOS reference.

    alpha, omega as in the paper (30 deg, pi rad/s) and the joint offset
    phi_o = -k_phi wrap(theta_ref - theta_bar), theta_bar the mean link angle, clipped to
    +-offset_max (the cascaded LOS steering of Liljebaeck et al. 2012, held per period; not
    the paper's dynamic compensator). With q_i = theta_i - theta_{i+1}, a positive offset
    turns the moving snake clockwise, hence the minus sign (measured: k_phi = -0.5 drives
    the paper robot away from the path).

    Args:
        env: A gait-mode :class:`PathFollowingEnv`; k_phi: steering gain [-].
    """

    def __init__(self, env, k_phi: float = 0.5, alpha: float = math.radians(30.0),
                 omega: float = math.pi):  # fmt: skip
        self.env = env.unwrapped
        if self.env.action_mode != "gait":
            raise GymEnvError("LOSGaitPolicy needs action_mode='gait'", "action_mode")
        self.k_phi, self.alpha, self.omega = float(k_phi), float(alpha), float(omega)

    def reset(self) -> None:
        """Nothing to reset (the policy has no state)."""

    def __call__(self, obs, info) -> np.ndarray:
        env = self.env
        x, xdot = info["x"], info["xdot"]
        lay = env.plant.layout
        theta_ref = env.head_angle_reference(x, xdot)
        theta_bar = float(np.mean(lay.link_angles(x)))
        offset = -self.k_phi * float(wrap_angles(theta_ref - theta_bar))
        offset = min(max(offset, -env.offset_max), env.offset_max)
        return np.array([self.alpha, self.omega, offset])
