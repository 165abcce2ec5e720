"""Memory per step of the Gymnasium env (each step is a ``simulate`` call, LSODA by
default) stays bounded (issue 22, item 13).

scipy 1.17's C LSODA wrapper keeps a reference to the ``rwork``/``iwork`` arrays of every
solver, so each ``simulate`` call leaked them: about 2.5 kB per env step. A fresh
subprocess (``timeout``: a hang fails instead of holding the suite) warms up, then takes
2,000 more steps and reports the growth of its resident set per step, which must stay
below 1,000 B (measured: 3.8-5.6 kB per step with the leak, about 310 B without it).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("gymnasium")

REPO = Path(__file__).resolve().parents[2]

SCRIPT = """\
import gc, json, os
import numpy as np
from snake_control.gym_env import PathFollowingEnv

def rss():
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")

env = PathFollowingEnv(episode_length=1e4, init_angle_noise=0.0, init_position_noise=0.0)
env.reset(seed=0)
action = np.zeros(env.action_space.shape)

def steps(n):
    for _ in range(n):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset(seed=0)

steps(500)
gc.collect()
before = rss()
steps({n})
gc.collect()
print(json.dumps({{"per_step": (rss() - before) / {n}}}))
"""


@pytest.mark.slow
def test_gym_steps_do_not_leak_lsoda_work_arrays():
    n = 2000
    path = os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT.format(n=n)],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "PYTHONPATH": path},
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    per_step = json.loads(proc.stdout.strip().splitlines()[-1])["per_step"]
    assert per_step < 1000.0, f"resident set grew {per_step:.0f} B per env step"
