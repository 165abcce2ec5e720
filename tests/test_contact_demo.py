"""The demo of the hybrid plant: the paper robot (VIII-B) in the structured field under an
open-loop serpenoid with the joint PD, on the isotropic Coulomb ground (slow: seconds).

Run it with ``python -m pytest -q -s -m slow tests/test_contact_demo.py``: it prints the
wall time, the impacts, the largest complementarity residual and the largest depth.
"""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
from test_contact_hybrid import MAX_DEPTH, ROBOT, SerpenoidPD, start

import snake_pin
from snake_pin.contact import named_field

T_DEMO = float(os.environ.get("SNAKE_PIN_CONTACT_DEMO_T", "2.0"))  # [s]


@pytest.mark.slow
def test_demo_structured_field():
    plant = snake_pin.Snake.from_design(ROBOT, snake_pin.IsotropicCoulombGround(0.3, 1e-3))
    field = named_field("structured", mu=0.2)
    clock = time.perf_counter()
    traj = snake_pin.simulate(
        plant,
        SerpenoidPD(10),
        start(plant),
        np.zeros(12),
        T_DEMO,
        obstacles=field,
        method="RK45",
        rtol=1e-6,
        atol=1e-8,
        dt_sample=0.02,
    )
    wall = time.perf_counter() - clock
    c = traj.contact
    print(
        f"\ndemo: {T_DEMO:g} s simulated in {wall:.1f} s wall, {traj.meta.n_rhs} evaluations, "
        f"{c.n_impacts} impacts ({len(c.impacts)} link impacts), {c.n_detaches} detaches, "
        f"max residual {c.max_residual:.3g}, max depth {c.max_penetration:.3g} m "
        f"(deeper than {field.detach_tolerance:g} m for {c.penetration_time:.3g} s), "
        f"p = {traj.p[-1].round(4).tolist()} m, max |f_c| {np.abs(c.contact_force).max():.3g} N"
    )
    assert c.max_residual <= 1e-9
    assert c.max_penetration <= MAX_DEPTH
    assert c.n_impacts > 0
