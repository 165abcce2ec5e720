"""The VIII-B presets run past the times where a link deep in its own peg used to stop them
with TwoSidedContactError (slow: about a minute each)."""

from __future__ import annotations

import numpy as np
import pytest

from snake_control.config import build_run
from snake_control.config.scenarios import scenario

pytestmark = pytest.mark.slow


@pytest.mark.parametrize(
    ("name", "t_final", "stopped_at"),
    [
        ("liljeback2010-structured", 10.0, 9.76),  # link 1 1.8 cm into peg 4 [s]
        ("liljeback2010-unstructured", 14.5, 14.37),  # the head 3.7 cm into peg 22 [s]
    ],
)
def test_a_link_deep_in_its_own_peg_does_not_stop_the_preset(name, t_final, stopped_at):
    traj = build_run(scenario(name).replace({"solver.t_final": t_final})).simulate()
    assert traj.t[-1] == pytest.approx(t_final, abs=1e-12) and t_final > stopped_at
    record = traj.contact
    np.testing.assert_array_less(record.max_residual, 1e-9)  # complementarity held
    # the depth is reported, not hidden: more than a centimetre, less than a peg's radius
    assert 0.01 < record.max_penetration < 0.08
