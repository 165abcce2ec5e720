"""What an obstacle-aided run reports (Liljebäck et al. 2010, Section VIII): distance,
speed, jams, contact forces, torques, impacts and the contact model's own checks.

Computed from a :class:`snake_pin.Trajectory` of ``simulate(..., obstacles=...)``: the
contact record (``traj.contact``) and the controller's recorded signals (``traj.signals``:
``jam`` and ``mode`` of :class:`~snake_control.obstacle_aided.ObstacleAidedController`,
``tau`` of it and of :class:`~snake_control.joint_pd.SerpenoidPD`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["obstacle_summary", "rising_edges"]


def rising_edges(signal: np.ndarray) -> int:
    """How many times a 0/1 signal sampled (T,) goes from 0 to 1 (its value at the first
    sample does not count)."""
    s = np.asarray(signal, dtype=float) > 0.5
    return int(np.count_nonzero(s[1:] & ~s[:-1]))


def obstacle_summary(traj) -> dict:
    """summary.json of a run among obstacles.

    Returns:
        ``distance_x_m`` (p_x(T) - p_x(0)) and ``mean_velocity_x_m_per_s`` (over the run);
        ``jams_detected`` (rises of the controller's ``jam``) and ``jams_resolved``
        (resolutions run to their end: falls of ``mode`` from 1 to 0), None for a
        controller without them; ``max_contact_force_N`` (N,) per link (largest |f_c|
        sampled, tail first) and ``max_abs_torque_N_m`` (N-1,) per joint (from the
        recorded ``tau``, None if not recorded); ``n_impacts``; ``n_detaches``;
        ``max_complementarity_residual`` and ``max_penetration_m`` [m] and
        ``penetration_time_s`` [s] (of the contact record); ``t_final_s``. Without a
        contact record (a run with no obstacles) the contact entries are None.
    """
    t, p = traj.t, traj.p
    span = float(t[-1] - t[0])
    distance = float(p[-1, 0] - p[0, 0])
    signals = traj.signals or {}
    out: dict = {
        "t_final_s": float(t[-1]),
        "distance_x_m": distance,
        "mean_velocity_x_m_per_s": distance / span if span > 0 else 0.0,
        "jams_detected": rising_edges(signals["jam"]) if "jam" in signals else None,
        "jams_resolved": (
            rising_edges(1.0 - np.asarray(signals["mode"])) if "mode" in signals else None
        ),
        "max_abs_torque_N_m": (
            np.max(np.abs(signals["tau"]), axis=0).tolist() if "tau" in signals else None
        ),
    }
    c = getattr(traj, "contact", None)
    if c is None:
        out.update(dict.fromkeys(("max_contact_force_N", "n_impacts", "n_detaches",
                                  "max_complementarity_residual", "max_penetration_m",
                                  "penetration_time_s")))  # fmt: skip
        return out
    out.update({
        "max_contact_force_N": np.max(np.abs(c.contact_force), axis=0).tolist(),
        "n_impacts": int(c.n_impacts),
        "n_detaches": int(c.n_detaches),
        "max_complementarity_residual": float(c.max_residual),
        "max_penetration_m": float(c.max_penetration),
        "penetration_time_s": float(c.penetration_time),
    })  # fmt: skip
    return out
