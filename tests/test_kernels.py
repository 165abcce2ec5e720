"""The compiled kernels (snake_pin.kernels) against Pinocchio's per-frame path, to 1e-12.

Each kernel is checked against the straightforward computation it replaces: Pinocchio's
frame placements, velocities, classical accelerations and LOCAL Jacobians of the link
CM frames (``getFrameJacobian``), T and T^-1 built from ``StateMap``, M_x = T^-T M T^-1,
h_x from the nonlinear effects, the per-frame friction and the CM drift, ABA with the
per-frame friction; and, for the dynamics, against the independent closed-form model of
``tests/reference``. Errors are relative to max(1, max|expected|).

Run with ``-s`` to see the worst relative error of each check (printed at teardown).
"""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest
from reference.pinocchio_frames import aba_per_frame, viscous_force_per_frame

import snake_pin
from snake_pin import Snake, SnakeDesign, kernels
from snake_pin.linearization import partial_linearization_terms

TOL = 1e-12  # relative to max(1, the largest expected entry)
TOL_IDENTITY = 1e-9  # qddot = vartheta etc., through the plant's forward dynamics

# name: (number of random states, how to build it)
SNAKES = {
    "uniform2": 6,
    "uniform3": 6,
    "uniform4": 6,
    "uniform10": 4,
    "uniform64": 2,
    "tapered6": 6,
    "tapered6_urdf_head_root": 6,
    "tapered6_urdf_revolute": 6,
}
NAMES = tuple(SNAKES)

#: worst relative error found per check (printed at the end of the module)
WORST: dict[str, float] = {}


@pytest.fixture(scope="module", autouse=True)
def worst_error_table():
    yield
    if WORST:
        width = max(len(k) for k in WORST)
        print(f"\n\nworst relative errors of tests/test_kernels.py (tolerance {TOL:g}):")
        for key in sorted(WORST):
            print(f"  {key:<{width}}  {WORST[key]:.1e}")


def close(actual, expected, tol=TOL, what=""):
    """assert |actual - expected| <= tol * max(1, max|expected|); record the error."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, (what, actual.shape, expected.shape)
    scale = max(1.0, float(np.max(np.abs(expected)))) if expected.size else 1.0
    err = float(np.max(np.abs(actual - expected))) / scale if expected.size else 0.0
    WORST[what] = max(WORST.get(what, 0.0), err)
    np.testing.assert_allclose(actual, expected, rtol=0, atol=tol * scale, err_msg=what)
    return err


def as_xy(z: np.ndarray) -> np.ndarray:
    return np.column_stack([z.real, z.imag])


def revolute_urdf(text: str) -> str:
    """The generated (continuous-joint) URDF with revolute joints instead: Pinocchio then
    stores each joint angle as one number (nq = 1) rather than (cos, sin)."""
    limit = '<limit lower="-3.1" upper="3.1" effort="10.0" velocity="10.0" />'
    text = text.replace('type="continuous"', 'type="revolute"')
    return re.sub(r"(<joint [^>]*revolute[^>]*>)", r"\1\n    " + limit, text)


@pytest.fixture(scope="module")
def snakes(tmp_path_factory):
    """name: (Snake, its ReferenceSnake); built lazily (N = 64 costs a little)."""
    from reference.closed_form import ReferenceSnake

    def reference(design, reverse=False):
        arrays = [np.asarray(getattr(design, k), dtype=float)
                  for k in ("link_length", "link_mass", "link_inertia", "c_t", "c_n")]  # fmt: skip
        return ReferenceSnake(*[a[::-1] if reverse else a for a in arrays])

    tapered = snake_pin.get_design("tapered6")
    text = snake_pin.urdf_string(tapered)
    path = tmp_path_factory.mktemp("urdf") / "tapered6.urdf"
    path.write_text(text)

    def uniform(n):
        return SnakeDesign(n, 0.14, 0.3, 0.0016, c_t=1.0, c_n=10.0, name=f"uniform{n}")

    builders = {
        "uniform2": lambda: (SnakeDesign(2, 0.2, 0.5, 0.002, c_t=1.0, c_n=5.0), False),
        "uniform3": lambda: (uniform(3), False),
        "uniform4": lambda: (snake_pin.PAPER_DESIGN, False),
        "uniform10": lambda: (snake_pin.get_design("uniform10"), False),
        "uniform64": lambda: (uniform(64), False),
        "tapered6": lambda: (tapered, False),
    }
    cache = {}

    def get(name):
        if name not in cache:
            if name == "tapered6_urdf_head_root":
                # the URDF root (the tail of the design) is now the head: links reversed
                cache[name] = Snake.from_urdf(path, head="root"), reference(tapered, True)
            elif name == "tapered6_urdf_revolute":
                snake = Snake.from_urdf_text(revolute_urdf(text), source="revolute")
                assert all(snake.model.joints[j].nq == 1 for j in snake.chain.joint_ids)
                cache[name] = snake, reference(tapered)
            else:
                design, _ = builders[name]()
                cache[name] = Snake.from_design(design), reference(design)
        return cache[name]

    return get


def states(snake, name, rng, random_state):
    for _ in range(SNAKES[name]):
        yield random_state(rng, snake.n_links)


def straightforward(snake: Snake, x, xdot):
    """The per-frame path: T, T^-1, LOCAL CM Jacobians, M_x = T^-T M T^-1, h_x with the
    per-frame friction and the CM drift (xddot = T vdot + drift)."""
    smap = snake.map
    q = smap.configuration(x)
    T = smap.velocity_matrix(q)
    Ti = smap.velocity_matrix_inverse(q, T)
    v = Ti @ xdot
    J = snake.cm_jacobians(q)  # computeJointJacobians + getFrameJacobian LOCAL per link
    fric_v = viscous_force_per_frame(snake, q, v, J)
    model, data = snake.model, pin.Data(snake.model)
    M = pin.crba(model, data, q)
    nle = pin.nonLinearEffects(model, data, q, v)
    pin.centerOfMass(model, data, q, v, np.zeros(model.nv))
    drift = np.zeros(snake.layout.size)
    drift[snake.layout.p] = data.acom[0][:2]
    Mx = Ti.T @ M @ Ti
    hx = Ti.T @ (nle - fric_v) - Mx @ drift
    return {"q": q, "v": v, "T": T, "Ti": Ti, "M": M, "Mx": Mx, "hx": hx, "fric_x": Ti.T @ fric_v,
            "drift": drift}  # fmt: skip


# ------------------------------------------------------------------ configuration, velocity
@pytest.mark.parametrize("name", NAMES)
def test_root_configuration_and_velocity(name, snakes, rng, random_state):
    snake, _ = snakes(name)
    geo = snake._geometry
    q = np.zeros(snake.model.nq)
    v = np.zeros(snake.model.nv)
    for x, xdot in states(snake, name, rng, random_state):
        ref = straightforward(snake, x, xdot)
        c, s, finite = kernels.root_configuration(x, xdot, geo, q)
        assert finite
        assert q[0] == q[1] == 0.0  # the root at the origin
        assert (c, s) == (q[2], q[3])
        close(q[2:], ref["q"][2:], what="root_configuration (angles)")
        M = pin.crba(snake.model, pin.Data(snake.model), q)
        close(M, ref["M"], what="M at the root-at-origin q")
        kernels.root_velocity(x, xdot, c, s, geo, v)
        close(v, ref["v"], what="root_velocity = T^-1 xdot")
        for bad in (x, xdot):
            for where in (0, -1):
                saved = bad[where]
                bad[where] = np.nan
                assert not kernels.root_configuration(x, xdot, geo, q)[2]
                bad[where] = saved
        assert kernels.root_configuration(x, xdot, geo, q)[2]
        x_inf = x.copy()
        x_inf[snake.n_joints] = np.inf
        assert not kernels.root_configuration(x_inf, xdot, geo, q)[2]


# ------------------------------------------------------------------ link kinematics
@pytest.mark.parametrize("name", NAMES)
def test_link_kinematics_equal_pinocchio_frames(name, snakes, rng, random_state):
    snake, _ = snakes(name)
    model, data = snake.model, pin.Data(snake.model)
    frames = snake.chain.cm_frame_ids
    for x, xdot in states(snake, name, rng, random_state):
        ref = straightforward(snake, x, xdot)
        q, v = ref["q"], ref["v"]
        # the generalised acceleration with xddot = 0: T a + drift = 0
        a = ref["Ti"] @ (-ref["drift"])
        pin.forwardKinematics(model, data, q, v, a)
        pin.updateFramePlacements(model, data)
        positions = [data.oMf[f].translation[:2] for f in frames]
        world = [pin.getFrameVelocity(model, data, f, pin.LOCAL_WORLD_ALIGNED) for f in frames]
        local = [pin.getFrameVelocity(model, data, f, pin.LOCAL).linear[:2] for f in frames]
        acc = [pin.getFrameClassicalAcceleration(model, data, f, pin.LOCAL_WORLD_ALIGNED)
               for f in frames]  # fmt: skip
        angles = [np.arctan2(data.oMf[f].rotation[1, 0], data.oMf[f].rotation[0, 0])
                  for f in frames]  # fmt: skip
        theta, rate, E, c, cdot, cdd = kernels.link_kinematics(x, xdot, snake._geometry)
        close(np.angle(np.exp(1j * (theta - np.array(angles)))), np.zeros(snake.n_links),
              what="link_kinematics theta")  # fmt: skip
        close(theta, snake.link_angles(x), what="link_kinematics theta")
        close(rate, [w.angular[2] for w in world], what="link_kinematics theta_dot")
        close(E.real, np.cos(theta), what="link_kinematics E = exp(i theta)")
        close(E.imag, np.sin(theta), what="link_kinematics E = exp(i theta)")
        close(as_xy(c), positions, what="link_kinematics c (WORLD)")
        close(as_xy(cdot), [w.linear[:2] for w in world], what="link_kinematics cdot (WORLD)")
        close(as_xy(cdot * E.conj()), local, what="link_kinematics (v_t, v_n) (LOCAL)")
        close(as_xy(cdd), [w.linear[:2] for w in acc], what="link_kinematics c_ddot0 (WORLD)")
        # and through the Snake's own Pinocchio-frame methods
        close(as_xy(cdot * E.conj()), snake.link_tangent_velocities(x, xdot),
              what="link_kinematics (v_t, v_n) (LOCAL)")  # fmt: skip
        # the CM of the links is p
        masses = snake.link_masses
        close(as_xy(masses @ c / masses.sum())[0], x[-2:], what="link_kinematics sum m c / m")


# ------------------------------------------------------------------ environment force
@pytest.mark.parametrize("name", NAMES)
def test_generalized_force_equals_the_per_frame_jacobians(name, snakes, rng, random_state):
    snake, reference = snakes(name)
    for x, xdot in states(snake, name, rng, random_state):
        ref = straightforward(snake, x, xdot)
        out = kernels.generalized_force(x, xdot, snake._geometry, snake._tables)
        what = "generalized_force = T^-T (-J^T C J v)"
        close(out, ref["fric_x"], what=what)
        close(snake.friction_force(x, xdot), ref["fric_x"], what=what)
        close(out, reference.friction_force(x, xdot), what="generalized_force vs reference")


# ------------------------------------------------------------------ dynamics terms, forward
@pytest.mark.parametrize("name", NAMES)
def test_dynamics_terms_equal_pinocchio_and_the_reference(name, snakes, rng, random_state):
    snake, reference = snakes(name)
    k = snake.n_joints
    for x, xdot in states(snake, name, rng, random_state):
        ref = straightforward(snake, x, xdot)
        terms = snake.dynamics_terms(x, xdot)
        close(terms.mass_matrix, ref["Mx"], what="M_x vs T^-T M T^-1")
        close(terms.bias, ref["hx"], what="h_x vs T^-T (nle - F) - M_x drift")
        close(terms.mass_matrix, reference.mass_matrix(x), what="M_x vs reference")
        close(terms.bias, reference.bias(x, xdot), what="h_x vs reference")
        close(terms.mass_matrix, terms.mass_matrix.T, what="M_x symmetric")
        close(snake.coriolis(x, xdot), ref["hx"] + ref["fric_x"], what="C xdot vs Pinocchio")
        close(snake.coriolis(x, xdot), reference.coriolis(x, xdot), what="C xdot vs reference")
        tau = rng.normal(0.0, 1.0, k)
        vdot = aba_per_frame(snake, ref["q"], ref["v"], tau)  # ABA with the per-frame friction
        expected = ref["T"] @ vdot + ref["drift"]
        terms = snake.dynamics_terms(x, xdot)
        direct = kernels.forward_from_terms(terms, tau)
        xddot = snake.forward_dynamics(x, xdot, tau)
        np.testing.assert_array_equal(direct, xddot)
        # Backward error: xddot solves M_x xddot + h_x = [tau; 0] to rounding.
        Mx, hx = ref["Mx"], ref["hx"]
        residual = Mx @ xddot + hx - np.r_[tau, np.zeros(3)]
        scale = np.abs(Mx).max() * np.abs(xddot).max() + np.abs(hx).max() + np.abs(tau).max()
        close(residual / scale, np.zeros(k + 3), what="forward_dynamics backward error")
        # Forward error: xddot is a solve with M_x, so any two correct methods differ by
        # up to ~cond(M_x) * machine eps. cond(M_x) ~ 1e6 at N = 64 (joint-angle
        # coordinates: the tail angle is the sum of 63 of them), and there Pinocchio's ABA
        # and LAPACK on the reference's closed-form M disagree WITH EACH OTHER by ~1e-10.
        # For N <= 10 the bound is below TOL, so TOL applies unchanged.
        tol = max(TOL, np.finfo(float).eps * np.linalg.cond(Mx))
        suffix = " (cond-scaled)" if tol > TOL else ""
        close(xddot, expected, tol=tol, what="forward_dynamics vs ABA" + suffix)
        close(xddot, reference.forward_dynamics(x, xdot, tau), tol=tol,
              what="forward_dynamics vs reference" + suffix)  # fmt: skip


# ------------------------------------------------------------------ partial linearisation
@pytest.mark.parametrize("name", NAMES)
def test_partial_linearization(name, snakes, rng, random_state):
    snake, reference = snakes(name)
    k = snake.n_joints
    for x, xdot in states(snake, name, rng, random_state):
        pl = snake.partial_linearization(x, xdot)
        for key in ("alpha", "zeta", "beta", "f", "coupling"):
            assert type(getattr(pl, key)) is np.ndarray, key  # for every N, N = 2 included
        assert pl.beta.shape == (k,) and pl.coupling.shape == (3, k) and pl.f.shape == (3,)
        close(pl.alpha, pl.alpha.T, what="alpha symmetric")
        assert np.linalg.eigvalsh(pl.alpha).min() > 0, "alpha positive definite"
        np.testing.assert_array_equal(pl.beta, pl.coupling[0])
        # against the numpy algebra on the per-frame M_x, h_x and against the reference
        ref = straightforward(snake, x, xdot)
        pl_np = partial_linearization_terms(ref["Mx"], ref["hx"], k)
        pl_ref = reference.partial_linearization(x, xdot)
        for key in ("alpha", "zeta", "beta", "f", "coupling"):
            close(getattr(pl, key), getattr(pl_np, key), what=f"pl.{key} vs numpy on Pinocchio")
            close(getattr(pl, key), pl_ref[key], what=f"pl.{key} vs reference")
        close(pl.coupling[1:], np.zeros((2, k)), what="pl.coupling p rows = 0 (p is the CM)")
        # the identities through the plant's forward dynamics
        vartheta = rng.normal(0.0, 5.0, k)
        tau = pl.torques(vartheta)
        close(snake.joint_torques(x, xdot, vartheta), tau, what="joint_torques = alpha v + zeta")
        xddot = snake.forward_dynamics(x, xdot, tau)
        close(xddot[:k], vartheta, tol=TOL_IDENTITY, what="qddot = vartheta")
        close(xddot[k], pl.f[0] + pl.beta @ vartheta, tol=TOL_IDENTITY,
              what="thetaN_ddot = f + beta . vartheta")  # fmt: skip
        close(xddot[k + 1 :], pl.f[1:], tol=TOL_IDENTITY, what="p_ddot = f_p")


# ------------------------------------------------------------------ solve_spd
@pytest.mark.parametrize("n", [1, 2, 3, 5, 20, 63])
def test_solve_spd_equals_numpy(n, rng):
    for _ in range(5):
        B = rng.normal(size=(n, n))
        A = B @ B.T / n + np.eye(n)  # SPD, cond(A) of order 5
        b = rng.normal(size=n)
        close(kernels.solve_spd(A, b), np.linalg.solve(A, b), what="solve_spd vs numpy")
        # badly conditioned (cond up to ~1e8): the backward error stays at rounding
        A = B @ B.T + 1e-6 * np.eye(n)
        x = kernels.solve_spd(A, b)
        scale = np.abs(A).max() * np.abs(x).max() + np.abs(b).max()
        close((A @ x - b) / scale, np.zeros(n), what="solve_spd backward error, cond <= 1e8")


@pytest.mark.parametrize(
    "A",
    [
        np.array([[1.0, 2.0], [2.0, 1.0]]),  # indefinite
        np.array([[0.0]]),
        np.array([[-1.0]]),
        np.zeros((3, 3)),
        np.diag([1.0, 1.0, -1e-3]),
        np.array([[1.0, 1.0], [1.0, 1.0]]),  # singular
        np.array([[np.nan, 0.0], [0.0, 1.0]]),
        np.diag(np.r_[np.ones(19), -1e-3]),  # the LAPACK path (n >= snake_pin.linalg.LAPACK_FROM)
        np.diag(np.r_[np.ones(19), np.nan]),
        np.ones((20, 20)),  # singular
    ],
)
def test_solve_spd_gives_nan_for_a_non_positive_definite_matrix(A):
    out = kernels.solve_spd(A, np.ones(A.shape[0]))
    assert out.shape == (A.shape[0],) and np.all(np.isnan(out))


def test_forward_dynamics_names_a_non_finite_torque(snakes):
    snake, _ = snakes("uniform4")
    x, xdot = snake.straight_state(0.3), np.zeros(6)
    with pytest.raises(snake_pin.StateError, match="tau"):
        snake.forward_dynamics(x, xdot, np.array([0.0, np.nan, 0.0]))
    with pytest.raises(snake_pin.StateError, match="x"):
        snake.dynamics_terms(np.r_[x[:-1], np.nan], xdot)
    with pytest.raises(snake_pin.StateError, match="xdot"):
        snake.dynamics_terms(x, np.r_[xdot[:-1], np.inf])


# ------------------------------------------------------------------ the memo
def test_memo_and_scratch_buffers(snakes, rng, random_state):
    """dynamics_terms remembers its last state. Its arrays are the Snake's scratch buffers,
    like Pinocchio's data: the next evaluation at another state OVERWRITES them (copy them
    to keep them); mass_matrix, bias and partial_linearization return copies."""
    snake, _ = snakes("tapered6")
    fresh = Snake.from_design(snake_pin.get_design("tapered6"))  # an independent evaluator
    x1, xdot1 = random_state(rng, 6)
    x2, xdot2 = random_state(rng, 6)
    t1 = snake.dynamics_terms(x1, xdot1)
    kept = [a.copy() for a in t1]
    pl1 = snake.partial_linearization(x1, xdot1)
    M1 = snake.mass_matrix(x1)
    h1 = snake.bias(x1, xdot1)
    again = snake.dynamics_terms(x1.copy(), xdot1.copy())  # same state (values): memo
    for a, b in zip(again, kept):
        np.testing.assert_array_equal(a, b)
    t2 = snake.dynamics_terms(x2, xdot2)  # another state: a fresh result
    for a, b in zip(t2, fresh.dynamics_terms(x2, xdot2)):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(t2.mass_matrix, kept[0])
    # the first call's arrays were the scratch buffers: now they hold the x2 result
    for a, b in zip(t1, t2):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(t1.bias, kept[1])
    # the copies stay valid
    for key, value in zip(("alpha", "zeta", "coupling", "f"), kept[2:]):
        np.testing.assert_array_equal(getattr(pl1, key), value)
    np.testing.assert_array_equal(pl1.beta, kept[4][0])
    np.testing.assert_array_equal(M1, snake.dynamics_terms(x1, np.zeros(8)).mass_matrix)
    np.testing.assert_array_equal(h1, kept[1])
    # changing x in place is another state (the memo keys on the values, not the object)
    x3 = x1.copy()
    snake.dynamics_terms(x3, xdot1)
    x3[0] += 0.1
    np.testing.assert_array_equal(snake.dynamics_terms(x3, xdot1).bias,
                                  fresh.dynamics_terms(x3, xdot1).bias)  # fmt: skip
    # coriolis() reuses the buffers without the environment: the memo must not survive it
    snake.dynamics_terms(x1, xdot1)
    snake.coriolis(x1, xdot1)
    np.testing.assert_array_equal(snake.dynamics_terms(x1, xdot1).bias, kept[1])
    # lists are accepted and give the same result
    np.testing.assert_array_equal(snake.dynamics_terms(list(x2), list(xdot2)).bias,
                                  fresh.dynamics_terms(x2, xdot2).bias)  # fmt: skip


# ------------------------------------------------------------------ read-only parameters
def test_parameters_are_read_only(snakes, rng, random_state):
    snake, _ = snakes("tapered6")
    x, xdot = random_state(rng, 6)
    tau = rng.normal(size=5)
    before = snake.forward_dynamics(x, xdot, tau).copy()
    names = ("c_t", "c_n", "link_masses", "link_lengths", "link_inertias")
    for name in names:
        with pytest.raises(ValueError, match="read-only"):
            getattr(snake, name)[:] = 0.0
        with pytest.raises(ValueError, match="read-only"):
            getattr(snake, name)[0] = 1.0
    # even a copy made writable does not reach the model
    for name in names:
        arr = getattr(snake, name)
        arr.setflags(write=True)
        arr[:] = 7.0
    snake.forward_dynamics(x + 0.1, xdot, tau)  # another state in between: no memo
    np.testing.assert_array_equal(snake.forward_dynamics(x, xdot, tau), before)
    np.testing.assert_array_equal(snake.c_t, snake_pin.get_design("tapered6").c_t)
