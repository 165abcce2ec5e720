"""Measured outcomes of a path-following run, from a :class:`snake_pin.Trajectory`.

This module is the one place where a run's outcomes are defined; other modules
(e.g. :mod:`snake_control.experiments`) call these functions rather than
recompute them. Except :func:`mean_forward_speed`, which needs only the states,
the trajectory must come from :class:`snake_control.PathFollowingController`
(it needs the recorded signals ``q_error``, ``theta_error``, ``sum_beta``,
``f_theta``, ``theta_error_dot``, ``theta_error_ddot`` and
``cross_track_error``).
"""

from __future__ import annotations

import math

import numpy as np

from snake_pin import SnakePinError, Trajectory

from .errors import GuidanceError
from .paths import Line, Path, path_from_dict

__all__ = [
    "G",
    "along_track_progress",
    "along_track_speed",
    "convergence_time",
    "cost_of_transport",
    "joint_work",
    "joint_error_decay_rate",
    "joint_limit_violations",
    "mean_forward_speed",
    "path_cross_track_error",
    "path_direction",
    "path_following_summary",
    "path_of",
    "total_mass_of",
    "reduced_dynamics_residual",
    "run_summary",
    "summary_lines",
]

#: The summary entries printed after a run (all of them go to summary.json).
HEADLINE_KEYS = (
    "max_joint_error_after_settle_rad",
    "joint_error_decay_rate_per_s",
    "predicted_joint_error_decay_rate_per_s",
    "max_head_error_after_settle_rad",
    "max_abs_phi_o_rad",
    "initial_cross_track_error_m",
    "final_cross_track_error_m",
    "path_convergence_time_s",
    "mean_forward_speed_m_per_s",
    "sum_beta_min",
    "sum_beta_max",
)

_REQUIRED = ("q_error", "theta_error", "cross_track_error", "sum_beta")

#: Standard gravity [m/s^2] of the cost of transport.
G = 9.81


def _require(traj: Trajectory):
    missing = [k for k in _REQUIRED if k not in traj.signals]
    if missing:
        raise SnakePinError(
            f"trajectory lacks the signals {missing}; run it with PathFollowingController "
            "and record_signals=True"
        )


def _guidance_record(traj: Trajectory) -> dict:
    """``traj.meta.controller["guidance"]`` ({} when absent), or GuidanceError."""
    guidance = traj.meta.controller.get("guidance", {})
    if not isinstance(guidance, dict):
        raise GuidanceError(
            "trajectory meta controller 'guidance' must be a JSON object, got "
            f"{type(guidance).__name__}"
        )
    return guidance


def path_direction(traj: Trajectory) -> np.ndarray:
    """Unit direction of travel along the path, WORLD frame, shape (2,).

    Read from ``traj.meta.controller["guidance"]["direction"]`` (what
    :class:`snake_control.PathFollowingController` records); the world x-axis
    when the trajectory does not say.
    """
    guidance = _guidance_record(traj)
    try:
        d = np.asarray(guidance.get("direction", (1.0, 0.0)), dtype=float)
    except (TypeError, ValueError):
        d = np.full(1, math.nan)  # not two numbers: refused below
    norm = float(np.linalg.norm(d)) if d.shape == (2,) else math.nan
    if not math.isfinite(norm) or norm == 0.0:
        said = guidance.get("direction")
        raise SnakePinError(f"trajectory meta has a bad path direction {said!r:.200}")
    return d / norm


def path_of(traj: Trajectory) -> Path:
    """The path the run followed, rebuilt from its record.

    ``traj.meta.controller["guidance"]["path"]`` (a path's ``describe()``) when present;
    else, for records made before paths existed, the straight line through
    ``guidance["point"]`` (default the origin) along :func:`path_direction`.
    """
    guidance = _guidance_record(traj)
    if "path" in guidance:
        return path_from_dict(guidance["path"])
    path_direction(traj)  # the same check of the recorded direction
    return Line(
        point=guidance.get("point", (0.0, 0.0)), direction=guidance.get("direction", (1.0, 0.0))
    )


def path_cross_track_error(traj: Trajectory, path: Path | None = None) -> np.ndarray:
    """Signed distance of the CM from the path at each sample (T,) [m], positive to the left.

    Against the whole path (default :func:`path_of`): for way-points the signed distance
    to the NEAREST segment (the controller's signal ``cross_track_error`` is the distance
    to the active segment's line instead); for line, circle and spline the same closest
    point as the controller's.
    """
    path = path_of(traj) if path is None else path
    return path.cross_track_of(traj.p)


def along_track_progress(traj: Trajectory, path: Path | None = None) -> np.ndarray:
    """Arc length of the CM's closest point along the path at each sample (T,) [m].

    ``path.along_track`` of each sample, unwrapped over laps on a closed course (a circle,
    a closed spline, looped way-points): one lap adds ``path.lap_length()``, a lap backwards
    subtracts it, so s(t) - s(0) is the distance travelled along the path. The unwrapping
    assumes less than half a lap between samples.
    """
    path = path_of(traj) if path is None else path
    s = path.along_track_of(traj.p)
    period = path.lap_length()
    if period is not None and len(s) > 1:
        s = np.unwrap(s, period=period)
    return s


def along_track_speed(
    traj: Trajectory,
    t_start: float | None = None,
    t_end: float | None = None,
    path: Path | None = None,
) -> float | None:
    """Mean speed along the path [m/s]: (s(t_b) - s(t_a)) / (t_b - t_a) with s of
    :func:`along_track_progress` and t_a, t_b the first and last samples in the window
    (the whole run by default). None with fewer than two samples at distinct times."""
    t = np.asarray(traj.t, dtype=float)
    mask = np.ones(t.shape, dtype=bool)
    if t_start is not None:
        mask &= t >= t_start
    if t_end is not None:
        mask &= t <= t_end
    idx = np.flatnonzero(mask)
    if idx.size < 2 or t[idx[-1]] <= t[idx[0]]:
        return None
    s = along_track_progress(traj, path)
    a, b = idx[0], idx[-1]
    return float((s[b] - s[a]) / (t[b] - t[a]))


def convergence_time(t, e, tolerance: float) -> float | None:
    """The first sample time after which |e| stays <= ``tolerance`` to the end [s]: t[0]
    when it always does, None when the last sample is still outside."""
    e = np.asarray(e, dtype=float)
    outside = np.flatnonzero(~(np.abs(e) <= tolerance))
    if outside.size == 0:
        return float(t[0])
    if outside[-1] == len(e) - 1:
        return None
    return float(t[outside[-1] + 1])


def joint_work(traj: Trajectory, t_start: float | None = None) -> tuple[float, float]:
    """(net, positive) work of the joint torques over the run [J] (from ``t_start`` [s] on,
    if given).

    Joint power P_i = tau_i q_i' [W] from the recorded torques (signal ``tau``, what the
    controller applied) and the joint rates of the state. Net work: integral of sum_i P_i
    (energy returned by a joint that is being driven back counts against it); positive
    work: integral of sum_i max(P_i, 0), the energy spent by actuators that cannot
    regenerate. Trapezoidal rule on the samples: sample well below the gait period (the
    default dt_sample 0.05 s against the paper's 2 s); max(P, 0) between samples of
    opposite sign is not resolved.
    """
    if "tau" not in traj.signals:
        raise SnakePinError("trajectory lacks the signal 'tau'; run it with record_signals=True")
    power = np.asarray(traj.signals["tau"], dtype=float) * traj.q_dot
    t = np.asarray(traj.t, dtype=float)
    if t_start is not None:
        after = t >= t_start
        power, t = power[after], t[after]
    if len(t) < 2:
        return 0.0, 0.0
    net = float(np.trapezoid(power.sum(axis=1), t))
    positive = float(np.trapezoid(np.maximum(power, 0.0).sum(axis=1), t))
    return net, positive


def joint_limit_violations(traj: Trajectory, limits) -> tuple[np.ndarray, np.ndarray]:
    """How far and how long each joint went beyond its limits (the simulation does not
    enforce them): ``(max_excess, time_outside)``, each of shape (N - 1,).

    ``limits`` is (N - 1, 2) [rad], [lower, upper] of each q_i in the paper's sign
    convention (``snake.chain.joint_limits``; -inf, inf: no limit). max_excess: the
    largest distance of q_i beyond them over the samples [rad], 0 when within; time_outside
    [s]: the trapezoidal rule on the samples (an interval with one end outside counts
    half). Raises SnakePinError for limits that are not (N - 1, 2) numbers, lower <= upper.
    """
    q = np.asarray(traj.q, dtype=float)
    try:
        lim = np.asarray(limits, dtype=float)
    except (TypeError, ValueError):
        lim = np.full((0, 0), math.nan)
    if lim.shape != (q.shape[1], 2) or not np.all(lim[:, 0] <= lim[:, 1]):  # NaN too
        raise SnakePinError(
            f"joint limits must be {q.shape[1]} rows [lower, upper] [rad], lower <= upper; "
            f"got {np.asarray(limits, dtype=object).tolist()!r:.200}"
        )
    with np.errstate(invalid="ignore"):  # a NaN state gives NaN, without a warning
        excess = np.maximum(np.maximum(q - lim[:, 1], lim[:, 0] - q), 0.0)
    t = np.asarray(traj.t, dtype=float)
    outside = np.trapezoid((excess > 0.0).astype(float), t, axis=0) if len(t) > 1 else 0.0
    return excess.max(axis=0, initial=0.0), np.broadcast_to(outside, q.shape[1]).copy()


def _limit_report(traj: Trajectory, limits, joint_names) -> list[dict]:
    """summary.json's ``joint_limit_violations``: one entry per joint (None: no limit)."""
    excess, outside = joint_limit_violations(traj, limits)
    lim = [[float(v) if math.isfinite(v) else None for v in row] for row in np.asarray(limits)]
    return [
        {"joint": name, "lower_rad": lim[i][0], "upper_rad": lim[i][1],
         "max_excess_rad": float(excess[i]), "time_outside_s": float(outside[i])}
        for i, name in enumerate(joint_names)
    ]  # fmt: skip


def total_mass_of(traj: Trajectory) -> float | None:
    """The plant's total mass [kg] from the record (a design's link masses, else the
    rebuilt plant); None when the record holds neither."""
    plant = traj.meta.plant
    if "design" in plant:
        design = plant["design"]
        masses = np.broadcast_to(np.asarray(design["link_mass"], float), (design["n_links"],))
        return float(masses.sum())
    if "urdf_text" in plant or "urdf_path" in plant:
        try:
            return float(traj.meta.rebuild_plant().total_mass)
        except (SnakePinError, OSError):
            return None
    return None


def cost_of_transport(
    traj: Trajectory,
    mass: float | None = None,
    path: Path | None = None,
    t_start: float | None = None,
) -> float | None:
    """Dimensionless cost of transport W+ / (m g d): the positive joint work of
    :func:`joint_work` [J] over the total mass m [kg] (default :func:`total_mass_of`),
    G = 9.81 m/s^2 and the distance d travelled along the path [m] (the change of
    :func:`along_track_progress`), over the run or from ``t_start`` [s] on (e.g. the
    steady gait after a settle time). None when m is unknown or d <= 0."""
    mass = total_mass_of(traj) if mass is None else float(mass)
    if mass is None or not (mass > 0):
        return None
    s = along_track_progress(traj, path)
    if t_start is not None:
        s = s[np.asarray(traj.t, dtype=float) >= t_start]
    distance = float(s[-1] - s[0]) if len(s) else 0.0
    if not (distance > 0):
        return None
    return joint_work(traj, t_start)[1] / (mass * G * distance)


def mean_forward_speed(
    traj: Trajectory, t_start: float | None = None, t_end: float | None = None
) -> float | None:
    """Mean forward speed of the robot's CM [m/s]: its speed along the path.

    The one definition of the project's forward speed: :func:`along_track_speed` on the
    run's recorded path (for a straight path, d . (p(t_b) - p(t_a)) / (t_b - t_a) with d
    the path direction), between the first and last samples in ``t_start <= t <= t_end``
    (the whole run by default). Motion across the path and the gait's oscillation within
    the window do not count, only the net progress along it.

    Returns:
        The speed [m/s] (negative when the CM moved backwards along the path), or None
        when the window holds fewer than two samples at distinct times.
    """
    return along_track_speed(traj, t_start, t_end)


def joint_error_decay_rate(
    traj: Trajectory, t_start: float = 0.5, t_end: float = 8.0, floor: float = 1e-8
) -> float:
    """Exponential decay rate of max_i |q_tilde_i| [1/s], fitted on its local maxima.

    Fits log of the running envelope of the largest joint error between
    ``t_start`` and ``t_end`` [s], where it is above ``floor`` [rad] (past the
    transient the error sits at the solver's tolerance, not on (25)). For (25) the
    slowest rate is -max Re(root of s^2 + k_d s + k_p).
    """
    _require(traj)
    err = np.max(np.abs(traj.signals["q_error"]), axis=1)
    t = traj.t
    mask = (t >= t_start) & (t <= t_end) & (err > floor)
    if mask.sum() < 5:
        return math.nan
    # upper envelope: the running max from the right (monotone decreasing)
    e = err[mask]
    env = np.maximum.accumulate(e[::-1])[::-1]
    slope, _ = np.polyfit(t[mask], np.log(env), 1)
    return float(-slope)


def _head_error_lhs(traj: Trajectory, k_theta_p: float, k_theta_d: float) -> np.ndarray:
    """theta_tilde'' + k_theta_d theta_tilde' + k_theta_p theta_tilde, the left side of (33)."""
    s = traj.signals
    return s["theta_error_ddot"] + k_theta_d * s["theta_error_dot"] + k_theta_p * s["theta_error"]


def reduced_dynamics_residual(
    traj: Trajectory, k_theta_p: float, k_theta_d: float, t_start: float = 0.0
) -> float | None:
    """Residual of the reduced head-error dynamics (33) along a run [rad/s^2].

    max |theta_tilde'' + k_theta_d theta_tilde' + k_theta_p theta_tilde - f_Theta|
    over the samples with t >= t_start.

    Uses the recorded signals, with f_Theta = (sum beta)(k_p phi_o + k_d phi_o').
    None when no sample lies after ``t_start``.
    """
    mask = traj.t >= t_start
    res = _head_error_lhs(traj, k_theta_p, k_theta_d) - traj.signals["f_theta"]
    if not mask.any():
        return None
    return float(np.max(np.abs(res[mask])))


def path_following_summary(
    traj: Trajectory,
    *,
    joint_settle: float = 10.0,
    head_settle: float = 20.0,
    path_tolerance: float = 0.05,
) -> dict:
    """Measured figures of a path-following run, as a JSON-friendly dict.

    Args:
        traj: The run.
        joint_settle: Time after which joint errors are measured [s].
        head_settle: Time after which the head-angle error is measured [s].
        path_tolerance: |cross-track error| that counts as "on the path" [m].

    Returns:
        Keys (units in the names): max joint error after ``joint_settle`` [rad],
        fitted joint error decay rate [1/s], max head-angle error after
        ``head_settle`` [rad], max |phi_o| [rad] and |phi_o_dot| [rad/s];
        against the path the run followed (:func:`path_of`, ``path_type``): initial /
        final cross-track error [m] (:func:`path_cross_track_error`), the ultimate one
        (max |e| over the last 20% of the run) [m], the convergence time to
        ``path_tolerance`` [s] (:func:`convergence_time`, None if never), the distance
        travelled along the path [m] and its mean speed [m/s]
        (:func:`along_track_progress`, unwrapped over laps; ``path_laps`` on a closed
        path); ``forward_distance_m`` and ``mean_forward_speed_m_per_s`` are the same
        along-track distance and speed (:func:`mean_forward_speed`); the joint work,
        net and positive [J] (:func:`joint_work`), the total mass [kg] and the
        dimensionless cost of transport (:func:`cost_of_transport`) (None without the
        ``tau`` signal or the plant's mass); and the range of sum(beta).
    """
    _require(traj)
    s = traj.signals
    t = traj.t
    path = path_of(traj)
    e = path_cross_track_error(traj, path)
    progress = along_track_progress(traj, path)
    period = path.lap_length()
    distance = float(progress[-1] - progress[0])
    after_j = t >= joint_settle
    after_h = t >= head_settle
    last = t >= t[0] + 0.8 * (t[-1] - t[0])
    t_conv = convergence_time(t, e, path_tolerance)
    work_net: float | None
    work_positive: float | None
    if "tau" in s:
        work_net, work_positive = joint_work(traj)
    else:
        work_net = work_positive = None
    mass = total_mass_of(traj)
    cot = cost_of_transport(traj, mass, path) if work_positive is not None and mass else None
    qerr = np.max(np.abs(s["q_error"]), axis=1)
    herr = np.abs(s["theta_error"])
    phi = traj.z[:, 0] if traj.z.shape[1] else np.zeros_like(t)
    dphi = traj.z[:, 1] if traj.z.shape[1] > 1 else np.zeros_like(t)
    sb = np.asarray(s["sum_beta"])
    return {
        "t_final_s": float(t[-1]),
        "max_joint_error_after_settle_rad": float(qerr[after_j].max()) if after_j.any() else None,
        "joint_settle_s": joint_settle,
        "joint_error_decay_rate_per_s": joint_error_decay_rate(traj),
        "max_head_error_after_settle_rad": float(herr[after_h].max()) if after_h.any() else None,
        "head_settle_s": head_settle,
        "max_abs_phi_o_rad": float(np.max(np.abs(phi))),
        "max_abs_phi_o_dot_rad_per_s": float(np.max(np.abs(dphi))),
        "initial_cross_track_error_m": float(e[0]),
        "final_cross_track_error_m": float(e[-1]),
        "ultimate_cross_track_error_m": float(np.max(np.abs(e[last]))),
        "final_to_initial_cross_track_ratio": float(abs(e[-1]) / abs(e[0])) if e[0] else None,
        "path_convergence_time_s": t_conv,
        "path_tolerance_m": path_tolerance,
        "path_type": type(path).__name__,
        "along_track_distance_m": distance,
        "along_track_speed_m_per_s": along_track_speed(traj, path=path),
        "path_laps": distance / period if period else None,
        "forward_distance_m": distance,  # along the path: the forward speed's distance
        "mean_forward_speed_m_per_s": mean_forward_speed(traj),
        "joint_work_net_J": work_net,
        "joint_work_positive_J": work_positive,
        "total_mass_kg": mass,
        "cost_of_transport_dimensionless": cot,
        "sum_beta_min": float(sb.min()),
        "sum_beta_max": float(sb.max()),
        "sum_beta_mean": float(sb.mean()),
    }


def run_summary(
    traj: Trajectory,
    controller,
    *,
    joint_settle: float = 10.0,
    head_settle: float = 20.0,
    joint_limits=None,
) -> dict:
    """summary.json of a path-following run (the example's and ``snake-pin simulate``'s).

    :func:`path_following_summary` plus: the joint error decay rate that
    k_p, k_d predict [1/s]; the residual of the exact reduced head-error
    dynamics and of the paper's form (34) after ``joint_settle`` [rad/s^2];
    the eigenvalues of the paper's A_hat (42) and of the exact reduced loop
    at the run's mean sum(beta) [1/s]; solver figures from ``traj.meta``; and, per
    joint, how far and how long it went beyond its limits (``joint_limit_violations``,
    :func:`joint_limit_violations`; ``max_joint_limit_excess_rad`` the largest).

    Args:
        traj: The run, from :class:`control.PathFollowingController`.
        controller: That controller (its gains are read).
        joint_settle: Joint errors are judged after this time [s].
        head_settle: Head-angle errors are judged after this time [s].
        joint_limits: The plant's (N - 1, 2) joint limits [rad]
            (``snake.chain.joint_limits``); default the controller's model's.
    """
    from .analysis import analyze

    k_p, k_d = controller.tracking.k_p, controller.tracking.k_d
    k_tp, k_td = controller.heading.k_theta_p, controller.heading.k_theta_d
    summary = path_following_summary(traj, joint_settle=joint_settle, head_settle=head_settle)
    roots = controller.tracking.error_eigenvalues()
    summary["predicted_joint_error_decay_rate_per_s"] = float(-np.max(roots.real))
    summary["reduced_dynamics_residual_after_settle"] = reduced_dynamics_residual(
        traj, k_tp, k_td, t_start=joint_settle
    )
    summary["reduced_dynamics_form"] = (
        "theta_tilde'' + k_theta_d theta_tilde' + k_theta_p theta_tilde = "
        "(sum beta)(k_p phi_o + k_d phi_o')"
    )
    settled = traj.t >= joint_settle
    lhs = _head_error_lhs(traj, k_tp, k_td)
    paper_form = -(k_p * traj.z[:, 0] + k_d * traj.z[:, 1])
    summary["paper_form_34_residual_after_settle"] = (
        float(np.max(np.abs(lhs - paper_form)[settled])) if settled.any() else None
    )
    report = analyze(k_p, k_d, k_tp, k_td, summary["sum_beta_mean"])
    summary["paper_a_hat_eigenvalues"] = [[float(v.real), float(v.imag)] for v in report.eig_paper]
    summary["exact_reduced_eigenvalues"] = [
        [float(v.real), float(v.imag)] for v in report.eig_exact
    ]
    summary["paper_a_hat_is_hurwitz"] = bool(report.paper_is_hurwitz)
    summary["exact_reduced_is_hurwitz"] = bool(report.exact_is_hurwitz)
    chain = controller.model.chain
    limits = chain.joint_limits if joint_limits is None else joint_limits
    violations = _limit_report(traj, limits, chain.joint_names)
    summary["joint_limit_violations"] = violations
    summary["max_joint_limit_excess_rad"] = max(v["max_excess_rad"] for v in violations)
    meta = traj.meta
    summary["plant"] = {k: v for k, v in meta.plant.items() if k != "urdf_text"}
    summary["environment"] = meta.environment
    summary["controller"] = meta.controller
    summary["solver"] = meta.solver
    if "initial_state" in meta.extra:
        summary["initial_state"] = meta.extra["initial_state"]
    summary["rhs_evaluations"] = meta.n_rhs
    summary["wall_time_s"] = meta.wall_time
    return summary


def summary_lines(summary: dict, keys=HEADLINE_KEYS) -> list[str]:
    """The headline entries of a run summary as aligned text lines (None explained)."""
    lines = []
    for key in keys:
        value = summary[key]
        if value is not None:
            text = format(value, ".6g")
        elif key == "path_convergence_time_s":
            text = f"not within {summary['path_tolerance_m']:g} m of the path at the end"
        else:
            text = "n/a (run too short)"
        lines.append(f"  {key:42s} {text}")
    return lines
