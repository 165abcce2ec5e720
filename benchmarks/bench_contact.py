"""Benchmark of the hybrid obstacle plant: one flow LCP and one impact LCP in units of a bare
``pin.aba`` call, and the wall time of the structured preset (issue 19, item 10).

Run from the repository root::

    python benchmarks/bench_contact.py                  # the LCPs, then the 30 s preset
    python benchmarks/bench_contact.py --t-final 0.5    # only 0.5 s of the preset
    python benchmarks/bench_contact.py --quick          # smoke mode (few rounds, 0.02 s)
    python benchmarks/bench_contact.py --json c.json    # also write every number as JSON

What is measured:

* ``flow_lcp`` (53) and ``impact_lcp`` (58) of :mod:`snake_pin.contact.model` on the
  ``liljeback2010`` robot (N = 10) on the isotropic Coulomb ground (mu = 0.3), at VIII-B's
  initial shape with a seeded random velocity, for m = 1, 3 and 5 links in contact (sides
  +-1 seeded), each timed interleaved with a bare ``pin.aba`` on the same Pinocchio model
  (:func:`benchmarks.timing.interleaved_cost`). The flow LCP is timed as the right-hand
  side calls it (no P-matrix test, the last support as its guess) and with the P-matrix
  test the accepted steps add.
* One right-hand side of the hybrid plant as ``simulate`` calls it (the preset's
  obstacle-aided controller's compiled law, the fused path of
  :mod:`snake_pin.contact.hybrid`: one compiled call before Pinocchio's crba and
  nonLinearEffects and one after), for the same m.
* ``snake-pin simulate --scenario liljeback2010-structured``'s run, in this process, for
  ``--t-final`` simulated seconds: wall and CPU time, right-hand sides, impacts, and the
  wall per simulated second. Target (issue 19): the 30 s run in under 10 s on the 2-core
  machine.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from benchmarks.timing import interleaved_cost  # noqa: E402

#: The issue's target: wall time of the 30 s structured preset [s].
TARGET_WALL_S = 10.0
#: Numbers of links in contact timed.
CONTACTS = (1, 3, 5)
#: The obstacle friction coefficient of VIII-B [-].
MU_O = 0.2
#: The preset timed.
PRESET = "liljeback2010-structured"
SEED = 3


def _plant_and_state():
    """The preset's plant and its start, with a seeded random velocity [m/s, rad/s]."""
    from snake_control.config import build_run
    from snake_control.config.scenarios import scenario

    built = build_run(scenario(PRESET))
    rng = np.random.default_rng(SEED)
    xdot = 0.2 * rng.standard_normal(built.plant.layout.size)
    return built, built.x0, xdot


def lcp_costs(rounds: int, target_s: float) -> list[dict]:
    """Cost of one flow LCP and one impact LCP per number of contacts m [s, aba]."""
    from snake_control.config.scenarios import scenario
    from snake_pin.contact.hybrid import _HybridRHS
    from snake_pin.contact.model import flow_lcp, impact_lcp

    built, x, xdot = _plant_and_state()
    plant = built.plant
    rhs = _HybridRHS(plant, built.controller, scenario(PRESET).obstacles.build())
    y = np.concatenate([x, xdot, built.controller.initial_state()])
    q, v = plant.to_pinocchio(x, xdot)
    data = pin.Data(plant.model)
    tau_v = np.zeros(plant.model.nv)

    def aba():
        return pin.aba(plant.model, data, q, v, tau_v)

    rng = np.random.default_rng(SEED)
    tau = 0.5 * rng.standard_normal(plant.n_joints)  # [N m]
    rows = []
    for m in CONTACTS:
        alpha = np.zeros(plant.n_links, dtype=np.int8)
        links = rng.choice(plant.n_links, size=m, replace=False)
        alpha[links] = rng.choice((-1, 1), size=m)
        first = flow_lcp(plant, x, xdot, tau, alpha, MU_O, check_p=False, friction_eps=1e-3)
        guess = np.zeros(plant.n_links, dtype=bool)
        guess[first.links[first.lam > 0]] = True  # the last support, as the loop keeps it

        def flow(check_p=False, alpha=alpha, guess=guess):
            return flow_lcp(plant, x, xdot, tau, alpha, MU_O, check_p=check_p,
                            friction_eps=1e-3, guess=guess)  # fmt: skip

        def impact(alpha=alpha):
            return impact_lcp(plant, x, xdot, alpha)

        def right_hand_side(alpha=alpha):
            rhs.alpha[:] = alpha
            return rhs(0.0, y)

        costs = {
            "hybrid_rhs": interleaved_cost(right_hand_side, aba, rounds, target_s),
            "flow_lcp": interleaved_cost(flow, aba, rounds, target_s),
            "flow_lcp_p_matrix_test": interleaved_cost(lambda: flow(True), aba, rounds, target_s),
            "impact_lcp": interleaved_cost(impact, aba, rounds, target_s),
        }
        rows.append({"m": m, **{k: c.as_dict() for k, c in costs.items()}})
    return rows


def preset_run(t_final: float) -> dict:
    """The preset's run for ``t_final`` [s]: wall, CPU, evaluations, impacts, status."""
    from snake_control.config import build_run
    from snake_control.config.scenarios import scenario
    from snake_pin.errors import SnakePinError

    config = scenario(PRESET).replace({"solver.t_final": t_final})
    built = build_run(config)
    wall, cpu = time.perf_counter(), time.process_time()
    status, n_rhs, n_impacts, reached = "ok", None, None, t_final
    try:
        traj = built.simulate()
        n_rhs, n_impacts = traj.meta.n_rhs, traj.contact.n_impacts
    except SnakePinError as exc:  # e.g. the two-sided contact at 9.76 s of the 30 s run
        status = f"{type(exc).__name__}: {exc}"
        reached = getattr(exc, "t", None)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return {
        "t_final_s": t_final,
        "reached_t_s": reached,
        "status": status,
        "wall_s": wall,
        "cpu_s": cpu,
        "n_rhs": n_rhs,
        "n_impacts": n_impacts,
        "wall_per_simulated_s": wall / t_final,
        "target_30s_wall_s": TARGET_WALL_S,
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
    }


def format_lcp_table(rows: list[dict]) -> str:
    lines = [
        "| m | aba [us] | flow LCP [aba] | + P-matrix test [aba] | impact LCP [aba] "
        "| flow LCP [us] | hybrid RHS [aba] | hybrid RHS [us] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['m']} | {1e6 * r['flow_lcp']['aba_seconds']:.2f} "
            f"| {r['flow_lcp']['aba_ratio']:.0f} | {r['flow_lcp_p_matrix_test']['aba_ratio']:.0f} "
            f"| {r['impact_lcp']['aba_ratio']:.0f} | {1e6 * r['flow_lcp']['seconds']:.0f} "
            f"| {r['hybrid_rhs']['aba_ratio']:.1f} | {1e6 * r['hybrid_rhs']['seconds']:.1f} |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="smoke mode: few rounds, 0.02 s")
    parser.add_argument("--t-final", type=float, help="simulated time of the preset run [s]")
    parser.add_argument("--rounds", type=int, help="timing rounds per function")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the results as JSON")
    args = parser.parse_args(argv)
    t_final = args.t_final or (0.02 if args.quick else 30.0)
    if not (t_final > 0 and math.isfinite(t_final)):
        parser.error(f"--t-final must be a positive number of seconds, got {t_final}")
    rounds = args.rounds or (3 if args.quick else 15)
    target_s = 0.002 if args.quick else 0.01

    result = {"lcp": lcp_costs(rounds, target_s)}
    print("One LCP of the hybrid plant (median over rounds; [aba] = bare pin.aba, same run):\n")
    print(format_lcp_table(result["lcp"]))
    run = result["run"] = preset_run(t_final)
    print(
        f"\n{PRESET} for {t_final:g} s: {run['status']}; wall {run['wall_s']:.1f} s, "
        f"CPU {run['cpu_s']:.1f} s, {run['n_rhs']} right-hand sides, {run['n_impacts']} "
        f"impacts; {run['wall_per_simulated_s']:.1f} s of wall per simulated second "
        f"(the 30 s run at this rate: {30 * run['wall_per_simulated_s']:.0f} s; "
        f"target {TARGET_WALL_S:g} s)"
    )
    if args.json:
        tmp = args.json.with_name(args.json.name + ".tmp")
        tmp.write_text(json.dumps(result, indent=2, default=str), encoding="utf-8")
        os.replace(tmp, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
