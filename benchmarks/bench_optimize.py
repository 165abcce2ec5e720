"""Benchmark of the gait optimiser: a CMA-ES search against a plain sweep of the same runs.

Run from the repository root::

    python benchmarks/bench_optimize.py                  # 300 evaluations of 60 s paper runs
    python benchmarks/bench_optimize.py --json opt.json  # also write every number as JSON
    python benchmarks/bench_optimize.py --quick          # smoke mode (8 runs of 2 s)

What is measured: :func:`snake_control.optimize.optimize` maximising the forward speed of
the paper robot on viscous ground over alpha, omega, delta (the default bounds), with
``budget`` evaluations of ``t_final`` second runs in generations of ``popsize`` on
``executor="processes"`` with 2 workers (the pool started once for the whole search),
total wall time including the pool's start-up; then the same gaits (the search's table)
as one plain sweep, ``run_experiments(executor="processes", n_workers=2)``. Both report
evaluations per second; their ratio is what the search's generation barrier (a
generation waits for its slowest run before the next is asked) and its per-generation
overhead cost. Target (issue 20): 300 evaluations of 60 s runs in <= 60 s on 2 workers.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: The issue's target: wall time of 300 evaluations of 60 s paper runs on 2 workers [s].
TARGET_WALL_S = 60.0


def search(budget: int, t_final: float, popsize: int, n_workers: int) -> tuple[dict, object]:
    """The CMA-ES search: its numbers and its result."""
    from snake_control.optimize import optimize

    start = time.perf_counter()
    result = optimize(
        {"t_final": t_final},
        budget=budget,
        popsize=popsize,
        executor="processes",
        n_workers=n_workers,
        seed=1,
    )
    wall = time.perf_counter() - start
    runs = result.table["wall_time_s"].astype(float)
    return {
        "n_evaluations": result.n_evaluations,
        "t_final_s": t_final,
        "popsize": popsize,
        "n_workers": n_workers,
        "wall_s": wall,
        "evaluations_per_s": result.n_evaluations / wall,
        "sum_run_wall_s": float(runs.sum()),
        "median_run_wall_s": float(runs.median()),
        "status_counts": {str(k): int(v) for k, v in result.table["status"].value_counts().items()},
        "best_gait": result.best_gait,
        "best_speed_m_per_s": result.best_value,
        "target_wall_s": TARGET_WALL_S,
    }, result


def plain_sweep(result, n_workers: int) -> dict:
    """The search's gaits again, as one sweep on the same number of workers."""
    from snake_control.experiments import RunSpec, run_experiments
    from snake_control.experiments.columns import PARAMETER_COLUMNS
    from snake_control.experiments.table import rows_of

    specs = [
        RunSpec.from_dict(
            {k: v for k, v in row.items() if k in PARAMETER_COLUMNS and v is not None}
        )
        for row in rows_of(result.table)
    ]
    start = time.perf_counter()
    table = run_experiments(specs, executor="processes", n_workers=n_workers, progress=False)
    wall = time.perf_counter() - start
    return {"n_runs": len(table), "wall_s": wall, "runs_per_s": len(table) / wall}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke mode: 8 runs of 2 s")
    parser.add_argument("--budget", type=int, default=300)
    parser.add_argument("--t-final", type=float, default=60.0)
    parser.add_argument("--popsize", type=int, default=10)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--no-sweep", action="store_true", help="skip the plain sweep")
    parser.add_argument("--json", type=Path, help="write the numbers here")
    args = parser.parse_args(argv)
    if args.quick:
        args.budget, args.t_final, args.popsize = 8, 2.0, 4
    numbers, result = search(args.budget, args.t_final, args.popsize, args.workers)
    if not args.no_sweep:
        numbers["plain_sweep"] = plain_sweep(result, args.workers)
    s = numbers
    print(
        f"CMA-ES: {s['n_evaluations']} evaluations of {s['t_final_s']:g} s runs on "
        f"{s['n_workers']} workers in {s['wall_s']:.1f} s ({s['evaluations_per_s']:.2f}/s; "
        f"target {TARGET_WALL_S:g} s for 300 of 60 s); median run {s['median_run_wall_s']:.2f} s"
    )
    if "plain_sweep" in s:
        p = s["plain_sweep"]
        print(f"plain sweep of the same runs: {p['wall_s']:.1f} s ({p['runs_per_s']:.2f}/s)")
    print(f"best gait {s['best_gait']}: {s['best_speed_m_per_s']:.4f} m/s")
    if args.json is not None:
        from snake_pin.io import atomic_write_text

        atomic_write_text(args.json, json.dumps(numbers, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
