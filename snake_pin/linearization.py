"""Partial feedback linearisation, eqs. (12)-(18) of the paper.

With x = [q_a, q_u] (q_a the N - 1 joint angles, q_u = [theta_N, p_x, p_y])
and the equations of motion M xddot + h = [psi; 0] (h: Coriolis, centripetal
and environment terms, ``h = C xdot + tau_ext``), the change of input

    psi = alpha vartheta + zeta                                          (14)

gives qddot_a = vartheta (15), thetaN_ddot = f_thetaN + beta . vartheta (16),
and p_ddot = (f_x, f_y) + (coupling rows 1, 2) . vartheta (17)-(18); those rows vanish
without added mass (p is the CM).

:class:`PartialLinearization` holds the terms at one state, and :class:`DynamicsTerms`
the equations of motion with them (what :meth:`snake_pin.Snake.dynamics_terms` returns);
:func:`partial_linearization_terms` computes them from any (M, h) in numpy (the snake's
own path is the compiled :func:`snake_pin.kernels.dynamics_terms`, the same algebra).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["DynamicsTerms", "PartialLinearization", "partial_linearization_terms"]


@dataclass(frozen=True)
class PartialLinearization:
    """The terms of (14)-(18) at one state.

    Attributes:
        alpha: (N-1, N-1) ``m11 - m12 m22^-1 m21`` [kg m^2].
        zeta: (N-1,) ``h1 - m12 m22^-1 h2`` [N m].
        beta: (N-1,) the coefficients of vartheta in (16) [-]: first row of
            ``-m22^-1 m21``; depends on q_a only.
        f: (3,) ``[f_thetaN, f_x, f_y] = -m22^-1 h2`` [rad/s^2, m/s^2, m/s^2].
        coupling: (3, N-1) the full ``-m22^-1 m21``; its p rows vanish in CM coordinates.
    """

    alpha: np.ndarray
    zeta: np.ndarray
    beta: np.ndarray
    f: np.ndarray
    coupling: np.ndarray

    @property
    def sum_beta(self) -> float:
        """sum_i beta_i, assumed a negative constant by the paper (Assumption I)."""
        return float(np.sum(self.beta))

    def torques(self, vartheta: np.ndarray) -> np.ndarray:
        """psi = alpha vartheta + zeta (14): joint torques [N m] giving qddot_a = vartheta."""
        return self.alpha @ vartheta + self.zeta

    def unactuated_acceleration(self, vartheta: np.ndarray) -> np.ndarray:
        """[thetaN_ddot, p_x_ddot, p_y_ddot] under qddot_a = vartheta, (16)-(18)."""
        return self.f + self.coupling @ vartheta


def partial_linearization_terms(
    M: np.ndarray, h: np.ndarray, n_joints: int
) -> PartialLinearization:
    """Split M xddot + h = [psi; 0] into the partially linearised form.

    Args:
        M: (N+2, N+2) mass matrix in the paper's coordinates.
        h: (N+2,) Coriolis, centripetal and friction terms (``h = C xdot + tau_ext``).
        n_joints: N - 1, the number of actuated coordinates (first in x).

    Returns:
        The :class:`PartialLinearization`.
    """
    a = slice(0, n_joints)
    u = slice(n_joints, None)
    m11, m12, m21, m22 = M[a, a], M[a, u], M[u, a], M[u, u]
    h1, h2 = h[a], h[u]
    sol = np.linalg.solve(m22, np.column_stack([m21, h2]))
    m22_inv_m21, m22_inv_h2 = sol[:, :n_joints], sol[:, n_joints]
    alpha = m11 - m12 @ m22_inv_m21
    zeta = h1 - m12 @ m22_inv_h2
    coupling = -m22_inv_m21
    return PartialLinearization(
        alpha=alpha, zeta=zeta, beta=coupling[0].copy(), f=-m22_inv_h2, coupling=coupling
    )


class DynamicsTerms(NamedTuple):
    """The equations of motion at one state, in the paper's coordinates: the typed record
    the compiled kernels write (:func:`snake_pin.kernels.dynamics_terms`) and read
    (:func:`snake_pin.kernels.forward_from_terms`, a controller's compiled law).

    ``mass_matrix @ xddot + bias = [tau; 0, 0, 0]``, and their partial linearisation
    (14)-(18): ``alpha @ qddot + zeta = tau``, ``(theta_N, p)'' = f + coupling @ qddot``.

    Attributes:
        mass_matrix: M_x (N+2, N+2) [kg, kg m, kg m^2] (added mass included).
        bias: h_x = C xdot - F_env (N+2,) [N m, N].
        alpha: (N-1, N-1) [kg m^2]; zeta: (N-1,) [N m].
        coupling: (3, N-1) -m22^-1 m21; row 0 is beta [-].
        f: (3,) [f_thetaN, f_x, f_y] [rad/s^2, m/s^2, m/s^2].
    """

    mass_matrix: np.ndarray
    bias: np.ndarray
    alpha: np.ndarray
    zeta: np.ndarray
    coupling: np.ndarray
    f: np.ndarray

    @staticmethod
    def empty(n_links: int) -> DynamicsTerms:
        """Zeroed scratch arrays for a snake of N links (what the kernels write into)."""
        n, n_joints = n_links + 2, n_links - 1
        return DynamicsTerms(
            mass_matrix=np.zeros((n, n)),
            bias=np.zeros(n),
            alpha=np.zeros((n_joints, n_joints)),
            zeta=np.zeros(n_joints),
            coupling=np.zeros((3, n_joints)),
            f=np.zeros(3),
        )
