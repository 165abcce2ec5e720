"""The ``snake-pin`` command line: write URDFs, inspect snakes, simulate and replay.

Subcommands::

    snake-pin urdf      write the URDF of a shipped design or of a design given on the line
    snake-pin info      what a URDF (or a shipped design) loads as
    snake-pin simulate  run the paper's path-following controller; trajectory, figures, summary
    snake-pin show      replay a trajectory in meshcat, or export it as one HTML file

This module is the composition root of the project: the only place in
``snake_pin`` allowed to import the ``snake_control`` package (``snake_control`` imports
``snake_pin``; the library itself never imports ``snake_control``). ``snake_control`` is
imported lazily, inside the subcommands that need it.

Errors are reported as one line ``snake-pin: error: <message>`` on stderr, with
exit status 2 for usage errors (bad or missing options), 1 for everything else
(a URDF that is not a planar snake, a missing file, a diverged simulation) and
130 on Ctrl-C; never a traceback.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import re
import sys
import textwrap
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np

from .design import SnakeDesign
from .designs import SHIPPED_DESIGNS, get_design
from .dynamics import Snake
from .errors import (
    CLIError,
    DesignError,
    FrictionError,
    MeshError,
    OptionalDependencyError,
    SnakePinError,
)
from .simulation import DEFAULT_ATOL, DEFAULT_METHOD, DEFAULT_RTOL
from .urdf import urdf_string

__all__ = ["main", "build_parser"]

PROG = "snake-pin"


_SOLVERS = ("LSODA", "RK45", "DOP853", "Radau", "BDF")


# ----------------------------------------------------------------------------
# argparse plumbing
# ----------------------------------------------------------------------------
class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are ONE line ``snake-pin: error: ...`` (exit 2)."""

    def error(self, message):  # noqa: D401  (argparse API)
        hint = f" (see '{self.prog} --help')"
        self.exit(2, f"{PROG}: error: {_one_line(message)}{hint}\n")


class _Formatter(argparse.RawDescriptionHelpFormatter):
    def __init__(self, prog):
        super().__init__(prog, max_help_position=30, width=100)


def _one_line(message) -> str:
    return " ".join(str(message).split()) or "unknown error"


def _number(text: str) -> float:
    """argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _positive(text: str) -> float:
    """argparse type: a finite number > 0."""
    value = _number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def _nonnegative(text: str) -> float:
    """argparse type: a finite number >= 0."""
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value


def _count(text: str) -> int:
    """argparse type: an integer (the design checks >= 2)."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def _count_workers(text: str) -> int:
    """argparse type: a number of workers >= 1."""
    value = _count(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text!r}")
    return value


def _per_link(text: str):
    """argparse type: one number, or a comma-separated list (one per link, tail first)."""
    items = [s.strip() for s in text.split(",")]
    try:
        values = [float(s) for s in items]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a number or a comma-separated list of numbers (one per link, tail "
            f"first), got {text!r}"
        ) from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"values must be finite, got {text!r}")
    return values[0] if len(values) == 1 else tuple(values)


def _pair(text: str) -> tuple[float, float]:
    """argparse type: two comma-separated numbers X,Y."""
    items = text.split(",")
    if len(items) != 2:
        raise argparse.ArgumentTypeError(f"expected two numbers X,Y, got {text!r}")
    try:
        x, y = (_number(s.strip()) for s in items)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"expected two numbers X,Y, got {text!r}") from None
    return (x, y)


def _shipped_list() -> str:
    return ", ".join(sorted(SHIPPED_DESIGNS))


# ----------------------------------------------------------------------------
# loading snakes
# ----------------------------------------------------------------------------
def _friction_hint(exc: FrictionError) -> FrictionError:
    text = str(exc).replace("pass c_t=... and c_n=...", "pass --c-t and --c-n")
    return FrictionError(text)


def _from_urdf(path, c_t=None, c_n=None, head: str = "tip") -> Snake:
    try:
        return Snake.from_urdf(path, c_t=c_t, c_n=c_n, head=head)
    except FrictionError as exc:
        raise _friction_hint(exc) from None


def _check_urdf_only(args, what: str) -> None:
    given = [
        opt
        for opt, value in (("--c-t", args.c_t), ("--c-n", args.c_n), ("--head", args.head))
        if value is not None
    ]
    if given:
        verb = "applies" if len(given) == 1 else "apply"
        raise CLIError(
            f"{'/'.join(given)} {verb} to a URDF file only, not to the shipped design {what!r} "
            f"(write its URDF with '{PROG} urdf --design {what} -o FILE' and edit it, or use "
            f"'{PROG} urdf --n-links ...')"
        )


def _looks_like_name(text: str) -> bool:
    return os.sep not in text and "/" not in text and not text.lower().endswith(".urdf")


def _load_snake(args, need_friction: bool = True) -> Snake:
    """The snake of ``--design NAME`` or ``--urdf PATH [--c-t --c-n --head]``.

    With ``need_friction=False`` (a replay) a URDF without friction loads with zero friction.
    """
    if args.design is not None:
        _check_urdf_only(args, args.design)
        return Snake.from_design(get_design(args.design))
    # an absolute path, so that 'show' finds the file from any working directory
    path = Path(args.urdf).resolve()
    head = args.head or "tip"
    try:
        return _from_urdf(path, c_t=args.c_t, c_n=args.c_n, head=head)
    except FrictionError:
        if need_friction or args.c_t is not None or args.c_n is not None:
            raise
        return Snake.from_urdf(path, c_t=0.0, c_n=0.0, head=head)


# ----------------------------------------------------------------------------
# snake-pin urdf
# ----------------------------------------------------------------------------
_DESIGN_OPTIONS = ("n_links", "link_length", "link_mass", "link_inertia", "c_t", "c_n", "name")
_DESIGN_OPTIONS += ("visual", "link_width")


def _option(field: str) -> str:
    return "--" + field.replace("_", "-")


def _command_line_design(args) -> SnakeDesign:
    required = ("link_length", "link_mass", "link_inertia")
    missing = [_option(f) for f in required if getattr(args, f) is None]
    if missing:
        raise CLIError(
            f"a design on the command line needs {', '.join(missing)} (or use --design NAME; "
            f"shipped: {_shipped_list()})"
        )
    n_links = args.n_links
    if n_links is None:
        lengths = {
            len(v)
            for v in (getattr(args, f) for f in required + ("c_t", "c_n"))
            if isinstance(v, tuple)
        }
        if not lengths:
            raise CLIError("give --n-links N (every per-link option is one number)")
        if len(lengths) != 1:
            raise CLIError(
                "give --n-links N (the per-link lists have different lengths: "
                f"{', '.join(str(n) for n in sorted(lengths))})"
            )
        n_links = lengths.pop()
    params = {f: getattr(args, f) for f in _DESIGN_OPTIONS if getattr(args, f) is not None}
    params["n_links"] = n_links
    try:
        return SnakeDesign(**params)
    except DesignError as exc:
        value = exc.value
        if isinstance(value, tuple):
            value = ",".join(f"{v:g}" for v in value)
        raise CLIError(f"{_option(exc.field)}: {_reason(exc)}, got {value}") from None


def _reason(exc: DesignError) -> str:
    text = str(exc)
    head = f"invalid {exc.field}={exc.value!r}: "
    return text[len(head) :] if text.startswith(head) else text


def cmd_urdf(args) -> int:
    if args.list:
        rows = [("name", "links", "length [m]", "mass [kg]", "uniform", "robot name")]
        for key in sorted(SHIPPED_DESIGNS):
            d = SHIPPED_DESIGNS[key]
            rows.append(
                (
                    key,
                    str(d.n_links),
                    f"{d.total_length:.4g}",
                    f"{d.total_mass:.4g}",
                    "yes" if d.is_uniform else "no",
                    d.name,
                )
            )
        print(_table(rows))
        return 0
    custom = [_option(f) for f in _DESIGN_OPTIONS if getattr(args, f) is not None]
    if args.design is not None:
        if custom:
            raise CLIError(f"--design cannot be combined with {', '.join(custom)}")
        design = get_design(args.design)
    elif custom:
        design = _command_line_design(args)
    else:
        raise CLIError(
            "give --design NAME (shipped: "
            f"{_shipped_list()}) or a design with --n-links, --link-length, --link-mass and "
            "--link-inertia (or --list)"
        )
    text = urdf_string(design)
    if args.output is None:
        sys.stdout.write(text)
        return 0
    Path(args.output).write_text(text, encoding="utf-8")
    print(
        f"wrote {args.output} ({design.name}: {design.n_links} links, "
        f"{design.total_mass:.4g} kg, {design.total_length:.4g} m)"
    )
    return 0


# ----------------------------------------------------------------------------
# snake-pin info
# ----------------------------------------------------------------------------
def _table(rows) -> str:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join(
        "  ".join(
            c.ljust(w) if i == 0 or not _numeric(c) else c.rjust(w)
            for i, (c, w) in enumerate(zip(row, widths, strict=True))
        ).rstrip()
        for row in rows
    )


def _numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _robot_name(snake: Snake) -> str | None:
    if snake.design is not None:
        return snake.design.name
    try:
        return ET.fromstring(snake.snake_model.urdf_text).get("name")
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
    joints = [
        {
            "index": i + 1,
            "name": name,
            "tail_side_link": snake.link_names[i],
            "head_side_link": snake.link_names[i + 1],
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
        "head_is_urdf_root": bool(snake.snake_model.head_is_root),
        "total_mass_kg": snake.total_mass,
        "total_length_m": float(np.sum(snake.link_lengths)),
        "beta_straight": [float(b) for b in pl.beta],
        "sum_beta_straight": float(pl.sum_beta),
    }


def cmd_info(args) -> int:
    target = args.target
    if not Path(target).exists() and _looks_like_name(target):
        if target not in SHIPPED_DESIGNS:
            raise CLIError(
                f"{target!r} is neither a file nor a shipped design; shipped designs: "
                f"{_shipped_list()}"
            )
        _check_urdf_only(args, target)
        snake = Snake.from_design(get_design(target))
    else:
        snake = _from_urdf(target, c_t=args.c_t, c_n=args.c_n, head=args.head or "tip")
    info = snake_info(snake)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"source:     {info['source']}")
    if info["robot_name"]:
        print(f"robot:      {info['robot_name']}")
    print(f"links:      {info['n_links']} (tail first; head link {info['head_link']!r})")
    rows = [("#", "link", "length [m]", "mass [kg]", "inertia [kg m^2]", "c_t [N s/m]")]
    rows[0] += ("c_n [N s/m]",)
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
    print(_indent(_table(rows)))
    print(f"joints:     {info['n_joints']} (joint i between links i and i+1)")
    rows = [("#", "joint", "tail-side link", "head-side link")]
    for joint in info["joints"]:
        rows.append(
            (str(joint["index"]), joint["name"], joint["tail_side_link"], joint["head_side_link"])
        )
    print(_indent(_table(rows)))
    print(
        f"head link:  {info['head_link']}" + (" (URDF root)" if info["head_is_urdf_root"] else "")
    )
    print(f"total mass: {info['total_mass_kg']:.6g} kg")
    print(f"length:     {info['total_length_m']:.6g} m (straight)")
    print(
        f"sum(beta):  {info['sum_beta_straight']:.6g} at the straight shape "
        f"(beta = {', '.join(f'{b:.4g}' for b in info['beta_straight'])})"
    )
    return 0


def _indent(text: str, prefix: str = "  ") -> str:
    return "\n".join(prefix + line for line in text.splitlines())


# ----------------------------------------------------------------------------
# snake-pin simulate
# ----------------------------------------------------------------------------
def run_summary(traj, controller) -> dict:
    """summary.json of a path-following run (snake_control.metrics.run_summary)."""
    from snake_control import scenario
    from snake_control.metrics import run_summary as summary_of

    return summary_of(
        traj, controller, joint_settle=scenario.JOINT_SETTLE, head_settle=scenario.HEAD_SETTLE
    )


def _json_safe(value):
    """``value`` with NaN -> null and +-inf -> "inf"/"-inf": strict JSON, no NaN/Infinity."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def _import_control():
    """This project's controllers (``snake_control``, the folder ``control/``)."""
    try:
        import snake_control
        from snake_control.figures import plot_paper_figures
    except ImportError as exc:
        raise CLIError(
            f"cannot import the controllers of this project ({exc}); reinstall snake-pin"
        ) from None
    return snake_control, plot_paper_figures


def cmd_simulate(args) -> int:
    from .simulation import simulate

    control, plot_paper_figures = _import_control()
    if importlib.util.find_spec("matplotlib") is None:  # fail before the run, not after it
        raise OptionalDependencyError("matplotlib", "plot")

    snake = _load_snake(args)
    controller = control.PathFollowingController(
        snake.n_links,
        gait=control.LateralUndulation(
            alpha=math.radians(args.alpha), omega=args.omega, delta=math.radians(args.delta)
        ),
        tracking=control.JointTracking(k_p=args.k_p, k_d=args.k_d),
        heading=control.HeadingController(k_theta_p=args.k_theta_p, k_theta_d=args.k_theta_d),
        guidance=control.LOSGuidance(look_ahead=args.look_ahead),
    )
    x0 = snake.straight_state(theta_n=args.theta0, p=args.p0)
    xdot0 = np.zeros(snake.layout.size)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)  # fail before a long run, not after it
    progress = not args.no_progress
    solver = {"method": args.method}
    if args.rtol is not None:
        solver["rtol"] = args.rtol
    if args.atol is not None:
        solver["atol"] = args.atol
    print(
        f"simulating {snake.source} ({snake.n_links} links) for {args.t_final:g} s ...",
        file=sys.stderr,
    )
    try:
        traj = simulate(
            snake,
            controller,
            x0,
            xdot0,
            args.t_final,
            dt_sample=args.dt_sample,
            progress=progress,
            **solver,
        )
    except KeyboardInterrupt:
        if progress:
            sys.stderr.write("\n")
        raise
    traj.meta["initial_state"] = {
        "theta_n_rad": args.theta0,
        "p_m": list(args.p0),
        "x0": x0.tolist(),
        "xdot0": xdot0.tolist(),
    }
    traj_path = traj.save(out / "trajectory.npz")
    summary = run_summary(traj, controller)
    summary_path = out / "summary.json"
    summary_path.write_text(
        json.dumps(_json_safe(summary), indent=2, allow_nan=False) + "\n", encoding="utf-8"
    )
    figures = plot_paper_figures(traj, out)
    print(
        f"simulated {args.t_final:g} s in {traj.meta['wall_time']:.1f} s "
        f"({traj.meta['n_rhs']} right-hand-side evaluations)"
    )
    from snake_control.metrics import summary_lines

    print("\n".join(summary_lines(summary)))
    print(f"wrote {traj_path}, {summary_path} and {', '.join(p.name for p in figures)}")
    return 0


# ----------------------------------------------------------------------------
# snake-pin show
# ----------------------------------------------------------------------------
def _load_trajectory(path: str):
    from .simulation import Trajectory

    p = Path(path)
    if not p.is_file():
        raise CLIError(f"cannot read trajectory {path}: no such file")
    if not zipfile.is_zipfile(p):
        raise CLIError(
            f"cannot read trajectory {path}: not an .npz archive (write one with "
            f"'{PROG} simulate ... --out DIR')"
        )
    try:
        with np.load(p, allow_pickle=False) as data:
            missing = [k for k in ("t", "x", "xdot", "z", "meta") if k not in data.files]
        if missing:
            raise CLIError(f"{path} is not a snake-pin trajectory (it lacks {', '.join(missing)})")
        return Trajectory.load(p)
    except (zipfile.BadZipFile, EOFError) as exc:
        raise CLIError(f"cannot read trajectory {path}: {exc}") from None


def _infer_snake(traj, path: str) -> tuple[Snake, str]:
    """The snake a trajectory was simulated with, from its meta (or CLIError)."""
    meta = traj.meta if isinstance(traj.meta, dict) else {}
    snake_meta = meta.get("snake") if isinstance(meta.get("snake"), dict) else {}
    source = snake_meta.get("source")
    names = snake_meta.get("link_names")
    ask = f"pass --design NAME (shipped: {_shipped_list()}) or --urdf PATH"
    if not isinstance(source, str):
        raise CLIError(f"{path} does not say which snake it was simulated with; {ask}")
    match = re.fullmatch(r"<design (.+)>", source)
    if match:
        for design in SHIPPED_DESIGNS.values():
            if design.name == match.group(1):
                return Snake.from_design(design), f"shipped design {match.group(1)}"
        raise CLIError(
            f"{path} was simulated with the design {match.group(1)!r}, which is not shipped; {ask}"
        )
    if not Path(source).is_file():
        raise CLIError(f"{path} was simulated with the URDF {source}, which is not found; {ask}")
    for head in ("tip", "root"):
        try:
            snake = Snake.from_urdf(source, head=head)
        except FrictionError:  # friction does not matter for a replay
            snake = Snake.from_urdf(source, c_t=0.0, c_n=0.0, head=head)
        if names is None or list(snake.link_names) == list(names):
            return snake, source
    raise CLIError(f"the links of {source} no longer match those in {path}; {ask}")


def _path_line(traj):
    """(point, direction, length) of the guidance path, covering the CM motion [m]."""
    guidance = traj.meta.get("controller", {}).get("guidance", {}) if traj.meta else {}
    point = np.asarray(guidance.get("point", (0.0, 0.0)), dtype=float)
    direction = np.asarray(guidance.get("direction", (1.0, 0.0)), dtype=float)
    direction = direction / np.linalg.norm(direction)
    n = traj.n_links
    p = traj.x[:, n : n + 2]  # x = [q_1..q_{N-1}, theta_N, p_x, p_y]
    along = (p - point) @ direction
    lo, hi = float(along.min()) - 2.0, float(along.max()) + 2.0
    centre = point + 0.5 * (lo + hi) * direction
    return tuple(centre), tuple(direction), hi - lo


def cmd_show(args) -> int:
    traj = _load_trajectory(args.trajectory)
    if args.design is not None or args.urdf is not None:
        snake = _load_snake(args, need_friction=False)
        label = args.design if args.design is not None else str(args.urdf)
    else:
        snake, label = _infer_snake(traj, args.trajectory)
    if snake.n_links != traj.n_links:
        raise CLIError(
            f"{args.trajectory} is of a {traj.n_links}-link snake, "
            f"{label} has {snake.n_links} links"
        )
    theta_ref = traj.signals.get("theta_ref")
    point, direction, length = _path_line(traj)
    try:
        return _show(args, snake, traj, label, theta_ref, (point, direction, length))
    except MeshError as exc:
        text = str(exc).replace("pass package_dirs=[...]", "pass --package-dir DIR")
        raise MeshError(text, name=exc.name) from None


def _show(args, snake, traj, label, theta_ref, path_line) -> int:
    from .viz import SnakeViewer, export_html, wait_for_browser

    point, direction, length = path_line
    if args.html is not None:
        path = export_html(
            snake,
            traj.t,
            traj.x,
            args.html,
            fps=args.fps,
            theta_ref=theta_ref,
            path_line=(point, direction),
            speed=args.speed,
            path_length=length,
            package_dirs=args.package_dir,
            title=f"snake-pin replay: {Path(args.trajectory).name}",
        )
        print(
            f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB; {label}, "
            f"{traj.t[-1] - traj.t[0]:g} s at speed {args.speed:g})"
        )
        return 0
    with SnakeViewer(snake, package_dirs=args.package_dir) as viewer:
        viewer.draw_path(point, direction, length=length)
        viewer.draw_cm_trace(traj.x)
        viewer.display(traj.x[0])
        wait_for_browser(viewer, timeout=args.wait)
        duration = (traj.t[-1] - traj.t[0]) / args.speed
        print(f"replaying {label}: {duration:.1f} s at speed {args.speed:g} (Ctrl-C stops)")
        viewer.play(traj.t, traj.x, speed=args.speed, theta_ref=theta_ref, fps=args.fps)
        print("replay finished")
        wait_for_browser(viewer, timeout=None)
    return 0


def cmd_sweep(args) -> int:
    from snake_control.experiments import run_sweep_file

    return run_sweep_file(
        args.sweep,
        args.out,
        workers=args.workers,
        executor=args.executor,
        resume=not args.no_resume,
        quiet=args.quiet,
    )


# ----------------------------------------------------------------------------
# the parser
# ----------------------------------------------------------------------------
_SWEEP_EPILOG = f"""\
The TOML file has [sweep] (name, description), [base] (parameters shared by all
runs: any field of snake_control.experiments.RunSpec, or alpha_deg, delta_deg,
theta_n0_deg), [grid] (axes: lists of values; "k_theta_p,k_theta_d" sets both
together) and [[runs]] (explicit runs). Finished runs are appended to
OUT/<name>.csv as they end; running again skips them unless --no-resume.
Exit status 1 if a run failed (its row records why).

examples:
  {PROG} sweep examples/sweeps/small.toml --out sweeps/
  {PROG} sweep examples/sweeps/head_gain.toml --out sweeps/ --workers 2
"""

_MAIN_EPILOG = f"""\
examples:
  {PROG} urdf --list
  {PROG} urdf --design tapered6 -o tapered6.urdf
  {PROG} info tapered6.urdf
  {PROG} simulate --design tapered6 --t-final 60 --out runs/tapered6
  {PROG} show runs/tapered6/trajectory.npz --html runs/tapered6/replay.html
  {PROG} sweep examples/sweeps/small.toml --out sweeps/

'{PROG} COMMAND --help' describes each command. Errors are one line on stderr; exit
status 2 for usage errors, 1 for any other error, 130 when interrupted (Ctrl-C).
"""

_URDF_EPILOG = f"""\
Per-link options take one number (every link) or a comma-separated list with one
number per link, tail (link 1) first. Write negative values as --opt=-X.

examples:
  {PROG} urdf --list
  {PROG} urdf --design paper -o paper.urdf
  {PROG} urdf --n-links 6 --link-length 0.14 --link-mass 0.3 --link-inertia 0.0016 \\
      --c-t 1 --c-n 10 --name mysnake -o mysnake.urdf
  {PROG} urdf --link-length 0.1,0.12,0.14 --link-mass 0.2,0.3,0.4 --link-inertia 0.001 \\
      --name three > three.urdf      # --n-links inferred from the lists
"""

_INFO_EPILOG = f"""\
TARGET is a URDF file or the name of a shipped design ({_shipped_list()}).
sum(beta) is sum_i beta_i of the partial linearisation (16) at the straight shape,
zero velocity (Theorem I's matrix A_hat (42) is Hurwitz only when sum(beta) < -1).

examples:
  {PROG} info urdf/paper.urdf
  {PROG} info tapered6 --json
  {PROG} info double_pendulum.urdf --c-t 1 --c-n 1
  {PROG} info my_snake.urdf --head root --c-t 1 --c-n 10
"""

_SIMULATE_EPILOG = f"""\
Runs the path-following controller of Rezapour et al. (2014): lateral undulation
gait (23), joint tracking (24), dynamic heading compensator (29)/(32) and LOS guidance
(26) towards the path p_y = 0 (the world x-axis), from the straight snake at rest with
head angle --theta0 and CM --p0. The defaults are the paper's Section VI parameters.

Writes into DIR: trajectory.npz (replay it with '{PROG} show'), summary.json (measured
errors, convergence, speed, sum(beta) range, solver statistics) and the paper's
Figures 3-7 as PNG: fig3_compensator.png, fig4_joints.png, fig5_link_angles.png,
fig6_head_angle.png, fig7_path.png.

examples:
  {PROG} simulate --design paper --out results/paper             # Section VI, 400 s
  {PROG} simulate --design tapered6 --t-final 60 --out runs/tapered6
  {PROG} simulate --urdf my_snake.urdf --c-t 1 --c-n 10 --k-theta-p 50 --k-theta-d 50 \\
      --p0=0,-2 --theta0 0 --t-final 100 --out runs/mine
"""

_SHOW_EPILOG = f"""\
Without --design/--urdf the snake is taken from the trajectory: a shipped design or
the URDF file it was simulated with (if that file still exists). Without --html a
meshcat server is started and its URL printed; the replay starts once Enter is
pressed (interactive terminal) or after --wait seconds; with no interactive input
and no --wait it starts at once. A replay lasts (simulated time) / --speed.

examples:
  {PROG} show runs/tapered6/trajectory.npz --speed 5
  {PROG} show runs/tapered6/trajectory.npz --html replay.html --speed 10
  {PROG} show run.npz --urdf my_snake.urdf --wait 10
  {PROG} show run.npz --package-dir /opt/ros/share --html replay.html
"""


def _add_urdf_source(parser, required: bool) -> None:
    group = parser.add_argument_group("snake")
    src = group.add_mutually_exclusive_group(required=required)
    src.add_argument("--design", metavar="NAME", help=f"a shipped design ({_shipped_list()})")
    src.add_argument("--urdf", metavar="PATH", help="a URDF file of a planar snake")
    _add_friction(group, "with --urdf: ")


def _add_friction(group, prefix: str) -> None:
    group.add_argument(
        "--c-t",
        type=_per_link,
        metavar="C",
        help=f"{prefix}tangential friction [N s/m], one or one per link (tail first); "
        "overrides the URDF's <viscous_friction>",
    )
    group.add_argument(
        "--c-n",
        type=_per_link,
        metavar="C",
        help=f"{prefix}normal friction [N s/m], likewise",
    )
    group.add_argument(
        "--head",
        choices=("tip", "root"),
        help=f"{prefix}which end of the URDF chain is the head: the tip (default) or the root",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of ``snake-pin`` (its subcommands set ``func``)."""
    from snake_control import scenario as sc

    from . import __version__

    parser = _Parser(
        prog=PROG,
        description="Planar snake robots on Pinocchio and the path-following controller of "
        "Rezapour et al. (2014).",
        epilog=_MAIN_EPILOG,
        formatter_class=_Formatter,
        allow_abbrev=False,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    def add(name, help, epilog, description):
        return sub.add_parser(
            name,
            help=help,
            description=textwrap.fill(description, width=88),
            epilog=epilog,
            formatter_class=_Formatter,
            allow_abbrev=False,
        )

    # -- urdf --
    p = add(
        "urdf",
        "write the URDF of a shipped design or of a design given on the command line",
        _URDF_EPILOG,
        "Write the URDF (with its <viscous_friction> elements) of a shipped design or of a "
        "design given on the command line, to FILE or to standard output.",
    )
    p.add_argument("--list", action="store_true", help="list the shipped designs and exit")
    p.add_argument("--design", metavar="NAME", help=f"a shipped design ({_shipped_list()})")
    p.add_argument("-o", "--output", metavar="FILE", help="output file (default: standard output)")
    g = p.add_argument_group("a design on the command line (instead of --design)")
    g.add_argument(
        "--n-links",
        type=_count,
        metavar="N",
        help="number of links N >= 2 (default: from the lists)",
    )
    g.add_argument("--link-length", type=_per_link, metavar="L", help="link length(s) 2l [m] > 0")
    g.add_argument("--link-mass", type=_per_link, metavar="M", help="link mass(es) [kg] > 0")
    g.add_argument(
        "--link-inertia",
        type=_per_link,
        metavar="J",
        help="link moment(s) of inertia about the CM, normal to the plane [kg m^2] > 0",
    )
    g.add_argument(
        "--c-t", type=_per_link, metavar="C", help="tangential friction [N s/m] >= 0 (default 1)"
    )
    g.add_argument(
        "--c-n", type=_per_link, metavar="C", help="normal friction [N s/m] >= 0 (default 10)"
    )
    g.add_argument("--name", help="robot name in the URDF (default: snake)")
    g.add_argument(
        "--visual", choices=("box", "capsule"), help="visual shape of the links (default: box)"
    )
    g.add_argument(
        "--link-width",
        type=_positive,
        metavar="W",
        help="width of the visual shapes [m] (default: 0.3 x the shortest link)",
    )
    p.set_defaults(func=cmd_urdf)

    # -- info --
    p = add(
        "info",
        "show what a URDF (or a shipped design) loads as",
        _INFO_EPILOG,
        "Load a URDF (or a shipped design) as a planar snake and print its links (length, "
        "mass, inertia, friction), joints, head link, total mass and sum(beta) at the "
        "straight shape; or say in one line why it is not a planar snake.",
    )
    p.add_argument("target", metavar="TARGET", help="URDF file or shipped design name")
    g = p.add_argument_group("URDF options")
    _add_friction(g, "")
    p.add_argument("--json", action="store_true", help="machine-readable JSON output (SI units)")
    p.set_defaults(func=cmd_info)

    # -- simulate --
    p = add(
        "simulate",
        "run the path-following controller; write trajectory, figures and summary",
        _SIMULATE_EPILOG,
        "Simulate the closed loop of a snake under the paper's path-following controller.",
    )
    _add_urdf_source(p, required=True)
    g = p.add_argument_group("gait (23): q_ref_i = alpha sin(omega t + (i-1) delta) + phi_o")
    g.add_argument(
        "--alpha",
        type=_number,
        default=math.degrees(sc.ALPHA),
        metavar="DEG",
        help=f"amplitude [deg] (default {math.degrees(sc.ALPHA):g})",
    )
    g.add_argument(
        "--omega",
        type=_number,
        default=sc.OMEGA,
        metavar="RAD_S",
        help="angular frequency [rad/s] (default pi)",
    )
    g.add_argument(
        "--delta",
        type=_number,
        default=math.degrees(sc.DELTA),
        metavar="DEG",
        help=f"phase shift between joints [deg] (default {math.degrees(sc.DELTA):g})",
    )
    g = p.add_argument_group("gains")
    g.add_argument(
        "--k-p",
        type=_positive,
        default=sc.K_P,
        metavar="K",
        help=f"joint tracking k_p [1/s^2] (default {sc.K_P:g})",
    )
    g.add_argument(
        "--k-d",
        type=_positive,
        default=sc.K_D,
        metavar="K",
        help=f"joint tracking k_d [1/s] (default {sc.K_D:g})",
    )
    g.add_argument(
        "--k-theta-p",
        type=_positive,
        default=sc.K_THETA_P,
        metavar="K",
        help=f"head angle k_theta_p [1/s^2] (default {sc.K_THETA_P:g})",
    )
    g.add_argument(
        "--k-theta-d",
        type=_positive,
        default=sc.K_THETA_D,
        metavar="K",
        help=f"head angle k_theta_d [1/s] (default {sc.K_THETA_D:g})",
    )
    g.add_argument(
        "--look-ahead",
        type=_positive,
        default=sc.LOOK_AHEAD,
        metavar="M",
        help=f"LOS look-ahead distance Delta [m] (default {sc.LOOK_AHEAD:g})",
    )
    g = p.add_argument_group("initial state (straight snake at rest) and run")
    g.add_argument(
        "--theta0",
        type=_number,
        default=sc.THETA_N0,
        metavar="RAD",
        help="initial head angle theta_N [rad] from the x-axis (default pi/2)",
    )
    g.add_argument(
        "--p0",
        type=_pair,
        default=sc.P0,
        metavar="X,Y",
        help="initial CM position [m] (default 0,1; negative: --p0=-1,2)",
    )
    g.add_argument(
        "--t-final",
        type=_positive,
        default=sc.T_FINAL,
        metavar="S",
        help=f"simulated duration [s] (default {sc.T_FINAL:g})",
    )
    g.add_argument(
        "--dt-sample",
        type=_positive,
        default=sc.DT_SAMPLE,
        metavar="S",
        help=f"sampling period of the saved trajectory [s] (default {sc.DT_SAMPLE:g})",
    )
    g.add_argument(
        "--method",
        choices=_SOLVERS,
        default=DEFAULT_METHOD,
        help=f"solve_ivp method (default {DEFAULT_METHOD})",
    )
    g.add_argument("--rtol", type=_positive, help=f"relative tolerance (default {DEFAULT_RTOL:g})")
    g.add_argument("--atol", type=_positive, help=f"absolute tolerance (default {DEFAULT_ATOL:g})")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=cmd_simulate)

    # -- sweep --
    p = add(
        "sweep",
        "run a parameter sweep described by a TOML file; write one CSV table",
        _SWEEP_EPILOG,
        "Run many closed loops (a grid or a list over gains, gait, design, initial state, "
        "duration) sequentially, on local worker processes or on a Dask cluster, and "
        "write one row per run to a CSV table.",
    )
    p.add_argument("sweep", metavar="FILE.toml", help="the sweep description")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--workers",
        type=_count_workers,
        default=1,
        metavar="N",
        help="worker processes (default 1)",
    )
    p.add_argument(
        "--executor",
        choices=("sequential", "processes", "dask"),
        help="default: sequential for 1 worker, processes otherwise",
    )
    p.add_argument("--no-resume", action="store_true", help="rerun finished runs too")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary table")
    p.set_defaults(func=cmd_sweep)

    # -- show --
    p = add(
        "show",
        "replay a trajectory in meshcat, or export it as a self-contained HTML file",
        _SHOW_EPILOG,
        "Replay a trajectory.npz written by 'snake-pin simulate' in a meshcat viewer "
        "(browser), or export it as one HTML file that plays offline.",
    )
    p.add_argument("trajectory", metavar="TRAJECTORY.npz", help="trajectory file")
    _add_urdf_source(p, required=False)
    p.add_argument(
        "--html", metavar="FILE", help="write a self-contained HTML animation instead of a viewer"
    )
    p.add_argument(
        "--package-dir",
        action="append",
        metavar="DIR",
        help="folder where the URDF's meshes (package://, relative paths) are looked up; "
        "repeatable (default: the URDF's folder and its two parents)",
    )
    p.add_argument(
        "--speed",
        type=_positive,
        default=1.0,
        metavar="X",
        help="playback speed, 2 = twice real time (default 1)",
    )
    p.add_argument(
        "--fps", type=_positive, default=30.0, metavar="F", help="frame rate [1/s] (default 30)"
    )
    p.add_argument(
        "--wait",
        type=_nonnegative,
        metavar="SECONDS",
        help="live viewer: wait at most this long for Enter before playing "
        "(default: wait for Enter on a terminal, not at all otherwise)",
    )
    p.set_defaults(func=cmd_show)
    return parser


# ----------------------------------------------------------------------------
# main
# ----------------------------------------------------------------------------
def _os_message(exc: OSError) -> str:
    if exc.filename is not None and exc.strerror:
        return f"{exc.filename}: {exc.strerror}"
    return str(exc)


def main(argv=None) -> int:
    """Run ``snake-pin`` with ``argv`` (default ``sys.argv[1:]``); return the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version or a usage error (already printed)
        return exc.code if isinstance(exc.code, int) else 2
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. 'snake-pin urdf --design paper | head'
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except (SnakePinError, OSError, ValueError) as exc:
        message = _os_message(exc) if isinstance(exc, OSError) else str(exc)
        print(f"{PROG}: error: {_one_line(message)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
