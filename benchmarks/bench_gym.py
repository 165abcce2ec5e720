"""Steps per second of snake_pin/PathFollowing-v0, and of Gymnasium's Swimmer-v5.

Run from the repository root::

    python benchmarks/bench_gym.py             # paper robot, control period 0.05 s
    python benchmarks/bench_gym.py --quick     # a smoke run
    python benchmarks/bench_gym.py --json gym.json --designs paper uniform10

For each design and action pattern, ``rounds`` seeded episodes of ``steps`` steps
(reset excluded, the policy's own time excluded: only ``env.step``), reported as the
median over rounds of steps per wall second, the simulated seconds per wall second and
the right-hand-side evaluations per step. Patterns: torque mode with zero torque,
with uniform random torques (the env's default +-1 N m) and with the paper controller's
torques (clipped at 1 N m); gait mode with the LOS gait policy; random torques and the
LOS gait again in training mode (``env.training_step = TRAINING_STEP``), and the LOS gait
with one RK4 step per control period (``env.training_step = period``). In the same run,
Gymnasium's MuJoCo Swimmer-v5 (a 3-link swimmer, 0.04 s per step) with random actions,
if MuJoCo is installed (``pip install mujoco imageio``); otherwise a note says it was
skipped. The machine may be shared: numbers of one run are comparable with each other.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def _time_steps(env, policy, steps: int, seed: int) -> tuple[float, int, int]:
    """(seconds in env.step, steps done, RHS evaluations) over ``steps`` steps."""
    obs, info = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    spent, n_rhs = 0.0, 0
    for i in range(steps):
        action = policy(obs, info)
        start = time.perf_counter()
        obs, r, terminated, truncated, info = env.step(action)
        spent += time.perf_counter() - start
        n_rhs += info.get("n_rhs", 0)
        if terminated or truncated:
            return spent, i + 1, n_rhs
    return spent, steps, n_rhs


def bench_snake(design: str, steps: int, rounds: int, period: float) -> list[dict]:
    from snake_control.gym_env import (
        TRAINING_STEP,
        LOSGaitPolicy,
        PaperTorquePolicy,
        PathFollowingEnv,
    )

    def random_policy(env, seed):
        env.action_space.seed(seed)
        return lambda obs, info: env.action_space.sample()

    # name: (action mode, policy maker, training step [s] or None for the default mode)
    patterns = {
        "torque, zero": (
            "torque",
            lambda env, seed: lambda obs, info: np.zeros(env.plant.n_joints),
            None,
        ),
        "torque, random": ("torque", random_policy, None),
        "torque, paper controller": ("torque", lambda env, seed: PaperTorquePolicy(env), None),
        "gait, LOS gait": ("gait", lambda env, seed: LOSGaitPolicy(env), None),
        "torque, random, training": ("torque", random_policy, TRAINING_STEP),
        "gait, LOS gait, training": ("gait", lambda env, seed: LOSGaitPolicy(env), TRAINING_STEP),
        # one RK4 step per period: accurate for the tracked gait only (the README's table)
        "gait, LOS gait, h = period": ("gait", lambda env, seed: LOSGaitPolicy(env), period),
    }
    rows = []
    for name, (mode, make, training_step) in patterns.items():
        env = PathFollowingEnv(
            design=design, action_mode=mode, control_period=period, episode_length=1e6
        )
        env.training_step = training_step  # None: the default adaptive mode
        _time_steps(env, make(env, 0), 5, 0)  # warm up (numba, caches)
        rates, sim_rates, rhs = [], [], []
        for k in range(rounds):
            spent, done, n_rhs = _time_steps(env, make(env, k), steps, k)
            rates.append(done / spent)
            sim_rates.append(done * period / spent)
            rhs.append(n_rhs / done)
        rows.append({
            "env": f"snake_pin/PathFollowing-v0 ({design})",
            "pattern": name,
            "dt": period,
            "steps_per_s": statistics.median(rates),
            "sim_s_per_s": statistics.median(sim_rates),
            "rhs_per_step": statistics.median(rhs),
        })  # fmt: skip
    return rows


def bench_swimmer(steps: int, rounds: int) -> dict | str:
    """Swimmer-v5 with random actions, or the reason it was skipped."""
    try:
        import gymnasium
        import mujoco  # noqa: F401

        env = gymnasium.make("Swimmer-v5")
    except Exception as exc:  # MuJoCo or its Gymnasium glue (imageio) missing
        return f"Swimmer-v5 skipped: {type(exc).__name__}: {exc}"
    dt = env.unwrapped.dt
    env.action_space.seed(0)
    _time_steps(env, lambda obs, info: env.action_space.sample(), 10, 0)
    rates = []
    for k in range(rounds):
        spent, done, _ = _time_steps(env, lambda obs, info: env.action_space.sample(), steps, k)
        rates.append(done / spent)
    rate = statistics.median(rates)
    return {"env": "Swimmer-v5 (MuJoCo)", "pattern": "random", "dt": dt, "steps_per_s": rate,
            "sim_s_per_s": rate * dt, "rhs_per_step": float("nan")}  # fmt: skip


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--designs", nargs="+", default=["paper"])
    parser.add_argument("--steps", type=int, default=400, help="steps per round")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--period", type=float, default=0.05, help="control period [s]")
    parser.add_argument("--quick", action="store_true", help="40 steps, 2 rounds")
    parser.add_argument("--json", type=Path, help="write the rows as JSON")
    args = parser.parse_args(argv)
    steps, rounds = (40, 2) if args.quick else (args.steps, args.rounds)

    rows = []
    for design in args.designs:
        rows += bench_snake(design, steps, rounds, args.period)
    swimmer = bench_swimmer(steps * 5, rounds)
    note = None
    if isinstance(swimmer, str):
        note = swimmer
    else:
        rows.append(swimmer)
    head = (
        f"{'environment':<40} {'actions':<26} {'dt [s]':>6} {'steps/s':>9} {'sim s/s':>8} "
        f"{'RHS/step':>8}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['env']:<40} {r['pattern']:<26} {r['dt']:>6g} {r['steps_per_s']:>9.0f} "
              f"{r['sim_s_per_s']:>8.1f} {r['rhs_per_step']:>8.1f}")  # fmt: skip
    if note:
        print(note)
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "note": note}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
