"""Figures of an obstacle-aided run, the analogues of Liljebäck et al. 2010's Figs. 12-14:
the body among the pegs with the head trace, the CM speed along x with the jam
resolutions, and the contact force on link 5 with the torque at joint 5."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from snake_pin import Snake, Trajectory
from snake_pin.io import atomic_output

from .figures import _pyplot

__all__ = ["OBSTACLE_FIGURES", "plot_obstacle_figures"]

#: The files :func:`plot_obstacle_figures` writes.
OBSTACLE_FIGURES = ("obstacles_path.png", "obstacles_speed.png", "obstacles_link5.png")

#: The link and the joint Figs. 14 shows (1-based, tail first).
LINK = 5


def _shapes(plant: Snake, traj: Trajectory, n_shapes: int = 6) -> list[np.ndarray]:
    """The joint and end points (N+1, 2) [m] at n_shapes evenly spaced samples."""
    out = []
    for k in np.linspace(0, len(traj.t) - 1, n_shapes).astype(int):
        x = traj.x[k]
        cms, theta = plant.link_positions(x), plant.link_angles(x)
        half = 0.5 * plant.link_lengths
        tail = cms - half[:, None] * np.column_stack([np.cos(theta), np.sin(theta)])
        head = cms[-1] + half[-1] * np.array([np.cos(theta[-1]), np.sin(theta[-1])])
        out.append(np.vstack([tail, head]))
    return out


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
        with atomic_output(path) as tmp:
            fig.savefig(tmp, dpi=dpi)
        plt.close(fig)
        written.append(path)

    fig, ax = plt.subplots(figsize=(10, 4))
    field = traj.contact.field if traj.contact is not None else {}
    for px, py, radius in field.get("pegs", []):
        ax.add_patch(plt.Circle((px, py), radius, color="0.6"))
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
    mode = (traj.signals or {}).get("mode")
    if mode is not None:
        starts = traj.t[1:][(mode[1:] > 0.5) & (mode[:-1] <= 0.5)]
        for t0 in starts:
            ax.axvline(t0, color="r", lw=0.6)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("CM speed along x [m/s] (red: jam resolutions)")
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
    return written
