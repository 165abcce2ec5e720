"""Ctrl-C inside the controller's compiled law raises KeyboardInterrupt, never a crash.

Boxing a NamedTuple on the return from a compiled call runs its Python ``__new__``; a
SIGINT handled there crashed the interpreter (a segfault). It showed as the command line's
Ctrl-C test exiting -11 instead of 130 once the paper's run integrated in under 1 s, so
that the signal arrived while ``simulate`` recorded the controller's signals.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from snake_pin.compile import is_interrupt

REPO = Path(__file__).resolve().parents[2]

# Sends SIGINT at random instants while the law is evaluated at every sample of a run
# (signals_batch), and counts how the interrupts arrive: as KeyboardInterrupt, or as the
# SystemError numba wraps one in (what simulate turns back into KeyboardInterrupt).
SCRIPT = textwrap.dedent(
    """
    import os, random, signal, threading, time
    from snake_control.config import PAPER, build_run
    from snake_pin.compile import is_interrupt

    # Ctrl-C raises KeyboardInterrupt here even when the test runner was started with
    # SIGINT ignored (a background job), which Python would otherwise keep
    signal.signal(signal.SIGINT, signal.default_int_handler)
    run = build_run(PAPER)
    traj = run.simulate(t_final=2.0, record_signals=False)
    x, xdot, z = traj.x, traj.xdot, traj.z
    run.controller.signals_batch(traj.t, x, xdot, z)  # every kernel compiled or loaded
    random.seed(0)
    caught = 0
    for _ in range(ROUNDS):
        timer = threading.Timer(random.uniform(0.0, 0.01),
                                lambda: os.kill(os.getpid(), signal.SIGINT))
        timer.start()
        try:
            start = time.perf_counter()
            while time.perf_counter() - start < 0.03:
                run.controller.signals_batch(traj.t, x, xdot, z)
        except KeyboardInterrupt:
            caught += 1
        except SystemError as exc:
            assert is_interrupt(exc), exc
            caught += 1
        timer.join()
    print(caught)
    """
)


@pytest.mark.parametrize("rounds", [40])
def test_sigint_during_the_compiled_law_is_a_keyboard_interrupt(rounds):
    run = subprocess.run([sys.executable, "-c", SCRIPT.replace("ROUNDS", str(rounds))],
                         cwd=REPO, capture_output=True, text=True, timeout=300)  # fmt: skip
    assert run.returncode == 0, (run.returncode, run.stderr[-2000:])
    assert int(run.stdout.split()[-1]) == rounds  # every interrupt arrived as one


def test_is_interrupt_follows_numbas_chain_of_system_errors():
    def wrapped(cause: BaseException, times: int) -> BaseException:
        exc = cause
        for _ in range(times):
            outer = SystemError("returned a result with an exception set")
            outer.__cause__ = exc
            exc = outer
        return exc

    assert is_interrupt(wrapped(KeyboardInterrupt(), 1))
    assert is_interrupt(wrapped(KeyboardInterrupt(), 3))
    assert is_interrupt(KeyboardInterrupt())
    assert not is_interrupt(wrapped(ValueError("no"), 2))
    assert not is_interrupt(SystemError("no cause"))
