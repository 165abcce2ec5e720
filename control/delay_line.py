"""A delay line kept in the controller state z: the history of one measured signal.

The leader-follower scheme (74) of Liljebäck et al. (T-RO 2010) delays the MEASURED head
joint angle phi_{n-1}(t) by (n - i - 1) Delta t. A controller holds only parameters (the
house rule: a run is a pure function of its configuration), so the history lives in z and
changes only through ``jump``, which ``simulate`` calls after every accepted step:

* **Samples on a fixed grid** t_k = k h (k = 0, 1, ...), value and rate (phi, phidot),
  in a ring of K = ceil(horizon / h) + 2 slots, with the index of the newest sample.
  When an accepted step at t passes grid times, :meth:`DelayLine.record` fills them by the
  cubic Hermite interpolant between the newest sample (t_k, phi_k, phidot_k) and the
  measured (t, phi(t), phidot(t)) (phidot is measured too: it is xdot). The solver
  restarts at each such jump, i.e. about every h.
* **Reading**: :meth:`DelayLine.value_at` interpolates the ring by cubic Hermite.
* **Before t = 0** (ambiguity 11): the history is the piecewise-linear curve through the
  pre-fill nodes (s_k, v_k) = (-k Delta, v_k), k = 0..P-1 (for (74): v_k = phi_{n-1-k}(0),
  so that phi_{i,ref}(0) = phi_i(0) and the initial curl travels back along the body),
  held constant before the oldest node. The grid sample at t = 0 is the measured
  (phi(0), phidot(0)).

Error. Both interpolations are cubic Hermite with exact end rates, so on a smooth signal
each is within H^4 / 384 max|d4 phi / dt4| of it (H = h when reading, H <= h + step when
recording). Measured for phi = 0.5 sin(1.6 t + 0.3) + 0.1 with solver steps of 1-50 ms:
max error 8e-6 to 1.1e-5 rad at h = 0.175 s (the controller's default Delta t / 4),
1.3e-4 to 1.8e-4 rad at h = 0.35 s, 6e-7 to 1.7e-6 rad at h = 0.0875 s. Where phi has a
kink (the head joint just after a head-reference switch: its rate jumps within ~1 ms, the
fast pole k_D / inertia of the PD) the error is O(h |jump of phidot|) over the one grid
interval around it: measured 0.10 rad at h = 0.175 s (0.067 rad at h = 0.0875 s) for a
jump of 7 rad/s (a 100 deg reference step through k_P / k_D = 4 1/s); linear
interpolation would give up to 0.3 rad. A query newer than the newest sample (only if a
solver step exceeds Delta t - h: keep ``max_step`` below that) is extrapolated linearly
from it, and one older than the ring (only if t goes backwards) reads its oldest interval.

Cost: the line adds 1 + P + 2K entries to z (78 for the paper's robot at h = 0.175 s), and
the solver restarts at every grid time (with LSODA, a fresh finite-difference Jacobian
over the whole state each time it asks for one after a restart).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from snake_pin.compile import compiled

from .joint_pd import positive_number

__all__ = ["DelayLine", "hermite", "read_history"]

_GRID_SLACK = 1e-9  # a grid time within this fraction of h of t counts as passed


@compiled
def hermite(u, t_span, v0, r0, v1, r1):
    """The cubic Hermite interpolant on [t0, t0 + t_span] at u = (s - t0) / t_span:
    (value, rate) from the end values v0, v1 and rates r0, r1 (floats)."""
    u2 = u * u
    u3 = u2 * u
    value = ((2.0 * u3 - 3.0 * u2 + 1.0) * v0 + (u3 - 2.0 * u2 + u) * t_span * r0
             + (3.0 * u2 - 2.0 * u3) * v1 + (u3 - u2) * t_span * r1)  # fmt: skip
    rate = (6.0 * (u2 - u) * (v0 - v1) / t_span + (3.0 * u2 - 4.0 * u + 1.0) * r0
            + (3.0 * u2 - 2.0 * u) * r1)  # fmt: skip
    return value, rate


@compiled
def read_history(part, s, prefill, n_samples, h, spacing, out):
    """phi at the past times s (m,) [s] into out (m,): the pre-fill curve through the nodes
    (-k spacing, prefill[k]) for s <= 0 (held before the oldest), the ring of ``part``
    (the :class:`DelayLine` layout) by cubic Hermite for s > 0, extrapolated linearly from
    the newest sample beyond it."""
    newest = int(part[0])
    n_pre = prefill.shape[0]
    base = 1 + n_pre
    for j in range(s.shape[0]):
        sj = s[j]
        if sj <= 0.0 or newest < 0:
            back = min(max(-sj, 0.0) / spacing, n_pre - 1.0)
            k = min(int(back), n_pre - 2) if n_pre > 1 else 0
            w = back - k
            out[j] = prefill[k] if n_pre == 1 else (1.0 - w) * prefill[k] + w * prefill[k + 1]
            continue
        k0 = int(math.floor(sj / h))
        oldest = max(0, newest - n_samples + 1)
        if k0 >= newest:
            i = newest % n_samples
            out[j] = part[base + i] + part[base + n_samples + i] * (sj - newest * h)
            continue
        k0 = max(k0, oldest)
        u = min(max(sj / h - k0, 0.0), 1.0)
        i0, i1 = k0 % n_samples, (k0 + 1) % n_samples
        out[j] = hermite(u, h, part[base + i0], part[base + n_samples + i0],
                         part[base + i1], part[base + n_samples + i1])[0]  # fmt: skip
    return out


@dataclass(frozen=True)
class DelayLine:
    """The layout and the pure update/read functions of a history kept in z.

    The part of z it owns (``size`` entries) is [newest index k (-1: not yet primed),
    pre-fill values v_0..v_{P-1}, ring values phi(t_k) (K), ring rates phidot(t_k) (K)].

    Attributes:
        dt: Grid interval h [s] (> 0).
        horizon: Longest delay that will be read [s] (>= 0).
        spacing: Time between pre-fill nodes Delta [s] (> 0).
        n_prefill: Number of pre-fill nodes P (>= 1).
    """

    dt: float
    horizon: float
    spacing: float
    n_prefill: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "dt", positive_number("history_dt", self.dt, "s"))
        object.__setattr__(self, "horizon",
                           positive_number("horizon", self.horizon, "s", zero=True))  # fmt: skip
        object.__setattr__(self, "spacing", positive_number("spacing", self.spacing, "s"))
        if self.n_prefill < 1:
            raise ValueError("n_prefill must be >= 1")

    @property
    def n_samples(self) -> int:
        """Ring length K = ceil(horizon / h) + 2."""
        return math.ceil(self.horizon / self.dt - _GRID_SLACK) + 2

    @property
    def size(self) -> int:
        """Entries of z the line owns: 1 + P + 2K."""
        return 1 + self.n_prefill + 2 * self.n_samples

    def state_names(self, prefix: str) -> tuple[str, ...]:
        """Names of its z entries: ``{prefix}_index``, ``{prefix}_prefill_k``,
        ``{prefix}_slot_k``, ``{prefix}_rate_slot_k``."""
        return (
            f"{prefix}_index",
            *(f"{prefix}_prefill_{k}" for k in range(self.n_prefill)),
            *(f"{prefix}_slot_{k}" for k in range(self.n_samples)),
            *(f"{prefix}_rate_slot_{k}" for k in range(self.n_samples)),
        )

    def _split(self, part: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        p, k = self.n_prefill, self.n_samples
        return int(part[0]), part[1 : 1 + p], part[1 + p : 1 + p + k], part[1 + p + k :]

    def newest(self, part: np.ndarray) -> int:
        """Index k of the newest grid sample (at t_k = k h), -1 if not primed."""
        return int(part[0])

    def unprimed(self) -> np.ndarray:
        """The part before the first accepted step, when the initial state is not known."""
        part = np.zeros(self.size)
        part[0] = -1.0
        return part

    def primed(self, prefill, value0: float, rate0: float = 0.0) -> np.ndarray:
        """The part at t = 0: pre-fill values v_k (P,) and the sample (phi(0), phidot(0))."""
        part = np.zeros(self.size)
        _, nodes, values, rates = self._split(part)
        nodes[:] = prefill
        values[0], rates[0] = value0, rate0
        return part

    def record(self, part: np.ndarray, t: float, value: float, rate: float) -> np.ndarray | None:
        """The (primed) part after an accepted step at t [s] with measured (phi(t),
        phidot(t)): the grid samples t_newest < t_k <= t filled by the cubic Hermite
        interpolant from the newest sample, or None if no grid time was passed."""
        newest = self.newest(part)
        if newest < 0:
            raise ValueError("record() needs a primed delay line (see primed())")
        k_end = math.floor(t / self.dt + _GRID_SLACK)
        if k_end <= newest:
            return None
        part = np.array(part, dtype=float)
        _, _, values, rates = self._split(part)
        ring = self.n_samples
        t0 = newest * self.dt
        v0, r0 = values[newest % ring], rates[newest % ring]
        span = t - t0
        for k in range(newest + 1, k_end + 1):
            values[k % ring], rates[k % ring] = hermite((k * self.dt - t0) / span, span,
                                                        v0, r0, value, rate)  # fmt: skip
        part[0] = float(k_end)
        return part

    def value_at(self, part: np.ndarray, s, prefill=None) -> np.ndarray:
        """phi(s) [rad] at past times s [s] (1-D array): the ring for s > 0, the pre-fill
        curve for s <= 0 (its values in the part, or ``prefill`` (P,) instead: the
        controller's reading before the line is primed)."""
        if prefill is None:
            prefill = part[1 : 1 + self.n_prefill]
        s = np.asarray(s, dtype=float)
        return read_history(part, s, np.asarray(prefill, dtype=float), self.n_samples,
                            self.dt, self.spacing, np.empty(s.shape[0]))  # fmt: skip
