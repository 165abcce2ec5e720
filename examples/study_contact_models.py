"""The paper's obstacle-contact model against the physical one, in the structured field.

Issue 19, item 9. Runs the ``liljeback2010-structured`` preset (Liljebäck et al. 2010,
VIII-B: the 10-link robot on the isotropic Coulomb ground, mu = 0.3, among the structured
field's pegs, R = 5 cm, mu_o = 0.2, from VIII-B's start) for ``--t-final`` seconds with

* (a) the obstacle-aided controller of Section VII, with the paper's contact model
  (``obstacles.model = "paper"``: force at the link CM along the link normal, the
  event-driven hybrid plant, RK45 at rtol 1e-6) and with the physical one
  (``"physical"``: capsule links of half-width W, the obstacle's normal, a Coulomb cone
  solved by Pinocchio's ADMM in a semi-implicit Euler plant of step H);
* (b) the project paper's path-following controller (``controller.kind =
  "path_following"``, LOS guidance to the world x-axis, the paper's gait and gains)
  through the same field, with both models: as the paper has it (unbounded torques) and
  with its torques clipped to +- TORQUE_LIMIT (``controller.tracking.torque_limit``).

For each run it reports the distance along x [m], the mean x speed [m/s], the jams the
obstacle-aided controller detected and resolved, the largest contact force on any link
[N] (its time, and the 99th percentile over the samples of the largest link force), the
deepest penetration [m] over the run and after the start's transient (t >=
SETTLE; the physical model's capsules overlap the paper's start, 1 mm from a peg for
width-0 links), the impacts (paper model only), the largest joint torque [N m] and
joint rate [rad/s] at the samples (the path-following controller, which knows no pegs,
is unbounded in both) and the wall time [s]. Writes into
``--out``: contact_models.csv and contact_models.md (atomically), and with ``--save`` each
run's trajectory (``<controller>_<model>.npz``). A run that stops with an
error (e.g. the paper model's contact LCP failing) is a row with its status.
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from snake_control.config import build_run
from snake_control.config.scenarios import scenario
from snake_control.experiments.report import format_cell
from snake_control.obstacle_metrics import obstacle_summary
from snake_pin import SnakePinError
from snake_pin.contact.geometry import link_segments, peg_gaps
from snake_pin.contact.physical import capsule_contacts
from snake_pin.io import atomic_write_text

PRESET = "liljeback2010-structured"
T_FINAL = 5.0  # [s] simulated time of each run
SETTLE = 1.0  # [s] penetration after the start's transient is measured for t >= SETTLE
W = 0.021  # [m] capsule half-width of the physical model (the design's visual width / 2)
H = 1e-4  # [s] the physical model's time step
STEPS_PER_SECOND = 1.2 / H  # the physical run's step budget per simulated second
#: The path-following controller's actuator limit in the "limited" runs [N m]: about the
#: obstacle-aided controller's largest torque in the same field (27-45 N m).
TORQUE_LIMIT = 30.0
RUNS = (  # (name, controller.kind, obstacles.model, controller.tracking.torque_limit [N m])
    ("obstacle_aided/paper", "obstacle_aided", "paper", None),
    ("obstacle_aided/physical", "obstacle_aided", "physical", None),
    ("path_following/paper", "path_following", "paper", None),
    ("path_following/physical", "path_following", "physical", None),
    ("path_following_limited/paper", "path_following", "paper", TORQUE_LIMIT),
    ("path_following_limited/physical", "path_following", "physical", TORQUE_LIMIT),
)
COLUMNS = (
    "run", "status", "t_final_s", "distance_x_m", "mean_velocity_x_m_per_s",
    "jams_detected", "jams_resolved", "max_contact_force_N", "t_max_contact_force_s",
    "p99_contact_force_N", "max_penetration_m",
    "max_penetration_after_settle_m", "penetration_time_s", "n_impacts",
    "max_abs_torque_N_m", "max_abs_joint_rate_rad_per_s", "wall_time_s",
)  # fmt: skip


def config_of(kind: str, model: str, t_final: float, torque_limit: float | None = None):
    """The preset with the controller ``kind`` and contact ``model``, for t_final [s]; the
    path-following controller's torques clipped to +- ``torque_limit`` [N m] if given."""
    base = scenario(PRESET)
    changes = {"controller.kind": kind, "obstacles.model": model, "solver.t_final": t_final,
               "controller.tracking.torque_limit": torque_limit}  # fmt: skip
    if model == "physical":
        changes.update({"obstacles.link_half_width": W, "obstacles.time_step": H,
                        "solver.max_rhs": int(STEPS_PER_SECOND * t_final) + 10})  # fmt: skip
    else:
        changes["solver.max_rhs"] = int(base.solver.max_rhs / base.solver.t_final * t_final)
    return base.replace(changes)


def penetration_after(traj, plant, field, model: str, settle: float) -> float:
    """The deepest overlap [m] at the samples with t >= settle: of the capsules (half-width
    W) for the physical model, of the segments for the paper's."""
    depth = 0.0
    for x in traj.x[traj.t >= settle]:
        seg = link_segments(plant, x)
        if model == "physical":
            _, gaps = capsule_contacts(seg, field.centres, field.radii, W, 0.0)
        else:
            gaps = peg_gaps(seg, field.centres, field.radii)[0].min(axis=1)
        depth = max(depth, float(-gaps.min()))
    return depth


def run_one(item) -> dict:
    """One row of the table (the run's status instead of its numbers if it failed); the
    trajectory is saved into ``save`` (a folder) unless it is None."""
    name, kind, model, limit, t_final, save = item
    config = config_of(kind, model, t_final, limit)
    built = build_run(config)
    row: dict = {"run": name, "status": "ok", "t_final_s": t_final}
    start = time.perf_counter()
    try:
        traj = built.simulate()
    except SnakePinError as exc:
        row["status"] = f"{type(exc).__name__}: {exc}"[:200]
        row["wall_time_s"] = time.perf_counter() - start
        return row
    row["wall_time_s"] = time.perf_counter() - start
    s = obstacle_summary(traj)
    row.update({k: s[k] for k in ("distance_x_m", "mean_velocity_x_m_per_s", "jams_detected",
                                  "jams_resolved", "max_penetration_m", "penetration_time_s",
                                  "n_impacts")})  # fmt: skip
    row["max_contact_force_N"] = max(s["max_contact_force_N"])
    largest = np.max(np.abs(traj.contact.contact_force), axis=1)  # (T,) over the links
    row["t_max_contact_force_s"] = float(traj.t[int(np.argmax(largest))])
    row["p99_contact_force_N"] = float(np.percentile(largest, 99))
    row["max_abs_torque_N_m"] = max(s["max_abs_torque_N_m"])  # over the joints
    row["max_abs_joint_rate_rad_per_s"] = float(np.max(np.abs(traj.q_dot)))  # at the samples
    if save is not None:
        traj.save(save / f"{name.replace('/', '_')}.npz")
    row["max_penetration_after_settle_m"] = penetration_after(
        traj, built.plant, config.obstacles.build(), model, SETTLE
    )
    return row


def tables(rows) -> tuple[str, str]:
    """(CSV text, markdown text) of the rows."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: row.get(k) for k in COLUMNS})
    md = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    md += ["| " + " | ".join(format_cell(row.get(k)) for k in COLUMNS) + " |" for row in rows]
    return buf.getvalue(), "\n".join(md) + "\n"


def main(argv=None) -> int:
    """Run the study; write the tables into --out."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--t-final", type=float, default=T_FINAL, help="simulated s per run")
    parser.add_argument("--out", type=Path, default=Path("contact_models"), help="folder")
    parser.add_argument("--jobs", type=int, default=1, help="runs in parallel processes")
    parser.add_argument("--runs", nargs="*", default=[r[0] for r in RUNS],
                        choices=[r[0] for r in RUNS], help="a subset of the runs")  # fmt: skip
    parser.add_argument("--save", action="store_true", help="save each run's trajectory.npz")
    args = parser.parse_args(argv)
    if not (args.t_final > 0) or args.jobs < 1:
        parser.error("--t-final must be > 0 and --jobs >= 1")
    args.out.mkdir(parents=True, exist_ok=True)
    save = args.out if args.save else None
    items = [(n, k, m, lim, args.t_final, save) for n, k, m, lim in RUNS if n in args.runs]
    if args.jobs == 1:
        rows = [run_one(item) for item in items]
    else:
        with ProcessPoolExecutor(args.jobs) as pool:
            rows = list(pool.map(run_one, items))
    text_csv, text_md = tables(rows)
    atomic_write_text(args.out / "contact_models.csv", text_csv)
    atomic_write_text(args.out / "contact_models.md", text_md)
    sys.stdout.write(text_md)
    return 0 if all(r["status"] == "ok" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
