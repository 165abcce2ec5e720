"""The composed path-following controller of the paper (Sections IV-V).

At each instant, from the measured state (x, xdot) and the compensator state
z = [phi_o, phi_o_dot], with the controller's OWN model of the robot:

1. the model's partial linearisation gives alpha, zeta, beta, f (14)-(18);
2. the gait gives S_i, S_i', S_i'' (23), (27);
3. the guidance gives theta_ref and its derivatives (26) (theta_ref'' from the model's
   p_ddot);
4. the head-angle law gives sigma (32) and the compensator phi_o'' (29);
5. joint tracking gives vartheta (24) with q_ref = S + phi_o;
6. the torques are psi = alpha vartheta + zeta (14).

Steps 4-6 are one compiled law, :func:`snake_control.kernels.path_following_law`.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from snake_pin import ControlOutput, Snake
from snake_pin.errors import ControllerError

from .gaits import LateralUndulation
from .guidance import LOSGuidance
from .heading import HeadingController, head_error_perturbation
from .joint_tracking import JointTracking
from .kernels import path_following_law

__all__ = ["PathFollowingController"]


class PathFollowingController:
    """Gait + joint tracking + dynamic heading compensator + LOS guidance.

    Follows the :class:`snake_pin.Controller` protocol; its state is
    z = [phi_o [rad], phi_o_dot [rad/s]]. It computes its torques from its own model
    of the robot, which :func:`snake_pin.simulate` never replaces by the plant: give it
    the plant itself for the nominal case, or any other Snake (other friction, masses,
    environment) to study model error.

    Args:
        model: The controller's model of the robot (a :class:`snake_pin.Snake`).
        gait: The lateral undulation gait (default: the paper's
            alpha = 30 deg, omega = pi rad/s, delta = 120 deg).
        tracking: Joint tracking gains (default k_p = k_d = 5).
        heading: Head-angle gains (default k_theta_p = k_theta_d = 500).
        guidance: LOS guidance (default Delta = 3 m, the x-axis).

    Example:
        >>> import snake_pin
        >>> snake = snake_pin.load("paper")
        >>> ctrl = PathFollowingController(snake)
    """

    state_names = ("phi_o", "phi_o_dot")

    def __init__(
        self,
        model: Snake,
        gait: LateralUndulation | None = None,
        tracking: JointTracking | None = None,
        heading: HeadingController | None = None,
        guidance: LOSGuidance | None = None,
    ):
        if not isinstance(model, Snake):
            raise ControllerError(
                f"model must be a snake_pin.Snake (the controller's model of the robot), got "
                f"{type(model).__name__}"
            )
        self.model = model
        self.n_links = model.n_links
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
        self._gains = np.array(
            [self.tracking.k_p, self.tracking.k_d, self.heading.k_theta_p, self.heading.k_theta_d]
        )
        self._nj = self.n_links - 1
        lay = model.layout
        self._p = lay.p

    def initial_state(self) -> np.ndarray:
        """z(0) = [phi_o, phi_o_dot] = [0, 0]."""
        return np.zeros(2)

    def describe(self) -> dict:
        """Parameters as a JSON-friendly dict (the model's environment included)."""
        return {
            "type": type(self).__name__,
            "n_links": self.n_links,
            "model": {
                "source": self.model.source,
                "environment": self.model.environment.describe(),
            },
            "gait": asdict(self.gait),
            "tracking": asdict(self.tracking),
            "heading": asdict(self.heading),
            "guidance": {
                "type": type(self.guidance).__name__,
                "look_ahead": self.guidance.look_ahead,
                "point": list(self.guidance.point),
                "direction": list(self.guidance.direction),
            },
        }

    def _law(self, t: float, x: np.ndarray, xdot: np.ndarray, z: np.ndarray):
        """(terms, S, dS, guidance, tau, vartheta, ddphi, sigma, theta_ref_ddot) at one instant."""
        terms = self.model.dynamics_terms(x, xdot)
        S, dS, ddS = self.gait.evaluate(t, self._nj)
        p = self._p
        guidance = self.guidance.terms(x[p], xdot[p])
        tau, vartheta, ddphi, sigma, ddref = path_following_law(
            x, xdot, float(z[0]), float(z[1]), S, dS, ddS, guidance,
            terms.alpha, terms.zeta, terms.coupling, terms.f, self._gains, self.heading.wrap,
        )  # fmt: skip
        if ddphi != ddphi:  # nan
            raise ControllerError("sum(beta) = 0: the dynamic compensator (29) is undefined here")
        return terms, S, dS, guidance, tau, vartheta, ddphi, sigma, ddref

    def control(self, t: float, x, xdot, z) -> ControlOutput:
        """Joint torques [N m] and z_dot = [phi_o_dot, phi_o_ddot] at time t [s]."""
        law = self._law(t, x, xdot, z)
        return ControlOutput(law[4], np.array((z[1], law[6])))

    def signals_batch(self, t, x, xdot, z) -> dict:
        """References, errors, torques, sum(beta), f_Theta at many instants (what simulate
        records), from the controller's model.

        Args:
            t: Times (T,) [s]; x, xdot: states (T, N+2); z: controller states (T, 2).

        Returns:
            Arrays (T,) or (T, k) by name.
        """
        t = np.asarray(t, dtype=float)
        x = np.asarray(x, dtype=float).reshape(len(t), -1)
        xdot = np.asarray(xdot, dtype=float).reshape(len(t), -1)
        z = np.asarray(z, dtype=float).reshape(len(t), -1)
        nj = self._nj
        beta = np.empty((len(t), nj))
        f = np.empty((len(t), 3))
        rows = []
        for i, row in enumerate(zip(t.tolist(), x, xdot, z, strict=True)):
            law = self._law(*row)
            beta[i] = law[0].coupling[0]  # copies: the terms are the model's scratch buffers
            f[i] = law[0].f
            rows.append(law)
        S = np.array([r[1] for r in rows]).reshape(len(t), nj)
        dS = np.array([r[2] for r in rows]).reshape(len(t), nj)
        guid = np.array([r[3] for r in rows]).reshape(len(t), 5)
        tau = np.array([r[4] for r in rows]).reshape(len(t), nj)
        vartheta = np.array([r[5] for r in rows]).reshape(len(t), nj)
        ddphi = np.array([r[6] for r in rows])
        sigma = np.array([r[7] for r in rows])
        ddref = np.array([r[8] for r in rows])
        q_ref = S + z[:, :1]
        dq_ref = dS + z[:, 1:2]
        theta_n = x[:, nj]
        theta_ddot = f[:, 0] + np.einsum("ij,ij->i", beta, vartheta)  # (16), the model's
        sum_beta = beta.sum(axis=1)
        return {
            "q_ref": q_ref,
            "q_ref_dot": dq_ref,
            "q_error": q_ref - x[:, :nj],
            "q_error_dot": dq_ref - xdot[:, :nj],
            "theta_ref": guid[:, 0],
            "theta_ref_dot": guid[:, 1],
            "theta_ref_ddot": ddref,
            "theta_error": np.array(
                [self.heading.error(r, th) for r, th in zip(guid[:, 0], theta_n, strict=True)]
            ),
            "theta_error_dot": guid[:, 1] - xdot[:, nj],
            "theta_error_ddot": ddref - theta_ddot,
            "phi_o_ddot": ddphi,
            "sigma": sigma,
            "tau": tau,
            "vartheta": vartheta,
            "beta": beta,
            "sum_beta": sum_beta,
            "f": f,
            "f_theta": head_error_perturbation(
                sum_beta, z[:, 0], z[:, 1], self.tracking.k_p, self.tracking.k_d
            ),
            "cross_track_error": np.array(
                [self.guidance.cross_track_error(pp) for pp in x[:, self._p]]
            ),
        }
