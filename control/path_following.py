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
from math import atan, cos, sin
from operator import mul

import numpy as np

from snake_pin import ControlOutput, Snake
from snake_pin.errors import ControllerError

from .gaits import LateralUndulation
from .guidance import LOSGuidance
from .heading import HeadingController, head_error_perturbation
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
        # the gait's part of e = S'' + k_d (S' - q') + k_p (S - q), for the scalar path:
        # (w, phases i delta, a (k_p - w^2), a w k_d); None for a gait subclass, which may
        # evaluate differently (then gait.evaluate is called)
        # LOS guidance on Python floats (gamma, normal, point, Delta); None for a subclass
        self._los = None
        if type(self.guidance) is LOSGuidance:
            g = self.guidance
            nx, ny = -g.direction[1], g.direction[0]  # the path's normal, as in LOSGuidance
            self._los = (g.path_angle, nx, ny, g.point[0], g.point[1], g.look_ahead)
        self._gait_terms = None
        if type(self.gait) is LateralUndulation:
            g, k_p, k_d = self.gait, self.tracking.k_p, self.tracking.k_d
            phases = np.arange(self.n_links - 1) * g.delta
            c_sin, c_cos = g.alpha * (k_p - g.omega**2), g.alpha * g.omega * k_d
            self._gait_terms = (
                g.omega,
                phases.tolist(),
                c_sin,
                c_cos,
                complex(c_cos, -c_sin),
                1j * phases,
            )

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

    def _law(self, snake: Snake, t: float, x, xdot, z) -> tuple:
        """Steps 1-6 of the module docstring at one instant.

        Returns (beta, f, theta_ref, dtheta_ref, ddtheta_ref, sigma, ddphi, vartheta, tau,
        xddot, phi_o_dot); beta and vartheta are lists on the scalar path of
        :meth:`snake_pin.Snake.factored_linearization` (a few links), else arrays.
        """
        if snake.n_links != self.n_links:
            raise ControllerError(
                f"controller is built for {self.n_links} links, the snake has {snake.n_links}"
            )
        factored = getattr(snake, "factored_linearization", None)
        if factored is not None:  # a Snake: beta, f and psi(vartheta) without alpha
            lin = factored(x, xdot)
            f = (lin.f_theta, lin.f_x, lin.f_y)
        else:  # any model with partial_linearization (e.g. a reference model)
            lin = snake.partial_linearization(x, xdot)
            f = tuple(lin.f.tolist())
        beta = lin.beta
        f_theta, f_x, f_y = f
        nj = self.n_links - 1
        x = x if isinstance(x, np.ndarray) else np.asarray(x, dtype=float)
        xdot = xdot if isinstance(xdot, np.ndarray) else np.asarray(xdot, dtype=float)
        scalar = isinstance(beta, list)
        if scalar:
            X, V = x.tolist(), xdot.tolist()
            theta_n, px, py = X[nj:]
            dtheta_n, vx, vy = V[nj:]
        else:
            theta_n, px, py = x[nj:].tolist()
            dtheta_n, vx, vy = xdot[nj:].tolist()
        phi, dphi = z.tolist() if isinstance(z, np.ndarray) else (float(z[0]), float(z[1]))
        if self._los is not None:  # LOSGuidance.reference (26) on Python floats
            gamma, nx, ny, ox, oy, delta = self._los
            u = (nx * (px - ox) + ny * (py - oy)) / delta
            du = (nx * vx + ny * vy) / delta
            ddu = (nx * f_x + ny * f_y) / delta
            wu = 1.0 + u * u
            theta_ref = gamma - atan(u)
            dtheta_ref = -du / wu
            ddtheta_ref = -ddu / wu + 2.0 * u * du * du / (wu * wu)
        else:
            theta_ref, dtheta_ref, ddtheta_ref = self.guidance.reference(
                (px, py), (vx, vy), (f_x, f_y)
            )
        sigma = self.heading.sigma(theta_ref, dtheta_ref, ddtheta_ref, theta_n, dtheta_n)
        k_p, k_d = self.tracking.k_p, self.tracking.k_d
        # With q_ref = S + phi_o (23) and e = S'' + k_d (S' - q') + k_p (S - q), the
        # tracking law (24) is vartheta = e + phi_o'' + k_d phi_o' + k_p phi_o, and the
        # beta-weighted sum in (29) is beta . e + 2 (k_p phi_o + k_d phi_o') sum(beta).
        if self._gait_terms is not None:
            # S = a sin(w t + i delta), S' = a w cos(.), S'' = -a w^2 sin(.): e in one pass
            w, phases, c_sin, c_cos, c_exp, i_phases = self._gait_terms
            wt = w * t
            if scalar:
                e = [
                    c_sin * sin(wt + p) + c_cos * cos(wt + p) - k_p * q - k_d * qd
                    for p, q, qd in zip(phases, X, V, strict=False)  # X, V: q then the rest
                ]
            else:  # c_sin sin + c_cos cos = Re((c_cos - i c_sin) exp(i phase))
                e = (c_exp * np.exp(1j * wt + i_phases)).real - (k_p * x[:nj] + k_d * xdot[:nj])
        else:
            S, dS, ddS = self.gait.evaluate(t, nj)
            e = ddS + k_d * (dS - xdot[:nj]) + k_p * (S - x[:nj])
            if scalar:
                e = e.tolist()
        if scalar:
            sum_beta = sum(beta)
            beta_e = sum(map(mul, beta, e))
        else:
            sum_beta = float(np.add.reduce(beta))
            beta_e = float(beta @ e)
        if abs(sum_beta) < 1e-12:
            raise ControllerError("sum(beta) = 0: the dynamic compensator (29) is undefined here")
        offset = k_p * phi + k_d * dphi
        ddphi = (-f_theta - beta_e - 2.0 * offset * sum_beta + sigma) / sum_beta  # (29)
        shift = ddphi + offset
        if scalar:
            vartheta = [ei + shift for ei in e]
            theta_ddot = f_theta + sum(map(mul, beta, vartheta))
            xddot = np.array([*vartheta, theta_ddot, f_x, f_y])
        else:
            vartheta = e + shift
            xddot = np.concatenate((vartheta, (f_theta + float(beta @ vartheta), f_x, f_y)))
        tau = lin.torques(vartheta)  # (14); xddot: (15)-(18)
        return (beta, f, theta_ref, dtheta_ref, ddtheta_ref, sigma, ddphi, vartheta, tau,
                xddot, dphi)  # fmt: skip

    def control(self, snake: Snake, t: float, x, xdot, z):
        """Joint torques [N m] and z_dot = [phi_o_dot, phi_o_ddot] at time t [s]."""
        law = self._law(snake, t, x, xdot, z)
        return ControlOutput(tau=law[8], z_dot=np.array((law[10], law[6])), xddot=law[9])

    def signals(self, snake: Snake, t: float, x, xdot, z) -> dict:
        """Signals for plots: references, errors, torques, sum(beta), f_Theta."""
        table = self.signals_batch(snake, [t], [x], [xdot], [z])
        return {k: (float(v[0]) if v.ndim == 1 else v[0]) for k, v in table.items()}

    def signals_batch(self, snake: Snake, t, x, xdot, z) -> dict:
        """:meth:`signals` at many instants at once (what simulate() records).

        Args:
            t: Times (T,) [s]; x, xdot: states (T, N+2); z: controller states (T, 2).

        Returns:
            The same names as :meth:`signals`, each an array (T,) or (T, k).
        """
        t = np.asarray(t, dtype=float)
        x = np.asarray(x, dtype=float).reshape(len(t), -1)
        xdot = np.asarray(xdot, dtype=float).reshape(len(t), -1)
        z = np.asarray(z, dtype=float).reshape(len(t), -1)
        nj = self.n_links - 1
        rows = [self._law(snake, *row) for row in zip(t.tolist(), x, xdot, z, strict=True)]
        columns = (np.array(column, dtype=float) for column in zip(*rows, strict=True))
        (beta, f, theta_ref, dtheta_ref, ddtheta_ref, sigma, ddphi, vartheta, tau,
         xddot, _) = columns  # fmt: skip
        gait = [self.gait.evaluate(ti, nj) for ti in t.tolist()]
        q_ref = np.array([g[0] for g in gait]).reshape(len(t), nj) + z[:, :1]
        dq_ref = np.array([g[1] for g in gait]).reshape(len(t), nj) + z[:, 1:2]
        theta_n = x[:, nj]
        sum_beta = np.array([float(np.sum(b)) for b in beta])
        return {
            "q_ref": q_ref,
            "q_ref_dot": dq_ref,
            "q_error": q_ref - x[:, :nj],
            "q_error_dot": dq_ref - xdot[:, :nj],
            "theta_ref": theta_ref,
            "theta_ref_dot": dtheta_ref,
            "theta_ref_ddot": ddtheta_ref,
            "theta_error": np.array(
                [
                    self.heading.error(r, th)
                    for r, th in zip(theta_ref.tolist(), theta_n.tolist(), strict=True)
                ]
            ),
            "theta_error_dot": dtheta_ref - xdot[:, nj],
            "theta_error_ddot": ddtheta_ref - xddot[:, nj],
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
                [self.guidance.cross_track_error(p) for p in x[:, nj + 1 : nj + 3]]
            ),
        }
