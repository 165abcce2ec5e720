"""The averaged forward speed (snake_control.averaging) against the full model.

Every "simulated" speed here is a run of ``snake_pin.simulate`` on the full model (the
snake's Pinocchio dynamics and its ground) from the straight snake at the origin, heading
+x. The joints are driven by one of:

* ``exact``: the gait's joint tracking through the exact partial linearisation (14), (24)
  (``GaitController``, k_p = k_d = 5), started ON the reference (q, q' of the gait at
  t = 0): the joints then follow the gait exactly, as the averaged model assumes;
* ``tracking``: the same controller started from the straight snake at rest: the joint
  errors decay by (25) before the mean is taken;
* ``pd``: a plain PD servo tau = K_P (q_ref - q) + K_D (q_ref' - q') with no model: the
  joints lag and lose amplitude as omega grows (joint dynamics in the loop).

The speed is the mean CM velocity along the mean head angle over MEAN_PERIODS periods
after a settling time. Studies, written to --out:

1. ``error_table.csv``: predicted and simulated speed and the relative error at
   alpha = 5, 10, 20, 30, 45 deg for the paper robot, uniform10 and tapered6;
2. ``omega_table.csv``: speed / omega over omega for the three joint drives (is V ~ omega?);
3. ``delta_sweep.csv`` and ``delta_sweep.png``: predicted against simulated speed over
   delta for N = 4, 10, 20 (the paper's links), and the maximising delta of each;
4. ``limits_table.csv``: where the prediction fails (small c_n / c_t, few links);

and ``averaged_speed.md``, all the tables in markdown.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

from snake_control.averaging import averaged_motion, optimal_delta, predicted_speed
from snake_control.gaits import LateralUndulation
from snake_control.gym_policies import GaitController
from snake_control.joint_tracking import JointTracking
from snake_pin import Controller, ControlOutput, Snake, SnakeDesign, simulate
from snake_pin.designs import get_design

OMEGA = math.pi  # [rad/s] gait frequency of the tables
DELTA_DEG = 60.0  # [deg] phase shift of the error table
ALPHAS_DEG = (5.0, 10.0, 20.0, 30.0, 45.0)  # [deg] amplitudes of the error table
TABLE_DESIGNS = ("paper", "uniform10", "tapered6")
OMEGAS = (0.25 * math.pi, 0.5 * math.pi, math.pi, 2.0 * math.pi, 4.0 * math.pi)  # [rad/s]
OMEGA_ALPHA_DEG = 10.0  # [deg] amplitude of the omega study
SWEEP_LINKS = (4, 10, 20)  # N of the delta sweep (the paper's links)
#: [deg] finer at small delta, where the maximum of N = 10, 20 lies (about 240 deg / N)
SWEEP_DELTAS_DEG = (
    3,
    6,
    9,
    12,
    15,
    18,
    21,
    25,
    30,
    40,
    50,
    60,
    70,
    80,
    90,
    105,
    120,
    135,
    150,
    165,
)
SWEEP_ALPHAS_DEG = (10.0, 30.0)  # [deg]
LIMIT_RATIOS = (10.0, 3.0, 1.5)  # c_n / c_t of the limits table (c_t = 1 N s/m)
LIMIT_LINKS = (3, 4, 10, 20)  # N of the limits table
LIMIT_ALPHAS_DEG = (10.0, 30.0)  # [deg]
ALPHA_HOLDS = 0.10  # V ~ alpha^2 "holds" while |sim / pred - 1| < this
K_P_SERVO = 0.5  # [N m/rad] PD servo stiffness
K_D_SERVO = 0.05  # [N m s/rad] PD servo damping
SETTLE_TIME = 8.0  # [s] at least this long, and 2 periods, before the mean
MEAN_PERIODS = 2  # whole periods averaged
SAMPLES_PER_PERIOD = 40
RTOL, ATOL = 1e-9, 1e-11  # solver tolerances
QUICK_ALPHAS_DEG = (5.0, 20.0)
QUICK_DELTAS_DEG = (12, 30, 60, 120)


class PDServo(Controller):
    """Independent joint PD servos on the gait's reference, no model: the joint dynamics
    (the links' inertia and friction against K_P, K_D) are in the loop."""

    def __init__(self, n_links: int, gait: LateralUndulation, k_p: float, k_d: float):
        self.n_links, self.gait, self.k_p, self.k_d = n_links, gait, k_p, k_d

    def control(self, t, x, xdot, z) -> ControlOutput:
        nj = self.n_links - 1
        ref, dref, _ = self.gait.evaluate(t, nj)
        tau = self.k_p * (ref - x[:nj]) + self.k_d * (dref - xdot[:nj])
        return ControlOutput(tau, np.zeros(0))


def design_of(name: str | int) -> SnakeDesign:
    """A shipped design by name, or N links of the paper's (an int)."""
    if isinstance(name, str):
        return get_design(name)
    return get_design("paper").replace(n_links=int(name), name=f"paper_links_{name}")


def simulated_speed(design: SnakeDesign, gait: LateralUndulation, drive: str = "exact") -> float:
    """Mean CM speed [m/s] along the mean head angle, after settling, of a full run."""
    snake = Snake.from_design(design)
    lay, nj = snake.layout, snake.n_joints
    period = 2.0 * math.pi / abs(gait.omega)
    settle = period * max(2, math.ceil(SETTLE_TIME / period))
    t_end = settle + MEAN_PERIODS * period
    if drive == "pd":
        ctl: Controller = PDServo(snake.n_links, gait, K_P_SERVO, K_D_SERVO)
    else:
        ctl = GaitController(snake, gait.alpha, gait.omega, 0.0, 0.0, gait.delta,
                             JointTracking(), math.inf)  # fmt: skip
    x0, xdot0 = snake.straight_state(), np.zeros(lay.size)
    if drive == "exact":  # start on the reference: the joints follow the gait exactly
        q, dq, _ = gait.evaluate(0.0, nj)
        x0, xdot0 = lay.join(q, 0.0, (0.0, 0.0)), lay.join(dq, 0.0, (0.0, 0.0))
    dt = period / SAMPLES_PER_PERIOD
    traj = simulate(snake, ctl, x0, xdot0, t_end, dt_sample=dt, rtol=RTOL, atol=ATOL,
                    record_signals=False, max_rhs=5_000_000)  # fmt: skip
    i0 = int(round(settle / dt))
    i1 = i0 + MEAN_PERIODS * SAMPLES_PER_PERIOD
    dp = traj.p[i1] - traj.p[i0]
    heading = float(np.mean(traj.theta_n[i0:i1]))
    return float(dp @ (math.cos(heading), math.sin(heading)) / (traj.t[i1] - traj.t[i0]))


def gait(alpha_deg: float, omega: float, delta_deg: float) -> LateralUndulation:
    return LateralUndulation(math.radians(alpha_deg), omega, math.radians(delta_deg))


def error_table(alphas) -> list[dict]:
    """Predicted and simulated speeds at each alpha for the three designs."""
    rows = []
    for name in TABLE_DESIGNS:
        design = design_of(name)
        for a in alphas:
            g = gait(a, OMEGA, DELTA_DEG)
            motion, sim = averaged_motion(design, None, g), simulated_speed(design, g)
            pred = motion.forward_speed
            rows.append({"design": name, "n_links": design.n_links, "alpha_deg": a,
                         "link_angle_amplitude_deg": math.degrees(motion.link_angle_amplitude),
                         "predicted_m_per_s": pred, "simulated_m_per_s": sim,
                         "relative_error": sim / pred - 1.0})  # fmt: skip
    return rows


def omega_table(omegas) -> list[dict]:
    """Speed / omega for the three joint drives on the paper robot."""
    design, rows = design_of("paper"), []
    for w in omegas:
        g = gait(OMEGA_ALPHA_DEG, w, DELTA_DEG)
        row = {"omega_rad_per_s": w, "predicted_per_omega_m": predicted_speed(design, None, g) / w}
        for drive in ("exact", "tracking", "pd"):
            row[f"{drive}_per_omega_m"] = simulated_speed(design, g, drive) / w
        rows.append(row)
    return rows


def delta_sweep(deltas) -> tuple[list[dict], list[dict]]:
    """Predicted and simulated speeds over delta for each N, and the maximising deltas."""
    rows, best = [], []
    for n in SWEEP_LINKS:
        design = design_of(n)
        for a in SWEEP_ALPHAS_DEG:
            for d in deltas:
                g = gait(a, OMEGA, d)
                motion = averaged_motion(design, None, g)
                rows.append({"n_links": n, "alpha_deg": a, "delta_deg": d,
                             "link_angle_amplitude_deg": math.degrees(
                                 motion.link_angle_amplitude),
                             "predicted_m_per_s": motion.forward_speed,
                             "simulated_m_per_s": simulated_speed(design, g)})  # fmt: skip
        entry = {"n_links": n, "predicted_best_delta_deg": math.degrees(
            optimal_delta(design, None, OMEGA))}  # fmt: skip
        for a in SWEEP_ALPHAS_DEG:
            pts = [(r["delta_deg"], r["simulated_m_per_s"]) for r in rows
                   if r["n_links"] == n and r["alpha_deg"] == a]  # fmt: skip
            entry[f"simulated_best_delta_deg_alpha_{a:g}"] = parabola_peak(pts)
        best.append(entry)
    return rows, best


def parabola_peak(points) -> float:
    """Abscissa of the largest ordinate, refined by the parabola through its neighbours."""
    xs, ys = np.array(points, dtype=float).T
    k = int(np.argmax(ys))
    if k == 0 or k == len(xs) - 1:
        return float(xs[k])
    c = np.polyfit(xs[k - 1 : k + 2], ys[k - 1 : k + 2], 2)
    return float(-c[1] / (2 * c[0]))


def limits_table() -> list[dict]:
    """Relative error for smaller c_n / c_t (paper robot) and for fewer or more links."""
    rows = []
    cases = [(f"paper, c_n/c_t = {r:g}", design_of("paper").replace(c_n=r)) for r in LIMIT_RATIOS]
    cases += [(f"N = {n} (paper links)", design_of(n)) for n in LIMIT_LINKS]
    for label, design in cases:
        for a in LIMIT_ALPHAS_DEG:
            g = gait(a, OMEGA, DELTA_DEG)
            motion, sim = averaged_motion(design, None, g), simulated_speed(design, g)
            pred = motion.forward_speed
            rows.append({"case": label, "alpha_deg": a,
                         "link_angle_amplitude_deg": math.degrees(motion.link_angle_amplitude),
                         "predicted_m_per_s": pred, "simulated_m_per_s": sim,
                         "relative_error": sim / pred - 1.0})  # fmt: skip
    return rows


def alpha_limits(rows: list[dict]) -> dict[str, float]:
    """Per design, the largest tabled alpha [deg] up to which |error| < ALPHA_HOLDS."""
    out = {}
    for name in TABLE_DESIGNS:
        ok = [r["alpha_deg"] for r in rows if r["design"] == name]
        bad = [r["alpha_deg"] for r in rows if r["design"] == name
               and abs(r["relative_error"]) >= ALPHA_HOLDS]  # fmt: skip
        out[name] = max(a for a in ok if not bad or a < min(bad)) if ok else math.nan
    return out


def write_csv(rows: list[dict], path: Path) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def markdown(rows: list[dict], title: str) -> str:
    def cell(v) -> str:
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    keys = list(rows[0])
    lines = [f"### {title}", "", "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(cell(r[k]) for k in keys) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def plot_sweep(rows: list[dict], best: list[dict], path: Path) -> None:
    """V / alpha^2 over delta, one panel per N: the prediction is one curve for every alpha
    (V = alpha^2 f(delta) at second order); the full model's points fall away from it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(SWEEP_LINKS), figsize=(4.6 * len(SWEEP_LINKS), 3.8),
                             constrained_layout=True)  # fmt: skip
    dense = np.linspace(1.0, 170.0, 170)
    for ax, n, b in zip(axes, SWEEP_LINKS, best, strict=True):
        design = design_of(n)
        pred = [predicted_speed(design, None, gait(1.0, OMEGA, d)) / math.radians(1.0) ** 2
                for d in dense]  # fmt: skip
        ax.plot(dense, pred, "k-", label="predicted (any alpha)")
        for c, a in enumerate(SWEEP_ALPHAS_DEG):
            pts = [r for r in rows if int(r["n_links"]) == n and float(r["alpha_deg"]) == a]
            ax.plot([float(r["delta_deg"]) for r in pts],
                    [float(r["simulated_m_per_s"]) / math.radians(a) ** 2 for r in pts], "o",
                    color=f"C{c}", label=f"full model, alpha = {a:g} deg")  # fmt: skip
        ax.axvline(float(b["predicted_best_delta_deg"]), color="0.5", ls="--", lw=0.8)
        ax.set_title(f"N = {n}: predicted best delta "
                     f"{float(b['predicted_best_delta_deg']):.1f} deg")  # fmt: skip
        ax.set_xlabel("delta [deg]")
        ax.set_ylabel("mean forward speed / alpha^2 [m/s/rad^2]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Averaged model against the full model (omega = {OMEGA:.3g} rad/s)")
    fig.savefig(path, dpi=130)
    plt.close(fig)


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def main(argv=None) -> int:
    """Run the studies; returns the exit status."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=Path("results/averaged_speed"),
                        help="output directory (default: results/averaged_speed)")  # fmt: skip
    parser.add_argument("--quick", action="store_true", help="fewer alphas, deltas, omegas")
    parser.add_argument("--replot", action="store_true",
                        help="only redraw delta_sweep.png from the CSV files in --out")  # fmt: skip
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.replot:
        plot_sweep(read_csv(args.out / "delta_sweep.csv"), read_csv(args.out / "best_delta.csv"),
                   args.out / "delta_sweep.png")  # fmt: skip
        return 0
    start = time.perf_counter()
    alphas = QUICK_ALPHAS_DEG if args.quick else ALPHAS_DEG
    deltas = QUICK_DELTAS_DEG if args.quick else SWEEP_DELTAS_DEG
    omegas = OMEGAS[1:4] if args.quick else OMEGAS
    errors = error_table(alphas)
    omega_rows = omega_table(omegas)
    sweep, best = delta_sweep(deltas)
    limits = limits_table()
    holds = [
        {"design": k, "alpha_deg_error_below_10pct": v} for k, v in alpha_limits(errors).items()
    ]
    tables = [(errors, "error_table", f"Error of the prediction (omega = pi rad/s, delta = "
               f"{DELTA_DEG:g} deg)"), (holds, "alpha_squared_holds", "V ~ alpha^2: the "
               "largest tabled alpha with |error| < 10 %"), (omega_rows, "omega_table",
               f"V / omega [m] (paper robot, alpha = {OMEGA_ALPHA_DEG:g} deg)"),
              (best, "best_delta", "The maximising delta [deg] against N"),
              (limits, "limits_table", "Where the prediction fails"),
              (sweep, "delta_sweep", "Speed over delta")]  # fmt: skip
    text = [markdown(rows, title) for rows, _, title in tables]
    for rows, name, _ in tables:
        write_csv(rows, args.out / f"{name}.csv")
    (args.out / "averaged_speed.md").write_text("\n".join(text), encoding="utf-8")
    plot_sweep(sweep, best, args.out / "delta_sweep.png")
    print("\n".join(text[:5]))
    print(f"wrote {args.out} in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
