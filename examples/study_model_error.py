"""Model error and environments: the paper's controller with a wrong model of the robot.

The path-following controller of Rezapour et al. (2014) (gait alpha = 30 deg,
omega = pi rad/s, delta = 120 deg; k_p = k_d = 5, k_theta_p = k_theta_d = 500;
LOS Delta = 3 m towards the x-axis; start theta_N = pi/2, p = (0, 1) m) computes
its torques from its own model of the robot. Here that model is off by
-50 % .. +50 % (SCALES, model / plant) in one parameter at a time: the tangential
friction (c_t; mu_t on Coulomb ground), the normal friction (c_n; mu_n) or the
link masses (and inertias), on the paper robot in three environments:

* viscous ground, the paper's c_t = 1, c_n = 10 N s/m;
* Coulomb ground, mu_t = 0.08, mu_n = 0.5 (eps = 1e-3 m/s): with mu_n / mu_t = 6.25
  the exact-model forward speed is close to the viscous one (the speed of lateral
  undulation depends mostly on the ratio: 0.1/0.5 gives a third of it, 0.05/0.5
  three times it), and the normal force m g mu_n = 1.5 N per link is of the order
  of the viscous c_n v_n at the gait's lateral speeds;
* water with a current of 0.05 m/s across the path (world +y), the coefficients of
  a small swimming snake (Kelasidi et al. 2014: elliptic links a = 0.03 m,
  b = 0.05 m, rho = 1000 kg/m^3, C_f = 0.03, C_d = 2, C_m = 1; as they do, the linear
  and quadratic drag take the same numbers). Quadratic drag, added mass and the
  fluid torques enter the controller's partial linearisation (its alpha, zeta,
  beta, f), so the model's mass matrix is not the dry robot's.

Two more water runs separate the effects: the exact model without current, and a
controller that assumes viscous ground with the water's linear drag (no quadratic
drag, added mass, fluid torque or current in its model).

Each run lasts T_FINAL; "ultimate" outcomes are measured over its second half
(the head angle and joints), or its last 20 % (the cross-track error). Writes
into --out: model_error_runs.csv (one full row per run, run_experiments' table),
model_error.csv (the outcomes against the model error), model_error.png (final and
ultimate cross-track error, ultimate head-angle and joint error, forward speed
against the scale, one column of panels per environment) and path_<environment>.png
(the CM path of the exact-model run, and of the extremes of the mass error).
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

from snake_control.experiments import (
    EXECUTORS,
    RunSpec,
    rows_of,
    run_experiments,
    trajectory_for,
)
from snake_pin import SnakePinError

DESIGN = "paper"
SCALES = (0.5, 0.75, 1.0, 1.25, 1.5)  # [-] the model's parameter over the plant's
QUICK_SCALES = (0.5, 1.0, 1.5)  # [-] two wrong models and the exact one
T_FINAL = 120.0  # [s] duration of each run
QUICK_T_FINAL = 20.0  # [s]
MAX_RHS = 5_000_000  # budget of right-hand-side evaluations per run

#: The model-error parameters (the configuration's dotted keys) and what they scale.
PARAMETERS = {
    "model.c_t_scale": "tangential friction (c_t; mu_t)",
    "model.c_n_scale": "normal friction (c_n; mu_n)",
    "model.mass_scale": "link masses and inertias",
}

WATER = {  # a small swimming snake (Kelasidi et al. 2014), coefficients per link
    "environment.kind": "water",
    "environment.c_t": 0.26,  # [N s/m] linear drag along the link
    "environment.c_n": 8.4,  # [N s/m] linear drag normal to it
    "environment.c_t2": 0.26,  # [N s^2/m^2] quadratic drag along the link
    "environment.c_n2": 8.4,  # [N s^2/m^2] quadratic drag normal to it
    "environment.mu_n_added": 0.40,  # [kg] added mass along the normal (rho pi C_m a^2 2l)
    "environment.lambda_1": 2.3e-7,  # [kg m^2] added moment of inertia
    "environment.lambda_2": 4.3e-4,  # [N m s] linear fluid torque damping
    "environment.lambda_3": 2.3e-5,  # [N m s^2] quadratic fluid torque damping
}
CURRENT = (0.0, 0.05)  # [m/s] world frame: across the path (the x-axis)

#: The plant's environment of each study, by dotted key.
ENVIRONMENTS = {
    "viscous": {"environment.kind": "viscous"},  # the design's c_t = 1, c_n = 10 N s/m
    "coulomb": {
        "environment.kind": "coulomb",
        "environment.mu_t": 0.08,
        "environment.mu_n": 0.5,
        "environment.eps": 1e-3,
    },
    "water": {**WATER, "environment.current_x": CURRENT[0], "environment.current_y": CURRENT[1]},
}
#: Extra exact-scale runs in water: no current; a controller that assumes viscous ground.
EXTRAS = {
    "water": {
        "no current": {**WATER},
        "viscous model": {**ENVIRONMENTS["water"], "model.environment": "viscous"},
    }
}
#: Outcomes plotted (column, label, log scale).
OUTCOMES = (
    ("final_cross_track_error_m", "final cross-track error y(T) [m]", False),
    ("ultimate_cross_track_error_m", "ultimate |y| (last 20 %) [m]", False),
    ("max_head_error_after_settle_rad", "ultimate |head-angle error| [rad]", True),
    ("max_joint_error_after_settle_rad", "ultimate max |joint error| [rad]", True),
    ("mean_forward_speed_after_settle_m_per_s", "forward speed (2nd half) [m/s]", False),
)


def specs_of(environments, scales, t_final: float) -> list[tuple[dict, RunSpec]]:
    """(labels, spec) of every run: each environment x parameter x scale, then the extras.

    The exact model (scale 1) appears once per environment (parameter "exact").
    """
    base = RunSpec(design=DESIGN, t_final=t_final, settle_time=t_final / 2, max_rhs=MAX_RHS)
    out = []
    for env in environments:
        plant = RunSpec.from_dict(ENVIRONMENTS[env], base)
        out.append(({"env": env, "parameter": "exact", "scale": 1.0}, plant))
        for name in PARAMETERS:
            for s in scales:
                if s != 1.0:
                    out.append(
                        (
                            {"env": env, "parameter": name, "scale": s},
                            RunSpec.from_dict({name: s}, plant),
                        )
                    )
        for label, extra in EXTRAS.get(env, {}).items():
            labels = {"env": env, "parameter": label, "scale": 1.0}
            out.append((labels, RunSpec.from_dict(extra, base)))
    return out


def records_of(labelled, rows) -> list[dict]:
    """The study's table: environment, parameter, scale, status and the outcomes."""
    by_id = {r["run_id"]: r for r in rows}
    out = []
    for labels, spec in labelled:
        r = by_id[spec.run_id]
        out.append(
            {
                **labels,
                "status": r["status"],
                **{col: r[col] for col, _, _ in OUTCOMES},
                "run_id": spec.run_id,
            }
        )
    return out


def write_csv(records: list[dict], path: Path) -> Path:
    """Write dict records with the csv module (None as empty)."""
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(records[0]))
        w.writeheader()
        for r in records:
            w.writerow({k: "" if v is None else v for k, v in r.items()})
    return path


def _series(records, env, parameter):
    """The records of one parameter's scan, the exact run included, sorted by scale."""
    pts = [r for r in records if r["env"] == env and r["parameter"] in (parameter, "exact")]
    return sorted(pts, key=lambda r: r["scale"])


def plot(records, environments, path: Path, t_final: float) -> Path:
    """Each outcome against the scale: a row per outcome, a column per environment."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        len(OUTCOMES),
        len(environments),
        figsize=(4.0 * len(environments), 2.3 * len(OUTCOMES)),
        sharex=True,
        sharey="row",
        squeeze=False,
        constrained_layout=True,
    )
    markers = {"no current": "s", "viscous model": "D"}
    for j, env in enumerate(environments):
        for i, (col, label, log) in enumerate(OUTCOMES):
            ax = axes[i][j]
            for c, (name, what) in enumerate(PARAMETERS.items()):
                pts = _series(records, env, name)
                ok = [r for r in pts if r[col] is not None]
                ys = [abs(r[col]) if log else r[col] for r in ok]
                ax.plot([r["scale"] for r in ok], ys, "o-", color=f"C{c}", ms=4, label=what)
                for r in pts:
                    if r["status"] != "ok":
                        ax.plot(r["scale"], 0.0 if not log else 1e-9, "x", color=f"C{c}", ms=9)
            for k, (extra, m) in enumerate(markers.items()):
                for r in records:
                    if r["env"] == env and r["parameter"] == extra and r[col] is not None:
                        y = abs(r[col]) if log else r[col]
                        ax.plot(1.0, y, m, mfc="none", color=f"C{3 + k}", ms=8, label=extra)
            if log:
                ax.set_yscale("log")
            ax.grid(True, alpha=0.3)
            if j == 0:
                ax.set_ylabel(label, fontsize=8)
            if i == 0:
                ax.set_title(_title(env), fontsize=9)
            if i == len(OUTCOMES) - 1:
                ax.set_xlabel("model / plant")
            if i == 0:
                ax.legend(fontsize=6)
    fig.suptitle(f"The paper's controller with a wrong model ({t_final:g} s runs; x: run failed)")
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _title(env: str) -> str:
    if env == "viscous":
        return "viscous ground, c_t = 1, c_n = 10 N s/m"
    if env == "coulomb":
        e = ENVIRONMENTS[env]
        return f"Coulomb ground, mu_t = {e['mu_t']:g}, mu_n = {e['mu_n']:g}"
    return f"water, current ({CURRENT[0]:g}, {CURRENT[1]:g}) m/s"


def plot_path(env: str, trajectories: dict, path: Path) -> Path:
    """The CM path of the given runs (label -> trajectory) in one small figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 2.8), constrained_layout=True)
    for k, (label, traj) in enumerate(trajectories.items()):
        style = ("-", "--", ":", "-.", (0, (5, 1)))[k % 5]
        ax.plot(traj.p[:, 0], traj.p[:, 1], color=f"C{k}", ls=style, lw=2.0 - 0.3 * k, label=label)
    ax.axhline(0.0, color="0.3", lw=0.8, ls="--", label="path (x-axis)")
    if env == "water":
        ax.annotate(
            "", xy=(0.55, 0.5), xytext=(0.55, 0.1), xycoords="axes fraction",
            arrowprops={"arrowstyle": "->", "color": "0.4"},
        )  # fmt: skip
        ax.text(0.57, 0.25, f"current {CURRENT[1]:g} m/s", transform=ax.transAxes, fontsize=7)
    ax.set_xlabel("p_x [m]")
    ax.set_ylabel("p_y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(f"CM path of the paper robot: {_title(env)}", fontsize=9)
    fig.savefig(path, dpi=90)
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
        default=Path("results/study_model_error"),
        help="output directory (default: results/study_model_error)",
    )
    parser.add_argument(
        "--workers", type=int, default=1, help="worker processes (default 1: run sequentially)"
    )
    parser.add_argument(
        "--executor",
        choices=EXECUTORS,
        default=None,
        help="run_experiments' executor (default: sequential for 1 worker, else processes; "
        "dask starts a local cluster of --workers workers)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"scales {', '.join(f'{s:g}' for s in QUICK_SCALES)}, {QUICK_T_FINAL:g} s runs",
    )
    parser.add_argument(
        "--t-final",
        type=float,
        default=None,
        help=f"duration of each run [s] (default {T_FINAL:g})",
    )
    parser.add_argument(
        "--environments",
        default=",".join(ENVIRONMENTS),
        help=f"comma-separated subset of {', '.join(ENVIRONMENTS)} (default: all)",
    )
    parser.add_argument("--no-resume", action="store_true", help="rerun finished runs too")
    parser.add_argument("--no-paths", action="store_true", help="skip the CM path figures")
    args = parser.parse_args(argv)
    environments = [e.strip() for e in args.environments.split(",") if e.strip()]
    unknown = [e for e in environments if e not in ENVIRONMENTS]
    if unknown or not environments:
        parser.error(f"--environments: unknown {unknown}; choose from {', '.join(ENVIRONMENTS)}")
    if args.workers < 1:
        parser.error("--workers must be >= 1")
    scales = QUICK_SCALES if args.quick else SCALES
    t_final = args.t_final or (QUICK_T_FINAL if args.quick else T_FINAL)
    if not t_final > 0:
        parser.error("--t-final must be > 0")
    executor = args.executor or ("sequential" if args.workers == 1 else "processes")
    args.out.mkdir(parents=True, exist_ok=True)
    labelled = specs_of(environments, scales, t_final)
    start = time.perf_counter()
    try:
        table = run_experiments(
            [spec for _, spec in labelled],
            executor=executor,
            n_workers=args.workers,
            out=args.out / "model_error_runs.csv",
            resume=not args.no_resume,
        )
    except SnakePinError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - start
    rows = rows_of(table)
    records = records_of(labelled, rows)
    csv_path = write_csv(records, args.out / "model_error.csv")
    png = plot(records, environments, args.out / "model_error.png", t_final)
    figures = [png]
    if not args.no_paths:
        for env in environments:
            runs = {}
            for labels, spec in labelled:
                if labels["env"] != env:
                    continue
                if labels["parameter"] == "exact":
                    runs["exact model"] = spec
                elif labels["parameter"] == "model.mass_scale" and labels["scale"] in (
                    min(scales),
                    max(scales),
                ):
                    runs[f"model mass x {labels['scale']:g}"] = spec
                elif labels["parameter"] in ("no current", "viscous model"):
                    runs[labels["parameter"]] = spec
            trajs = {}
            for label, spec in runs.items():
                try:
                    trajs[label] = trajectory_for(spec)
                except SnakePinError as exc:
                    print(f"{env}, {label}: no path ({exc})", file=sys.stderr)
            if trajs:
                figures.append(plot_path(env, trajs, args.out / f"path_{env}.png"))
    runs = "1 run" if len(table) == 1 else f"{len(table)} runs"
    print(f"{runs} ({table.attrs['n_run']} new) of {t_final:g} s in {wall:.1f} s")
    head = f"{'environment':>11} {'parameter':>16} {'scale':>5} {'y(T) [m]':>9} {'ult |y|':>8} "
    print(head + f"{'head [rad]':>10} {'joint [rad]':>11} {'speed':>7}  status")
    widths = {
        "final_cross_track_error_m": "9.3f",
        "ultimate_cross_track_error_m": "8.3f",
        "max_head_error_after_settle_rad": "10.2e",
        "max_joint_error_after_settle_rad": "11.2e",
        "mean_forward_speed_after_settle_m_per_s": "7.4f",
    }
    for r in records:
        cells = [
            f"{'-':>{fmt.split('.')[0]}}" if r[col] is None else format(r[col], fmt)
            for col, fmt in widths.items()
        ]
        print(
            f"{r['env']:>11} {r['parameter']:>16} {r['scale']:5g} {' '.join(cells)}  {r['status']}"
        )
    print(
        f"wrote {args.out / 'model_error_runs.csv'}, {csv_path} and {', '.join(map(str, figures))}"
    )
    failed = [r for r in rows if r["status"] != "ok"]
    for r in failed:
        print(f"run {r['run_id']}: {r['error']}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
