"""The environment fields of a spec: :mod:`snake_control.config.environment`, re-exported.

The table of the environment parameters and their defaults lives in the configuration
tree (:mod:`snake_control.config`); a :class:`~snake_control.experiments.RunSpec` and the
command line use it from there, through this name.
"""

from __future__ import annotations

from ..config.environment import (
    ENVIRONMENT_FIELDS,
    ENVIRONMENT_KINDS,
    MODEL_SCALES,
    EnvField,
    check_field,
    check_kind,
    fields_of,
    make_environment,
    model_design,
)

__all__ = [
    "ENVIRONMENT_FIELDS",
    "ENVIRONMENT_KINDS",
    "MODEL_SCALES",
    "EnvField",
    "check_field",
    "check_kind",
    "fields_of",
    "make_environment",
    "model_design",
]
