"""Closed-loop runs of the paper robot on a circle, a way-point course and a straight line in
a current (LOS against integral LOS).

The paper robot crawls at U ~ 0.033 m/s (Section VI gait), so in a few tens of seconds it
moves less than one look-ahead distance: the runs here last 120-160 s simulated (0.4-0.7 s
wall each, dt_sample 0.5 s) and use short look-aheads (Delta = 0.3-0.5 m) so that the
linearised LOS loop e' = -(U / Delta) e has a time constant of 10-15 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import snake_pin
from snake_control import PathFollowingController
from snake_control.guidance import IntegralLOS, LOSGuidance
from snake_control.metrics import mean_forward_speed
from snake_control.paths import Circle, Waypoints
from snake_pin.environments import Water


@pytest.fixture(scope="module")
def snake():
    return snake_pin.load("paper")


def run(plant, model, guidance, theta0, p0, t_final, controller_class=PathFollowingController):
    ctrl = controller_class(model, guidance=guidance)
    x0 = model.straight_state(theta_n=theta0, p=p0)
    traj = snake_pin.simulate(
        plant, ctrl, x0, np.zeros(model.layout.size), t_final=t_final, dt_sample=0.5
    )
    return ctrl, traj


def wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


# ---------------------------------------------------------------------------- circle
@pytest.fixture(scope="module")
def circle_runs(snake):
    """LOS at Delta = 0.3 and 0.5 m and ILOS on a unit circle, from 0.2 m outside it,
    heading along it (counter-clockwise)."""
    path = Circle(center=(0.0, 0.0), radius=1.0)
    out = {}
    for key, g in (
        (0.3, LOSGuidance(look_ahead=0.3, path=path)),
        (0.5, LOSGuidance(look_ahead=0.5, path=path)),
        ("ilos", IntegralLOS(look_ahead=0.3, integral_gain=0.01, path=path)),
    ):
        out[key] = run(snake, snake, g, math.pi / 2, (1.2, 0.0), 120.0)[1]
    return out


def test_circle_los_settles_at_the_turning_lag_offset(circle_runs):
    """Turning at U/R, the snake's CM moves at an angle delta outside its head angle (the
    compensator's mean joint offset bends the body), so LOS settles where its correction
    atan(e/Delta) cancels it: e* = -Delta tan(delta), outside the circle. delta is a property
    of the turn, not of Delta: measured at Delta = 0.5 m (0.197 rad) it predicts the offset
    at Delta = 0.3 m (measured 0.0620 m against 0.0598 m predicted, 3.5% more: 8%
    allowed). Both runs settle: over the last 40 s e moves by < 5 mm
    (the gait's sway at the samples, measured 2.2 and 2.1 mm), 1/12 of the smaller offset."""
    settled = {}
    for delta in (0.3, 0.5):
        traj = circle_runs[delta]
        e = traj.signals["cross_track_error"]
        tail = e[traj.t >= 80.0]
        assert np.ptp(tail) < 5e-3  # settled
        assert np.all(tail < 0)  # outside the circle
        assert abs(tail.mean()) < 0.5 * abs(e[0])  # it came in from 0.2 m outside
        settled[delta] = float(tail.mean())
        # bounded: the head locks on theta_ref, phi_o stays moderate
        assert np.abs(traj.signals["theta_error"][traj.t >= 20.0]).max() < 0.01
        assert np.abs(traj.z[:, 0]).max() < 1.0
    lag = math.atan(-settled[0.5] / 0.5)
    assert 0.1 < lag < 0.3  # measured 0.197 rad
    assert settled[0.3] == pytest.approx(-0.3 * math.tan(lag), rel=0.08)


def test_circle_ilos_removes_the_turning_offset(circle_runs):
    """The same lag is a steady disturbance for ILOS: it settles within 1 cm (max |e| over
    the last 40 s measured 2.8 mm against LOS's 62 mm at the same Delta) and sigma y_int
    takes LOS's offset over: sigma y_int -> Delta tan(lag) = -e*_LOS (measured -0.0657
    against -0.0620 m; 10% allowed, y_int is still creeping at 120 s)."""
    traj = circle_runs["ilos"]
    e = traj.signals["cross_track_error"]
    tail = np.abs(e[traj.t >= 80.0])
    assert tail.max() < 0.01
    los = circle_runs[0.3].signals["cross_track_error"][-1]
    assert tail.max() < 0.2 * abs(los)
    sigma_yint = 0.01 * traj.z[-1, traj.state_names.index("y_int")]
    assert sigma_yint == pytest.approx(los, rel=0.1)


# ------------------------------------------------------------------ way-point course
class SpyController(PathFollowingController):
    """Records every call of jump (after each accepted solver step): t, p, segment, result."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.calls = []

    def jump(self, t, x, xdot, z):
        new = super().jump(t, x, xdot, z)
        p = np.asarray(x)[self.model.layout.p].copy()
        self.calls.append((t, p, int(z[-1]), None if new is None else int(new[-1])))
        return new


COURSE = ((0.0, 0.0), (1.2, 0.0), (1.2, 1.2), (0.0, 1.2))
ACCEPT = 0.3  # [m]


@pytest.fixture(scope="module")
def course_run(snake):
    wp = Waypoints(points=COURSE, accept_radius=ACCEPT)
    return run(snake, snake, LOSGuidance(0.3, path=wp), 0.0, (0.0, 0.2), 150.0, SpyController)


def test_waypoints_switch_at_the_acceptance_circle(course_run):
    """The segment changes on the first accepted step with |p - w_{k+1}| <= R and on no
    other: every step outside the circle keeps the segment. The CM is then within one
    step's travel of the circle (measured 5e-5 m inside)."""
    ctrl, traj = course_run
    pts = np.asarray(COURSE)
    switches = []
    for t, p, seg, new in ctrl.calls:
        dist = np.hypot(*(p - pts[seg + 1]))
        if dist > ACCEPT:
            assert new is None
        elif seg < len(pts) - 2:
            assert new == seg + 1
            switches.append((t, dist))
    assert len(switches) == 2  # two corners, then the last segment is kept (no loop)
    for _, dist in switches:
        assert ACCEPT - 1e-3 < dist <= ACCEPT
    # the recorded segment state agrees: 0, 1 then 2 from the switch times on
    seg = traj.z[:, traj.state_names.index("segment")]
    for k, (t_s, _) in enumerate(switches):
        assert np.all(seg[traj.t < t_s] <= k) and np.all(seg[traj.t > t_s] >= k + 1)
    assert seg[-1] == 2.0


def test_polyline_corners_jump_theta_ref_and_the_run_stays_bounded(course_run):
    """At a corner theta_ref steps (by 0.74 and 0.75 rad here); theta_ref' and theta_ref''
    are those of the new segment (no impulse), so the head error steps by the same amount
    at the switch time t_s and then decays as the reduced dynamics theta~'' + 500 theta~'
    + 500 theta~ = f_Theta dictate: its slow root is -1.002 1/s (the measured decay is 0.98
    1/s over the first 4 s), so |theta~(t)| <= (|jump| + 0.02) exp(-0.9 (t - t_s)) + 30
    mrad, the floor being f_Theta's forcing while phi_o readjusts (measured: 19 mrad 4 s
    after the first corner, 9 mrad after the second), and below 1 cm from 10 s after the
    corner (measured 7 mrad at the samples). The compensator absorbs the step: phi_o swings
    to -0.64 rad after the first corner (it is 0.05 before), bounded here by 1 rad, and each
    leg converges (|e| < 1 cm over the last 20 s, measured 1.5 mm, from 0.25 m after the
    corner)."""
    ctrl, traj = course_run
    s = traj.signals
    t = traj.t
    seg = traj.z[:, traj.state_names.index("segment")]
    idx = np.flatnonzero(np.diff(seg)) + 1  # first sample on the new segment
    t_switch = [c[0] for c in ctrl.calls if c[3] is not None]
    assert len(idx) == 2 and len(t_switch) == 2
    for i, t_s in zip(idx, t_switch, strict=True):
        assert t[i - 1] < t_s <= t[i]
        jump = float(wrap(s["theta_ref"][i] - s["theta_ref"][i - 1]))
        assert 0.5 < abs(jump) < 1.0
        after = (t >= t[i]) & (t <= t[i] + 20.0)
        herr = np.abs(wrap(s["theta_error"][after]))
        assert herr[0] > 0.5 * abs(jump)  # the step reached the head error
        bound = (abs(jump) + 0.02) * np.exp(-0.9 * (t[after] - t_s)) + 0.03
        assert np.all(herr <= bound)
        assert herr[t[after] >= t_s + 10.0].max() < 0.01
        assert np.abs(s["theta_ref_dot"][after]).max() < 0.5
        assert np.abs(s["theta_ref_ddot"][after]).max() < 0.5
        assert np.abs(traj.z[after, 0]).max() < 1.0
    assert np.all(np.isfinite(traj.x)) and np.abs(traj.z[:, 0]).max() < 1.0
    e = s["cross_track_error"]
    assert abs(e[idx[-1]]) > 0.2
    assert np.abs(e[t >= t[-1] - 20.0]).max() < 0.01


# ----------------------------------------------------- straight line in a current
VC = 0.01  # [m/s] current across the path (+y)


@pytest.fixture(scope="module")
def current_runs():
    """The plant swims in a current (0, VC); the controller's model is the same snake in
    still water (a model error that drifts it sideways)."""
    design = snake_pin.designs.get_design("paper")
    model = snake_pin.Snake.from_design(design, environment=Water(c_t=1.0, c_n=10.0))
    plant = snake_pin.Snake.from_design(
        design, environment=Water(c_t=1.0, c_n=10.0, current=(0.0, VC))
    )
    out = {"still": run(model, model, LOSGuidance(0.3), 0.0, (0.0, 0.0), 120.0)[1]}
    for delta in (0.3, 0.5):
        out[delta] = run(plant, model, LOSGuidance(delta), 0.0, (0.0, 0.0), 120.0)[1]
    out["ilos"] = run(plant, model, IntegralLOS(0.3, integral_gain=0.01), 0.0, (0, 0), 160.0)[1]
    return out


def test_los_keeps_the_crab_angle_offset_in_a_current(current_runs):
    """Holding the line against a cross current VC needs a crab angle psi with U sin psi =
    VC (U the swim speed through the water); LOS gives it only through atan(e/Delta) = psi,
    so e* = Delta tan(psi) = Delta VC / sqrt(U^2 - VC^2). With U from the still-water run
    (0.0330 m/s) that is 0.0955 m at Delta = 0.3 m, measured 0.1005 m (5% more: the
    controller's model lacks the current, which changes the swim a little; 10% allowed).
    psi does not depend on Delta, so e* scales with Delta: e*(0.5)/e*(0.3) = 5/3 (measured
    to 0.7%; 2% allowed)."""
    still = current_runs["still"]
    U = mean_forward_speed(still, t_start=40.0)  # 40 whole gait periods
    assert 0.02 < U < 0.05
    assert np.abs(still.signals["cross_track_error"][still.t >= 80.0]).max() < 2e-3
    offset = {}
    for delta in (0.3, 0.5):
        traj = current_runs[delta]
        tail = traj.signals["cross_track_error"][traj.t >= 80.0]
        assert np.ptp(tail) < 5e-3  # steady (measured 2.6 mm: the gait's sway)
        offset[delta] = float(tail.mean())
    assert offset[0.3] == pytest.approx(0.3 * VC / math.sqrt(U**2 - VC**2), rel=0.1)
    assert offset[0.5] / offset[0.3] == pytest.approx(5.0 / 3.0, rel=0.02)


def test_ilos_drives_the_current_offset_below_a_centimetre(current_runs):
    """ILOS (sigma = 0.01, Delta = 0.3 m). Linearised with the kinematic LOS loop,
    e'' + (U/Delta) e' + (U sigma/Delta^2) e = 0: damping 0.89, decay 1/(18 s); larger
    sigma lightly damps it and the snake's lag then sustains an oscillation (sigma = 0.04:
    +-2 cm after 150 s, measured). Over the last 40 s of 160 s max |e| is 2.0 mm (< 1 cm,
    against LOS's 100 mm), and the integral holds LOS's crab angle: sigma y_int = e*_LOS
    (measured 0.1004 against 0.1005 m; 3% allowed)."""
    traj = current_runs["ilos"]
    e = traj.signals["cross_track_error"]
    tail = np.abs(e[traj.t >= traj.t[-1] - 40.0])
    assert tail.max() < 0.01
    los = current_runs[0.3].signals["cross_track_error"][-40:].mean()
    assert tail.max() < 0.05 * los
    sigma_yint = 0.01 * traj.z[-1, traj.state_names.index("y_int")]
    assert sigma_yint == pytest.approx(los, rel=0.03)
