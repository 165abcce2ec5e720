"""``snake-pin info``: what a URDF, a shipped design or ``erd:NAME`` loads as."""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from snake_pin.designs import ERD_PREFIX, SHIPPED_DESIGNS, get_design
from snake_pin.dynamics import Snake
from snake_pin.errors import CLIError

from .common import (
    MAX_URDF_BYTES,
    PROG,
    add_command,
    add_friction_options,
    check_urdf_only,
    from_urdf,
    shipped_list,
    table,
)

__all__ = ["add_parser", "run", "snake_info"]

_EPILOG = f"""\
TARGET is a URDF file (at most {MAX_URDF_BYTES / 1e6:g} MB), the name of a shipped design
({shipped_list()}) or erd:NAME, a URDF of example-robot-data (erd:double_pendulum, ...).
sum(beta) is sum_i beta_i of the partial linearisation (16) at the straight shape,
zero velocity (Theorem I's matrix A_hat (42) is Hurwitz only when sum(beta) < -1).

examples:
  {PROG} info urdf/paper.urdf
  {PROG} info tapered6 --json
  {PROG} info erd:double_pendulum --c-t 1 --c-n 1
  {PROG} info my_snake.urdf --head root --c-t 1 --c-n 10
"""


def _robot_name(snake: Snake) -> str | None:
    if snake.design is not None:
        return snake.design.name
    try:
        return ET.fromstring(snake.chain.urdf_text).get("name")
    except ET.ParseError:
        return None


def snake_info(snake: Snake) -> dict:
    """What ``snake-pin info --json`` prints: the loaded snake's parameters (SI units)."""
    x = snake.straight_state()
    pl = snake.partial_linearization(x, np.zeros(snake.layout.size))
    links = [
        {
            "index": i + 1,
            "name": name,
            "length_m": float(snake.link_lengths[i]),
            "mass_kg": float(snake.link_masses[i]),
            "inertia_kg_m2": float(snake.link_inertias[i]),
            "c_t_N_s_per_m": float(snake.c_t[i]),
            "c_n_N_s_per_m": float(snake.c_n[i]),
        }
        for i, name in enumerate(snake.link_names)
    ]
    limits = [
        [float(v) if np.isfinite(v) else None for v in row] for row in snake.chain.joint_limits
    ]
    joints = [
        {
            "index": i + 1,
            "name": name,
            "tail_side_link": snake.link_names[i],
            "head_side_link": snake.link_names[i + 1],
            "lower_limit_rad": limits[i][0],  # None: no limit (a continuous joint)
            "upper_limit_rad": limits[i][1],
        }
        for i, name in enumerate(snake.joint_names)
    ]
    return {
        "source": snake.source,
        "robot_name": _robot_name(snake),
        "n_links": snake.n_links,
        "n_joints": snake.n_joints,
        "links": links,
        "joints": joints,
        "head_link": snake.head_link,
        "head_is_urdf_root": bool(snake.chain.head_is_root),
        "total_mass_kg": snake.total_mass,
        "total_length_m": float(np.sum(snake.link_lengths)),
        "beta_straight": [float(b) for b in pl.beta],
        "sum_beta_straight": float(pl.sum_beta),
    }


def _looks_like_name(text: str) -> bool:
    return os.sep not in text and "/" not in text and not text.lower().endswith(".urdf")


def _load_target(args) -> Snake:
    target = args.target
    if target.startswith(ERD_PREFIX) or Path(target).exists() or not _looks_like_name(target):
        return from_urdf(target, c_t=args.c_t, c_n=args.c_n, head=args.head or "tip")
    if target not in SHIPPED_DESIGNS:
        raise CLIError(
            f"{target!r} is neither a file, a shipped design ({shipped_list()}) nor "
            f"{ERD_PREFIX}NAME"
        )
    check_urdf_only(args, target)
    return Snake.from_design(get_design(target))


def _print_text(info: dict) -> None:
    print(f"source:     {info['source']}")
    if info["robot_name"]:
        print(f"robot:      {info['robot_name']}")
    print(f"links:      {info['n_links']} (tail first; head link {info['head_link']!r})")
    rows: list[tuple[str, ...]] = [
        ("#", "link", "length [m]", "mass [kg]", "inertia [kg m^2]", "c_t [N s/m]", "c_n [N s/m]")
    ]
    for link in info["links"]:
        rows.append(
            (
                str(link["index"]),
                link["name"],
                f"{link['length_m']:.6g}",
                f"{link['mass_kg']:.6g}",
                f"{link['inertia_kg_m2']:.6g}",
                f"{link['c_t_N_s_per_m']:.6g}",
                f"{link['c_n_N_s_per_m']:.6g}",
            )
        )
    print(_indent(table(rows)))
    print(f"joints:     {info['n_joints']} (joint i between links i and i+1)")
    rows = [("#", "joint", "tail-side link", "head-side link", "limits [rad]")]
    for joint in info["joints"]:
        rows.append(
            (
                str(joint["index"]),
                joint["name"],
                joint["tail_side_link"],
                joint["head_side_link"],
                _limits_text(joint["lower_limit_rad"], joint["upper_limit_rad"]),
            )
        )
    print(_indent(table(rows)))
    if any(j["lower_limit_rad"] is not None for j in info["joints"]):
        print("  (q_i limits in the paper's sign convention; the simulation does not enforce them)")
    root = " (URDF root)" if info["head_is_urdf_root"] else ""
    print(f"head link:  {info['head_link']}{root}")
    print(f"total mass: {info['total_mass_kg']:.6g} kg")
    print(f"length:     {info['total_length_m']:.6g} m (straight)")
    print(
        f"sum(beta):  {info['sum_beta_straight']:.6g} at the straight shape "
        f"(beta = {', '.join(f'{b:.4g}' for b in info['beta_straight'])})"
    )


def _limits_text(lower: float | None, upper: float | None) -> str:
    if lower is None and upper is None:
        return "none"
    ends = ("-inf" if lower is None else f"{lower:.6g}", "inf" if upper is None else f"{upper:.6g}")
    return f"[{ends[0]}, {ends[1]}]"


def _indent(text: str, prefix: str = "  ") -> str:
    return "\n".join(prefix + line for line in text.splitlines())


def run(args) -> int:
    """Print what the target loads as; 0 on success."""
    info = snake_info(_load_target(args))
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        _print_text(info)
    return 0


def add_parser(sub) -> None:
    """Add ``info`` to the subparsers ``sub``."""
    p = add_command(
        sub,
        "info",
        "Load a URDF (or a shipped design) as a planar snake and print its links (length, "
        "mass, inertia, friction), joints (with their limits), head link, total mass and "
        "sum(beta) at the straight shape; or say in one line why it is not a planar snake.",
        _EPILOG,
        run,
    )
    p.add_argument("target", metavar="TARGET", help="URDF file, shipped design name or erd:NAME")
    add_friction_options(p.add_argument_group("URDF options"), "")
    p.add_argument("--json", action="store_true", help="machine-readable JSON output (SI units)")
