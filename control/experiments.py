"""Experiments and parameter sweeps of the path-following controller.

A :class:`RunSpec` describes one closed-loop run completely (design, gains,
gait, guidance, initial state, duration, solver); :func:`run_one` executes it
and returns one table row (the parameters, the outcomes of
:func:`snake_control.metrics.path_following_summary` and a few more, and a status).
:func:`run_experiments` runs many of them sequentially, in local processes or
on a Dask cluster, writes the rows to a CSV file as they finish and resumes an
interrupted sweep from that file. Rows are deterministic: the same spec gives
bit-identical rows wherever it runs (except the column ``wall_time_s``, see
:data:`NONDETERMINISTIC_COLUMNS`).

A run_id hashes the parameters only, not the code: after changing the model
or the controller, write to a new CSV file (or pass ``resume=False``) so that
resuming does not reuse rows computed by the old code.

Example:
    >>> from snake_control.experiments import grid, run_experiments
    >>> specs = grid(k_theta_p=[50.0, 500.0], t_final=[2.0])
    >>> table = run_experiments(specs, progress=False)  # doctest: +SKIP
    >>> table.column("status")  # doctest: +SKIP
    ['ok', 'ok']
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import dataclasses
import hashlib
import itertools
import json
import math
import multiprocessing
import os
import re
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from numbers import Integral, Real
from pathlib import Path

import numpy as np

from snake_pin import (
    OptionalDependencyError,
    SimulationError,
    Snake,
    SnakeDesign,
    SnakePinError,
    get_design,
    simulate,
)
from snake_pin.errors import ExperimentError, RunBudgetError
from snake_pin.simulation import DEFAULT_ATOL, DEFAULT_METHOD, DEFAULT_RTOL

from . import scenario
from .gaits import LateralUndulation
from .guidance import LOSGuidance
from .heading import HeadingController
from .joint_tracking import JointTracking
from .metrics import path_following_summary
from .path_following import PathFollowingController

__all__ = [
    "ANGLE_ALIASES",
    "EXECUTORS",
    "NONDETERMINISTIC_COLUMNS",
    "OUTCOME_COLUMNS",
    "PARAMETER_COLUMNS",
    "STATUS_COLUMNS",
    "ExperimentError",
    "RunBudgetError",
    "RunSpec",
    "Table",
    "format_table",
    "from_list",
    "grid",
    "read_csv",
    "read_sweep",
    "run_experiments",
    "run_one",
    "run_sweep_file",
    "sweep_specs",
]

#: Version of the row/run_id schema; part of every run_id.
_SCHEMA = 1

#: Executors accepted by :func:`run_experiments` (or pass a concurrent.futures.Executor).
EXECUTORS = ("sequential", "processes", "dask")

_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")

#: Parameter names that can also be given in degrees with a ``_deg`` suffix.
ANGLE_ALIASES = {"alpha_deg": "alpha", "delta_deg": "delta", "theta_n0_deg": "theta_n0"}

#: Parameter columns of a row, in order (p0 is split into p0_x, p0_y; q0 is JSON text).
PARAMETER_COLUMNS = (
    "design",
    "k_p",
    "k_d",
    "k_theta_p",
    "k_theta_d",
    "alpha",
    "omega",
    "delta",
    "look_ahead",
    "theta_n0",
    "p0_x",
    "p0_y",
    "q0",
    "t_final",
    "dt_sample",
    "method",
    "rtol",
    "atol",
    "settle_time",
    "path_tolerance",
    "max_rhs",
)

#: Status columns of a row: "ok" / "diverged" / "error", whether the run diverged,
#: the error text (None if ok), the time it stopped [s] and the number of
#: right-hand-side evaluations.
STATUS_COLUMNS = ("status", "diverged", "error", "t_stop_s", "n_rhs")

#: Outcome columns: those of :func:`snake_control.metrics.path_following_summary`
#: (measured after ``settle_time``) and the extra ones of :func:`run_one`.
OUTCOME_COLUMNS = (
    "t_final_s",
    "max_joint_error_after_settle_rad",
    "joint_settle_s",
    "joint_error_decay_rate_per_s",
    "max_head_error_after_settle_rad",
    "head_settle_s",
    "max_abs_phi_o_rad",
    "max_abs_phi_o_dot_rad_per_s",
    "initial_cross_track_error_m",
    "final_cross_track_error_m",
    "ultimate_cross_track_error_m",
    "final_to_initial_cross_track_ratio",
    "path_convergence_time_s",
    "path_tolerance_m",
    "forward_distance_m",
    "mean_forward_speed_m_per_s",
    "sum_beta_min",
    "sum_beta_max",
    "sum_beta_mean",
    # extras (all measured for t >= settle_time)
    "max_head_error_state_norm_after_settle",
    "max_abs_f_theta_after_settle_rad_per_s2",
    "max_phi_state_norm_after_settle",
    "mean_forward_speed_after_settle_m_per_s",
)

#: Columns that differ between otherwise identical runs (excluded from equality).
NONDETERMINISTIC_COLUMNS = ("wall_time_s",)

_ALL_COLUMNS = ("run_id",) + PARAMETER_COLUMNS + STATUS_COLUMNS + OUTCOME_COLUMNS
_COLUMNS = _ALL_COLUMNS + NONDETERMINISTIC_COLUMNS
_STR_COLUMNS = frozenset({"run_id", "design", "method", "q0", "status", "error"})
_BOOL_COLUMNS = frozenset({"diverged"})
_INT_COLUMNS = frozenset({"max_rhs", "n_rhs"})


# --------------------------------------------------------------------------- validation


def _number(name: str, value, *, positive=False, nonneg=False) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ExperimentError(f"invalid {name}={value!r}: must be a real number", name)
    value = float(value)
    if not math.isfinite(value):
        raise ExperimentError(f"invalid {name}={value!r}: must be finite", name)
    if positive and value <= 0.0:
        raise ExperimentError(f"invalid {name}={value!r}: must be > 0", name)
    if nonneg and value < 0.0:
        raise ExperimentError(f"invalid {name}={value!r}: must be >= 0", name)
    return value


def _vector(name: str, value, size: int | None) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise ExperimentError(f"invalid {name}={value!r}: must be a sequence of numbers", name)
    out = tuple(_number(name, v) for v in value)
    if size is not None and len(out) != size:
        raise ExperimentError(f"invalid {name}={value!r}: expected {size} numbers", name)
    return out


def _design_json(design: SnakeDesign) -> dict:
    return {"snake_design": dataclasses.asdict(design)}


def _coerce_design(value) -> str | SnakeDesign:
    if isinstance(value, SnakeDesign):
        return value
    if isinstance(value, str) and value.lstrip().startswith("{"):
        try:
            value = json.loads(value)
        except ValueError as exc:
            raise ExperimentError(f"invalid design JSON: {exc}", "design") from None
    if isinstance(value, Mapping):
        data = value.get("snake_design", value)
        try:
            return SnakeDesign(**data)
        except TypeError as exc:
            raise ExperimentError(f"invalid design {value!r}: {exc}", "design") from None
    if isinstance(value, str):
        get_design(value)  # DesignNotFoundError lists the shipped names
        return value
    raise ExperimentError(
        f"invalid design={value!r}: a shipped design name or a SnakeDesign", "design"
    )


# --------------------------------------------------------------------------- RunSpec


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one closed-loop run (defaults: the paper's Section VI).

    Frozen and validated; numbers are stored as float, sequences as tuples.
    Initial velocities and the compensator state z = [phi_o, phi_o_dot] are
    zero; the path is the world x-axis. Use :meth:`from_dict` or
    :meth:`replace` for the row column names and the degree aliases
    (``alpha_deg``, ``delta_deg``, ``theta_n0_deg``).

    Attributes:
        design: Shipped design name (see :data:`snake_pin.SHIPPED_DESIGNS`) or a
            :class:`snake_pin.SnakeDesign`.
        k_p: Joint tracking proportional gain [1/s^2] (> 0).
        k_d: Joint tracking derivative gain [1/s] (> 0).
        k_theta_p: Head-angle proportional gain [1/s^2] (> 0).
        k_theta_d: Head-angle derivative gain [1/s] (> 0).
        alpha: Gait amplitude [rad] (>= 0).
        omega: Gait angular frequency [rad/s].
        delta: Gait phase shift between joints [rad].
        look_ahead: LOS look-ahead distance Delta [m] (> 0); the path is the x-axis.
        theta_n0: Initial head angle theta_N [rad].
        p0: Initial centre of mass (2,) [m].
        q0: Initial joint angles (N-1,) [rad]; None means all zero.
        t_final: Duration [s] (> 0).
        dt_sample: Sampling period of the trajectory [s] (0 < dt_sample <= t_final).
        method: solve_ivp method ("LSODA", "RK45", "DOP853", "RK23", "Radau", "BDF").
        rtol: Relative solver tolerance (> 0).
        atol: Absolute solver tolerance (> 0).
        settle_time: Time after which "ultimate" outcomes are measured [s]
            (0 <= settle_time <= t_final); None means t_final / 2.
        path_tolerance: |cross-track error| that counts as on the path [m] (> 0).
        max_rhs: Budget of right-hand-side evaluations (None: unlimited); a run
            exceeding it stops with :class:`RunBudgetError` (status "error").

    Example:
        >>> spec = RunSpec(k_theta_p=100.0, k_theta_d=100.0, t_final=5.0)
        >>> len(spec.run_id)
        16
    """

    design: str | SnakeDesign = "paper"
    k_p: float = scenario.K_P  # [1/s^2]
    k_d: float = scenario.K_D  # [1/s]
    k_theta_p: float = scenario.K_THETA_P  # [1/s^2]
    k_theta_d: float = scenario.K_THETA_D  # [1/s]
    alpha: float = scenario.ALPHA  # [rad]
    omega: float = scenario.OMEGA  # [rad/s]
    delta: float = scenario.DELTA  # [rad]
    look_ahead: float = scenario.LOOK_AHEAD  # [m]
    theta_n0: float = scenario.THETA_N0  # [rad]
    p0: tuple[float, float] = scenario.P0  # [m]
    q0: tuple[float, ...] | None = None  # [rad]
    t_final: float = 20.0  # [s]
    dt_sample: float = 0.05  # [s]
    method: str = DEFAULT_METHOD
    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    settle_time: float | None = None  # [s]
    path_tolerance: float = 0.05  # [m]
    max_rhs: int | None = None
    _id: str = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        set_ = object.__setattr__
        design = _coerce_design(self.design)
        set_(self, "design", design)
        n_links = (design if isinstance(design, SnakeDesign) else get_design(design)).n_links
        for name in ("k_p", "k_d", "k_theta_p", "k_theta_d", "look_ahead", "t_final"):
            set_(self, name, _number(name, getattr(self, name), positive=True))
        set_(self, "alpha", _number("alpha", self.alpha, nonneg=True))
        for name in ("omega", "delta", "theta_n0"):
            set_(self, name, _number(name, getattr(self, name)))
        set_(self, "p0", _vector("p0", self.p0, 2))
        if self.q0 is not None:
            set_(self, "q0", _vector("q0", self.q0, n_links - 1))
        dt = _number("dt_sample", self.dt_sample, positive=True)
        if dt > self.t_final:
            raise ExperimentError(
                f"invalid dt_sample={dt!r}: must be <= t_final={self.t_final!r} [s]", "dt_sample"
            )
        set_(self, "dt_sample", dt)
        if self.method not in _METHODS:
            raise ExperimentError(
                f"invalid method={self.method!r}: one of {', '.join(_METHODS)}", "method"
            )
        set_(self, "rtol", _number("rtol", self.rtol, positive=True))
        set_(self, "atol", _number("atol", self.atol, positive=True))
        if self.settle_time is not None:
            s = _number("settle_time", self.settle_time, nonneg=True)
            if s > self.t_final:
                raise ExperimentError(
                    f"invalid settle_time={s!r}: must be <= t_final={self.t_final!r} [s]",
                    "settle_time",
                )
            set_(self, "settle_time", s)
        set_(self, "path_tolerance", _number("path_tolerance", self.path_tolerance, positive=True))
        if self.max_rhs is not None:
            m = self.max_rhs
            if isinstance(m, float) and m.is_integer():
                m = int(m)
            if isinstance(m, bool) or not isinstance(m, Integral) or m < 1:
                raise ExperimentError(
                    f"invalid max_rhs={self.max_rhs!r}: must be an integer >= 1 or None", "max_rhs"
                )
            set_(self, "max_rhs", int(m))
        set_(self, "_id", hashlib.sha1(self.canonical_json().encode()).hexdigest()[:16])

    # ---- identity

    @classmethod
    def parameter_names(cls) -> tuple[str, ...]:
        """The names of the parameters (the dataclass fields)."""
        return tuple(f.name for f in fields(cls) if f.init)

    def to_dict(self) -> dict:
        """The parameters as a JSON-friendly dict (a SnakeDesign as ``{"snake_design": ...}``)."""
        out = {}
        for name in self.parameter_names():
            value = getattr(self, name)
            if isinstance(value, SnakeDesign):
                value = _design_json(value)
            elif isinstance(value, tuple):
                value = list(value)
            out[name] = value
        return out

    def canonical_json(self) -> str:
        """Canonical JSON of the parameters (sorted keys, shortest float repr): hashed by run_id."""
        data = {"schema": _SCHEMA, **self.to_dict()}
        return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)

    @property
    def run_id(self) -> str:
        """Stable id: the first 16 hex digits of sha1 of :meth:`canonical_json`.

        Identical on every process and machine for equal parameters (numbers
        are normalised to float first, so ``k_p=5`` and ``k_p=5.0`` agree).
        """
        return self._id

    @property
    def n_links(self) -> int:
        """Number of links N of the design."""
        return self.snake_design().n_links

    def snake_design(self) -> SnakeDesign:
        """The :class:`snake_pin.SnakeDesign` of this run."""
        d = self.design
        return d if isinstance(d, SnakeDesign) else get_design(d)

    @property
    def settle(self) -> float:
        """The settle time actually used [s] (``settle_time`` or t_final / 2)."""
        return self.t_final / 2 if self.settle_time is None else self.settle_time

    # ---- construction

    @classmethod
    def from_dict(cls, values: Mapping, base: RunSpec | None = None) -> RunSpec:
        """Build a spec from parameter values, the others from ``base`` (default: defaults).

        Accepts the field names, the row columns (``p0_x``, ``p0_y``, ``q0`` as
        JSON text, a design as JSON text or a dict) and the degree aliases of
        :data:`ANGLE_ALIASES` (``alpha_deg``, ``delta_deg``, ``theta_n0_deg``).
        The row key ``run_id`` and any outcome/status column are not accepted;
        pass only parameters.

        Raises:
            ExperimentError: An unknown parameter name (named in the message),
                a parameter given twice, or an invalid value.
        """
        if not isinstance(values, Mapping):
            raise ExperimentError(f"expected a mapping of parameters, got {values!r}")
        names = set(cls.parameter_names())
        changes: dict = {}

        def put(name, value, given):
            if name in changes:
                raise ExperimentError(f"parameter {name!r} given twice (as {given!r})", name)
            changes[name] = value

        p0_parts = {}
        for key, value in values.items():
            if not isinstance(key, str):
                raise ExperimentError(f"parameter names must be strings, got {key!r}")
            if key in names:
                if key == "q0" and isinstance(value, str):
                    value = _json_value("q0", value)
                put(key, value, key)
            elif key in ANGLE_ALIASES:
                target = ANGLE_ALIASES[key]
                put(target, math.radians(_number(key, value)), key)
            elif key in ("p0_x", "p0_y"):
                p0_parts[key] = value
            else:
                raise ExperimentError(
                    f"unknown parameter {key!r}; valid: "
                    f"{', '.join(sorted(names | set(ANGLE_ALIASES) | {'p0_x', 'p0_y'}))}",
                    key,
                )
        if p0_parts:
            if "p0" in changes:
                raise ExperimentError("p0 given twice (as p0 and p0_x/p0_y)", "p0")
            start = (base or cls()).p0
            changes["p0"] = (p0_parts.get("p0_x", start[0]), p0_parts.get("p0_y", start[1]))
        if base is None:
            return cls(**changes)
        if not isinstance(base, RunSpec):
            raise ExperimentError(f"base must be a RunSpec, got {type(base).__name__}")
        return dataclasses.replace(base, **changes)

    def replace(self, **changes) -> RunSpec:
        """A copy with some parameters changed (same names as :meth:`from_dict`)."""
        return type(self).from_dict(changes, base=self)

    # ---- execution

    def controller(self) -> PathFollowingController:
        """The :class:`control.PathFollowingController` of this run."""
        return PathFollowingController(
            self.n_links,
            gait=LateralUndulation(alpha=self.alpha, omega=self.omega, delta=self.delta),
            tracking=JointTracking(k_p=self.k_p, k_d=self.k_d),
            heading=HeadingController(k_theta_p=self.k_theta_p, k_theta_d=self.k_theta_d),
            guidance=LOSGuidance(look_ahead=self.look_ahead),
        )

    def initial_state(self, snake: Snake) -> tuple[np.ndarray, np.ndarray]:
        """(x0, xdot0) for ``snake``: q0 (or zeros), theta_n0, p0; zero velocities."""
        q0 = np.zeros(snake.n_joints) if self.q0 is None else np.array(self.q0)
        x0 = snake.layout.join(q0, self.theta_n0, np.array(self.p0))
        return x0, np.zeros(snake.layout.size)

    def row_parameters(self) -> dict:
        """The parameter columns of a row (:data:`PARAMETER_COLUMNS`)."""
        d = self.design
        q0 = None if self.q0 is None else json.dumps(list(self.q0))
        out = {}
        for name in PARAMETER_COLUMNS:
            if name == "design":
                out[name] = (
                    d
                    if isinstance(d, str)
                    else json.dumps(_design_json(d), sort_keys=True, separators=(",", ":"))
                )
            elif name == "p0_x":
                out[name] = self.p0[0]
            elif name == "p0_y":
                out[name] = self.p0[1]
            elif name == "q0":
                out[name] = q0
            else:
                out[name] = getattr(self, name)
        return out


def _json_value(name: str, text: str):
    try:
        return json.loads(text)
    except ValueError:
        raise ExperimentError(f"invalid {name}={text!r}: not JSON", name) from None


def _as_spec(spec) -> RunSpec:
    if isinstance(spec, RunSpec):
        return spec
    if isinstance(spec, Mapping):
        return RunSpec.from_dict(spec)
    raise ExperimentError(f"expected a RunSpec or a mapping of parameters, got {spec!r}")


def _as_base(base) -> RunSpec:
    if base is None:
        return RunSpec()
    if isinstance(base, RunSpec):
        return base
    if isinstance(base, Mapping):
        return RunSpec.from_dict(base)
    raise ExperimentError(f"base must be a RunSpec, a mapping or None, got {base!r}")


def _known(name: str) -> str:
    valid = set(RunSpec.parameter_names()) | set(ANGLE_ALIASES) | {"p0_x", "p0_y"}
    if name not in valid:
        raise ExperimentError(
            f"unknown parameter {name!r} in grid; valid: {', '.join(sorted(valid))}", name
        )
    return ANGLE_ALIASES.get(name, name)


def grid(base: RunSpec | Mapping | None = None, /, **axes) -> list[RunSpec]:
    """The cartesian product of parameter axes, the other parameters from ``base``.

    Axes are lists of values; the first axis varies slowest (like
    ``itertools.product``). Several parameters swept together share one axis
    whose name joins them with commas; each value is then one number for all
    of them or one value per name, e.g.
    ``grid(**{"k_theta_p,k_theta_d": [50, 500]})`` sets both gains equal.

    Args:
        base: A :class:`RunSpec` or a mapping of parameters (default: the defaults).
        **axes: Parameter name (or comma-joined names, or a ``_deg`` alias) ->
            list of values.

    Returns:
        One :class:`RunSpec` per combination; ``[base]`` if no axes are given.

    Raises:
        ExperimentError: An unknown parameter (named), a parameter in two axes,
            an axis that is not a non-empty list, or an invalid value.

    Example:
        >>> specs = grid(alpha_deg=[20, 30], omega=[1.0, 2.0, 3.0])
        >>> len(specs)
        6
    """
    base = _as_base(base)
    names_per_axis: list[tuple[str, ...]] = []
    values_per_axis: list[list] = []
    seen: dict[str, str] = {}
    for key, values in axes.items():
        names = tuple(n.strip() for n in key.split(","))
        for n in names:
            target = _known(n)
            if target in seen:
                raise ExperimentError(
                    f"parameter {n!r} appears in two axes ({seen[target]!r} and {key!r})", n
                )
            seen[target] = key
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
            raise ExperimentError(
                f"grid axis {key!r} must be a non-empty list of values, got {values!r}", names[0]
            )
        names_per_axis.append(names)
        values_per_axis.append(list(values))
    specs = []
    for combo in itertools.product(*values_per_axis):
        changes = {}
        for names, value in zip(names_per_axis, combo, strict=True):
            if len(names) == 1:
                changes[names[0]] = value
            elif isinstance(value, Sequence) and not isinstance(value, str):
                if len(value) != len(names):
                    raise ExperimentError(
                        f"axis {','.join(names)!r}: value {value!r} needs {len(names)} entries",
                        names[0],
                    )
                changes.update(zip(names, value, strict=True))
            else:
                changes.update(dict.fromkeys(names, value))
        specs.append(RunSpec.from_dict(changes, base=base))
    return specs


def from_list(
    items: Iterable[Mapping | RunSpec], base: RunSpec | Mapping | None = None
) -> list[RunSpec]:
    """One :class:`RunSpec` per mapping of parameters, the others from ``base``.

    Raises:
        ExperimentError: An unknown parameter (named) or an invalid value.
    """
    base = _as_base(base)
    out = []
    for item in items:
        out.append(item if isinstance(item, RunSpec) else RunSpec.from_dict(item, base=base))
    return out


# --------------------------------------------------------------------------- one run

#: Snakes built in this process, keyed by the design's canonical JSON: each
#: worker process builds each design's Pinocchio model once.
_SNAKES: dict[str, Snake] = {}


def _snake(spec: RunSpec) -> Snake:
    d = spec.snake_design()
    key = json.dumps(_design_json(d), sort_keys=True)
    snake = _SNAKES.get(key)
    if snake is None:
        snake = _SNAKES[key] = Snake.from_design(d)
    return snake


class _Counted:
    """Wraps a controller, counting control() calls and enforcing a budget."""

    def __init__(self, controller, max_rhs: int | None):
        self._c = controller
        self.max_rhs = max_rhs
        self.count = 0
        self.n_links = controller.n_links
        self.state_names = controller.state_names

    def initial_state(self):
        return self._c.initial_state()

    def control(self, snake, t, x, xdot, z):
        self.count += 1
        if self.max_rhs is not None and self.count > self.max_rhs:
            raise RunBudgetError(
                f"run budget exceeded: more than {self.max_rhs} right-hand-side evaluations "
                f"by t = {t:.6g} s",
                t=float(t),
            )
        return self._c.control(snake, t, x, xdot, z)

    def signals(self, snake, t, x, xdot, z):
        return self._c.signals(snake, t, x, xdot, z)

    def describe(self):
        return self._c.describe()


def _clean(value):
    """Row values: Python scalars only, NaN as None."""
    if value is None or isinstance(value, (str, bool)):
        return value
    if isinstance(value, (Integral, np.integer)):
        return int(value)
    if isinstance(value, (Real, np.floating)):
        value = float(value)
        return None if math.isnan(value) else value
    return value


def _extras(traj, settle: float) -> dict:
    t = traj.t
    s = traj.signals
    after = t >= settle
    if not after.any():
        return dict.fromkeys(OUTCOME_COLUMNS[-4:])
    e = np.asarray(s["theta_error"])[after]
    edot = np.asarray(s["theta_error_dot"])[after] if "theta_error_dot" in s else 0 * e
    f = np.asarray(s["f_theta"])[after] if "f_theta" in s else None
    z = traj.z[after]
    from .metrics import mean_forward_speed  # the one definition of the forward speed

    return {
        "max_head_error_state_norm_after_settle": float(np.max(np.hypot(e, edot))),
        "max_abs_f_theta_after_settle_rad_per_s2": None if f is None else float(np.abs(f).max()),
        "max_phi_state_norm_after_settle": float(np.max(np.hypot(z[:, 0], z[:, 1])))
        if z.shape[1] >= 2
        else None,
        "mean_forward_speed_after_settle_m_per_s": mean_forward_speed(traj, t_start=settle),
    }


def run_one(spec: RunSpec | Mapping) -> dict:
    """Run one experiment and return its table row; never raises on a failed run.

    Args:
        spec: A :class:`RunSpec` (or a mapping of its parameters).

    Returns:
        A dict with the columns ``run_id``, :data:`PARAMETER_COLUMNS`,
        :data:`STATUS_COLUMNS`, :data:`OUTCOME_COLUMNS` (None when the run
        failed or a figure is not measurable, e.g. a decay rate of a short run)
        and ``wall_time_s`` [s]. ``status`` is "ok"; "diverged" when the run
        raised :class:`snake_pin.SimulationError` (state diverged or solver
        gave up; ``error`` says when and why); "error" for any other
        SnakePinError (e.g. the compensator is undefined), an exceeded
        ``max_rhs`` budget or an unexpected exception (its type and text).
        Every value except ``wall_time_s`` is a deterministic function of the spec.

    Raises:
        ExperimentError: Only if ``spec`` is not a valid spec.
    """
    spec = _as_spec(spec)
    row = {"run_id": spec.run_id, **spec.row_parameters()}
    start = time.perf_counter()
    status, error, t_stop = "ok", None, None
    outcomes = dict.fromkeys(OUTCOME_COLUMNS)
    counted = None
    try:
        snake = _snake(spec)
        counted = _Counted(spec.controller(), spec.max_rhs)
        x0, xdot0 = spec.initial_state(snake)
        traj = simulate(
            snake,
            counted,
            x0,
            xdot0,
            spec.t_final,
            dt_sample=spec.dt_sample,
            method=spec.method,
            rtol=spec.rtol,
            atol=spec.atol,
        )
        settle = spec.settle
        summary = path_following_summary(
            traj, joint_settle=settle, head_settle=settle, path_tolerance=spec.path_tolerance
        )
        summary.update(_extras(traj, settle))
        outcomes = {k: summary.get(k) for k in OUTCOME_COLUMNS}
        t_stop = float(traj.t[-1])
    except RunBudgetError as exc:
        status, error, t_stop = "error", f"{type(exc).__name__}: {exc}", exc.t
    except SimulationError as exc:
        status, error, t_stop = "diverged", f"{type(exc).__name__}: {exc}", exc.t
    except SnakePinError as exc:
        status, error = "error", f"{type(exc).__name__}: {exc}"
        t_stop = getattr(exc, "t", None)
    except Exception as exc:  # noqa: BLE001 - a sweep must survive any failing run
        status, error = "error", f"{type(exc).__name__}: {exc}"
    row.update(
        status=status,
        diverged=status == "diverged",
        error=error,
        t_stop_s=t_stop,
        n_rhs=None if counted is None else counted.count,
    )
    row.update(outcomes)
    row["wall_time_s"] = time.perf_counter() - start
    return {k: _clean(row[k]) for k in _COLUMNS}


# --------------------------------------------------------------------------- table / CSV


def _encode(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


_INT_RE = re.compile(r"[+-]?\d+")


def _decode(column: str, text: str):
    if text == "":
        return None
    if column in _STR_COLUMNS:
        return text
    if column in _BOOL_COLUMNS:
        return text == "True"
    if column in _INT_COLUMNS:
        return int(text)
    if column in _ALL_COLUMNS or column in NONDETERMINISTIC_COLUMNS:
        return float(text)
    # unknown columns: best guess
    if text in ("True", "False"):
        return text == "True"
    if _INT_RE.fullmatch(text):
        return int(text)
    try:
        return float(text)
    except ValueError:
        return text


class Table:
    """Rows of a sweep (dicts with the same columns), in the order of the specs.

    Attributes:
        rows: The rows.
        columns: Column names, in order.
        n_run: Number of runs executed by the call that built the table.
        n_resumed: Number of rows taken from an existing CSV file.
    """

    def __init__(self, rows: Sequence[dict], columns: Sequence[str] | None = None):
        self.rows = list(rows)
        if columns is None:
            columns = list(self.rows[0]) if self.rows else list(_COLUMNS)
        self.columns = tuple(columns)
        self.n_run = 0
        self.n_resumed = 0

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self):
        return iter(self.rows)

    def __getitem__(self, index: int) -> dict:
        return self.rows[index]

    def __repr__(self) -> str:
        return f"Table({len(self.rows)} rows, {len(self.columns)} columns)"

    def column(self, name: str) -> list:
        """The values of one column, in row order.

        Raises:
            ExperimentError: Unknown column.
        """
        if name not in self.columns:
            raise ExperimentError(f"no column {name!r}", name)
        return [r.get(name) for r in self.rows]

    def where(self, **equal) -> Table:
        """The rows whose columns equal the given values, e.g. ``where(status="ok")``."""
        for name in equal:
            if name not in self.columns:
                raise ExperimentError(f"no column {name!r}", name)
        rows = [r for r in self.rows if all(r.get(k) == v for k, v in equal.items())]
        return Table(rows, self.columns)

    def deterministic_rows(self) -> list[dict]:
        """The rows without :data:`NONDETERMINISTIC_COLUMNS` (for comparisons)."""
        return [
            {k: v for k, v in r.items() if k not in NONDETERMINISTIC_COLUMNS} for r in self.rows
        ]

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write all rows to ``path`` (floats as shortest round-trip text, None as empty)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(self.columns)
            for r in self.rows:
                w.writerow([_encode(r.get(c)) for c in self.columns])
        os.replace(tmp, path)
        return path


def _read_rows(path: Path) -> tuple[list[str], list[dict], bool]:
    """(header, good rows, clean) of a CSV written by this module; clean=False if a
    line was malformed or the file does not end with a newline."""
    with open(path, newline="", encoding="utf-8") as fh:
        text = fh.read()
    if not text.strip():
        return [], [], True
    clean = text.endswith("\n")
    reader = csv.reader(text.splitlines(keepends=True))
    try:
        header = next(reader)
        rows = []
        for cells in reader:
            if len(cells) != len(header):
                clean = False
                continue
            try:
                rows.append({c: _decode(c, v) for c, v in zip(header, cells, strict=True)})
            except ValueError:
                clean = False
    except csv.Error as exc:
        raise ExperimentError(f"cannot read {path}: {exc}") from None
    if "run_id" not in header:
        raise ExperimentError(f"{path} is not a sweep table (no run_id column)")
    return header, rows, clean


def read_csv(path: str | os.PathLike) -> Table:
    """Read a table written by :func:`run_experiments` or :meth:`Table.to_csv`.

    Values get back their types (float, int, bool, None, str) exactly.

    Raises:
        ExperimentError: The file is not such a table.
    """
    path = Path(path)
    try:
        header, rows, _ = _read_rows(path)
    except OSError as exc:
        raise ExperimentError(f"cannot read {path}: {exc}") from None
    return Table(rows, header or _COLUMNS)


class _Progress:
    """Plain-text progress of a sweep on stderr: runs done / total, failures, ETA.

    On a terminal one line is redrawn (at most every 0.2 s); otherwise a line is
    printed at most every 5 s, and always at the end.
    """

    def __init__(self, total: int, resumed: int, enabled: bool, stream=None):
        self.total, self.resumed, self.enabled = total, resumed, enabled
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = time.perf_counter()
        self.done = 0
        self.failed = 0
        self.last = -math.inf
        self.shown = -1  # self.done at the last line printed

    def update(self, ok: bool):
        self.done += 1
        self.failed += 0 if ok else 1
        if self.enabled and time.perf_counter() - self.last >= (0.2 if self.tty else 5.0):
            self._show()

    def _show(self):
        now = time.perf_counter()
        self.last, self.shown = now, self.done
        elapsed = now - self.start
        todo = self.total - self.resumed
        n = self.resumed + self.done
        frac = n / self.total if self.total else 1.0
        eta = elapsed / self.done * (todo - self.done) if self.done else math.nan
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        msg = (
            f"[{bar}] {n}/{self.total} runs"
            + (f" ({self.resumed} resumed)" if self.resumed else "")
            + (f", {self.failed} failed" if self.failed else "")
            + f"  elapsed {elapsed:6.1f} s  ETA "
            + ("-" if math.isnan(eta) else f"{eta:6.1f} s")
        )
        self.stream.write(("\r" + msg) if self.tty else (msg + "\n"))
        self.stream.flush()

    def close(self):
        if not self.enabled:
            return
        if self.shown != self.done or self.shown < 0:
            self._show()
        if self.tty:
            self.stream.write("\n")
        self.stream.flush()


class _CsvSink:
    """Appends rows to a CSV file as they arrive (flushed after each row)."""

    def __init__(self, path: Path, header: Sequence[str], fresh: bool):
        path.parent.mkdir(parents=True, exist_ok=True)
        self.header = list(header)
        self.fh = open(path, "w" if fresh else "a", newline="", encoding="utf-8")  # noqa: SIM115
        self.writer = csv.writer(self.fh)
        if fresh:
            self.writer.writerow(self.header)
            self.fh.flush()

    def write(self, row: dict):
        self.writer.writerow([_encode(row.get(c)) for c in self.header])
        self.fh.flush()

    def close(self):
        self.fh.close()


def _failure_row(spec: RunSpec, exc: BaseException) -> dict:
    """Row of a run whose worker failed (not a deterministic outcome: never saved)."""
    row = {"run_id": spec.run_id, **spec.row_parameters()}
    row.update(
        status="error",
        diverged=False,
        error=f"executor failure ({type(exc).__name__}: {exc}); not saved, rerun to retry",
        t_stop_s=None,
        n_rhs=None,
    )
    row.update(dict.fromkeys(OUTCOME_COLUMNS))
    row["wall_time_s"] = None
    return {k: _clean(row[k]) for k in _COLUMNS}


def _dask_client(client, n_workers):
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise OptionalDependencyError("dask", "dask") from None
    if client is not None:
        return client, None
    from distributed import Client, LocalCluster

    cluster = LocalCluster(
        n_workers=n_workers or os.cpu_count() or 1,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
    )
    return Client(cluster), cluster


def run_experiments(
    specs: Iterable[RunSpec | Mapping],
    *,
    executor: str | cf.Executor = "sequential",
    n_workers: int | None = None,
    client=None,
    out: str | os.PathLike | None = None,
    resume: bool = True,
    progress: bool = True,
) -> Table:
    """Run many experiments and collect their rows.

    Args:
        specs: The runs (:class:`RunSpec` or mappings of parameters). Specs with
            the same run_id are run once.
        executor: ``"sequential"`` (this process), ``"processes"`` (a
            ProcessPoolExecutor with the "spawn" start method; each worker
            builds each design's model once), ``"dask"`` (``client``, or a
            temporary LocalCluster of ``n_workers`` single-threaded worker
            processes), or any ``concurrent.futures.Executor`` (not shut down).
        n_workers: Worker processes for "processes" / a temporary Dask cluster
            (default: the number of CPUs).
        client: A ``dask.distributed.Client`` (for ``executor="dask"``).
        out: CSV file; rows are appended and flushed as runs finish (written
            afresh if it does not exist or ``resume`` is False).
        resume: Skip the runs whose run_id is already in ``out`` and return
            those rows as they were saved.
        progress: Show runs done / total and the ETA on stderr.

    Returns:
        A :class:`Table` with one row per spec, in the order of ``specs``.
        A failed run is a row with status "diverged" or "error"; a run whose
        worker itself failed (e.g. was killed) is an "error" row that is not
        written to ``out``, so that resuming retries it.

    Raises:
        ExperimentError: Unknown executor, bad n_workers, an invalid spec, or
            ``out`` is a CSV with other columns (use another file or resume=False).
        OptionalDependencyError: executor="dask" without dask.distributed installed.
    """
    specs = [_as_spec(s) for s in specs]
    if isinstance(executor, str) and executor not in EXECUTORS:
        raise ExperimentError(
            f"unknown executor {executor!r}; one of {', '.join(EXECUTORS)} "
            "or a concurrent.futures.Executor",
            "executor",
        )
    if n_workers is not None and (
        isinstance(n_workers, bool) or not isinstance(n_workers, Integral) or n_workers < 1
    ):
        raise ExperimentError(f"n_workers must be an integer >= 1, got {n_workers!r}", "n_workers")
    if client is not None and executor != "dask":
        raise ExperimentError("client is only used with executor='dask'", "client")

    unique: dict[str, RunSpec] = {}
    for s in specs:
        unique.setdefault(s.run_id, s)

    done: dict[str, dict] = {}
    sink = None
    path = None if out is None else Path(out)
    if path is not None:
        fresh = True
        if resume and path.exists():
            header, old, clean = _read_rows(path)
            if header and list(header) != list(_COLUMNS):
                raise ExperimentError(
                    f"{path} has other columns than this version writes; "
                    "use another file or resume=False",
                    "out",
                )
            for r in old:
                done[r["run_id"]] = r
            if header and clean:
                fresh = False
            elif header:  # drop a partly written last line
                Table(list(done.values()), _COLUMNS).to_csv(path)
                fresh = False
        sink = _CsvSink(path, _COLUMNS, fresh)
    todo = [s for rid, s in unique.items() if rid not in done]
    resumed_ids = [rid for rid in unique if rid in done]
    results = {rid: done[rid] for rid in resumed_ids}
    bar = _Progress(len(unique), len(resumed_ids), progress)

    def finish(row: dict, save: bool = True):
        results[row["run_id"]] = row
        if save and sink is not None:
            sink.write(row)
        bar.update(row["status"] == "ok")

    try:
        if not todo:
            pass
        elif executor == "sequential":
            for s in todo:
                finish(run_one(s))
        elif executor == "dask":
            _run_dask(todo, client, n_workers, finish)
        else:
            _run_pool(todo, executor, n_workers, finish)
    finally:
        if sink is not None:
            sink.close()
        bar.close()
    table = Table([results[s.run_id] for s in specs], _COLUMNS)
    table.n_run = len(todo)
    table.n_resumed = len(resumed_ids)
    return table


def _run_pool(todo, executor, n_workers, finish):
    own = not isinstance(executor, cf.Executor)
    if own:
        n = min(n_workers or os.cpu_count() or 1, len(todo))
        ctx = multiprocessing.get_context("spawn")
        pool = cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx)
    else:
        pool = executor
    try:
        futures = {pool.submit(run_one, s): s for s in todo}
        for fut in cf.as_completed(futures):
            try:
                row = fut.result()
            except Exception as exc:  # noqa: BLE001 - e.g. BrokenProcessPool
                finish(_failure_row(futures[fut], exc), save=False)
            else:
                finish(row)
    except BaseException:
        if own:
            pool.shutdown(wait=False, cancel_futures=True)
        raise
    else:
        if own:
            pool.shutdown(wait=True)


def _run_dask(todo, client, n_workers, finish):
    client, cluster = _dask_client(client, n_workers)
    from distributed import as_completed

    try:
        futures = [
            client.submit(run_one, s, key=f"snake-pin-run-{s.run_id}", pure=False) for s in todo
        ]
        spec_of = {f.key: s for f, s in zip(futures, todo, strict=True)}
        for fut in as_completed(futures):
            try:
                row = fut.result()
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker
                finish(_failure_row(spec_of[fut.key], exc), save=False)
            else:
                finish(row)
            fut.release()
    finally:
        if cluster is not None:
            client.close()
            cluster.close()


# --------------------------------------------------------------------------- sweep files

_SWEEP_TABLES = ("sweep", "base", "grid", "runs")
_SWEEP_KEYS = ("name", "description")


def sweep_specs(config: Mapping) -> list[RunSpec]:
    """Specs of a sweep description (the parsed TOML of :func:`read_sweep`).

    ``config`` may have: ``base`` (parameters shared by all runs), ``grid``
    (axes, see :func:`grid`), ``runs`` (a list of parameter tables, each over
    ``base``) and ``sweep`` (``name``, ``description``). The runs of ``grid``
    come first, then those of ``runs``; with neither, the single ``base`` run.

    Raises:
        ExperimentError: Unknown table or key, unknown parameter (named), bad value.
    """
    if not isinstance(config, Mapping):
        raise ExperimentError(f"a sweep description must be a table, got {config!r}")
    for key in config:
        if key not in _SWEEP_TABLES:
            raise ExperimentError(
                f"unknown sweep table {key!r}; valid: {', '.join(_SWEEP_TABLES)}", key
            )
    for key in config.get("sweep", {}):
        if key not in _SWEEP_KEYS:
            raise ExperimentError(
                f"unknown key {key!r} in [sweep]; valid: {', '.join(_SWEEP_KEYS)}", key
            )
    base = RunSpec.from_dict(config.get("base", {}))
    specs: list[RunSpec] = []
    axes = config.get("grid")
    if axes is not None:
        if not isinstance(axes, Mapping):
            raise ExperimentError("[grid] must be a table of axes", "grid")
        specs += grid(base, **dict(axes))
    runs = config.get("runs")
    if runs is not None:
        if not isinstance(runs, Sequence) or isinstance(runs, str):
            raise ExperimentError("runs must be an array of tables ([[runs]])", "runs")
        specs += from_list(runs, base)
    if axes is None and runs is None:
        specs = [base]
    return specs


def _toml_loads(text: str) -> dict:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        try:
            import tomli as tomllib
        except ModuleNotFoundError:
            raise ExperimentError(
                "reading TOML sweep files needs Python >= 3.11 or the tomli package "
                "(pip install tomli)"
            ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ExperimentError(f"invalid TOML: {exc}") from None


def read_sweep(path: str | os.PathLike) -> tuple[str, list[RunSpec]]:
    """Read a sweep TOML file: ``[sweep]`` (name, description), ``[base]``, ``[grid]``,
    ``[[runs]]``; see :func:`sweep_specs`.

    Returns:
        (name, specs): the ``[sweep]`` name (default: the file's stem) and the runs.

    Raises:
        ExperimentError: Unreadable or invalid file, unknown parameter (named).
        OptionalDependencyError: Python 3.10 without ``tomli``.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ExperimentError(f"cannot read sweep file {path}: {exc}") from None
    try:
        config = _toml_loads(text)
        specs = sweep_specs(config)
    except ExperimentError as exc:
        raise ExperimentError(f"{path}: {exc}", exc.parameter) from None
    name = str(config.get("sweep", {}).get("name", path.stem))
    return name, specs


#: Outcome columns shown by :func:`format_table` (column, label).
SHOWN_OUTCOMES = (
    ("max_head_error_after_settle_rad", "head err [rad]"),
    ("final_cross_track_error_m", "final e [m]"),
    ("mean_forward_speed_after_settle_m_per_s", "speed [m/s]"),
)


def _fmt_cell(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def format_table(table: Table, outcomes=SHOWN_OUTCOMES) -> str:
    """A plain-text table: run_id, the parameters that vary, the status and a few outcomes."""
    varying = [c for c in PARAMETER_COLUMNS if len({repr(v) for v in table.column(c)}) > 1]
    header = ["run_id", *varying, "status", *(label for _, label in outcomes)]
    lines = [header]
    for row in table:
        lines.append(
            [row["run_id"], *(_fmt_cell(row[c]) for c in varying), row["status"]]
            + [_fmt_cell(row[c]) for c, _ in outcomes]
        )
    widths = [max(len(r[i]) for r in lines) for i in range(len(header))]
    out = ["  ".join(cell.rjust(w) for cell, w in zip(r, widths, strict=True)) for r in lines]
    out.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(out)


def run_sweep_file(
    path: str | os.PathLike,
    out_dir: str | os.PathLike,
    *,
    workers: int = 1,
    executor: str | None = None,
    resume: bool = True,
    quiet: bool = False,
) -> int:
    """Run the sweep of a TOML file into ``out_dir/<name>.csv`` and print a report.

    What ``snake-pin sweep`` and ``examples/sweep.py`` do. Prints the table
    (unless ``quiet``) and a one-line summary to stdout, failed runs to stderr.

    Args:
        path: The sweep TOML file (see :func:`read_sweep`).
        out_dir: Output directory (created).
        workers: Number of worker processes (>= 1).
        executor: "sequential", "processes" or "dask"; default sequential for
            one worker, processes otherwise.
        resume: Skip the runs already in the CSV.
        quiet: No progress bar and no table.

    Returns:
        0 if every run is "ok", else 1.
    """
    import sys
    import time

    name, specs = read_sweep(path)
    executor = executor or ("sequential" if workers == 1 else "processes")
    out = Path(out_dir) / f"{name}.csv"
    start = time.perf_counter()
    table = run_experiments(
        specs, executor=executor, n_workers=workers, out=out, resume=resume, progress=not quiet
    )
    wall = time.perf_counter() - start
    n_ok = table.column("status").count("ok")
    if not quiet:
        print(format_table(table))
    print(
        f"{name}: {len(table)} runs ({table.n_run} run now, {table.n_resumed} resumed), "
        f"{n_ok} ok; {executor} x {workers}; wall time {wall:.2f} s; table: {out}"
    )
    for row in table:
        if row["status"] != "ok":
            print(f"  {row['run_id']} {row['status']}: {row['error']}", file=sys.stderr)
    return 0 if n_ok == len(table) else 1
