"""Forward speed along the path against the gait parameters (alpha, omega, delta).

Runs the path-following controller (the paper's gains k_p = k_d = 5,
k_theta_p = k_theta_d = 500, Delta = 3 m, start theta_N = pi/2, p = (0, 1) m)
on the "paper" (N = 4) and "uniform10" (N = 10) designs for every combination
of ALPHAS_DEG x OMEGAS x DELTAS_DEG, and measures the mean forward speed along
the path (the x-axis) over the second half of each T_FINAL run. Writes into
--out: gait_speed_runs.csv (one full row per run), gait_speed.csv (design,
gait, speed) and gait_speed.png (speed against omega, one panel per design and
delta, one line per alpha).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

from snake_control.experiments import RunSpec, grid, rows_of, run_experiments
from snake_pin import SnakePinError

DESIGNS = ("paper", "uniform10")
ALPHAS_DEG = (15.0, 30.0, 45.0)  # [deg] gait amplitude
OMEGAS = (0.5 * math.pi, math.pi, 2.0 * math.pi)  # [rad/s] gait frequency
DELTAS_DEG = (40.0, 80.0, 120.0)  # [deg] phase shift between consecutive joints
T_FINAL = 30.0  # [s] duration of each run; the speed is measured over its second half
QUICK_ALPHAS_DEG = (15.0, 45.0)  # [deg]
QUICK_OMEGAS = (math.pi, 2.0 * math.pi)  # [rad/s]
QUICK_DELTAS_DEG = (40.0, 120.0)  # [deg]
QUICK_T_FINAL = 10.0  # [s]
MAX_RHS = 3_000_000  # budget of right-hand-side evaluations per run
SPEED = "mean_forward_speed_after_settle_m_per_s"  # the measured outcome [m/s]


def records_of(rows) -> list[dict]:
    """Design, gait (deg, rad/s, deg), status and speed [m/s] of each run."""
    return [
        {
            "design": r["robot.design"],
            "alpha_deg": round(math.degrees(r["controller.gait.alpha"]), 9),
            "omega_rad_per_s": r["controller.gait.omega"],
            "delta_deg": round(math.degrees(r["controller.gait.delta"]), 9),
            "status": r["status"],
            "speed_m_per_s": r[SPEED],
            "final_cross_track_error_m": r["final_cross_track_error_m"],
            "run_id": r["run_id"],
        }
        for r in rows
    ]


def write_csv(records: list[dict], path: Path) -> Path:
    """Write dict records with the csv module (None as empty)."""
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(records[0]))
        w.writeheader()
        for r in records:
            w.writerow({k: "" if v is None else v for k, v in r.items()})
    return path


def plot(records, designs, alphas, omegas, deltas, path: Path, t_final: float) -> Path:
    """Speed against omega: one row of panels per design, one column per delta."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        len(designs),
        len(deltas),
        figsize=(4.2 * len(deltas), 3.6 * len(designs)),
        sharex=True,
        sharey="row",
        squeeze=False,
        constrained_layout=True,
    )
    for i, design in enumerate(designs):
        for j, delta in enumerate(deltas):
            ax = axes[i][j]
            for c, alpha in enumerate(alphas):
                pts = [
                    r
                    for r in records
                    if r["design"] == design
                    and math.isclose(r["delta_deg"], delta)
                    and math.isclose(r["alpha_deg"], alpha)
                ]
                pts.sort(key=lambda r: r["omega_rad_per_s"])
                ok = [r for r in pts if r["speed_m_per_s"] is not None]
                ax.plot(
                    [r["omega_rad_per_s"] for r in ok],
                    [r["speed_m_per_s"] for r in ok],
                    "o-",
                    color=f"C{c}",
                    label=f"alpha = {alpha:g} deg",
                )
                for r in pts:
                    if r["speed_m_per_s"] is None:  # a failed run
                        ax.plot(r["omega_rad_per_s"], 0.0, "x", color=f"C{c}", ms=10)
            ax.axhline(0.0, color="0.6", lw=0.8)
            ax.set_title(f"{design}, delta = {delta:g} deg")
            ax.set_xticks(list(omegas))
            ax.set_xticklabels([f"{w / math.pi:g}$\\pi$" for w in omegas])
            ax.grid(True, alpha=0.3)
            if i == len(designs) - 1:
                ax.set_xlabel("gait frequency omega [rad/s]")
            if j == 0:
                ax.set_ylabel("mean forward speed [m/s]")
            if i == 0 and j == 0:
                ax.legend(fontsize=8)
    fig.suptitle(
        f"Forward speed along the path over t in [{t_final / 2:g}, {t_final:g}] s (x: run failed)"
    )
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    """Run the study; returns the exit status."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results/study_gait_speed"),
        help="output directory (default: results/study_gait_speed)",
    )
    parser.add_argument(
        "--workers", type=int, default=1, help="worker processes (default 1: run sequentially)"
    )
    parser.add_argument(
        "--quick", action="store_true", help=f"a 2x2x2 grid of {QUICK_T_FINAL:g} s runs"
    )
    parser.add_argument("--no-resume", action="store_true", help="rerun finished runs too")
    args = parser.parse_args(argv)
    if args.quick:
        alphas, omegas, deltas, t_final = (
            QUICK_ALPHAS_DEG,
            QUICK_OMEGAS,
            QUICK_DELTAS_DEG,
            QUICK_T_FINAL,
        )
    else:
        alphas, omegas, deltas, t_final = ALPHAS_DEG, OMEGAS, DELTAS_DEG, T_FINAL
    args.out.mkdir(parents=True, exist_ok=True)
    base = RunSpec(t_final=t_final, settle_time=t_final / 2, max_rhs=MAX_RHS)
    specs = grid(
        base,
        {
            "robot.design": list(DESIGNS),
            "controller.gait.alpha_deg": list(alphas),
            "controller.gait.omega": list(omegas),
            "controller.gait.delta_deg": list(deltas),
        },
    )
    start = time.perf_counter()
    try:
        table = run_experiments(
            specs,
            executor="sequential" if args.workers == 1 else "processes",
            n_workers=args.workers,
            out=args.out / "gait_speed_runs.csv",
            resume=not args.no_resume,
        )
    except SnakePinError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - start
    records = records_of(rows_of(table))
    csv_path = write_csv(records, args.out / "gait_speed.csv")
    png = plot(records, DESIGNS, alphas, omegas, deltas, args.out / "gait_speed.png", t_final)
    runs = "1 run" if len(table) == 1 else f"{len(table)} runs"
    print(f"{runs} ({table.attrs['n_run']} new) in {wall:.1f} s")
    print(f"{'design':>10} {'alpha':>6} {'omega':>7} {'delta':>6} {'speed [m/s]':>12}  status")
    for r in records:
        speed = "-" if r["speed_m_per_s"] is None else f"{r['speed_m_per_s']:12.4f}"
        print(
            f"{r['design']:>10} {r['alpha_deg']:6g} {r['omega_rad_per_s']:7.3f} "
            f"{r['delta_deg']:6g} {speed:>12}  {r['status']}"
        )
    for design in DESIGNS:
        ok = [r for r in records if r["design"] == design and r["speed_m_per_s"] is not None]
        if ok:
            best = max(ok, key=lambda r: r["speed_m_per_s"])
            print(
                f"best gait for {design}: alpha = {best['alpha_deg']:g} deg, omega = "
                f"{best['omega_rad_per_s'] / math.pi:g} pi rad/s, delta = {best['delta_deg']:g} "
                f"deg: {best['speed_m_per_s']:.4f} m/s"
            )
    print(f"wrote {args.out / 'gait_speed_runs.csv'}, {csv_path} and {png}")
    failed = [r for r in rows_of(table) if r["status"] != "ok"]
    for r in failed:
        print(f"run {r['run_id']}: {r['error']}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
