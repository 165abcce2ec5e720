"""Reproduce Section VI of Rezapour et al. (2014): LOS path following of a 4-link snake.

Runs the reference scenario (the paper's robot and gains; the initial state
of the project's notes: straight snake heading away from the path, CM at
(0, 1) m) and writes into --out (new or empty; --overwrite replaces a previous run's
files, as for 'snake-pin simulate'): the paper's Figures 3-7 as PNG, trajectory.npz and
summary.json with the measured figures.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import snake_pin
from snake_control import config as cfg
from snake_control.figures import FIGURE_FILES, plot_paper_figures
from snake_control.metrics import run_summary, summary_lines
from snake_control.scenario import HEAD_SETTLE, JOINT_SETTLE, T_FINAL
from snake_pin.io import atomic_write_text
from snake_pin.run_folder import prepare_run_folder, record_outputs

# The paper's parameters (gait, gains, Delta), the project's reference initial state and
# the run's duration are the preset snake_control.config.PAPER, shared with the
# snake-pin command line and the sweeps.


def configuration(t_final: float = T_FINAL, design: str = "paper") -> cfg.RunConfig:
    """The paper's run (:data:`snake_control.config.PAPER`) on ``design`` for ``t_final`` [s]."""
    return cfg.PAPER.replace({"robot.design": design, "solver.t_final": t_final})


def build(design: str = "paper"):
    """The snake and the paper's controller."""
    built = cfg.build_run(configuration(design=design))
    return built.plant, built.controller


def run(t_final: float = T_FINAL, design: str = "paper", progress: bool = True, **solver):
    """Simulate the reference scenario; return (snake, controller, trajectory)."""
    config = configuration(t_final, design)
    built = cfg.build_run(config)
    traj = cfg.run(config, progress=progress, **solver)
    return built.plant, built.controller, traj


def summarize(snake, controller, traj) -> dict:
    """The measured figures of the run (written to summary.json)."""
    return run_summary(traj, controller, joint_settle=JOINT_SETTLE, head_settle=HEAD_SETTLE)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results/paper_section6"),
        help="output directory (default: results/paper_section6)",
    )
    parser.add_argument(
        "--t-final",
        type=float,
        default=T_FINAL,
        metavar="SECONDS",
        help=f"simulated duration [s] (default {T_FINAL:g})",
    )
    parser.add_argument("--design", default="paper", help="shipped design to run (default: paper)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="--out holds a previous run: delete its files (those its manifest lists) first",
    )
    args = parser.parse_args(argv)
    if not math.isfinite(args.t_final) or args.t_final <= 0:
        parser.error(f"--t-final must be > 0, got {args.t_final}")

    start = time.perf_counter()
    try:
        # the rule of 'snake-pin simulate --out': a new or empty folder, or --overwrite
        out = prepare_run_folder(args.out, args.overwrite)
        snake, controller, traj = run(args.t_final, args.design, progress=not args.no_progress)
    except (snake_pin.SnakePinError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    outputs = [out / "trajectory.npz", out / "summary.json"]
    record_outputs(out, [*outputs, *(out / name for name in FIGURE_FILES.values())])
    traj.save(outputs[0])
    figures = plot_paper_figures(traj, out)
    summary = summarize(snake, controller, traj)
    atomic_write_text(outputs[1], json.dumps(summary, indent=2) + "\n")
    print(
        f"simulated {args.t_final:g} s: integration {traj.meta.wall_time:.2f} s "
        f"({traj.meta.n_rhs} RHS evaluations), {time.perf_counter() - start:.1f} s in all "
        "(model, figures and files included)"
    )
    print("\n".join(summary_lines(summary)))
    print(
        f"wrote {out / 'trajectory.npz'}, {out / 'summary.json'} and "
        f"{', '.join(p.name for p in figures)}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
