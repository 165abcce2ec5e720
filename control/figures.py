"""The paper's Figures 3-7 from a path-following :class:`snake_pin.Trajectory`.

Needs matplotlib (``pip install 'snake-pin[plot]'``). Figures are written as
PNG with labelled axes (units) and legends.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from snake_pin import OptionalDependencyError, Trajectory
from snake_pin.io import atomic_output

__all__ = [
    "FIGURE_FILES",
    "PATH_MARGIN",
    "ZOOM_WINDOW",
    "coinciding_joint_groups",
    "desired_path_xy",
    "plot_paper_figures",
    "plot_path",
]

#: File names of the figures, by the paper's figure number.
FIGURE_FILES = {
    3: "fig3_compensator.png",
    4: "fig4_joints.png",
    5: "fig5_link_angles.png",
    6: "fig6_head_angle.png",
    7: "fig7_path.png",
}


#: Width of the zoomed panels of Figs. 3 and 6 [s]: the last seconds of the run, so
#: that the gait's oscillations (period 2 pi / omega = 2 s in Sec. VI) are readable
#: on a 400 s run.
ZOOM_WINDOW = 10.0


#: How far a straight path is drawn beyond the CM motion, at each end [m].
PATH_MARGIN = 2.0


def desired_path_xy(traj: Trajectory, n: int = 400, margin: float = PATH_MARGIN) -> np.ndarray:
    """The path a run followed, as points (M, 2) [m] for figures and viewers.

    Rebuilt from the trajectory's record (``traj.meta.controller["guidance"]["path"]``,
    :func:`snake_control.paths.path_from_dict`) and drawn with its ``draw_points(n)``: a
    circle's circumference, a polyline's way-points, a spline's curve. A straight line is
    drawn over the span covering the CM's motion along it, ``margin`` beyond each end. A
    record without ``"path"`` (older runs) is the straight line of its ``"point"`` and
    ``"direction"`` (default the x-axis).
    """
    from .metrics import path_of
    from .paths import Line

    path = path_of(traj)
    if not isinstance(path, Line):
        return np.asarray(path.draw_points(n), dtype=float)
    along = (traj.p - np.asarray(path.point)) @ np.asarray(path.direction)
    span = (float(along.min()) - margin, float(along.max()) + margin)
    return path.draw_points(2, span=span)


def plot_path(ax, traj: Trajectory, margin: float = 0.2):
    """Draw the CM path of ``traj`` over its desired path (Fig. 7) into the axes ``ax``.

    The desired path is :func:`desired_path_xy` (a straight one ``margin`` [m] beyond the
    CM motion at each end), a dashed black line whose ``gid`` is ``"desired_path"``.

    Returns:
        The desired path's matplotlib ``Line2D``.
    """
    p = traj.p
    ax.plot(p[:, 0], p[:, 1], color="C0", label="CM of the robot")
    ax.plot(p[0, 0], p[0, 1], "o", color="C0", label="start")
    path_xy = desired_path_xy(traj, margin=margin)
    (line,) = ax.plot(path_xy[:, 0], path_xy[:, 1], "k--", gid="desired_path",
                      label="desired path")  # fmt: skip
    ax.set_xlabel(r"$p_x$ [m]")
    ax.set_ylabel(r"$p_y$ [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)
    return line


def coinciding_joint_groups(q, q_ref, atol: float = 1e-6) -> list[tuple[int, ...]]:
    """Joints whose angle AND reference coincide over the whole run, grouped.

    For the lateral undulation the references of joints i and j coincide when
    ``(j - i) delta`` is a multiple of 2 pi (e.g. q_1 and q_4 for delta = 120
    deg); from the same initial angles the joints then follow the same curve,
    and Fig. 4 draws each group once. The test is on the data, not on the gait
    parameters, so joints that started apart are never merged.

    Args:
        q: Joint angles (T, n) [rad].
        q_ref: Their references (T, n) [rad].
        atol: Largest difference still counted as equal [rad]; the default is
            far above the solver's error (identical curves differ by ~1e-15)
            and far below what a plot can show.

    Returns:
        Groups of 0-based joint indices, each sorted, ordered by their first joint;
        every joint is in exactly one group.
    """
    q = np.asarray(q, dtype=float)
    q_ref = np.asarray(q_ref, dtype=float)
    groups: list[list[int]] = []
    for i in range(q.shape[1]):
        for g in groups:
            j = g[0]
            if (
                np.max(np.abs(q[:, i] - q[:, j]), initial=0.0) <= atol
                and np.max(np.abs(q_ref[:, i] - q_ref[:, j]), initial=0.0) <= atol
            ):
                g.append(i)
                break
        else:
            groups.append([i])
    return [tuple(g) for g in groups]


def _late(t: np.ndarray) -> np.ndarray:
    """Samples of the zoomed panels: the last ZOOM_WINDOW s, and at most the second half."""
    return t >= max(t[-1] - ZOOM_WINDOW, min(20.0, 0.5 * t[-1]))


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise OptionalDependencyError("matplotlib", "plot") from None
    return plt


def plot_paper_figures(traj: Trajectory, out_dir: str | os.PathLike, dpi: int = 150) -> list[Path]:
    """Write Figures 3-7 of the paper for ``traj`` into ``out_dir``.

    Returns:
        The paths written, in figure order.
    """
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for number, draw in ((3, _fig3), (4, _fig4), (5, _fig5), (6, _fig6), (7, _fig7)):
        fig = draw(plt, traj)
        path = out / FIGURE_FILES[number]
        fig.tight_layout()
        with atomic_output(path) as tmp:  # a reader never sees half a PNG
            fig.savefig(tmp, dpi=dpi)
        plt.close(fig)
        written.append(path)
    return written


def _fig3(plt, traj: Trajectory):
    """Fig. 3: the compensator states, whole run (left) and its last seconds (right)."""
    t = traj.t
    fig, ax = plt.subplots(
        2, 2, figsize=(10, 5), sharex="col", gridspec_kw={"width_ratios": [3, 1]}
    )
    late = _late(t)
    for row, (values, color, name, unit) in enumerate(
        [(traj.z[:, 0], "C0", r"\phi_o", "rad"), (traj.z[:, 1], "C1", r"\dot\phi_o", "rad/s")]
    ):
        ax[row, 0].plot(t, values, color=color, lw=0.8, label=f"${name}$")
        ax[row, 0].set_ylabel(f"${name}$ [{unit}]")
        ax[row, 0].legend(loc="upper right")
        ax[row, 1].plot(t[late], values[late], color=color, lw=1.0)
    ax[0, 1].set_title(f"last {t[-1] - t[late][0]:g} s", fontsize=10)
    ax[1, 0].set_xlabel("time [s]")
    ax[1, 1].set_xlabel("time [s]")
    for a in ax.flat:
        a.grid(alpha=0.3)
    fig.suptitle("Fig. 3: dynamic compensator states")
    return fig


def _fig4(plt, traj: Trajectory):
    """Fig. 4: joints vs references, and the tracking errors. Joints that coincide (phase
    difference a multiple of 2 pi) are drawn once and labelled together."""
    t, s = traj.t, traj.signals
    fig, ax = plt.subplots(2, 1, figsize=(7, 6))
    t_zoom = t <= min(t[-1], 20.0)
    q = traj.q
    groups = coinciding_joint_groups(q, s["q_ref"])
    for g in groups:
        i = g[0]
        names = ", ".join(str(j + 1) for j in g)
        (line,) = ax[0].plot(
            t[t_zoom], q[t_zoom, i], label=", ".join(f"$q_{{{j + 1}}}$" for j in g)
        )
        ax[0].plot(
            t[t_zoom],
            s["q_ref"][t_zoom, i],
            "--",
            color=line.get_color(),
            label=", ".join(rf"$q_{{ref,{j + 1}}}$" for j in g),
        )
        err = np.max(np.abs(s["q_error"][:, list(g)]), axis=1)
        ax[1].semilogy(
            t,
            err + 1e-16,
            color=line.get_color(),
            label=rf"$|\tilde q_{{{names}}}|$" if len(g) == 1 else rf"$\max|\tilde q_{{{names}}}|$",
        )
    ax[0].set_ylabel("joint angle [rad]")
    ax[0].set_xlabel("time [s]")
    ax[0].set_title("joints (solid) and references (dashed), first 20 s", fontsize=10)
    ax[0].legend(ncol=2, fontsize=8, loc="upper right")
    _solver_floor(ax[1], traj.meta.solver)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle("Fig. 4: joint tracking")
    return fig


def _solver_floor(ax, solver: dict) -> None:
    """Fig. 4's error axis: its labels, the solver's atol as a line and a note that the
    error floor is the solver's tolerance."""
    ax.set_ylabel(r"$|\tilde q_i|$ [rad]")
    ax.set_xlabel("time [s]")
    tol = ", ".join(f"{k} = {solver[k]:g}" for k in ("rtol", "atol") if k in solver)
    if "atol" in solver:
        ax.axhline(solver["atol"], color="k", ls=":", lw=1.0)
    if tol:
        ax.annotate(
            f"the error floor is the ODE solver's tolerance ({tol}), not the controller",
            xy=(0.02, 0.04),
            xycoords="axes fraction",
            fontsize=7,
        )
    ax.legend(fontsize=8, loc="upper right")


def _fig5(plt, traj: Trajectory):
    """Fig. 5: link angles over the first 20 s, head highlighted."""
    t = traj.t
    t_zoom = t <= min(t[-1], 20.0)
    fig, ax = plt.subplots(figsize=(7, 4))
    theta = traj.link_angles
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
    return fig


def _fig6(plt, traj: Trajectory):
    """Fig. 6: head angle vs reference, and the error (its last seconds inset)."""
    t, s = traj.t, traj.signals
    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ax[0].plot(t, traj.theta_n, label=r"$\theta_N$")
    ax[0].plot(t, s["theta_ref"], "--", label=r"$\theta_{ref}$")
    ax[0].set_ylabel("head angle [rad]")
    ax[0].legend(loc="upper right")
    ax[1].plot(t, s["theta_error"], color="C3")
    ax[1].set_ylabel(r"$\tilde\theta=\theta_{ref}-\theta_N$ [rad]")
    ax[1].set_xlabel("time [s]")
    inset = ax[1].inset_axes([0.35, 0.12, 0.6, 0.5])
    late = _late(t)
    inset.plot(t[late], s["theta_error"][late], color="C3", lw=0.8)
    inset.set_title(rf"$\tilde\theta$ over the last {t[-1] - t[late][0]:g} s [rad]", fontsize=8)
    inset.tick_params(labelsize=7)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle("Fig. 6: head angle tracking")
    return fig


def _fig7(plt, traj: Trajectory):
    """Fig. 7: CM path in the plane, over the desired path."""
    fig, ax = plt.subplots(figsize=(7, 4))
    plot_path(ax, traj)
    ax.set_title("Fig. 7: CM path converging to the desired path")
    return fig
