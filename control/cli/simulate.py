"""``snake-pin simulate``: the paper's path-following closed loop; trajectory, summary, figures.

The only module of ``snake_pin`` that builds a ``snake_control`` controller
(``snake_control`` imports ``snake_pin``, the library never imports it).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import sys
from pathlib import Path
from typing import cast

import numpy as np

from snake_pin.design import SnakeDesign
from snake_pin.designs import get_design
from snake_pin.dynamics import Snake
from snake_pin.errors import (
    CLIError,
    ControllerError,
    ExperimentError,
    ForceModelError,
    GuidanceError,
    OptionalDependencyError,
    OutputError,
    SnakePinError,
)
from snake_pin.io import atomic_write_text, check_output
from snake_pin.run_folder import prepare_run_folder, record_outputs

from .common import MAX_SAMPLES, PROG, add_command, add_snake_source, load_snake, usage_error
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

__all__ = ["add_parser", "closed_loop", "guidance_of", "plant_and_model", "run", "run_summary"]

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


def _given_environment(args) -> dict[str, tuple[str, object]]:
    """{spec field: (flag, value)} of the environment options given on the command line."""
    out = {}
    for o in ENVIRONMENT_OPTIONS:
        value = getattr(args, o.dest)
        if o.dest == "environment" or value is None:
            continue
        if o.dest == "current":
            out["current_x"], out["current_y"] = (o.flag, value[0]), (o.flag, value[1])
        else:
            out[o.dest] = (o.flag, value)
    for name in ("c_t", "c_n"):
        if getattr(args, name) is not None:
            out[name] = ("--" + name.replace("_", "-"), getattr(args, name))
    return out


def plant_and_model(args) -> tuple[Snake, Snake, dict]:
    """The plant, the controller's model and the record of the model error, from the options.

    The plant is the snake of --design/--urdf in --environment (its parameters from the
    options; --c-t/--c-n default to the design's or URDF's friction). The model is the
    plant unless a --model-* option differs: then the design with its link masses and
    inertias times --model-mass-scale (designs only), in --model-environment (default the
    plant's kind) with its friction times --model-c-t-scale/--model-c-n-scale, built by
    ``snake_control.experiments.plant`` (the rules of a RunSpec).

    Raises:
        SystemExit(2): An option the chosen environments do not use, or a bad value.
    """
    from snake_control.experiments import plant as ef

    kind = args.environment
    m = values(args, MODEL_OPTIONS)
    model_kind = m["model_environment"] if m["model_environment"] != kind else None
    used = {kind, model_kind or kind}
    given = _given_environment(args)
    fields = {f.name: f for f in ef.ENVIRONMENT_FIELDS}
    for name, (flag, value) in given.items():
        f = fields[name]
        if not used.intersection(f.kinds):
            usage_error(
                args,
                f"{flag} applies to --environment {' or '.join(f.kinds)}, not to "
                f"{' and '.join(sorted(used))}",
            )
        try:
            if name in ("c_t", "c_n"):
                ef.make_environment("viscous", {name: value}, (0.0, 0.0))
            else:
                ef.check_field(f, cast(float, value))  # a number: the option's type
        except ExperimentError as exc:
            usage_error(args, f"{flag} {value}: {str(exc).split(': ', 1)[-1]}")
    if args.urdf is None:
        if args.head is not None:
            usage_error(args, f"--head applies to a URDF file only, not to {args.design!r}")
        snake = Snake.from_design(design_of(args))
    else:  # a URDF without <viscous_friction> is fine unless viscous ground needs it
        snake = load_snake(args, need_friction="viscous" in used)
    params = {name: value for name, (_, value) in given.items()}
    defaults = (snake.c_t, snake.c_n)
    scales = {k: m[k] for k in ef.MODEL_SCALES}
    try:
        plant = snake.with_environment(ef.make_environment(kind, params, defaults))
        if model_kind is None and all(v == 1.0 for v in scales.values()):
            model = plant
        else:
            model_env = ef.make_environment(
                model_kind or kind,
                params,
                defaults,
                scales["model_c_t_scale"],
                scales["model_c_n_scale"],
            )
            if scales["model_mass_scale"] == 1.0:
                model = snake.with_environment(model_env)
            elif snake.design is None:
                usage_error(
                    args, "--model-mass-scale applies to --design only (a URDF's masses are kept)"
                )
            else:
                design = ef.model_design(snake.design, scales["model_mass_scale"])
                model = _model_snake(args, design, model_env)
    except ForceModelError as exc:  # e.g. 2 values of --c-t for 4 links
        name = str(exc).split(" ", 1)[0]
        flag = "--mu-n-added" if name == "mu_n" and "water" in used else name.replace("_", "-")
        usage_error(args, f"--{flag.lstrip('-')}: {exc}")
    except ExperimentError as exc:
        usage_error(args, str(exc).replace("model_mass_scale=", "--model-mass-scale "))
    record = {
        "exact": model is plant,
        "model_environment": model_kind or kind,
        **scales,
        "model_total_mass_kg": model.total_mass,
        "plant_total_mass_kg": plant.total_mass,
        "model_environment_record": model.environment.describe(),
    }
    return plant, model, record


def _model_snake(args, design, environment) -> Snake:
    """The controller's model of ``design``; a design that does not load is a usage error."""
    try:
        return Snake.from_design(design, environment=environment)
    except SnakePinError as exc:
        scale = values(args, MODEL_OPTIONS)["model_mass_scale"]
        usage_error(args, f"--model-mass-scale {scale:g}: the model's design does not load: {exc}")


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
        flag = "--look-ahead" if "look_ahead" in str(exc) else "--sigma"
        usage_error(args, f"{flag}: {exc}")


def controller_parts(control, args) -> tuple:
    """(gait, joint tracking, heading law) of the options; a value a law refuses (e.g.
    --omega beyond snake_control.gaits.MAX_OMEGA) is a usage error naming its option."""
    c = values(args, CONTROLLER_OPTIONS)
    parts = (
        ("--alpha/--omega/--delta", control.LateralUndulation,
         {"alpha": c["alpha"], "omega": c["omega"], "delta": c["delta"]}),
        ("--k-p/--k-d", control.JointTracking, {"k_p": c["k_p"], "k_d": c["k_d"]}),
        ("--k-theta-p/--k-theta-d", control.HeadingController,
         {"k_theta_p": c["k_theta_p"], "k_theta_d": c["k_theta_d"]}),
    )  # fmt: skip
    built = []
    for flags, cls, kwargs in parts:
        try:
            built.append(cls(**kwargs))
        except ControllerError as exc:
            name = str(exc).split(" ", 1)[0]
            flag = design_flag(name) if name in kwargs else flags
            usage_error(args, f"{flag}: {exc}")
    return tuple(built)


def closed_loop(control, snake, args, x0, xdot0, model=None):
    """Build the controller of the options and simulate it: ``(controller, trajectory)``.

    The one place that calls the controller constructors and ``snake_pin.simulate``;
    the controller is built on ``model`` (default: the plant ``snake`` itself).
    """
    from snake_pin.simulation import simulate

    gait, tracking, heading = controller_parts(control, args)
    controller = control.PathFollowingController(
        snake if model is None else model,  # the controller's model; the plant is snake
        gait=gait,
        tracking=tracking,
        heading=heading,
        guidance=guidance_of(args, x0),
    )
    traj = simulate(
        snake,
        controller,
        x0,
        xdot0,
        args.t_final,
        dt_sample=args.dt_sample,
        progress=not args.no_progress,
        **values(args, SOLVER_OPTIONS),
    )
    return controller, traj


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


def run(args) -> int:
    """Simulate, then write trajectory.npz, summary.json and the figures; 0 on success."""
    _check_sample_count(args)
    _check_source(args)
    guidance_of(args, (*args.p0,))  # a bad --path/--guidance combination exits 2 at once
    control, plot_paper_figures = _import_control()
    controller_parts(control, args)  # likewise a gain or gait value the laws refuse
    if importlib.util.find_spec("matplotlib") is None:  # fail before the run, not after it
        raise OptionalDependencyError("matplotlib", "plot")
    snake, model, model_error = plant_and_model(args)
    x0 = snake.straight_state(theta_n=args.theta0, p=args.p0)
    xdot0 = np.zeros(snake.layout.size)
    out = _output_folder(args.out)  # fail before a long run, not after it
    prepare_run_folder(out, args.overwrite)
    print(
        f"simulating {snake.source} ({snake.n_links} links) for {args.t_final:g} s ...",
        file=sys.stderr,
    )
    try:
        controller, traj = closed_loop(control, snake, args, x0, xdot0, model=model)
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
    extra = {**traj.meta.extra, "initial_state": initial, "model_error": model_error}
    traj.meta = dataclasses.replace(traj.meta, extra=extra)
    traj_path, summary_path = out / "trajectory.npz", out / "summary.json"
    # listed before they are written: an interrupted run's files are its own, too
    record_outputs(out, [traj_path, summary_path, *(out / f for f in _figure_files().values())])
    traj.save(traj_path)
    summary = run_summary(traj, controller, snake.snake_model.joint_limits)
    summary["model_error"] = model_error
    atomic_write_text(
        summary_path, json.dumps(_json_safe(summary), indent=2, allow_nan=False) + "\n"
    )
    figures = plot_paper_figures(traj, out)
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
