"""The environments (Coulomb ground, water, sums) of snake_pin.environments.

* the compiled force layer against the independent closed-form model of ``tests/reference``
  with the same laws (forward dynamics, mass matrix, bias, generalised force, partial
  linearisation) to 1e-11, and the identities of (14)-(18) through the plant's dynamics;
* physics along ``snake_pin.simulate`` runs: energy never rises without a current, a free
  snake drifts with a current, the Coulomb stopping distance and its convergence in eps;
* bad input is refused when the environment or the Snake is built, before Pinocchio is
  asked for any dynamics; records rebuild equal environments and identical plants.

Run with ``-s`` to see the worst relative error of each check (printed at teardown).
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from controllers import ZeroTorque
from reference.closed_form import RefCoulomb, ReferenceSnake, RefSum, RefViscous, RefWater
from scipy.integrate import cumulative_simpson

import snake_pin
from snake_pin import ForceModelError, Snake, SnakeDesign
from snake_pin.environments import (
    STANDARD_GRAVITY,
    CoulombGround,
    Environment,
    SumEnvironment,
    ViscousGround,
    Water,
    environment_from_dict,
    per_link,
)

TOL = 1e-11  # against the reference, relative to max(1, max|expected|)
TOL_IDENTITY = 1e-9
N_STATES = 3
DESIGNS = {
    "paper": snake_pin.PAPER_DESIGN,
    "tapered6": snake_pin.get_design("tapered6"),
    "uniform10": snake_pin.get_design("uniform10"),
}
CURRENT = (0.1, 0.05)  # [m/s] WORLD
WORST: dict[str, float] = {}


@pytest.fixture(scope="module", autouse=True)
def worst_error_table():
    yield
    if WORST:
        width = max(len(k) for k in WORST)
        print("\n\nworst relative errors of tests/test_environments.py:")
        for key in sorted(WORST):
            print(f"  {key:<{width}}  {WORST[key]:.1e}")


def close(actual, expected, tol=TOL, what=""):
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, (what, actual.shape, expected.shape)
    scale = max(1.0, float(np.max(np.abs(expected)))) if expected.size else 1.0
    err = float(np.max(np.abs(actual - expected))) / scale if expected.size else 0.0
    key = what.split(":")[0]
    WORST[key] = max(WORST.get(key, 0.0), err)
    np.testing.assert_allclose(actual, expected, rtol=0, atol=tol * scale, err_msg=what)


def environments(n: int, current=CURRENT) -> dict[str, Environment]:
    """Named environments for an n-link snake: every term on, scalar and per-link."""
    rng = np.random.default_rng(n)

    def per(lo, hi):
        return tuple(rng.uniform(lo, hi, n).tolist())

    water_per_link = dict(
        c_t=per(0.3, 1.0), c_n=per(2.0, 8.0), c_t2=per(0.1, 0.5), c_n2=per(2.0, 8.0),
        mu_n=per(0.05, 0.3), lambda_1=per(1e-4, 5e-4), lambda_2=per(1e-4, 5e-4),
        lambda_3=per(1e-5, 2e-4),
    )  # fmt: skip
    return {
        "coulomb": CoulombGround(mu_t=0.2, mu_n=0.6, eps=0.05),
        "coulomb_per_link": CoulombGround(mu_t=per(0.1, 0.3), mu_n=per(0.4, 0.8), eps=0.02, g=3.7),
        "water": Water(
            c_t=0.6,
            c_n=4.0,
            c_t2=0.3,
            c_n2=6.0,
            mu_n=0.15,
            lambda_1=2e-4,
            lambda_2=3e-4,
            lambda_3=1e-4,
        ),
        "water_current": Water(**water_per_link, current=current),
        "viscous+water": ViscousGround(0.5, 2.0) + Water(**water_per_link, current=current),
        "viscous+coulomb+water": ViscousGround(c_t=per(0.2, 0.6), c_n=2.0)
        + CoulombGround(0.1, 0.3, eps=0.05)
        + Water(**water_per_link, current=current),
    }


ENV_NAMES = tuple(environments(4))


def as_reference(env: Environment):
    """The reference model's law with the same parameters (read off the public fields)."""
    if isinstance(env, ViscousGround):
        return RefViscous(c_t=env.c_t, c_n=env.c_n)
    if isinstance(env, CoulombGround):
        return RefCoulomb(mu_t=env.mu_t, mu_n=env.mu_n, eps=env.eps, g=env.g)
    if isinstance(env, Water):
        names = ("c_t", "c_n", "c_t2", "c_n2", "mu_n", "lambda_1", "lambda_2", "lambda_3")
        return RefWater(**{k: getattr(env, k) for k in names}, current=env.current)
    if isinstance(env, SumEnvironment):
        return RefSum(tuple(as_reference(p) for p in env.parts))
    raise TypeError(env)


def reference(design: SnakeDesign, reverse: bool = False) -> ReferenceSnake:
    arrays = [np.asarray(getattr(design, k), dtype=float)
              for k in ("link_length", "link_mass", "link_inertia", "c_t", "c_n")]  # fmt: skip
    return ReferenceSnake(*[a[::-1] if reverse else a for a in arrays])


#: the designs, and tapered6 loaded from its URDF with the URDF root as the head
PLANTS = (*DESIGNS, "tapered6_urdf_head_root")


@pytest.fixture(scope="module")
def plants(tmp_path_factory):
    """(plant, env) -> (Snake, ReferenceSnake, reference law); the robots are built once."""
    robots = {name: (Snake.from_design(d), reference(d)) for name, d in DESIGNS.items()}
    path = tmp_path_factory.mktemp("urdf") / "tapered6.urdf"
    path.write_text(snake_pin.urdf_string(DESIGNS["tapered6"]))
    # the URDF root (the design's tail) is the head: the links, tail first, are reversed
    robots["tapered6_urdf_head_root"] = (
        Snake.from_urdf(path, head="root"),
        reference(DESIGNS["tapered6"], reverse=True),
    )
    cache = {}

    def get(plant_name, env_name):
        key = plant_name, env_name
        if key not in cache:
            base, ref = robots[plant_name]
            env = environments(base.n_links)[env_name]
            cache[key] = base.with_environment(env), ref, as_reference(env)
        return cache[key]

    return get


def added_coefficients(env: Environment, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(mu_n, lambda_1) per link, summed over the Water parts of env."""
    parts = env.parts if isinstance(env, SumEnvironment) else (env,)
    mu, lam = np.zeros(n), np.zeros(n)
    for part in parts:
        if isinstance(part, Water):
            mu += per_link(part.mu_n, n, "mu_n", "kg")
            lam += per_link(part.lambda_1, n, "lambda_1", "kg m^2")
    return mu, lam


def energy(snake: Snake, x, xdot) -> float:
    """Rigid kinetic energy + sum 1/2 mu_n v_n^2 + sum 1/2 lambda_1 thetadot^2 (no current)."""
    mu, lam = added_coefficients(snake.environment, snake.n_links)
    v_n = snake.link_tangent_velocities(x, xdot)[:, 1]
    rates = snake.link_angles(xdot)  # linear in x: the link angle rates
    return snake.kinetic_energy(x, xdot) + 0.5 * mu @ v_n**2 + 0.5 * lam @ rates**2


# ------------------------------------------------------------------ against the reference
@pytest.mark.parametrize("env_name", ENV_NAMES)
@pytest.mark.parametrize("plant_name", PLANTS)
def test_dynamics_equal_the_reference(plant_name, env_name, plants, rng, random_state):
    snake, ref, law = plants(plant_name, env_name)
    k = snake.n_joints
    for _ in range(N_STATES):
        x, xdot = random_state(rng, snake.n_links)
        tau = rng.normal(0.0, 1.0, k)
        close(snake.mass_matrix(x), ref.mass_matrix(x, env=law), what="mass_matrix")
        close(snake.bias(x, xdot), ref.bias(x, xdot, env=law), what="bias")
        close(snake.friction_force(x, xdot), ref.environment_force(x, xdot, env=law),
              what="friction_force")  # fmt: skip
        close(snake.forward_dynamics(x, xdot, tau), ref.forward_dynamics(x, xdot, tau, env=law),
              what="forward_dynamics")  # fmt: skip
        pl = snake.partial_linearization(x, xdot)
        pl_ref = ref.partial_linearization(x, xdot, env=law)
        for key in ("alpha", "zeta", "beta", "coupling", "f"):
            close(getattr(pl, key), pl_ref[key], what=f"pl.{key}")
        close(pl.alpha, pl.alpha.T, what="alpha symmetric")
        assert np.linalg.eigvalsh(pl.alpha).min() > 0
        # the identities (14)-(18) through the plant's forward dynamics
        vartheta = rng.normal(0.0, 5.0, k)
        xddot = snake.forward_dynamics(x, xdot, pl.torques(vartheta))
        close(xddot[:k], vartheta, tol=TOL_IDENTITY, what="qddot = vartheta")
        close(xddot[k:], pl.f + pl.coupling @ vartheta, tol=TOL_IDENTITY,
              what="(theta_N, p)'' = f + coupling . vartheta")  # fmt: skip
        # the p rows of coupling: zero on the ground (p is the CM), not with added mass
        p_rows = np.abs(pl.coupling[1:]).max()
        if "water" in env_name:
            assert p_rows > 1e-3 * np.abs(pl.coupling[0]).max(), p_rows
        else:
            assert p_rows == 0.0


def test_viscous_coefficients_of_a_sum():
    """Snake.c_t / c_n sum the viscous components (ground and water's linear drag)."""
    snake = snake_pin.load("paper")
    env = ViscousGround(0.5, (1.0, 2.0, 3.0, 4.0)) + Water(c_t=0.25, c_n=1.0, mu_n=0.1)
    other = snake.with_environment(env)
    np.testing.assert_array_equal(other.c_t, np.full(4, 0.75))
    np.testing.assert_array_equal(other.c_n, [2.0, 3.0, 4.0, 5.0])
    assert other.environment is env
    np.testing.assert_array_equal(snake.c_n, np.full(4, 10.0))  # the original is unchanged
    coulomb = snake.with_environment(CoulombGround())
    np.testing.assert_array_equal(coulomb.c_t, np.zeros(4))


# ------------------------------------------------------------------ physics
@pytest.mark.parametrize("env_name", ["coulomb", "water", "viscous+water", "viscous+coulomb+water"])
def test_energy_never_rises_without_a_current(env_name, rng, random_state):
    """tau = 0, V_c = 0, 2 s: E = T + sum 1/2 mu_n v_n^2 + sum 1/2 lambda_1 thetadot^2 never
    rises between samples (to the integration error), equals the reference's energy, and
    its loss is the work of the reference's dissipative force: E(t) - E(0) = integral of
    xdot . Q_diss dt (Simpson on the 0.01 s samples)."""
    design = DESIGNS["tapered6"]
    env = environments(6, current=(0.0, 0.0))[env_name]
    snake = Snake.from_design(design, environment=env)
    ref, law = reference(design), as_reference(env)
    x0, xdot0 = random_state(rng, 6)
    traj = snake_pin.simulate(snake, ZeroTorque(), x0, 0.5 * xdot0, 2.0, dt_sample=0.01,
                              rtol=1e-10, atol=1e-11, record_signals=False)  # fmt: skip
    E = np.array([energy(snake, x, xd) for x, xd in zip(traj.x, traj.xdot)])
    E_ref = np.array([ref.energy(x, xd, env=law) for x, xd in zip(traj.x, traj.xdot)])
    close(E, E_ref, tol=1e-12, what="energy vs reference energy")
    rise = np.diff(E).max() / E[0]
    WORST["energy: largest rise / E(0)"] = max(WORST.get("energy: largest rise / E(0)", -1), rise)
    assert rise <= 1e-9, rise
    power = [xd @ law.dissipative_force(ref, x, xd) for x, xd in zip(traj.x, traj.xdot)]
    work = cumulative_simpson(power, x=traj.t, initial=0.0)
    balance = np.abs(E - E[0] - work).max() / E[0]
    WORST["energy: |E - E(0) - W_diss| / E(0)"] = max(
        WORST.get("energy: |E - E(0) - W_diss| / E(0)", 0.0), balance
    )
    # Simpson on the fast initial decay limits this (measured <= 1.1e-3); E itself falls
    # by 1e3 .. 1e15 in 2 s, so the work done is checked to 1 % of E(0)
    assert balance < 1e-2, balance


def test_free_snake_drifts_with_the_current():
    """tau = 0, linear drag + added mass + fluid torques, V_c = (0.1, 0.05) m/s, from rest:
    after 30 s the CM and every link move at V_c within 1e-6 m/s and the links stop
    turning (the slowest mode decays in ~2.3 s), along the reference model's trajectory."""
    snake = Snake.from_design(
        snake_pin.PAPER_DESIGN,
        environment=Water(c_t=0.5, c_n=5.0, mu_n=0.1, lambda_1=1e-4, lambda_2=1e-4,
                          current=CURRENT),
    )  # fmt: skip
    x0 = np.array([0.4, -0.3, 0.5, 1.0, 0.2, -0.1])
    traj = snake_pin.simulate(snake, ZeroTorque(), x0, np.zeros(6), 30.0, dt_sample=5.0,
                              rtol=1e-10, atol=1e-11, record_signals=False)  # fmt: skip
    x, xdot = traj.x[-1], traj.xdot[-1]
    err = np.abs(xdot[4:] - CURRENT).max()
    WORST["current: |pdot - V_c| at 30 s [m/s]"] = err
    assert err < 1e-6
    np.testing.assert_allclose(snake.link_velocities(x, xdot), np.tile(CURRENT, (4, 1)), atol=1e-6)
    np.testing.assert_allclose(xdot[:4], 0.0, atol=1e-6)
    # carried along by V_c t less a start-up lag (-0.017, -0.038) m, which no closed form
    # gives: the reference model integrated from the same state gives the same trajectory
    # (measured 4e-11 rad, 2e-13 m)
    ref, law = reference(snake_pin.PAPER_DESIGN), as_reference(snake.environment)

    class ReferencePlant:
        n_links = 4

        def forward_dynamics(self, x, xdot, tau):
            return ref.forward_dynamics(x, xdot, tau, env=law)

    expected = snake_pin.simulate(ReferencePlant(), ZeroTorque(), x0, np.zeros(6), 30.0,
                                  dt_sample=5.0, rtol=1e-10, atol=1e-11,
                                  record_signals=False)  # fmt: skip
    np.testing.assert_allclose(traj.x, expected.x, rtol=0, atol=1e-8)
    np.testing.assert_allclose(traj.xdot, expected.xdot, rtol=0, atol=1e-8)


def test_coulomb_stopping_distance_converges_as_eps_shrinks():
    """A straight snake sliding along its axis at v0 stops after
    D(eps) = v0^2 / (2 g mu_t) + pi^2 eps^2 / (12 g mu_t) + O(exp(-2 v0 / eps)), which tends
    to the set-valued law's v0^2 / (2 g mu_t) as eps -> 0 (the reference's own test found
    the same with its integrator)."""
    design = DESIGNS["tapered6"]
    mu_t, v0, g, heading = 0.3, 0.5, STANDARD_GRAVITY, 0.7
    x0 = np.r_[np.zeros(5), heading, 0.1, 0.2]
    xdot0 = np.r_[np.zeros(6), v0 * np.cos(heading), v0 * np.sin(heading)]
    t_stop = v0 / (g * mu_t)
    D0 = v0**2 / (2 * g * mu_t)
    distances = []
    for eps in (1e-2, 1e-3):
        snake = Snake.from_design(design, environment=CoulombGround(mu_t, 0.8, eps=eps))
        traj = snake_pin.simulate(snake, ZeroTorque(), x0, xdot0, 2 * t_stop, dt_sample=t_stop,
                                  rtol=1e-10, atol=1e-12, record_signals=False)  # fmt: skip
        d = traj.x[-1, 6:] - x0[6:]
        np.testing.assert_allclose(d / np.linalg.norm(d), xdot0[6:] / v0, atol=1e-9)
        np.testing.assert_allclose(traj.x[-1, :6], x0[:6], atol=1e-9)  # straight, not turned
        assert np.abs(traj.xdot[-1]).max() < 1e-9  # stopped
        D = np.linalg.norm(d)
        expected = D0 + np.pi**2 * eps**2 / (12 * g * mu_t)
        key = f"coulomb: |D - D(eps)| [m], eps = {eps:g}"
        WORST[key] = abs(D - expected)
        assert abs(D - expected) < 1e-8, (eps, D, expected)
        distances.append(D)
    err = np.abs(np.array(distances) - D0)
    assert err[0] > 50 * err[1]  # second order: 100x per decade
    assert abs(distances[1] - distances[0]) < 3e-5


# ------------------------------------------------------------------ bad input
@pytest.fixture
def no_dynamics(monkeypatch):
    """Pinocchio's dynamics algorithms raise: an error must come before any of them."""

    def boom(*args, **kwargs):
        raise AssertionError("Pinocchio was called")

    for name in ("crba", "nonLinearEffects", "aba", "rnea"):
        monkeypatch.setattr(pin, name, boom)


@pytest.mark.parametrize(
    "build,match",
    [
        (lambda: CoulombGround(mu_t=-0.1), "mu_t"),
        (lambda: CoulombGround(mu_n=float("nan")), "mu_n"),
        (lambda: CoulombGround(mu_t=(0.1, -0.2, 0.1, 0.1)), "mu_t"),
        (lambda: CoulombGround(eps=0.0), "eps"),
        (lambda: CoulombGround(eps=-1e-3), "eps"),
        (lambda: CoulombGround(eps=float("nan")), "eps"),
        (lambda: CoulombGround(eps=float("inf")), "eps"),
        (lambda: CoulombGround(g=-9.81), "g"),
        (lambda: ViscousGround(c_t=-1.0), "c_t"),
        (lambda: ViscousGround(c_n=(1.0, float("nan"))), "c_n"),
        (lambda: ViscousGround(c_n="ten"), "c_n"),
        (lambda: Water(mu_n=-0.1), "mu_n"),
        (lambda: Water(lambda_1=float("nan")), "lambda_1"),
        (lambda: Water(c_t2=(0.1, -0.1)), "c_t2"),
        (lambda: Water(c_n=()), "c_n"),
        (lambda: Water(c_n=[[1.0, 2.0]]), "c_n"),
        (lambda: Water(current=(0.1,)), "current"),
        (lambda: Water(current=(0.1, 0.2, 0.3)), "current"),
        (lambda: Water(current=0.1), "current"),
        (lambda: Water(current=[[0.1, 0.2]]), "current"),
        (lambda: Water(current=(float("nan"), 0.0)), "current"),
        (lambda: Water(current="ab"), "current"),
        (lambda: SumEnvironment(()), "sum"),
        (lambda: SumEnvironment((Water(), "ground")), "sum"),
    ],
)
def test_bad_parameters_are_refused_when_built(build, match, no_dynamics):
    with pytest.raises(ForceModelError, match=match):
        build()


@pytest.mark.parametrize("field", ["mu_n", "c_t", "lambda_3"])
@pytest.mark.parametrize("length", [3, 5])
def test_a_per_link_tuple_of_the_wrong_length(field, length, no_dynamics):
    env = Water(**{field: tuple(np.linspace(0.1, 0.2, length))})
    pattern = rf"{field}.*got {length} for a snake of 4 links"
    with pytest.raises(ForceModelError, match=pattern):
        Snake.from_design(snake_pin.PAPER_DESIGN, environment=env)
    with pytest.raises(ForceModelError, match=pattern):
        Snake.from_design(snake_pin.PAPER_DESIGN, environment=ViscousGround() + env)
    snake = snake_pin.load("paper")
    with pytest.raises(ForceModelError, match=pattern):
        snake.with_environment(env)
    with pytest.raises(AssertionError, match="Pinocchio was called"):  # the guard is live
        snake.mass_matrix(snake.straight_state())


def test_a_per_link_tuple_of_the_wrong_length_for_a_urdf(tmp_path, no_dynamics):
    path = tmp_path / "tapered6.urdf"
    path.write_text(snake_pin.urdf_string(DESIGNS["tapered6"]))
    with pytest.raises(ForceModelError, match="mu_t.*got 4 for a snake of 6 links"):
        Snake.from_urdf(path, environment=CoulombGround(mu_t=(0.1, 0.2, 0.3, 0.4)))


@pytest.mark.parametrize(
    "env",
    [None, "water", {"type": "Water"}, RefWater(mu_n=0.1), ViscousGround, 3.0],
    ids=["None-with_environment", "str", "dict", "reference-law", "class", "float"],
)
def test_a_non_environment_is_refused(env, no_dynamics):
    snake = snake_pin.load("paper")
    with pytest.raises(ForceModelError, match="Environment"):
        snake.with_environment(env)
    if env is not None:  # None is the design's default ground for from_design
        with pytest.raises(ForceModelError, match="Environment"):
            Snake.from_design(snake_pin.PAPER_DESIGN, environment=env)
    with pytest.raises(TypeError):
        ViscousGround() + env


# ------------------------------------------------------------------ records
@pytest.mark.parametrize("env_name", ENV_NAMES)
def test_describe_rebuilds_an_equal_environment(env_name, rng, random_state):
    env = environments(4)[env_name]
    record = json.loads(json.dumps(env.describe()))  # as stored in a trajectory
    rebuilt = environment_from_dict(record)
    assert rebuilt == env and type(rebuilt) is type(env)
    assert rebuilt.describe() == env.describe()
    a = Snake.from_design(snake_pin.PAPER_DESIGN, environment=env)
    b = Snake.from_design(snake_pin.PAPER_DESIGN, environment=rebuilt)
    x, xdot = random_state(rng, 4)
    tau = rng.normal(size=3)
    np.testing.assert_array_equal(
        a.forward_dynamics(x, xdot, tau), b.forward_dynamics(x, xdot, tau)
    )


@pytest.mark.parametrize(
    "record",
    [{"type": "Lava"}, {"mu_n": 0.1}, [], {"type": "Water", "mu_n": -0.1},
     {"type": "Water", "viscosity": 1.0}, {"type": "SumEnvironment", "parts": "Water"},
     {"type": "SumEnvironment", "parts": []}],
)  # fmt: skip
def test_a_bad_record_is_refused(record):
    with pytest.raises(ForceModelError):
        environment_from_dict(record)


@pytest.mark.parametrize("source", ["design", "urdf_head_root"])
def test_a_trajectory_rebuilds_its_plant_in_water(source, tmp_path):
    env = environments(6)["viscous+coulomb+water"]
    design = DESIGNS["tapered6"]
    if source == "design":
        plant = Snake.from_design(design, environment=env)
    else:
        path = tmp_path / "tapered6.urdf"
        path.write_text(snake_pin.urdf_string(design))
        plant = Snake.from_urdf(path, head="root", environment=env)
    x0 = plant.straight_state(0.4, (0.1, -0.2))
    x0[:5] = 0.3 * np.sin(np.arange(5))
    xdot0 = np.linspace(-0.5, 0.5, 8)
    traj = snake_pin.simulate(plant, ZeroTorque(), x0, xdot0, 0.2, dt_sample=0.05)
    loaded = snake_pin.Trajectory.load(traj.save(tmp_path / "run.npz"))
    tau = np.linspace(-0.1, 0.1, 5)
    for meta in (traj.meta, loaded.meta):
        rebuilt = meta.rebuild_plant()
        assert rebuilt.environment == env
        assert rebuilt.link_names == plant.link_names
        for x, xdot in zip(traj.x, traj.xdot):
            np.testing.assert_array_equal(
                rebuilt.forward_dynamics(x, xdot, tau), plant.forward_dynamics(x, xdot, tau)
            )
