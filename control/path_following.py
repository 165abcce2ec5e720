"""The composed path-following controller of the paper (Sections IV-V).

At each instant, from the state (x, xdot) and the compensator state
z = [phi_o, phi_o_dot]:

1. the model's partial linearisation gives alpha, zeta, beta, f (14)-(18);
2. the gait gives S_i, S_i', S_i'' (23), (27);
3. LOS guidance gives theta_ref and its derivatives (26), using
   p_ddot = (f_x, f_y);
4. the head-angle law gives sigma (32) and the compensator phi_o'' (29);
5. joint tracking gives vartheta (24) with q_ref = S + phi_o;
6. the torques are psi = alpha vartheta + zeta (14).
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from snake_pin import ControlOutput, Snake
from snake_pin.errors import ControllerError

from .gaits import LateralUndulation
from .guidance import LOSGuidance
from .heading import HeadingController, compensator_acceleration, head_error_perturbation
from .joint_tracking import JointTracking

__all__ = ["PathFollowingController"]


class PathFollowingController:
    """Gait + joint tracking + dynamic heading compensator + LOS guidance.

    Follows the :class:`snake_pin.Controller` protocol; its state is
    z = [phi_o [rad], phi_o_dot [rad/s]].

    Args:
        n_links: Number of links N of the snake it is built for.
        gait: The lateral undulation gait (default: the paper's
            alpha = 30 deg, omega = pi rad/s, delta = 120 deg).
        tracking: Joint tracking gains (default k_p = k_d = 5).
        heading: Head-angle gains (default k_theta_p = k_theta_d = 500).
        guidance: LOS guidance (default Delta = 3 m, the x-axis).

    Example:
        >>> import snake_pin
        >>> snake = snake_pin.load("paper")
        >>> ctrl = PathFollowingController(snake.n_links)
    """

    state_names = ("phi_o", "phi_o_dot")

    def __init__(
        self,
        n_links: int,
        gait: LateralUndulation | None = None,
        tracking: JointTracking | None = None,
        heading: HeadingController | None = None,
        guidance: LOSGuidance | None = None,
    ):
        if isinstance(n_links, bool) or not isinstance(n_links, (int, np.integer)) or n_links < 2:
            raise ControllerError(f"n_links must be an integer >= 2, got {n_links!r}")
        self.n_links = int(n_links)
        self.gait = gait if gait is not None else LateralUndulation()
        self.tracking = tracking if tracking is not None else JointTracking()
        self.heading = heading if heading is not None else HeadingController()
        self.guidance = guidance if guidance is not None else LOSGuidance()
        for name, obj, cls in (
            ("gait", self.gait, LateralUndulation),
            ("tracking", self.tracking, JointTracking),
            ("heading", self.heading, HeadingController),
            ("guidance", self.guidance, LOSGuidance),
        ):
            if not isinstance(obj, cls):
                raise ControllerError(f"{name} must be a {cls.__name__}, got {type(obj).__name__}")

    def initial_state(self) -> np.ndarray:
        """z(0) = [phi_o, phi_o_dot] = [0, 0]."""
        return np.zeros(2)

    def describe(self) -> dict:
        """Parameters as a JSON-friendly dict."""
        return {
            "type": type(self).__name__,
            "n_links": self.n_links,
            "gait": asdict(self.gait),
            "tracking": asdict(self.tracking),
            "heading": asdict(self.heading),
            "guidance": {
                "look_ahead": self.guidance.look_ahead,
                "point": list(self.guidance.point),
                "direction": list(self.guidance.direction),
            },
        }

    def _evaluate(self, snake: Snake, t: float, x, xdot, z) -> dict:
        if snake.n_links != self.n_links:
            raise ControllerError(
                f"controller is built for {self.n_links} links, the snake has {snake.n_links}"
            )
        lay = snake.layout
        q, dq = x[lay.q], xdot[lay.q]
        theta_n, dtheta_n = x[lay.theta_n], xdot[lay.theta_n]
        phi, dphi = float(z[0]), float(z[1])
        pl = snake.partial_linearization(x, xdot)
        S, dS, ddS = self.gait.evaluate(t, snake.n_joints)
        theta_ref, dtheta_ref, ddtheta_ref = self.guidance.reference(
            x[lay.p], xdot[lay.p], pl.f[1:]
        )
        sigma = self.heading.sigma(theta_ref, dtheta_ref, ddtheta_ref, theta_n, dtheta_n)
        k_p, k_d = self.tracking.k_p, self.tracking.k_d
        ddphi = compensator_acceleration(
            pl.beta, pl.f[0], S, dS, ddS, q, dq, phi, dphi, sigma, k_p, k_d
        )
        q_ref, dq_ref, ddq_ref = S + phi, dS + dphi, ddS + ddphi
        vartheta = self.tracking.vartheta(q_ref, dq_ref, ddq_ref, q, dq)
        tau = pl.torques(vartheta)
        xddot = np.empty(lay.size)
        xddot[lay.q] = vartheta
        xddot[lay.unactuated] = pl.unactuated_acceleration(vartheta)
        return {
            "pl": pl,
            "tau": tau,
            "vartheta": vartheta,
            "xddot": xddot,
            "ddphi": ddphi,
            "q_ref": q_ref,
            "dq_ref": dq_ref,
            "theta_ref": theta_ref,
            "dtheta_ref": dtheta_ref,
            "ddtheta_ref": ddtheta_ref,
            "sigma": sigma,
        }

    def control(self, snake: Snake, t: float, x, xdot, z):
        """Joint torques [N m] and z_dot = [phi_o_dot, phi_o_ddot] at time t [s]."""
        e = self._evaluate(snake, t, x, xdot, z)
        return ControlOutput(tau=e["tau"], z_dot=np.array([z[1], e["ddphi"]]), xddot=e["xddot"])

    def signals(self, snake: Snake, t: float, x, xdot, z) -> dict:
        """Signals for plots: references, errors, torques, sum(beta), f_Theta."""
        e = self._evaluate(snake, t, x, xdot, z)
        lay = snake.layout
        pl = e["pl"]
        theta_tilde = self.heading.error(e["theta_ref"], x[lay.theta_n])
        return {
            "q_ref": e["q_ref"],
            "q_ref_dot": e["dq_ref"],
            "q_error": e["q_ref"] - x[lay.q],
            "q_error_dot": e["dq_ref"] - xdot[lay.q],
            "theta_ref": e["theta_ref"],
            "theta_ref_dot": e["dtheta_ref"],
            "theta_ref_ddot": e["ddtheta_ref"],
            "theta_error": theta_tilde,
            "theta_error_dot": e["dtheta_ref"] - xdot[lay.theta_n],
            "theta_error_ddot": e["ddtheta_ref"] - e["xddot"][lay.theta_n],
            "phi_o_ddot": e["ddphi"],
            "sigma": e["sigma"],
            "tau": e["tau"],
            "vartheta": e["vartheta"],
            "beta": pl.beta,
            "sum_beta": pl.sum_beta,
            "f": pl.f,
            "f_theta": head_error_perturbation(
                pl.sum_beta, z[0], z[1], self.tracking.k_p, self.tracking.k_d
            ),
            "cross_track_error": self.guidance.cross_track_error(x[lay.p]),
        }
