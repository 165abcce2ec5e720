"""Pinocchio's ``Data`` for a snake: what it costs, and building it only when it fits.

Pinocchio 4.1's Data always allocates four nv x nv x nv tensors (the second-order RNEA
derivatives) and a 6 x nv x nv one (kinematic Hessians), whether or not they are used
(upstream: stack-of-tasks/pinocchio#2949). snake_pin never uses them, but a long snake
pays for them: a Data is O(N^3) in memory and in the time to zero it.
"""

from __future__ import annotations

import os

import pinocchio as pin

from .errors import ModelSizeError

__all__ = ["CRBA_CONVENTION", "data_bytes", "available_memory", "make_data"]

#: The frame convention of every ``pin.crba`` call of snake_pin. CRBA's WORLD variant gives
#: the same M as LOCAL (to 1e-15 relative) and is ~2.5x faster at N = 64 (measured with
#: benchmarks/bench.py, Pinocchio 4.1); it is equal at N = 4.
CRBA_CONVENTION = pin.Convention.WORLD


def data_bytes(nv: int) -> int:
    """Estimated size of a ``pin.Data`` for a model of ``nv`` velocity dofs [bytes].

    Pinocchio 4.1's Data always allocates four nv x nv x nv tensors (the second-order
    RNEA derivatives) and a 6 x nv x nv one (kinematic Hessians), whether or not they
    are used (upstream: stack-of-tasks/pinocchio#2949). They dominate for long snakes:
    0.27 GiB at N = 200, 3.9 GiB at N = 500, 30.5 GiB at N = 1000.
    """
    return 8 * (4 * nv**3 + 6 * nv**2 + 64 * nv**2)


def available_memory() -> int | None:
    """Memory a new allocation can have [bytes]: MemAvailable of /proc/meminfo (Linux);
    elsewhere the physical memory (``os.sysconf``), an upper bound; None if neither is
    known."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def make_data(model: pin.Model, n_links: int | None = None) -> pin.Data:
    """A ``pin.Data`` for ``model``, checked against the free memory first.

    Built with ``pin.Data(model)``, not ``model.createData()``: the latter returns the
    Data by value and the Python binding copies it, which doubles its memory and costs
    13 times the time for long snakes (measured at N = 400: 8.8 s and 4.2 GB against
    0.67 s and 2.1 GB). See :func:`data_bytes` for why a Data costs O(nv^3).

    Args:
        model: The Pinocchio model.
        n_links: Number of links N, for the error message (default nv - 2).

    Raises:
        ModelSizeError: if the Data needs more memory than is available, before any
            is allocated (or if the allocation fails anyway).
    """
    n = model.nv - 2 if n_links is None else n_links
    needed = data_bytes(model.nv)
    available = available_memory()
    if available is not None and needed > available:
        raise ModelSizeError(
            f"a snake of {n} links needs about {needed / 2**30:.1f} GiB for Pinocchio's "
            f"Data (four nv^3 tensors of second-order derivatives, nv = {model.nv}), "
            f"but only {available / 2**30:.1f} GiB is available",
            n_links=n,
            needed_bytes=needed,
            available_bytes=available,
        )
    try:
        return pin.Data(model)
    except MemoryError as exc:
        raise ModelSizeError(
            f"Pinocchio could not allocate the Data of a snake of {n} links "
            f"(about {needed / 2**30:.1f} GiB)",
            n_links=n,
            needed_bytes=needed,
            available_bytes=available,
        ) from exc
