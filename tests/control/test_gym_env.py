"""The Gymnasium environment (issue 14): Gymnasium's checker, determinism, the same plant
as simulate, vector envs, bad input, termination reasons, registration."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import snake_control.errors  # noqa: E402
import snake_pin  # noqa: E402
from snake_control import LOSGuidance  # noqa: E402
from snake_control.gym_env import (  # noqa: E402
    ENV_ID,
    ActionError,
    GymEnvError,
    LOSGaitPolicy,
    PaperTorquePolicy,
    PathFollowingEnv,
)
from snake_control.scenario import paper_controller  # noqa: E402
from snake_pin import ControlOutput  # noqa: E402


@pytest.mark.parametrize("mode", ["torque", "gait"])
def test_check_env_passes(mode):
    env = gymnasium.make(ENV_ID, action_mode=mode, episode_length=1.0)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    assert obs.shape == (2 * 3 + 4,)


def _episode(mode, seed, n=15, design="paper"):
    env = PathFollowingEnv(design=design, action_mode=mode, episode_length=5.0)
    env.action_space.seed(seed)
    obs, info = env.reset(seed=seed)
    out = [obs]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        out += [obs, np.array([r]), info["x"], info["xdot"]]
        if term or trunc:
            break
    return np.concatenate(out)


@pytest.mark.parametrize("mode", ["torque", "gait"])
def test_same_seed_same_episode_bit_for_bit(mode):
    a, b = _episode(mode, 7), _episode(mode, 7)
    assert a.tobytes() == b.tobytes()
    c = _episode(mode, 8)
    assert a.shape != c.shape or not np.array_equal(a, c)


class _SampleAndHold(snake_pin.Controller):
    """The zero-order-hold closed loop of one period, written independently of the env:
    the paper controller's torque and compensator rate sampled at the period start
    (t_k, x_k, xdot_k, z_k) and held (so z advances by T z_dot_k, the policy's Euler)."""

    state_names = ("phi_o", "phi_o_dot")

    def __init__(self, paper, t_k, x, xdot, z, limit):
        out = paper.control(t_k, x, xdot, z)
        self.n_links = paper.n_links
        self.tau = np.clip(out.tau, -limit, limit)
        self.z_dot = np.array(out.z_dot, dtype=float)

    def initial_state(self):
        return np.zeros(2)

    def control(self, t, x, xdot, z):
        return ControlOutput(self.tau, self.z_dot)


TIGHT = {"rtol": 1e-11, "atol": 1e-12}


def test_env_reproduces_simulate_of_the_zero_order_hold_loop():
    """The env driven by the paper controller's torques held per period (2 ms, its
    head-angle loop's time scale) against simulate() of the same loop, period by period,
    on a separately built plant: states agree to 1e-9 over 0.3 s (150 periods)."""
    T, n = 0.002, 150
    env = PathFollowingEnv(control_period=T, episode_length=1.0, torque_limit=10.0, **TIGHT)
    policy = PaperTorquePolicy(env)
    obs, info = env.reset(seed=3)
    policy.reset()
    plant = snake_pin.load("paper")
    paper = paper_controller(snake_pin.load("paper"))
    x, xdot, z = info["x"], info["xdot"], np.zeros(2)
    worst = 0.0
    for k in range(n):
        obs, r, term, trunc, info = env.step(policy(obs, info))
        assert not (term or trunc)
        hold = _SampleAndHold(paper, k * T, x, xdot, z, env.torque_limit)
        traj = snake_pin.simulate(plant, hold, x, xdot, T, z0=z, dt_sample=T,
                                  record_signals=False, **TIGHT)  # fmt: skip
        x, xdot, z = traj.x[-1], traj.xdot[-1], traj.z[-1]
        worst = max(worst, np.abs(info["x"] - x).max(), np.abs(info["xdot"] - xdot).max())
    assert worst < 1e-9
    assert np.abs(policy.z - z).max() < 1e-9
    assert abs(info["t"] - n * T) < 1e-12
    assert np.abs(x[4:] - info["x"][4:]).max() < 1e-9  # the CM, explicitly


def test_steps_chain_into_one_continuous_simulate_run():
    """The torques the env held at 0.05 s (paper controller, clipped at 1 N m) replayed as a
    function of time in ONE simulate run from the env's initial state: the env's
    restarted steps lose nothing (states at every period end within 1e-9)."""
    T, n = 0.05, 40
    env = PathFollowingEnv(episode_length=n * T, rtol=1e-13, atol=1e-13)
    policy = PaperTorquePolicy(env)
    obs, info = env.reset(seed=5)
    policy.reset()
    x0, xdot0 = info["x"], info["xdot"]
    taus, xs = [], []
    for _ in range(n):
        action = policy(obs, info)
        taus.append(np.clip(action, -1.0, 1.0))
        obs, r, term, trunc, info = env.step(action)
        xs.append(np.concatenate((info["x"], info["xdot"])))
    assert trunc and info["reason"] == "time_limit"
    taus = np.array(taus)

    class Replay(snake_pin.Controller):
        n_links, state_names = 4, ()

        def initial_state(self):
            return np.zeros(0)

        def control(self, t, x, xdot, z):
            return ControlOutput(taus[min(int(t / T), n - 1)], np.zeros(0))

    # both at rtol = atol = 1e-13 (at 1e-11 the two differ by 1.3e-9 in the rates, ~10 rad/s)
    traj = snake_pin.simulate(snake_pin.load("paper"), Replay(), x0, xdot0, n * T, dt_sample=T,
                              record_signals=False, rtol=1e-13, atol=1e-13)  # fmt: skip
    ref = np.hstack((traj.x, traj.xdot))[1:]
    assert np.abs(ref - np.array(xs)).max() < 1e-9


def test_reward_terms_are_reported_and_sum_to_the_reward():
    env = PathFollowingEnv(action_mode="gait", episode_length=0.5,
                           reward_weights={"energy": 2.0})  # fmt: skip
    obs, info = env.reset(seed=0)
    policy = LOSGaitPolicy(env)
    total = 0.0
    for _ in range(10):
        obs, r, term, trunc, info = env.step(policy(obs, info))
        terms = info["reward_terms"]
        assert set(terms) >= {"progress", "cross_track", "energy"}
        assert math.isclose(r, sum(terms.values()), rel_tol=0, abs_tol=1e-15)
        assert terms["energy"] == pytest.approx(-2.0 * info["energy"])
        assert terms["progress"] == pytest.approx(info["progress"])
        assert terms["cross_track"] == pytest.approx(-0.05 * info["cross_track_integral"])
        total += r
    assert trunc and not term and info["reason"] == "time_limit"
    with pytest.raises(GymEnvError, match="reset"):
        env.step(policy(obs, info))


def test_torque_mode_energy_is_the_joints_work():
    """tau held: int tau . qdot dt = tau . (q_end - q_start)."""
    env = PathFollowingEnv(episode_length=1.0)
    obs, info = env.reset(seed=2)
    q0 = info["x"][:3]
    tau = np.array([0.3, -0.2, 0.1])
    obs, r, term, trunc, info = env.step(tau)
    assert info["energy"] == pytest.approx(tau @ (info["x"][:3] - q0), rel=1e-12)


def test_divergence_terminates_with_a_reason():
    """1e8 N m with every bound lifted: the state reaches simulate's divergence limit
    within the step; the episode terminates with reason "diverged", the last finite
    observation and the termination penalty; never a NaN. The next step asks for reset."""
    env = PathFollowingEnv(torque_limit=1e9, rate_bound=1e9, speed_bound=1e9,
                           max_cross_track=1e9)  # fmt: skip
    obs0, info = env.reset(seed=0)
    obs, r, term, trunc, info = env.step([1e8, -1e8, 1e8])
    assert term and not trunc
    assert info["reason"] == "diverged" and "diverged" in info["message"]
    assert np.array_equal(obs, obs0) and np.all(np.isfinite(obs))
    assert r == -env.termination_penalty == info["reward_terms"]["termination"]
    with pytest.raises(GymEnvError, match="reset"):
        env.step(np.zeros(3))


def test_state_bound_and_off_path_terminate():
    env = PathFollowingEnv(rate_bound=1.0)
    env.reset(seed=0)
    obs, r, term, trunc, info = env.step(np.ones(3))
    assert term and info["reason"] == "state_bound" and env.observation_space.contains(obs)
    env = PathFollowingEnv(max_cross_track=0.5)  # the CM starts 1 m off the x-axis
    obs, info = env.reset(seed=0)
    obs, r, term, trunc, info = env.step(np.zeros(3))
    assert term and info["reason"] == "off_path" and env.observation_space.contains(obs)


def test_observation_layout_and_a_duck_typed_path():
    """obs = [q, qdot, theta_ref - theta_N, e, e_dot, v_along]; a path object with only
    the three methods (here a line through (1, 2) at 30 deg) gets its rates by central
    differences, equal to the exact ones of LOSGuidance."""
    line = LOSGuidance(look_ahead=2.0, point=(1.0, 2.0), direction=(math.cos(0.5), math.sin(0.5)))

    class Path:
        def cross_track_error(self, p):
            return line.cross_track_error(p)

        def along_track(self, p):
            return line.along_track(p)

        def terms(self, p, p_dot):
            return line.terms(p, p_dot)

    x0 = np.array([0.2, -0.1, 0.3, 0.4, 0.5, -0.5])
    xdot0 = np.array([0.5, 0.2, -0.3, 0.1, 0.2, -0.3])
    opts = {"initial_state": (x0, xdot0)}
    exact = PathFollowingEnv(path=line).reset(options=opts)[0]
    duck = PathFollowingEnv(path=Path()).reset(options=opts)[0]
    tuple_path = PathFollowingEnv(path=((1.0, 2.0), (math.cos(0.5), math.sin(0.5))))
    np.testing.assert_allclose(duck, exact, rtol=0, atol=1e-8)
    nj = 3
    np.testing.assert_array_equal(exact[:nj], x0[:nj])
    np.testing.assert_array_equal(exact[nj : 2 * nj], xdot0[:nj])
    theta_ref = line.terms(x0[4:], xdot0[4:])[0]
    assert exact[2 * nj] == pytest.approx(theta_ref - x0[3])
    assert exact[2 * nj + 1] == pytest.approx(line.cross_track_error(x0[4:]))
    assert tuple_path.path.point == (1.0, 2.0)


@pytest.mark.parametrize("vector", ["SyncVectorEnv", "AsyncVectorEnv"])
def test_vector_envs_run(vector):
    cls = getattr(gymnasium.vector, vector)
    envs = cls([lambda: gymnasium.make(ENV_ID, episode_length=0.2) for _ in range(2)])
    try:
        obs, info = envs.reset(seed=11)
        assert obs.shape == (2, 10)
        envs.action_space.seed(11)
        for _ in range(6):  # through one autoreset (4 steps per episode)
            obs, r, term, trunc, info = envs.step(envs.action_space.sample())
            assert np.all(np.isfinite(obs)) and r.shape == (2,)
        assert np.all(np.isfinite(obs))
    finally:
        envs.close()


@pytest.mark.parametrize(
    "kwargs, error",
    [
        ({"design": "nope"}, GymEnvError),
        ({"design": 3}, GymEnvError),
        ({"environment": "lava"}, GymEnvError),
        ({"environment": 3}, GymEnvError),
        ({"path": "circle"}, GymEnvError),
        ({"delta": float("inf")}, GymEnvError),
        ({"config": {"robot.design": "paper"}}, GymEnvError),
        ({"path": ((0.0, 0.0), (0.0, 0.0))}, snake_control.errors.PathError),
        ({"control_period": 0.0}, GymEnvError),
        ({"control_period": -0.05}, GymEnvError),
        ({"control_period": float("nan")}, GymEnvError),
        ({"episode_length": 0.01}, GymEnvError),
        ({"action_mode": "velocity"}, GymEnvError),
        ({"torque_limit": 0.0}, GymEnvError),
        ({"reward_weights": {"speed": 1.0}}, GymEnvError),
        ({"reward_weights": {"energy": float("nan")}}, GymEnvError),
        ({"method": "Euler"}, GymEnvError),
    ],
)
def test_bad_parameters_raise_named_errors(kwargs, error):
    with pytest.raises(error) as info:
        gymnasium.make(ENV_ID, **kwargs)
    assert issubclass(error, snake_pin.SnakePinError)
    if error is GymEnvError:  # named by the argument that set it
        assert info.value.parameter.split("[")[0] == next(iter(kwargs))


@pytest.mark.parametrize("mode", ["torque", "gait"])
@pytest.mark.parametrize("action", [[0.1, 0.2], [[0.1, 0.2, 0.3]] * 2, [0.1, float("nan"), 0.2],
                                    [np.inf, 0.0, 0.0], "abc"])  # fmt: skip
def test_bad_actions_raise_action_error(mode, action):
    env = PathFollowingEnv(action_mode=mode)
    env.reset(seed=0)
    x = env.state[0]
    with pytest.raises(ActionError):
        env.step(action)
    assert np.array_equal(env.state[0], x)  # nothing integrated
    assert issubclass(ActionError, snake_pin.StateError)


def test_actions_outside_the_box_are_clipped():
    env = PathFollowingEnv()
    env.reset(seed=0)
    assert np.array_equal(env.controller_for([5.0, -5.0, 0.5]).tau, [1.0, -1.0, 0.5])
    env = PathFollowingEnv(action_mode="gait")
    env.reset(seed=0)
    c = env.controller_for([10.0, -1.0, 9.0])
    assert (c.alpha, c.omega, c.offset) == (env.alpha_max, 0.0, env.offset_max)


def test_environments_by_name_and_instance():
    for name in ("viscous", "coulomb", "water"):
        env = PathFollowingEnv(environment=name, episode_length=0.1)
        env.reset(seed=0)
        obs, r, term, trunc, info = env.step(np.zeros(3))
        assert np.all(np.isfinite(obs))
    water = snake_pin.environments.Water(c_t=0.5, c_n=5.0, current=(0.1, 0.0))
    env = PathFollowingEnv(environment=water, design="uniform10")
    assert env.plant.environment is water and env.observation_space.shape == (22,)


def test_registration_without_importing_the_module():
    """Gymnasium >= 1.0 has no plugin entry points: the 'module:id' form imports it."""
    code = textwrap.dedent(
        """
        import gymnasium
        assert "snake_pin/PathFollowing-v0" not in gymnasium.registry
        env = gymnasium.make("snake_control.gym_env:snake_pin/PathFollowing-v0")
        obs, info = env.reset(seed=0)
        print(obs.shape)
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, check=True)  # fmt: skip
    assert out.stdout.strip() == "(10,)"


def _readme_snippet() -> str:
    text = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    section = text.split("\n## Gymnasium\n", 1)[1].split("\n## ", 1)[0]
    return section.split("```python\n", 1)[1].split("```", 1)[0]


@pytest.mark.slow
def test_readme_snippet_runs_as_written(tmp_path):
    """The README's Gymnasium snippet (check_env, the paper-controller baseline, an async
    vectorised rollout), as a script in a temporary folder."""
    script = tmp_path / "snippet.py"
    script.write_text(_readme_snippet())
    out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "paper controller: return" in out.stdout
    assert "vectorised: (2, 10)" in out.stdout


@pytest.mark.slow
def test_baseline_example_and_benchmark_run(tmp_path, capsys):
    import importlib.util
    import json

    root = Path(__file__).resolve().parents[2]

    def load(rel):
        spec = importlib.util.spec_from_file_location(rel.replace("/", "_")[:-3], root / rel)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    rows = load("examples/gym_baseline.py").main(
        ["--quick", "--designs", "paper", "--policies", "paper", "LOS gait", "random"]
    )
    assert [r["policy"] for r in rows] == ["paper", "LOS gait", "random"]
    assert all(math.isfinite(r["return"]) and r["reason"] == "time_limit" for r in rows)
    assert "return" in capsys.readouterr().out
    out = tmp_path / "gym.json"
    assert load("benchmarks/bench_gym.py").main(["--quick", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    snake = [r for r in data["rows"] if r["env"].startswith("snake_pin")]
    assert len(snake) == 7 and all(r["steps_per_s"] > 0 for r in snake)  # 3 in training mode
    training = [r for r in snake if r["pattern"].endswith("training")]
    assert len(training) == 2 and all(r["rhs_per_step"] == 20.0 for r in training)
    one_step = [r for r in snake if r["pattern"].endswith("h = period")]
    assert len(one_step) == 1 and one_step[0]["rhs_per_step"] == 4.0  # one RK4 step
    assert data["note"] is None or "skipped" in data["note"]


@pytest.mark.parametrize(
    ("changes", "words"),
    [
        ({"obstacles.field": "structured"}, ("no obstacles", "obstacles.field")),
        ({"obstacles.pegs": [(1.0, 1.0, 0.05)]}, ("no obstacles", "obstacles.pegs")),
        ({"controller.kind": "serpenoid"}, ("controller.kind", "'serpenoid'")),
    ],
)
def test_a_configuration_the_env_would_drop_is_refused(changes, words):
    # the steps are separate runs: a peg field's contact state would not carry over, and
    # the actions replace the configuration's controller; refused, not silently dropped
    from snake_control.config import PAPER

    with pytest.raises(GymEnvError) as err:
        PathFollowingEnv(config=PAPER.replace(changes))
    for word in words:
        assert word in str(err.value)
    assert err.value.parameter == "config"
