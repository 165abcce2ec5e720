"""Guidance on any path: LOS and integral LOS in a current, a circle and a way-point course.

Three studies with the paper's gait and gains (alpha = 30 deg, omega = pi rad/s,
delta = 120 deg, k_p = k_d = 5, k_theta_p = k_theta_d = 500):

(a) Straight line (the x-axis) in a current. The plant is the paper robot swimming
    (snake_pin.environments.Water, WATER coefficients) in the current CURRENT = (0, 0.05)
    m/s, across the path; the controller's model is the same robot in still water. LOS
    keeps a steady cross-track offset, e_ss = Delta V_c / u (u the speed along the
    path: the head must point atan(V_c / u) upstream, which LOS asks for only at
    e = Delta V_c / u); integral LOS removes it. Measured for Delta in LOOK_AHEADS and
    sigma in SIGMAS: the offset (mean cross-track error over the last WINDOW seconds),
    the ultimate error (max |e| over that window) and the LOS prediction.
(b) A circle of radius R = CIRCLE_RADIUS m (counter-clockwise), and
(c) a closed square way-point course (COURSE, looped, circle of acceptance
    ACCEPT_RADIUS), both for the paper robot and uniform10 on the ground, LOS with
    Delta = LOOK_AHEAD: the ultimate cross-track error, the time per lap (circle) or per
    leg (course), and at the corners the jump of theta_ref, the peak head-angle error
    and the peak |phi_o| in the SWITCH_WINDOW seconds after each switch.

Writes into --out: guidance.csv (one row per run) and guidance.png (the CM paths over
the desired paths, and |e(t)| in the current). --quick is a smoke run (seconds).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

import snake_pin
from snake_control import PathFollowingController
from snake_control.guidance import IntegralLOS, LOSGuidance
from snake_control.paths import Circle, Line, Waypoints
from snake_pin import Snake
from snake_pin.designs import get_design
from snake_pin.environments import Water

# (a) the current
WATER = {  # a small swimming snake (links of 0.14 m, 0.3 kg): drag and added mass
    "c_t": 0.26,  # [N s/m] linear drag along each link
    "c_n": 8.4,  # [N s/m] linear drag across it
    "c_t2": 0.26,  # [N s^2/m^2] quadratic drag along
    "c_n2": 8.4,  # [N s^2/m^2] quadratic drag across
    "mu_n": 0.4,  # [kg] added mass across the link
    "lambda_2": 4.3e-3,  # [N m s] linear fluid torque damping
}
CURRENT = (0.0, 0.05)  # [m/s] WORLD, across the path (the x-axis)
LOOK_AHEADS = (1.5, 3.0)  # [m] Delta
SIGMAS = (0.05, 0.1, 0.5, 1.0, 2.0)  # [m/s] ILOS integral gain (sigma y_int is in m, y_int in s)
T_CURRENT = 600.0  # [s] duration of the runs in the current
WINDOW = 100.0  # [s] the offset and the ultimate error are measured over the last WINDOW
TOLERANCE = 0.01  # [m] "below 1 cm"

# (b), (c) curved path and way-points, on the ground (the designs' viscous friction)
DESIGNS = ("paper", "uniform10")
LOOK_AHEAD = 1.5  # [m] Delta
CIRCLE_RADIUS = 2.0  # [m]
COURSE = ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0), (0.0, 0.0))  # [m] a 4 m square
ACCEPT_RADIUS = 0.5  # [m]
COURSE_START = (0.0, -0.5)  # [m] the CM at rest, heading along the first leg
T_PATH = 800.0  # [s] duration of the circle and course runs
SETTLE = 200.0  # [s] the ultimate cross-track error on the circle is measured after SETTLE
SWITCH_WINDOW = 20.0  # [s] peaks after a way-point switch are measured over this window
DT_SAMPLE = 0.05  # [s]

QUICK = {  # --quick: tiny runs that exercise every code path (a switch included)
    "LOOK_AHEADS": (1.5,),
    "SIGMAS": (0.1,),
    "T_CURRENT": 8.0,
    "WINDOW": 4.0,
    "DESIGNS": ("paper",),
    "COURSE": ((0.0, 0.0), (0.15, 0.0), (0.15, 0.6)),
    "ACCEPT_RADIUS": 0.1,
    "COURSE_START": (0.0, 0.0),
    "T_PATH": 8.0,
    "SETTLE": 4.0,
    "SWITCH_WINDOW": 2.0,
}

COLUMNS = (
    "study", "design", "environment", "path", "guidance", "look_ahead_m", "sigma_m_per_s",
    "t_final_s", "status", "offset_m", "ultimate_cross_track_m", "predicted_los_offset_m",
    "speed_along_path_m_per_s", "time_below_tolerance_s", "y_int_final_s", "laps",
    "lap_time_s", "legs", "leg_time_mean_s", "leg_time_max_s", "max_theta_ref_jump_rad",
    "peak_head_error_after_switch_rad", "peak_abs_phi_o_after_switch_rad",
    "peak_abs_phi_o_straight_rad", "max_head_error_straight_rad", "rhs_evaluations",
    "wall_time_s",
)  # fmt: skip


def lap_times(t, p, center) -> list[float]:
    """Durations [s] of the completed laps of the CM p (T, 2) [m] around ``center``.

    The polar angle of p about the centre is unwrapped; a lap ends each time it has
    gained another 2 pi since the first crossing of a multiple of 2 pi.
    """
    t = np.asarray(t, dtype=float)
    p = np.asarray(p, dtype=float)
    phi = np.unwrap(np.arctan2(p[:, 1] - center[1], p[:, 0] - center[0]))
    turns = np.floor(phi / (2.0 * math.pi))
    crossings = t[1:][np.diff(turns) > 0]
    return np.diff(crossings).tolist()


def switch_times(t, segment) -> np.ndarray:
    """Times [s] at which the active segment (recorded controller state) changes."""
    segment = np.asarray(segment)
    return np.asarray(t)[1:][np.diff(segment) != 0]


def current_offset(t, e, window: float) -> tuple[float, float]:
    """(mean e, max |e|) over the last ``window`` seconds [m]."""
    late = np.asarray(t) >= t[-1] - window
    return float(np.mean(e[late])), float(np.max(np.abs(e[late])))


def time_below(t, e, tolerance: float) -> float | None:
    """First time [s] after which |e| stays below ``tolerance``; None if it never does."""
    above = np.flatnonzero(np.abs(e) >= tolerance)
    if above.size == 0:
        return float(t[0])
    if above[-1] == len(t) - 1:
        return None
    return float(t[above[-1] + 1])


def _controller(model, path, look_ahead, sigma):
    if sigma is None:
        guidance = LOSGuidance(look_ahead=look_ahead, path=path)
    else:
        guidance = IntegralLOS(look_ahead=look_ahead, integral_gain=sigma, path=path)
    return PathFollowingController(model, guidance=guidance)


def _simulate(plant, controller, p0, theta0, t_final):
    x0 = plant.straight_state(theta_n=theta0, p=p0)
    return snake_pin.simulate(
        plant, controller, x0, np.zeros(plant.layout.size), t_final, dt_sample=DT_SAMPLE
    )


def _row(**kwargs) -> dict:
    row = dict.fromkeys(COLUMNS)
    row.update(kwargs)
    return row


def run_current(look_ahead: float, sigma: float | None, cfg: dict):
    """(row, trajectory) of the paper robot on the x-axis in the current."""
    design = get_design("paper")
    plant = Snake.from_design(design, environment=Water(**WATER, current=CURRENT))
    model = Snake.from_design(design, environment=Water(**WATER, current=(0.0, 0.0)))
    ctrl = _controller(model, Line(), look_ahead, sigma)
    traj = _simulate(plant, ctrl, (0.0, 0.0), 0.0, cfg["T_CURRENT"])
    t, e = traj.t, traj.signals["cross_track_error"]
    offset, ultimate = current_offset(t, e, cfg["WINDOW"])
    late = t >= t[-1] - cfg["WINDOW"]
    u = float((traj.p[late][-1, 0] - traj.p[late][0, 0]) / (t[late][-1] - t[late][0]))
    row = _row(
        study="current",
        design="paper",
        environment=f"water, current ({CURRENT[0]:g}, {CURRENT[1]:g}) m/s",
        path="line:0,0,1,0",
        guidance="los" if sigma is None else "ilos",
        look_ahead_m=look_ahead,
        sigma_m_per_s=sigma,
        offset_m=offset,
        ultimate_cross_track_m=ultimate,
        predicted_los_offset_m=look_ahead * CURRENT[1] / u if sigma is None else None,
        speed_along_path_m_per_s=u,
        time_below_tolerance_s=time_below(t, e, TOLERANCE),
        y_int_final_s=float(traj.z[-1, 2]) if sigma is not None else None,
    )
    return row, traj


def run_circle(design_name: str, cfg: dict):
    """(row, trajectory) of a design on the circle, on the ground."""
    snake = snake_pin.load(design_name)
    path = Circle(center=(0.0, 0.0), radius=CIRCLE_RADIUS)
    ctrl = _controller(snake, path, LOOK_AHEAD, None)
    traj = _simulate(snake, ctrl, (0.0, -CIRCLE_RADIUS - 0.5), 0.0, cfg["T_PATH"])
    t, e = traj.t, traj.signals["cross_track_error"]
    settled = t >= cfg["SETTLE"]
    laps = lap_times(t, traj.p, path.center)
    row = _row(
        study="circle",
        design=design_name,
        environment="ground (viscous)",
        path=f"circle:0,0,{CIRCLE_RADIUS:g}",
        guidance="los",
        look_ahead_m=LOOK_AHEAD,
        offset_m=float(np.mean(e[settled])),
        ultimate_cross_track_m=float(np.max(np.abs(e[settled]))),
        speed_along_path_m_per_s=float(2 * math.pi * CIRCLE_RADIUS / np.mean(laps))
        if laps
        else None,
        time_below_tolerance_s=time_below(t, e, 0.05),
        laps=len(laps),
        lap_time_s=float(np.mean(laps)) if laps else None,
        peak_abs_phi_o_straight_rad=float(np.max(np.abs(traj.z[settled, 0]))),
        max_head_error_straight_rad=float(np.max(np.abs(traj.signals["theta_error"][settled]))),
    )
    return row, traj


def run_course(design_name: str, cfg: dict):
    """(row, trajectory) of a design on the looped way-point course, on the ground."""
    snake = snake_pin.load(design_name)
    path = Waypoints(points=cfg["COURSE"], accept_radius=cfg["ACCEPT_RADIUS"], loop=True)
    ctrl = _controller(snake, path, LOOK_AHEAD, None)
    traj = _simulate(snake, ctrl, cfg["COURSE_START"], 0.0, cfg["T_PATH"])
    t, e = traj.t, traj.signals["cross_track_error"]
    segment = traj.z[:, ctrl.state_names.index("segment")]
    switches = switch_times(t, segment)
    theta_ref = traj.signals["theta_ref"]
    head_error = np.abs(traj.signals["theta_error"])
    phi = np.abs(traj.z[:, 0])
    after = np.zeros(t.shape, dtype=bool)
    jumps = []
    for ts in switches:
        after |= (t >= ts) & (t < ts + cfg["SWITCH_WINDOW"])
        k = int(np.searchsorted(t, ts))
        jumps.append(abs(math.remainder(theta_ref[k] - theta_ref[k - 1], 2 * math.pi)))
    # legs: between consecutive switches; the ultimate error: the second half of each leg
    legs = np.diff(switches).tolist()
    second_half = np.zeros(t.shape, dtype=bool)
    for a, b in zip(switches[:-1], switches[1:], strict=True):
        second_half |= (t >= 0.5 * (a + b)) & (t < b)
    straight = ~after & (t >= (switches[0] if switches.size else t[0]))
    row = _row(
        study="course",
        design=design_name,
        environment="ground (viscous)",
        path="waypoints:" + ";".join(f"{x:g},{y:g}" for x, y in cfg["COURSE"]) + " (loop)",
        guidance="los",
        look_ahead_m=LOOK_AHEAD,
        ultimate_cross_track_m=float(np.max(np.abs(e[second_half]))) if second_half.any() else None,
        legs=len(legs),
        leg_time_mean_s=float(np.mean(legs)) if legs else None,
        leg_time_max_s=float(np.max(legs)) if legs else None,
        max_theta_ref_jump_rad=max(jumps) if jumps else None,
        peak_head_error_after_switch_rad=float(head_error[after].max()) if after.any() else None,
        peak_abs_phi_o_after_switch_rad=float(phi[after].max()) if after.any() else None,
        peak_abs_phi_o_straight_rad=float(phi[straight].max()) if straight.any() else None,
        max_head_error_straight_rad=float(head_error[straight].max()) if straight.any() else None,
    )
    row["switch_times"] = switches.tolist()
    return row, traj


def run_all(cfg: dict, progress=print) -> tuple[list[dict], dict]:
    """Every run of the study: (rows, {key: trajectory})."""
    cases = [("current", (d, None)) for d in cfg["LOOK_AHEADS"]]
    cases += [("current", (d, s)) for d in cfg["LOOK_AHEADS"] for s in cfg["SIGMAS"]]
    cases += [("circle", (name,)) for name in cfg["DESIGNS"]]
    cases += [("course", (name,)) for name in cfg["DESIGNS"]]
    runners = {"current": run_current, "circle": run_circle, "course": run_course}
    rows, trajs = [], {}
    for study, params in cases:
        start = time.perf_counter()
        try:
            row, traj = runners[study](*params, cfg)
            row["status"] = "ok"
            trajs[(study, *params)] = traj
        except snake_pin.SnakePinError as exc:
            row = _row(study=study, status=f"error: {exc}")
            traj = None
        row["t_final_s"] = float(traj.t[-1]) if traj is not None else None
        row["rhs_evaluations"] = traj.meta.n_rhs if traj is not None else None
        row["wall_time_s"] = time.perf_counter() - start
        rows.append(row)
        progress(f"{study} {params}: {row['status']} ({row['wall_time_s']:.1f} s)")
    return rows, trajs


def write_csv(rows: list[dict], path: Path) -> Path:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if row.get(k) is None else row[k] for k in COLUMNS})
    return path


def plot(trajs: dict, cfg: dict, path: Path) -> Path:
    """guidance.png: CM paths over the desired paths, and |e(t)| in the current."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from snake_control.figures import desired_path_xy

    fig, ax = plt.subplots(2, 2, figsize=(12, 9))
    a = ax[0, 0]
    for (study, *params), traj in trajs.items():
        if study != "current":
            continue
        d, s = params
        if s is not None and s not in (0.1, 1.0) and len(cfg["SIGMAS"]) > 1:
            continue
        label = (
            f"LOS, $\\Delta$ = {d:g} m"
            if s is None
            else f"ILOS, $\\Delta$ = {d:g}, $\\sigma$ = {s:g}"
        )
        a.plot(traj.p[:, 0], traj.p[:, 1], lw=1.0, label=label)
        ax[0, 1].semilogy(traj.t, np.abs(traj.signals["cross_track_error"]) + 1e-6, lw=0.8,
                          label=label)  # fmt: skip
    a.axhline(0.0, color="k", ls="--", lw=1.0, label="desired path")
    a.set_title(
        f"(a) x-axis in a current ({CURRENT[0]:g}, {CURRENT[1]:g}) m/s, paper robot swimming"
    )
    a.set_xlabel("$p_x$ [m]")
    a.set_ylabel("$p_y$ [m]")
    a.legend(fontsize=7)
    b = ax[0, 1]
    b.axhline(TOLERANCE, color="k", ls=":", lw=1.0)
    b.set_title("(a) |cross-track error| in the current")
    b.set_xlabel("time [s]")
    b.set_ylabel("|e| [m]")
    b.legend(fontsize=7)
    for panel, study, title in ((ax[1, 0], "circle", f"(b) circle R = {CIRCLE_RADIUS:g} m"),
                                (ax[1, 1], "course", "(c) way-point course (looped)")):  # fmt: skip
        drawn = False
        for (s, *params), traj in trajs.items():
            if s != study:
                continue
            if not drawn:
                xy = desired_path_xy(traj)
                panel.plot(xy[:, 0], xy[:, 1], "k--", lw=1.0, label="desired path")
                drawn = True
            panel.plot(traj.p[:, 0], traj.p[:, 1], lw=1.0, label=f"CM, {params[0]}")
            panel.plot(traj.p[0, 0], traj.p[0, 1], "o", ms=4, color=panel.lines[-1].get_color())
        panel.set_title(f"{title}, LOS $\\Delta$ = {LOOK_AHEAD:g} m, on the ground")
        panel.set_aspect("equal", adjustable="datalim")
        panel.set_xlabel("$p_x$ [m]")
        panel.set_ylabel("$p_y$ [m]")
        panel.legend(fontsize=7, loc="upper right")
    for a in ax.flat:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def config(quick: bool) -> dict:
    """The study's constants, or their --quick versions."""
    cfg = {name: globals()[name] for name in QUICK}
    if quick:
        cfg.update(QUICK)
    return cfg


def summary_lines(rows: list[dict]) -> list[str]:
    def f(v, spec=".3g"):
        return "-" if v is None else format(v, spec)

    out = []
    for r in rows:
        if r["status"] != "ok":
            out.append(f"{r['study']}: {r['status']}")
        elif r["study"] == "current":
            out.append(
                f"current  {r['guidance']:4s} Delta={r['look_ahead_m']:g} sigma="
                f"{f(r['sigma_m_per_s'])}: offset {f(r['offset_m'])} m, max|e| "
                f"{f(r['ultimate_cross_track_m'])} m (Delta V_c / u = "
                f"{f(r['predicted_los_offset_m'])} m), below 1 cm from "
                f"{f(r['time_below_tolerance_s'])} s"
            )
        elif r["study"] == "circle":
            out.append(
                f"circle   {r['design']}: max|e| {f(r['ultimate_cross_track_m'])} m, mean e "
                f"{f(r['offset_m'])} m, {r['laps']} laps of {f(r['lap_time_s'])} s"
            )
        else:
            out.append(
                f"course   {r['design']}: max|e| {f(r['ultimate_cross_track_m'])} m, {r['legs']} "
                f"legs of {f(r['leg_time_mean_s'])} s (max {f(r['leg_time_max_s'])}), theta_ref "
                f"jumps {f(r['max_theta_ref_jump_rad'])} rad, after switches peak head error "
                f"{f(r['peak_head_error_after_switch_rad'])} rad and |phi_o| "
                f"{f(r['peak_abs_phi_o_after_switch_rad'])} rad (straight: "
                f"{f(r['max_head_error_straight_rad'])}, {f(r['peak_abs_phi_o_straight_rad'])})"
            )
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", default="results/study_guidance", help="output folder")
    parser.add_argument("--quick", action="store_true", help="tiny runs (a smoke test)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = config(args.quick)
    rows, trajs = run_all(cfg, progress=lambda m: print(m, file=sys.stderr, flush=True))
    csv_path = write_csv(rows, out / "guidance.csv")
    png = plot(trajs, cfg, out / "guidance.png")
    print("\n".join(summary_lines(rows)))
    print(f"wrote {csv_path} and {png}")
    return 0 if all(r["status"] == "ok" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
