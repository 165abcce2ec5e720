"""One run: :func:`run_one` simulates a :class:`RunSpec` and returns its outcome row.

The controller and the simulation of a spec are built in one place,
:func:`simulate_spec`: the plant is :func:`snake_for` (the design in the spec's
environment), the controller's model :func:`model_for` (the model's design in the
model's environment, :mod:`.plant`). Each process builds each Snake once (keyed by
the JSON of its design and environment) and each design's Pinocchio model once
(:func:`snake_control.config.robot.snake_of`, the configuration tree's cache), so
worker processes pay for a model only on their first run.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from numbers import Integral, Real

import numpy as np

from snake_pin import SimulationError, Snake, SnakePinError
from snake_pin.errors import RunBudgetError

from ..config import build_run
from ..metrics import cost_of_transport, mean_forward_speed, path_following_summary
from ..obstacle_metrics import obstacle_summary
from .columns import COLUMNS, EXTRA_COLUMNS, OBSTACLE_COLUMNS, OUTCOME_COLUMNS
from .spec import RunSpec, as_spec

__all__ = ["model_for", "run_one", "simulate_spec", "snake_for", "trajectory_for"]


def snake_for(spec: RunSpec) -> Snake:
    """The plant of ``spec``: its design in its environment, built once per process
    (:func:`snake_control.config.build_run` of :meth:`RunSpec.to_config`)."""
    return build_run(spec.to_config()).plant


def model_for(spec: RunSpec) -> Snake:
    """The controller's model of ``spec``, built once per process.

    The plant itself when the model is exact; else the design with its link masses and
    inertias times ``model_mass_scale``, in ``model_environment`` (or the plant's kind of
    environment) with its friction scaled (see :mod:`snake_control.config.world`).
    """
    return build_run(spec.to_config()).model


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
        return dict.fromkeys(EXTRA_COLUMNS)
    e = np.asarray(s["theta_error"])[after]
    edot = np.asarray(s["theta_error_dot"])[after] if "theta_error_dot" in s else 0 * e
    f = np.asarray(s["f_theta"])[after] if "f_theta" in s else None
    z = traj.z[after]
    return {
        "max_head_error_state_norm_after_settle": float(np.max(np.hypot(e, edot))),
        "max_abs_f_theta_after_settle_rad_per_s2": None if f is None else float(np.abs(f).max()),
        "max_phi_state_norm_after_settle": float(np.max(np.hypot(z[:, 0], z[:, 1])))
        if z.shape[1] >= 2
        else None,
        "mean_forward_speed_after_settle_m_per_s": mean_forward_speed(traj, t_start=settle),
        "cost_of_transport_after_settle_dimensionless": cost_of_transport(traj, t_start=settle)
        if "tau" in s
        else None,
        "max_abs_joint_angle_after_settle_rad": float(np.abs(traj.q[after]).max(initial=0.0)),
        "max_abs_joint_torque_after_settle_N_m": float(
            np.abs(np.asarray(s["tau"])[after]).max(initial=0.0)
        )
        if "tau" in s
        else None,
    }


def _obstacle_outcomes(traj) -> dict:
    """The :data:`OBSTACLE_COLUMNS` of ``traj`` (:func:`obstacle_summary`; the largest
    contact force over the links)."""
    summary = obstacle_summary(traj)
    force = summary["max_contact_force_N"]
    summary["max_contact_force_N"] = None if force is None else float(max(force, default=0.0))
    return {k: summary.get(k) for k in OBSTACLE_COLUMNS}


def _joint_outcomes(traj, settle: float) -> dict:
    """What a run of another controller than path following measures after ``settle``:
    its largest joint angle and torque (no head, path or compensator figures)."""
    after = traj.t >= settle
    s = traj.signals or {}
    out = dict.fromkeys(OUTCOME_COLUMNS)
    out["t_final_s"] = float(traj.t[-1])
    if after.any():
        out["max_abs_joint_angle_after_settle_rad"] = float(np.abs(traj.q[after]).max(initial=0.0))
        if "tau" in s:
            tau = np.abs(np.asarray(s["tau"])[after])
            out["max_abs_joint_torque_after_settle_N_m"] = float(tau.max(initial=0.0))
    return out


def _outcomes(traj, spec: RunSpec) -> dict:
    """The outcome columns of a finished run of ``spec``."""
    settle = spec.settle
    if spec.controller_kind == "path_following":
        summary = path_following_summary(
            traj, joint_settle=settle, head_settle=settle, path_tolerance=spec.path_tolerance
        )
        summary.update(_extras(traj, settle))
    else:
        summary = _joint_outcomes(traj, settle)
    summary.update(_obstacle_outcomes(traj))
    return {k: summary.get(k) for k in OUTCOME_COLUMNS}


def simulate_spec(spec: RunSpec):
    """Simulate ``spec``: the trajectory.

    The one place where a spec becomes a run: ``build_run(spec.to_config())`` (the
    configuration tree's one builder, as the command line and the examples use), simulated
    by :meth:`snake_control.config.Run.simulate`; ``simulate`` enforces the spec's
    ``max_rhs`` (its default budget when None) and records the evaluations spent
    (``traj.meta.n_rhs``, or the error's ``n_rhs``) and the configuration
    (``traj.meta.extra["config"]``).

    Raises:
        SimulationError: The run diverged or the solver failed (RunBudgetError
            when the ``max_rhs`` budget is exceeded).
    """
    return build_run(spec.to_config()).simulate()


def trajectory_for(spec: RunSpec | Mapping):
    """The trajectory of ``spec`` (what :func:`run_one` measures), e.g. to plot one run.

    Raises:
        SimulationError: The run diverged, the solver failed or exceeded ``max_rhs``.
        ExperimentError: ``spec`` is not a valid spec.
    """
    spec = as_spec(spec)
    return simulate_spec(spec)


def run_one(spec: RunSpec | Mapping) -> dict:
    """Run one experiment and return its table row; never raises on a failed run.

    Args:
        spec: A :class:`RunSpec` (or a mapping of its parameters).

    Returns:
        A dict with the columns ``run_id``, :data:`PARAMETER_COLUMNS`,
        :data:`STATUS_COLUMNS`, :data:`OUTCOME_COLUMNS` (None when the run
        failed or a figure is not measurable, e.g. a decay rate of a short run; the
        path-following figures only for ``controller.kind = "path_following"``, the
        contact figures only among obstacles)
        and ``wall_time_s`` [s]. ``status`` is "ok"; "diverged" when the run
        raised :class:`snake_pin.SimulationError` (state diverged or solver
        gave up; ``error`` says when and why); "error" for any other
        SnakePinError (e.g. the compensator is undefined), an exceeded
        ``max_rhs`` budget or an unexpected exception (its type and text, on
        one line).
        Every value except ``wall_time_s`` is a deterministic function of the spec.

    Raises:
        ExperimentError: Only if ``spec`` is not a valid spec.
    """
    spec = as_spec(spec)
    row = {"run_id": spec.run_id, **spec.row_parameters()}
    start = time.perf_counter()
    status, error, t_stop = "ok", None, None
    outcomes = dict.fromkeys(OUTCOME_COLUMNS)
    n_rhs = None
    try:
        traj = simulate_spec(spec)
        n_rhs = traj.meta.n_rhs
        outcomes = _outcomes(traj, spec)
        t_stop = float(traj.t[-1])
    except RunBudgetError as exc:
        status, error, t_stop, n_rhs = "error", f"{type(exc).__name__}: {exc}", exc.t, exc.n_rhs
    except SimulationError as exc:
        status, error, t_stop, n_rhs = "diverged", f"{type(exc).__name__}: {exc}", exc.t, exc.n_rhs
    except SnakePinError as exc:
        status, error = "error", f"{type(exc).__name__}: {exc}"
        t_stop = getattr(exc, "t", None)
    except Exception as exc:  # noqa: BLE001 - a sweep must survive any failing run
        status, error = "error", f"{type(exc).__name__}: {exc}"
    row.update(
        status=status,
        diverged=status == "diverged",
        error=None if error is None else " ".join(error.split()),  # one line of CSV
        t_stop_s=t_stop,
        n_rhs=n_rhs,
    )
    row.update(outcomes)
    row["wall_time_s"] = time.perf_counter() - start
    return {k: _clean(row[k]) for k in COLUMNS}
