"""Benchmark of the gait optimiser: a CMA-ES search against a plain sweep of the same runs.

Run from the repository root::

    python benchmarks/bench_optimize.py                  # 300 evaluations of 60 s paper runs
    python benchmarks/bench_optimize.py --json opt.json  # also write every number as JSON
    python benchmarks/bench_optimize.py --quick          # smoke mode (8 runs of 2 s)

What is measured: :func:`snake_control.optimize.optimize` maximising the forward speed of
the paper robot on viscous ground over alpha, omega, delta (the default bounds), with
``budget`` evaluations of ``t_final`` second runs in generations of ``popsize`` on the
engine's process pool with 2 workers (started once for the whole search), total wall time
including the pool's start-up; then the same gaits (the search's table) as one plain
sweep, ``run_experiments(executor="processes", n_workers=2)``, in the same process. Both
report evaluations per second and the fraction of the workers' time spent in runs; for
the search also the first generation's wall time (it starts the workers: imports, the
numba cache, the Pinocchio model) and the workers' idle time at the later generations'
barriers (a generation waits for its slowest run before the next is asked; its runs are
submitted longest first). Target (issue 20): 300 evaluations of 60 s runs in <= 60 s on
2 workers.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: The issue's target: wall time of 300 evaluations of 60 s paper runs on 2 workers [s].
TARGET_WALL_S = 60.0


def search(budget: int, t_final: float, popsize: int, n_workers: int) -> tuple[dict, object]:
    """The CMA-ES search: its numbers and its result.

    The search runs on the engine's evaluator (:func:`snake_control.optimize_engine.
    engine_evaluator`, as ``optimize(executor="processes")`` does), wrapped to time each
    generation: the pool's start (to the first generation), each generation's wall time
    and its runs' wall times, and from them the time the workers sat idle at the
    generations' barriers.
    """
    from snake_control.optimize import optimize
    from snake_control.optimize_engine import engine_evaluator

    generations: list[dict] = []
    start = time.perf_counter()
    with engine_evaluator("processes", n_workers, None, None, None, False) as evaluate:

        def timed(specs):
            t0 = time.perf_counter()
            table = evaluate(specs)
            runs = table["wall_time_s"].astype(float)
            generations.append(
                {
                    "wall_s": time.perf_counter() - t0,
                    "n": len(specs),
                    "sum_run_s": float(runs.sum()),
                    "max_run_s": float(runs.max()),
                }
            )
            return table

        result = optimize({"t_final": t_final}, budget=budget, popsize=popsize, seed=1,
                          evaluate=timed)  # fmt: skip
    wall = time.perf_counter() - start
    runs = result.table["wall_time_s"].astype(float)
    later = generations[1:]  # the first generation also starts the workers
    return {
        "n_evaluations": result.n_evaluations,
        "t_final_s": t_final,
        "popsize": popsize,
        "n_workers": n_workers,
        "wall_s": wall,
        "evaluations_per_s": result.n_evaluations / wall,
        "sum_run_wall_s": float(runs.sum()),
        "median_run_wall_s": float(runs.median()),
        "busy_fraction": float(runs.sum()) / (n_workers * wall),
        "first_generation_wall_s": generations[0]["wall_s"],
        "generation_wall_s": [g["wall_s"] for g in generations],
        "barrier_idle_s": sum(g["wall_s"] - g["sum_run_s"] / n_workers for g in later),
        "status_counts": {str(k): int(v) for k, v in result.table["status"].value_counts().items()},
        "best_gait": result.best_gait,
        "best_speed_m_per_s": result.best_value,
        "start": {"gait": result.start.values, "reason": result.start.reason},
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
    runs = float(table["wall_time_s"].astype(float).sum())
    return {"n_runs": len(table), "wall_s": wall, "runs_per_s": len(table) / wall,
            "sum_run_wall_s": runs, "busy_fraction": runs / (n_workers * wall)}  # fmt: skip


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
        f"target {TARGET_WALL_S:g} s for 300 of 60 s); median run {s['median_run_wall_s']:.2f} s; "
        f"workers busy {100 * s['busy_fraction']:.0f} %; first generation (with the pool's "
        f"start) {s['first_generation_wall_s']:.1f} s; idle at the later barriers "
        f"{s['barrier_idle_s']:.1f} s"
    )
    if "plain_sweep" in s:
        p = s["plain_sweep"]
        print(f"plain sweep of the same runs: {p['wall_s']:.1f} s ({p['runs_per_s']:.2f}/s); "
              f"workers busy {100 * p['busy_fraction']:.0f} %")  # fmt: skip
    try:
        load = os.getloadavg()[0]
        print(f"load average (1 min) at the end: {load:.1f}")
        numbers["load_average_1min"] = load
    except OSError:
        pass
    print(f"best gait {s['best_gait']}: {s['best_speed_m_per_s']:.4f} m/s")
    if args.json is not None:
        from snake_pin.io import atomic_write_text

        atomic_write_text(args.json, json.dumps(numbers, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
