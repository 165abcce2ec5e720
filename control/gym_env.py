"""A Gymnasium environment: path following on the exact snake_pin plant (issue 14).

``PathFollowingEnv`` puts a planar snake (a shipped design or any
:class:`snake_pin.SnakeDesign`) in an environment (viscous or Coulomb ground, water)
and asks it to follow a path (the x-axis by default). One ``step`` holds the action
for one control period and integrates the PLANT with :func:`snake_pin.simulate`, so
the dynamics are those of every other run of the project.

Importing this module registers ``"snake_pin/PathFollowing-v0"``::

    import gymnasium
    import snake_control.gym_env  # noqa: F401  (registers the id)

    env = gymnasium.make("snake_pin/PathFollowing-v0", design="uniform10")

or, with no import, with Gymnasium's ``module:id`` form (Gymnasium >= 1.0 has no
plugin entry points: it imports the module named before the colon)::

    env = gymnasium.make("snake_control.gym_env:snake_pin/PathFollowing-v0")

Observation (float64, ``2 (N - 1) + 4`` entries, clipped to the Box):

====================  ==========  =====================================================
entries               unit        bound
====================  ==========  =====================================================
q_1..q_{N-1}          rad         [-pi, pi] (wrapped: the configuration is periodic)
qdot_1..qdot_{N-1}    rad/s       +-``rate_bound``
theta_ref - theta_N   rad         [-pi, pi] (the LOS head-angle error, wrapped)
e                     m           +-``max_cross_track`` (signed cross-track error,
                                  positive to the path's left)
e_dot                 m/s         +-``speed_bound``
along-track speed     m/s         +-``speed_bound``
====================  ==========  =====================================================

Actions:

* ``action_mode="torque"``: the joint torques (N - 1,) [N m], clipped to
  +-``torque_limit``, held over the period.
* ``action_mode="gait"``: (alpha [rad], omega [rad/s], offset [rad]) of the lateral
  undulation q_ref_i = alpha sin(phase + (i - 1) delta) + offset, phase' = omega, held
  over the period (the phase runs on continuously from period to period); the paper's
  joint tracking law (24) turns it into vartheta, and the plant's partial linearisation
  (14) into torques, clipped to +-``torque_limit`` (the actuators saturate in both
  modes). Clipped to ``[0, alpha_max] x [0, omega_max] x [-offset_max, offset_max]``.

Reward per step = w_progress * (along-track advance [m]) - w_cross_track * int |e| dt
[m s] - w_energy * int sum_i tau_i qdot_i dt [J] (net mechanical work of the joints over
the step), minus ``termination_penalty`` on a terminating step. The terms are time
integrals, so a return does not depend on the control period. ``info`` holds each term.

Episodes end by truncation at ``episode_length`` [s], or by termination when the plant
diverges (``snake_pin.SimulationError``: ``info["reason"] = "diverged"`` and the
previous observation is returned), when ``|e| > max_cross_track`` (``"off_path"``) or
when a rate leaves its bound (``"state_bound"``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

import snake_pin
from snake_pin import SnakeDesign
from snake_pin.environments import Environment
from snake_pin.errors import SimulationError

from .config import RunConfig
from .errors import ActionError, GymEnvError
from .gaits import MAX_ALPHA, MAX_OMEGA
from .guidance import LOSGuidance
from .gym_observation import REASONS, observation
from .gym_policies import GaitController, HeldTorque, LOSGaitPolicy, PaperTorquePolicy
from .gym_setup import check_initial_state, gym_run, nonnegative, positive
from .joint_tracking import JointTracking

__all__ = [
    "ENV_ID",
    "ActionError",
    "GaitController",
    "GymEnvError",
    "HeldTorque",
    "LOSGaitPolicy",
    "MAX_TRAINING_STEPS",
    "PaperTorquePolicy",
    "PathFollowingEnv",
    "REWARD_WEIGHTS",
    "TRAINING_STEP",
]

#: The registered id.
ENV_ID = "snake_pin/PathFollowing-v0"

#: Default reward weights: progress [1/m], cross-track [1/(m s)], energy [1/J].
REWARD_WEIGHTS = {"progress": 1.0, "cross_track": 0.05, "energy": 0.5}

_TWO_PI = 2.0 * math.pi

#: The RK4 step of the training mode [s] (:attr:`PathFollowingEnv.training_step`): five
#: steps per default control period of 0.05 s.
TRAINING_STEP = 0.01
#: Most RK4 steps per control period in training mode (bounds a step's time).
MAX_TRAINING_STEPS = 10_000


#: Largest bound of a Box (torque_limit, rate_bound, speed_bound, max_cross_track,
#: offset_max): Box.sample() draws uniformly in [-b, b], which overflows for b near 1e308.
MAX_BOUND = 1e12
#: Most control periods in an episode (episode_length / control_period): step counts stay
#: exact integers in float arithmetic (< 2^53).
MAX_EPISODE_STEPS = 10**15


# -- the environment -------------------------------------------------------------------
class PathFollowingEnv(gymnasium.Env):
    """Path following by a planar snake on the exact snake_pin plant.

    See the module docstring for the observation, actions, reward and episode end.

    Args:
        design: A shipped design's name (``"paper"``, ``"uniform10"``, ``"tapered6"``) or
            a :class:`snake_pin.SnakeDesign`: ``robot.design`` of ``config``.
        environment: ``"viscous"``, ``"coulomb"`` or ``"water"`` (``environment.kind`` of
            ``config``, with the configuration's parameters: the same plant as
            ``snake-pin simulate --environment KIND``), or any
            :class:`snake_pin.environments.Environment`, which replaces the plant's
            environment (e.g. ``Water(..., current=(vx, vy))``).
        path: None (the configuration's path: the x-axis, travelled in +x, by default), a
            :class:`snake_control.paths.Path` or its text (``controller.guidance.path``),
            ``(point, direction)`` of a straight line [m], a dict of
            :class:`snake_control.LOSGuidance` arguments (``look_ahead``, ``path`` or
            ``point``/``direction``), or any object with ``cross_track_error(p)``,
            ``along_track(p)`` and the LOS ``terms(p, p_dot)`` (its theta_ref is the
            reference of the head-angle error).
        episode_length: Duration of an episode [s] (truncation).
        control_period: Time the action is held [s] (> 0).
        initial_state: ``(x0, xdot0)``; default the configuration's start (the paper's:
            the straight snake at rest, head angle pi/2, CM at (0, 1) m), perturbed at each
            reset (below).
        init_angle_noise: Half-width of the uniform perturbation of q and theta_N [rad].
        init_position_noise: Half-width of the uniform perturbation of the CM [m].
        action_mode: ``"torque"`` or ``"gait"``.
        torque_limit: Actuator limit [N m] (both modes), <= MAX_BOUND (1e12).
        alpha_max, omega_max, offset_max: Gait action bounds [rad, rad/s, rad], <=
            snake_control.gaits.MAX_ALPHA (1e3), MAX_OMEGA (1e6) and MAX_BOUND.
        delta: Gait phase shift between joints [rad] (gait mode); default
            ``controller.gait.delta`` of ``config``.
        tracking: Joint tracking gains (gait mode); default ``controller.tracking`` of
            ``config`` (the paper's k_p = k_d = 5).
        reward_weights: Overrides of :data:`REWARD_WEIGHTS` (keys progress, cross_track,
            energy).
        termination_penalty: Subtracted from the reward of a terminating step.
        max_cross_track: |e| bound [m]; beyond it the episode terminates.
        rate_bound: Bound of the joint and head rates [rad/s]; speed_bound of the CM
            speeds [m/s]; beyond either the episode terminates (these two and
            max_cross_track <= MAX_BOUND).
        episode_length / control_period: at most MAX_EPISODE_STEPS (1e15) steps.
        method, rtol, atol: The solver of :func:`snake_pin.simulate`; default the
            configuration's ``solver.method``, ``solver.rtol``, ``solver.atol``.
        config: The run's :class:`snake_control.config.RunConfig` (default
            :data:`snake_control.config.PAPER`): robot, environment, the controller's model
            (gait mode and :class:`PaperTorquePolicy` use it), gait delta, tracking,
            guidance and path, start and solver. The shortcuts above are dotted-key
            changes of it (:mod:`snake_control.gym_setup`); ``env.config`` is the result.

    Every bad argument raises GymEnvError naming it (``.parameter``); numbers are real
    floats (bools and strings refused).
    """

    metadata = {"render_modes": []}
    _training_step: float | None = None
    # Both spaces are Boxes (set in __init__); gymnasium.Env declares them as any Space.
    observation_space: spaces.Box
    action_space: spaces.Box

    def __init__(
        self,
        design: str | SnakeDesign | None = None,
        environment: str | Environment | None = None,
        path=None,
        episode_length: float = 60.0,
        control_period: float = 0.05,
        initial_state=None,
        init_angle_noise: float = 0.05,
        init_position_noise: float = 0.05,
        action_mode: str = "torque",
        torque_limit: float = 1.0,
        alpha_max: float = math.pi / 3,
        omega_max: float = 2 * math.pi,
        offset_max: float = math.pi / 4,
        delta: float | None = None,
        tracking: JointTracking | None = None,
        reward_weights: Mapping[str, float] | None = None,
        termination_penalty: float = 1.0,
        max_cross_track: float = 10.0,
        rate_bound: float = 100.0,
        speed_bound: float = 10.0,
        method: str | None = None,
        rtol: float | None = None,
        atol: float | None = None,
        render_mode: str | None = None,
        config: RunConfig | None = None,
    ):
        rtol, atol = _checked_solver(render_mode, method, rtol, atol)
        self.render_mode = None
        built = gym_run(config, design=design, environment=environment, path=path, delta=delta,
                        tracking=tracking, method=method, rtol=rtol, atol=atol)  # fmt: skip
        self.run = built.run
        self.config = built.run.config
        self.design = self.config.robot.snake_design()
        self.plant = built.plant
        self.path = built.guidance
        self.delta = self.config.controller.gait.delta
        self.tracking = self.config.controller.tracking
        solver = self.config.solver
        self.method, self.rtol, self.atol = solver.method, solver.rtol, solver.atol
        self._set_episode(control_period, episode_length)
        self._set_actions(action_mode, torque_limit, alpha_max, omega_max, offset_max)
        self._set_reward(reward_weights, termination_penalty)
        self.max_cross_track = positive("max_cross_track", max_cross_track, "m", MAX_BOUND)
        self.rate_bound = positive("rate_bound", rate_bound, "rad/s", MAX_BOUND)
        self.speed_bound = positive("speed_bound", speed_bound, "m/s", MAX_BOUND)
        self.init_angle_noise = nonnegative("init_angle_noise", init_angle_noise, "rad")
        self.init_position_noise = nonnegative("init_position_noise", init_position_noise, "m")

        lay = self.plant.layout
        self._lay = lay
        self._nj = self.plant.n_joints
        if initial_state is None:
            self._x_init, self._xdot_init = self.run.x0.copy(), self.run.xdot0.copy()
        else:
            self._x_init, self._xdot_init = check_initial_state(initial_state, lay.size)
        self._set_spaces()
        self._advancer = snake_pin.simulation.Advancer(self.plant)
        self._x = self._x_init.copy()
        self._xdot = self._xdot_init.copy()
        self._t = 0.0
        self._k = 0
        self._phase = 0.0
        self._obs: np.ndarray | None = None  # the last observation; set by reset()
        self._segment = 0  # the active segment of a way-point path
        self._along = self._e = 0.0  # of the state now [m]: _set_path_figures
        self._done = True

    def _set_episode(self, control_period, episode_length) -> None:
        """The control period [s], the episode length [s] and its number of steps."""
        self.control_period = positive("control_period", control_period, "s")
        self.episode_length = positive("episode_length", episode_length, "s")
        ratio = self.episode_length / self.control_period
        if not (ratio <= MAX_EPISODE_STEPS):
            raise GymEnvError(
                f"episode_length {self.episode_length:g} s is {ratio:.3g} control periods of "
                f"{self.control_period:g} s, more than {MAX_EPISODE_STEPS:,}",
                "episode_length",
            )
        self.n_steps = round(ratio)
        if self.n_steps < 1:
            raise GymEnvError(
                f"episode_length {self.episode_length} s is shorter than one control period "
                f"({self.control_period} s)",
                "episode_length",
            )

    def _set_actions(self, action_mode, torque_limit, alpha_max, omega_max, offset_max) -> None:
        """The action mode and its bounds: torque [N m]; gait alpha [rad], omega [rad/s] and
        offset [rad]."""
        if action_mode not in ("torque", "gait"):
            raise GymEnvError(
                f"action_mode must be 'torque' or 'gait', got {action_mode!r}", "action_mode"
            )
        self.action_mode = action_mode
        self.torque_limit = positive("torque_limit", torque_limit, "N m", MAX_BOUND)
        self.alpha_max = positive("alpha_max", alpha_max, "rad", MAX_ALPHA)
        self.omega_max = positive("omega_max", omega_max, "rad/s", MAX_OMEGA)
        self.offset_max = positive("offset_max", offset_max, "rad", MAX_BOUND)

    def _set_reward(self, reward_weights, termination_penalty) -> None:
        """The reward's weights (:data:`REWARD_WEIGHTS`, some replaced) and the penalty of a
        termination."""
        weights = dict(REWARD_WEIGHTS)
        for key, value in dict(reward_weights or {}).items():
            if key not in REWARD_WEIGHTS:
                raise GymEnvError(
                    f"unknown reward weight {key!r}; known: {', '.join(REWARD_WEIGHTS)}",
                    "reward_weights",
                )
            weights[key] = nonnegative(f"reward_weights[{key!r}]", value, "-")
        self.reward_weights = weights
        self.termination_penalty = nonnegative("termination_penalty", termination_penalty, "-")

    def _set_spaces(self) -> None:
        """The observation Box (joint angles and rates, head error, cross-track error, CM
        velocity) and the action Box of the action mode."""
        nj = self._nj
        high = np.concatenate((
            np.full(nj, math.pi), np.full(nj, self.rate_bound),
            [math.pi, self.max_cross_track, self.speed_bound, self.speed_bound],
        ))  # fmt: skip
        self.observation_space = spaces.Box(-high, high, dtype=np.float64)
        if self.action_mode == "torque":
            self.action_space = spaces.Box(
                -self.torque_limit, self.torque_limit, shape=(nj,), dtype=np.float64
            )
        else:
            self.action_space = spaces.Box(
                np.array([0.0, 0.0, -self.offset_max]),
                np.array([self.alpha_max, self.omega_max, self.offset_max]),
                dtype=np.float64,
            )

    # -- state and observation ------------------------------------------------------
    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the plant's (x, xdot) now."""
        return self._x.copy(), self._xdot.copy()

    @property
    def training_step(self) -> float | None:
        """Training mode: None (default) integrates each control period with the adaptive
        solver of :func:`snake_pin.simulate`; a step [s] (e.g. :data:`TRAINING_STEP`, or
        the control period itself for the gait mode) integrates it with fixed RK4 steps of
        at most that length instead (:class:`snake_pin.simulation.Advancer`), 2-6 times
        faster per step (``benchmarks/bench_gym.py``), at an error against the default
        that ``tests/control/test_gym_training.py`` measures and bounds. Set it on an
        instance: ``env.unwrapped.training_step = TRAINING_STEP`` (GymEnvError unless None
        or a finite number > 0 that makes at most :data:`MAX_TRAINING_STEPS` RK4 steps per
        control period)."""
        return self._training_step

    @training_step.setter
    def training_step(self, value: float | None) -> None:
        if value is None:
            self._training_step = None
            return
        step = positive("training_step", value, "s")
        if not (self.control_period / step <= MAX_TRAINING_STEPS):
            raise GymEnvError(
                f"training_step {step:g} s makes more than {MAX_TRAINING_STEPS:,} RK4 steps per "
                f"control period of {self.control_period:g} s",
                "training_step",
            )
        self._training_step = step

    @property
    def time(self) -> float:
        """Simulated time since the reset [s]."""
        return self._t

    def _rates(self, p, p_dot) -> tuple[float, float]:
        """(e_dot, along-track speed) [m/s]: exact for a straight LOSGuidance, otherwise
        a central difference along p_dot."""
        path = self.path
        if isinstance(path, LOSGuidance):
            d = path.direction
            return (-d[1] * p_dot[0] + d[0] * p_dot[1], d[0] * p_dot[0] + d[1] * p_dot[1])
        h = 1e-6
        a, b = p + h * p_dot, p - h * p_dot
        return (
            (path.cross_track_error(a) - path.cross_track_error(b)) / (2 * h),
            (path.along_track(a) - path.along_track(b)) / (2 * h),
        )

    @property
    def segment(self) -> int:
        """The active segment of a way-point path (0 on any other path), switched at the end
        of each step as the path-following controller switches it."""
        return self._segment

    def head_angle_reference(self, x, xdot) -> float:
        """theta_ref [rad] of the guidance at (x, xdot), on the active :attr:`segment`."""
        p, p_dot = x[self._lay.p], xdot[self._lay.p]
        if isinstance(self.path, LOSGuidance):
            return float(self.path.terms(p, p_dot, segment=self._segment)[0])
        return float(self.path.terms(p, p_dot)[0])

    def _observe(self, x, xdot, e: float) -> tuple[np.ndarray, str | None]:
        """The clipped observation and why the state is out of bounds (or None), at (x, xdot)
        whose cross-track error is e [m] (one compiled call:
        :func:`snake_control.gym_observation.observation`)."""
        p_dot = xdot[self._lay.p]
        theta_ref = self.head_angle_reference(x, xdot)
        e_dot, v_along = self._rates(x[self._lay.p], p_dot)
        space = self.observation_space
        obs, code = observation(x, xdot, theta_ref, float(e), float(e_dot), float(v_along),
                                space.low, space.high, self.max_cross_track, self.rate_bound,
                                self.speed_bound)  # fmt: skip
        return obs, REASONS[code]

    def _info(self, **extra) -> dict[str, Any]:
        info = {"t": self._t, "x": self._x.copy(), "xdot": self._xdot.copy()}
        if self.action_mode == "gait":
            info["gait_phase"] = self._phase
        info.update(extra)
        return info

    # -- the Gymnasium API ----------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode. ``options`` may give ``initial_state=(x0, xdot0)`` (no noise)."""
        super().reset(seed=seed)
        lay = self._lay
        if options is not None and not isinstance(options, Mapping):
            raise GymEnvError(f"options must be a dict or None, got {options!r}", "options")
        if options and "initial_state" in options:
            self._x, self._xdot = check_initial_state(options["initial_state"], lay.size)
        else:
            rng = self.np_random
            x = self._x_init.copy()
            x[: self._nj + 1] += rng.uniform(-1, 1, self._nj + 1) * self.init_angle_noise
            x[lay.p] += rng.uniform(-1, 1, 2) * self.init_position_noise
            self._x, self._xdot = x, self._xdot_init.copy()
        self._t, self._k, self._phase = 0.0, 0, 0.0
        self._segment = 0
        self._set_path_figures(self._x)
        self._obs, _ = self._observe(self._x, self._xdot, self._e)
        self._done = False
        return self._obs.copy(), self._info()

    def _check_action(self, action) -> np.ndarray:
        try:
            raw = np.asarray(action)
        except (TypeError, ValueError):
            raise ActionError(f"action must be numbers, got {action!r}") from None
        if raw.dtype.kind not in "iuf":  # complex, bool, str, object: not real numbers
            raise ActionError(f"action must be real numbers, got {action!r} ({raw.dtype})")
        a = raw.astype(float, copy=False)
        shape = self.action_space.shape
        if a.shape != shape:
            if a.size == shape[0] and a.ndim <= 1:
                a = a.reshape(shape)
            else:
                raise ActionError(f"action must have shape {shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ActionError(f"action must be finite, got {a.tolist()}")
        return np.clip(a, self.action_space.low, self.action_space.high)

    def controller_for(self, action) -> HeldTorque | GaitController:
        """The :class:`snake_pin.Controller` one step integrates for ``action`` (clipped)."""
        a = self._check_action(action)
        if self.action_mode == "torque":
            return HeldTorque(a)
        return GaitController(self.run.model, a[0], a[1], a[2], self._phase, self.delta,
                              self.tracking, self.torque_limit)  # fmt: skip

    def step(self, action):
        if self._done or self._obs is None:  # _obs is None only before the first reset
            raise GymEnvError("step() called on a finished episode: call reset()", "step")
        controller = self.controller_for(action)
        T = self.control_period
        lay = self._lay
        x0, xdot0 = self._x, self._xdot
        path = self.path
        along0, e0 = self._along, abs(self._e)
        try:
            x1, xdot1, z1, n_rhs = self._integrate(controller, x0, xdot0, T)
        except SimulationError as exc:
            self._done = True
            self._t += T
            self._k += 1
            info = self._info(reason="diverged", message=str(exc),
                              progress=0.0, cross_track_integral=0.0, energy=0.0,
                              reward_terms={"termination": -self.termination_penalty})  # fmt: skip
            return self._obs.copy(), -self.termination_penalty, True, False, info
        if isinstance(controller, HeldTorque):
            work = float(controller.tau @ (x1[: self._nj] - x0[: self._nj]))  # tau constant
        else:
            work = float(z1[0])
            self._phase = float(np.mod(self._phase + controller.omega * T, _TWO_PI))
        self._x, self._xdot = x1, xdot1
        self._k += 1
        self._t = self._k * T
        if isinstance(path, LOSGuidance):
            self._segment = path.path.next_segment(x1[lay.p], self._segment)
        self._set_path_figures(x1)
        obs, reason = self._observe(x1, xdot1, self._e)
        self._obs = obs
        progress = self._along - along0
        cross = 0.5 * (e0 + abs(self._e)) * T  # trapezoid of int |e| dt [m s]
        w = self.reward_weights
        terms = {
            "progress": w["progress"] * progress,
            "cross_track": -w["cross_track"] * cross,
            "energy": -w["energy"] * work,
        }
        terminated = reason is not None
        if terminated:
            terms["termination"] = -self.termination_penalty
        truncated = not terminated and self._k >= self.n_steps
        self._done = terminated or truncated
        reward = float(sum(terms.values()))
        extra = {"progress": progress, "cross_track_integral": cross, "energy": work,
                 "reward_terms": terms, "n_rhs": n_rhs}  # fmt: skip
        if reason is not None:
            extra["reason"] = reason
        elif truncated:
            extra["reason"] = "time_limit"
        return obs.copy(), reward, terminated, truncated, self._info(**extra)

    def _integrate(self, controller, x0, xdot0, T: float):
        """The plant over one control period T [s]: (x, xdot, z, evaluations) at its end.

        By default :func:`snake_pin.simulate` (the adaptive solver at ``rtol``/``atol``); in
        training mode (:attr:`training_step` set) :func:`snake_pin.simulation.advance`,
        fixed RK4 steps of at most ``training_step`` seconds (one
        :class:`~snake_pin.simulation.Advancer` per environment: its right-hand side is
        built once).
        """
        if self.training_step is not None:
            n_steps = max(1, math.ceil(T / self.training_step - 1e-9))
            out = self._advancer(controller, x0, xdot0, T, n_steps)
            return out.x, out.xdot, out.z, out.n_rhs
        traj = snake_pin.simulate(
            self.plant, controller, x0, xdot0, T, dt_sample=T, method=self.method,
            rtol=self.rtol, atol=self.atol, record_signals=False,
        )  # fmt: skip
        return traj.x[-1].copy(), traj.xdot[-1].copy(), traj.z[-1], traj.meta.n_rhs

    def _set_path_figures(self, x) -> None:
        """The along-track distance [m] and cross-track error [m] of the state x now (each
        computed once per state: the step's reward reads them at both ends)."""
        p = x[self._lay.p]
        self._along = float(self.path.along_track(p))
        self._e = float(self.path.cross_track_error(p))


def _register() -> None:
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="snake_control.gym_env:PathFollowingEnv")


_register()


def _checked_solver(render_mode, method, rtol, atol) -> tuple[float | None, float | None]:
    """Refuse (GymEnvError) a render mode and an unknown solver; rtol, atol checked (> 0)."""
    if render_mode is not None:
        raise GymEnvError(f"render_mode must be None, got {render_mode!r}", "render_mode")
    if method is not None and method not in snake_pin.simulation.SOLVERS:
        raise GymEnvError(
            f"method must be one of {', '.join(snake_pin.simulation.SOLVERS)}, got {method!r}",
            "method",
        )
    rtol = None if rtol is None else positive("rtol", rtol, "-")
    atol = None if atol is None else positive("atol", atol, "-")
    return rtol, atol
