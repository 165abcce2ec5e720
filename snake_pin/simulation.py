"""Closed-loop simulation: the Controller protocol, simulate(), Trajectory.

The integrated state is ``y = [x, xdot, z]``: the paper's state x (N + 2),
its derivative xdot (N + 2) and the controller's own states z (for the
path-following controller z = [phi_o, phi_o_dot]). A run is a pure function
of its inputs: controllers hold only parameters.
"""

from __future__ import annotations

import json
import math
import os
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import BDF, DOP853, LSODA, RK23, RK45, OdeSolver, Radau
from scipy.optimize import brentq

from .dynamics import Snake
from .errors import ControllerError, RunBudgetError, SimulationError, SnakePinError, StateError
from .io import atomic_write
from .kernels import stack_derivative
from .state import StateLayout, check_vector

__all__ = [
    "Controller",
    "ControlOutput",
    "Trajectory",
    "TrajectoryMeta",
    "SOLVERS",
    "simulate",
    "closed_loop_rhs",
    "DEFAULT_METHOD",
    "DEFAULT_RTOL",
    "DEFAULT_ATOL",
    "DEFAULT_JAC_REUSE",
    "MAX_SAMPLES",
    "MIN_RTOL",
    "plant_record",
]

# Default integrator, tolerances and Jacobian reuse, chosen from measurements
# (python benchmarks/bench.py --integrators): the paper's reference run (N = 4, 400 s);
# the numbers of right-hand-side evaluations are deterministic; the CM error is against
# LSODA at rtol 1e-11, atol 1e-13 (which agrees with DOP853 at 1e-12 / 1e-14 to 1.1e-9 m):
#
#   method  rtol / atol  Jacobian                   RHS evaluations   max CM error
#   RK45    1e-6 / 1e-8  -                                  381,470   1.2e-9 m
#   RK45    1e-4 / 1e-6  -                                  416,870   1.0e-9 m
#   DOP853  1e-6 / 1e-8  -                                  585,998   1.1e-9 m
#   Radau   1e-6 / 1e-8  scipy's                 fails at t = 40 s (*)
#   Radau   1e-6 / 1e-8  reused 2 s                         172,227   3.9e-8 m
#   BDF     1e-6 / 1e-8  scipy's                 fails at t = 247 s (*)
#   BDF     1e-6 / 1e-8  reused 2 s                          68,317   2.7e-5 m  (**)
#   LSODA   1e-8 / 1e-9  its own (the old default)           97,612   6.2e-7 m
#   LSODA   1e-6 / 1e-8  its own                             98,759   9.5e-6 m
#   LSODA   1e-4 / 1e-6  its own                             64,473   3.5e-4 m
#   LSODA   1e-6 / 1e-8  fresh at every request             103,933   8.7e-6 m
#   LSODA   1e-6 / 1e-8  reused 0.5 / 2 / 10 s   53,242 / 45,739 / 44,397   ~5e-6 m
#   LSODA   1e-8 / 1e-9  reused 2 / 5 / 20 s     60,052 / 58,026 / 57,440   5.4e-7 m
#   LSODA   1e-7 / 1e-9  reused 2 s                          56,820   1.5e-6 m
#   LSODA   1e-5 / 1e-7  reused 2 s                          35,403   7.1e-6 m
#   LSODA   1e-4 / 1e-6  reused 2 s                          28,380   1.8e-4 m
#
# The head-angle loop (k_theta = 500) has an eigenvalue near -499 1/s, so the explicit
# methods are held to steps of a few ms by stability (looser tolerances do not help).
# The implicit ones take 8-25 ms steps but, with their own numerical Jacobian, spend half
# of the evaluations or more on it (N + 2 ... 2N + 6 each). The closed loop's Jacobian
# changes slowly (the stiff part has constant gains), so simulate() supplies a
# finite-difference one and reuses it (_ReusedJacobian); the Newton iteration converges
# as well with it, and the error control is unaffected. (*) scipy's num_jac grows its
# step without bound on the column d/dp_x, which is exactly zero for a path along the
# x-axis, until it probes the model at infinity. (**) scipy's BDF and Radau are Python
# and cost 2-4x more per evaluation than LSODA (Fortran). The tolerances stay at the old
# 1e-8 / 1e-9: tests/test_simulation.py's coasting test needs the exponential decay of
# the CM speed to 1e-6 relative, which rtol = 1e-6 misses by 3.6x and 1e-7 meets by only
# 1.5x, for a saving of 5 %. With the reused Jacobian the reference run takes 58,026
# evaluations instead of 97,612, at the same accuracy.

#: Default solve_ivp-style method of :func:`simulate`.
DEFAULT_METHOD = "LSODA"
#: Default relative tolerance.
DEFAULT_RTOL = 1e-8
#: Default absolute tolerance.
DEFAULT_ATOL = 1e-9
#: Seconds of simulated time for which the implicit solvers reuse a Jacobian (see simulate).
DEFAULT_JAC_REUSE = 5.0
_IMPLICIT = ("LSODA", "Radau", "BDF")

_DIVERGENCE_LIMIT = 1e6  # |state entry| beyond this is called divergence
#: Most samples a trajectory may hold (t_final / dt_sample + 1): about 1.3 GB for N = 64.
MAX_SAMPLES = 10_000_000
#: Smallest relative tolerance (below it, double precision cannot meet the request).
MIN_RTOL = 1e-13
#: Default evaluation budget of simulate(): max(DEFAULT_MIN_RHS, DEFAULT_RHS_PER_SECOND *
#: t_final) (the paper's reference run needs about 145 per simulated second).
DEFAULT_RHS_PER_SECOND = 20_000
DEFAULT_MIN_RHS = 1_000_000
_STALL_STEP = 1e-12  # relative step below which a step counts as stalled
_STALL_STEPS = 1000  # stalled steps in a row before simulate gives up
_MAX_META_CHARS = 10_000_000
_MAX_ARRAYS = 10_000  # arrays in a trajectory file
_RESERVED = ("t", "x", "xdot", "z", "state_names", "meta")  # names of the file's own arrays
# numpy.savez_compressed(file, *args, allow_pickle=True, **kwds) would take a signal of
# one of these names as its own argument (dropping it, or raising TypeError).
_SAVEZ_KEYWORDS = ("file", "allow_pickle")


class ControlOutput(NamedTuple):
    """What a controller returns at one instant.

    Attributes:
        tau: Joint torques (N-1,) [N m], ordered as q (tau_i on q_i).
        z_dot: Time derivative of the controller state (n_states,).
    """

    tau: np.ndarray
    z_dot: np.ndarray


@runtime_checkable
class Controller(Protocol):
    """What :func:`simulate` needs from a controller.

    A controller sees only time, the measured state and its own states: it never
    receives the plant. A model-based controller holds its own model of the robot (e.g.
    ``PathFollowingController(model=...)``), which may differ from the plant.

    Attributes:
        n_links: The number of links the controller is built for, or None if any.
        state_names: Names of the controller states z (may be empty).

    Optionally, ``signals_batch(t, x, xdot, z)`` (t (T,), x and xdot (T, N+2), z (T, n_z))
    returns named signals (references, errors, torques), arrays (T, ...), that
    :func:`simulate` records at the sample times.
    """

    n_links: int | None
    state_names: tuple[str, ...]

    def initial_state(self) -> np.ndarray:
        """z at t = 0 (len(state_names),)."""
        ...

    def control(self, t: float, x: np.ndarray, xdot: np.ndarray, z: np.ndarray) -> ControlOutput:
        """Torques and controller-state derivative at time t [s] from the measured state."""
        ...


class ProgressSink(Protocol):
    """What :func:`closed_loop_rhs` reports progress to: ``update(t)`` at every evaluation."""

    def update(self, t: float) -> None: ...


@dataclass(frozen=True)
class TrajectoryMeta:
    """How a trajectory was made: enough to rebuild the plant and rerun it.

    Attributes:
        plant: The plant's record: ``n_links``, ``link_names``, ``source`` and either
            ``design`` (the :class:`SnakeDesign` fields) or ``urdf_text``, ``urdf_path``
            and ``head`` (the URDF that was loaded, where from, which end is the head).
        environment: The plant's environment (``Environment.describe()``).
        controller: The controller's description (its ``describe()``).
        solver: method, rtol, atol, max_step, jac_reuse.
        t_final: Duration [s].
        n_rhs: Right-hand-side evaluations (those of the Jacobians included).
        n_jac: Finite-difference Jacobians computed.
        wall_time: Wall time of the integration [s].
        extra: Anything else the caller records (JSON-friendly).
    """

    plant: dict = field(default_factory=dict)
    environment: dict = field(default_factory=dict)
    controller: dict = field(default_factory=dict)
    solver: dict = field(default_factory=dict)
    t_final: float = 0.0
    n_rhs: int = 0
    n_jac: int = 0
    wall_time: float = 0.0
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-friendly form (what :meth:`Trajectory.save` writes)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: object) -> TrajectoryMeta:
        """The meta of :meth:`to_dict`; SnakePinError on anything else."""
        if not isinstance(data, dict):
            raise SnakePinError(f"trajectory meta must be a JSON object, got {type(data).__name__}")
        names = {f.name: f for f in fields(cls)}
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise SnakePinError(f"trajectory meta has unknown entries {unknown}")
        for key in ("plant", "environment", "controller", "solver", "extra"):
            if key in data and not isinstance(data[key], dict):
                raise SnakePinError(f"trajectory meta {key!r} must be a JSON object")
        for key in ("t_final", "n_rhs", "n_jac", "wall_time"):
            if key in data and not isinstance(data[key], (int, float)):
                raise SnakePinError(f"trajectory meta {key!r} must be a number")
        return cls(**data)

    def rebuild_plant(self) -> Snake:
        """The plant's Snake (robot and environment) from this record.

        Raises:
            SnakePinError: The record holds neither a design nor a URDF.
        """
        from .design import SnakeDesign
        from .environments import environment_from_dict

        env = environment_from_dict(self.environment) if self.environment else None
        if "design" in self.plant:
            design = SnakeDesign(**self.plant["design"])
            return Snake.from_design(design, environment=env)
        head = str(self.plant.get("head", "tip"))
        if "urdf_text" in self.plant:
            return Snake.from_urdf_text(
                self.plant["urdf_text"],
                source=str(self.plant.get("urdf_path", "<string>")),
                head=head,
                environment=env,
            )
        if "urdf_path" in self.plant:  # a record without the text: the file, if still there
            kwargs = {} if env is not None else {"c_t": 0.0, "c_n": 0.0}
            return Snake.from_urdf(self.plant["urdf_path"], head=head, environment=env, **kwargs)
        raise SnakePinError("the trajectory records neither a design nor a URDF of its plant")


def plant_record(snake: Snake) -> dict:
    """The :attr:`TrajectoryMeta.plant` record of a Snake."""
    from dataclasses import asdict

    out: dict = {
        "n_links": snake.n_links,
        "link_names": list(snake.link_names),
        "source": snake.source,
    }
    if snake.design is not None:
        out["design"] = {k: list(v) if isinstance(v, tuple) else v
                         for k, v in asdict(snake.design).items()}  # fmt: skip
    else:
        out["urdf_text"] = snake.urdf_text
        out["urdf_path"] = snake.source
        out["head"] = "root" if snake.snake_model.head_is_root else "tip"
    return out


@dataclass
class Trajectory:
    """A sampled closed-loop run.

    Attributes:
        t: Sample times (T,) [s].
        x: States (T, N+2), layout of :class:`snake_pin.StateLayout`.
        xdot: Their derivatives (T, N+2).
        z: Controller states (T, n_z).
        state_names: Names of the columns of z.
        signals: Named recorded signals, each (T,) or (T, k).
        meta: The :class:`TrajectoryMeta` (plant, environment, controller, solver).

    The state's parts over the whole run, by name: :attr:`q`, :attr:`theta_n`, :attr:`p`
    and their rates :attr:`q_dot`, :attr:`theta_n_dot`, :attr:`p_dot`.
    """

    t: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    z: np.ndarray
    state_names: tuple[str, ...] = ()
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    meta: TrajectoryMeta = field(default_factory=TrajectoryMeta)

    @property
    def layout(self) -> StateLayout:
        """The :class:`StateLayout` of x."""
        return StateLayout(self.x.shape[1] - 2)

    @property
    def q(self) -> np.ndarray:
        """Joint angles (T, N-1) [rad]."""
        return self.layout.joint_angles(self.x)

    @property
    def q_dot(self) -> np.ndarray:
        """Joint rates (T, N-1) [rad/s]."""
        return self.layout.joint_angles(self.xdot)

    @property
    def theta_n(self) -> np.ndarray:
        """Head angle theta_N (T,) [rad]."""
        return self.layout.head_angle(self.x)

    @property
    def theta_n_dot(self) -> np.ndarray:
        """Head angle rate (T,) [rad/s]."""
        return self.layout.head_angle(self.xdot)

    @property
    def p(self) -> np.ndarray:
        """CM position (T, 2) [m], WORLD."""
        return self.layout.cm_position(self.x)

    @property
    def p_dot(self) -> np.ndarray:
        """CM velocity (T, 2) [m/s], WORLD."""
        return self.layout.cm_position(self.xdot)

    @property
    def link_angles(self) -> np.ndarray:
        """Absolute link angles (T, N) [rad], tail first."""
        return self.layout.link_angles(self.x)

    def __getattr__(self, name: str):
        # controller states and signals by name: traj.phi_o, traj.theta_ref ...
        if name.startswith("__"):
            raise AttributeError(name)
        names = self.__dict__.get("state_names", ())
        if name in names:
            return self.z[:, names.index(name)]
        sig = self.__dict__.get("signals", {})
        if name in sig:
            return sig[name]
        raise AttributeError(f"Trajectory has no field, state or signal {name!r}")

    @property
    def n_links(self) -> int:
        """Number of links N."""
        return self.x.shape[1] - 2

    def save(self, path: str | os.PathLike) -> Path:
        """Write to ``.npz`` atomically (a temporary file in the same folder, then a
        rename): arrays t, x, xdot, z, the signals, ``state_names``
        and ``meta`` (JSON text of :meth:`TrajectoryMeta.to_dict`); each signal once, by its
        name (a signal may not take one of those six names, nor ``file`` or
        ``allow_pickle``, the keywords of numpy.savez_compressed)."""
        path = Path(path)
        arrays = {"t": self.t, "x": self.x, "xdot": self.xdot, "z": self.z}
        for name, value in self.signals.items():
            if name in _RESERVED or name in arrays:
                raise SnakePinError(f"a signal cannot be named {name!r} (reserved in the file)")
            if name in _SAVEZ_KEYWORDS:
                raise SnakePinError(
                    f"a signal cannot be named {name!r} (a keyword of numpy.savez_compressed)"
                )
            arrays[name] = value
        arrays["state_names"] = np.array(self.state_names, dtype=str)
        arrays["meta"] = np.array(json.dumps(self.meta.to_dict(), allow_nan=True))
        atomic_write(
            path, lambda f: np.savez_compressed(f, allow_pickle=True, **arrays), binary=True
        )
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Trajectory:
        """Read a trajectory written by :meth:`save`.

        Raises:
            SnakePinError: The file is missing, truncated, not an ``.npz`` or not
                a trajectory (the message says which file and why).
        """
        try:
            with np.load(path, allow_pickle=False) as data:
                if not hasattr(data, "files"):
                    raise ValueError("not an .npz archive")
                if len(data.files) > _MAX_ARRAYS:
                    raise ValueError(f"more than {_MAX_ARRAYS} arrays")
                signals = {k: data[k] for k in data.files if k not in _RESERVED}
                t, x, xdot, z = (np.asarray(data[k], dtype=float) for k in ("t", "x", "xdot", "z"))
                names = tuple(str(s) for s in np.atleast_1d(data["state_names"]))
                meta_text = str(data["meta"])
        except (OSError, KeyError, ValueError, TypeError, zipfile.BadZipFile, EOFError) as exc:
            reason: object = exc
            if "allow_pickle" in str(exc):  # numpy's message for a file that is not .npz
                reason = "not an .npz archive"
            raise SnakePinError(f"cannot read trajectory {path}: {reason}") from None
        if t.ndim != 1 or x.ndim != 2 or x.shape[0] != len(t) or x.shape[1] < 4:
            raise SnakePinError(f"cannot read trajectory {path}: t must be (T,), x (T, N+2)")
        if xdot.shape != x.shape or z.ndim != 2 or z.shape != (len(t), len(names)):
            raise SnakePinError(f"cannot read trajectory {path}: xdot, z do not fit t and x")
        for name, value in signals.items():
            if value.ndim == 0 or value.shape[0] != len(t):
                raise SnakePinError(f"cannot read trajectory {path}: signal {name!r} has shape "
                                    f"{value.shape}, not ({len(t)}, ...)")  # fmt: skip
        if len(meta_text) > _MAX_META_CHARS:
            raise SnakePinError(
                f"cannot read trajectory {path}: meta is over {_MAX_META_CHARS} chars"
            )
        try:
            meta = TrajectoryMeta.from_dict(json.loads(meta_text))
        except (ValueError, RecursionError, TypeError) as exc:
            raise SnakePinError(f"cannot read trajectory {path}: bad meta ({exc})") from None
        return cls(t=t, x=x, xdot=xdot, z=z, state_names=names, signals=signals, meta=meta)


class _Progress:
    """A tqdm progress bar over simulated time [s] (renders in terminals and Jupyter)."""

    def __init__(self, t_final: float) -> None:
        from tqdm.auto import tqdm

        fmt = "{l_bar}{bar}| {n:.1f}/{total:g} s [{elapsed}<{remaining}]"
        self.bar = tqdm(total=t_final, desc="simulate", bar_format=fmt)
        self.t_max = 0.0
        self.t_shown = 0.0
        self.step = t_final / 200.0

    def update(self, t: float) -> None:
        if t > self.t_max:
            self.t_max = t
            if t - self.t_shown >= self.step:
                self.bar.update(t - self.t_shown)
                self.t_shown = t

    def close(self) -> None:
        self.bar.update(self.t_max - self.t_shown)
        self.bar.close()


def _not_finite(t: float, y: np.ndarray, tau: ArrayLike | None) -> SimulationError:
    """The error to raise when the state or its derivative is not finite."""
    if not np.all(np.isfinite(y)):
        bad = np.flatnonzero(~np.isfinite(y))
        return SimulationError(
            f"simulation diverged at t = {t:.6g} s: state entries {bad.tolist()} are not finite",
            t=float(t),
        )
    torques = "?" if tau is None else np.asarray(tau).tolist()
    return SimulationError(
        f"simulation diverged at t = {t:.6g} s: non-finite accelerations (torques {torques})",
        t=float(t),
    )


class _ClosedLoopRHS:
    """y = [x, xdot, z] -> dy/dt: the controller's torques, the PLANT's forward dynamics.

    Counts its calls in ``n_calls``.
    """

    def __init__(
        self, plant: Snake, controller: Controller, progress: ProgressSink | None = None
    ) -> None:
        self.forward = plant.forward_dynamics
        self.control = controller.control
        self.progress = progress
        self.size = plant.n_links + 2
        self.n_calls = 0

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        self.n_calls += 1
        n = self.size
        x = y[:n]
        xdot = y[n : 2 * n]
        try:
            tau, z_dot = self.control(t, x, xdot, y[2 * n :])
            xddot = self.forward(x, xdot, tau)
        except StateError:  # a non-finite state or torque
            raise _not_finite(t, y, None) from None
        if self.progress is not None:
            self.progress.update(t)
        # y needs no check of its own: y0 is finite, and y stays finite as long as every
        # dy is
        dy, finite = stack_derivative(xdot, xddot, z_dot)
        if not finite:
            raise _not_finite(t, y, tau)
        return dy


class _ReusedJacobian:
    """Finite-difference Jacobian of rhs(t, y), reused for up to ``reuse`` seconds of t.

    For the implicit solvers the Jacobian only enters the Newton iteration matrix, not the
    error control: an older one costs at most a few more iterations, never accuracy. The
    closed loop's stiff part (the head-angle loop, k_theta = 500) has constant gains, so
    its Jacobian changes slowly; reusing it saves most of the N + 2 ... 2N + 6
    evaluations each fresh one costs. (It also avoids scipy's own numerical Jacobian for
    Radau/BDF, whose step factor grows without bound on a column that is exactly zero,
    e.g. d/dp_x for a path along the x-axis, until it probes the model at infinity.)
    """

    def __init__(self, rhs: Callable[[float, np.ndarray], np.ndarray], reuse: float) -> None:
        self.rhs = rhs
        self.reuse = reuse
        self.t = -math.inf  # where the Jacobian in use was computed
        self.t_asked = math.nan  # the last time the solver asked for one
        self.J: np.ndarray | None = None
        self.n_fresh = 0

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        # a second request at the same t means the Newton iteration failed with the
        # Jacobian given: then a fresh one
        again, self.t_asked = t == self.t_asked, t
        if self.J is not None and abs(t - self.t) <= self.reuse and not again:
            return self.J
        f0 = self.rhs(t, y)
        h = _FD_STEP * np.maximum(np.abs(y), 1.0)
        J = np.empty((len(f0), len(y)))
        yj = y.copy()
        for j, hj in enumerate(h.tolist()):
            yj[j] = y[j] + hj
            J[:, j] = (self.rhs(t, yj) - f0) / (yj[j] - y[j])
            yj[j] = y[j]
        self.t, self.J = t, J
        self.n_fresh += 1
        return J


_EPS = np.finfo(float).eps
_FD_STEP = math.sqrt(_EPS)


_METHODS = {"LSODA": LSODA, "RK45": RK45, "RK23": RK23, "DOP853": DOP853, "Radau": Radau,
            "BDF": BDF}  # fmt: skip
#: The solver names :func:`simulate` accepts (scipy's OdeSolver classes).
SOLVERS = tuple(_METHODS)


def _integrate(rhs, y0, t_final, t_eval, method, rtol, atol, max_step, jac, *, jump=None,
               size=0, max_rhs=None, max_wall_time=None):  # fmt: skip
    """Step a scipy OdeSolver from 0 to t_final; return (t_eval, Y) sampled on t_eval.

    What solve_ivp does for simulate(), without its generic event machinery (which
    costs about as much per step as a right-hand side of the paper robot): the
    divergence check runs on each accepted step only (never on Jacobian probes or
    rejected trial steps); when max |y| crosses the limit, the crossing is located on the
    step's dense output as solve_ivp locates a terminal event. After each accepted step,
    ``jump(t, x, xdot, z)`` may return a new controller state (a discrete switch, e.g. of
    the active way-point): the solver then restarts from there. The work is bounded: more
    than ``max_rhs`` evaluations or ``max_wall_time`` seconds raise RunBudgetError, and
    a solver whose steps stay below ``_STALL_STEP`` x max(1, t) for ``_STALL_STEPS`` steps
    in a row raises SimulationError (stalled).
    """
    solver_class = _METHODS.get(method) if isinstance(method, str) else method
    if not (isinstance(solver_class, type) and issubclass(solver_class, OdeSolver)):
        raise SimulationError(
            f"solver setup failed: method must be one of {', '.join(_METHODS)} or an "
            f"OdeSolver class, got {method!r}"
        )
    options = {"rtol": rtol, "atol": atol, "max_step": max_step}
    if jac is not None:
        options["jac"] = jac

    def start(t0, y_start):
        try:
            return solver_class(rhs, t0, y_start, t_final, **options)
        except ValueError as exc:
            raise SimulationError(f"solver setup failed: {exc}") from None

    solver = start(0.0, y0)
    name = method if isinstance(method, str) else method.__name__
    limit = _DIVERGENCE_LIMIT
    ts, ys = [t_eval[:1]], [y0[:, None]]  # the first sample is y0 itself
    i = 1
    n_eval = len(t_eval)
    clock = time.perf_counter()
    tiny = 0
    while solver.status == "running":
        try:
            message = solver.step()
        except ValueError as exc:  # e.g. a StateError or ControllerError from the loop
            raise SimulationError(
                f"solver {name} failed at t = {solver.t:.6g} s: {exc}", t=float(solver.t)
            ) from None
        if solver.status == "failed":
            raise SimulationError(
                f"solver {name} failed at t = {solver.t:.6g} s: {message}", t=float(solver.t)
            )
        t, y = solver.t, solver.y
        values = y.tolist()
        if max(values) >= limit or -min(values) >= limit:
            raise _diverged(solver)
        if i < n_eval and t_eval[i] <= t:
            j = int(np.searchsorted(t_eval, t, side="right"))
            ts.append(t_eval[i:j])
            ys.append(solver.dense_output()(t_eval[i:j]))
            i = j
        step = t - solver.t_old if solver.t_old is not None else math.inf
        tiny = tiny + 1 if step < _STALL_STEP * max(1.0, abs(t)) else 0
        if tiny >= _STALL_STEPS:
            raise SimulationError(
                f"solver {name} stalled at t = {t:.6g} s: {tiny} steps in a row below "
                f"{_STALL_STEP:g} x max(1, t) (a stiff or singular closed loop; check the gains "
                "and the tolerances)",
                t=float(t),
            )
        if max_rhs is not None and rhs.n_calls > max_rhs:
            raise RunBudgetError(
                f"run budget exceeded: more than {max_rhs} right-hand-side evaluations by "
                f"t = {t:.6g} s",
                t=float(t),
            )
        if max_wall_time is not None and time.perf_counter() - clock > max_wall_time:
            raise RunBudgetError(
                f"wall-time budget of {max_wall_time:g} s exceeded at t = {t:.6g} s", t=float(t)
            )
        if jump is not None and solver.status == "running":
            z_new = jump(t, y[:size], y[size : 2 * size], y[2 * size :])
            if z_new is not None:
                y_new = np.concatenate([y[: 2 * size], np.asarray(z_new, dtype=float)])
                if jac is not None:
                    jac.J = None  # the loop changed: a fresh Jacobian
                solver = start(t, y_new)
    return np.concatenate(ts), np.hstack(ys).T


def _diverged(solver) -> SimulationError:
    """The error of a step on which max |y| reached the divergence limit."""
    limit = _DIVERGENCE_LIMIT
    sol = solver.dense_output()

    def margin(t):
        return limit - float(np.max(np.abs(sol(t))))

    t_old, t = solver.t_old, solver.t
    t_stop = t if margin(t_old) <= 0 else brentq(margin, t_old, t, xtol=4 * _EPS, rtol=4 * _EPS)
    bad = np.flatnonzero(np.abs(sol(t_stop)) >= 0.999 * limit)
    return SimulationError(
        f"simulation diverged at t = {t_stop:.6g} s: state entries {bad.tolist()} reached "
        f"{limit:g} (layout [x, xdot, z])",
        t=float(t_stop),
    )


def closed_loop_rhs(
    plant: Snake, controller: Controller, *, progress: ProgressSink | None = None
) -> _ClosedLoopRHS:
    """The right-hand side ``rhs(t, y)`` that :func:`simulate` integrates, y = [x, xdot, z].

    Args:
        plant: The simulated robot in its environment.
        controller: A :class:`Controller`.
        progress: Optional object whose ``update(t)`` is called at every evaluation.

    Returns:
        The callable; ``rhs.n_calls`` counts its evaluations. It raises
        :class:`SimulationError` when the state or its derivative is not finite.
    """
    return _ClosedLoopRHS(plant, controller, progress)


def _positive_number(name: str, value, unit: str, upper: float = math.inf) -> float:
    """A finite float in (0, upper], or SimulationError naming the value (NaN fails)."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise SimulationError(f"{name} must be a number [{unit}], got {value!r}") from None
    if not (value > 0) or not (value <= upper) or not math.isfinite(value):
        bound = "" if upper == math.inf else f" and <= {upper:g}"
        raise SimulationError(f"{name} must be finite, > 0{bound} [{unit}], got {value}")
    return value


def simulate(
    plant: Snake,
    controller: Controller,
    x0: ArrayLike,
    xdot0: ArrayLike,
    t_final: float,
    *,
    z0: ArrayLike | None = None,
    dt_sample: float = 0.05,
    method: str = DEFAULT_METHOD,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    max_step: float = math.inf,
    jac_reuse: float | None = DEFAULT_JAC_REUSE,
    progress: bool = False,
    record_signals: bool = True,
    max_rhs: int | None = None,
    max_wall_time: float | None = None,
) -> Trajectory:
    """Integrate the closed loop: the controller's torques drive the PLANT's dynamics.

    ``simulate`` always integrates ``plant.forward_dynamics`` (its Pinocchio model plus
    its environment's forces) from the torques the controller returns; the controller
    computes them from time, the measured state and its own states only, with its own
    model of the robot (which may differ from the plant).

    Args:
        plant: The simulated robot: a :class:`snake_pin.Snake` with its environment, or any
            object with ``n_links`` and ``forward_dynamics(x, xdot, tau)`` (e.g. an
            independent reference model; then the meta records only ``n_links``).
        controller: Any object following the :class:`Controller` protocol.
        x0: Initial state (N+2,) [rad, rad, m].
        xdot0: Initial velocity (N+2,) [rad/s, rad/s, m/s].
        t_final: Duration [s] (> 0).
        z0: Initial controller state; default ``controller.initial_state()``.
        dt_sample: Sampling period of the returned trajectory [s]; at most
            :data:`MAX_SAMPLES` samples.
        method: One of :data:`SOLVERS` or a ``scipy.integrate.OdeSolver`` class.
        rtol, atol: Solver tolerances (finite, > 0; rtol >= 1e-13).
        max_step: Largest solver step [s].
        jac_reuse: For the implicit methods (LSODA, Radau, BDF): give the solver a
            finite-difference Jacobian of the closed loop and reuse it for up to this many
            seconds of simulated time [s] (0: a fresh one whenever the solver asks);
            None: the solver's own numerical Jacobian.
        progress: Show a progress bar (tqdm) on stderr.
        record_signals: Record ``controller.signals_batch`` at the sample times.
        max_rhs: Evaluation budget (RunBudgetError beyond it); default
            max(DEFAULT_MIN_RHS, DEFAULT_RHS_PER_SECOND x t_final).
        max_wall_time: Wall-time budget of the integration [s] (RunBudgetError beyond it);
            default none.

    A controller with a method ``jump(t, x, xdot, z)`` may switch its state after each
    accepted step (return the new z, or None); the solver restarts from there.

    Returns:
        The :class:`Trajectory`; its :class:`TrajectoryMeta` records the plant, the
        environment, the controller, the solver, the evaluation counts and the wall time.

    Raises:
        StateError: x0, xdot0 or z0 of the wrong shape or not finite.
        ControllerError: The controller is built for another number of links.
        SimulationError: Bad tolerances or durations, the state diverged, the solver
            failed or stalled (says when and why); RunBudgetError (a SimulationError) when
            a budget is exceeded.
    """
    n_links = getattr(controller, "n_links", None)
    if n_links is not None and n_links != plant.n_links:
        raise ControllerError(
            f"controller is built for {n_links} links, the plant has {plant.n_links}"
        )
    size = plant.n_links + 2
    x0 = check_vector(x0, size, "x0")
    xdot0 = check_vector(xdot0, size, "xdot0")
    names = tuple(getattr(controller, "state_names", ()))
    z0 = controller.initial_state() if z0 is None else z0
    z0 = check_vector(z0, len(names), "z0")
    t_final = _positive_number("t_final", t_final, "s")
    dt_sample = _positive_number("dt_sample", dt_sample, "s")
    rtol = _positive_number("rtol", rtol, "-", upper=1.0)
    atol = _positive_number("atol", atol, "-")
    if rtol < MIN_RTOL:
        raise SimulationError(f"rtol must be >= {MIN_RTOL:g} (double precision), got {rtol}")
    if not (max_step > 0):
        raise SimulationError(f"max_step must be > 0 [s], got {max_step}")
    if max_rhs is None:
        max_rhs = int(max(DEFAULT_MIN_RHS, DEFAULT_RHS_PER_SECOND * t_final))
    elif isinstance(max_rhs, bool) or not isinstance(max_rhs, int) or max_rhs < 1:
        raise SimulationError(f"max_rhs must be a whole number >= 1, got {max_rhs!r}")
    if max_wall_time is not None:
        max_wall_time = _positive_number("max_wall_time", max_wall_time, "s")
    n_samples = math.floor(t_final / dt_sample + 1e-9) + 1
    if n_samples > MAX_SAMPLES:
        raise SimulationError(
            f"t_final / dt_sample = {t_final:g} / {dt_sample:g} asks for {n_samples:.3g} "
            f"samples, more than MAX_SAMPLES = {MAX_SAMPLES:,}: raise dt_sample"
        )

    nz = len(names)
    bar = _Progress(t_final) if progress else None
    rhs = closed_loop_rhs(plant, controller, progress=bar)

    t_eval = np.arange(n_samples) * dt_sample
    if t_eval[-1] < t_final - 1e-12:
        t_eval = np.append(t_eval, t_final)
    y0 = np.concatenate([x0, xdot0, z0])

    jac = None
    method_name = method if isinstance(method, str) else getattr(method, "__name__", str(method))
    if jac_reuse is not None and method_name in _IMPLICIT:
        jac = _ReusedJacobian(rhs, float(jac_reuse))
    start = time.perf_counter()
    try:
        t_out, Y = _integrate(rhs, y0, t_final, t_eval, method, rtol, atol, max_step, jac,
                              jump=getattr(controller, "jump", None), size=size,
                              max_rhs=max_rhs, max_wall_time=max_wall_time)  # fmt: skip
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    traj = Trajectory(
        t=t_out,
        x=Y[:, :size],
        xdot=Y[:, size : 2 * size],
        z=Y[:, 2 * size :].reshape(len(t_out), nz),
        state_names=names,
        meta=TrajectoryMeta(
            plant=plant_record(plant) if isinstance(plant, Snake) else {"n_links": plant.n_links},
            environment=plant.environment.describe() if isinstance(plant, Snake) else {},
            controller=describe(controller),
            solver={
                "method": method_name,
                "rtol": rtol,
                "atol": atol,
                "max_step": max_step,
                "jac_reuse": jac_reuse if jac is not None else None,
            },
            t_final=t_final,
            n_rhs=rhs.n_calls,
            n_jac=0 if jac is None else jac.n_fresh,
            wall_time=wall,
        ),
    )
    if record_signals and hasattr(controller, "signals_batch"):
        traj.signals = controller.signals_batch(traj.t, traj.x, traj.xdot, traj.z)
    return traj


def describe(obj: object) -> dict[str, Any]:
    """A JSON-friendly description of a controller (its ``describe()`` if it has one)."""
    if hasattr(obj, "describe"):
        return obj.describe()
    return {"type": type(obj).__name__}
