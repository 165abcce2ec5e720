"""Figures of an obstacle-aided run, the analogues of Liljebäck et al. 2010's Figs. 12-15:
the body among the pegs with the head trace, the CM speed along x with the jam
detections and resolutions, the contact force on link 5 with the torque at joint 5, and
the body before and after the first resolved jam."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from snake_pin import Snake, Trajectory
from snake_pin.io import atomic_output

from .figures import _pyplot

__all__ = ["OBSTACLE_FIGURES", "first_resolved_jam", "jam_times", "plot_obstacle_figures"]

#: The files :func:`plot_obstacle_figures` writes.
OBSTACLE_FIGURES = (
    "obstacles_path.png",
    "obstacles_speed.png",
    "obstacles_link5.png",
    "obstacles_jam.png",
)

#: The link and the joint Figs. 14 shows (1-based, tail first).
LINK = 5


def _shape(plant: Snake, x: np.ndarray) -> np.ndarray:
    """The joint and end points (N+1, 2) [m, world frame] of the body at state x."""
    cms, theta = plant.link_positions(x), plant.link_angles(x)
    half = 0.5 * plant.link_lengths
    tail = cms - half[:, None] * np.column_stack([np.cos(theta), np.sin(theta)])
    head = cms[-1] + half[-1] * np.array([np.cos(theta[-1]), np.sin(theta[-1])])
    return np.vstack([tail, head])


def _shapes(plant: Snake, traj: Trajectory, n_shapes: int = 6) -> list[np.ndarray]:
    """The joint and end points (N+1, 2) [m] at n_shapes evenly spaced samples."""
    ks = np.linspace(0, len(traj.t) - 1, n_shapes).astype(int)
    return [_shape(plant, traj.x[k]) for k in ks]


def jam_times(traj: Trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(detections, starts, ends) [s]: the samples where the controller's ``jam`` rises,
    and where its ``mode`` rises (a resolution starts) and falls (it ends); empty arrays
    for a controller that records neither."""
    signals = traj.signals or {}

    def edges(name, rising):
        s = signals.get(name)
        if s is None:
            return np.zeros(0)
        on = np.asarray(s, dtype=float) > 0.5
        hit = (on[1:] & ~on[:-1]) if rising else (~on[1:] & on[:-1])
        return traj.t[1:][hit]

    return edges("jam", True), edges("mode", True), edges("mode", False)


def first_resolved_jam(traj: Trajectory) -> tuple[int, int] | None:
    """Sample indices (start, end) of the first jam resolution that ran to its end (a rise
    of ``mode`` followed by its fall), or None."""
    _, starts, ends = jam_times(traj)
    for t0 in starts:
        later = ends[ends > t0]
        if later.size:
            return int(np.searchsorted(traj.t, t0)), int(np.searchsorted(traj.t, later[0]))
    return None


def plot_obstacle_figures(traj: Trajectory, out_dir: str | os.PathLike, dpi: int = 120):
    """Write :data:`OBSTACLE_FIGURES` for ``traj`` (a run with obstacles) into ``out_dir``.

    Returns:
        The paths written.
    """
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plant = traj.meta.rebuild_plant()
    written: list[Path] = []

    def save(fig, name):
        path = out / name
        fig.tight_layout()  # the axis labels inside the image
        with atomic_output(path) as tmp:
            fig.savefig(tmp, dpi=dpi)
        plt.close(fig)
        written.append(path)

    fig, ax = plt.subplots(figsize=(10, 4))
    _pegs(plt, ax, traj)
    for k, pts in enumerate(_shapes(plant, traj)):
        ax.plot(pts[:, 0], pts[:, 1], "-o", ms=2, color=plt.cm.viridis(k / 5))
    heads = np.array([plant.link_positions(x)[-1] for x in traj.x])
    ax.plot(heads[:, 0], heads[:, 1], "r-", lw=0.8, label="head CM")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper right")
    save(fig, OBSTACLE_FIGURES[0])

    fig, ax = plt.subplots(figsize=(8, 3))
    ax.plot(traj.t, traj.xdot[:, -2], label="p_x dot")
    detected, starts, _ = jam_times(traj)
    for t0 in detected:
        ax.axvline(t0, color="orange", lw=0.6, ls="--")
    for t0 in starts:
        ax.axvline(t0, color="r", lw=0.6)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("CM speed along x [m/s]")
    ax.set_title("orange dashed: jams detected, red: resolutions started", fontsize=8)
    save(fig, OBSTACLE_FIGURES[1])

    fig, ax = plt.subplots(2, 1, figsize=(8, 4), sharex=True)
    if traj.contact is not None and traj.n_links >= LINK:
        ax[0].plot(traj.t, traj.contact.contact_force[:, LINK - 1])
    ax[0].set_ylabel(f"f_c on link {LINK} [N]")
    tau = (traj.signals or {}).get("tau")
    if tau is not None and tau.shape[1] >= LINK:
        ax[1].plot(traj.t, tau[:, LINK - 1])
    ax[1].set_ylabel(f"torque at joint {LINK} [N m]")
    ax[1].set_xlabel("t [s]")
    save(fig, OBSTACLE_FIGURES[2])
    save(_jam_figure(plt, plant, traj), OBSTACLE_FIGURES[3])
    return written


def _pegs(plt, ax, traj: Trajectory) -> None:
    """Draw the run's pegs (grey discs) on ax."""
    field = traj.contact.field if traj.contact is not None else {}
    for px, py, radius in field.get("pegs", []):
        ax.add_patch(plt.Circle((px, py), radius, color="0.6"))


def _jam_figure(plt, plant: Snake, traj: Trajectory):
    """Fig. 15's analogue: the body at the start (blue) and the end (red) of the first
    resolved jam among the pegs (a note instead when no jam was resolved)."""
    fig, ax = plt.subplots(figsize=(6, 4))
    _pegs(plt, ax, traj)
    jam = first_resolved_jam(traj)
    drawn = []
    if jam is None:
        pts = _shape(plant, traj.x[-1])
        drawn.append(pts)
        ax.plot(pts[:, 0], pts[:, 1], "-o", ms=2, color="0.3", label=f"t = {traj.t[-1]:.3g} s")
        ax.set_title("no jam resolved in this run (final shape)", fontsize=9)
    else:
        for k, color, what in ((jam[0], "b", "jam"), (jam[1], "r", "resolved")):
            pts = _shape(plant, traj.x[k])
            drawn.append(pts)
            ax.plot(pts[:, 0], pts[:, 1], "-o", ms=2, color=color,
                    label=f"{what}: t = {traj.t[k]:.3g} s")  # fmt: skip
        ax.set_title("the first resolved jam, before and after", fontsize=9)
    every = np.vstack(drawn)
    lo, hi = every.min(axis=0) - 0.15, every.max(axis=0) + 0.15  # [m] margin
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper right", fontsize=8)
    return fig
