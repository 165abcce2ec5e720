"""Benchmark of the compiled core and the closed loop, in units of one bare ``pin.aba`` call.

Run from the repository root::

    python benchmarks/bench.py                    # full: N = 4 ... 64, reference run, profile
    python benchmarks/bench.py --json bench.json  # also write every number as JSON
    python benchmarks/bench.py --sweep 1000       # also the 1,000-run sweep on 2 workers
    python benchmarks/bench.py --quick            # smoke mode (the test suite runs it)
    python benchmarks/bench.py --integrators      # also the integrator study (minutes)

What is measured (uniform paper links, ``SnakeDesign(n_links=N, link_length=0.14,
link_mass=0.3, link_inertia=0.0016)``, the paper's controller built on the plant itself,
``snake_control.scenario.paper_controller(snake)``), against the issue's targets:

* per call, for N = 4, 8, 16, 32, 64: ``Snake.forward_dynamics``, ``Snake.dynamics_terms``
  and one closed-loop right-hand side (:func:`snake_pin.simulation.closed_loop_rhs`,
  exactly what :func:`snake_pin.simulate` integrates), each in seconds and as a ratio to one
  bare ``pin.aba(model, data, q, v, tau)`` on the same model, timed interleaved with it in
  the same run (:mod:`benchmarks.timing`). Every timed call alternates between two states,
  so the Snake's memo of the last state never answers a call from the previous one (in the
  RHS the controller's evaluation misses it and the plant's forward dynamics, on the same
  Snake, hits it, as in ``simulate``). Also the RHS with the controller on a *separate*
  model of the same design (no reuse). Targets: RHS <= 5 aba at N = 4, <= 3 aba at N = 64;
* a row per environment (viscous ground, Coulomb ground, water with a current):
  forward_dynamics and the closed-loop RHS at N = 4 and N = 16;
* what one evaluation spends its time on at the smallest and largest N: Pinocchio's crba
  and nonLinearEffects, the compiled kernels (``snake_pin.kernels.*``), the Python glue
  of ``Snake.dynamics_terms``, the controller law (gait, guidance, compiled law), the
  plant's ``forward_dynamics`` on the memoised terms and simulate's glue (pieces timed in
  the same rounds, the glue by difference);
* the paper's 400 s reference run: integration wall time (target <= 0.5 s), RHS
  evaluations, aba-equivalents, and the largest CM distance from a tight-tolerance run at
  the sampled times (target <= 1e-6 m);
* start-up, in subprocesses: the first evaluation after install with a cold numba cache
  (``NUMBA_CACHE_DIR`` = a fresh empty directory), the warm start-up of
  ``snake-pin simulate --design paper --t-final 1``, and the same first evaluation with
  ``NUMBA_CACHE_DIR`` read-only (mode 0o555; as root, run without CAP_DAC_OVERRIDE so the
  mode holds): does it work, what does numba say, where does it cache instead;
* with ``--sweep N_RUNS``: N_RUNS sixty-second paper runs over a gain grid (k_theta_p =
  k_theta_d x gait amplitude x look-ahead) with ``run_experiments(executor="processes",
  n_workers=2)``, total wall time including worker start-up, model building and JIT
  loading (target <= 60 s for 1,000 runs);
* with ``--integrators``: the reference run for several solvers and tolerances.

The machine may be shared: every per-call cost is a ratio measured in the same run, and
the medians over rounds are reported.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

import snake_pin  # noqa: E402
from benchmarks.timing import interleaved_cost, round_robin_costs, time_block  # noqa: E402
from snake_control import scenario  # noqa: E402
from snake_control.scenario import paper_controller  # noqa: E402
from snake_pin import Snake, SnakeDesign  # noqa: E402
from snake_pin.environments import CoulombGround, ViscousGround, Water  # noqa: E402
from snake_pin.simulation import (  # noqa: E402
    DEFAULT_ATOL,
    DEFAULT_METHOD,
    DEFAULT_RTOL,
    closed_loop_rhs,
)

N_VALUES = (4, 8, 16, 32, 64)
ENV_N_VALUES = (4, 16)
#: The issue's targets.
TARGETS = {
    "rhs_aba_ratio_N4": 5.0,  # closed-loop RHS at N = 4 [aba]
    "rhs_aba_ratio_N64": 3.0,  # closed-loop RHS at N = 64 [aba]
    "reference_integration_wall_s": 0.5,  # the 400 s paper run [s]
    "reference_max_cm_error_m": 1e-6,  # against the tight-tolerance run [m]
    "sweep_1000_wall_s": 60.0,  # 1,000 sixty-second runs on 2 worker processes [s]
}
# the accuracy yardstick: LSODA with its own Jacobian at tight tolerances
TIGHT = {"method": "LSODA", "rtol": 1e-11, "atol": 1e-13, "jac_reuse": None}
# (method, rtol, atol, jac_reuse): jac_reuse None = the solver's own numerical Jacobian
INTEGRATORS = (
    ("LSODA", 1e-8, 1e-9, None),
    ("LSODA", 1e-6, 1e-8, None),
    ("LSODA", 1e-8, 1e-9, 2.0),
    ("LSODA", 1e-7, 1e-9, 2.0),
    ("LSODA", 1e-6, 1e-8, 0.0),
    ("LSODA", 1e-6, 1e-8, 2.0),
    ("LSODA", 1e-6, 1e-8, 10.0),
    ("LSODA", 1e-5, 1e-8, 2.0),
    ("BDF", 1e-6, 1e-8, 2.0),
    ("Radau", 1e-6, 1e-8, 2.0),
    ("RK45", 1e-6, 1e-8, None),
    ("DOP853", 1e-6, 1e-8, None),
)


def environments() -> dict:
    """The environments of the per-environment rows (name -> Environment)."""
    return {
        "viscous": ViscousGround(),
        "coulomb": CoulombGround(),
        "water_current": Water(
            c_t=0.5,
            c_n=5.0,
            c_t2=0.2,
            c_n2=2.0,
            mu_n=0.1,
            lambda_1=1e-4,
            lambda_2=1e-4,
            lambda_3=1e-5,
            current=(0.1, -0.05),
        ),
    }


def make_snake(n_links: int, environment=None) -> Snake:
    """The benchmark's uniform snake of N paper links."""
    design = SnakeDesign(
        n_links=n_links,
        link_length=0.14,
        link_mass=0.3,
        link_inertia=0.0016,
        name=f"bench{n_links}",
    )
    return Snake.from_design(design, environment=environment)


def sample_state(snake: Snake, controller, t: float):
    """A state on the gait: q = S(t), qdot = S'(t), a turning head, a moving CM; z."""
    S, dS, _ = controller.gait.evaluate(t, snake.n_joints)
    x = snake.layout.join(S, math.pi / 2 + 0.1 + 0.05 * t, (0.3 + 0.05 * t, 0.9))
    xdot = snake.layout.join(dS, 0.2, (0.05, -0.02))
    return x, xdot, np.array([0.05, 0.01 + 0.01 * t])


def alternating(fn, args_list):
    """A no-argument callable calling ``fn(*args)`` for each args of ``args_list`` in turn."""
    nxt = itertools.cycle(args_list).__next__
    return lambda: fn(*nxt())


class Case:
    """One N (and environment): snake, controller, two states, the yardstick, the functions."""

    TIMES = (0.7, 0.75)

    def __init__(self, n_links: int, environment=None, env_name: str = "viscous"):
        self.n = n_links
        self.env_name = env_name
        self.snake = snake = make_snake(n_links, environment)
        self.controller = paper_controller(snake)  # its model is the plant
        self.states = [sample_state(snake, self.controller, t) for t in self.TIMES]
        self.x, self.xdot, self.z = self.states[0]
        self.t = self.TIMES[0]
        self.y = np.concatenate([self.x, self.xdot, self.z])
        self.tau = np.full(snake.n_joints, 0.1)
        q, v = snake.to_pinocchio(self.x, self.xdot)
        tau_v = snake.joint_torques_pin(self.tau)
        model, data = snake.model, pin.Data(snake.model)
        self.aba = lambda: pin.aba(model, data, q, v, tau_v)
        self.rhs = closed_loop_rhs(snake, self.controller)
        # the same closed loop with the controller on a separate model (no memo reuse)
        self.model_snake = make_snake(n_links, environment)
        self.rhs_separate = closed_loop_rhs(snake, paper_controller(self.model_snake))

    def ys(self):
        return [(t, np.concatenate(s)) for t, s in zip(self.TIMES, self.states, strict=True)]

    def functions(self, separate: bool = True) -> dict:
        s, tau = self.snake, self.tau
        xx = [(x, xd) for x, xd, _ in self.states]
        fns = {
            "forward_dynamics": alternating(s.forward_dynamics, [(x, xd, tau) for x, xd in xx]),
            "dynamics_terms": alternating(s.dynamics_terms, xx),
            "rhs": alternating(self.rhs, self.ys()),
        }
        if separate:
            fns["rhs_separate_model"] = alternating(self.rhs_separate, self.ys())
        return fns

    def pieces(self) -> dict:
        """The pieces of one closed-loop evaluation, for the profile (see :func:`profile`):
        on the two-call path (snake_pin.closed_loop), its two compiled calls and Pinocchio's
        two, each timed through the same entry points the RHS uses; inside the second call,
        its three stages timed on their own."""
        s, ctrl, t, x, xdot, z = self.snake, self.controller, self.t, self.x, self.xdot, self.z
        model, data = s.model, pin.Data(s.model)
        out = {"rhs": alternating(self.rhs, self.ys())}
        fused = getattr(self.rhs, "_fused", None)
        if fused is None:
            print("  (profile without the pieces: the RHS is not on the two-call path)")
            return out
        state, derivative, _, _, _, q, v, ws = fused
        y = self.y
        state(y, ws)
        M = np.array(pin.crba(model, data, q, pin.Convention.WORLD))
        nle = np.array(pin.nonLinearEffects(model, data, q, v))
        ctrl.control(t, x, xdot, z)  # makes the controller's own entry point
        law_entry, law, terms = ctrl._law_entry, ctrl._law, s._terms
        tau, _, _ = law_entry(t, x, xdot, z, law, terms)
        kern = s._kernels
        out.update(
            {
                "closed_loop_state": lambda: state(y, ws),
                "pin.crba": lambda: pin.crba(model, data, q, pin.Convention.WORLD),
                "pin.nonLinearEffects": lambda: pin.nonLinearEffects(model, data, q, v),
                "closed_loop_derivative": lambda: derivative(t, y, M, nle, ws),
                "kernels.dynamics_terms": lambda: kern.terms(M, nle, x, xdot, s._workspace),
                "snake_control.kernels.control_law": lambda: law_entry(t, x, xdot, z, law, terms),
                "kernels.forward_from_terms": lambda: kern.forward(s._workspace, tau),
            }
        )
        return out


def per_call(cases, rounds: int, target_s: float, separate: bool = True) -> list[dict]:
    rows = []
    for case in cases:
        row = {"N": case.n, "environment": case.env_name}
        fns = case.functions(separate)
        for name, fn in fns.items():
            row[name] = interleaved_cost(fn, case.aba, rounds=rounds, target_s=target_s).as_dict()
        row["aba_seconds"] = statistics.median(row[k]["aba_seconds"] for k in fns)
        rows.append(row)
    return rows


DETAILS = (
    "pin.crba",
    "pin.nonLinearEffects",
    "kernels.dynamics_terms",
    "snake_control.kernels.control_law",
    "kernels.forward_from_terms",
)


def profile(case: Case, rounds: int, target_s: float) -> dict:
    """Time the pieces of one evaluation in the same rounds (minima over rounds, the least
    disturbed estimate on a shared machine); the glue is the difference, so small pieces
    are approximate. The parts add up to the RHS."""
    _, sec, _, aba = round_robin_costs(case.pieces(), case.aba, rounds=rounds, target_s=target_s)
    parts: dict = {}
    details: dict = {}
    if "pin.crba" in sec:
        pin_s = sec["pin.crba"] + sec["pin.nonLinearEffects"]
        parts["Pinocchio (crba + nonLinearEffects)"] = pin_s
        parts["closed_loop_state (compiled: q, v)"] = sec["closed_loop_state"]
        parts["closed_loop_derivative (compiled: terms, law, forward, dy)"] = sec[
            "closed_loop_derivative"
        ]
        parts["Python glue (the RHS method, checks, calls)"] = (
            sec["rhs"] - pin_s - sec["closed_loop_state"] - sec["closed_loop_derivative"]
        )
        details = {k: sec[k] for k in DETAILS}
    total = sec["rhs"]
    return {
        "N": case.n,
        "aba_seconds": aba,
        "rhs_seconds": total,
        "pieces": {
            name: {"seconds": t, "fraction": t / total, "aba_ratio": t / aba}
            for name, t in parts.items()
        },
        "details": {
            name: {"seconds": t, "fraction": t / total, "aba_ratio": t / aba}
            for name, t in details.items()
        },
        "measured_seconds": sec,
    }


def fit_exponent(ns, values) -> float:
    """Slope of log(value) against log(N), least squares."""
    return float(np.polyfit(np.log(ns), np.log(values), 1)[0])


# -- the reference run -------------------------------------------------------------------------


def reference_run(t_final: float, **solver):
    """The paper's Section VI scenario (the project's reference initial state)."""
    snake = snake_pin.load("paper")
    controller = paper_controller(snake)
    x0 = snake.straight_state(theta_n=scenario.THETA_N0, p=scenario.P0)
    xdot0 = np.zeros(snake.layout.size)
    start = time.perf_counter()
    traj = snake_pin.simulate(
        snake,
        controller,
        x0,
        xdot0,
        t_final,
        dt_sample=scenario.DT_SAMPLE,
        record_signals=False,
        **solver,
    )
    return traj, time.perf_counter() - start


def aba_seconds_n4() -> float:
    """Median time of one bare pin.aba at N = 4 (blocks of calls, several rounds)."""
    case = Case(4)
    n = max(1, int(0.01 / max(time_block(case.aba, 200), 1e-9)))
    return statistics.median(time_block(case.aba, n) for _ in range(15))


def run_summary(traj, wall: float, aba_s: float, tight) -> dict:
    meta = traj.meta
    t_final = float(meta.t_final)
    n_rhs = int(meta.n_rhs)
    out = {
        "t_final_s": t_final,
        "solver": dict(meta.solver),
        "wall_s": wall,
        "integration_wall_s": float(meta.wall_time),
        "rhs_evaluations": n_rhs,
        "fresh_jacobians": int(meta.n_jac or 0),
        "evaluations_per_simulated_s": n_rhs / t_final,
        "aba_seconds": aba_s,
        "aba_equivalents": wall / aba_s,
        "integration_aba_equivalents": float(meta.wall_time) / aba_s,
        "integration_seconds_per_rhs": float(meta.wall_time) / n_rhs,
    }
    if tight is not None:
        t_ref, p_ref = tight
        if traj.t.shape == t_ref.shape and np.allclose(traj.t, t_ref, rtol=0, atol=1e-9):
            out["max_cm_error_vs_tight_m"] = float(np.max(np.linalg.norm(traj.p - p_ref, axis=1)))
    return out


def tight_reference(t_final: float, cache: Path | None):
    """(t, p, wall, n_rhs) of the tight-tolerance run, from the cache file when it matches."""
    key = {"t_final": t_final, **TIGHT}
    if cache is not None and cache.exists():
        with np.load(cache, allow_pickle=False) as data:
            if json.loads(str(data["key"])) == key:
                return data["t"], data["p"], float(data["wall"]), int(data["n_rhs"])
    traj, wall = reference_run(t_final, **TIGHT)
    t, p = traj.t, np.array(traj.p)
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        np.savez(cache, t=t, p=p, key=json.dumps(key), wall=wall, n_rhs=traj.meta.n_rhs)
    return t, p, wall, int(traj.meta.n_rhs)


# -- the sweep ---------------------------------------------------------------------------------


def sweep_specs(n_runs: int, t_final: float) -> list:
    """n_runs paper runs over a gain grid: k_theta_p = k_theta_d x alpha x look-ahead,
    k values each with k^3 >= n_runs (10 x 10 x 10 for 1,000), the first n_runs of them."""
    from snake_control.experiments import grid

    k = max(1, math.ceil(round(n_runs ** (1 / 3), 9)))
    specs = grid(
        {"solver.t_final": t_final},
        {
            "controller.heading.k_theta_p,controller.heading.k_theta_d": np.geomspace(
                50.0, 1000.0, k
            ).tolist(),
            "controller.gait.alpha_deg": np.linspace(15.0, 45.0, k).tolist(),
            "controller.guidance.look_ahead": np.linspace(1.0, 5.0, k).tolist(),
        },
    )
    return specs[:n_runs]


def sweep(n_runs: int, t_final: float, n_workers: int = 2) -> dict:
    """Run the sweep on local worker processes; the total wall time includes worker
    start-up (spawn, imports), model building and loading the compiled kernels."""
    from snake_control.experiments import run_experiments

    specs = sweep_specs(n_runs, t_final)
    start = time.perf_counter()
    table = run_experiments(specs, executor="processes", n_workers=n_workers, progress=False)
    total = time.perf_counter() - start
    run_walls = table["wall_time_s"].astype(float)
    n_rhs = table["n_rhs"].dropna().astype(float)
    return {
        "n_runs": len(specs),
        "t_final_s": t_final,
        "n_workers": n_workers,
        "wall_s": total,
        "runs_per_s": len(specs) / total,
        "status_counts": {str(k): int(v) for k, v in table["status"].value_counts().items()},
        "sum_run_wall_s": float(run_walls.sum()),
        "median_run_wall_s": float(run_walls.median()),
        "max_run_wall_s": float(run_walls.max()),
        "median_rhs_evaluations": float(n_rhs.median()) if len(n_rhs) else float("nan"),
        # what the pool adds beyond the runs themselves (spawn, imports, pickling, idle)
        "overhead_s": total - float(run_walls.sum()) / n_workers,
        "axes": [
            "controller.heading.k_theta_p=controller.heading.k_theta_d",
            "controller.gait.alpha_deg",
            "controller.guidance.look_ahead",
        ],
    }


# -- start-up ----------------------------------------------------------------------------------

# The first evaluation in a fresh process: import, load the paper design, one forward
# dynamics and one controller evaluation; then where numba cached and what it loaded.
FIRST_CALL = r"""
import json, sys, time
t0 = time.perf_counter()
import numpy as np
import snake_pin
t_import = time.perf_counter()
snake = snake_pin.load("paper")
x = snake.straight_state(theta_n=1.3, p=(0.0, 1.0))
xdot = np.linspace(-0.2, 0.3, x.size)
xddot = snake.forward_dynamics(x, xdot, np.full(snake.n_joints, 0.1))
t_fd = time.perf_counter()
from snake_control.scenario import paper_controller
ctrl = paper_controller(snake)
out = ctrl.control(0.5, x, xdot, ctrl.initial_state())
t_ctrl = time.perf_counter()
from numba.core.registry import CPUDispatcher
import snake_control.kernels
hits = misses = 0
paths = set()
for mod in (snake_pin.kernels, snake_control.kernels):
    for obj in vars(mod).values():
        if isinstance(obj, CPUDispatcher):
            hits += sum(obj.stats.cache_hits.values())
            misses += sum(obj.stats.cache_misses.values())
            cache = getattr(obj, "_cache", None)
            path = getattr(cache, "_cache_path", None)
            if path is not None and (obj.stats.cache_hits or obj.stats.cache_misses):
                paths.add(path)
print(json.dumps({
    "import_s": t_import - t0,
    "first_forward_dynamics_s": t_fd - t_import,
    "first_control_s": t_ctrl - t_fd,
    "in_process_s": t_ctrl - t0,
    "cache_hits": hits,
    "cache_misses": misses,
    "cache_paths": sorted(paths),
    "xddot": xddot.tolist(),
    "tau": out.tau.tolist(),
}))
"""


def expected_first_call():
    snake = snake_pin.load("paper")
    x = snake.straight_state(theta_n=1.3, p=(0.0, 1.0))
    xdot = np.linspace(-0.2, 0.3, x.size)
    xddot = snake.forward_dynamics(x, xdot, np.full(snake.n_joints, 0.1))
    ctrl = paper_controller(snake)
    return xddot, ctrl.control(0.5, x, xdot, ctrl.initial_state()).tau


def _run(cmd, env, timeout=600.0, prefix=()):
    start = time.perf_counter()
    proc = subprocess.run(
        [*prefix, *cmd], env=env, cwd=ROOT, capture_output=True, text=True, timeout=timeout
    )
    return proc, time.perf_counter() - start


def first_call(cache_dir: Path, prefix=()) -> dict:
    """The FIRST_CALL script in a subprocess with NUMBA_CACHE_DIR = cache_dir."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir)}
    proc, wall = _run([sys.executable, "-c", FIRST_CALL], env, prefix=prefix)
    out: dict = {"returncode": proc.returncode, "subprocess_wall_s": wall}
    lines = proc.stdout.strip().splitlines()
    if proc.returncode == 0 and lines:
        data = json.loads(lines[-1])
        xddot, tau = expected_first_call()
        out["correct"] = bool(
            np.allclose(data.pop("xddot"), xddot, rtol=1e-12, atol=1e-12)
            and np.allclose(data.pop("tau"), tau, rtol=1e-12, atol=1e-12)
        )
        out.update(data)
    else:
        out["correct"] = False
    out["stderr"] = _warnings(proc.stderr)
    try:
        out["files_written_to_cache_dir"] = sum(len(f) for _, _, f in os.walk(cache_dir))
    except OSError:
        out["files_written_to_cache_dir"] = None
    return out


def _warnings(stderr: str, limit: int = 6) -> list[str]:
    """The distinct warning / error lines of a subprocess's stderr (at most ``limit``)."""
    keep = []
    for line in stderr.splitlines():
        line = line.strip()
        if line and any(w in line.lower() for w in ("warn", "error", "cache", "cannot")):
            if line not in keep:
                keep.append(line)
    return keep[:limit]


def _drop_dac_prefix() -> tuple[tuple, str]:
    """A command prefix under which root respects file modes (setpriv without
    CAP_DAC_OVERRIDE), or () when not root; and who the subprocess runs as."""
    if not hasattr(os, "geteuid") or os.geteuid() != 0:
        return (), "user (file modes apply)"
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        return (), "root with CAP_DAC_OVERRIDE (mode 0o555 NOT enforced: no setpriv)"
    caps = "-dac_override,-dac_read_search"
    return (
        (setpriv, f"--bounding-set={caps}", f"--inh-caps={caps}", "--"),
        "root without CAP_DAC_OVERRIDE (setpriv), so mode 0o555 holds",
    )


def cli_command() -> list[str]:
    exe = Path(sys.executable).parent / "snake-pin"
    if exe.exists():
        return [str(exe)]
    found = shutil.which("snake-pin")
    return [found] if found else [sys.executable, "-m", "snake_control.cli"]


def warm_cli(repeats: int) -> dict:
    """Wall time of ``snake-pin simulate --design paper --t-final 1`` (warm numba cache:
    one untimed run first), the minimum and median over ``repeats``."""
    env = dict(os.environ)
    walls, proc = [], None
    with tempfile.TemporaryDirectory(prefix="bench-cli-") as tmp:
        cmd = [
            *cli_command(),
            "simulate",
            "--design",
            "paper",
            "--t-final",
            "1",
            "--out",
            str(Path(tmp) / "out"),
            "--no-progress",
            "--overwrite",
        ]
        for i in range(repeats + 1):
            proc, wall = _run(cmd, env)
            if proc.returncode != 0:
                break
            if i > 0:
                walls.append(wall)
    ok = proc is not None and proc.returncode == 0
    out = {"command": " ".join(cmd[1:]), "returncode": proc.returncode, "ok": ok}
    if ok:
        out.update(wall_s=statistics.median(walls), wall_min_s=min(walls), repeats=len(walls))
    else:
        tail = (proc.stderr or proc.stdout).strip().splitlines()
        out["error"] = tail[-1] if tail else "?"
    return out


def startup(repeats: int) -> dict:
    result = {}
    with tempfile.TemporaryDirectory(prefix="bench-numba-") as tmp:
        result["cold_cache"] = first_call(Path(tmp))
        result["warm_cache"] = first_call(Path(tmp))  # the cache the cold run filled
    result["warm_cli_simulate"] = warm_cli(repeats)
    prefix, who = _drop_dac_prefix()
    with tempfile.TemporaryDirectory(prefix="bench-numba-ro-") as tmp:
        ro = Path(tmp) / "readonly"
        ro.mkdir()
        ro.chmod(0o555)
        try:
            entry = first_call(ro, prefix)
        finally:
            ro.chmod(0o755)
        entry["ran_as"] = who
        entry["ok"] = entry["returncode"] == 0 and entry["correct"]
        result["readonly_cache"] = entry
    return result


# -- output ------------------------------------------------------------------------------------


def format_table(rows) -> str:
    lines = [
        "| N  | aba [us] | forward_dynamics [aba] | dynamics_terms [aba] | closed-loop RHS [aba] |",
        "|----|----------|------------------------|----------------------|-----------------------|",
    ]
    for r in rows:
        lines.append(
            f"| {r['N']:<2} | {r['aba_seconds'] * 1e6:<8.2f} | "
            f"{r['forward_dynamics']['aba_ratio']:<22.2f} | "
            f"{r['dynamics_terms']['aba_ratio']:<20.2f} | {r['rhs']['aba_ratio']:<21.2f} |"
        )
    return "\n".join(lines)


def format_env_table(rows) -> str:
    lines = [
        "| environment   | N  | aba [us] | forward_dynamics [aba] | closed-loop RHS [aba] |",
        "|---------------|----|----------|------------------------|-----------------------|",
    ]
    for r in rows:
        lines.append(
            f"| {r['environment']:<13} | {r['N']:<2} | {r['aba_seconds'] * 1e6:<8.2f} | "
            f"{r['forward_dynamics']['aba_ratio']:<22.2f} | {r['rhs']['aba_ratio']:<21.2f} |"
        )
    return "\n".join(lines)


def format_profile(prof: dict) -> str:
    lines = [
        f"N = {prof['N']}: one RHS = {prof['rhs_seconds'] * 1e6:.1f} us "
        f"= {prof['rhs_seconds'] / prof['aba_seconds']:.2f} aba"
    ]
    for name, p in prof["pieces"].items():
        lines.append(
            f"  {name:92s} {p['seconds'] * 1e6:8.2f} us {100 * p['fraction']:5.1f} % "
            f"{p['aba_ratio']:6.2f} aba"
        )
    for name, p in prof["details"].items():
        lines.append(
            f"    of which {name:83s} {p['seconds'] * 1e6:8.2f} us {100 * p['fraction']:5.1f} %"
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
        f"{run['t_final_s']:g} s simulated: integration wall {run['integration_wall_s']:.3f} s "
        f"(call {run['wall_s']:.3f} s), {run['rhs_evaluations']} RHS evaluations "
        f"({run['evaluations_per_simulated_s']:.0f} per simulated s, "
        f"{run['integration_seconds_per_rhs'] * 1e6:.1f} us each), "
        f"{run['integration_aba_equivalents']:.3g} aba-equivalents, max CM error vs tight {err}"
    )


def format_startup(st: dict) -> list[str]:
    cold, warm, cli, ro = (
        st[k] for k in ("cold_cache", "warm_cache", "warm_cli_simulate", "readonly_cache")
    )

    def first(d, label):
        if d["returncode"] != 0:
            return f"{label}: FAILED (rc {d['returncode']}): {'; '.join(d['stderr'])}"
        return (
            f"{label}: {d['subprocess_wall_s']:.2f} s subprocess wall (in process "
            f"{d['in_process_s']:.2f} s: import {d['import_s']:.2f} s, first forward_dynamics "
            f"{d['first_forward_dynamics_s']:.2f} s, first control {d['first_control_s']:.2f} s), "
            f"numba cache {d['cache_hits']} hits / {d['cache_misses']} misses, "
            f"correct: {d['correct']}"
        )

    lines = [first(cold, "First call, cold numba cache"), first(warm, "First call, warm cache")]
    if cli["ok"]:
        lines.append(
            f"Warm `{cli['command']}`: {cli['wall_s']:.2f} s (min {cli['wall_min_s']:.2f} s "
            f"over {cli['repeats']})"
        )
    else:
        lines.append(f"Warm `{cli['command']}`: FAILED (rc {cli['returncode']}): {cli['error']}")
    lines.append(first(ro, "First call, read-only NUMBA_CACHE_DIR (0o555)"))
    lines.append(
        f"  read-only case ran as {ro['ran_as']}; files written into it: "
        f"{ro['files_written_to_cache_dir']}; numba cached in: "
        f"{', '.join(ro.get('cache_paths', [])) or 'nowhere'}; messages: "
        f"{'; '.join(ro['stderr']) or 'none'}"
    )
    return lines


def targets(result: dict) -> dict:
    """Each target: value, bound, met (None when not measured in this run)."""
    rows = {r["N"]: r for r in result["per_call"]}
    ref = result.get("reference_run", {})
    sw = result.get("sweep")
    full_ref = ref.get("t_final_s") == scenario.T_FINAL
    values = {
        "rhs_aba_ratio_N4": rows[4]["rhs"]["aba_ratio"] if 4 in rows else None,
        "rhs_aba_ratio_N64": rows[64]["rhs"]["aba_ratio"] if 64 in rows else None,
        "reference_integration_wall_s": ref.get("integration_wall_s") if full_ref else None,
        "reference_max_cm_error_m": ref.get("max_cm_error_vs_tight_m") if full_ref else None,
        "sweep_1000_wall_s": (
            sw["wall_s"] if sw and sw["n_runs"] == 1000 and sw["t_final_s"] == 60.0 else None
        ),
    }
    return {
        k: {"value": v, "target": TARGETS[k], "met": None if v is None else bool(v <= TARGETS[k])}
        for k, v in values.items()
    }


_LOAD_SCRIPT = """
import json, sys, time
import pinocchio as pin
from snake_pin import Snake, SnakeDesign
from snake_pin.model import build_snake_chain
from snake_pin.urdf import urdf_string
n, what = int(sys.argv[1]), sys.argv[2]
design = SnakeDesign(n, 0.14, 0.3, 0.0016, c_t=1.0, c_n=10.0, name=f"load{n}")
Snake.from_design(design.replace(n_links=4, name="warm"))  # the compiled kernels' cache
start = time.perf_counter()
if what == "snake":
    Snake.from_design(design)
else:
    sm = build_snake_chain(urdf_string(design), source=f"<design load{n}>")
    built = time.perf_counter() - start
    start = time.perf_counter()
    pin.Data(sm.model)
result = {what: time.perf_counter() - start}
if what == "data":
    result["built"] = built
print(json.dumps(result))
"""


def loading(n_values) -> list[dict]:
    """Wall time to check and load a generated URDF of N links (``build_snake_chain``),
    to build the whole Snake (``Snake.from_design``, URDF generation included), and,
    as the yardstick, Pinocchio's bare ``pin.Data(model)`` for the same model: its four
    nv^3 tensors dominate a long Snake (see ``snake_pin.pin_data.data_bytes``).

    Each is measured in a fresh process (after loading the compiled kernels' cache), so
    that neither reuses pages the other freed: zeroing fresh pages is most of a long
    Data's cost. A row's times are None when the Data would not fit in the free memory.
    """
    from snake_pin.pin_data import available_memory, data_bytes

    rows = []
    for n in n_values:
        nv = n + 2
        row = {"N": n, "build_snake_chain_s": None, "data_s": None, "snake_s": None}
        row["data_gib"] = data_bytes(nv) / 2**30
        free = available_memory()
        if free is None or data_bytes(nv) < 0.8 * free:
            for what in ("data", "snake"):
                out = subprocess.run(
                    [sys.executable, "-c", _LOAD_SCRIPT, str(n), what],
                    capture_output=True,
                    text=True,
                    timeout=600,
                )
                if out.returncode != 0:
                    raise RuntimeError(f"loading N = {n} ({what}) failed:\n{out.stderr}")
                got = json.loads(out.stdout.strip().splitlines()[-1])
                row[f"{what}_s"] = got[what]
                if what == "data":
                    row["build_snake_chain_s"] = got["built"]
        rows.append(row)
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="smoke mode: N = 4, short runs")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the results as JSON")
    parser.add_argument("--n", type=int, nargs="+", metavar="N", help="override the N values")
    parser.add_argument(
        "--sweep",
        type=int,
        metavar="N_RUNS",
        help="run a sweep of N_RUNS sixty-second paper runs on 2 workers (--quick: 4 of 2 s)",
    )
    parser.add_argument("--sweep-t-final", type=float, metavar="S", help="duration of each run")
    parser.add_argument("--integrators", action="store_true", help="run the integrator study")
    parser.add_argument("--t-final", type=float, help="duration of the reference run [s]")
    parser.add_argument(
        "--tight-cache", type=Path, metavar="PATH", help="cache file of the tight-tolerance run"
    )
    parser.add_argument("--rounds", type=int, help="timing rounds per function")
    parser.add_argument("--repeat", type=int, help="repeats of the reference run (default 3)")
    parser.add_argument(
        "--no-startup", action="store_true", help="skip the loading and start-up measurements"
    )
    args = parser.parse_args(argv)

    quick = args.quick
    ns = tuple(args.n) if args.n else ((4,) if quick else N_VALUES)
    env_ns = tuple(n for n in ENV_N_VALUES if not quick or n == 4)
    rounds = args.rounds or (3 if quick else 31)
    target_s = 0.002 if quick else 0.005
    t_final = args.t_final or (2.0 if quick else scenario.T_FINAL)
    import numba

    result: dict = {
        "machine": {
            "python": sys.version.split()[0],
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "numpy": np.__version__,
            "numba": numba.__version__,
            "pinocchio": pin.__version__,
            "snake_pin": snake_pin.__version__,
        },
        "quick": quick,
    }

    cases = [Case(n) for n in ns]
    rows = per_call(cases, rounds, target_s)
    result["per_call"] = rows
    print("Cost per call (median over rounds; [aba] = bare pin.aba calls, same run):\n")
    print(format_table(rows))
    print(
        "\nClosed-loop RHS with the controller on a separate model (no memo reuse): "
        + ", ".join(f"N = {r['N']}: {r['rhs_separate_model']['aba_ratio']:.2f} aba" for r in rows)
    )

    if len(ns) >= 2:
        nn = [r["N"] for r in rows]
        result["scaling"] = {
            "rhs_seconds_exponent": fit_exponent(nn, [r["rhs"]["seconds"] for r in rows]),
            "aba_seconds_exponent": fit_exponent(nn, [r["aba_seconds"] for r in rows]),
            "rhs_aba_ratio_exponent": fit_exponent(nn, [r["rhs"]["aba_ratio"] for r in rows]),
        }
        print(
            "Scaling (least squares in log-log over N = "
            + ", ".join(map(str, nn))
            + "): "
            + ", ".join(f"{k} = {v:.2f}" for k, v in result["scaling"].items())
        )

    env_cases = [Case(n, env, name) for name, env in environments().items() for n in env_ns]
    env_rows = per_call(env_cases, rounds, target_s, separate=False)
    result["environments"] = env_rows
    print("\nPer environment (the controller's model is the plant, in the same environment):\n")
    print(format_env_table(env_rows))

    profiles = [profile(c, rounds, target_s) for c in cases if c.n in (ns[0], ns[-1])]
    result["profile"] = profiles
    print("\nWhat one closed-loop evaluation spends its time on (minima over rounds):")
    for prof in profiles:
        print(format_profile(prof))

    # the reference run, and its accuracy against a tight-tolerance run; repeated, each
    # between two measurements of the yardstick (the smaller one is used)
    t_ref, p_ref, tight_wall, tight_rhs = tight_reference(t_final, args.tight_cache)
    repeats = []
    for _ in range(args.repeat or (1 if quick else 3)):
        aba_before = aba_seconds_n4()
        traj, wall = reference_run(t_final)
        aba_s = min(aba_before, aba_seconds_n4())
        repeats.append(run_summary(traj, wall, aba_s, (t_ref, p_ref)))
    repeats.sort(key=lambda r: r["integration_wall_s"])
    run = dict(repeats[len(repeats) // 2])  # the median repeat
    run["repeats"] = [
        {k: r[k] for k in ("wall_s", "integration_wall_s", "aba_seconds", "aba_equivalents")}
        for r in repeats
    ]
    run["integration_wall_min_s"] = repeats[0]["integration_wall_s"]
    run["tight"] = {**TIGHT, "wall_s": tight_wall, "rhs_evaluations": tight_rhs}
    n4 = [r for r in rows if r["N"] == 4]
    if n4:  # how much of the integration is the RHS, at its cost per call measured above
        rhs_s = n4[0]["rhs"]["seconds"]
        in_rhs = run["rhs_evaluations"] * rhs_s
        run["rhs_share_of_integration_estimate"] = in_rhs / run["integration_wall_s"]
        run["solver_overhead_per_rhs_s_estimate"] = (run["integration_wall_s"] - in_rhs) / run[
            "rhs_evaluations"
        ]
    result["reference_run"] = run
    print()
    print(format_run(run, f"Reference run (default solver, median of {len(repeats)})"))
    if n4:
        print(
            f"  at the RHS cost per call measured above ({rhs_s * 1e6:.1f} us), the RHS is "
            f"~{100 * run['rhs_share_of_integration_estimate']:.0f} % of the integration; the "
            f"solver adds ~{run['solver_overhead_per_rhs_s_estimate'] * 1e6:.1f} us per evaluation"
        )
    if len(repeats) > 1:
        print(
            "  integration wall of the repeats: "
            + ", ".join(f"{r['integration_wall_s']:.3f} s" for r in repeats)
        )

    if args.sweep or quick:
        n_runs = args.sweep or 4
        sweep_t = args.sweep_t_final or (2.0 if quick else 60.0)
        sw = sweep(n_runs, sweep_t)
        result["sweep"] = sw
        print(
            f"Sweep: {sw['n_runs']} runs of {sweep_t:g} s on {sw['n_workers']} worker "
            f"processes: {sw['wall_s']:.2f} s wall in total ({sw['runs_per_s']:.1f} runs/s; "
            f"median run {sw['median_run_wall_s']:.3f} s, sum of runs {sw['sum_run_wall_s']:.1f} "
            f"s, pool overhead {sw['overhead_s']:.1f} s), status {sw['status_counts']}"
        )

    ld = [] if args.no_startup else loading((100,) if quick else (100, 200, 500))
    result["loading"] = ld
    print(
        "Loading, each in a fresh process: "
        + ", ".join(
            f"N = {r['N']}: "
            + (
                f"build_snake_chain {r['build_snake_chain_s']:.3f} s, pin.Data "
                f"{r['data_s']:.2f} s, Snake.from_design {r['snake_s']:.2f} s"
                if r["snake_s"] is not None
                else "not measured (the Data would not fit in the free memory)"
            )
            + f" (Data about {r['data_gib']:.2f} GiB)"
            for r in ld
        )
    )

    if not args.no_startup:
        st = startup(repeats=1 if quick else 3)
        result["startup"] = st
        for line in format_startup(st):
            print(line)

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

    result["targets"] = tg = targets(result)
    print("\nTargets:")
    for name, entry in tg.items():
        if entry["value"] is None:
            print(f"  {name}: not measured in this run (target <= {entry['target']:g})")
        else:
            verdict = "met" if entry["met"] else "NOT met"
            print(f"  {name}: {entry['value']:.3g} (target <= {entry['target']:g}) {verdict}")

    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
