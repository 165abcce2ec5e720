"""The columns of a results table: their names, order and pandas dtypes.

One row per run: ``run_id``, the parameters (:data:`PARAMETER_COLUMNS`), the
status (:data:`STATUS_COLUMNS`), the outcomes (:data:`OUTCOME_COLUMNS`) and the
wall time (:data:`NONDETERMINISTIC_COLUMNS`). Units are in the column names
(``_s`` seconds, ``_m`` metres, ``_rad`` radians, ...); the parameter columns
are the configuration's dotted keys (:mod:`snake_control.experiments.keys`), in the units
of :class:`snake_control.config.RunConfig`.
"""

from __future__ import annotations

import pandas as pd

from . import keys

__all__ = [
    "BOOL_COLUMNS",
    "COLUMNS",
    "DETERMINISTIC_COLUMNS",
    "EXTRA_COLUMNS",
    "INT_COLUMNS",
    "NONDETERMINISTIC_COLUMNS",
    "OBSTACLE_COLUMNS",
    "OUTCOME_COLUMNS",
    "PARAMETER_COLUMNS",
    "STATUSES",
    "STATUS_COLUMNS",
    "STR_COLUMNS",
    "dtype_of",
]

#: Parameter columns of a row, in order: the configuration's sweepable leaves by dotted key
#: (:data:`snake_control.experiments.keys.PARAMETER_COLUMNS`; start.p0 as start.p0_x,
#: start.p0_y; start.q0 as JSON text), then metrics.settle_time, metrics.path_tolerance.
PARAMETER_COLUMNS = keys.PARAMETER_COLUMNS

#: Status columns of a row: "ok" / "diverged" / "error", whether the run diverged,
#: the error text (missing if ok), the time it stopped [s] and the number of
#: right-hand-side evaluations.
STATUS_COLUMNS = ("status", "diverged", "error", "t_stop_s", "n_rhs")

#: The values of the column ``status``.
STATUSES = ("ok", "diverged", "error")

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
    "along_track_distance_m",
    "path_laps",
    "joint_work_net_J",
    "joint_work_positive_J",
    "cost_of_transport_dimensionless",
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
    # the steady gait's cost and its demands on the joints (the gait optimiser's
    # objective and constraints, snake_control.optimize)
    "cost_of_transport_after_settle_dimensionless",
    "max_abs_joint_angle_after_settle_rad",
    "max_abs_joint_torque_after_settle_N_m",
    # among obstacles (snake_control.obstacle_metrics.obstacle_summary): the contact
    # record's figures (None without obstacles), the jams of the obstacle-aided controller
    # (None for another), and the CM's displacement along the world x-axis (every run)
    "n_impacts",
    "n_detaches",
    "max_contact_force_N",
    "max_complementarity_residual",
    "max_penetration_m",
    "jams_detected",
    "jams_resolved",
    "distance_x_m",
    "mean_velocity_x_m_per_s",
)

#: The outcome columns :func:`snake_control.experiments.run_one` adds to the summary's.
EXTRA_COLUMNS = OUTCOME_COLUMNS[
    OUTCOME_COLUMNS.index("max_head_error_state_norm_after_settle") : OUTCOME_COLUMNS.index(
        "n_impacts"
    )
]

#: The outcome columns of :func:`snake_control.obstacle_metrics.obstacle_summary`
#: (``max_contact_force_N``: the largest over the links).
OBSTACLE_COLUMNS = OUTCOME_COLUMNS[OUTCOME_COLUMNS.index("n_impacts") :]

#: Columns that differ between otherwise identical runs (excluded from equality).
NONDETERMINISTIC_COLUMNS = ("wall_time_s",)

#: The columns that are a deterministic function of the spec.
DETERMINISTIC_COLUMNS = ("run_id",) + PARAMETER_COLUMNS + STATUS_COLUMNS + OUTCOME_COLUMNS

#: Every column of a table, in order.
COLUMNS = DETERMINISTIC_COLUMNS + NONDETERMINISTIC_COLUMNS

#: Text columns (pandas ``string`` dtype, missing as ``pd.NA``): the text leaves of the
#: configuration among the parameters, and the row's own.
STR_COLUMNS = frozenset(
    {"run_id", "status", "error"} | {c for c, k in keys.LEAF_KINDS.items() if k == "str"}
)
#: Boolean columns (never missing).
BOOL_COLUMNS = frozenset({"diverged"})
#: Integer columns (pandas ``Int64``, missing as ``pd.NA``); every other column is float64.
INT_COLUMNS = frozenset(
    {"n_rhs", "n_impacts", "n_detaches", "jams_detected", "jams_resolved"}
    | {c for c, k in keys.LEAF_KINDS.items() if k == "int"}
)


def dtype_of(column: str):
    """The pandas dtype of a known column (float64 for the numeric ones, missing as NaN)."""
    if column in STR_COLUMNS:
        return pd.StringDtype()
    if column in BOOL_COLUMNS:
        return "bool"
    if column in INT_COLUMNS:
        return "Int64"
    return "float64"
