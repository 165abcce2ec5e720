"""``snake-pin simulate``: the paper's path-following closed loop; trajectory, summary, figures.

The options become a ``snake_control.config.RunConfig`` (:mod:`.run_config`), built by
``snake_control.config.build_run``, the one builder of a run.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np

from snake_pin.design import SnakeDesign
from snake_pin.designs import get_design
from snake_pin.errors import CLIError, ControllerError, OptionalDependencyError, OutputError
from snake_pin.io import atomic_write_text, check_output
from snake_pin.run_folder import prepare_run_folder, record_outputs

from ..errors import GuidanceError
from .common import MAX_SAMPLES, PROG, add_command, add_snake_source, usage_error
from .design_options import DESIGN_FIELDS, add_design_options, command_line_design, design_flag
from .options import (
    CONTROLLER_OPTIONS,
    ENVIRONMENT_OPTIONS,
    GUIDANCE_OPTIONS,
    MODEL_OPTIONS,
    RUN_OPTIONS,
    SOLVER_OPTIONS,
    add_options,
    values,
)
from .run_config import build

__all__ = ["add_parser", "controller_parts", "design_of", "guidance_of", "run", "run_summary"]

_EPILOG = f"""\
Runs the path-following controller of Rezapour et al. (2014): lateral undulation
gait (23), joint tracking (24), dynamic heading compensator (29)/(32) and LOS guidance
(26) towards --path (default the world x-axis, the paper's), from the straight snake at
rest with head angle --theta0 and CM --p0. The defaults are the paper's Section VI
parameters. At most {MAX_SAMPLES:,} samples are saved: --t-final / --dt-sample <= {MAX_SAMPLES:,}.

paths and guidance (e: signed cross-track error at the closest point, gamma_p: the path's
tangent angle there; a waypoints: path switches segment inside the circle of acceptance):
  {PROG} simulate --design paper --path circle:0,0,2 --p0=0,-2.5 --theta0 0 --out runs/circle
  {PROG} simulate --design paper --path "waypoints:0,0;4,0;4,4;0,4" --look-ahead 1.5 \\
      --accept-radius 0.5 --loop --p0=0,0 --theta0 0 --t-final 300 --out runs/course
  {PROG} simulate --design paper --path "spline:0,0;4,1;8,-1;12,0" --guidance ilos \\
      --sigma 1 --p0=0,0 --theta0 0 --out runs/spline

Writes into DIR (new or empty; see --overwrite): trajectory.npz (replay it with
'{PROG} show'), summary.json (measured errors, convergence, speed, sum(beta) range,
joint limit violations, solver statistics; joint limits are not enforced, a run beyond
them warns on stderr) and the paper's Figures 3-7 as PNG: fig3_compensator.png,
fig4_joints.png, fig5_link_angles.png, fig6_head_angle.png, fig7_path.png.

examples:
  {PROG} simulate --design paper --out results/paper             # Section VI, 400 s
  {PROG} simulate --design tapered6 --t-final 60 --out runs/tapered6
  {PROG} simulate --urdf my_snake.urdf --c-t 1 --c-n 10 --k-theta-p 50 --k-theta-d 50 \\
      --p0=0,-2 --theta0 0 --t-final 100 --out runs/mine
  {PROG} simulate --urdf erd:double_pendulum --c-t 1 --c-n 10 --t-final 20 --out runs/pendulum

environments (the plant's; --c-t/--c-n default to the design's or URDF's friction):
  {PROG} simulate --design paper --environment coulomb --mu-t 0.08 --mu-n 0.5 --eps 1e-3 \\
      --t-final 60 --out runs/coulomb
  {PROG} simulate --design paper --environment water --c-t 0.26 --c-n 8.4 --c-t2 0.26 \\
      --c-n2 8.4 --mu-n-added 0.4 --lambda-2 4.3e-4 --current 0,0.05 --t-final 60 --out runs/water

model error (the controller's model differs from the plant; 1 = exact):
  {PROG} simulate --design paper --model-mass-scale 1.5 --model-c-n-scale 0.5 --out runs/err
  {PROG} simulate --design paper --environment water --c-t 0.26 --c-n 8.4 --current 0,0.05 \\
      --model-environment viscous --out runs/water_viscous_model

a design on the command line (the options of '{PROG} urdf'; with --design NAME, the
shipped design is the base: a uniform one takes another --n-links, any one per-link values):
  {PROG} simulate --design paper --n-links 8 --t-final 60 --out runs/paper8
  {PROG} simulate --n-links 6 --link-length 0.14 --link-mass 0.3 --link-inertia 0.0016 \\
      --t-final 60 --out runs/six

DIR must be empty or new: '--overwrite' first deletes the files of the run that DIR holds
(those its manifest .snake_pin_run lists) and refuses a DIR holding any other file.
"""


#: The design fields of 'snake-pin urdf' that simulate takes (its --c-t/--c-n are the
#: plant environment's friction, defined with its snake source).
_LINK_FIELDS = tuple(f for f in DESIGN_FIELDS if f not in ("c_t", "c_n"))


def design_of(args) -> SnakeDesign:
    """The design of --design NAME and/or the design options (--n-links, --link-*).

    With --design, the shipped design is the base and the options given replace its values
    (a uniform design takes a new --n-links; a non-uniform one needs its per-link values
    anew); without it, --link-length, --link-mass and --link-inertia are required.
    """
    base = get_design(args.design) if args.design is not None else None
    given = [f for f in _LINK_FIELDS if getattr(args, f) is not None]
    if base is not None and not given:
        return base
    return command_line_design(args, _LINK_FIELDS, base)


def _check_source(args) -> None:
    """Usage error unless exactly one snake source: --design and/or a design, or --urdf."""
    given = [design_flag(f) for f in _LINK_FIELDS if getattr(args, f) is not None]
    if args.urdf is not None and given:
        usage_error(args, f"--urdf cannot be combined with {', '.join(given)} (design options)")
    if args.urdf is None and args.design is None and not given:
        usage_error(args, "give --design NAME, --urdf PATH|erd:NAME or a design on the command "
                    "line (--n-links, --link-length, --link-mass, --link-inertia)")  # fmt: skip


def run_summary(traj, controller, joint_limits=None) -> dict:
    """summary.json of a path-following run (snake_control.metrics.run_summary); the joint
    limits [rad] are the plant's (default: those of the controller's model)."""
    from snake_control import scenario
    from snake_control.metrics import run_summary as summary_of

    return summary_of(
        traj,
        controller,
        joint_settle=scenario.JOINT_SETTLE,
        head_settle=scenario.HEAD_SETTLE,
        joint_limits=joint_limits,
    )


def _limit_warning(summary: dict) -> str | None:
    """One line naming the joints that went beyond their URDF limits (None if none did)."""
    over = [v for v in summary["joint_limit_violations"] if v["max_excess_rad"] > 0]
    if not over:
        return None
    worst = ", ".join(
        f"{v['joint']} by {v['max_excess_rad']:.3g} rad for {v['time_outside_s']:.3g} s"
        for v in sorted(over, key=lambda v: -v["max_excess_rad"])[:5]
    )
    more = f" and {len(over) - 5} more" if len(over) > 5 else ""
    return (
        f"warning: {len(over)} joint(s) went beyond their URDF limits, which the simulation "
        f"does not enforce: {worst}{more} (summary.json: joint_limit_violations)"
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


def _figure_files() -> dict:
    from snake_control.figures import FIGURE_FILES

    return FIGURE_FILES


def _obstacle_figure_files() -> tuple[str, ...]:
    from snake_control.obstacle_figures import OBSTACLE_FIGURES

    return tuple(OBSTACLE_FIGURES)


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


def guidance_of(args, x0=None):
    """The guidance law of --guidance/--sigma on the path of --path/--accept-radius/--loop.

    Exits 2 (one line) for an option that does not apply (--sigma without --guidance
    ilos; --accept-radius or --loop without a waypoints: path) and for a start ``x0`` at
    the centre of a circle (where no closest point is defined).
    """
    from snake_control.guidance import IntegralLOS, LOSGuidance
    from snake_control.paths import Circle, Waypoints

    from .options import ACCEPT_RADIUS, ILOS_SIGMA

    g = values(args, GUIDANCE_OPTIONS)
    path = g["path"]
    if g["sigma"] is not None and g["guidance"] != "ilos":
        usage_error(args, f"--sigma applies to --guidance ilos, not to {g['guidance']}")
    if not isinstance(path, Waypoints):
        for flag, given in (("--accept-radius", g["accept_radius"] is not None),
                            ("--loop", g["loop"])):  # fmt: skip
            if given:
                kind = type(path).__name__.lower()
                usage_error(args, f"{flag} applies to a waypoints: path, not to a {kind}")
    else:
        radius = ACCEPT_RADIUS if g["accept_radius"] is None else g["accept_radius"]
        path = dataclasses.replace(path, accept_radius=radius, loop=g["loop"])
    if isinstance(path, Circle) and x0 is not None:
        p = np.asarray(x0)[-2:]
        if np.hypot(*(p - path.center)) < 1e-9 * path.radius:
            usage_error(args, "--p0 is the centre of the circle, where no closest point "
                        "(hence no cross-track error) is defined")  # fmt: skip
    look_ahead = values(args, CONTROLLER_OPTIONS)["look_ahead"]
    try:
        if g["guidance"] == "ilos":
            sigma = ILOS_SIGMA if g["sigma"] is None else g["sigma"]
            return IntegralLOS(look_ahead=look_ahead, integral_gain=sigma, path=path)
        return LOSGuidance(look_ahead=look_ahead, path=path)
    except GuidanceError as exc:
        flag = _GUIDANCE_FLAGS.get(exc.parameter or "", "--look-ahead/--sigma")
        usage_error(args, f"{flag}: {exc}")


#: The option of each parameter a GuidanceError names (``.parameter``).
_GUIDANCE_FLAGS = {"look_ahead": "--look-ahead", "integral_gain": "--sigma", "path": "--path"}


def controller_parts(control, args) -> tuple:
    """(gait, joint tracking, heading law) of the options; a value a law refuses (e.g.
    --omega beyond snake_control.gaits.MAX_OMEGA) is a usage error naming its option."""
    c = values(args, CONTROLLER_OPTIONS)
    parts = (
        ("--alpha/--omega/--delta", control.LateralUndulation,
         {"alpha": c["alpha"], "omega": c["omega"], "delta": c["delta"]}),
        ("--k-p/--k-d/--torque-limit", control.JointTracking,
         {"k_p": c["k_p"], "k_d": c["k_d"], "torque_limit": c["torque_limit"]}),
        ("--k-theta-p/--k-theta-d", control.HeadingController,
         {"k_theta_p": c["k_theta_p"], "k_theta_d": c["k_theta_d"]}),
    )  # fmt: skip
    built = []
    for flags, cls, kwargs in parts:
        try:
            built.append(cls(**kwargs))
        except ControllerError as exc:
            name = exc.parameter
            flag = design_flag(name) if name in kwargs else flags
            usage_error(args, f"{flag}: {exc}")
    return tuple(built)


def _output_folder(folder: str) -> Path:
    """Create ``--out`` and check the files it gets (regular files or new), before the run."""
    from snake_control.figures import FIGURE_FILES

    out = Path(folder)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(
            out, f"cannot create the folder: {exc.strerror or exc}", exc.errno
        ) from None
    for name in ("trajectory.npz", "summary.json", *FIGURE_FILES.values()):
        check_output(out / name)
    return out


def _check_sample_count(args) -> None:
    n = args.t_final / args.dt_sample  # inf when it overflows
    if not (n <= MAX_SAMPLES):
        usage_error(
            args,
            f"--t-final {args.t_final:g} / --dt-sample {args.dt_sample:g} = {n:.3g} samples, "
            f"more than the {MAX_SAMPLES:,} a trajectory may have (a longer --dt-sample or a "
            "shorter --t-final)",
        )


def _obstacle_setting(text: str) -> tuple[str, object]:
    """--set KEY=VALUE: an ``obstacles.*`` leaf and its value (a number when it reads as
    one, true/false a flag, else the text)."""
    import argparse

    key, sep, value = text.partition("=")
    key, value = key.strip(), value.strip()
    if not sep or not key.startswith("obstacles."):
        raise argparse.ArgumentTypeError(f"expected obstacles.KEY=VALUE, got {text!r}")
    if key == "obstacles.pegs":  # X,Y,R;X,Y,R [m]
        try:
            pegs = [tuple(float(v) for v in peg.split(",")) for peg in value.split(";")]
        except ValueError:
            pegs = []
        if not pegs or any(len(peg) != 3 for peg in pegs):
            raise argparse.ArgumentTypeError(
                f"obstacles.pegs takes X,Y,R;X,Y,R;... [m], got {value!r}"
            )
        return key, pegs
    if value.lower() in ("true", "false"):
        return key, value.lower() == "true"
    try:
        return key, float(value)
    except ValueError:
        return key, value


def _write_outputs(out, traj, summary: dict, model_error: dict, plot_paper_figures):
    """Write trajectory.npz, summary.json (with ``model_error``, and an ``obstacles`` part
    for a run among pegs) and the figures (the contact ones too among pegs) into ``out``,
    each listed in the folder's manifest before it is written (an interrupted run's files
    are its own, too). Returns (the summary, the figure paths)."""
    traj_path, summary_path = out / "trajectory.npz", out / "summary.json"
    pegs = traj.contact is not None
    names = [*_figure_files().values(), *(_obstacle_figure_files() if pegs else ())]
    record_outputs(out, [traj_path, summary_path, *(out / f for f in names)])
    traj.save(traj_path)
    summary["model_error"] = model_error
    if pegs:  # --set obstacles.*: the contact figures of the run among the pegs too
        from snake_control.obstacle_metrics import obstacle_summary

        summary["obstacles"] = obstacle_summary(traj)
    atomic_write_text(
        summary_path, json.dumps(_json_safe(summary), indent=2, allow_nan=False) + "\n"
    )
    figures = plot_paper_figures(traj, out)
    if pegs:
        from snake_control.obstacle_figures import plot_obstacle_figures

        figures = [*figures, *plot_obstacle_figures(traj, out)]
    return summary, figures


def run(args) -> int:
    """Simulate, then write trajectory.npz, summary.json and the figures; 0 on success."""
    if args.scenario is not None:
        from .scenario_run import run_scenario

        return run_scenario(args)
    _check_sample_count(args)
    _check_source(args)
    guidance_of(args, (*args.p0,))  # a bad --path/--guidance combination exits 2 at once
    control, plot_paper_figures = _import_control()
    controller_parts(control, args)  # likewise a gain or gait value the laws refuse
    if importlib.util.find_spec("matplotlib") is None:  # fail before the run, not after it
        raise OptionalDependencyError("matplotlib", "plot")
    built, model_error = build(args)  # snake_control.config.build_run of the options
    snake, controller, x0, xdot0 = built.plant, built.controller, built.x0, built.xdot0
    out = _output_folder(args.out)  # fail before a long run, not after it
    prepare_run_folder(out, args.overwrite)
    print(
        f"simulating {snake.source} ({snake.n_links} links) for {args.t_final:g} s ...",
        file=sys.stderr,
    )
    try:
        traj = built.simulate(progress=not args.no_progress)
    except KeyboardInterrupt:
        if not args.no_progress:
            sys.stderr.write("\n")
        raise
    initial = {
        "theta_n_rad": args.theta0,
        "p_m": list(args.p0),
        "x0": x0.tolist(),
        "xdot0": xdot0.tolist(),
    }
    extra = {**traj.meta.extra, "initial_state": initial}  # the Run recorded model_error
    traj.meta = dataclasses.replace(traj.meta, extra=extra)
    traj_path, summary_path = out / "trajectory.npz", out / "summary.json"
    summary, figures = _write_outputs(
        out, traj, run_summary(traj, controller, snake.chain.joint_limits), model_error,
        plot_paper_figures,
    )  # fmt: skip
    print(
        f"simulated {args.t_final:g} s: integration {traj.meta.wall_time:.2f} s "
        f"({traj.meta.n_rhs} right-hand-side evaluations)"
    )
    from snake_control.metrics import summary_lines

    print("\n".join(summary_lines(summary)))
    warning = _limit_warning(summary)
    if warning:
        print(warning, file=sys.stderr)
    print(f"wrote {traj_path}, {summary_path} and {', '.join(p.name for p in figures)}")
    return 0


def add_parser(sub) -> None:
    """Add ``simulate`` to the subparsers ``sub``."""
    p = add_command(
        sub,
        "simulate",
        "Simulate the closed loop of a snake under the paper's path-following controller.",
        _EPILOG,
        run,
    )
    add_snake_source(p, required=False, environment=True)
    add_design_options(
        p.add_argument_group("a design on the command line (on --design NAME if given)"),
        friction=False,
    )
    add_options(
        p,
        CONTROLLER_OPTIONS
        + GUIDANCE_OPTIONS
        + RUN_OPTIONS
        + SOLVER_OPTIONS
        + ENVIRONMENT_OPTIONS
        + MODEL_OPTIONS,
    )
    p.add_argument(
        "--out", required=True, metavar="DIR", help="output directory (created; new or empty)"
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="DIR holds a previous run: delete its files (those its manifest lists) first",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    from snake_control.config.scenarios import SCENARIOS

    p.add_argument(
        "--set",
        type=_obstacle_setting,
        action="append",
        metavar="KEY=VALUE",
        help="a leaf of the plant's obstacles, repeatable: pegs for a path-following run "
        "(obstacles.field=structured, obstacles.pegs=X,Y,R;X,Y,R [m], obstacles.mu=0.2), whose "
        "summary.json then has an 'obstacles' part and whose contact figures are written too, "
        "or a change of a --scenario's (obstacles.model=physical, "
        "obstacles.link_half_width=0.02, obstacles.time_step=1e-4)",
    )
    p.add_argument(
        "--scenario",
        choices=tuple(SCENARIOS),
        default=None,
        help="a named run (the paper's, Liljebäck et al. 2010's Section VIII): the whole "
        "configuration; of the options above only the solver's (run length, sampling, "
        "method, tolerances) and --set obstacles.KEY=VALUE change it",
    )
