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
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.integrate import solve_ivp

from .dynamics import Snake
from .errors import ControllerError, SimulationError, SnakePinError
from .state import check_vector

__all__ = ["Controller", "ControlOutput", "Trajectory", "simulate", "DEFAULT_METHOD"]

#: Default integrator and tolerances (chosen from the benchmarks, see README).
DEFAULT_METHOD = "LSODA"
DEFAULT_RTOL = 1e-8
DEFAULT_ATOL = 1e-9

_DIVERGENCE_LIMIT = 1e6  # |state entry| beyond this is called divergence


@dataclass(frozen=True)
class ControlOutput:
    """What a controller returns at one instant.

    Attributes:
        tau: Joint torques (N-1,) [N m], ordered as q.
        z_dot: Time derivative of the controller state (n_states,).
        xddot: Optional: the closed-loop xddot the controller already knows
            (e.g. from the partial linearisation); when given, simulate() uses
            it instead of a second forward-dynamics call. It must equal
            ``snake.forward_dynamics(x, xdot, tau)``.
    """

    tau: np.ndarray
    z_dot: np.ndarray
    xddot: np.ndarray | None = None


@runtime_checkable
class Controller(Protocol):
    """What :func:`simulate` needs from a controller.

    Attributes:
        n_links: The number of links the controller is built for, or None if any.
        state_names: Names of the controller states z (may be empty).

    Optionally, a method ``signals(snake, t, x, xdot, z) -> dict`` returns named
    signals (references, errors, torques) that :func:`simulate` records at the
    sample times.
    """

    n_links: int | None
    state_names: tuple[str, ...]

    def initial_state(self) -> np.ndarray:
        """z at t = 0 (len(state_names),)."""

    def control(
        self, snake: Snake, t: float, x: np.ndarray, xdot: np.ndarray, z: np.ndarray
    ) -> ControlOutput:
        """Torques and controller-state derivative at time t [s]."""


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
        meta: JSON-serialisable description of the run (snake, controller, solver).
    """

    t: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    z: np.ndarray
    state_names: tuple[str, ...] = ()
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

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
        """Write to ``.npz``: arrays t, x, xdot, z, each controller state and signal
        by name, and ``meta`` (JSON text)."""
        path = Path(path)
        arrays = {"t": self.t, "x": self.x, "xdot": self.xdot, "z": self.z}
        for i, name in enumerate(self.state_names):
            arrays[name] = self.z[:, i]
        for name, value in self.signals.items():
            arrays[f"signal__{name}"] = value
            arrays.setdefault(name, value)
        arrays["state_names"] = np.array(self.state_names, dtype=str)
        arrays["meta"] = np.array(json.dumps(self.meta))
        np.savez_compressed(path, **arrays)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Trajectory:
        """Read a trajectory written by :meth:`save`."""
        try:
            with np.load(path, allow_pickle=False) as data:
                signals = {
                    k[len("signal__") :]: data[k] for k in data.files if k.startswith("signal__")
                }
                return cls(
                    t=data["t"],
                    x=data["x"],
                    xdot=data["xdot"],
                    z=data["z"],
                    state_names=tuple(str(s) for s in data["state_names"]),
                    signals=signals,
                    meta=json.loads(str(data["meta"])),
                )
        except (OSError, KeyError, ValueError) as exc:
            raise SnakePinError(f"cannot read trajectory {path}: {exc}") from None


class _Progress:
    """A one-line progress bar on stderr, updated at most every 0.5 s."""

    def __init__(self, t_final: float, stream=None):
        self.t_final = t_final
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self.last = -1.0
        self.t_max = 0.0

    def update(self, t: float):
        self.t_max = max(self.t_max, t)
        now = time.perf_counter()
        if now - self.last < 0.5:
            return
        self.last = now
        frac = min(1.0, self.t_max / self.t_final) if self.t_final > 0 else 1.0
        elapsed = now - self.start
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        self.stream.write(
            f"\r[{bar}] {100 * frac:5.1f}%  t = {self.t_max:7.2f} / {self.t_final:g} s  "
            f"elapsed {elapsed:6.1f} s  left ~{eta:6.1f} s"
        )
        self.stream.flush()

    def close(self):
        self.last = -1.0
        self.update(self.t_max)
        self.stream.write("\n")
        self.stream.flush()


def simulate(
    snake: Snake,
    controller: Controller,
    x0,
    xdot0,
    t_final: float,
    *,
    z0=None,
    dt_sample: float = 0.05,
    method: str = DEFAULT_METHOD,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    max_step: float = math.inf,
    progress: bool = False,
    record_signals: bool = True,
) -> Trajectory:
    """Integrate the closed loop of ``snake`` under ``controller`` with scipy's solve_ivp.

    Args:
        snake: The robot.
        controller: Any object following the :class:`Controller` protocol.
        x0: Initial state (N+2,) [rad, rad, m].
        xdot0: Initial velocity (N+2,) [rad/s, rad/s, m/s].
        t_final: Duration [s] (> 0).
        z0: Initial controller state; default ``controller.initial_state()``.
        dt_sample: Sampling period of the returned trajectory [s].
        method: solve_ivp method ("LSODA", "RK45", "DOP853", "Radau", "BDF").
        rtol, atol: Solver tolerances.
        max_step: Largest solver step [s].
        progress: Show a progress bar on stderr.
        record_signals: Evaluate ``controller.signals`` at the sample times.

    Returns:
        The :class:`Trajectory`, with ``meta["n_rhs"]`` the number of
        right-hand-side evaluations and ``meta["wall_time"]`` [s].

    Raises:
        StateError: x0, xdot0 or z0 of the wrong shape or not finite.
        ControllerError: The controller is built for another number of links.
        SimulationError: The state diverged or the solver failed (says when and why).
    """
    n_links = getattr(controller, "n_links", None)
    if n_links is not None and n_links != snake.n_links:
        raise ControllerError(
            f"controller is built for {n_links} links, the snake has {snake.n_links}"
        )
    size = snake.layout.size
    x0 = check_vector(x0, size, "x0")
    xdot0 = check_vector(xdot0, size, "xdot0")
    names = tuple(getattr(controller, "state_names", ()))
    z0 = controller.initial_state() if z0 is None else z0
    z0 = check_vector(z0, len(names), "z0")
    try:
        t_final = float(t_final)
        dt_sample = float(dt_sample)
    except (TypeError, ValueError):
        raise SimulationError("t_final and dt_sample must be numbers") from None
    if not math.isfinite(t_final) or t_final <= 0:
        raise SimulationError(f"t_final must be finite and > 0 [s], got {t_final}")
    if not math.isfinite(dt_sample) or dt_sample <= 0:
        raise SimulationError(f"dt_sample must be finite and > 0 [s], got {dt_sample}")

    nz = len(names)
    counter = [0]
    bar = _Progress(t_final) if progress else None

    def rhs(t, y):
        counter[0] += 1
        x, xdot, z = y[:size], y[size : 2 * size], y[2 * size :]
        if not np.all(np.isfinite(y)):
            bad = np.flatnonzero(~np.isfinite(y))
            raise SimulationError(
                f"simulation diverged at t = {t:.6g} s: state entries {bad.tolist()} "
                "are not finite",
                t=float(t),
            )
        out = controller.control(snake, t, x, xdot, z)
        xddot = out.xddot if out.xddot is not None else snake.forward_dynamics(x, xdot, out.tau)
        if bar is not None:
            bar.update(t)
        dy = np.empty_like(y)
        dy[:size] = xdot
        dy[size : 2 * size] = xddot
        dy[2 * size :] = out.z_dot
        if not np.all(np.isfinite(dy)):
            raise SimulationError(
                f"simulation diverged at t = {t:.6g} s: non-finite accelerations "
                f"(torques {np.asarray(out.tau).tolist()})",
                t=float(t),
            )
        return dy

    n_samples = int(math.floor(t_final / dt_sample + 1e-9)) + 1
    t_eval = np.arange(n_samples) * dt_sample
    if t_eval[-1] < t_final - 1e-12:
        t_eval = np.append(t_eval, t_final)
    y0 = np.concatenate([x0, xdot0, z0])

    def diverged(t, y):  # checked on accepted steps only (not on Jacobian probes)
        return _DIVERGENCE_LIMIT - np.max(np.abs(y))

    diverged.terminal = True
    start = time.perf_counter()
    try:
        sol = solve_ivp(
            rhs,
            (0.0, t_final),
            y0,
            method=method,
            t_eval=t_eval,
            rtol=rtol,
            atol=atol,
            max_step=max_step,
            events=diverged,
        )
    except SimulationError:
        if bar is not None:
            bar.close()
        raise
    except ValueError as exc:
        raise SimulationError(f"solver setup failed: {exc}") from None
    wall = time.perf_counter() - start
    if bar is not None:
        bar.close()
    if not sol.success:
        t_stop = float(sol.t[-1]) if sol.t.size else 0.0
        raise SimulationError(
            f"solver {method} failed at t = {t_stop:.6g} s: {sol.message}", t=t_stop
        )
    if sol.status == 1:  # the divergence event fired
        t_stop = float(sol.t_events[0][0])
        y_stop = sol.y_events[0][0]
        bad = np.flatnonzero(np.abs(y_stop) >= 0.999 * _DIVERGENCE_LIMIT)
        raise SimulationError(
            f"simulation diverged at t = {t_stop:.6g} s: state entries {bad.tolist()} reached "
            f"{_DIVERGENCE_LIMIT:g} (layout [x, xdot, z])",
            t=t_stop,
        )
    Y = sol.y.T
    traj = Trajectory(
        t=sol.t,
        x=Y[:, :size],
        xdot=Y[:, size : 2 * size],
        z=Y[:, 2 * size :].reshape(len(sol.t), nz),
        state_names=names,
        meta={
            "snake": {
                "source": snake.source,
                "n_links": snake.n_links,
                "link_names": list(snake.link_names),
            },
            "controller": describe(controller),
            "solver": {"method": method, "rtol": rtol, "atol": atol, "max_step": max_step},
            "n_rhs": counter[0],
            "wall_time": wall,
            "t_final": t_final,
        },
    )
    if record_signals and hasattr(controller, "signals"):
        rows = [
            controller.signals(snake, t, x, xd, z)
            for t, x, xd, z in zip(traj.t, traj.x, traj.xdot, traj.z, strict=True)
        ]
        if rows:
            traj.signals = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    return traj


def describe(obj) -> dict:
    """A JSON-friendly description of a controller (its ``describe()`` if it has one)."""
    if hasattr(obj, "describe"):
        return obj.describe()
    return {"type": type(obj).__name__}
