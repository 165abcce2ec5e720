"""The option tables: controller gains and gait, initial state and run, solver,
the plant's environment and the controller's model error.

Each option is declared once, as an :class:`Option` (flag, destination, type,
default, unit, help); :func:`add_options` adds a table to a parser in one loop,
with the unit and the default in the help. Defaults come from
``snake_control.scenario`` (the paper's Section VI) and ``snake_pin.simulation``.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from snake_control import scenario as sc
from snake_control.experiments import plant as env_fields
from snake_control.experiments import values as spec_values
from snake_control.guidance import IntegralLOS
from snake_control.paths import PATH_KINDS, Waypoints, parse_path
from snake_pin.simulation import DEFAULT_ATOL, DEFAULT_METHOD, DEFAULT_RTOL, SOLVERS

from ..errors import ExperimentError, PathError
from .common import (
    nonnegative,
    number,
    pair,
    positive,
)

__all__ = [
    "Option",
    "add_options",
    "values",
    "CONTROLLER_OPTIONS",
    "GUIDANCE_OPTIONS",
    "RUN_OPTIONS",
    "SOLVER_OPTIONS",
    "ENVIRONMENT_OPTIONS",
    "MODEL_OPTIONS",
    "ENV_FIELD_OF",
    "MIN_SCALE",
    "MAX_SCALE",
]


@dataclass(frozen=True)
class Option:
    """One command-line option.

    ``default`` is in ``unit`` (what the user types); ``to_si`` converts the parsed value
    to what the library takes (``math.radians`` for degrees). ``shown`` replaces
    ``f"{default:g}"`` in the help; ``choices`` replaces ``type``; ``action`` (e.g.
    ``"store_true"``) makes a flag of it; ``group`` is the title of the help section.
    """

    flag: str
    dest: str
    type: Callable[[str], Any] | None
    default: Any
    unit: str
    help: str
    group: str
    metavar: str | None = None
    choices: tuple | None = None
    to_si: Callable[[Any], Any] | None = None
    shown: str | None = None
    action: str | None = None


def add_options(parser, options: Iterable[Option]) -> None:
    """Add each option to ``parser``, a help section per group; help ends ``[unit] (default X)``."""
    groups = {}
    for o in options:
        if o.group not in groups:
            groups[o.group] = parser.add_argument_group(o.group)
        shown = o.shown if o.shown is not None else _shown(o.default)
        unit = f" [{o.unit}]" if o.unit else ""
        kwargs = {"dest": o.dest, "default": o.default, "help": f"{o.help}{unit} (default {shown})"}
        if o.action is not None:  # a flag, e.g. "store_true": no type, no value
            kwargs["action"] = o.action
        elif o.choices is not None:
            kwargs["choices"] = o.choices
        else:
            kwargs.update(type=o.type, metavar=o.metavar)
        groups[o.group].add_argument(o.flag, **kwargs)


def values(args, options: Iterable[Option]) -> dict:
    """``{dest: parsed value in the library's unit}`` of ``options``."""
    out = {}
    for o in options:
        v = getattr(args, o.dest)
        out[o.dest] = v if o.to_si is None else o.to_si(v)
    return out


def _shown(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


_GAIT = "gait (23): q_ref_i = alpha sin(omega t + (i-1) delta) + phi_o"
_GAINS = "gains and guidance"
_RUN = "initial state (straight snake at rest) and run"
_SOLVER = "solver (scipy)"
ILOS_SIGMA = IntegralLOS.integral_gain  # [m/s] --sigma when not given (the class default)
ACCEPT_RADIUS = Waypoints.accept_radius  # [m] --accept-radius when not given (likewise)

#: Gait (23), joint tracking (24), heading (29)/(32) and LOS guidance (26).
CONTROLLER_OPTIONS: tuple[Option, ...] = (
    Option("--alpha", "alpha", number, math.degrees(sc.ALPHA), "deg", "amplitude", _GAIT,
           "DEG", to_si=math.radians),
    Option("--omega", "omega", number, sc.OMEGA, "rad/s", "angular frequency", _GAIT,
           "RAD_S", shown="pi" if sc.OMEGA == math.pi else None),
    Option("--delta", "delta", number, math.degrees(sc.DELTA), "deg",
           "phase shift between joints", _GAIT, "DEG", to_si=math.radians),
    Option("--k-p", "k_p", positive, sc.K_P, "1/s^2", "joint tracking k_p", _GAINS, "K"),
    Option("--k-d", "k_d", positive, sc.K_D, "1/s", "joint tracking k_d", _GAINS, "K"),
    Option("--torque-limit", "torque_limit", positive, None, "N m",
           "actuator limit: the controller's joint torques clipped to +- it", _GAINS, "N_M",
           shown="none, unbounded as in the paper"),
    Option("--k-theta-p", "k_theta_p", positive, sc.K_THETA_P, "1/s^2", "head angle k_theta_p",
           _GAINS, "K"),
    Option("--k-theta-d", "k_theta_d", positive, sc.K_THETA_D, "1/s", "head angle k_theta_d",
           _GAINS, "K"),
    Option("--look-ahead", "look_ahead", positive, sc.LOOK_AHEAD, "m",
           "LOS look-ahead distance Delta", _GAINS, "M"),
)  # fmt: skip

_PATH = "path and guidance: LOS theta_ref = gamma_p - atan(e / Delta) at the closest point"


def path_spec(text: str):
    """A path of ``snake_control.paths.parse_path`` (the kinds of its ``PATH_KINDS``)."""
    try:
        return parse_path(text)
    except PathError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


#: The path and the guidance law on it (snake_control.paths, snake_control.guidance).
#: --sigma, --accept-radius and --loop default to None (= not given; the help shows the
#: value used) so that one given where it does not apply can be refused.
GUIDANCE_OPTIONS: tuple[Option, ...] = (
    Option("--path", "path", path_spec, "line:0,0,1,0", "m",
           f"the path: {' | '.join(PATH_KINDS.values())} (quote the ';')", _PATH,
           "KIND:VALUES", shown="line:0,0,1,0, the x-axis"),
    Option("--guidance", "guidance", None, "los", "",
           "LOS, or integral LOS (theta_ref = gamma_p - atan((e + sigma y_int) / Delta))",
           _PATH, choices=("los", "ilos")),
    Option("--sigma", "sigma", nonnegative, None, "m/s", "ILOS integral gain sigma (>= 0)",
           _PATH, "SIGMA", shown=f"{ILOS_SIGMA:g}, with --guidance ilos only"),
    Option("--accept-radius", "accept_radius", positive, None, "m",
           "way-points: radius of the circle of acceptance", _PATH, "M",
           shown=f"{ACCEPT_RADIUS:g}, with a waypoints: path only"),
    Option("--loop", "loop", None, False, "",
           "way-points: start again at the first segment after the last way-point", _PATH,
           action="store_true", shown="stop: keep the last segment's line"),
)  # fmt: skip


def spec_range(name: str) -> Callable[[str], float]:
    """The argparse type of a number in a run spec's range of ``name``: the bounds of
    ``snake_control.experiments.values.RUN_RANGES``, one set for sweeps and options."""

    def parse(text: str) -> float:
        try:
            return spec_values.ranged(name, number(text))
        except ExperimentError as exc:
            raise argparse.ArgumentTypeError(f"{exc.reason}, got {text!r}") from None

    return parse


#: Initial state and duration of a run.
RUN_OPTIONS: tuple[Option, ...] = (
    Option("--theta0", "theta0", number, sc.THETA_N0, "rad",
           "initial head angle theta_N from the x-axis", _RUN, "RAD",
           shown="pi/2" if sc.THETA_N0 == math.pi / 2 else None),
    Option("--p0", "p0", pair, sc.P0, "m", "initial CM position", _RUN, "X,Y",
           shown=",".join(f"{v:g}" for v in sc.P0)),
    Option("--t-final", "t_final", spec_range("t_final"), sc.T_FINAL, "s", "simulated duration",
           _RUN, "S"),
    Option("--dt-sample", "dt_sample", spec_range("dt_sample"), sc.DT_SAMPLE, "s",
           "sampling period of the saved trajectory", _RUN, "S"),
)  # fmt: skip

#: The ODE solver: the methods of snake_pin.simulation and its default tolerances.
SOLVER_OPTIONS: tuple[Option, ...] = (
    Option("--method", "method", None, DEFAULT_METHOD, "", "solve_ivp method", _SOLVER,
           choices=SOLVERS),
    Option("--rtol", "rtol", spec_range("rtol"), DEFAULT_RTOL, "", "relative tolerance",
           _SOLVER, "R"),
    Option("--atol", "atol", spec_range("atol"), DEFAULT_ATOL, "", "absolute tolerance",
           _SOLVER, "A"),
)  # fmt: skip

_ENV = "the plant's environment (--c-t/--c-n: viscous ground friction or water's linear drag)"
_MODEL = "the controller's model (1 = exact; default: the plant itself)"
_KINDS = tuple(env_fields.ENVIRONMENT_KINDS)


def _env_option(f: env_fields.EnvField) -> Option:
    kinds = " and ".join(f.kinds)
    return Option(f"--{f.name.replace('_', '-')}", f.name, number, None, f.unit,
                  f"{kinds}: {f.help}", _ENV, "V", shown=f"{f.default:g}")  # fmt: skip


#: The plant's environment: its kind and the parameters of env_fields.ENVIRONMENT_FIELDS
#: (c_t, c_n are the snake source's --c-t/--c-n; the current is one option X,Y). Every
#: default is None (= not given; the help shows the value used), so a parameter the
#: chosen environments do not use can be refused.
ENVIRONMENT_OPTIONS: tuple[Option, ...] = (
    Option("--environment", "environment", None, "viscous", "",
           "the plant's environment: viscous ground (the design's or URDF's c_t, c_n), "
           "Coulomb ground or water", _ENV, choices=_KINDS),
    *(_env_option(f) for f in env_fields.ENVIRONMENT_FIELDS
      if f.name not in ("c_t", "c_n", "current_x", "current_y")),
    Option("--current", "current", pair, None, "m/s", "water: the current's velocity, world frame",
           _ENV, "X,Y", shown="0,0"),
)  # fmt: skip

#: Smallest and largest model-error scale: a factor of a million either way is far beyond any
#: model error worth simulating, and keeps the model's masses and friction in their bounds.
MIN_SCALE = 1e-6
MAX_SCALE = 1e6


def scale(text: str) -> float:
    """A model-error factor, MIN_SCALE <= s <= MAX_SCALE."""
    value = number(text)
    if not (MIN_SCALE <= value <= MAX_SCALE):
        raise argparse.ArgumentTypeError(
            f"must be >= {MIN_SCALE:g} and <= {MAX_SCALE:g}, got {text!r}"
        )
    return value


#: The controller's model error: the model's environment kind and the scales of
#: snake_control.experiments.plant.MODEL_SCALES.
MODEL_OPTIONS: tuple[Option, ...] = (
    Option("--model-environment", "model_environment", None, None, "",
           "the environment the controller's model assumes, from the same parameters",
           _MODEL, choices=_KINDS, shown="the plant's"),
    *(Option(f"--{name.replace('_', '-')}", name, scale, 1.0, "",
             f"{what}, {MIN_SCALE:g} to {MAX_SCALE:g}", _MODEL, "S")
      for name, what in env_fields.MODEL_SCALES.items()),
)  # fmt: skip

#: The spec field each environment option sets (--current sets current_x and current_y).
ENV_FIELD_OF = {o.flag: o.dest for o in ENVIRONMENT_OPTIONS}
