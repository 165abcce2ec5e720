"""simulate(): the protocol, trajectories on disk, divergence and bad input."""

import numpy as np
import pytest
from controllers import ZeroTorque

import snake_pin
from snake_pin import ControlOutput, SimulationError, StateError, Trajectory


class Runaway(snake_pin.Controller):
    """A controller state with finite-time blow-up (s' = s^2, s(0) = 1: s = 1/(1 - t))."""

    n_links = None
    state_names = ("s",)

    def initial_state(self):
        return np.array([1.0])

    def control(self, t, x, xdot, z):
        return ControlOutput(tau=np.full(len(x) - 3, 1e-3), z_dot=np.array([z[0] ** 2]))


def test_free_snake_coasting_with_friction_slows_down():
    snake = snake_pin.load("paper")
    x0 = snake.straight_state(0.0)
    xdot0 = np.zeros(6)
    xdot0[4] = 0.2  # [m/s] along the body
    traj = snake_pin.simulate(snake, ZeroTorque(), x0, xdot0, 2.0, dt_sample=0.1)
    # straight snake sliding along its axis: p_x_dot = v0 exp(-c_t t / m) exactly
    expected = 0.2 * np.exp(-1.0 * traj.t / 0.3)
    np.testing.assert_allclose(traj.xdot[:, 4], expected, rtol=1e-6, atol=1e-9)
    assert isinstance(ZeroTorque(), snake_pin.Controller)
    assert not isinstance(object(), snake_pin.Controller)


def test_trajectory_round_trip(tmp_path):
    snake = snake_pin.load("paper")
    traj = snake_pin.simulate(
        snake, Runaway(), snake.straight_state(0.0), np.zeros(6), 0.2, dt_sample=0.05
    )
    np.testing.assert_allclose(traj.s, 1.0 / (1.0 - traj.t), rtol=1e-6)
    traj.signals["extra"] = np.arange(len(traj.t), dtype=float)
    path = traj.save(tmp_path / "run.npz")
    back = Trajectory.load(path)
    for name in ("t", "x", "xdot", "z"):
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))
    np.testing.assert_array_equal(back.s, traj.z[:, 0])
    np.testing.assert_array_equal(back.extra, traj.signals["extra"])
    assert back.meta == traj.meta  # the typed meta round-trips
    assert back.meta.plant["design"]["n_links"] == 4
    rebuilt = back.meta.rebuild_plant()  # the plant again, from the file alone
    np.testing.assert_allclose(
        rebuilt.forward_dynamics(traj.x[3], traj.xdot[3], np.full(3, 1e-3)),
        snake.forward_dynamics(traj.x[3], traj.xdot[3], np.full(3, 1e-3)),
        rtol=0,
        atol=0,
    )


def test_divergence_stops_with_time_and_reason():
    snake = snake_pin.load("paper")
    with pytest.raises(SimulationError, match=r"diverged at t = ") as info:
        snake_pin.simulate(snake, Runaway(), snake.straight_state(0.0), np.zeros(6), 5.0)
    # s reaches the divergence limit 1e6 at t = 1 - 1e-6
    assert info.value.t == pytest.approx(1.0, abs=1e-3)
    assert "[12]" in str(info.value)  # entry 12 of [x, xdot, z] is the controller state


def test_solver_failure_is_reported():
    snake = snake_pin.load("paper")
    with pytest.raises(SimulationError, match="solver"):
        snake_pin.simulate(
            snake, ZeroTorque(), snake.straight_state(0.0), np.zeros(6), 1.0, method="NoSuchMethod"
        )


@pytest.mark.parametrize(
    "x0,xdot0",
    [(np.zeros(5), np.zeros(6)), (np.zeros(6), np.zeros(7)), (np.full(6, np.nan), np.zeros(6))],
)
def test_bad_initial_state(x0, xdot0):
    snake = snake_pin.load("paper")
    with pytest.raises(StateError):
        snake_pin.simulate(snake, ZeroTorque(), x0, xdot0, 1.0)


@pytest.mark.parametrize("t_final", [0.0, -1.0, float("inf")])
def test_bad_duration(t_final):
    snake = snake_pin.load("paper")
    with pytest.raises(SimulationError, match="t_final"):
        snake_pin.simulate(snake, ZeroTorque(), snake.straight_state(0.0), np.zeros(6), t_final)


def test_progress_bar_is_written_to_stderr(capsys):
    snake = snake_pin.load("paper")
    snake_pin.simulate(
        snake, ZeroTorque(), snake.straight_state(0.0), np.zeros(6), 0.5, progress=True
    )
    err = capsys.readouterr().err
    assert "100%" in err and "0.5/0.5 s" in err and "nan" not in err


@pytest.mark.parametrize(
    "content,reason",
    [(b"", "No data left"), (b"hello, not numpy", "not an .npz"), (b"PK\x03\x04trunc", "")],
)
def test_loading_a_broken_trajectory_names_the_file(tmp_path, content, reason):
    path = tmp_path / "broken.npz"
    path.write_bytes(content)
    with pytest.raises(snake_pin.SnakePinError, match="cannot read trajectory .*broken.npz") as e:
        Trajectory.load(path)
    assert reason in str(e.value)
    with pytest.raises(snake_pin.SnakePinError, match="missing.npz"):
        Trajectory.load(tmp_path / "missing.npz")


def test_plant_record_is_a_fresh_copy_of_the_designs_fields():
    """plant_record: the design's fields (tuples as lists) in a new dict at every call, so a
    caller's edit of one run's record does not reach the next run's."""
    import dataclasses

    from snake_pin.trajectory import plant_record

    snake = snake_pin.load("paper")
    first = plant_record(snake)
    want = {f.name: getattr(snake.design, f.name) for f in dataclasses.fields(snake.design)}
    assert first["design"] == {k: list(v) if isinstance(v, tuple) else v for k, v in want.items()}
    first["design"]["c_t"].append(99.0)
    first["design"]["name"] = "edited"
    second = plant_record(snake)
    assert second["design"]["c_t"] == list(snake.design.c_t)
    assert second["design"]["name"] == snake.design.name
