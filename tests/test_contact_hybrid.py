"""The hybrid plant in a peg field: complementarity at every accepted step, impacts,
mirror symmetry, the contact record in the trajectory file, measurements, named errors."""

from __future__ import annotations

import numpy as np
import pytest

import snake_pin
from snake_pin.contact import Peg, PegField, named_field
from snake_pin.contact import hybrid as hybrid_module
from snake_pin.contact.model import flow_residual, signed_contact_force
from snake_pin.designs import get_design

# the paper robot of VIII-B: n = 10, l = 0.07 m, m = 1 kg, J = 0.0016 kg m^2
ROBOT = get_design("liljeback2010")  # the shipped VIII-B robot
THETA0 = np.deg2rad([7, -32, -57, -46, -8, 33, 53, 45, 12, -23])  # VIII-B, tail -> head
#: Documented bound on the depth of a link in a peg [m]: R - the distance from the peg's
#: centre to the link segment, at the accepted steps. The model constrains only the CM's
#: normal velocity, so a link rotates into a peg and the head can enter one end-on (Remark
#: 12); measured: 0.85 mm over the 0.1 s run here, 5.6 mm over the 2 s demo
#: (tests/test_contact_demo.py), deeper than the detach tolerance for 1.5 s of the 2 s.
MAX_DEPTH = 1e-2
T_SHORT = 0.1


class SerpenoidPD(snake_pin.Controller):
    """phi_ref,i = sign a sin(w t + i d) (99), u = k_P (phi_ref - phi) - k_D phi_dot (81)."""

    def __init__(
        self, n, sign=1.0, a=np.deg2rad(40), w=np.deg2rad(40), d=np.deg2rad(40), k_p=20.0, k_d=5.0
    ):
        self.n_links, self.sign = n, sign
        self.a, self.w, self.d, self.k_p, self.k_d = a, w, d, k_p, k_d

    def control(self, t, x, xdot, z):
        i = np.arange(self.n_links - 1)
        ref = self.sign * self.a * np.sin(self.w * t + i * self.d)
        q, qd = x[: self.n_links - 1], xdot[: self.n_links - 1]
        return self.k_p * (ref - q) - self.k_d * qd, np.zeros(0)


class Listening(SerpenoidPD):
    """Reads the plant's measurements; keeps what jump() received (test only)."""

    reads_measurements = True

    def __init__(self, n):
        super().__init__(n)
        self.heard = []

    def control(self, t, x, xdot, z, measurements=None):
        assert measurements is not None
        return super().control(t, x, xdot, z)

    def jump(self, t, x, xdot, z, measurements=None):
        self.heard.append(np.array(measurements.contact_force))
        return None


@pytest.fixture(scope="module")
def plant():
    return snake_pin.Snake.from_design(ROBOT, snake_pin.IsotropicCoulombGround(0.3, 1e-2))


def start(plant, mirror=False):
    theta = -THETA0 if mirror else THETA0
    return plant.layout.join(theta[:-1] - theta[1:], theta[-1], np.zeros(2))


def run(plant, controller, field, t_final=T_SHORT, mirror=False, **kw):
    return snake_pin.simulate(
        plant,
        controller,
        start(plant, mirror),
        np.zeros(12),
        t_final,
        obstacles=field,
        rtol=1e-6,
        atol=1e-8,
        dt_sample=0.01,
        method="RK45",
        max_wall_time=300,
        **kw,
    )


@pytest.fixture(scope="module")
def jumps(plant):
    """A short run in the structured field, with every accepted step's flow LCP and every
    plant jump (pre-, post-state) recorded by wrapping the loop's methods."""
    steps, events = [], []
    measure, jump = hybrid_module._Run.measure, hybrid_module._Run.jump

    def spy_measure(self, t, y):
        steps.append(self.rhs.flow(t, y)[0])
        return measure(self, t, y)

    def spy_jump(self, t, y, kind, link):
        before = (np.array(y), self.rhs.alpha.copy())
        after = jump(self, t, y, kind, link)
        events.append((kind, before, (np.array(after), self.rhs.alpha.copy())))
        return after

    mp = pytest.MonkeyPatch()
    mp.setattr(hybrid_module._Run, "measure", spy_measure)
    mp.setattr(hybrid_module._Run, "jump", spy_jump)
    try:
        traj = run(plant, SerpenoidPD(10), named_field("structured"))
    finally:
        mp.undo()
    return traj, steps, events


def test_complementarity_at_every_accepted_step(jumps):
    traj, steps, _ = jumps
    assert len(steps) > 10
    for sol in steps:
        if sol.lam.size:
            assert sol.lam.min() >= 0 and sol.a_n.min() >= -1e-9
            assert np.max(np.abs(sol.lam * sol.a_n)) <= 1e-9
            assert flow_residual(sol.lam, sol.a_n) <= 1e-9
    assert traj.contact.max_residual <= 1e-9


def test_impacts_keep_q_lose_energy_and_stop_the_impacted_links(plant, jumps):
    traj, _, events = jumps
    impacts = [e for e in events if e[0] == "impact"]
    assert impacts, "the run has impacts"
    assert traj.contact.n_impacts == len(impacts)
    n = plant.n_links + 2
    for _, (y0, a0), (y1, a1) in impacts:
        np.testing.assert_array_equal(y1[:n], y0[:n])  # q unchanged (A9)
        ke0 = plant.kinetic_energy(y0[:n], y0[n : 2 * n])
        ke1 = plant.kinetic_energy(y1[:n], y1[n : 2 * n])
        assert ke1 <= ke0 * (1 + 1e-12)
        new = np.flatnonzero((a0 == 0) & (a1 != 0))
        assert new.size
        C = snake_pin.contact.normal_jacobian(plant, y1[:n])
        v_n = a1[new] * (C[new] @ y1[n : 2 * n])
        assert v_n.min() >= -1e-12  # inelastic: zero if pressed, away otherwise
    assert np.all(traj.contact.impacts[:, 2] >= 0)


def test_penetration_is_bounded(jumps):
    traj, _, _ = jumps
    assert 0 <= traj.contact.max_penetration <= MAX_DEPTH


def test_mirror_symmetry(plant):
    field = named_field("structured")
    a = run(plant, SerpenoidPD(10), field, t_final=0.05)
    b = run(plant, SerpenoidPD(10, sign=-1.0), field.mirrored(), t_final=0.05, mirror=True)
    mirror = np.concatenate([-np.ones(10), [1.0, -1.0]])  # q, theta_N, p_y change sign
    np.testing.assert_allclose(b.x, a.x * mirror, atol=1e-6)
    np.testing.assert_allclose(b.contact.contact_force, -a.contact.contact_force, atol=1e-3)
    np.testing.assert_array_equal(b.contact.alpha, -a.contact.alpha)


def test_contact_record_round_trips_through_the_npz(jumps, tmp_path):
    traj, _, _ = jumps
    path = traj.save(tmp_path / "hybrid.npz")
    back = snake_pin.Trajectory.load(path)
    c, d = traj.contact, back.contact
    assert d is not None and d.alpha.dtype == np.int8
    np.testing.assert_array_equal(d.alpha, c.alpha)
    np.testing.assert_array_equal(d.contact_force, c.contact_force)
    np.testing.assert_array_equal(d.impacts, c.impacts)
    assert d.field == c.field and PegField.from_description(d.field) == named_field("structured")
    assert d.max_penetration == c.max_penetration
    assert c.alpha.shape == c.contact_force.shape == (len(traj.t), 10)
    # the signed force is alpha lambda: nonzero only in contact, with alpha's sign
    assert np.all((c.contact_force == 0) | (c.alpha != 0))
    assert np.all(c.contact_force * c.alpha >= 0)


def test_measurements_come_from_the_plant(plant):
    ctl = Listening(10)
    traj = run(plant, ctl, named_field("structured"), t_final=0.05)
    heard = np.array(ctl.heard)
    assert len(heard) > 5 and np.any(heard != 0)
    # without obstacles the same controller is called with zero contact forces
    ctl = Listening(10)
    snake_pin.simulate(plant, ctl, start(plant), np.zeros(12), 0.01, method="RK45")
    assert ctl.heard and not np.any(np.array(ctl.heard))
    assert traj.contact is not None


def test_a_peg_on_the_initial_snake_is_a_named_error(plant):
    x0 = start(plant)
    field = PegField((Peg(0.0, 0.0, 0.01),))  # p_0 = (0, 0) is near the body? check below
    c = snake_pin.contact.link_segments(plant, x0).centre[4]
    on_body = PegField((Peg(c[0], c[1], 0.02),))
    with pytest.raises(snake_pin.ObstacleOverlapError) as err:
        snake_pin.simulate(plant, SerpenoidPD(10), x0, np.zeros(12), 0.01, obstacles=on_body)
    assert err.value.link == 4 and err.value.peg == 0
    assert isinstance(field, PegField)
    narrow = PegField((Peg(5.0, 0.0, 0.05), Peg(5.15, 0.0, 0.05)))  # gap 0.05 < 2l = 0.14
    with pytest.raises(snake_pin.NarrowGapError):
        snake_pin.simulate(plant, SerpenoidPD(10), x0, np.zeros(12), 0.01, obstacles=narrow)
    narrow.__class__(narrow.pegs, allow_narrow_gaps=True).check(plant, x0)


def test_a_malformed_contact_record_is_refused(jumps, tmp_path):
    traj, _, _ = jumps
    arrays = dict(np.load(traj.save(tmp_path / "ok.npz")))
    for name, bad in (
        ("contact_alpha", np.zeros((3, 10), dtype=np.int8)),  # not (T, N)
        ("contact_impacts", np.zeros((2, 4))),  # not (K, 3)
        ("contact_summary", np.array("[1, 2]")),  # not an object with a field
    ):
        crafted = dict(arrays, **{name: bad})
        np.savez(tmp_path / "bad.npz", **crafted)
        with pytest.raises(snake_pin.SnakePinError):
            snake_pin.Trajectory.load(tmp_path / "bad.npz")
    partial = {k: v for k, v in arrays.items() if k != "contact_force"}
    np.savez(tmp_path / "partial.npz", **partial)
    with pytest.raises(snake_pin.SnakePinError):
        snake_pin.Trajectory.load(tmp_path / "partial.npz")


def test_a_two_sided_contact_stops_the_run(plant):
    # narrow gaps allowed: link 4 in contact with the peg below (alpha = +1) touches one above
    x = plant.straight_state(0.0)
    c = snake_pin.contact.link_segments(plant, x).centre[4]
    field = PegField(
        (Peg(c[0], c[1] - 0.05, 0.05), Peg(c[0], c[1] + 0.0499, 0.05)), allow_narrow_gaps=True
    )
    events = hybrid_module._Events(plant, field, 12)
    alpha = np.zeros(10, dtype=int)
    alpha[4] = 1
    y = np.concatenate([x, np.zeros(12)])
    _, _, gaps, sides = events.values(y, alpha)
    with pytest.raises(snake_pin.TwoSidedContactError) as err:
        events.check_sides(0.5, gaps, sides, alpha)
    assert err.value.t == 0.5 and err.value.links == (4,)


def test_a_link_deep_in_its_own_peg_is_not_a_two_sided_contact(plant):
    # link 4 in contact (alpha = +1: its peg below) has rotated so deep into the peg that the
    # centre is 1 mm above its axis, so the peg reads as on its other side (Remark 12; the
    # structured preset met this at t = 9.76 s, the unstructured one at 14.37 s with the
    # head). One peg is not two sides: the run goes on, as the paper's model does, and the
    # link stays in contact (it has not cleared the peg). A second peg on its contact side,
    # touching, makes it two-sided: the named error where narrow gaps are allowed.
    x = plant.straight_state(0.0)
    c = snake_pin.contact.link_segments(plant, x).centre[4]
    alpha = np.zeros(10, dtype=int)
    alpha[4] = 1
    y = np.concatenate([x, np.zeros(12)])
    deep = Peg(c[0], c[1] + 0.001, 0.05)
    for narrow in (False, True):
        field = PegField((deep,), allow_narrow_gaps=narrow)
        events = hybrid_module._Events(plant, field, 12)
        _, detach, gaps, sides = events.values(y, alpha)
        assert sides[4, 0] == -1
        np.testing.assert_allclose(gaps[4, 0], 0.001 - 0.05, rtol=0, atol=1e-12)
        np.testing.assert_allclose(detach[4], gaps[4, 0] - field.detach_tolerance, rtol=1e-12)
        events.check_sides(0.5, gaps, sides, alpha)
    below = Peg(c[0] + 0.06, c[1] - 0.05 - 0.5 * field.detach_tolerance, 0.05)
    field = PegField((deep, below), allow_narrow_gaps=True)
    events = hybrid_module._Events(plant, field, 12)
    _, _, gaps, sides = events.values(y, alpha)
    assert sides[4, 1] == 1 and 0 < gaps[4, 1] <= field.detach_tolerance
    with pytest.raises(snake_pin.TwoSidedContactError) as err:
        events.check_sides(0.5, gaps, sides, alpha)
    assert err.value.links == (4,)


@pytest.mark.parametrize("name", ["liljeback2010-structured", "transeth2008"])
def test_the_fused_right_hand_side_is_the_general_one(name):
    """The hybrid plant's fused path (the controller's compiled law, one compiled call
    before Pinocchio and one after) gives the general path's dy, lambda and a_n to the bit,
    on random states and contact sets; and its solve is what the accepted step reads."""
    from snake_control.config import build_run
    from snake_control.config.scenarios import scenario

    config = scenario(name)
    built = build_run(config)
    plant, ctrl = built.plant, built.controller
    rhs = hybrid_module._HybridRHS(plant, ctrl, config.obstacles.build())
    assert rhs.fused
    rng = np.random.default_rng(11)
    n = plant.layout.size
    z0 = ctrl.initial_state()
    for k in range(30):
        y = np.concatenate([built.x0 + 0.2 * rng.standard_normal(n),
                            rng.standard_normal(n), z0])  # fmt: skip
        rhs.alpha[:] = rng.integers(-1, 2, plant.n_links) * (rng.random(plant.n_links) < 0.4)
        t = 0.1 * k
        dy = rhs(t, y)
        assert rhs.last_measurement(t + 1e-9, y) is None  # another time: evaluate afresh
        measured = rhs.last_measurement(t, y)  # the accepted step's measurement
        fused, _ = rhs.flow(t, y)  # read from the fused call's scratch
        rhs._last_key = None
        expect = rhs.general(t, y)
        general, _ = rhs.flow(t, y)
        np.testing.assert_array_equal(dy, expect)
        for field in ("lam", "a_n", "lcp_matrix", "links"):
            np.testing.assert_array_equal(getattr(fused, field), getattr(general, field))
        residual, force = measured
        assert residual == flow_residual(general.lam, general.a_n)
        np.testing.assert_array_equal(
            force, signed_contact_force(rhs.alpha, general.links, general.lam, plant.n_links)
        )


@pytest.mark.parametrize("method", ["RK45", "LSODA"])
def test_every_evaluation_of_a_preset_takes_the_fused_path(method, monkeypatch):
    """The solver's stage states (RK45's come from compiled code) pass the fused path's
    type test: in 0.1 s of the structured preset no evaluation falls back to the general
    path (which only an LCP left to Lemke, or a non-finite result, needs)."""
    from snake_control.config import build_run
    from snake_control.config.scenarios import scenario

    built = build_run(scenario("liljeback2010-structured"))
    calls = []
    general = hybrid_module._HybridRHS.general
    monkeypatch.setattr(hybrid_module._HybridRHS, "general",
                        lambda self, t, y: calls.append(t) or general(self, t, y))  # fmt: skip
    traj = built.simulate(t_final=0.1, method=method)
    assert traj.meta.n_rhs > 100 and calls == []


def test_the_step_measurement_runs_the_p_matrix_test():
    """The accepted step's measurement from the fused solve (one compiled call) raises the
    P-matrix ContactError exactly where the general path's test does: mu_o = 1, above the
    bound of Proposition 18 for some contact sets, on random states."""
    import dataclasses

    from snake_control.config import build_run
    from snake_control.config.scenarios import scenario

    config = scenario("liljeback2010-structured")
    built = build_run(config)
    plant, ctrl = built.plant, built.controller
    field = dataclasses.replace(config.obstacles.build(), mu=1.0)
    rhs = hybrid_module._HybridRHS(plant, ctrl, field)
    rng = np.random.default_rng(3)
    n, z0 = plant.layout.size, ctrl.initial_state()
    verdicts = []
    for k in range(200):
        y = np.concatenate([built.x0 + 0.5 * rng.standard_normal(n),
                            rng.standard_normal(n), z0])  # fmt: skip
        rhs.alpha[:] = rng.choice([-1, 1], plant.n_links) * (rng.random(plant.n_links) < 0.7)
        t = 0.1 * k
        try:
            rhs(t, y)
        except snake_pin.ContactError:  # no LCP solution found at all (Lemke's turn)
            continue
        if not isinstance(rhs._last, np.ndarray):  # the general path took this one
            continue
        try:
            rhs.last_measurement(t, y)
            fused_ok = True
        except snake_pin.ContactError:
            fused_ok = False
        rhs._last_key = None
        try:
            rhs.flow(t, y, check_p=True)
            general_ok = True
        except snake_pin.ContactError:
            general_ok = False
        verdicts.append((fused_ok, general_ok))
    assert all(a == b for a, b in verdicts)
    assert len(verdicts) > 100 and 5 <= sum(not b for _, b in verdicts) < len(verdicts) - 50
