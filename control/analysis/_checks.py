"""Input validation shared by the analysis modules (private)."""

from __future__ import annotations

import math
from numbers import Real

import numpy as np
from numpy.typing import ArrayLike

from snake_pin.errors import ControllerError


def _finite_scalar(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ControllerError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ControllerError(f"{name} must be finite, got {value!r}")
    return value


def _positive(name: str, value: object) -> float:
    value = _finite_scalar(name, value)
    if value <= 0.0:
        raise ControllerError(f"{name} must be > 0, got {value!r}")
    return value


def _negative_sum_beta(value: object) -> float:
    value = _finite_scalar("sum_beta", value)
    if value >= 0.0:
        raise ControllerError(f"sum_beta must be < 0 (Assumption I), got {value!r}")
    return value


def _gains(
    k_p: float, k_d: float, k_theta_p: float, k_theta_d: float
) -> tuple[float, float, float, float]:
    return (
        _positive("k_p", k_p),
        _positive("k_d", k_d),
        _positive("k_theta_p", k_theta_p),
        _positive("k_theta_d", k_theta_d),
    )


def _matrix(
    name: str, value: ArrayLike, shape: tuple[int | None, int | None] = (None, None)
) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ControllerError(f"{name} must be a real matrix, got {value!r}") from None
    if arr.ndim != 2 or any(
        s is not None and s != d for s, d in zip(shape, arr.shape, strict=True)
    ):
        raise ControllerError(f"{name} has shape {arr.shape}, expected {shape}")
    if arr.size == 0 or not np.all(np.isfinite(arr)):
        raise ControllerError(f"{name} must be non-empty with finite entries")
    return arr


def _square(name: str, value: ArrayLike) -> np.ndarray:
    arr = _matrix(name, value)
    if arr.shape[0] != arr.shape[1]:
        raise ControllerError(f"{name} must be square, got shape {arr.shape}")
    return arr


def _as_2d(name: str, value: ArrayLike, column: bool) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ControllerError(f"{name} must be a real matrix, got {value!r}") from None
    if arr.ndim == 1:
        arr = arr[:, None] if column else arr[None, :]
    return arr


def _system(a: ArrayLike, b: ArrayLike, c: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate (A, B, C); B may be 1-D (one input column), C 1-D (one output row)."""
    a = _square("a_hat", a)
    n = a.shape[0]
    b = _matrix("b_hat", _as_2d("b_hat", b, column=True), (n, None))
    c = _matrix("c_hat", _as_2d("c_hat", c, column=False), (None, n))
    return a, b, c


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr = np.array(arr)
    arr.setflags(write=False)
    return arr
