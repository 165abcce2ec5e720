"""The paper's Figures 3-7 from a path-following :class:`snake_pin.Trajectory`.

Needs matplotlib (``pip install 'snake-pin[plot]'``). Figures are written as
PNG with labelled axes (units) and legends.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from snake_pin import OptionalDependencyError, Trajectory

__all__ = ["FIGURE_FILES", "plot_paper_figures"]

#: File names of the figures, by the paper's figure number.
FIGURE_FILES = {
    3: "fig3_compensator.png",
    4: "fig4_joints.png",
    5: "fig5_link_angles.png",
    6: "fig6_head_angle.png",
    7: "fig7_path.png",
}


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise OptionalDependencyError("matplotlib", "plot") from None
    return plt


def _link_angles(x: np.ndarray) -> np.ndarray:
    """theta_1..theta_N (T, N) from x (T, N+2): theta_i = theta_N + sum_{j>=i} q_j."""
    n_joints = x.shape[1] - 3
    q = x[:, :n_joints]
    tails = np.cumsum(q[:, ::-1], axis=1)[:, ::-1]
    theta_n = x[:, n_joints : n_joints + 1]
    return np.hstack([theta_n + tails, theta_n])


def plot_paper_figures(traj: Trajectory, out_dir: str | os.PathLike, dpi: int = 150) -> list[Path]:
    """Write Figures 3-7 of the paper for ``traj`` into ``out_dir``.

    Returns:
        The paths written, in figure order.
    """
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = traj.t
    s = traj.signals
    n_joints = traj.n_links - 1
    written = []

    def save(fig, number):
        path = out / FIGURE_FILES[number]
        fig.tight_layout()
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
        written.append(path)

    # Fig. 3: the compensator states.
    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ax[0].plot(t, traj.z[:, 0], label=r"$\phi_o$")
    ax[0].set_ylabel(r"$\phi_o$ [rad]")
    ax[1].plot(t, traj.z[:, 1], color="C1", label=r"$\dot\phi_o$")
    ax[1].set_ylabel(r"$\dot\phi_o$ [rad/s]")
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(loc="upper right")
    fig.suptitle("Fig. 3: dynamic compensator states")
    save(fig, 3)

    # Fig. 4: joints vs references, and the tracking errors.
    fig, ax = plt.subplots(2, 1, figsize=(7, 6))
    t_zoom = t <= min(t[-1], 20.0)
    for i in range(n_joints):
        (line,) = ax[0].plot(t[t_zoom], traj.x[t_zoom, i], label=f"$q_{i + 1}$")
        ax[0].plot(
            t[t_zoom],
            s["q_ref"][t_zoom, i],
            "--",
            color=line.get_color(),
            label=rf"$q_{{ref,{i + 1}}}$",
        )
        ax[1].semilogy(
            t,
            np.abs(s["q_error"][:, i]) + 1e-16,
            color=line.get_color(),
            label=rf"$|\tilde q_{i + 1}|$",
        )
    ax[0].set_ylabel("joint angle [rad]")
    ax[0].set_xlabel("time [s]")
    ax[0].set_title("joints (solid) and references (dashed), first 20 s", fontsize=10)
    ax[0].legend(ncol=2, fontsize=8, loc="upper right")
    ax[1].set_ylabel(r"$|\tilde q_i|$ [rad]")
    ax[1].set_xlabel("time [s]")
    ax[1].legend(fontsize=8, loc="upper right")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle("Fig. 4: joint tracking")
    save(fig, 4)

    # Fig. 5: link angles, head highlighted.
    fig, ax = plt.subplots(figsize=(7, 4))
    theta = _link_angles(traj.x)
    for i in range(traj.n_links):
        head = i == traj.n_links - 1
        ax.plot(
            t[t_zoom],
            theta[t_zoom, i],
            lw=2.2 if head else 1.0,
            color="c" if head else f"C{i}",
            label=rf"$\theta_{{{i + 1}}}$" + (" (head)" if head else ""),
        )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("link angle [rad]")
    ax.set_title("Fig. 5: link angles (first 20 s); the head angle does not oscillate")
    ax.legend(fontsize=8, ncol=2, loc="upper right")
    ax.grid(alpha=0.3)
    save(fig, 5)

    # Fig. 6: head angle vs reference, and the error.
    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ax[0].plot(t, traj.x[:, n_joints], label=r"$\theta_N$")
    ax[0].plot(t, s["theta_ref"], "--", label=r"$\theta_{ref}$")
    ax[0].set_ylabel("head angle [rad]")
    ax[0].legend(loc="upper right")
    ax[1].plot(t, s["theta_error"], color="C3")
    ax[1].set_ylabel(r"$\tilde\theta=\theta_{ref}-\theta_N$ [rad]")
    ax[1].set_xlabel("time [s]")
    inset = ax[1].inset_axes([0.35, 0.12, 0.6, 0.5])
    late = t >= min(20.0, t[-1] / 2)
    inset.plot(t[late], s["theta_error"][late], color="C3", lw=0.8)
    inset.set_title(r"$\tilde\theta$ after the transient [rad]", fontsize=8)
    inset.tick_params(labelsize=7)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle("Fig. 6: head angle tracking")
    save(fig, 6)

    # Fig. 7: CM path in the plane.
    fig, ax = plt.subplots(figsize=(7, 4))
    p = traj.x[:, n_joints + 1 : n_joints + 3]
    ax.plot(p[:, 0], p[:, 1], color="C0", label="CM of the robot")
    ax.plot(p[0, 0], p[0, 1], "o", color="C0", label="start")
    guidance = traj.meta.get("controller", {}).get("guidance", {})
    p0 = np.asarray(guidance.get("point", (0.0, 0.0)))
    d = np.asarray(guidance.get("direction", (1.0, 0.0)))
    span = np.array([p[:, 0].min() - 0.2, p[:, 0].max() + 0.2])
    if abs(d[0]) > 1e-9:
        ax.plot(span, p0[1] + (span - p0[0]) * d[1] / d[0], "k--", label="desired path")
    else:
        ax.axvline(p0[0], color="k", ls="--", label="desired path")
    ax.set_xlabel(r"$p_x$ [m]")
    ax.set_ylabel(r"$p_y$ [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)
    ax.set_title("Fig. 7: CM path converging to the desired path")
    save(fig, 7)
    return written
