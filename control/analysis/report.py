"""Both reduced models side by side for one or many sum_beta: :class:`StabilityReport`,
:func:`analyze`, :func:`analyze_range` and the text table :func:`range_table`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from snake_pin.errors import ControllerError

from ._checks import _gains, _negative_sum_beta, _readonly
from .gains import hinf_norm, l2_gain_bound, lyapunov_p_hat
from .matrices import (
    HURWITZ_RTOL,
    exact_input_matrix,
    exact_reduced_eigenvalues,
    exact_reduced_matrix,
    is_hurwitz,
    paper_a_hat,
    paper_b_hat,
    paper_c_hat,
)

__all__ = ["StabilityReport", "analyze", "analyze_range", "range_table"]


def _fmt(x) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    return f"{x:.6g}"


def _fmt_eig(z: complex) -> str:
    if abs(z.imag) < 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}j"


@dataclass(frozen=True, eq=False)
class StabilityReport:
    """Stability quantities of the paper's model (42) and of the exact reduced model.

    Arrays are read-only. Gains refer to ``u = f_Phi2`` (B = e_4) and
    ``y = C_hat x_hat`` with C_hat of (45) for both models.

    Attributes:
        k_p, k_d, k_theta_p, k_theta_d, sum_beta: The inputs.
        a_paper: A_hat of (42).
        a_exact: :func:`exact_reduced_matrix`.
        b_hat: e_4, (44); also the exact input matrix for u = f_Phi2.
        c_hat: (45).
        b_exact_w: :func:`exact_input_matrix` for w = [f_thetaN, sum beta_i S_i'', theta_ref''].
        eig_paper: Eigenvalues of a_paper [1/s], by decreasing real part.
        eig_exact: Closed-form eigenvalues of a_exact [1/s].
        paper_is_hurwitz, exact_is_hurwitz: Hurwitz tests (:func:`is_hurwitz`).
        p_hat_paper, p_hat_exact: P of (47), or None if not Hurwitz.
        gamma_bound_paper, gamma_bound_exact: Bound (46), or None.
        hinf_paper, hinf_exact: True L2 gain (:func:`hinf_norm`), or None.
        hinf_freq_paper: Frequency of the H-inf peak of the paper model [rad/s], or None.
    """

    k_p: float
    k_d: float
    k_theta_p: float
    k_theta_d: float
    sum_beta: float
    a_paper: np.ndarray
    a_exact: np.ndarray
    b_hat: np.ndarray
    c_hat: np.ndarray
    b_exact_w: np.ndarray
    eig_paper: np.ndarray
    eig_exact: np.ndarray
    paper_is_hurwitz: bool
    exact_is_hurwitz: bool
    p_hat_paper: np.ndarray | None
    p_hat_exact: np.ndarray | None
    gamma_bound_paper: float | None
    gamma_bound_exact: float | None
    hinf_paper: float | None
    hinf_exact: float | None
    hinf_freq_paper: float | None

    def summary(self) -> str:
        """A plain-text table comparing the two models."""
        head = (
            f"k_p={_fmt(self.k_p)} k_d={_fmt(self.k_d)} k_theta_p={_fmt(self.k_theta_p)} "
            f"k_theta_d={_fmt(self.k_theta_d)} sum_beta={_fmt(self.sum_beta)}"
        )
        rows = [("quantity", "paper A_hat (42)", "exact reduced")]
        for i in range(4):
            rows.append(
                (f"eigenvalue {i + 1}", _fmt_eig(self.eig_paper[i]), _fmt_eig(self.eig_exact[i]))
            )
        rows += [
            (
                "max Re eig",
                _fmt(float(self.eig_paper.real.max())),
                _fmt(float(self.eig_exact.real.max())),
            ),
            ("Hurwitz", _fmt(self.paper_is_hurwitz), _fmt(self.exact_is_hurwitz)),
            ("gamma bound (46)", _fmt(self.gamma_bound_paper), _fmt(self.gamma_bound_exact)),
            ("true L2 gain (H-inf)", _fmt(self.hinf_paper), _fmt(self.hinf_exact)),
            ("H-inf peak freq [rad/s]", _fmt(self.hinf_freq_paper), "-"),
        ]
        widths = [max(len(r[k]) for r in rows) for k in range(3)]
        lines = [head]
        for j, r in enumerate(rows):
            lines.append(
                "  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip()
            )
            if j == 0:
                lines.append("  ".join("-" * w for w in widths))
        return "\n".join(lines)


def _gains_of(
    a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray | None, float | None, float | None, float | None]:
    if not is_hurwitz(a):
        return None, None, None, None
    p = lyapunov_p_hat(a)
    gain, freq = hinf_norm(a, b, c)
    return p, l2_gain_bound(a, b, c), gain, freq


def analyze(
    k_p: float, k_d: float, k_theta_p: float, k_theta_d: float, sum_beta: float
) -> StabilityReport:
    """Build both models for one sum_beta and compute their stability quantities.

    Args:
        k_p, k_d, k_theta_p, k_theta_d: Positive gains (see :func:`paper_a_hat`).
        sum_beta: ``sum_i beta_i`` (< 0).

    Returns:
        A :class:`StabilityReport`.

    Raises:
        ControllerError: Bad gains or sum_beta >= 0.
    """
    gains = _gains(k_p, k_d, k_theta_p, k_theta_d)
    b = _negative_sum_beta(sum_beta)
    a_p = paper_a_hat(*gains, b)
    a_e = exact_reduced_matrix(*gains, b)
    b_hat, c_hat = paper_b_hat(), paper_c_hat()
    eig_p = np.linalg.eigvals(a_p).astype(complex)
    eig_p = eig_p[np.argsort(-eig_p.real, kind="stable")]
    eig_e = exact_reduced_eigenvalues(*gains, b)
    p_p, gb_p, hi_p, fr_p = _gains_of(a_p, b_hat, c_hat)
    exact_hurwitz = bool(eig_e.real.max() < -HURWITZ_RTOL * max(1.0, float(np.linalg.norm(a_e, 2))))
    p_e, gb_e, hi_e, _ = _gains_of(a_e, b_hat, c_hat) if exact_hurwitz else (None,) * 4
    return StabilityReport(
        k_p=gains[0],
        k_d=gains[1],
        k_theta_p=gains[2],
        k_theta_d=gains[3],
        sum_beta=b,
        a_paper=_readonly(a_p),
        a_exact=_readonly(a_e),
        b_hat=_readonly(b_hat),
        c_hat=_readonly(c_hat),
        b_exact_w=_readonly(exact_input_matrix(b)),
        eig_paper=_readonly(eig_p),
        eig_exact=_readonly(eig_e),
        paper_is_hurwitz=p_p is not None,
        exact_is_hurwitz=exact_hurwitz,
        p_hat_paper=None if p_p is None else _readonly(p_p),
        p_hat_exact=None if p_e is None else _readonly(p_e),
        gamma_bound_paper=gb_p,
        gamma_bound_exact=gb_e,
        hinf_paper=hi_p,
        hinf_exact=hi_e,
        hinf_freq_paper=fr_p,
    )


def analyze_range(
    k_p: float, k_d: float, k_theta_p: float, k_theta_d: float, sum_betas: ArrayLike
) -> list[StabilityReport]:
    """:func:`analyze` for each value of a 1-D sequence of sum_beta values (all < 0).

    Raises:
        ControllerError: Bad gains, an empty or non-1-D sum_betas, or a value >= 0.
    """
    try:
        values = np.asarray(sum_betas, dtype=float)
    except (TypeError, ValueError):
        raise ControllerError(
            f"sum_betas must be a sequence of numbers, got {sum_betas!r}"
        ) from None
    if values.ndim != 1 or values.size == 0:
        raise ControllerError(
            f"sum_betas must be a non-empty 1-D sequence, got shape {values.shape}"
        )
    return [analyze(k_p, k_d, k_theta_p, k_theta_d, float(v)) for v in values]


def range_table(reports: Sequence[StabilityReport]) -> str:
    """A plain-text table, one line per report of :func:`analyze_range`."""
    header = (
        "sum_beta",
        "maxRe paper",
        "Hurwitz",
        "gamma (46)",
        "H-inf",
        "maxRe exact",
        "Hurwitz exact",
    )
    rows = [header]
    for r in reports:
        rows.append(
            (
                _fmt(r.sum_beta),
                _fmt(float(r.eig_paper.real.max())),
                _fmt(r.paper_is_hurwitz),
                _fmt(r.gamma_bound_paper),
                _fmt(r.hinf_paper),
                _fmt(float(r.eig_exact.real.max())),
                _fmt(r.exact_is_hurwitz),
            )
        )
    widths = [max(len(row[k]) for row in rows) for k in range(len(header))]
    lines = []
    for j, row in enumerate(rows):
        lines.append("  ".join(cell.rjust(w) for cell, w in zip(row, widths, strict=True)))
        if j == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)
