"""Remark III / Theorem II: the ultimate head-angle error against the head-angle gains.

Sweeps k_theta_p = k_theta_d over GAINS on the paper's Section VI scenario
(N = 4, alpha = 30 deg, omega = pi rad/s, delta = 120 deg, k_p = k_d = 5,
Delta = 3 m, theta_N(0) = pi/2, p(0) = (0, 1) m) and, for t >= SETTLE, measures

* the ultimate head-angle error max |theta_tilde| [rad] and
  max ||Theta|| = max sqrt(theta_tilde^2 + theta_tilde_dot^2),
* the perturbation bound F = sup |f_Theta| [rad/s^2] (signal "f_theta"),
  zeta = sup ||(phi_o, phi_o_dot)|| and min sum(beta),

and compares them with the ultimate bounds on ||Theta|| predicted by
snake_control.analysis: theta_error_ultimate_bound(k, k, F) with the methods
"lyapunov", "refined" and "l1", and the chain (56)-(66) of Theorem II
(ultimate_bound(k, k, k_p, k_d, zeta, sum_beta)). Writes into --out:
head_gain_runs.csv (one row per run), head_gain.csv (measured vs predicted)
and head_gain.png (both against the gain, log-log).
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

from snake_control.analysis import theta_error_ultimate_bound, ultimate_bound
from snake_control.experiments import RunSpec, grid, rows_of, run_experiments
from snake_pin import SnakePinError

GAINS = (20.0, 50.0, 100.0, 200.0, 500.0, 1000.0, 2000.0)  # k_theta_p [1/s^2] = k_theta_d [1/s]
T_FINAL = 60.0  # [s] duration of each run
SETTLE = 20.0  # [s] ultimate quantities are measured for t >= SETTLE
QUICK_GAINS = (50.0, 500.0, 2000.0)  # [1/s^2] = [1/s]
QUICK_T_FINAL = 12.0  # [s]
QUICK_SETTLE = 6.0  # [s]
K_P, K_D = 5.0, 5.0  # [1/s^2], [1/s] joint tracking / compensator gains
MAX_RHS = 3_000_000  # budget of right-hand-side evaluations per run
METHODS = ("lyapunov", "refined", "l1")  # of snake_control.analysis.theta_error_ultimate_bound


def compare(rows) -> list[dict]:
    """One comparison record per run: measured ultimate errors and predicted bounds."""
    out = []
    for row in rows:
        rec = {
            "k_theta": row["controller.heading.k_theta_p"],
            "status": row["status"],
            "measured_max_abs_theta_error_rad": row["max_head_error_after_settle_rad"],
            "measured_max_theta_state_norm": row["max_head_error_state_norm_after_settle"],
            "f_theta_sup_rad_per_s2": row["max_abs_f_theta_after_settle_rad_per_s2"],
            "zeta_phi_sup": row["max_phi_state_norm_after_settle"],
            "sum_beta_min": row["sum_beta_min"],
        }
        ok = row["status"] == "ok" and rec["f_theta_sup_rad_per_s2"] is not None
        k_theta_p, k_theta_d = (
            row["controller.heading.k_theta_p"],
            row["controller.heading.k_theta_d"],
        )
        for m in METHODS:
            rec[f"bound_{m}"] = (
                theta_error_ultimate_bound(
                    k_theta_p, k_theta_d, rec["f_theta_sup_rad_per_s2"], method=m
                )
                if ok
                else None
            )
        rec["bound_theorem2_chain"] = (
            ultimate_bound(
                k_theta_p,
                k_theta_d,
                row["controller.tracking.k_p"],
                row["controller.tracking.k_d"],
                rec["zeta_phi_sup"],
                sum_beta=rec["sum_beta_min"],
            ).r
            if ok
            else None
        )
        meas = rec["measured_max_theta_state_norm"]
        rec["l1_bound_over_measured"] = rec["bound_l1"] / meas if ok and meas else None
        out.append(rec)
    return out


def write_csv(records: list[dict], path: Path) -> Path:
    """Write dict records with the csv module (None as empty, floats exactly)."""
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(records[0]))
        w.writeheader()
        for r in records:
            w.writerow(
                {
                    k: "" if v is None else (repr(v) if isinstance(v, float) else v)
                    for k, v in r.items()
                }
            )
    return path


def plot(records: list[dict], path: Path, title: str) -> Path:
    """Measured and predicted ultimate bounds against the gain (log-log), and F, zeta."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in records if r["bound_l1"] is not None]
    k = [r["k_theta"] for r in ok]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 5), constrained_layout=True)
    ax.loglog(
        k,
        [r["measured_max_abs_theta_error_rad"] for r in ok],
        "ko-",
        lw=2,
        label=r"measured $\max|\tilde\theta|$ [rad]",
    )
    ax.loglog(
        k,
        [r["measured_max_theta_state_norm"] for r in ok],
        "ks--",
        mfc="none",
        label=r"measured $\max\|\Theta\|$",
    )
    styles = {"lyapunov": "C3-", "refined": "C1-", "l1": "C0-"}
    for m in METHODS:
        ax.loglog(
            k,
            [r[f"bound_{m}"] for r in ok],
            styles[m],
            marker="^",
            label=f"predicted bound on $\\|\\Theta\\|$, {m} (F = measured sup$|f_\\Theta|$)",
        )
    ax.loglog(
        k,
        [r["bound_theorem2_chain"] for r in ok],
        "C2:",
        marker="v",
        label=r"Theorem II chain (66), $\zeta$ = measured sup$\|\Phi\|$",
    )
    ax.set_xlabel(r"head-angle gain $k_{\theta p} = k_{\theta d}$ [1/s$^2$ = 1/s]")
    ax.set_ylabel(r"ultimate head-angle error [rad] / $\|\Theta\|$ [rad, rad/s]")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    ax2.semilogx(
        k, [r["f_theta_sup_rad_per_s2"] for r in ok], "C4o-", label=r"sup$|f_\Theta|$ [rad/s$^2$]"
    )
    ax2.semilogx(
        k,
        [r["zeta_phi_sup"] for r in ok],
        "C5s-",
        label=r"$\zeta$ = sup$\|(\phi_o, \dot\phi_o)\|$ [rad, rad/s]",
    )
    ax2.set_xlabel(r"head-angle gain $k_{\theta p} = k_{\theta d}$ [1/s$^2$ = 1/s]")
    ax2.set_ylabel(r"perturbation size [rad/s$^2$] / [rad, rad/s]")
    ax2.set_title("measured perturbation after the transient")
    ax2.grid(True, which="both", alpha=0.3)
    ax2.legend(fontsize=8)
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
        default=Path("results/study_head_gain"),
        help="output directory (default: results/study_head_gain)",
    )
    parser.add_argument(
        "--workers", type=int, default=1, help="worker processes (default 1: run sequentially)"
    )
    parser.add_argument(
        "--quick", action="store_true", help=f"gains {QUICK_GAINS}, {QUICK_T_FINAL:g} s runs"
    )
    parser.add_argument("--no-resume", action="store_true", help="rerun finished runs too")
    args = parser.parse_args(argv)
    gains = QUICK_GAINS if args.quick else GAINS
    t_final = QUICK_T_FINAL if args.quick else T_FINAL
    settle = QUICK_SETTLE if args.quick else SETTLE
    args.out.mkdir(parents=True, exist_ok=True)
    base = RunSpec(t_final=t_final, settle_time=settle, k_p=K_P, k_d=K_D, max_rhs=MAX_RHS)
    specs = grid(base, {"controller.heading.k_theta_p,controller.heading.k_theta_d": list(gains)})
    start = time.perf_counter()
    try:
        table = run_experiments(
            specs,
            executor="sequential" if args.workers == 1 else "processes",
            n_workers=args.workers,
            out=args.out / "head_gain_runs.csv",
            resume=not args.no_resume,
        )
        records = compare(rows_of(table))
    except SnakePinError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - start
    csv_path = write_csv(records, args.out / "head_gain.csv")
    png = plot(
        records,
        args.out / "head_gain.png",
        f"paper scenario, {t_final:g} s runs, measured for t >= {settle:g} s",
    )
    runs = "1 run" if len(table) == 1 else f"{len(table)} runs"
    print(f"{runs} ({table.attrs['n_run']} new) in {wall:.1f} s")
    print(
        f"{'k_theta':>8} {'max|th~|':>10} {'max|Th|':>10} {'sup|f|':>9} "
        + " ".join(f"{m:>10}" for m in METHODS)
        + f" {'chain(66)':>10}"
    )
    for r in records:
        if r["bound_l1"] is None:
            print(f"{r['k_theta']:8g}  {r['status']}")
            continue
        print(
            f"{r['k_theta']:8g} {r['measured_max_abs_theta_error_rad']:10.3e} "
            f"{r['measured_max_theta_state_norm']:10.3e} {r['f_theta_sup_rad_per_s2']:9.3f} "
            + " ".join(f"{r[f'bound_{m}']:10.3e}" for m in METHODS)
            + f" {r['bound_theorem2_chain']:10.3e}"
        )
    print(f"wrote {args.out / 'head_gain_runs.csv'}, {csv_path} and {png}")
    failed = [r for r in rows_of(table) if r["status"] != "ok"]
    for r in failed:
        print(f"run {r['run_id']} (k_theta = {r['k_theta_p']:g}): {r['error']}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
