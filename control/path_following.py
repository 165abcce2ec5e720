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

Steps 2-6 are one compiled call, :func:`snake_control.kernels.control_law`.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np
from numba import typeof, types

from snake_pin import Controller, ControlOutput, Snake
from snake_pin.compile import entry_point
from snake_pin.controller import CompiledLaw
from snake_pin.errors import ControllerError

from .gaits import LateralUndulation
from .guidance import LOSGuidance
from .heading import HeadingController, head_error_perturbation
from .joint_tracking import JointTracking
from .kernels import LawDiagnostics, PathFollowingLaw, control_law, law_signals
from .paths import Waypoints

__all__ = ["PathFollowingController"]


class PathFollowingController(Controller):
    """Gait + joint tracking + dynamic heading compensator + (integral) LOS guidance on a path.

    A :class:`snake_pin.Controller`; its state is
    z = [phi_o [rad], phi_o_dot [rad/s]], then ``y_int`` [s] with integral LOS, then the
    active ``segment`` with a way-point path (switched by :meth:`jump`). It computes its
    torques from its own model of the robot, which :func:`snake_pin.simulate` never
    replaces by the plant: give it the plant itself for the nominal case, or any other
    Snake (other friction, masses, environment) to study model error.

    Args:
        model: The controller's model of the robot (a :class:`snake_pin.Snake`).
        gait: The lateral undulation gait (default: the paper's
            alpha = 30 deg, omega = pi rad/s, delta = 120 deg).
        tracking: Joint tracking gains (default k_p = k_d = 5).
        heading: Head-angle gains (default k_theta_p = k_theta_d = 500).
        guidance: :class:`LOSGuidance` or :class:`IntegralLOS` on any path (default: LOS,
            Delta = 3 m, the x-axis).

    Example:
        >>> import snake_pin
        >>> snake = snake_pin.load("paper")
        >>> ctrl = PathFollowingController(snake)
    """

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
        names = ["phi_o", "phi_o_dot", *self.guidance.state_names]
        self._waypoints = isinstance(self.guidance.path, Waypoints)
        if self._waypoints:
            names.append("segment")
        self.state_names = tuple(names)
        path_params, path_points = self.guidance.path.kernel()
        self._law = PathFollowingLaw(
            k_p=float(self.tracking.k_p),
            k_d=float(self.tracking.k_d),
            k_theta_p=float(self.heading.k_theta_p),
            k_theta_d=float(self.heading.k_theta_d),
            wrap=bool(self.heading.wrap),
            amplitude=float(self.gait.alpha),
            omega=float(self.gait.omega),
            delta=float(self.gait.delta),
            amplitude_slope=float(self.gait.amplitude_slope),
            look_ahead=float(self.guidance.look_ahead),
            sigma=float(self.guidance.sigma),
            y_int_index=names.index("y_int") if "y_int" in names else -1,
            segment_index=names.index("segment") if self._waypoints else -1,
            path_params=np.ascontiguousarray(path_params, dtype=float),
            path_points=np.ascontiguousarray(path_points, dtype=float),
            torque_limit=float(self.tracking.limit),
        )
        self._law_entry: Any = None  # control_law's entry point, made at the first control()
        self._record_entry: Any = None  # law_signals' entry point, made at the first record

    def initial_state(self) -> np.ndarray:
        """z(0): zeros (phi_o = phi_o' = 0, y_int = 0, the first segment)."""
        return np.zeros(len(self.state_names))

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
            "guidance": self.guidance.describe(),
        }

    def compiled_law(self) -> CompiledLaw:
        """:func:`snake_control.kernels.control_law` on this controller's record and model."""
        return CompiledLaw(self._law, self.model)

    def _evaluate(self, t: float, x, xdot, z, terms):
        """control_law's (tau, z_dot, diagnostics) through its entry point (no per-call
        type dispatch of the records: see snake_pin.compile.entry_point)."""
        x = np.asarray(x, dtype=float)
        xdot = np.asarray(xdot, dtype=float)
        z = np.asarray(z, dtype=float)
        if self._law_entry is None:
            vector = types.Array(types.float64, 1, "A")  # any strides
            self._law_entry = entry_point(control_law, types.float64, vector, vector, vector,
                                          typeof(self._law), typeof(terms))  # fmt: skip
        args = (float(t), x, xdot, z, self._law, terms)
        return self._law_entry(*args) if self._entry_fits(x, xdot, z) else control_law(*args)

    def _signals_entry(self, terms):
        """law_signals' entry point (made at the first record) for rows of (T, k) arrays."""
        if self._record_entry is None:
            row = types.Array(types.float64, 1, "A")  # a row of a (T, k) array
            self._record_entry = entry_point(law_signals, types.float64, row, row, row,
                                             typeof(self._law), typeof(terms))  # fmt: skip
        return self._record_entry

    @staticmethod
    def _entry_fits(x, xdot, z) -> bool:
        return x.ndim == xdot.ndim == z.ndim == 1

    def control(self, t: float, x: np.ndarray, xdot: np.ndarray, z: np.ndarray) -> ControlOutput:
        """Joint torques [N m] and z_dot at time t [s] from the measured state."""
        terms = self.model.dynamics_terms(x, xdot)
        tau, z_dot, diagnostics = self._evaluate(t, x, xdot, z, terms)
        if z_dot[1] != z_dot[1]:  # nan
            raise ControllerError(self._undefined(t, x, terms, LawDiagnostics(*diagnostics)))
        return ControlOutput(tau, z_dot)

    def _undefined(self, t: float, x, terms, diag: LawDiagnostics) -> str:
        """Why phi_o'' is nan at (t, x): the first non-finite stage of the law, else sum(beta)."""
        if diag.theta_ref != diag.theta_ref:
            p = np.asarray(x)[self.model.layout.p].tolist()
            return (f"the guidance is undefined at the CM {p} m: it is at a centre of curvature "
                    "of the path (no unique closest point)")  # fmt: skip
        overflow = "not finite (a float overflow: a parameter far too large?)"
        if not all(np.all(np.isfinite(a)) for a in terms):
            return (f"at t = {t:g} s the controller's model dynamics (mass matrix, forces of "
                    f"its environment) are {overflow}")  # fmt: skip
        if not all(np.all(np.isfinite(a)) for a in self.gait.evaluate(t, self.model.n_joints)):
            return f"at t = {t:g} s the gait (23) S, S', S'' is {overflow}"
        names = {"theta_ref'": diag.theta_ref_dot, "theta_ref''": diag.theta_ref_ddot,
                 "the head-angle input sigma (32)": diag.sigma}  # fmt: skip
        for name, value in names.items():
            if not np.isfinite(value):
                return f"at t = {t:g} s {name} is {overflow}"
        if abs(float(np.sum(terms.coupling[0]))) >= 1e-12:  # the compensator's own test
            return f"at t = {t:g} s the compensator's phi_o'' (29) is {overflow}"
        return "sum(beta) = 0: the dynamic compensator (29) is undefined here"

    @property
    def has_jump(self) -> bool:
        """Whether :meth:`jump` can switch anything: on a way-point path only (on any other
        path ``simulate`` then skips the call, and may step in compiled code)."""
        return self._waypoints

    def jump(self, t: float, x: np.ndarray, xdot: np.ndarray, z: np.ndarray) -> np.ndarray | None:
        """Way-point switching (called by simulate after each accepted step): the new z when
        the CM is inside the circle of acceptance of the active segment's end, else None."""
        if not self._waypoints:
            return None
        i = self.state_names.index("segment")
        p = np.asarray(x, dtype=float)[self.model.layout.p]
        new = self.guidance.path.next_segment(p, int(z[i]))
        if new == int(z[i]):
            return None
        z = np.array(z, dtype=float)
        z[i] = new
        return z

    def signals_batch(
        self, t: np.ndarray, x: np.ndarray, xdot: np.ndarray, z: np.ndarray
    ) -> dict[str, np.ndarray]:
        """References, errors, torques, sum(beta), f_Theta at many instants (what simulate
        records), from the controller's model.

        Args:
            t: Times (T,) [s]; x, xdot: states (T, N+2); z: controller states (T, n_z).

        Returns:
            Arrays (T,) or (T, k) by name.
        """
        t = np.asarray(t, dtype=float)
        T = len(t)
        x = np.asarray(x, dtype=float).reshape(T, -1)
        xdot = np.asarray(xdot, dtype=float).reshape(T, -1)
        z = np.asarray(z, dtype=float).reshape(T, -1)
        nj = self.model.n_joints
        beta = np.empty((T, nj))
        f = np.empty((T, 3))
        tau = np.empty((T, nj))
        vartheta = np.empty((T, nj))
        diag = np.empty((T, len(LawDiagnostics._fields)))
        S = np.empty((T, nj))
        dS = np.empty((T, nj))
        for i in range(T):
            terms = self.model.dynamics_terms(x[i], xdot[i])
            beta[i] = terms.coupling[0]  # copies: the terms are the model's scratch buffers
            f[i] = terms.f
            # vartheta: the model's qddot under the unclipped torques alpha vartheta + zeta
            # (14); tau is clipped to the tracking's torque limit, if any
            tau[i], diag[i], vartheta[i], S[i], dS[i] = self._signals_entry(terms)(
                float(t[i]), x[i], xdot[i], z[i], self._law, terms
            )
        q_ref = S + z[:, :1]
        dq_ref = dS + z[:, 1:2]
        column = {name: diag[:, i] for i, name in enumerate(LawDiagnostics._fields)}
        theta_ref = column["theta_ref"]
        dtheta_ref = column["theta_ref_dot"]
        ddtheta_ref = column["theta_ref_ddot"]
        theta_ddot = f[:, 0] + np.einsum("ij,ij->i", beta, vartheta)  # (16), the model's
        sum_beta = beta.sum(axis=1)
        theta_n = x[:, nj]
        return {
            "q_ref": q_ref,
            "q_ref_dot": dq_ref,
            "q_error": q_ref - x[:, :nj],
            "q_error_dot": dq_ref - xdot[:, :nj],
            "theta_ref": theta_ref,
            "theta_ref_dot": dtheta_ref,
            "theta_ref_ddot": ddtheta_ref,
            "theta_error": np.array(
                [self.heading.error(r, th) for r, th in zip(theta_ref, theta_n, strict=True)]
            ),
            "theta_error_dot": dtheta_ref - xdot[:, nj],
            "theta_error_ddot": ddtheta_ref - theta_ddot,
            "phi_o_ddot": column["phi_o_ddot"],
            "sigma": column["sigma"],
            "tau": tau,
            "vartheta": vartheta,
            "beta": beta,
            "sum_beta": sum_beta,
            "f": f,
            "f_theta": head_error_perturbation(
                sum_beta, z[:, 0], z[:, 1], self.tracking.k_p, self.tracking.k_d
            ),
            "cross_track_error": column["cross_track"],
        }
