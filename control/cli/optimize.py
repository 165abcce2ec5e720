"""``snake-pin optimize``: CMA-ES gait search; best gait, table and figures in a run folder."""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from snake_control.config.environment import ENVIRONMENT_KINDS

from .common import PROG, add_command, count, number, positive
from .sweep import check_scheduler_options, scheduler_address

__all__ = ["OUTPUTS", "add_parser", "run"]

#: The files a search writes into its folder.
OUTPUTS = {
    "table": "optimize.csv",
    "journal": "optimize.runs.csv",
    "best": "best_gait.json",
    "convergence": "convergence.png",
    "pareto": "pareto.png",
}

#: Degree forms of the variables accepted by --bounds and --start.
_DEGREES = {"alpha_deg": "alpha", "delta_deg": "delta"}

#: The variables (snake_control.optimize_space.VARIABLES; the CLI imports it lazily).
_NAMES = ("alpha", "omega", "delta", "amplitude_slope")

_EPILOG = f"""\
The runs are the sweep's runs (snake_control.experiments.RunSpec): the paper robot on
viscous ground by default; --environment, --design and --set KEY=VALUE (any RunSpec
parameter, e.g. --set mu_n=0.8 --set model_c_n_scale=1.2) change the base run every
candidate is a variant of. The forward speed is the CM's mean speed along the (straight)
path after the settle time (default t_final / 2); the cost of transport is measured over
the same window.

Writes into DIR: {OUTPUTS["table"]} (one row per evaluated gait: the sweep's columns plus
stage, generation, candidate, target_speed_m_per_s, objective, feasible, limits_met),
{OUTPUTS["journal"]} (the runs' journal), {OUTPUTS["best"]}, {OUTPUTS["convergence"]}
and, for --objective pareto, {OUTPUTS["pareto"]}. Running the same command into the same
DIR resumes an interrupted search (Ctrl-C, a kill; the finished runs are not run again,
and the result is that of an uninterrupted search); --overwrite starts afresh.
--scheduler runs on a Dask cluster that is already up (as for sweep); its address must
answer as a Dask scheduler within 30 s before anything is written, and a worker that
dies mid-search is survived (the scheduler reruns its runs elsewhere).

examples:
  {PROG} optimize --out opt/ --budget 60 --t-final 60 --workers 2
  {PROG} optimize --out opt-cot/ --objective cot --target-speed 0.05 --bounds alpha_deg=5:60
  {PROG} optimize --out opt-front/ --objective pareto --environment water --budget 100
  {PROG} optimize --out opt/ --scheduler tcp://127.0.0.1:8786
"""


def _variable(text: str) -> tuple[str, str]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected NAME=..., got {text!r}")
    name, value = text.split("=", 1)
    name = name.strip()
    if name not in (*_NAMES, *_DEGREES):
        raise argparse.ArgumentTypeError(
            f"unknown variable {name!r}; one of {', '.join((*_NAMES, *_DEGREES))}"
        )
    return name, value


def _vary(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    for name in names:
        if name not in _NAMES:
            raise argparse.ArgumentTypeError(
                f"unknown variable {name!r}; one of {', '.join(_NAMES)}"
            )
    return names


def _bounds(text: str) -> tuple[str, tuple[float, float]]:
    name, value = _variable(text)
    parts = value.split(":")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected NAME=LOW:HIGH, got {text!r}")
    low, high = (float(p) if p.strip() else math.nan for p in parts)  # NaN: refused later
    if name in _DEGREES:
        return _DEGREES[name], (math.radians(low), math.radians(high))
    return name, (low, high)


def _start(text: str) -> tuple[str, float]:
    name, value = _variable(text)
    v = number(value)
    return (_DEGREES[name], math.radians(v)) if name in _DEGREES else (name, v)


def _setting(text: str) -> tuple[str, str]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    key, value = text.split("=", 1)
    return key.strip(), value.strip()


def _value(text: str):
    """A --set value: a number when it reads as one, else the text."""
    try:
        return float(text)
    except ValueError:
        return text


def _base(args) -> dict:
    base: dict = {"design": args.design, "environment": args.environment}
    base["t_final"] = args.t_final
    if args.settle_time is not None:
        base["settle_time"] = args.settle_time
    for key, value in args.set or []:
        base[key] = _value(value)
    return base


def _folder(args) -> Path:
    """The run folder: resumed if it holds this command's previous search (unless
    --overwrite), else prepared as every run's folder (new, empty or overwritten)."""
    from snake_pin.run_folder import prepare_run_folder, run_outputs

    out = Path(args.out)
    if args.overwrite or not (out.is_dir() and OUTPUTS["table"] in run_outputs(out)):
        return prepare_run_folder(out, args.overwrite)
    return out


def _space(args):
    """The search space: --bounds, plus --vary's variables at their default bounds (None:
    alpha, omega, delta at the defaults)."""
    from snake_control.optimize_space import VARIABLE_BOUNDS, SearchSpace

    bounds = dict(args.bounds or [])
    for names in args.vary or []:
        for name in names:
            bounds.setdefault(name, VARIABLE_BOUNDS[name])
    return SearchSpace(bounds) if bounds else None


def _objective(args):
    from snake_control.optimize_space import Objective

    return Objective(
        args.objective,
        target_speed=args.target_speed,
        speed_tolerance=args.speed_tolerance,
        n_front=args.n_front,
    )


def _check_scheduler(address: str) -> None:
    """The Dask scheduler at ``address`` answers (within the engine's connect timeout),
    checked before the run folder is prepared: a wrong address leaves no folder behind
    and, with --overwrite, does not delete the previous search.

    Raises:
        ExperimentError: Nothing answers, or not as a Dask scheduler (one line).
        OptionalDependencyError: dask.distributed is not installed.
    """
    from snake_control.experiments import dask_connect, executors
    from snake_pin.errors import OptionalDependencyError

    try:
        import distributed  # noqa: F401
    except ImportError:
        raise OptionalDependencyError("dask", "dask") from None
    with executors.summarised_logs():
        dask_connect.check_scheduler(address, executors.DASK_CONNECT_TIMEOUT_S)


def _best_json(result) -> str:
    data = {
        "objective": result.objective.kind,
        "target_speed_m_per_s": result.objective.target_speed,
        "gait": result.best_gait,
        "gait_deg": {
            k: math.degrees(v) for k, v in result.best_gait.items() if k in ("alpha", "delta")
        },
        "best_value": None if math.isnan(result.best_value) else result.best_value,
        "feasible": result.feasible,
        "run_id": result.best_row.get("run_id"),
        "n_evaluations": result.n_evaluations,
        "start": {
            "gait": result.start.values,
            "origins": result.start.origins,
            "reason": result.start.reason,
            "predicted_speed_m_per_s": result.start.predicted_speed,
        },
    }
    if result.front is not None:
        data["front"] = [
            {
                "speed_m_per_s": float(r["mean_forward_speed_after_settle_m_per_s"]),
                "cost_of_transport": float(r["cost_of_transport_after_settle_dimensionless"]),
                "gait": {k: float(r[k]) for k in result.best_gait},
            }
            for _, r in result.front.iterrows()
        ]
    return json.dumps(data, indent=1) + "\n"


def run(args) -> int:
    """Run the search; write the outputs; 0 if the best gait is feasible, else 1."""
    from snake_control.experiments.files import lock_path
    from snake_control.experiments.spec import as_base
    from snake_control.optimize import Settings, check_path, optimize
    from snake_control.optimize_figures import plot_convergence, plot_pareto
    from snake_control.optimize_space import Limits, SearchSpace
    from snake_control.optimize_start import check_start
    from snake_pin.io import atomic_write_text
    from snake_pin.run_folder import record_outputs

    check_scheduler_options(args)
    executor = args.executor or (
        "dask" if args.scheduler else "sequential" if (args.workers or 1) == 1 else "processes"
    )
    space = _space(args)
    limits = Limits(
        max_joint_angle=None
        if args.max_joint_angle_deg is None
        else math.radians(args.max_joint_angle_deg),
        max_torque=args.max_torque,
    )
    objective = _objective(args)
    Settings(budget=args.budget, seed=args.seed, popsize=args.popsize, sigma0=args.sigma0)
    check_path(as_base(_base(args)))  # the base run is valid and measurable
    start_values = dict(args.start) if args.start else None
    check_start(space or SearchSpace(), start_values)
    if args.scheduler is not None:
        _check_scheduler(args.scheduler)
    out = _folder(args)
    names = [out / OUTPUTS[k] for k in ("table", "journal", "best", "convergence")]
    names.append(lock_path(out / OUTPUTS["journal"]))  # a killed search leaves it: ours
    record_outputs(out, names + ([out / OUTPUTS["pareto"]] if args.objective == "pareto" else []))
    start = time.perf_counter()
    result = optimize(
        _base(args),
        space,
        objective,
        limits=limits,
        budget=args.budget,
        seed=args.seed,
        popsize=args.popsize,
        sigma0=args.sigma0,
        start=start_values,
        executor=executor,
        n_workers=args.workers if executor != "sequential" else None,
        scheduler=args.scheduler,
        out=out / OUTPUTS["table"],
        progress=not args.quiet,
    )
    wall = time.perf_counter() - start
    atomic_write_text(out / OUTPUTS["best"], _best_json(result))
    plot_convergence(result, out / OUTPUTS["convergence"])
    if result.front is not None:
        plot_pareto(result, out / OUTPUTS["pareto"])
    gait = ", ".join(f"{k}={v:.4g}" for k, v in result.best_gait.items())
    what = "cost of transport" if args.objective == "cot" else "speed [m/s]"
    print(
        f"best gait: {gait} ({what} {result.best_value:.4g}"
        f"{'' if result.feasible else ', INFEASIBLE'}); {result.n_evaluations} evaluations "
        f"in {wall:.1f} s ({result.n_evaluations / wall:.2f}/s); outputs in {out}"
    )
    return 0 if result.feasible else 1


def add_parser(sub) -> None:
    """Add ``optimize`` to the subparsers ``sub``."""
    from snake_pin import SHIPPED_DESIGNS

    p = add_command(
        sub,
        "optimize",
        "Search the lateral undulation gait (alpha, omega, delta within bounds) with CMA-ES "
        "for the fastest gait, the cheapest gait at a target speed, or the front between "
        "them, under joint-angle and torque limits; every evaluation is a closed-loop run "
        "of the sweep engine (sequential, local processes, or a Dask cluster).",
        _EPILOG,
        run,
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (resumed)")
    p.add_argument("--overwrite", action="store_true", help="start afresh in DIR")
    p.add_argument("--objective", choices=("speed", "cot", "pareto"), default="speed")
    p.add_argument("--target-speed", type=positive, metavar="V", help="cot's v* [m/s]")
    p.add_argument("--speed-tolerance", type=positive, metavar="V", help="band |v - v*| [m/s]")
    p.add_argument("--n-front", type=count, default=4, metavar="K", help="pareto's targets")
    p.add_argument(
        "--bounds",
        type=_bounds,
        action="append",
        metavar="NAME=LOW:HIGH",
        help="a variable and its bounds (alpha [rad], omega [rad/s], delta [rad], "
        "amplitude_slope [-], alpha_deg, delta_deg); repeat; default alpha 5..60 deg, "
        "omega 0.5..2 pi, delta 10..180 deg",
    )
    p.add_argument(
        "--vary",
        type=_vary,
        action="append",
        metavar="NAME[,NAME...]",
        help="search these variables too, at their default bounds unless --bounds gives "
        "them (amplitude_slope: -0.5..0.5, the joint amplitudes alpha (1 + s (2 i / (N - 2) "
        "- 1)), tail first); e.g. --vary alpha,omega,delta,amplitude_slope",
    )
    p.add_argument("--start", type=_start, action="append", metavar="NAME=VALUE",
                   help="start value (default: the averaged model's optimum for the speed "
                   "on viscous ground, else the centre of the bounds); repeat")  # fmt: skip
    p.add_argument("--max-joint-angle-deg", type=positive, metavar="DEG", help="|q_i| limit")
    p.add_argument("--max-torque", type=positive, metavar="NM", help="|tau_i| limit [N m]")
    p.add_argument("--budget", type=count, default=60, metavar="N", help="evaluations (runs)")
    p.add_argument("--popsize", type=count, metavar="N", help="candidates per generation")
    p.add_argument("--seed", type=count, default=1, help="CMA-ES seed (default 1)")
    p.add_argument("--sigma0", type=positive, default=0.25, help="initial step, unit cube")
    p.add_argument("--design", choices=sorted(SHIPPED_DESIGNS), default="paper")
    p.add_argument("--environment", choices=tuple(ENVIRONMENT_KINDS), default="viscous")
    p.add_argument("--t-final", type=positive, default=20.0, metavar="S", help="run length [s]")
    p.add_argument("--settle-time", type=positive, metavar="S", help="default t_final / 2")
    p.add_argument("--set", type=_setting, action="append", metavar="KEY=VALUE",
                   help="any other parameter of the base run (RunSpec); repeat")  # fmt: skip
    p.add_argument("--workers", type=count, metavar="N", help="worker processes (default 1)")
    p.add_argument("--scheduler", type=scheduler_address, metavar="tcp://HOST:PORT",
                   help="a running Dask scheduler (implies --executor dask)")  # fmt: skip
    p.add_argument("--executor", choices=("sequential", "processes", "dask"))
    p.add_argument("--quiet", action="store_true", help="no progress bars")
