"""Baseline returns of snake_pin/PathFollowing-v0: model-based policies vs random ones.

For each robot (the paper's 4-link snake and uniform10) one seeded episode of each
policy, on the x-axis from the paper's initial state (perturbed by the seed):

* paper, torque: the paper's controller (gait + joint tracking + heading compensator +
  LOS, on the true plant) as a policy: its torque at each period start, held;
* paper, torque 2 ms: the same with a 2 ms period (its head-angle loop's time scale);
* LOS gait, gait: the paper's gait steered by phi_o = -k (theta_ref - theta_bar);
* random, torque / gait: uniform samples of the action space.

Prints the table (return and its terms: progress [m], cross-track and energy, weighted)
and how each episode ended. Example: python examples/gym_baseline.py --quick
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from snake_control.gym_env import LOSGaitPolicy, PaperTorquePolicy, PathFollowingEnv


class RandomPolicy:
    """Uniform samples of the action space (seeded)."""

    def __init__(self, env, seed: int):
        self.space = env.action_space
        self.space.seed(seed)

    def reset(self) -> None:
        pass

    def __call__(self, obs, info):
        return self.space.sample()


POLICIES = {  # name: (action mode, control period [s] or None for --period, policy factory)
    "paper": ("torque", None, lambda env, seed: PaperTorquePolicy(env)),
    "paper 2ms": ("torque", 0.002, lambda env, seed: PaperTorquePolicy(env)),
    "LOS gait": ("gait", None, lambda env, seed: LOSGaitPolicy(env)),
    "random": ("torque", None, RandomPolicy),
    "random gait": ("gait", None, RandomPolicy),
}


def run_episode(env, policy, seed: int) -> dict:
    """One episode; the return, its summed terms, the steps, how it ended, wall time."""
    obs, info = env.reset(seed=seed)
    policy.reset()
    ret, terms, steps = 0.0, {}, 0
    start = time.perf_counter()
    while True:
        obs, r, terminated, truncated, info = env.step(policy(obs, info))
        ret += r
        steps += 1
        for key, value in info["reward_terms"].items():
            terms[key] = terms.get(key, 0.0) + value
        if terminated or truncated:
            break
    lay = env.plant.layout
    return {
        "return": ret,
        "steps": steps,
        "reason": info["reason"],
        "t_end": info["t"],
        "final_e": env.path.cross_track_error(info["x"][lay.p]),
        "wall": time.perf_counter() - start,
        **{f"r_{k}": v for k, v in terms.items()},
    }


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--designs", nargs="+", default=["paper", "uniform10"])
    parser.add_argument("--policies", nargs="+", default=list(POLICIES), choices=list(POLICIES))
    parser.add_argument("--episode-length", type=float, default=60.0, help="[s]")
    parser.add_argument("--period", type=float, default=0.05, help="control period [s]")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="5 s episodes, no 2 ms run")
    args = parser.parse_args(argv)
    policies = [p for p in args.policies if not (args.quick and p == "paper 2ms")]
    length = 5.0 if args.quick else args.episode_length

    rows = []
    head = (
        f"{'robot':<10} {'policy':<12} {'mode':<6} {'T [s]':>6} {'return':>9} "
        f"{'progress':>9} {'cross':>8} {'energy':>9} {'end':<11} {'steps':>6} {'wall':>6}"
    )
    print(head)
    print("-" * len(head))
    for design in args.designs:
        for name in policies:
            mode, period, factory = POLICIES[name]
            period = args.period if period is None else period
            env = PathFollowingEnv(
                design=design, action_mode=mode, control_period=period, episode_length=length
            )
            row = {
                "robot": design,
                "policy": name,
                "mode": mode,
                "period": period,
                **run_episode(env, factory(env, args.seed), args.seed),
            }
            rows.append(row)
            print(
                f"{design:<10} {name:<12} {mode:<6} {period:>6g} {row['return']:>9.3f} "
                f"{row.get('r_progress', 0):>9.3f} {row.get('r_cross_track', 0):>8.3f} "
                f"{row.get('r_energy', 0):>9.3f} {row['reason']:<11} {row['steps']:>6} "
                f"{row['wall']:>5.1f}s",
                flush=True,
            )
    if not all(np.isfinite(r["return"]) for r in rows):
        raise SystemExit("a return is not finite")
    return rows


if __name__ == "__main__":
    main()
