"""Stability analysis of the head-angle / compensator loop (Rezapour et al. 2014, Sec. V).

On the invariant manifold where the joint tracking errors of (25) are zero, the
closed loop of (24), (29) and (32) reduces to a linear system in
``x_hat = [theta_tilde, phi_o, theta_tilde_dot, phi_o_dot]`` driven by exogenous
signals (friction ``f_thetaN``, gait accelerations ``S_i''``, ``theta_ref''``).
This module builds two versions of that system and computes the quantities of
Theorems I and II for them:

* the paper's model ``A_hat`` of (42) (:func:`paper_a_hat`), whose third row
  uses the paper's perturbation ``f_Theta = -(k_p phi_o + k_d phi_o')`` of (34);
* the exact reduced model (:func:`exact_reduced_matrix`), which follows from
  substituting (24), (29) and (32) into (28); its perturbation is
  ``f_Theta = (sum beta)(k_p phi_o + k_d phi_o')`` and it has a double zero
  eigenvalue (a 2x2 Jordan block) for every choice of gains.

Findings (all computed here, nothing asserted): the paper's ``A_hat`` is
Hurwitz for all positive gains iff ``sum beta < -1``; at ``sum beta = -1`` it
equals the exact matrix (double zero eigenvalue) and for ``-1 < sum beta < 0``
it has a real positive eigenvalue. The exact reduced system is never Hurwitz:
``theta_tilde + (sum beta) phi_o`` is a double integrator of
``-f_thetaN - sum_i beta_i S_i'' + theta_ref''``. Boundedness of ``phi_o`` in
simulation therefore relies on friction, which the analysis treats as input.

Notes on the paper's text (what this module does instead):

* (29): brackets unbalanced; read with ``2 k_p phi_o + 2 k_d phi_o'`` inside the
  beta-weighted sum and ``sigma`` outside (this reproduces (30)-(31)).
* (32): ``k_theta_d`` multiplies ``theta_tilde_dot``, not ``theta_dot``.
* (47): the identity is 4x4, not 2x2.

Layout: :mod:`.matrices` (the matrices and the Hurwitz test), :mod:`.gains`
(Lyapunov P, the bound (46), the H-infinity norm), :mod:`.bounds` (the ultimate
bounds of Theorem II, with the notes on (51)-(67)), :mod:`.report`
(:class:`StabilityReport` and the tables). Every public name is re-exported here.
"""

from __future__ import annotations

from .bounds import UltimateBound, theta_error_ultimate_bound, ultimate_bound
from .gains import head_error_lyapunov, hinf_norm, l2_gain_bound, lyapunov_p_hat
from .matrices import (
    HURWITZ_RTOL,
    exact_input_matrix,
    exact_reduced_eigenvalues,
    exact_reduced_matrix,
    head_error_matrix,
    is_hurwitz,
    paper_a_hat,
    paper_b_hat,
    paper_c_hat,
)
from .report import StabilityReport, analyze, analyze_range, range_table

__all__ = [
    "HURWITZ_RTOL",
    "StabilityReport",
    "UltimateBound",
    "analyze",
    "analyze_range",
    "exact_input_matrix",
    "exact_reduced_eigenvalues",
    "exact_reduced_matrix",
    "head_error_lyapunov",
    "head_error_matrix",
    "hinf_norm",
    "is_hurwitz",
    "l2_gain_bound",
    "lyapunov_p_hat",
    "paper_a_hat",
    "paper_b_hat",
    "paper_c_hat",
    "range_table",
    "theta_error_ultimate_bound",
    "ultimate_bound",
]
