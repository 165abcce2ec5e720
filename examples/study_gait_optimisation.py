"""The fastest gait and the cheapest gait at 0.05 m/s, on three grounds, by CMA-ES.

The paper robot (N = 4) with the paper's gains (k_p = k_d = 5, k_theta_p = k_theta_d =
500, LOS Delta = 3 m towards the x-axis from theta_N = pi/2, p = (0, 1) m), its
controller's model exact, in three environments:

* viscous ground, the paper's c_t = 1, c_n = 10 N s/m;
* Coulomb ground, mu_t = 0.08, mu_n = 0.5 (eps = 1e-3 m/s), as examples/study_model_error.py;
* water, a small swimming snake (Kelasidi et al. 2014: linear and quadratic drag, added
  mass, fluid torques; no current), as examples/study_model_error.py.

For each, :func:`snake_control.optimize.optimize` searches alpha in [5, 60] deg, omega in
[0.5, 2 pi] rad/s and delta in [10, 180] deg with |q_i| <= 90 deg after the settle time:
the fastest gait (objective "speed"), then the cheapest (least cost of transport after
settle) with |v - 0.05| <= 0.005 m/s (objective "cot"), started from the fastest gait
scaled down in omega; the cheapest gait reported is the cheapest in that band of all
the gaits both searches evaluated. Speeds and costs are measured over the second half of each run.
Writes into --out: one table per search (<environment>_<objective>.csv and its runs'
journal), gait_optimisation.json (the numbers), gait_optimisation.png (cost of transport
against speed of every evaluated gait, the two optima marked, one panel per environment)
and gait_optimisation_convergence.png. Resumable: run again with the same --out.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from snake_control.optimize import optimize
from snake_control.optimize_space import MEASURES, VARIABLES, Limits, Objective
from snake_pin.io import atomic_output, atomic_write_text

WATER = {  # a small swimming snake (Kelasidi et al. 2014), coefficients per link
    "environment": "water",
    "c_t": 0.26,
    "c_n": 8.4,
    "c_t2": 0.26,
    "c_n2": 8.4,
    "mu_n_added": 0.40,
    "lambda_1": 2.3e-7,
    "lambda_2": 4.3e-4,
    "lambda_3": 2.3e-5,
}

#: The plant of each study, as RunSpec fields, and its run length [s].
ENVIRONMENTS = {
    "viscous": ({"environment": "viscous"}, 40.0),
    "coulomb": ({"environment": "coulomb", "mu_t": 0.08, "mu_n": 0.5, "eps": 1e-3}, 20.0),
    "water": (WATER, 40.0),
}
TARGET_SPEED = 0.05  # [m/s]
TOLERANCE = 0.005  # [m/s]
LIMITS = Limits(max_joint_angle=math.radians(90.0))


def study(name: str, out: Path, budget: int, workers: int) -> dict:
    """The two searches on one environment; their numbers."""
    fields, t_final = ENVIRONMENTS[name]
    base = {**fields, "t_final": t_final}
    run = {"executor": "processes" if workers > 1 else "sequential", "limits": LIMITS}
    run["n_workers"] = workers if workers > 1 else None
    start = time.perf_counter()
    fast = optimize(base, budget=budget, popsize=8, out=out / f"{name}_speed.csv", **run)
    v_max = fast.best_value
    begin = dict(fast.best_gait)  # the fastest gait, slower: omega scaled towards v*
    if v_max > TARGET_SPEED:
        begin["omega"] = max(0.5, begin["omega"] * TARGET_SPEED / v_max)
    objective = Objective("cot", target_speed=TARGET_SPEED, speed_tolerance=TOLERANCE)
    cheap = optimize(base, objective=objective, budget=budget, popsize=8, start=begin,
                     out=out / f"{name}_cot.csv", **run)  # fmt: skip
    wall = time.perf_counter() - start

    def describe(res):
        row = res.best_row
        return {
            "alpha_deg": math.degrees(res.best_gait["alpha"]),
            "omega_rad_per_s": res.best_gait["omega"],
            "delta_deg": math.degrees(res.best_gait["delta"]),
            "speed_m_per_s": row.get(MEASURES["speed"]),
            "cost_of_transport": row.get(MEASURES["cot"]),
            "max_joint_angle_deg": math.degrees(row.get(MEASURES["joint_angle"]) or math.nan),
            "max_torque_N_m": row.get(MEASURES["torque"]),
            "feasible": res.feasible,
            "n_evaluations": res.n_evaluations,
        }

    best = cheapest_in_band(fast, cheap)
    return {
        "t_final_s": t_final,
        "fastest": describe(fast),
        "cheapest_at_0.05_by_the_cot_search": describe(cheap),
        "cheapest_at_0.05_of_all_evaluated": None if best is None else in_band_numbers(best),
        "wall_s": wall,
        "_results": (fast, cheap),
        "_cheapest": best,
    }


def cheapest_in_band(*results) -> dict | None:
    """The cheapest gait evaluated by any of the searches with |v - v*| <= tol, run "ok"
    within the limits (the speed search evaluates such gaits too)."""
    rows = [r for res in results for r in res.table.to_dict("records")]
    band = [
        r
        for r in rows
        if r[MEASURES["status"]] == "ok"
        and r["limits_met"]
        and abs(float(r[MEASURES["speed"]]) - TARGET_SPEED) <= TOLERANCE
        and r[MEASURES["cot"]] is not None
        and np.isfinite(float(r[MEASURES["cot"]]))
    ]
    return min(band, key=lambda r: float(r[MEASURES["cot"]])) if band else None


def in_band_numbers(row: dict) -> dict:
    return {
        "alpha_deg": math.degrees(row[VARIABLES["alpha"]]),
        "omega_rad_per_s": row[VARIABLES["omega"]],
        "delta_deg": math.degrees(row[VARIABLES["delta"]]),
        "speed_m_per_s": row[MEASURES["speed"]],
        "cost_of_transport": row[MEASURES["cot"]],
        "max_joint_angle_deg": math.degrees(row[MEASURES["joint_angle"]]),
        "max_torque_N_m": row[MEASURES["torque"]],
        "found_by": "speed search" if pd_isna(row["target_speed_m_per_s"]) else "CoT search",
    }


def pd_isna(value) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def figures(results: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(3.6 * len(results), 3.2), squeeze=False)
    for ax, (name, r) in zip(axes[0], results.items(), strict=True):
        fast, cheap = r["_results"]
        for res, color, label in ((fast, "C0", "speed search"), (cheap, "C1", "CoT search")):
            t = res.table
            ok = (t[MEASURES["status"]] == "ok") & t["limits_met"].astype(bool)
            ax.plot(t.loc[ok, MEASURES["speed"]], t.loc[ok, MEASURES["cot"]], ".", ms=3,
                    color=color, alpha=0.5, label=label)  # fmt: skip
        marks = [(fast.best_row, "*", "fastest")]
        if r["_cheapest"] is not None:
            marks.append((r["_cheapest"], "D", "cheapest at 0.05 m/s"))
        for row, marker, label in marks:
            ax.plot(row[MEASURES["speed"]], row[MEASURES["cot"]], marker, ms=9, color="k",
                    mfc="none", label=label)  # fmt: skip
        ax.axvspan(TARGET_SPEED - TOLERANCE, TARGET_SPEED + TOLERANCE, color="0.9")
        ax.set(title=name, xlabel="forward speed [m/s]", ylabel="cost of transport [-]")
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    with atomic_output(out / "gait_optimisation.png") as tmp:
        fig.savefig(tmp, dpi=80)
    plt.close(fig)

    fig, axes = plt.subplots(2, len(results), figsize=(3.6 * len(results), 4.6), squeeze=False)
    for col, (name, r) in enumerate(results.items()):
        for row_i, (res, measure, best) in enumerate(
            zip(r["_results"], ("speed", "cot"), (np.fmax, np.fmin), strict=True)
        ):
            t = res.table
            v = np.where(t["feasible"].astype(bool), t[MEASURES[measure]].astype(float), np.nan)
            ax = axes[row_i, col]
            ax.plot(np.arange(1, len(v) + 1), v, ".", color="0.6", ms=3)
            ax.plot(np.arange(1, len(v) + 1), best.accumulate(v), "-", color="C0")
            unit = "speed [m/s]" if measure == "speed" else "CoT at 0.05 m/s [-]"
            ax.set(title=name if row_i == 0 else None, xlabel="evaluation", ylabel=unit)
            ax.grid(True, alpha=0.3)
    fig.tight_layout()
    with atomic_output(out / "gait_optimisation_convergence.png") as tmp:
        fig.savefig(tmp, dpi=80)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("gait_optimisation"))
    parser.add_argument("--budget", type=int, default=48, help="evaluations per search")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--only", choices=tuple(ENVIRONMENTS), action="append")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    results = {}
    for name in args.only or ENVIRONMENTS:
        results[name] = study(name, args.out, args.budget, args.workers)
        shown = {k: v for k, v in results[name].items() if k[0] != "_"}
        print(name, json.dumps(shown, indent=1), flush=True)
    numbers = {k: {kk: vv for kk, vv in v.items() if kk[0] != "_"} for k, v in results.items()}
    atomic_write_text(args.out / "gait_optimisation.json", json.dumps(numbers, indent=1) + "\n")
    figures(results, args.out)


if __name__ == "__main__":
    main()
