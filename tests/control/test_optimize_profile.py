"""The gait's amplitude profile (LateralUndulation.amplitude_slope, controller.gait.amplitude_slope)
against an independent numpy evaluation of its formula, through the kernel, the compiled
closed loop and the optimiser; the search's start from the averaged model; the runs of a
generation ordered longest first."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from snake_control.averaging import averaged_motion, optimal_delta, predicted_speed
from snake_control.config import PAPER
from snake_control.errors import ExperimentError, OptimizeError
from snake_control.experiments import RunSpec
from snake_control.gaits import LateralUndulation
from snake_pin.errors import ControllerError, SnakePinError

pytest.importorskip("cma")

from snake_control import optimize as opt  # noqa: E402
from snake_control.experiments.spec import as_base  # noqa: E402
from snake_control.optimize_engine import cost_order  # noqa: E402
from snake_control.optimize_space import (  # noqa: E402
    MEASURES,
    VARIABLES,
    Limits,
    Objective,
    SearchSpace,
)
from snake_control.optimize_start import start_point  # noqa: E402

SLOPE = "controller.gait.amplitude_slope"


def numpy_profile(alpha, slope, n_joints):
    """alpha_i = alpha (1 + s (2 i / (N - 2) - 1)), i = 0..N-2 (N - 2 = n_joints - 1); one
    joint: alpha."""
    if n_joints == 1:
        return np.array([alpha])
    i = np.arange(n_joints)
    return alpha * (1.0 + slope * (2.0 * i / (n_joints - 1) - 1.0))


@pytest.mark.parametrize("n_joints", [1, 2, 3, 9])
@pytest.mark.parametrize("slope", [-0.7, 0.0, 0.45])
def test_gait_law_is_the_formula(n_joints, slope):
    gait = LateralUndulation(alpha=0.4, omega=2.5, delta=0.9, amplitude_slope=slope)
    t = 1.37
    amp = numpy_profile(0.4, slope, n_joints)
    phase = 2.5 * t + 0.9 * np.arange(n_joints)
    S, dS, ddS = gait.evaluate(t, n_joints)
    np.testing.assert_allclose(S, amp * np.sin(phase), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(dS, amp * 2.5 * np.cos(phase), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(ddS, -amp * 2.5**2 * np.sin(phase), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(gait.amplitudes(n_joints), amp, rtol=1e-15)
    np.testing.assert_allclose(gait.peak_amplitude(n_joints), np.max(amp), rtol=1e-15)


def test_constant_amplitude_is_bit_identical_to_the_paper_law():
    gait = LateralUndulation(alpha=0.3, omega=math.pi, delta=2.1)
    S, dS, ddS = gait.evaluate(3.3, 3)
    phase = math.pi * 3.3 + 2.1 * np.arange(3)
    # the paper's (23) evaluated as before the profile: alpha * sin, alpha * omega * cos
    assert np.array_equal(S, np.array([0.3 * math.sin(p) for p in phase]))
    assert np.array_equal(dS, np.array([0.3 * math.pi * math.cos(p) for p in phase]))
    assert np.array_equal(ddS, np.array([-0.3 * math.pi * math.pi * math.sin(p) for p in phase]))


@pytest.mark.parametrize("slope", [1.0, -1.0, 1.5, math.nan, math.inf, "x"])
def test_bad_slope_is_a_named_error(slope):
    with pytest.raises(ControllerError, match="amplitude_slope"):
        LateralUndulation(amplitude_slope=slope)
    with pytest.raises(SnakePinError, match="amplitude_slope"):
        PAPER.replace({"controller.gait.amplitude_slope": slope})


def test_largest_joint_amplitude_is_bounded():
    with pytest.raises(ControllerError, match="largest joint amplitude"):
        LateralUndulation(alpha=900.0, amplitude_slope=0.5)  # 1350 rad > MAX_ALPHA


def test_configuration_leaf():
    assert PAPER.controller.gait.amplitude_slope == 0.0
    cfg = PAPER.replace({"controller.gait.amplitude_slope": 0.25})
    assert cfg.controller.gait.amplitude_slope == 0.25
    assert "controller.gait.amplitude_slope" in PAPER.keys()


def test_closed_loop_follows_the_profile():
    """A run started on the reference's angles at rest, through the engine's spec: the
    compiled control law's joint errors e_i = q_i - (alpha_i sin(omega t + i delta) + phi_o),
    alpha_i from numpy, obey (25) e'' + k_d e' + k_p e = 0 (exact model) from e(0) = 0,
    e'(0) = -alpha_i omega cos(i delta): the closed form, to the solver's tolerance."""
    from snake_control.experiments.runner import trajectory_for

    alpha, omega, delta, s = 0.35, 2.0, 1.1, 0.6
    amp = numpy_profile(alpha, s, 3)
    q0 = amp * np.sin(delta * np.arange(3))
    spec = RunSpec(t_final=2.0, alpha=alpha, omega=omega, delta=delta, q0=tuple(q0),
                   rtol=1e-10, atol=1e-12).replace(**{SLOPE: s})  # fmt: skip
    traj = trajectory_for(spec)
    t = traj.t[:, None]
    reference = amp * np.sin(omega * t + delta * np.arange(3)) + traj.z[:, :1]  # + phi_o
    r1, r2 = np.roots([1.0, spec.k_d, spec.k_p])  # real and distinct for k_p = k_d = 5
    v0 = -amp * omega * np.cos(delta * np.arange(3))
    expected = v0 / (r1 - r2) * (np.exp(r1 * t) - np.exp(r2 * t))
    np.testing.assert_allclose(traj.q - reference, expected, rtol=0, atol=1e-6)
    # the profile matters: the constant amplitude's closed form misses by far
    flat = alpha * np.sin(omega * t + delta * np.arange(3)) + traj.z[:, :1]
    flat_e = -alpha * omega * np.cos(delta * np.arange(3)) / (r1 - r2)
    miss = traj.q - flat - flat_e * (np.exp(r1 * t) - np.exp(r2 * t))
    assert np.abs(miss).max() > 0.05


def test_a_run_spec_carries_the_profile_leaf():
    plain = RunSpec(t_final=3.0)
    zero = plain.replace(**{SLOPE: 0.0})
    assert zero.run_id == plain.run_id and zero == plain  # slope 0: the paper's value
    tilted = plain.replace(**{SLOPE: 0.3})
    assert tilted.run_id != plain.run_id
    assert tilted.to_config().controller.gait.amplitude_slope == 0.3
    assert tilted.to_config().replace({SLOPE: 0.0}) == plain.to_config()
    base = as_base({"t_final": 3.0, SLOPE: -0.2})
    assert base.to_config().controller.gait.amplitude_slope == -0.2
    with pytest.raises(ExperimentError, match="amplitude_slope"):
        plain.replace(**{SLOPE: 1.0})


def test_averaged_model_takes_the_profile():
    gait = LateralUndulation(alpha=0.1, omega=math.pi, delta=1.0, amplitude_slope=0.5)
    motion = averaged_motion("tapered6", None, gait)
    expected = -1j * numpy_profile(0.1, 0.5, 5) * np.exp(1j * 1.0 * np.arange(5))
    np.testing.assert_allclose(motion.joint, expected, rtol=1e-15)
    # V stays quadratic in alpha at a fixed profile
    double = dataclasses.replace(gait, alpha=0.2)
    np.testing.assert_allclose(
        predicted_speed("tapered6", None, double), 4 * motion.forward_speed, rtol=1e-12
    )


# ---------------------------------------------------------------------------- the search


def slope_rows(specs):
    """Analytic runs: the speed peaks at alpha 0.5, delta 1.2, amplitude_slope 0.3."""
    out = []
    for s in specs:
        slope = dict(s.leaves).get(SLOPE, 0.0)
        speed = 0.1 - (s.alpha - 0.5) ** 2 - (s.delta - 1.2) ** 2 - (slope - 0.3) ** 2
        out.append({"run_id": s.run_id, VARIABLES["alpha"]: s.alpha, SLOPE: slope,
                    VARIABLES["omega"]: s.omega, VARIABLES["delta"]: s.delta,
                    MEASURES["status"]: "ok", MEASURES["speed"]: speed, MEASURES["cot"]: 1.0,
                    MEASURES["joint_angle"]: s.alpha,
                    MEASURES["torque"]: 0.1})  # fmt: skip
    return out


def test_search_over_the_amplitude_slope():
    space = SearchSpace({"alpha": (0.1, 1.0), "delta": (0.2, 3.0), "amplitude_slope": (-0.8, 0.8)})
    res = opt.optimize(space=space, budget=300, seed=2, evaluate=slope_rows)
    got = res.best_gait
    np.testing.assert_allclose([got["alpha"], got["delta"], got["amplitude_slope"]],
                               [0.5, 1.2, 0.3], atol=0.02)  # fmt: skip
    table = res.table[VARIABLES["amplitude_slope"]]
    assert table.between(-0.8, 0.8).all() and table.nunique() > 10


def test_joint_limit_uses_the_largest_joint_amplitude():
    space = SearchSpace({"alpha": (0.1, 1.0), "amplitude_slope": (-0.8, 0.8)})
    base = {"controller.gait.amplitude_slope": 0.0}
    first = start_point(as_base(base), space, Objective("speed"),
                        Limits(max_joint_angle=0.6))  # fmt: skip
    assert first.values["amplitude_slope"] == 0.0
    start = start_point(as_base(base), space, Objective("speed"),
                        Limits(max_joint_angle=0.6), {"amplitude_slope": 0.5})  # fmt: skip
    np.testing.assert_allclose(start.values["alpha"], 0.6 / 1.5, rtol=1e-15)
    np.testing.assert_allclose(first.values["alpha"], 0.6, rtol=1e-15)


@pytest.mark.parametrize("bounds", [(-1.0, 0.5), (-0.5, 1.0), (-2.0, 0.0), (0.2, math.nan)])
def test_bad_slope_bounds(bounds):
    with pytest.raises(OptimizeError, match="amplitude_slope|finite"):
        SearchSpace({"amplitude_slope": bounds})


# ---------------------------------------------------------------------------- the start

SPACE = SearchSpace({"alpha": (0.05, 0.6), "omega": (0.5, 4.0), "delta": (0.2, 3.0)})


def test_start_from_the_averaged_optimum_on_viscous_ground():
    base = RunSpec(t_final=5.0)
    start = start_point(base, SPACE, Objective("speed"), Limits())
    design, ground = base.snake_design(), base.plant_environment()
    delta = optimal_delta(design, ground, 4.0)
    np.testing.assert_allclose(start.values["delta"], delta, rtol=1e-9)
    np.testing.assert_allclose(start.values["delta"], optimal_delta("paper", None, 4.0), rtol=1e-9)
    assert start.values["alpha"] == 0.6 and start.values["omega"] == 4.0
    assert set(start.origins.values()) == {"averaged"}
    assert "viscous" in start.reason and start.predicted_speed > 0
    gait = LateralUndulation(alpha=0.6, omega=4.0, delta=start.values["delta"])
    np.testing.assert_allclose(start.predicted_speed, predicted_speed(design, ground, gait),
                               rtol=1e-12)  # fmt: skip
    # the search's first generation is there (sigma0 tiny), and the result records it
    res = opt.optimize(base, SPACE, budget=2, popsize=2, sigma0=1e-9, evaluate=slope_rows)
    assert res.start == start
    np.testing.assert_allclose(res.table[VARIABLES["delta"]], delta, rtol=1e-6)
    # the joint-angle limit caps alpha
    capped = start_point(base, SPACE, Objective("pareto"), Limits(max_joint_angle=0.4))
    assert capped.values["alpha"] == 0.4


def test_explicit_start_overrides_the_averaged_one():
    base = RunSpec(t_final=5.0)
    start = start_point(base, SPACE, Objective("speed"), Limits(), {"delta": 2.5, "omega": 1.0})
    assert start.values["delta"] == 2.5 and start.values["omega"] == 1.0
    assert start.origins == {"alpha": "averaged", "omega": "given", "delta": "given"}
    res = opt.optimize(base, SPACE, budget=2, popsize=2, sigma0=1e-9, start={"delta": 2.5},
                       evaluate=slope_rows)  # fmt: skip
    np.testing.assert_allclose(res.table[VARIABLES["delta"]], 2.5, rtol=1e-6)
    assert res.start.origins["delta"] == "given"


@pytest.mark.parametrize(
    ("base", "objective"),
    [
        ({"environment": "coulomb"}, Objective("speed")),
        ({"environment": "water"}, Objective("speed")),
        ({}, Objective("cot", target_speed=0.05)),
        ({"c_t": 1.0, "c_n": 1.0}, Objective("speed")),  # isotropic: no forward thrust
    ],
)
def test_elsewhere_the_centre_of_the_bounds(base, objective):
    start = start_point(RunSpec(**base), SPACE, objective, Limits())
    np.testing.assert_allclose(list(start.values.values()), (SPACE.low + SPACE.high) / 2)
    assert set(start.origins.values()) == {"centre"}
    assert start.predicted_speed is None and start.reason


def test_generation_runs_longest_first():
    specs = [RunSpec(alpha=a, omega=w) for a, w in [(0.1, 2.0), (0.5, 3.0), (0.2, 0.5), (0.3, 4.0)]]
    order = cost_order(specs)
    rates = [abs(s.alpha * s.omega) for s in specs]
    assert order == list(np.argsort(rates)[::-1])


@pytest.mark.parametrize(
    "bad",
    [
        ["--bounds", "amplitude_slope=-2:0.5"],
        ["--vary", "alpha,nope"],
        ["--set", "amplitude_slope=1.5"],
        ["--start", "amplitude_slope=0.9", "--vary", "amplitude_slope"],  # outside -0.5..0.5
    ],
)
def test_cli_profile_errors_before_any_run(tmp_path, bad, capsys):
    from snake_control.cli import main

    out = tmp_path / "run"
    assert main(["optimize", "--out", str(out), "--budget", "2", *bad]) in (1, 2)
    assert "error" in capsys.readouterr().err.lower()
    assert not out.exists()


def test_cli_varies_the_slope(tmp_path):
    import json

    import pandas as pd

    from snake_control.cli import main

    out = tmp_path / "run"
    args = ["optimize", "--out", str(out), "--budget", "2", "--popsize", "2", "--t-final", "1",
            "--vary", "amplitude_slope", "--bounds", "alpha=0.2:0.6", "--quiet"]  # fmt: skip
    assert main(args) in (0, 1)
    table = pd.read_csv(out / "optimize.csv")
    assert table[VARIABLES["amplitude_slope"]].between(-0.5, 0.5).all()
    assert (table["status"] == "ok").all()
    best = json.loads((out / "best_gait.json").read_text())
    assert set(best["gait"]) == {"alpha", "amplitude_slope"}
    assert best["start"]["origins"] == {"alpha": "averaged", "amplitude_slope": "centre"}
