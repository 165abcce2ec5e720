"""Partial feedback linearisation, eqs. (12)-(18) of the paper, as pure functions.

With x = [q_a, q_u] (q_a the N - 1 joint angles, q_u = [theta_N, p_x, p_y])
and the equations of motion M xddot + h = [psi; 0] (h: Coriolis, centripetal
and friction terms, ``h = C xdot + tau_ext``), the change of input

    psi = alpha vartheta + zeta                                          (14)

gives qddot_a = vartheta (15), thetaN_ddot = f_thetaN + beta . vartheta (16),
and p_ddot = (f_x, f_y) (17)-(18).

:func:`partial_linearization_terms` does this for any (M, h). The snake's own
path (:meth:`snake_pin.Snake.partial_linearization`) uses the structure of the
paper's coordinates instead: p is the CM, so M's p block is m I, p decouples
from the angles, p_ddot is the total friction force over m, and the Schur
complement alpha does not depend on which angle stands for the orientation.
:func:`cm_reduced_terms` eliminates the root's linear velocity from
Pinocchio's (M, nle) through the CM, and :func:`reduced_linearization` takes the
Schur complement with respect to the root's angular velocity: O(N^2), no inverse of
the velocity map, no (N+2) x (N+2) products. :class:`FactoredLinearization` keeps
only what a controller needs per step (beta, f and the torques psi(vartheta), without
forming alpha), in numpy (:func:`factored_linearization`) or as straight-line Python
generated for one snake (:func:`scalar_linearization`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "FactoredLinearization",
    "PartialLinearization",
    "ScalarSpec",
    "factored_linearization",
    "scalar_linearization",
    "scalar_linearization_source",
    "cm_reduced_terms",
    "partial_linearization_terms",
    "reduced_linearization",
]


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


def cm_reduced_terms(
    M: np.ndarray, nle: np.ndarray, total_mass: float
) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio's equations of motion with the root's linear velocity eliminated.

    With v = [v_l (root linear, LOCAL), w_pin (root angular rate and joint rates)],
    M = [[m I, B], [B^T, A]]: B w_pin / m is the CM velocity due to w_pin, in the root
    frame. At fixed pdot, v_l = R^T pdot - B w_pin / m and the angular equations read

        K w_pin_dot + y = (generalised forces on w_pin),
        K = A - B^T B / m,   y = nle_w - B^T nle_l / m

    (K is the mass matrix of the motion relative to the CM; the pdot terms drop out
    because p is the CM). O(N^2).

    Args:
        M: (nv, nv) Pinocchio mass matrix (planar root first).
        nle: (nv,) Pinocchio nonlinear effects at (q, v).
        total_mass: m [kg].

    Returns:
        K (N, N) and y (N,), in the order of v[2:].
    """
    Bm = M[:2, 2:] / total_mass
    return M[2:, 2:] - M[:2, 2:].T @ Bm, nle[2:] - Bm.T @ nle[:2]


def reduced_linearization(
    K: np.ndarray,
    y: np.ndarray,
    joint_sign,
    head_path: np.ndarray,
    joint_pos: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """alpha, zeta, beta and f_thetaN of (14)-(16) from K w_pin_dot + y = [0; tau_pin].

    Row 0 (the root's rotation) has no actuator:
    omega_dot = -(K[0, 1:] qddot_pin + y[0]) / K[0, 0]. Substituting it into the joint
    rows gives alpha_pin qddot_pin + zeta_pin = tau_pin with the Schur complement
    alpha_pin = K[1:, 1:] - K[1:, 0] K[0, 1:] / K[0, 0]. In the paper's joints,
    qddot_pin_k = d_k qddot_k, tau_pin_k = d_k tau_k, and
    thetaN_ddot = omega_dot + head_path . qddot_pin. O(N^2).

    Args:
        K, y: From :func:`cm_reduced_terms`, friction included in y.
        joint_sign: d_k, one per paper joint (+-1), or one float when all are equal.
        head_path: a_k of theta_N = phi + gamma_N + sum_k a_k q_pin_k.
        joint_pos: Position of each paper joint among the joints of v[3:];
            None when they are in the same order.

    Returns:
        alpha (N-1, N-1), zeta (N-1,), beta (N-1,) and f_thetaN [rad/s^2].
    """
    k00 = K[0, 0]
    r = K[0, 1:] / k00
    alpha = K[1:, 1:] - K[1:, :1] * r  # K[1:, 0] = K[0, 1:]: K is symmetric
    zeta = y[1:] - r * y[0]
    if joint_pos is not None:
        alpha = alpha[np.ix_(joint_pos, joint_pos)]
        zeta = zeta[joint_pos]
        r = r[joint_pos]
    d = joint_sign
    if isinstance(d, float):  # all joints alike: d d^T = 1
        if d < 0:
            zeta = -zeta
    else:
        alpha = alpha * np.outer(d, d)
        zeta = d * zeta
    return alpha, zeta, d * (head_path - r), float(-y[0] / k00)


class FactoredLinearization:
    """The partial linearisation at one state, factored: what a controller needs per step.

    beta and f of (16)-(18), and the torques psi(vartheta) = alpha vartheta + zeta of (14)
    from the CM-reduced equations K w_pin_dot + y = [0; tau_pin] (see
    :func:`cm_reduced_terms`) without forming alpha (or K): with
    omega_dot = -(K[0, 1:] qddot_pin + y[0]) / K[0, 0], the torques are the joint rows
    tau_pin = K[1:] [omega_dot; qddot_pin] + y[1:], and K[1:] a = A[1:] a - B[:, 1:]^T B a / m.
    Built by :func:`factored_linearization` (numpy) or by the code that
    :func:`scalar_linearization` generates (Python numbers); both give the same numbers.

    Attributes:
        beta: The coefficients of vartheta in (16), (N-1,): an ndarray, or a list of
            floats from the generated scalar code.
        f_theta, f_x, f_y: f of (16)-(18) [rad/s^2, m/s^2, m/s^2].
    """

    __slots__ = ("beta", "f_theta", "f_x", "f_y", "_torques", "_args", "_full")

    def __init__(self, beta, f_theta, f_x, f_y, torques, args, full=None):
        self.beta = beta
        self.f_theta = f_theta
        self.f_x = f_x
        self.f_y = f_y
        self._torques = torques  # torques(*args, vartheta) -> ndarray
        self._args = args
        self._full = full  # full(*args) -> (alpha, zeta), if there is such a function

    @property
    def f(self) -> np.ndarray:
        """[f_thetaN, f_x, f_y]."""
        return np.array((self.f_theta, self.f_x, self.f_y))

    def torques(self, vartheta) -> np.ndarray:
        """psi = alpha vartheta + zeta (14): joint torques [N m] giving qddot = vartheta."""
        return self._torques(*self._args, vartheta)

    def partial_linearization(self) -> PartialLinearization:
        """The full :class:`PartialLinearization` (forms alpha and zeta)."""
        n = len(self.beta)
        if self._full is not None:
            alpha, zeta = self._full(*self._args)
            alpha, zeta = np.array(alpha), np.array(zeta)
        else:  # column by column
            eye = np.eye(n)
            zeta = self.torques(np.zeros(n))
            alpha = np.column_stack([self.torques(eye[j]) - zeta for j in range(n)])
        beta = np.array(self.beta, dtype=float)
        coupling = np.zeros((3, n))
        coupling[0] = beta
        return PartialLinearization(alpha=alpha, zeta=zeta, beta=beta, f=self.f, coupling=coupling)


def _torques_np(M, y, kq, k00, m, joint_pos, joint_sign, vartheta) -> np.ndarray:
    a = np.empty(len(y))
    if joint_pos is None:  # qddot_pin
        np.multiply(vartheta, joint_sign, out=a[1:])
    else:
        a[1:][joint_pos] = joint_sign * np.asarray(vartheta, dtype=float)
    a[0] = -(kq @ a[1:] + y[0]) / k00  # omega_dot
    r = M[:, 2:] @ a  # r[:2] = B a, r[3:] = A[1:] a
    tau_pin = r[3:] - M[:2, 3:].T @ (r[:2] / m) + y[1:]
    return joint_sign * (tau_pin if joint_pos is None else tau_pin[joint_pos])


def factored_linearization(
    M: np.ndarray,
    nle: np.ndarray,
    friction_pin: np.ndarray,
    friction_total: complex,
    total_mass: float,
    joint_pos: np.ndarray | None,
    joint_sign,
    head_path: np.ndarray,
) -> FactoredLinearization:
    """:class:`FactoredLinearization` from Pinocchio's (M, nle) and the friction, in numpy.

    O(N) besides products with M (no N x N temporaries).

    Args:
        M, nle: Pinocchio's mass matrix and nonlinear effects at (q, v).
        friction_pin: The friction's generalised force on w_pin = v[2:] (N,) [N m].
        friction_total: Sum of the link friction forces (complex, WORLD) [N].
        total_mass: m [kg].
        joint_pos: Position of each paper joint among the joints of v[3:]; None when
            they are in the same order.
        joint_sign: d_k per paper joint, or one float when all are equal.
        head_path: a_k per paper joint.
    """
    m = total_mass
    B = M[:2, 2:]
    k0 = M[2, 2:] - (B[:, 0] / m) @ B  # row 0 of K = A - B^T B / m
    y = nle[2:] - B.T @ (nle[:2] / m) - friction_pin
    k00 = float(k0[0])
    kq = k0[1:]
    r = kq / k00 if joint_pos is None else kq[joint_pos] / k00
    return FactoredLinearization(
        joint_sign * (head_path - r),
        -float(y[0]) / k00,
        friction_total.real / m,
        friction_total.imag / m,
        _torques_np,
        (M, y, kq, k00, m, joint_pos, joint_sign),
    )


@dataclass(frozen=True)
class ScalarSpec:
    """The constants of one snake that :func:`scalar_linearization` writes into its code.

    Attributes:
        n_links: N.
        joints: Per paper joint k: (d_k, c_k, head_path_k, index of its angle in
            Pinocchio's q, True if it is stored as (cos, sin), position in w_pin[1:]).
        q_template: Pinocchio's q at the neutral configuration, root at the origin.
        head_offset: gamma_N [rad].
        total_mass: m [kg].
        head_side, tail_side: i times the in-plane position of joint k in the CM frame of
            link k, resp. k + 1 (complex) [m] (see :class:`snake_pin.state.PlanarChain`).
        mu: (sum_{l > k} m_l) / m per joint.
        c_t, c_n: Friction coefficients per link [N s/m].
    """

    n_links: int
    joints: tuple
    q_template: tuple
    head_offset: float
    total_mass: float
    head_side: tuple
    tail_side: tuple
    mu: tuple
    c_t: tuple
    c_n: tuple


def _sum(terms) -> str:
    terms = list(terms)
    return " + ".join(terms) if terms else "0.0"


def _scaled(coef: float, name: str) -> str | None:
    """coef * name as source, None for coef == 0."""
    if coef == 0.0:
        return None
    if coef == 1.0:
        return name
    if coef == -1.0:
        return f"-{name}"
    return f"{coef!r} * {name}"


def _friction_lines(spec: ScalarSpec) -> list[str]:
    """Source lines: from t{i} (theta), u{i} (thetadot), px, py to Q{i} and FT.

    The O(N) sums of :meth:`snake_pin.state.PlanarChain.friction`, written out:
    D_k = c_{k+1} - c_k, cdot_i = pdot - mu . Ddot + sum_{k < i} Ddot_k, and the virtual
    work of the link forces F_i through dD_k is Re(conj(G_k) dD_k) with
    G_k = sum_{i > k} F_i - mu_k sum_i F_i.
    """
    n = spec.n_links
    lines = [f"E{i} = rect(1.0, t{i})" for i in range(n)]
    for k in range(n - 1):
        lines.append(f"ea{k} = E{k} * {spec.head_side[k]!r}")
        lines.append(f"eb{k} = E{k + 1} * {spec.tail_side[k]!r}")
        lines.append(f"dd{k} = u{k} * ea{k} - u{k + 1} * eb{k}")
    mu_dd = _sum(f"{spec.mu[k]!r} * dd{k}" for k in range(n - 1))
    lines.append(f"c0 = complex(px, py) - ({mu_dd})")
    lines += [f"c{i} = c{i - 1} + dd{i - 1}" for i in range(1, n)]
    for i in range(n):
        # the local force -(c_t v_t + i c_n v_n), v_t + i v_n = conj(E) c, turned back to
        # WORLD: F = c_plus c + c_minus E^2 conj(c)
        c_plus, c_minus = -(spec.c_t[i] + spec.c_n[i]) / 2.0, (spec.c_n[i] - spec.c_t[i]) / 2.0
        iso = f"{c_plus!r} * c{i}"
        if c_minus == 0.0:
            lines.append(f"F{i} = {iso}")
        else:
            lines.append(f"F{i} = {iso} + {c_minus!r} * (E{i} * E{i}) * c{i}.conjugate()")
    lines.append(f"FT = {_sum(f'F{i}' for i in range(n))}")
    lines.append(f"S{n - 2} = F{n - 1}")
    lines += [f"S{k} = S{k + 1} + F{k + 1}" for k in range(n - 3, -1, -1)]
    lines += [f"G{k} = (S{k} - {spec.mu[k]!r} * FT).conjugate()" for k in range(n - 1)]
    for i in range(n):
        parts = []
        if i < n - 1:
            parts.append(f"(G{i} * ea{i}).real")
        if i > 0:
            parts.append(f"- (G{i - 1} * eb{i - 1}).real")
        lines.append(f"Q{i} = {' '.join(parts)}")
    return lines


def _angle_lines(n: int) -> list[str]:
    """Source lines: link angles t{i} and rates u{i} from x{j}, v{j} (suffix sums)."""
    lines = [f"t{n - 1} = x{n - 1}", f"u{n - 1} = v{n - 1}"]
    for i in range(n - 2, -1, -1):
        lines += [f"t{i} = t{i + 1} + x{i}", f"u{i} = u{i + 1} + v{i}"]
    return lines


def _configuration_lines(spec: ScalarSpec) -> list[str]:
    """Source lines: x{i}, v{i} from X, V; Pinocchio's q with the root at the origin
    (StateMap.shape_configuration) and cp, sp = cos, sin of the root angle."""
    n, nj = spec.n_links, spec.n_links - 1
    X = ", ".join(f"x{i}" for i in range(n + 2))
    V = ", ".join(f"v{i}" for i in range(n + 2))
    lines = [f"{X}, = X", f"{V}, = V"]
    q = [repr(float(value)) for value in spec.q_template]
    q[2], q[3] = "cp", "sp"
    phi = [f"x{nj}" if spec.head_offset == 0.0 else f"x{nj} - {spec.head_offset!r}"]
    for k, (d, c, hp, iq, unbounded, _) in enumerate(spec.joints):
        angle = f"x{k}" if c == 0.0 else f"(x{k} - {c!r})"
        lines.append(f"a{k} = {angle if d > 0 else '-' + angle}")
        term = _scaled(hp, f"a{k}")
        if term is not None:
            phi.append(f"- ({term})")
        if unbounded:
            q[iq], q[iq + 1] = f"cos(a{k})", f"sin(a{k})"
        else:
            q[iq] = f"a{k}"
    lines += [f"phi = {' '.join(phi)}", "cp = cos(phi)", "sp = sin(phi)"]
    lines.append(f"q = array([{', '.join(q)}])")
    return lines


def _rate_lines(spec: ScalarSpec) -> list[str]:
    """Source lines: w{j} = w_pin = v[2:] (G xdot[:N]) from v{i}."""
    nj = spec.n_links - 1
    omega = [f"v{nj}"]
    lines = []
    for k, (d, _, hp, _, _, pos) in enumerate(spec.joints):
        lines.append(f"w{pos + 1} = {'' if d > 0 else '-'}v{k}")
        term = _scaled(hp, f"w{pos + 1}")
        if term is not None:
            omega.append(f"- ({term})")
    lines.append(f"w0 = {' '.join(omega)}")
    return lines


def _pin_force_lines(spec: ScalarSpec) -> list[str]:
    """Source lines: fp{j} = P^T Q, the friction as a force on w_pin (StateMap.P)."""
    n, nj = spec.n_links, spec.n_links - 1
    lines = ["P0 = Q0"] + [f"P{i} = P{i - 1} + Q{i}" for i in range(1, n)]
    lines.append(f"fp0 = P{nj}")
    for k, (d, _, hp, _, _, pos) in enumerate(spec.joints):
        terms = filter(None, [_scaled(d, f"P{k}"), _scaled(hp, f"P{nj}")])
        lines.append(f"fp{pos + 1} = {_sum(terms)}")
    return lines


def scalar_linearization_source(spec: ScalarSpec) -> str:
    """Python source of the generated functions (see :func:`scalar_linearization`)."""
    n = spec.n_links
    nj = n - 1
    m = repr(spec.total_mass)
    X = ", ".join(f"x{i}" for i in range(n + 2))
    V = ", ".join(f"v{i}" for i in range(n + 2))
    body = _configuration_lines(spec)
    body += ["M = crba(model, data, q, convention).tolist()", "M0 = M[0]", "M1 = M[1]"]
    # v = T^-1 xdot (StateMap.velocity_from_momentum): w_pin, then the root's v_x, v_y
    body += _rate_lines(spec)
    body.append(f"bx = ({_sum(f'M0[{2 + j}] * w{j}' for j in range(n))}) / {m}")
    body.append(f"by = ({_sum(f'M1[{2 + j}] * w{j}' for j in range(n))}) / {m}")
    body.append(f"px = v{n}")
    body.append(f"py = v{n + 1}")
    ws = ", ".join(f"w{j}" for j in range(n))
    body.append(f"v = array([cp * px + sp * py - bx, cp * py - sp * px - by, {ws}])")
    body.append("h = nle(model, data, q, v).tolist()")
    # friction on the link angles, then as a force on w_pin
    body += _angle_lines(n) + _friction_lines(spec) + _pin_force_lines(spec)
    # the CM-reduced equations: row 0 of K and y (factored_linearization)
    body += ["M2 = M[2]", f"b0 = M0[2] / {m}", f"b1 = M1[2] / {m}"]
    body += [f"k{j} = M2[{2 + j}] - b0 * M0[{2 + j}] - b1 * M1[{2 + j}]" for j in range(n)]
    body += [f"n0 = h[0] / {m}", f"n1 = h[1] / {m}"]
    body += [f"y{j} = h[{2 + j}] - M0[{2 + j}] * n0 - M1[{2 + j}] * n1 - fp{j}" for j in range(n)]
    beta = []
    for d, _, hp, _, _, pos in spec.joints:
        core = f"{hp!r} - k{pos + 1} / k0"
        beta.append(f"{'' if d > 0 else '-'}({core})")
    ys = ", ".join(f"y{j}" for j in range(n))
    ks = ", ".join(f"k{j}" for j in range(1, n))
    body.append(
        f"return FL([{', '.join(beta)}], -y0 / k0, FT.real / {m}, FT.imag / {m}, "
        f"torques, (M, ({ys},), ({ks},), k0), full)"
    )
    # torques(M, y, kq, k00, vartheta): FactoredLinearization.torques
    tq = [
        f"{', '.join(f'T{k}' for k in range(nj))}, = vartheta",
        f"{ys}, = y",
        f"{ks}, = kq",
    ]
    for k, (d, _, _, _, _, pos) in enumerate(spec.joints):
        tq.append(f"a{pos + 1} = {'' if d > 0 else '-'}T{k}")
    tq.append(f"a0 = -({_sum(f'k{j} * a{j}' for j in range(1, n))} + y0) / k00")
    tq += ["M0 = M[0]", "M1 = M[1]"]
    tq.append(f"s0 = ({_sum(f'M0[{2 + j}] * a{j}' for j in range(n))}) / {m}")
    tq.append(f"s1 = ({_sum(f'M1[{2 + j}] * a{j}' for j in range(n))}) / {m}")
    for j in range(1, n):
        row = _sum(f"R[{2 + l}] * a{l}" for l in range(n))
        tq += [f"R = M[{2 + j}]", f"e{j} = {row} - M0[{2 + j}] * s0 - M1[{2 + j}] * s1 + y{j}"]
    tau = ", ".join(f"{'' if d > 0 else '-'}e{pos + 1}" for d, _, _, _, _, pos in spec.joints)
    tq.append(f"return array([{tau}])")
    # full(M, y, kq, k00) -> (alpha, zeta) in the paper's joints (reduced_linearization):
    # alpha_pin = K[1:, 1:] - K[1:, 0] K[0, 1:] / K[0, 0],
    # zeta_pin = y[1:] - K[1:, 0] y[0] / K[0, 0]
    fu = [f"{ys}, = y", f"{ks}, = kq", "M0 = M[0]", "M1 = M[1]"]
    for j in range(1, n):
        fu.append(f"R = M[{2 + j}]")
        for l in range(j, n):
            fu.append(
                f"a{j}_{l} = R[{2 + l}] - (M0[{2 + j}] * M0[{2 + l}] + M1[{2 + j}] * M1[{2 + l}])"
                f" / {m} - k{j} * k{l} / k00"
            )
        fu.append(f"z{j} = y{j} - k{j} * y0 / k00")
    rows = []
    for dk, _, _, _, _, pk in spec.joints:
        cells = []
        for dl, _, _, _, _, pl in spec.joints:
            j, l = sorted((pk + 1, pl + 1))
            cells.append(f"{'' if dk * dl > 0 else '-'}a{j}_{l}")
        rows.append(f"[{', '.join(cells)}]")
    zs = ", ".join(f"{'' if d > 0 else '-'}z{pos + 1}" for d, _, _, _, _, pos in spec.joints)
    fu.append(f"return [{', '.join(rows)}], [{zs}]")
    # forward(X, V, T): Snake.forward_dynamics on ABA, with v and the friction mapped by
    # Pinocchio's CM Jacobian and the CM acceleration from Pinocchio
    fw = _configuration_lines(spec)
    fw += [f"{', '.join(f'T{k}' for k in range(nj))}, = tau"]
    fw += ["J = jcom(model, data, q, False).tolist()", "J0 = J[0]", "J1 = J[1]"]
    fw += _rate_lines(spec)
    fw.append(f"ux = v{n} - ({_sum(f'J0[{2 + j}] * w{j}' for j in range(n))})")
    fw.append(f"uy = v{n + 1} - ({_sum(f'J1[{2 + j}] * w{j}' for j in range(n))})")
    fw.append(f"v = array([cp * ux + sp * uy, cp * uy - sp * ux, {ws}])")
    fw += [f"px = v{n}", f"py = v{n + 1}"]
    fw += _angle_lines(n) + _friction_lines(spec) + _pin_force_lines(spec)
    fw += ["fx = FT.real", "fy = FT.imag"]
    torque = {
        pos + 1: f" + {'' if d > 0 else '-'}T{k}" for k, (d, *_, pos) in enumerate(spec.joints)
    }
    tv = ["cp * fx + sp * fy", "cp * fy - sp * fx"]
    tv += [f"fp{j} + J0[{2 + j}] * fx + J1[{2 + j}] * fy{torque.get(j, '')}" for j in range(n)]
    fw.append(f"acc = aba(model, data, q, v, array([{', '.join(tv)}]))")
    fw += ["com(model, data, q, v, acc, False)", "ac = data.acom[0]", "A = acc.tolist()"]
    out = [f"{'' if d > 0 else '-'}A[{3 + pos}]" for d, *_, pos in spec.joints]
    head = ["A[2]"] + [f"{hp!r} * A[{3 + pos}]" for _, _, hp, _, _, pos in spec.joints if hp != 0.0]
    fw.append(f"return array([{', '.join(out)}, {' + '.join(head)}, ac[0], ac[1]])")
    # friction alone, for tests: (x, xdot) -> (Q, FT)
    fr = [f"{X}, = X", f"{V}, = V", f"px = v{n}", f"py = v{n + 1}"]
    fr += _angle_lines(n) + _friction_lines(spec)
    fr.append(f"return [{', '.join(f'Q{i}' for i in range(n))}], FT")

    def indent(lines):
        return "\n".join("    " + line for line in lines)

    return (
        f"def linearize(X, V):\n{indent(body)}\n\n\n"
        f"def torques(M, y, kq, k00, vartheta):\n{indent(tq)}\n\n\n"
        f"def full(M, y, kq, k00):\n{indent(fu)}\n\n\n"
        f"def forward(X, V, tau):\n{indent(fw)}\n\n\n"
        f"def friction(X, V):\n{indent(fr)}\n"
    )


def scalar_linearization(spec: ScalarSpec, model, data, convention):
    """Generate straight-line Python for :class:`FactoredLinearization` of one snake.

    For a few links, Python's per-operation cost dominates: numpy's per-call overhead
    (about a microsecond) exceeds the arithmetic, and loops over lists cost more than
    the operations in them. So the numbers of the snake (joint signs, geometry, masses,
    friction) are written into the code as constants and every sum is unrolled: the
    same formulas as :func:`factored_linearization` and
    :meth:`snake_pin.state.PlanarChain.friction`, O(N) lines besides the O(N^2) products
    with M in ``torques``. The source is returned with the functions (inspect it).

    Args:
        spec: The constants.
        model, data: Pinocchio model and data (for CRBA and the nonlinear effects).
        convention: The CRBA convention.

    Returns:
        (linearize, friction, forward, source): ``linearize(X, V)`` takes x and xdot as
        lists of floats and returns the :class:`FactoredLinearization`;
        ``friction(X, V)`` returns (Q, total friction force) as
        :meth:`~snake_pin.state.PlanarChain.friction`; ``forward(X, V, tau)`` returns
        xddot as :meth:`snake_pin.Snake.forward_dynamics` (Pinocchio's ABA).
    """
    import math
    from cmath import rect

    import pinocchio as pin

    source = scalar_linearization_source(spec)
    namespace = {
        "array": np.array,
        "cos": math.cos,
        "sin": math.sin,
        "rect": rect,
        "crba": pin.crba,
        "nle": pin.nonLinearEffects,
        "jcom": pin.jacobianCenterOfMass,
        "aba": pin.aba,
        "com": pin.centerOfMass,
        "model": model,
        "data": data,
        "convention": convention,
        "FL": FactoredLinearization,
    }
    exec(compile(source, f"<scalar linearization, N = {spec.n_links}>", "exec"), namespace)
    return namespace["linearize"], namespace["friction"], namespace["forward"], source
