"""``snake-pin simulate --scenario NAME``: a named run of ``snake_control.config.SCENARIOS``.

The preset is the whole configuration; of the run options only the solver's (--t-final,
--dt-sample, --method, --rtol, --atol) and ``--set obstacles.KEY=VALUE`` (e.g.
``--set obstacles.model=physical``: the physical contact model) may change it. A run with
obstacles or another controller than path following writes trajectory.npz, summary.json
(:func:`snake_control.obstacle_metrics.obstacle_summary`) and the figures of
:func:`snake_control.obstacle_figures.plot_obstacle_figures`.
"""

from __future__ import annotations

import json
import sys

from snake_pin.io import atomic_write_text
from snake_pin.run_folder import prepare_run_folder, record_outputs

from .common import usage_error

__all__ = ["SOLVER_DESTS", "run_scenario"]

#: The options that may change a scenario: argparse dest -> the solver leaf.
SOLVER_DESTS = {"t_final": "t_final", "dt_sample": "dt_sample", "method": "method",
                "rtol": "rtol", "atol": "atol"}  # fmt: skip
#: Options that never describe the run.
_OUTPUT_DESTS = {"out", "overwrite", "no_progress", "scenario", "command", "func", "parser"}


def _changes(args) -> dict:
    """The solver leaves given on the command line (usage error for any other run option)."""
    from . import build_parser

    parsed = vars(build_parser("simulate").parse_args(["simulate", "--out", "-"]))  # defaults
    changes, refused = {}, []
    for dest, default in parsed.items():
        value = getattr(args, dest, default)
        if dest in _OUTPUT_DESTS or value == default:
            continue
        if dest == "set":  # --set obstacles.KEY=VALUE
            changes.update(dict(value))
            continue
        if dest in SOLVER_DESTS:
            changes[f"solver.{SOLVER_DESTS[dest]}"] = value
        else:
            refused.append("--" + dest.replace("_", "-"))
    if refused:
        usage_error(args, f"--scenario sets the whole run; it takes only the solver's options "
                          f"(--t-final, --dt-sample, --method, --rtol, --atol), not "
                          f"{', '.join(refused)}")  # fmt: skip
    return changes


def run_scenario(args) -> int:
    """Simulate the preset; write trajectory.npz, summary.json and the figures."""
    from snake_control.config import build_run
    from snake_control.config.scenarios import scenario
    from snake_control.figures import FIGURE_FILES, plot_paper_figures
    from snake_control.metrics import run_summary
    from snake_control.obstacle_figures import OBSTACLE_FIGURES, plot_obstacle_figures
    from snake_control.obstacle_metrics import obstacle_summary

    config = scenario(args.scenario).replace(_changes(args))
    built = build_run(config)
    out = prepare_run_folder(args.out, args.overwrite)
    hybrid = config.obstacles.build() is not None or config.controller.kind != "path_following"
    print(f"simulating scenario {args.scenario} ({built.plant.n_links} links) for "
          f"{config.solver.t_final:g} s ...", file=sys.stderr)  # fmt: skip
    traj = built.simulate(progress=not args.no_progress)
    traj_path, summary_path = out / "trajectory.npz", out / "summary.json"
    names = OBSTACLE_FIGURES if hybrid else tuple(FIGURE_FILES.values())
    # listed before they are written: an interrupted run's files are its own, too
    record_outputs(out, [traj_path, summary_path, *(out / name for name in names)])
    traj.save(traj_path)
    if hybrid:
        summary = {"scenario": args.scenario, **obstacle_summary(traj)}
        figures = plot_obstacle_figures(traj, out)
    else:
        summary = {"scenario": args.scenario, **run_summary(traj, built.controller)}
        figures = plot_paper_figures(traj, out)
    atomic_write_text(summary_path, json.dumps(summary, indent=2, allow_nan=False) + "\n")
    print(f"simulated {config.solver.t_final:g} s: integration {traj.meta.wall_time:.2f} s "
          f"({traj.meta.n_rhs} right-hand-side evaluations)")  # fmt: skip
    print(f"wrote {traj_path}, {summary_path} and {', '.join(p.name for p in figures)}")
    return 0
