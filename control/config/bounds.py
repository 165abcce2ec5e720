"""The bounds of a run's values and the shortening of values quoted in error messages.

One table for the configuration tree (:mod:`snake_control.config`), the flat
:class:`~snake_control.experiments.RunSpec` and the command line
(:mod:`snake_control.experiments.values` re-exports it): ``t_final`` in
(0, :data:`MAX_T_FINAL`], ``dt_sample`` in (0, t_final] with at most :data:`MAX_SAMPLES`
samples, ``rtol`` in [:data:`MIN_RTOL`, :data:`MAX_RTOL`], ``atol`` in
[:data:`MIN_ATOL`, :data:`MAX_ATOL`], the integer ``max_rhs`` in [1, :data:`MAX_RHS`],
paths of at most :data:`MAX_PATH_POINTS` points and :data:`MAX_PATH_CHARS` characters.
It imports nothing of the controllers, so that the tree can validate while it loads.
"""

from __future__ import annotations

import math
import reprlib

from snake_pin.simulation import MAX_SAMPLES, MIN_RTOL

__all__ = [
    "MAX_ATOL",
    "MAX_PATH_CHARS",
    "MAX_PATH_POINTS",
    "MAX_RHS",
    "MAX_RTOL",
    "MAX_SAMPLES",
    "MAX_SHOWN_CHARS",
    "MAX_T_FINAL",
    "MIN_ATOL",
    "MIN_RTOL",
    "RUN_RANGES",
    "sample_count",
    "shorten",
    "shown",
]

#: Longest text of a value quoted in an error message [characters].
MAX_SHOWN_CHARS = 200
#: Longest run [s] (about 11.6 days simulated; the paper's run is 400 s). Beyond it the
#: default evaluation budget, 2e4 per simulated second, is no bound at all.
MAX_T_FINAL = 1e6
#: Loosest relative tolerance (``snake_pin.simulate`` refuses more); the tightest is
#: MIN_RTOL = 1e-13 (double precision cannot meet less).
MAX_RTOL = 1.0
#: Tightest absolute tolerance: below it the solver cannot meet the error test near a zero
#: state (measured on the paper's run at rtol 1e-13: 1e-20 runs, 1e-30 exhausts its
#: budget, 1e-100 stalls at t = 1.6e-42 s).
MIN_ATOL = 1e-20
#: Loosest absolute tolerance: an error of 1 rad or 1 m per step controls nothing.
MAX_ATOL = 1.0
#: Largest evaluation budget ``max_rhs`` (2**53: exact as a float, hence in every table,
#: and far inside int64).
MAX_RHS = 2**53
#: Most points of a ``waypoints:``/``spline:`` path, and the longest path text [characters].
MAX_PATH_POINTS = 10_000
MAX_PATH_CHARS = 1_000_000

#: The documented range of each bounded float field: name -> (low, high, unit); a low
#: bound of 0 is exclusive (> 0), any other is inclusive.
RUN_RANGES: dict[str, tuple[float, float, str]] = {
    "t_final": (0.0, MAX_T_FINAL, "s"),
    "dt_sample": (0.0, MAX_T_FINAL, "s"),
    "rtol": (MIN_RTOL, MAX_RTOL, "-"),
    "atol": (MIN_ATOL, MAX_ATOL, "-"),
}


class _Shown(reprlib.Repr):
    """reprlib with room for real values, and huge integers told by their size (their
    decimal text may not even exist: Python refuses to make more than 4300 digits)."""

    def __init__(self) -> None:
        super().__init__()
        self.maxlevel = 4
        self.maxtuple = self.maxlist = self.maxarray = self.maxdict = 16
        self.maxset = self.maxfrozenset = self.maxdeque = 16
        self.maxstring = self.maxother = MAX_SHOWN_CHARS
        self.maxlong = 60

    def repr_int(self, x, level):
        if x.bit_length() > 200:
            return f"<an integer of about {round(x.bit_length() * math.log10(2))} digits>"
        return super().repr_int(x, level)


_SHOWN = _Shown()


def shorten(text: str, limit: int = 4 * MAX_SHOWN_CHARS) -> str:
    """``text`` cut to ``limit`` characters (the cut said, with the full length): for the
    messages of other errors quoted in ours, which may quote a whole value."""
    if len(text) <= limit:
        return text
    return f"{text[: max(limit - 30, 0)]}... ({len(text):,} characters)"


def shown(value) -> str:
    """The repr of ``value`` for an error message: at most MAX_SHOWN_CHARS characters.

    Long strings, deep or long containers and huge integers are shortened (``...``),
    so a message about a 10 MB value is still one short line.
    """
    try:
        text = _SHOWN.repr(value)
    except Exception:  # noqa: BLE001 - a broken __repr__ must not hide the real error
        text = f"<{type(value).__name__}>"
    return shorten(text, MAX_SHOWN_CHARS)


def sample_count(t_final: float, dt_sample: float) -> int:
    """The number of samples ``snake_pin.simulate`` saves: floor(t_final / dt_sample) + 1."""
    return math.floor(t_final / dt_sample + 1e-9) + 1
