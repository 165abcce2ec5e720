"""The run of ``snake-pin simulate``: its options as a ``snake_control.config.RunConfig``.

The command line is the composition root: it builds its run through
``snake_control.config.build_run`` (imported when a run is built), the one builder that
sweeps, the paper's example and the library use. Options that do not apply, or
values a law refuses, are usage errors naming the option (exit 2), found before the run.
"""

from __future__ import annotations

from snake_pin.designs import get_design
from snake_pin.errors import ForceModelError, FrictionError, SnakePinError

from ..errors import ExperimentError
from .common import check_urdf_file, friction_error_for_cli, usage_error
from .options import (
    CONTROLLER_OPTIONS,
    ENVIRONMENT_OPTIONS,
    GUIDANCE_OPTIONS,
    MODEL_OPTIONS,
    SOLVER_OPTIONS,
    values,
)

__all__ = ["build", "flag_of", "run_config"]


#: Dotted keys whose option is not "--" + the leaf with dashes.
_FLAG_OF = {
    "robot.design": "--design",
    "environment.kind": "--environment",
    "environment.current_x": "--current",
    "environment.current_y": "--current",
    "controller.guidance.kind": "--guidance",
    "start.theta_n0": "--theta0",
}


#: Leaves that no option of simulate sets.
_NO_OPTION = ("controller.heading.wrap", "start.q0", "solver.max_rhs", "controller.kind",
              "controller.gait.amplitude_slope")  # fmt: skip
#: Nodes set by a scenario (--scenario), not by options of their own.
_NO_OPTION_NODES = ("obstacles.", "controller.obstacle_aided.", "controller.serpenoid.")


def flag_of(key: str | None) -> str | None:
    """The option of the dotted configuration key ``key`` (``model.mass_scale`` ->
    ``--model-mass-scale``, ``controller.gait.alpha`` -> ``--alpha``), None if none."""
    if not key or "." not in key or key in _NO_OPTION or key.startswith(_NO_OPTION_NODES):
        return None
    if key in _FLAG_OF:
        return _FLAG_OF[key]
    node, leaf = key.split(".", 1)[0], key.rsplit(".", 1)[-1]
    return "--" + (f"model-{leaf}" if node == "model" else leaf).replace("_", "-")


def _usage(args, exc: ExperimentError):
    """A usage error naming the option of the key the configuration refused."""
    flag = flag_of(exc.parameter)
    usage_error(args, str(exc) if flag is None else f"{flag}: {exc}")


def _given_environment(args) -> dict[str, tuple[str, object]]:
    """{environment field: (flag, value)} of the environment options given."""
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


def _check_environment(args, given: dict, used: set[str]) -> None:
    """Usage error for an environment option the chosen environments do not use, or a
    value its environment class refuses."""
    from snake_control.config import environment as ef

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
                ef.check_field(f, value)
        except ExperimentError as exc:
            usage_error(args, f"{flag} {value}: {exc.reason}")


def _robot(args):
    """The RobotConfig of --design/--link-*/--n-links or --urdf [--c-t --c-n --head]."""
    from snake_control.config import RobotConfig

    from .simulate import design_of

    if args.urdf is None:
        if args.head is not None:
            usage_error(args, f"--head applies to a URDF file only, not to {args.design!r}")
        design = design_of(args)
        shipped = args.design is not None and design == get_design(args.design)
        return RobotConfig(design=args.design if shipped else design)  # a name when it is one
    path = str(check_urdf_file(args.urdf))  # absolute, so 'show' finds it later
    return RobotConfig(design=None, urdf=path, head=args.head or "tip", c_t=args.c_t,
                       c_n=args.c_n)  # fmt: skip


def _guidance(args):
    from snake_control.config import GuidanceConfig
    from snake_control.paths import Waypoints

    g = values(args, GUIDANCE_OPTIONS)
    waypoints = isinstance(g["path"], Waypoints)
    return GuidanceConfig(
        kind=g["guidance"],
        look_ahead=values(args, CONTROLLER_OPTIONS)["look_ahead"],
        sigma=g["sigma"],
        path=g["path"],
        accept_radius=g["accept_radius"],
        loop=g["loop"] if waypoints else None,
    )


def run_config(args):
    """The ``snake_control.config.RunConfig`` of the options.

    The plant is the robot of --design/--urdf in --environment (its parameters from the
    options; --c-t/--c-n default to the design's or URDF's friction). The model is the
    plant unless a --model-* option differs (``snake_control.config.ModelConfig``).

    Raises:
        SystemExit(2): An option the chosen environments do not use, or a bad value.
    """
    import snake_control
    from snake_control import config as cfg

    from .simulate import controller_parts

    kind = args.environment
    m = values(args, MODEL_OPTIONS)
    model_kind = m["model_environment"] if m["model_environment"] != kind else None
    given = _given_environment(args)
    _check_environment(args, given, {kind, model_kind or kind})
    robot = _robot(args)
    if robot.urdf is not None and m["model_mass_scale"] != 1.0:
        usage_error(args, "--model-mass-scale applies to --design only (a URDF's masses are kept)")
    gait, tracking, heading = controller_parts(snake_control, args)
    try:
        return cfg.RunConfig(
            robot=robot,
            environment=cfg.EnvironmentConfig(kind, **{k: v for k, (_, v) in given.items()}),
            model=cfg.ModelConfig(
                model_kind, m["model_mass_scale"], m["model_c_t_scale"], m["model_c_n_scale"]
            ),  # fmt: skip
            controller=cfg.ControllerConfig(
                gait=gait, tracking=tracking, heading=heading, guidance=_guidance(args)
            ),
            start=cfg.StartConfig(theta_n0=args.theta0, p0=args.p0),
            solver=cfg.SolverConfig(args.t_final, args.dt_sample, **values(args, SOLVER_OPTIONS)),
        )
    except ExperimentError as exc:
        _usage(args, exc)


def _exact(config):
    """``config`` with the exact model (its build is the plant's alone)."""
    return config.replace(
        {
            "model.environment": None,
            "model.mass_scale": 1.0,
            "model.c_t_scale": 1.0,
            "model.c_n_scale": 1.0,
        }  # fmt: skip
    )


def build(args):
    """``(snake_control.config.build_run(run_config(args)), the model-error record)``.

    Raises:
        SystemExit(2): A bad option or value; a model (--model-mass-scale) that does not
            load.
        FrictionError: A URDF without friction on viscous ground (the message names
            --c-t and --c-n).
    """
    from snake_control.config import build_run

    config = run_config(args)
    if getattr(args, "set", None):  # --set obstacles.KEY=VALUE: pegs in the plant's world
        try:
            config = config.replace(dict(args.set))
        except ExperimentError as exc:
            _usage(args, exc)
        if config.obstacles.build() is None:  # a peg parameter would change nothing
            keys = ", ".join(key for key, _ in args.set)
            usage_error(args, f"--set {keys}: this run has no pegs (set obstacles.field or "
                              f"obstacles.pegs too)")  # fmt: skip
    try:
        build_run(_exact(config))  # the plant: its errors are the robot's (not the model's)
        try:
            built = build_run(config)
        except SnakePinError as exc:
            if isinstance(exc, (ForceModelError, ExperimentError)):
                raise
            scale = config.model.mass_scale
            usage_error(
                args, f"--model-mass-scale {scale:g}: the model's design does not load: {exc}"
            )
    except FrictionError as exc:
        raise friction_error_for_cli(exc) from None
    except ForceModelError as exc:  # e.g. 2 values of --c-t for 4 links
        name = exc.parameter or "environment"
        water = "water" in (config.environment.kind, config.model.environment)
        flag = "--mu-n-added" if name == "mu_n" and water else name.replace("_", "-")
        usage_error(args, f"--{flag.lstrip('-')}: {exc}")
    except ExperimentError as exc:
        _usage(args, exc)
    return built, built.model_error()
