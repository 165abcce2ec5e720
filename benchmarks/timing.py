"""Timing helpers: costs measured against a bare ``pin.aba`` call in the same run.

The machine may be shared, so absolute times are noisy. Every cost is therefore
measured *interleaved* with its yardstick: round after round, a block of yardstick
calls, then a block of calls of the function, and the ratio of the two is taken per
round. The report is the median over rounds (and the minimum time per call, the
least disturbed estimate of the absolute cost).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["Cost", "calls_per_block", "interleaved_cost", "round_robin_costs", "time_block"]


def time_block(fn: Callable[[], object], number: int) -> float:
    """Seconds per call of ``fn`` over ``number`` back-to-back calls."""
    loop = range(number)
    start = time.perf_counter()
    for _ in loop:
        fn()
    return (time.perf_counter() - start) / number


def calls_per_block(fn: Callable[[], object], target_s: float = 0.01) -> int:
    """How many calls of ``fn`` take about ``target_s`` seconds (at least 1)."""
    fn()  # warm up
    n = 1
    while True:
        t = time_block(fn, n) * n
        if t >= target_s / 4 or n >= 1_000_000:
            return max(1, int(n * target_s / max(t, 1e-9)))
        n *= 4


@dataclass(frozen=True)
class Cost:
    """Time per call of a function and its ratio to the yardstick.

    Attributes:
        seconds: Median over rounds of the time per call [s].
        seconds_min: Minimum over rounds [s].
        ratio: Median over rounds of (time per call) / (yardstick time per call).
        ratio_min_over_min: min(time per call) / min(yardstick time per call).
        yardstick_seconds: Median yardstick time per call in the same rounds [s].
        rounds: Number of rounds.
    """

    seconds: float
    seconds_min: float
    ratio: float
    ratio_min_over_min: float
    yardstick_seconds: float
    rounds: int

    def as_dict(self) -> dict:
        return {
            "seconds": self.seconds,
            "seconds_min": self.seconds_min,
            "aba_ratio": self.ratio,
            "aba_ratio_min_over_min": self.ratio_min_over_min,
            "aba_seconds": self.yardstick_seconds,
            "rounds": self.rounds,
        }


def interleaved_cost(
    fn: Callable[[], object],
    yardstick: Callable[[], object],
    rounds: int = 15,
    target_s: float = 0.01,
) -> Cost:
    """Cost of ``fn`` per call, in seconds and in yardstick calls, measured interleaved.

    Args:
        fn: The function to time (no arguments).
        yardstick: The reference call (the bare ``pin.aba``).
        rounds: Number of (yardstick block, fn block) rounds.
        target_s: Approximate duration of each block [s].
    """
    n_fn = calls_per_block(fn, target_s)
    n_ref = calls_per_block(yardstick, target_s)
    times, refs, ratios = [], [], []
    for _ in range(rounds):
        ref = time_block(yardstick, n_ref)
        t = time_block(fn, n_fn)
        ref = min(ref, time_block(yardstick, n_ref))  # both sides of the fn block
        times.append(t)
        refs.append(ref)
        ratios.append(t / ref)
    return Cost(
        seconds=statistics.median(times),
        seconds_min=min(times),
        ratio=statistics.median(ratios),
        ratio_min_over_min=min(times) / min(refs),
        yardstick_seconds=statistics.median(refs),
        rounds=rounds,
    )


def round_robin_costs(
    fns: dict, yardstick: Callable[[], object], rounds: int = 15, target_s: float = 0.01
) -> tuple[dict, dict, float, float]:
    """Time per call of each function, all timed in the same rounds.

    Each round times one block of every function and of the yardstick, so that the
    differences between them (the profile of an evaluation) see the same machine state.

    Returns:
        ({name: median s per call}, {name: min s per call}, median yardstick s per call,
        min yardstick s per call).
    """
    blocks = {name: calls_per_block(fn, target_s) for name, fn in fns.items()}
    n_ref = calls_per_block(yardstick, target_s)
    times: dict = {name: [] for name in fns}
    refs = []
    for _ in range(rounds):
        refs.append(time_block(yardstick, n_ref))
        for name, fn in fns.items():
            times[name].append(time_block(fn, blocks[name]))
    return (
        {name: statistics.median(v) for name, v in times.items()},
        {name: min(v) for name, v in times.items()},
        statistics.median(refs),
        min(refs),
    )
