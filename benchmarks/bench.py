"""Benchmark of the snake model and the closed loop, in units of one bare ``pin.aba`` call.

Run from the repository root::

    python benchmarks/bench.py                    # full: N = 4 ... 64, reference run, profile
    python benchmarks/bench.py --json bench.json  # also write the numbers as JSON
    python benchmarks/bench.py --quick            # smoke mode: N = 4, a few calls, 2 s run
    python benchmarks/bench.py --integrators      # also the integrator study (minutes)

What is measured (uniform paper links, ``SnakeDesign(n_links=N, link_length=0.14,
link_mass=0.3, link_inertia=0.0016)``, the paper's path-following controller):

* per call, for N = 4, 8, 16, 32, 64: ``snake.forward_dynamics``,
  ``snake.partial_linearization`` and one closed-loop right-hand side (exactly what
  :func:`snake_pin.simulate` integrates: :func:`snake_pin.simulation.closed_loop_rhs`,
  i.e. ``controller.control`` plus the assembly of dy/dt), each in seconds and as a ratio
  to one bare ``pin.aba(model, data, q, v, tau)`` on the same model, timed interleaved
  with it in the same run (see :mod:`benchmarks.timing`);
* the fitted exponent k of cost per evaluation ~ N^k (least squares in log-log);
* what dominates at N = 4 and N = 64 (manual timing of the pieces of one evaluation);
* the paper's reference run (N = 4, 400 s, default solver): wall time, right-hand-side
  evaluations, evaluations per simulated second, wall time in bare-aba equivalents, and
  the largest CM position difference from a tight-tolerance run at the sampled times;
* with ``--integrators``: the same run for several solvers and tolerances.

The machine may be shared: every cost is a ratio measured in the same run, and the
medians over rounds are reported.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for _path in (ROOT, ROOT / "examples"):
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

import snake_pin  # noqa: E402
from benchmarks.timing import interleaved_cost, round_robin_costs, time_block  # noqa: E402
from snake_control import PathFollowingController  # noqa: E402
from snake_pin import Snake, SnakeDesign  # noqa: E402
from snake_pin.dynamics import SCALAR_MAX_LINKS  # noqa: E402
from snake_pin.simulation import (  # noqa: E402
    DEFAULT_ATOL,
    DEFAULT_METHOD,
    DEFAULT_RTOL,
    closed_loop_rhs,
)

N_VALUES = (4, 8, 16, 32, 64)
# the accuracy yardstick: LSODA with its own Jacobian at tight tolerances (it agrees with
# DOP853 at rtol = 1e-12, atol = 1e-14 to 1.1e-9 m over the 400 s run)
TIGHT = {"method": "LSODA", "rtol": 1e-11, "atol": 1e-13, "jac_reuse": None}
# (method, rtol, atol, jac_reuse): jac_reuse None = the solver's own numerical Jacobian
INTEGRATORS = (
    ("LSODA", 1e-8, 1e-9, None),
    ("LSODA", 1e-6, 1e-8, None),
    ("LSODA", 1e-4, 1e-6, None),
    ("LSODA", 1e-8, 1e-9, 2.0),
    ("LSODA", 1e-7, 1e-9, 2.0),
    ("LSODA", 1e-6, 1e-8, 0.0),
    ("LSODA", 1e-6, 1e-8, 0.5),
    ("LSODA", 1e-6, 1e-8, 2.0),
    ("LSODA", 1e-6, 1e-8, 10.0),
    ("LSODA", 1e-5, 1e-8, 2.0),
    ("LSODA", 1e-5, 1e-7, 2.0),
    ("LSODA", 1e-4, 1e-7, 2.0),
    ("LSODA", 1e-4, 1e-6, 2.0),
    ("BDF", 1e-6, 1e-8, None),
    ("BDF", 1e-6, 1e-8, 2.0),
    ("BDF", 1e-5, 1e-7, 2.0),
    ("Radau", 1e-6, 1e-8, None),
    ("Radau", 1e-6, 1e-8, 2.0),
    ("Radau", 1e-5, 1e-7, 2.0),
    ("RK45", 1e-6, 1e-8, None),
    ("RK45", 1e-4, 1e-6, None),
    ("DOP853", 1e-6, 1e-8, None),
)


def make_snake(n_links: int) -> Snake:
    """The benchmark's uniform snake of N paper links."""
    design = SnakeDesign(
        n_links=n_links,
        link_length=0.14,
        link_mass=0.3,
        link_inertia=0.0016,
        name=f"bench{n_links}",
    )
    return Snake.from_design(design)


def sample_state(snake: Snake, controller: PathFollowingController, t: float = 0.7):
    """A state on the gait: q = S(t), qdot = S'(t), a turning head, a moving CM; z."""
    S, dS, _ = controller.gait.evaluate(t, snake.n_joints)
    x = snake.layout.join(S, math.pi / 2 + 0.1, (0.3, 0.9))
    xdot = snake.layout.join(dS, 0.2, (0.05, -0.02))
    return x, xdot, np.array([0.05, 0.01])


class Case:
    """One N: snake, controller, state, the yardstick call and the functions to time."""

    def __init__(self, n_links: int):
        self.n = n_links
        self.snake = snake = make_snake(n_links)
        self.controller = PathFollowingController(n_links)
        self.x, self.xdot, self.z = sample_state(snake, self.controller)
        self.y = np.concatenate([self.x, self.xdot, self.z])
        self.t = 0.7
        q, v = snake.to_pinocchio(self.x, self.xdot)
        tau_v = snake.joint_torques_pin(np.full(snake.n_joints, 0.1))
        model, data = snake.model, snake.model.createData()
        self.aba = lambda: pin.aba(model, data, q, v, tau_v)
        self.tau = np.full(snake.n_joints, 0.1)
        self.rhs = closed_loop_rhs(snake, self.controller)

    def functions(self) -> dict:
        s, x, xdot, tau, rhs, y, t = (
            self.snake,
            self.x,
            self.xdot,
            self.tau,
            self.rhs,
            self.y,
            self.t,
        )
        return {
            "forward_dynamics": lambda: s.forward_dynamics(x, xdot, tau),
            "partial_linearization": lambda: s.partial_linearization(x, xdot),
            "rhs": lambda: rhs(t, y),
        }

    def pieces(self) -> dict:
        """The pieces of one closed-loop evaluation, for the profile."""
        s, x, xdot, z, t = self.snake, self.x, self.xdot, self.z, self.t
        model, data, smap = s.model, s.model.createData(), s.map
        q, c, sn = smap.shape_configuration(x)
        M = pin.crba(model, data, q, pin.Convention.WORLD)
        v = smap.velocity_from_momentum(xdot, M[:2, 2:], c, sn)
        lin = s.factored_linearization(x, xdot)
        vartheta = np.full(s.n_joints, 0.1).tolist() if isinstance(lin.beta, list) else self.tau
        if s._scalar is not None:
            X, V = x.tolist(), xdot.tolist()
            friction = lambda: s._scalar_friction(X, V)  # noqa: E731
        else:
            friction = lambda: s._chain.friction(x, xdot, s._neg_c)  # noqa: E731
        ctrl = self.controller
        return {
            "rhs": lambda: self.rhs(t, self.y),
            "controller.control": lambda: ctrl.control(s, t, x, xdot, z),
            "snake.factored_linearization": lambda: s.factored_linearization(x, xdot),
            "pin.crba": lambda: pin.crba(model, data, q, pin.Convention.WORLD),
            "pin.nonLinearEffects": lambda: pin.nonLinearEffects(model, data, q, v),
            "friction": friction,
            "torques psi(vartheta)": lambda: lin.torques(vartheta),
        }


def per_call(cases, rounds: int, target_s: float) -> list[dict]:
    rows = []
    for case in cases:
        row = {"N": case.n, "path": "scalar" if case.snake._scalar is not None else "numpy"}
        for name, fn in case.functions().items():
            row[name] = interleaved_cost(fn, case.aba, rounds=rounds, target_s=target_s).as_dict()
        row["aba_seconds"] = statistics.median(row[k]["aba_seconds"] for k in case.functions())
        rows.append(row)
    return rows


def profile(case: Case, rounds: int, target_s: float) -> dict:
    """Time the pieces of one evaluation in the same rounds; derive what the controller
    and the glue add (differences of minima over rounds, so small pieces are approximate)."""
    # minima over rounds: the least disturbed estimate of each piece on a shared machine
    _, sec, _, aba = round_robin_costs(case.pieces(), case.aba, rounds=rounds, target_s=target_s)
    parts = {
        "pin.crba": sec["pin.crba"],
        "pin.nonLinearEffects": sec["pin.nonLinearEffects"],
        "friction (closed form)": sec["friction"],
        "rest of factored_linearization (configuration, v, reduction, checks)": sec[
            "snake.factored_linearization"
        ]
        - sec["pin.crba"]
        - sec["pin.nonLinearEffects"]
        - sec["friction"],
        "torques psi(vartheta)": sec["torques psi(vartheta)"],
        "controller law (gait, LOS, heading, compensator, tracking, outputs)": sec[
            "controller.control"
        ]
        - sec["snake.factored_linearization"]
        - sec["torques psi(vartheta)"],
        "simulate glue (slices, dy assembly, finiteness)": sec["rhs"] - sec["controller.control"],
    }
    total = sec["rhs"]
    return {
        "N": case.n,
        "path": "scalar" if case.snake._scalar is not None else "numpy",
        "aba_seconds": aba,
        "rhs_seconds": total,
        "pieces": {
            name: {"seconds": t, "fraction": t / total, "aba_ratio": t / aba}
            for name, t in parts.items()
        },
        "measured_seconds": sec,
    }


def fit_exponent(ns, values) -> float:
    """Slope of log(value) against log(N), least squares."""
    return float(np.polyfit(np.log(ns), np.log(values), 1)[0])


# -- the reference run -------------------------------------------------------------------------


def reference_run(t_final: float, **solver):
    """The paper's Section VI scenario (examples/paper_section6.py) with a given solver."""
    import paper_section6 as ps6

    start = time.perf_counter()
    snake, controller, traj = ps6.run(t_final, progress=False, **solver)
    return traj, time.perf_counter() - start


def aba_seconds_n4() -> float:
    """Median time of one bare pin.aba at N = 4 (blocks of calls, several rounds)."""
    case = Case(4)
    n = max(1, int(0.01 / max(time_block(case.aba, 200), 1e-9)))
    return statistics.median(time_block(case.aba, n) for _ in range(15))


def run_summary(traj, wall: float, aba_s: float, tight) -> dict:
    t_final = float(traj.meta["t_final"])
    n_rhs = int(traj.meta["n_rhs"])
    out = {
        "t_final_s": t_final,
        "solver": traj.meta["solver"],
        "wall_s": wall,
        "integration_wall_s": traj.meta["wall_time"],
        "rhs_evaluations": n_rhs,
        "fresh_jacobians": int(traj.meta.get("n_jac", 0)),
        "evaluations_per_simulated_s": n_rhs / t_final,
        "aba_seconds": aba_s,
        "aba_equivalents": wall / aba_s,
        "integration_aba_equivalents": traj.meta["wall_time"] / aba_s,
    }
    if tight is not None:
        t_ref, p_ref = tight
        if traj.t.shape == t_ref.shape and np.allclose(traj.t, t_ref, rtol=0, atol=1e-9):
            p = traj.x[:, -2:]
            out["max_cm_error_vs_tight_m"] = float(np.max(np.linalg.norm(p - p_ref, axis=1)))
    return out


def tight_reference(t_final: float, cache: Path | None):
    """(t, p) of the tight-tolerance run, from the cache file when it matches."""
    key = {"t_final": t_final, **TIGHT}
    if cache is not None and cache.exists():
        with np.load(cache, allow_pickle=False) as data:
            if json.loads(str(data["key"])) == key:
                return data["t"], data["p"], float(data["wall"]), int(data["n_rhs"])
    traj, wall = reference_run(t_final, **TIGHT)
    t, p = traj.t, traj.x[:, -2:]
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        np.savez(cache, t=t, p=p, key=json.dumps(key), wall=wall, n_rhs=traj.meta["n_rhs"])
    return t, p, wall, int(traj.meta["n_rhs"])


# -- output ----------------------------------------------------------------------------------


def format_table(rows) -> str:
    head = (
        f"{'N':>3} {'path':>6} {'aba [us]':>9} | {'forward_dynamics':>22} | "
        f"{'partial_linearization':>22} | {'closed-loop RHS':>22}"
    )
    sub = f"{'':>3} {'':>6} {'':>9} | " + " | ".join(
        f"{'[us]':>10} {'[aba]':>11}" for _ in range(3)
    )
    lines = [head, sub, "-" * len(head)]
    for r in rows:
        cells = " | ".join(
            f"{r[k]['seconds'] * 1e6:10.2f} {r[k]['aba_ratio']:11.2f}"
            for k in ("forward_dynamics", "partial_linearization", "rhs")
        )
        lines.append(f"{r['N']:>3} {r['path']:>6} {r['aba_seconds'] * 1e6:9.2f} | {cells}")
    return "\n".join(lines)


def format_profile(prof: dict) -> str:
    lines = [
        f"N = {prof['N']} ({prof['path']} path): one RHS = {prof['rhs_seconds'] * 1e6:.1f} us "
        f"= {prof['rhs_seconds'] / prof['aba_seconds']:.2f} aba"
    ]
    for name, p in sorted(prof["pieces"].items(), key=lambda kv: -kv[1]["seconds"]):
        lines.append(
            f"  {name:70s} {p['seconds'] * 1e6:8.2f} us {100 * p['fraction']:5.1f} % "
            f"{p['aba_ratio']:6.2f} aba"
        )
    return "\n".join(lines)


def format_run(run: dict, name: str) -> str:
    solver = run["solver"]
    err = run.get("max_cm_error_vs_tight_m")
    err = "n/a" if err is None else f"{err:.2e} m"
    reuse = solver.get("jac_reuse")
    if solver["method"] not in ("LSODA", "Radau", "BDF"):
        jac = "explicit"
    else:
        jac = "solver's own Jacobian" if reuse is None else f"jac_reuse={reuse:g} s"
    return (
        f"{name}: {solver['method']} rtol={solver['rtol']:g} atol={solver['atol']:g} {jac}, "
        f"{run['t_final_s']:g} s simulated: wall {run['wall_s']:.2f} s "
        f"(integration {run['integration_wall_s']:.2f} s), {run['rhs_evaluations']} RHS "
        f"evaluations ({run['evaluations_per_simulated_s']:.0f} per simulated s), "
        f"{run['aba_equivalents']:.3g} aba-equivalents, max CM error vs tight {err}"
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="smoke mode: N = 4, short run")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the results as JSON")
    parser.add_argument("--n", type=int, nargs="+", metavar="N", help="override the N values")
    parser.add_argument("--integrators", action="store_true", help="run the integrator study")
    parser.add_argument("--t-final", type=float, help="duration of the reference run [s]")
    parser.add_argument(
        "--tight-cache", type=Path, metavar="PATH", help="cache file of the tight-tolerance run"
    )
    parser.add_argument("--rounds", type=int, help="timing rounds per function")
    parser.add_argument("--repeat", type=int, help="repeats of the reference run (default 3)")
    args = parser.parse_args(argv)

    quick = args.quick
    ns = tuple(args.n) if args.n else ((4,) if quick else N_VALUES)
    rounds = args.rounds or (3 if quick else 31)
    target_s = 0.002 if quick else 0.005
    t_final = args.t_final or (2.0 if quick else 400.0)
    result: dict = {
        "machine": {
            "python": sys.version.split()[0],
            "platform": platform.platform(),
            "numpy": np.__version__,
            "pinocchio": pin.__version__,
            "snake_pin": snake_pin.__version__,
            "scalar_max_links": SCALAR_MAX_LINKS,
        },
        "quick": quick,
    }

    cases = [Case(n) for n in ns]
    rows = per_call(cases, rounds, target_s)
    result["per_call"] = rows
    print("Cost per call (median over rounds; [aba] = bare pin.aba calls, same run):")
    print(format_table(rows))

    if len(ns) >= 2:
        nn = [r["N"] for r in rows]
        result["scaling"] = {
            "rhs_seconds_exponent": fit_exponent(nn, [r["rhs"]["seconds"] for r in rows]),
            "aba_seconds_exponent": fit_exponent(nn, [r["aba_seconds"] for r in rows]),
            "rhs_aba_ratio_exponent": fit_exponent(nn, [r["rhs"]["aba_ratio"] for r in rows]),
        }
        big = [r for r in rows if r["N"] >= 16]
        if len(big) >= 2:
            result["scaling"]["rhs_seconds_exponent_N_ge_16"] = fit_exponent(
                [r["N"] for r in big], [r["rhs"]["seconds"] for r in big]
            )
        print(
            "\nScaling (least squares in log-log over N = "
            + ", ".join(map(str, nn))
            + "): "
            + ", ".join(f"{k} = {v:.2f}" for k, v in result["scaling"].items())
        )

    profiles = [profile(c, rounds, target_s) for c in cases if c.n in (ns[0], ns[-1])]
    result["profile"] = profiles
    print("\nWhat one closed-loop evaluation spends its time on:")
    for prof in profiles:
        print(format_profile(prof))

    # the reference run, and its accuracy against a tight-tolerance run; repeated, each
    # between two measurements of the yardstick (the smaller one is used)
    cache = args.tight_cache
    t_ref, p_ref, tight_wall, tight_rhs = tight_reference(t_final, cache)
    repeats = []
    for _ in range(args.repeat or (1 if quick else 3)):
        aba_before = aba_seconds_n4()
        traj, wall = reference_run(t_final)
        aba_s = min(aba_before, aba_seconds_n4())
        repeats.append(run_summary(traj, wall, aba_s, (t_ref, p_ref)))
    repeats.sort(key=lambda r: r["aba_equivalents"])
    run = dict(repeats[len(repeats) // 2])  # the median repeat
    run["repeats"] = [
        {k: r[k] for k in ("wall_s", "integration_wall_s", "aba_seconds", "aba_equivalents")}
        for r in repeats
    ]
    run["aba_equivalents_min"] = repeats[0]["aba_equivalents"]
    run["tight"] = {**TIGHT, "wall_s": tight_wall, "rhs_evaluations": tight_rhs}
    result["reference_run"] = run
    print()
    print(format_run(run, f"Reference run (default solver, median of {len(repeats)})"))
    if len(repeats) > 1:
        print(
            "  aba-equivalents of the repeats: "
            + ", ".join(f"{r['aba_equivalents']:.3g}" for r in repeats)
        )

    if args.integrators:
        study = []
        print("\nIntegrator study (same scenario):")
        for method, rtol, atol, reuse in INTEGRATORS:
            solver = {"method": method, "rtol": rtol, "atol": atol, "jac_reuse": reuse}
            aba_before = aba_seconds_n4()
            try:
                traj, wall = reference_run(t_final, **solver)
            except snake_pin.SnakePinError as exc:
                study.append({"solver": solver, "error": str(exc)})
                print(f"  {method} rtol={rtol:g} atol={atol:g} jac_reuse={reuse}: failed: {exc}")
                continue
            entry = run_summary(traj, wall, min(aba_before, aba_seconds_n4()), (t_ref, p_ref))
            study.append(entry)
            print("  " + format_run(entry, "run"))
        result["integrators"] = study
    result["defaults"] = {"method": DEFAULT_METHOD, "rtol": DEFAULT_RTOL, "atol": DEFAULT_ATOL}

    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
