"""Shared fixtures of the snake_pin test suite.

The closed-form reference model (tests/reference/closed_form.py, no Pinocchio) is
the yardstick; these fixtures build it from the same per-link arrays as a design.
"""

from __future__ import annotations

import numpy as np
import pytest
from reference.closed_form import ReferenceSnake


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator: every test draws the same numbers on every run."""
    return np.random.default_rng(20140601)


@pytest.fixture
def reference_of():
    """Build the ReferenceSnake of a SnakeDesign (links reversed with reverse=True)."""

    def build(design, reverse: bool = False) -> ReferenceSnake:
        arrays = [
            np.asarray(getattr(design, name), dtype=float)
            for name in ("link_length", "link_mass", "link_inertia", "c_t", "c_n")
        ]
        if reverse:
            arrays = [a[::-1] for a in arrays]
        return ReferenceSnake(*arrays)

    return build


@pytest.fixture
def random_state():
    """Draw (x, xdot): q in [-1, 1] rad, theta_N in [-pi, pi], p in [-2, 2] m, xdot ~ N(0, 1)."""

    def draw(rng: np.random.Generator, n_links: int) -> tuple[np.ndarray, np.ndarray]:
        x = np.concatenate(
            (
                rng.uniform(-1.0, 1.0, n_links - 1),
                rng.uniform(-np.pi, np.pi, 1),
                rng.uniform(-2.0, 2.0, 2),
            )
        )
        return x, rng.normal(0.0, 1.0, n_links + 2)

    return draw


@pytest.fixture
def assert_matches():
    """assert_allclose with rtol and an atol scaled to the magnitude of the expected value."""

    def check(actual, expected, rtol: float = 1e-9, err_msg: str = "", scale=None) -> float:
        """Return the relative error found; ``scale`` overrides max|expected| for atol."""
        actual = np.asarray(actual, dtype=float)
        expected = np.asarray(expected, dtype=float)
        if scale is None:
            scale = float(np.max(np.abs(expected))) if expected.size else 0.0
        np.testing.assert_allclose(
            actual, expected, rtol=rtol, atol=rtol * max(scale, 1e-300), err_msg=err_msg
        )
        # the relative error actually found, for the reports printed with pytest -s
        return float(np.max(np.abs(actual - expected)) / scale) if scale > 0 else 0.0

    return check


@pytest.fixture
def cluster(tmp_path):
    """A Dask scheduler and two workers on loopback, each its own process (the ``Cluster``
    of tests/test_dask_cluster.py), stopped and checked gone after the test."""
    from test_dask_cluster import Cluster

    c = Cluster(tmp_path)
    try:
        c.start()
        yield c
    finally:
        c.stop()
        assert all(p.poll() is not None for p in c.procs)
