"""Obstacle-aided locomotion (Liljebäck et al. 2010, Section VIII): one preset's run and figures,
and its spread over solver tolerances and nudged starts.

For a preset of ``snake_control.config.SCENARIOS`` (default liljeback2010-structured) it
writes into --out (new or empty; --overwrite replaces a previous run's files, as for
'snake-pin simulate'):

* the run: trajectory.npz, summary.json and the analogues of Figs. 12-15
  (obstacles_path.png: shapes and head trace among the pegs; obstacles_speed.png: the CM's
  x-speed with the jam times; obstacles_link5.png: the contact force on link 5 and the
  torque at joint 5; obstacles_jam.png: the body before and after the first resolved jam);
* with --spread: the preset over the relative tolerances SPREAD_RTOLS and the nudged head
  angles theta_N0 + k * NUDGE (k in SPREAD_NUDGES), one sweep table spread.csv (the sweep
  engine's: resumable, --workers), and spread.md / spread_stats.csv with the mean, min, max
  and std (population, ddof = 0) of the figures SPREAD_COLUMNS over its rows;
* with --contact physical: the same with the physical contact model (capsule links, the
  obstacle's normal, a Coulomb cone solved by Pinocchio's ADMM, a fixed-step plant; the
  README's "beyond the paper"), whose spread runs over the time steps
  SPREAD_TIME_STEPS instead of the tolerances (its step is its accuracy knob).

Hybrid runs in a peg field are sensitive (a tolerance change or a 1e-6 rad nudge can change
the 30 s distance by tens of percent), so the spread is the figure to report, not one run.
--t-final shortens everything (the runs are slow: seconds of wall per 0.1 s simulated).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

import snake_pin
from snake_control.config import PAPER, build_run
from snake_control.config.scenarios import SCENARIOS, scenario
from snake_control.experiments import RunSpec, run_experiments
from snake_control.obstacle_figures import OBSTACLE_FIGURES, plot_obstacle_figures
from snake_control.obstacle_metrics import obstacle_summary
from snake_pin.io import atomic_write_text
from snake_pin.run_folder import prepare_run_folder, record_outputs

#: The default preset.
PRESET = "liljeback2010-structured"
#: Relative tolerances of the spread [-] (the presets' own is 1e-6).
SPREAD_RTOLS = (1e-5, 1e-6, 1e-7)
#: Time steps of the physical model's spread [s] (its default is 1e-4 s).
SPREAD_TIME_STEPS = (1e-4, 7.5e-5, 5e-5)
#: The physical model's step budget per simulated second, over 1 / h [-].
PHYSICAL_BUDGET = 1.2
#: The contact models of --contact.
CONTACT_MODELS = ("paper", "physical")
#: The nudge of the head angle theta_N0 [rad], and its multiples k of the spread.
NUDGE = 1e-6
SPREAD_NUDGES = (-1, 0, 1)
#: The sweep table's figures whose spread is reported (distance [m], speed [m/s], jams,
#: impacts, the largest contact force over the links [N]).
SPREAD_COLUMNS = (
    "distance_x_m",
    "mean_velocity_x_m_per_s",
    "jams_detected",
    "jams_resolved",
    "n_impacts",
    "max_contact_force_N",
)
#: The files of the spread.
SPREAD_FILES = ("spread.csv", "spread_stats.csv", "spread.md")


def preset_config(name: str, t_final: float | None = None, contact: str = "paper"):
    """The preset ``name`` (ExperimentError if unknown), shortened to ``t_final`` [s], with
    the contact model ``contact`` ("physical": at its default step, with its step budget)."""
    config = scenario(name)
    if t_final is not None:
        config = config.replace({"solver.t_final": t_final})
    if contact == "physical":
        config = config.replace({"obstacles.model": "physical",
                                 **_physical_step(config, config.obstacles.time_step)})  # fmt: skip
    return config


def _physical_step(config, time_step: float) -> dict:
    """The leaves of the physical model at step ``time_step`` [s]: the step and its budget."""
    budget = int(PHYSICAL_BUDGET / time_step * config.solver.t_final) + 10
    return {"obstacles.time_step": time_step, "solver.max_rhs": budget}


def spread_specs(config, rtols=None, nudges=None, nudge=NUDGE, time_steps=None) -> list[RunSpec]:
    """The sweep of ``config`` over ``rtols`` x (theta_N0 + k * ``nudge`` [rad], k in
    ``nudges``) (default :data:`SPREAD_RTOLS`, :data:`SPREAD_NUDGES`, read at the call), or
    with the physical contact model over ``time_steps`` [s] (default
    :data:`SPREAD_TIME_STEPS`) in place of the tolerances: its leaves that differ from the
    paper's, as dotted keys of RunSpec."""
    nudges = SPREAD_NUDGES if nudges is None else nudges
    if config.obstacles.model == "physical":
        steps = SPREAD_TIME_STEPS if time_steps is None else time_steps
        accuracies = [_physical_step(config, h) for h in steps]
    else:
        accuracies = [{"solver.rtol": r} for r in (SPREAD_RTOLS if rtols is None else rtols)]
    flat, paper = config.to_flat(), PAPER.to_flat()
    base = {k: v for k, v in flat.items() if v is not None and paper.get(k) != v}
    theta = flat["start.theta_n0"]
    return [
        RunSpec.from_dict({**base, **accuracy, "start.theta_n0": theta + k * nudge})
        for accuracy in accuracies
        for k in nudges
    ]


def spread_statistics(table, columns=SPREAD_COLUMNS) -> dict[str, dict[str, float]]:
    """column -> {n, mean, min, max, std} over the rows with status ok (NaN without any)."""
    ok = table[table["status"] == "ok"]
    out = {}
    for c in columns:
        v = ok[c].astype(float).to_numpy()
        v = v[np.isfinite(v)]
        if v.size == 0:
            out[c] = dict(n=0, mean=math.nan, min=math.nan, max=math.nan, std=math.nan)
        else:
            out[c] = dict(n=int(v.size), mean=float(v.mean()), min=float(v.min()),
                          max=float(v.max()), std=float(v.std()))  # fmt: skip
    return out


def _stats_texts(name: str, n_rows: int, stats: dict, knob: str = "tolerances") -> tuple[str, str]:
    """(CSV, markdown) of :func:`spread_statistics` (``knob``: what the accuracy axis was)."""
    fields = ("n", "mean", "min", "max", "std")
    csv = ["figure," + ",".join(fields)]
    md = [f"Spread of {name} over {n_rows} runs ({knob} x nudged starts)", "",
          "| figure | " + " | ".join(fields) + " |", "|---" * (len(fields) + 1) + "|"]  # fmt: skip
    for c, s in stats.items():
        csv.append(c + "," + ",".join(repr(s[f]) for f in fields))
        md.append(f"| {c} | " + " | ".join(f"{s[f]:.6g}" for f in fields) + " |")
    return "\n".join(csv) + "\n", "\n".join(md) + "\n"


def run_preset(name: str, config, out: Path, progress: bool) -> dict:
    """Simulate ``config``; write trajectory.npz, summary.json and the figures. The summary."""
    traj_path, summary_path = out / "trajectory.npz", out / "summary.json"
    record_outputs(out, [traj_path, summary_path, *(out / f for f in OBSTACLE_FIGURES)])
    traj = build_run(config).simulate(progress=progress)
    traj.save(traj_path)
    plot_obstacle_figures(traj, out)
    summary = {"scenario": name, "wall_time_s": traj.meta.wall_time, **obstacle_summary(traj)}
    atomic_write_text(summary_path, json.dumps(summary, indent=2, allow_nan=False) + "\n")
    return summary


def run_spread(name: str, config, out: Path, workers: int, progress: bool) -> dict:
    """The spread's sweep (resumed from out/spread.csv) and its statistics files."""
    record_outputs(out, [out / f for f in SPREAD_FILES])
    specs = spread_specs(config)
    executor = "sequential" if workers == 1 else "processes"
    table = run_experiments(specs, executor=executor, n_workers=workers,
                            out=out / SPREAD_FILES[0], progress=progress)  # fmt: skip
    stats = spread_statistics(table)
    knob = "time steps" if config.obstacles.model == "physical" else "tolerances"
    csv, md = _stats_texts(name, len(table), stats, knob)
    atomic_write_text(out / SPREAD_FILES[1], csv)
    atomic_write_text(out / SPREAD_FILES[2], md)
    return stats


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    presets = [n for n in SCENARIOS if n != "paper"]
    parser.add_argument("--scenario", default=PRESET, choices=presets,
                        help=f"the preset (default {PRESET})")  # fmt: skip
    parser.add_argument("--out", type=Path, default=Path("results/obstacle_aided"),
                        help="output directory (default: results/obstacle_aided)")  # fmt: skip
    parser.add_argument("--t-final", type=float, default=None, metavar="SECONDS",
                        help="simulated time [s] of every run (default: the preset's)")  # fmt: skip
    parser.add_argument("--contact", default="paper", choices=CONTACT_MODELS,
                        help="the contact model (default: the paper's)")  # fmt: skip
    parser.add_argument("--spread", action="store_true",
                        help="also run the spread over tolerances and nudged starts")  # fmt: skip
    parser.add_argument("--no-figures", action="store_true",
                        help="skip the single run and its figures (with --spread)")  # fmt: skip
    parser.add_argument("--workers", type=int, default=1, help="spread: worker processes")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument("--overwrite", action="store_true",
                        help="--out holds a previous run: delete its files first")  # fmt: skip
    parser.add_argument("--resume", action="store_true",
                        help="--out holds an interrupted spread: keep its rows")  # fmt: skip
    return parser


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.t_final is not None and not (math.isfinite(args.t_final) and args.t_final > 0):
        parser.error(f"--t-final must be > 0, got {args.t_final}")
    if args.workers < 1:
        parser.error("--workers must be >= 1")
    if args.no_figures and not args.spread:
        parser.error("--no-figures needs --spread (there would be nothing to do)")
    progress = not args.no_progress
    try:
        config = preset_config(args.scenario, args.t_final, args.contact)
        out = args.out if args.resume else prepare_run_folder(args.out, args.overwrite)
        out.mkdir(parents=True, exist_ok=True)
        if not args.no_figures:
            summary = run_preset(args.scenario, config, out, progress)
            print(f"{args.scenario}: distance_x {summary['distance_x_m']:.4g} m, "
                  f"jams {summary['jams_detected']}, impacts {summary['n_impacts']} "
                  f"({summary['wall_time_s']:.1f} s of wall)")  # fmt: skip
        if args.spread:
            run_spread(args.scenario, config, out, args.workers, progress)
            print((out / SPREAD_FILES[2]).read_text(encoding="utf-8"), end="")
    except (snake_pin.SnakePinError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
