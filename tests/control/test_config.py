"""The configuration tree (snake_control.config): validation, dotted keys, old keys, PAPER."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snake_control import scenario
from snake_control.config import (
    OLD_KEYS,
    PAPER,
    EnvironmentConfig,
    GuidanceConfig,
    RobotConfig,
    RunConfig,
    SolverConfig,
    StartConfig,
)
from snake_control.config.environment import ENVIRONMENT_FIELDS
from snake_control.errors import ExperimentError
from snake_control.experiments import RunSpec
from snake_pin.errors import ControllerError, SnakePinError

NAN, INF = float("nan"), float("inf")

#: (dotted key, bad value, the error class, a piece of the message besides the key)
BAD_VALUES = [
    ("controller.gait.alpha", NAN, ControllerError, "finite"),
    ("controller.gait.alpha", -0.1, ControllerError, ">= 0"),
    ("controller.gait.omega", INF, ControllerError, "finite"),
    ("controller.tracking.k_p", -1.0, ControllerError, "> 0"),
    ("controller.tracking.k_d", NAN, ControllerError, "finite"),
    ("controller.heading.k_theta_p", 0.0, ControllerError, "> 0"),
    ("controller.heading.k_theta_d", NAN, ControllerError, "finite"),
    ("controller.guidance.kind", "pid", ExperimentError, "'ilos'"),
    ("controller.guidance.look_ahead", 0.0, ExperimentError, "[m]"),
    ("controller.guidance.look_ahead", NAN, ExperimentError, "finite"),
    ("controller.guidance.sigma", -1.0, ExperimentError, "[m/s]"),
    ("controller.guidance.path", "ellipse:0,0,1", ExperimentError, "unknown path kind"),
    ("controller.guidance.path", "circle:0,0,-2", ExperimentError, "radius"),
    ("controller.guidance.accept_radius", 0.0, ExperimentError, "> 0"),
    ("controller.guidance.loop", "yes", ExperimentError, "true or false"),
    ("environment.kind", "mud", ExperimentError, "viscous"),
    ("environment.mu_t", -1.0, ExperimentError, ">= 0"),
    ("environment.eps", 0.0, ExperimentError, "eps"),
    ("environment.c_t", NAN, ExperimentError, "finite"),
    ("environment.c_n", (1.0, 2.0), ExperimentError, "N = 4 (one per link"),
    ("model.environment", "lava", ExperimentError, "coulomb"),
    ("model.mass_scale", NAN, ExperimentError, "finite"),
    ("model.c_n_scale", 0.0, ExperimentError, "> 0"),
    ("start.theta_n0", INF, ExperimentError, "[rad]"),
    ("start.p0", (1.0,), ExperimentError, "2 numbers"),
    ("start.p0", (NAN, 0.0), ExperimentError, "finite"),
    ("start.q0", (0.0, 0.0), ExperimentError, "N-1 = 3"),
    ("solver.t_final", 0.0, ExperimentError, "[s]"),
    ("solver.t_final", NAN, ExperimentError, "finite"),
    ("solver.dt_sample", 500.0, ExperimentError, "<= solver.t_final"),
    ("solver.method", "Euler", ExperimentError, "LSODA"),
    ("solver.rtol", NAN, ExperimentError, "finite"),
    ("solver.atol", -1e-9, ExperimentError, "[1e-20, 1]"),
    ("solver.t_final", 2e6, ExperimentError, "(0, 1e+06] [s]"),
    ("solver.rtol", 1e-14, ExperimentError, "[1e-13, 1]"),
    ("solver.max_rhs", 0, ExperimentError, "[1, "),
    ("solver.max_rhs", 2**60, ExperimentError, "[1, "),
    (
        "controller.guidance.path",
        "waypoints:" + "0,0;1,0;" * 6000,
        ExperimentError,
        "more than 10,000",
    ),  # fmt: skip
    ("controller.gait.omega", 10**400, ControllerError, "too large"),
    ("controller.tracking.k_p", 10**400, ControllerError, "huge integer"),
    ("controller.guidance.sigma", 10**400, ExperimentError, "finite"),
    ("solver.max_rhs", 2.5, ExperimentError, "integer"),
    ("robot.design", "no_such_robot", ExperimentError, "paper"),
    ("robot.head", "root", ExperimentError, "URDF"),
    ("robot.c_t", -1.0, ExperimentError, ">= 0"),
]


@pytest.mark.parametrize("key, value, cls, piece", BAD_VALUES)
def test_a_bad_value_is_refused_by_an_error_naming_its_dotted_key(key, value, cls, piece):
    base = PAPER
    if key == "controller.guidance.accept_radius":
        base = PAPER.replace({"controller.guidance.path": "waypoints:0,0;1,0"})
    with pytest.raises(cls) as info:
        base.replace({key: value})
    assert isinstance(info.value, SnakePinError)
    message = str(info.value)
    assert key in message, message
    assert piece in message, message
    assert info.value.parameter == key  # type: ignore[attr-defined]


def test_the_nodes_name_their_dotted_keys_when_built_directly():
    with pytest.raises(ExperimentError, match=r"solver\.rtol must be finite"):
        SolverConfig(rtol=NAN)
    with pytest.raises(ExperimentError, match=r"start\.p0"):
        StartConfig(p0=(0.0, 1.0, 2.0))
    with pytest.raises(
        ExperimentError, match=r"controller\.guidance\.look_ahead must be > 0 \[m\]"
    ):
        GuidanceConfig(look_ahead=-3.0)
    with pytest.raises(ExperimentError, match=r"environment\.lambda_1"):
        EnvironmentConfig(kind="water", lambda_1=-1.0)
    with pytest.raises(ExperimentError, match=r"robot\.urdf=.*give one"):
        RobotConfig(design="paper", urdf="urdf/paper.urdf")
    with pytest.raises(ExperimentError, match=r"^solver must be a SolverConfig"):
        RunConfig(solver={"t_final": 3.0})  # type: ignore[arg-type]


def test_a_failed_replace_leaves_the_configuration_unchanged():
    before = PAPER.to_flat()
    with pytest.raises(ControllerError):
        PAPER.replace({"controller.gait.omega": 1.0, "controller.gait.alpha": NAN})
    assert PAPER.to_flat() == before


def _far_from_paper() -> RunConfig:
    return PAPER.replace(
        {
            "robot.design": "tapered6",
            "environment.kind": "water",
            "environment.c_t": 0.26,
            "environment.c_n2": 8.4,
            "environment.current_y": 0.05,
            "model.environment": "viscous",
            "model.mass_scale": 1.5,
            "controller.gait.alpha": 0.4,
            "controller.heading.wrap": False,
            "controller.guidance.kind": "ilos",
            "controller.guidance.sigma": 0.7,
            "controller.guidance.path": "waypoints:0,0;4,0;4,4",
            "controller.guidance.accept_radius": 0.3,
            "controller.guidance.loop": True,
            "start.q0": (0.1, -0.1, 0.0, 0.2, 0.0),
            "start.p0": (0.5, -1.0),
            "solver.t_final": 12.0,
            "solver.method": "RK45",
            "solver.max_rhs": 100_000,
        }
    )


@pytest.mark.parametrize("config", [PAPER, _far_from_paper()], ids=["paper", "far"])
def test_to_flat_and_from_flat_round_trip(config):
    flat = config.to_flat()
    assert tuple(flat) == RunConfig.keys()
    again = RunConfig.from_flat(flat)
    assert again == config
    assert again.to_flat() == flat
    assert RunConfig.from_flat(flat, base=RunConfig()) == config


def test_the_dotted_keys_are_the_leaves_of_the_tree():
    keys = RunConfig.keys()
    for key in ("robot.design", "environment.kind", "environment.c_t", "model.mass_scale",
                "controller.gait.alpha", "controller.guidance.path", "start.p0",
                "solver.rtol"):  # fmt: skip
        assert key in keys
    assert len(keys) == len(set(keys))
    assert {k for k in keys if k.startswith("environment.")} == {
        "environment.kind",
        *(f"environment.{f.name}" for f in ENVIRONMENT_FIELDS),
    }


def test_replace_changes_one_leaf_and_shares_the_untouched_nodes():
    c = PAPER.replace({"controller.gait.alpha": 0.3})
    assert c.controller.gait.alpha == 0.3
    assert PAPER.controller.gait.alpha == pytest.approx(math.radians(30.0), rel=1e-15)
    assert c.controller.tracking is PAPER.controller.tracking
    assert c.solver is PAPER.solver and c.robot is PAPER.robot
    diff = {k for k, v in c.to_flat().items() if v != PAPER.to_flat()[k]}
    assert diff == {"controller.gait.alpha"}
    assert PAPER.replace({}) is PAPER


@pytest.mark.parametrize("old, new", sorted(OLD_KEYS.items()))
def test_an_old_flat_key_gets_an_error_naming_its_new_key(old, new):
    assert new in RunConfig.keys()
    with pytest.raises(ExperimentError) as info:
        PAPER.replace({old: 1.0})
    assert repr(new) in str(info.value), str(info.value)
    assert repr(old) in str(info.value)


def test_every_runspec_parameter_of_the_run_has_a_new_key():
    not_run = {"settle_time", "path_tolerance"}  # measurement parameters of a sweep row
    not_run.add("leaves")  # the other leaves, by their dotted keys (test_sweep_leaves.py)
    assert set(RunSpec.parameter_names()) - not_run <= set(OLD_KEYS)


def test_an_unknown_key_lists_the_nearest_valid_keys():
    with pytest.raises(ExperimentError) as info:
        PAPER.replace({"controller.gait.alfa": 0.3})
    assert "controller.gait.alpha" in str(info.value)
    with pytest.raises(ExperimentError) as info:
        PAPER.replace({"solver.rtoll": 1e-6})
    assert "solver.rtol" in str(info.value)
    with pytest.raises(ExperimentError, match="nearest: controller.gait.alpha"):
        PAPER.replace({"gait.alpha": 0.3})
    with pytest.raises(ExperimentError, match="must be strings"):
        PAPER.replace({3: 0.3})


def test_paper_is_the_papers_section_vi():
    """Rezapour et al. (2014), Section VI (../shared/paper): the values, written here."""
    c = PAPER.controller
    np.testing.assert_allclose(c.gait.alpha, 30.0 * math.pi / 180.0, rtol=1e-15, atol=0)
    np.testing.assert_allclose(c.gait.omega, math.pi, rtol=1e-15, atol=0)
    np.testing.assert_allclose(c.gait.delta, 120.0 * math.pi / 180.0, rtol=1e-15, atol=0)
    assert (c.tracking.k_p, c.tracking.k_d) == (5.0, 5.0)
    assert (c.heading.k_theta_p, c.heading.k_theta_d) == (500.0, 500.0)
    assert c.guidance.kind == "los" and c.guidance.look_ahead == 3.0
    assert c.guidance.path == "line:0,0,1,0"
    np.testing.assert_allclose(PAPER.start.theta_n0, math.pi / 2, rtol=1e-15, atol=0)
    assert PAPER.start.p0 == (0.0, 1.0) and PAPER.start.q0 is None
    assert PAPER.solver.t_final == 400.0
    assert PAPER.robot.design == "paper" and PAPER.environment.kind == "viscous"
    assert PAPER == RunConfig()


def test_the_scenario_constants_are_read_from_paper():
    """One source: the scenario's names are PAPER's values, not a second copy."""
    c = PAPER.controller
    pairs = [
        (scenario.ALPHA, c.gait.alpha), (scenario.OMEGA, c.gait.omega),
        (scenario.DELTA, c.gait.delta), (scenario.K_P, c.tracking.k_p),
        (scenario.K_D, c.tracking.k_d), (scenario.K_THETA_P, c.heading.k_theta_p),
        (scenario.K_THETA_D, c.heading.k_theta_d), (scenario.LOOK_AHEAD, c.guidance.look_ahead),
        (scenario.THETA_N0, PAPER.start.theta_n0), (scenario.P0, PAPER.start.p0),
        (scenario.T_FINAL, PAPER.solver.t_final), (scenario.DT_SAMPLE, PAPER.solver.dt_sample),
    ]  # fmt: skip
    for a, b in pairs:
        assert a == b
    src = open(scenario.__file__).read()
    assert "radians(30" not in src and "500.0" not in src


def test_a_sweeps_guidance_defaults_are_the_laws_own(monkeypatch):
    """One source: RunSpec's ILOS gain and way-point radius are the law's and the path's
    defaults, not copies (a changed default reaches the sweep's run)."""
    from snake_control.guidance import IntegralLOS
    from snake_control.paths import parse_path

    monkeypatch.setattr(IntegralLOS, "integral_gain", 2.5)
    spec = RunSpec(guidance="ilos", t_final=1.0)
    assert spec.sigma == 2.5 and spec.guidance_object().integral_gain == 2.5
    text = "waypoints:0,0;1,0;1,2"
    assert RunSpec(path=text, t_final=1.0).accept_radius == parse_path(text).accept_radius


def test_environment_parameters_keep_their_given_values_and_none_is_the_table_default():
    e = EnvironmentConfig(kind="coulomb", mu_t=0.08)
    assert e.mu_t == 0.08 and e.mu_n is None
    env = e.build((1.0, 1.0))
    record = env.describe()
    defaults = {f.name: f.default for f in ENVIRONMENT_FIELDS}
    assert record["mu_n"] == defaults["mu_n"]
    assert record["mu_t"] == 0.08
