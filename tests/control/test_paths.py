"""Path geometry and guidance kernels against closed forms and finite differences.

Every kind of path (line, circle, way-points, spline) is checked against a computation
that does not go through :mod:`snake_control.path_kernels`: closed forms for the line,
the circle and the segments; for the spline a dense brute-force search of its own cubic
pieces (then a bounded scalar minimisation) and finite differences of its
parametrisation. The closed-form derivatives (:func:`frame_derivatives`,
:func:`los_reference`) are checked by central differences, in p and in time.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

import snake_control.errors
import snake_pin
from snake_control.guidance import IntegralLOS, LOSGuidance
from snake_control.path_kernels import frame_derivatives, los_reference, path_frame, waypoint_switch
from snake_control.paths import Circle, Line, Spline, Waypoints, parse_path, path_from_dict

SPLINE_POINTS = ((0.0, 0.0), (3.0, 1.5), (6.0, -0.5), (9.0, 1.0))
CLOSED_POINTS = ((2.0, 0.0), (0.0, 1.5), (-2.0, 0.0), (0.0, -1.5))


def frame(path, p, segment=0):
    params, points = path.kernel()
    return path_frame(params, points, float(p[0]), float(p[1]), float(segment))


def angle_diff(a, b):
    """a - b wrapped to (-pi, pi]."""
    return (a - b + math.pi) % (2.0 * math.pi) - math.pi


# ----------------------------------------------------------------------------- line
@pytest.mark.parametrize(
    "point,direction", [((0.0, 0.0), (1.0, 0.0)), ((1.0, -2.0), (1.0, 2.0)), ((3, 4), (-2, -5))]
)
def test_line_frame_is_the_closed_form(point, direction, rng):
    line = Line(point=point, direction=direction)
    d = np.asarray(direction, float) / np.hypot(*direction)
    n = np.array([-d[1], d[0]])
    o = np.asarray(point, float)
    for p in rng.uniform(-5.0, 5.0, (20, 2)):
        e, gamma, kappa, dkappa = frame(line, p)
        assert e == pytest.approx(n @ (p - o), abs=1e-12)
        assert angle_diff(gamma, math.atan2(d[1], d[0])) == pytest.approx(0.0, abs=1e-15)
        assert (kappa, dkappa) == (0.0, 0.0)
        assert line.cross_track_error(p) == pytest.approx(n @ (p - o), abs=1e-12)
        assert line.along_track(p) == pytest.approx(d @ (p - o), abs=1e-12)


# ---------------------------------------------------------------------------- circle
@pytest.mark.parametrize("clockwise", [False, True])
def test_circle_frame_is_the_closed_form(clockwise, rng):
    c, R = np.array([1.0, -0.5]), 2.0
    circle = Circle(center=c, radius=R, clockwise=clockwise)
    s = -1.0 if clockwise else 1.0
    for p in c + rng.uniform(-4.0, 4.0, (30, 2)):
        e, gamma, kappa, dkappa = frame(circle, p)
        r = p - c
        assert e == pytest.approx(s * (R - np.hypot(*r)), abs=1e-12)
        expected = math.atan2(r[1], r[0]) + s * math.pi / 2
        assert angle_diff(gamma, expected) == pytest.approx(0.0, abs=1e-13)
        assert kappa == pytest.approx(s / R, rel=1e-15) and dkappa == 0.0
        # the closest point is c + R r/|r|; the tangent there is the direction of travel
        q = c + R * r / np.hypot(*r)
        tangent = s * np.array([-(q - c)[1], (q - c)[0]]) / R
        assert angle_diff(gamma, math.atan2(tangent[1], tangent[0])) == pytest.approx(0, abs=1e-12)
        phi = math.atan2(r[1], r[0])
        arc = R * ((s * phi) % (2 * math.pi))
        assert circle.along_track(p) == pytest.approx(arc, abs=1e-12)
    # the docstring's example: inside a counter-clockwise circle is to the left
    assert Circle(center=(0.0, 0.0), radius=2.0).cross_track_error((0.0, 1.0)) == 1.0


# ------------------------------------------------------------------------ way-points
WAYPOINTS = ((0.0, 0.0), (4.0, 0.0), (4.0, 3.0), (-1.0, 5.0))


def segment_distance(p, a, b):
    """Distance from p to the segment ab, by projection clamped to the segment."""
    d = b - a
    u = np.clip((p - a) @ d / (d @ d), 0.0, 1.0)
    return float(np.hypot(*(a + u * d - p)))


def test_waypoints_follow_the_active_segments_line(rng):
    wp = Waypoints(points=WAYPOINTS, accept_radius=0.4)
    pts = np.asarray(WAYPOINTS)
    for k in range(len(pts) - 1):
        a, b = pts[k], pts[k + 1]
        d = (b - a) / np.hypot(*(b - a))
        n = np.array([-d[1], d[0]])
        for p in rng.uniform(-3.0, 7.0, (10, 2)):
            e, gamma, kappa, dkappa = frame(wp, p, segment=k)
            assert e == pytest.approx(n @ (p - a), abs=1e-12)  # the segment's LINE, unclamped
            assert angle_diff(gamma, math.atan2(d[1], d[0])) == pytest.approx(0.0, abs=1e-15)
            assert (kappa, dkappa) == (0.0, 0.0)
    # a segment index past the end is clamped to the last one
    p = np.array([1.0, 2.0])
    assert frame(wp, p, segment=7) == frame(wp, p, segment=len(pts) - 2)


def test_waypoints_cross_track_error_is_the_signed_distance_to_the_nearest_segment(rng):
    wp = Waypoints(points=WAYPOINTS)
    pts = np.asarray(WAYPOINTS)
    for p in rng.uniform(-3.0, 7.0, (200, 2)):
        dist = [segment_distance(p, pts[k], pts[k + 1]) for k in range(len(pts) - 1)]
        k = int(np.argmin(dist))
        e = wp.cross_track_error(p)
        assert abs(e) == pytest.approx(dist[k], abs=1e-12)
        d = pts[k + 1] - pts[k]
        side = -d[1] * (p - pts[k])[0] + d[0] * (p - pts[k])[1]
        if abs(side) > 1e-9:
            assert math.copysign(1.0, e) == math.copysign(1.0, side)
        lengths = np.hypot(*np.diff(pts, axis=0).T)
        u = np.clip((p - pts[k]) @ d / (d @ d), 0.0, 1.0)
        assert wp.along_track(p) == pytest.approx(lengths[:k].sum() + u * lengths[k], abs=1e-12)
        assert wp.tangent_angle(p) == pytest.approx(math.atan2(d[1], d[0]), abs=1e-15)


# ---------------------------------------------------------------------------- spline
def spline_position(spline, k, u):
    """r(u) of piece k from the spline's own coefficients (not the kernel's evaluation)."""
    pieces = spline.kernel()[1]
    u = np.atleast_1d(np.asarray(u, float))
    powers = u[:, None] ** np.arange(4)
    return np.column_stack([powers @ pieces[k, :4], powers @ pieces[k, 4:]])


def brute_force_closest(spline, p, per_piece=20_000):
    """(piece, u, distance) of the closest point: dense sampling of every piece, then a
    bounded scalar minimisation of |r(u) - p| between the best sample's neighbours."""
    n_pieces = len(spline.kernel()[1])
    u = np.linspace(0.0, 1.0, per_piece + 1)
    best = (0, 0.0, math.inf)
    for k in range(n_pieces):
        d = np.hypot(*(spline_position(spline, k, u) - p).T)
        j = int(np.argmin(d))
        if d[j] < best[2]:
            best = (k, j, d[j])
    k, j, _ = best
    lo, hi = u[max(j - 1, 0)], u[min(j + 1, per_piece)]
    res = minimize_scalar(
        lambda s: float(np.hypot(*(spline_position(spline, k, s)[0] - p))),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-13},
    )
    return k, float(res.x), float(res.fun)


def fd_geometry(spline, k, u, h=1e-4):
    """gamma, kappa, dkappa/ds at r(u) from central differences of the parametrisation."""

    def r(s):
        return spline_position(spline, k, s)[0]

    def derivs(s):
        r1 = (r(s + h) - r(s - h)) / (2 * h)
        r2 = (r(s + h) - 2 * r(s) + r(s - h)) / h**2
        return r1, r2

    def kappa(s):
        r1, r2 = derivs(s)
        return (r1[0] * r2[1] - r1[1] * r2[0]) / np.hypot(*r1) ** 3

    r1, _ = derivs(u)
    H = 1e-3
    dkappa_du = (kappa(u + H) - kappa(u - H)) / (2 * H)
    return r1, math.atan2(r1[1], r1[0]), kappa(u), dkappa_du / np.hypot(*r1)


def spline_queries(spline, rng, n=12, offset=0.6):
    """Points off the spline whose closest point is well inside a piece (not an end)."""
    pieces = spline.kernel()[1]
    out = []
    while len(out) < n:
        k = int(rng.integers(len(pieces)))
        u = float(rng.uniform(0.1, 0.9))
        if not spline.closed and (k, u) == (0, 0.0):
            continue
        r = spline_position(spline, k, u)[0]
        r1 = spline_position(spline, k, u + 1e-6)[0] - spline_position(spline, k, u - 1e-6)[0]
        nrm = np.array([-r1[1], r1[0]]) / np.hypot(*r1)
        out.append(r + rng.uniform(-offset, offset) * nrm)
    return out


@pytest.mark.parametrize("closed", [False, True])
def test_spline_closest_point_is_the_brute_force_closest(closed, rng):
    spline = Spline(points=CLOSED_POINTS if closed else SPLINE_POINTS, closed=closed)
    worst = 0.0
    for p in spline_queries(spline, rng):
        k, u, dist = brute_force_closest(spline, p)
        e, gamma, kappa, dkappa = frame(spline, p)
        # the kernel's point is at least as close as the search, and the search is
        # converged to far below 1e-9 m, so the two distances agree to 1e-9 m
        worst = max(worst, abs(abs(e) - dist))
        assert abs(e) == pytest.approx(dist, abs=1e-9)
        assert abs(spline.cross_track_error(p)) == pytest.approx(dist, abs=1e-9)
        # e, gamma, kappa, kappa' against differences of r(u) at the brute-force point
        r1, g_fd, k_fd, dk_fd = fd_geometry(spline, k, u)
        q = spline_position(spline, k, u)[0]
        t = r1 / np.hypot(*r1)
        assert e == pytest.approx(t[0] * (p - q)[1] - t[1] * (p - q)[0], abs=1e-8)
        assert angle_diff(gamma, g_fd) == pytest.approx(0.0, abs=1e-7)
        assert kappa == pytest.approx(k_fd, rel=1e-5, abs=1e-6)
        assert dkappa == pytest.approx(dk_fd, rel=1e-4, abs=1e-5)
    assert worst < 1e-9


@pytest.mark.parametrize("closed", [False, True])
def test_spline_closest_point_just_past_a_knot(closed, rng):
    """Points whose closest point lies just after or before a knot between two pieces (and
    across the seam of a closed spline): the sampled knot is then the best sample and
    Newton must carry on into the neighbouring piece. (It used to stop at the knot: 3.6e-4
    m too far at p = (1.33, 1.26) and theta_ref' 3% off.)"""
    spline = Spline(points=CLOSED_POINTS if closed else SPLINE_POINTS, closed=closed)
    n_pieces = len(spline.kernel()[1])
    knots = range(n_pieces) if closed else range(1, n_pieces)
    for k in knots:
        for u in (0.004, 0.04):
            for side in (k, k - 1):  # just after knot k, just before it
                piece = side % n_pieces
                at = u if side == k else 1.0 - u
                r = spline_position(spline, piece, at)[0]
                r1 = (
                    spline_position(spline, piece, at + 1e-6)[0]
                    - spline_position(spline, piece, at - 1e-6)[0]
                )
                nrm = np.array([-r1[1], r1[0]]) / np.hypot(*r1)
                for off in (-0.5, 0.3):
                    p = r + off * nrm
                    _, _, dist = brute_force_closest(spline, p)
                    assert abs(frame(spline, p)[0]) == pytest.approx(dist, abs=1e-9)


def test_spline_finds_the_global_minimum_between_two_local_ones():
    """A point near the centre of a closed spline has a local minimum on each side; the
    kernel must return the nearer one (sampling before Newton)."""
    spline = Spline(points=CLOSED_POINTS, closed=True)
    for p in ([0.05, 0.1], [-0.2, -0.05], [0.3, 0.0]):
        _, _, dist = brute_force_closest(spline, np.array(p))
        assert abs(frame(spline, p)[0]) == pytest.approx(dist, abs=1e-9)


def test_spline_passes_through_its_points_and_draws_on_itself():
    spline = Spline(points=SPLINE_POINTS)
    for p in SPLINE_POINTS:
        assert abs(spline.cross_track_error(p)) < 1e-12
    for q in spline.draw_points(50):
        assert abs(spline.cross_track_error(q)) < 1e-9
    # along-track at the last point is the curve's length (quadrature vs a dense polyline)
    dense = np.vstack([spline_position(spline, k, np.linspace(0, 1, 20001)) for k in range(3)])
    length = np.hypot(*np.diff(dense, axis=0).T).sum()
    assert spline.along_track(SPLINE_POINTS[-1]) == pytest.approx(length, rel=1e-7)


# --------------------------------------------------------------- frame derivatives in p
def derivative_cases():
    return [
        ("line", Line(point=(1.0, -2.0), direction=(1.0, 2.0)), (0.7, 0.4), 0),
        ("circle", Circle(center=(0.5, 0.5), radius=2.0), (1.9, 1.6), 0),
        (
            "circle-cw-outside",
            Circle(center=(0.0, 0.0), radius=1.5, clockwise=True),
            (-2.1, 0.4),
            0,
        ),
        ("waypoints", Waypoints(points=WAYPOINTS), (3.0, 2.0), 1),
        ("spline", Spline(points=SPLINE_POINTS), (4.0, 1.3), 0),
        ("spline-inside", Spline(points=SPLINE_POINTS), (7.5, 0.0), 0),
        ("spline-closed", Spline(points=CLOSED_POINTS, closed=True), (1.2, 1.4), 0),
    ]


@pytest.mark.parametrize("name,path,p,segment", derivative_cases(), ids=lambda v: str(v)[:20])
def test_frame_derivatives_match_central_differences_in_p(name, path, p, segment):
    p = np.asarray(p, float)
    e, gamma, kappa, dkappa = frame(path, p, segment)
    out = np.asarray(frame_derivatives(e, gamma, kappa, dkappa))
    grad_e, grad_g = out[0:2], out[2:4]
    hess_e = np.array([[out[4], out[5]], [out[5], out[6]]])
    hess_g = np.array([[out[7], out[8]], [out[8], out[9]]])
    h = 1e-5
    fd = {"e": np.zeros(2), "g": np.zeros(2), "k": np.zeros(2)}
    fd_hess = {"e": np.zeros((2, 2)), "g": np.zeros((2, 2))}
    for i in range(2):
        dp = np.zeros(2)
        dp[i] = h
        fp, fm = frame(path, p + dp, segment), frame(path, p - dp, segment)
        fd["e"][i] = (fp[0] - fm[0]) / (2 * h)
        fd["g"][i] = angle_diff(fp[1], fm[1]) / (2 * h)
        fd["k"][i] = (fp[2] - fm[2]) / (2 * h)
        # Hessians: central differences of the closed-form gradients
        op = np.asarray(frame_derivatives(*fp))
        om = np.asarray(frame_derivatives(*fm))
        fd_hess["e"][:, i] = (op[0:2] - om[0:2]) / (2 * h)
        fd_hess["g"][:, i] = (op[2:4] - om[2:4]) / (2 * h)
    np.testing.assert_allclose(grad_e, fd["e"], atol=1e-9)
    np.testing.assert_allclose(grad_g, fd["g"], atol=1e-8)
    np.testing.assert_allclose(hess_e, fd_hess["e"], atol=1e-8)
    np.testing.assert_allclose(hess_g, fd_hess["g"], atol=2e-7)
    # kappa' through grad kappa = kappa' t / w (zero for line, circle and segments)
    t = np.array([math.cos(gamma), math.sin(gamma)])
    np.testing.assert_allclose(fd["k"], dkappa * t / (1 - kappa * e), atol=2e-7)
    # second differences of e itself (not of the gradient formula)
    H = 1e-4
    for i in range(2):
        for j in range(2):
            di, dj = np.eye(2)[i] * H, np.eye(2)[j] * H
            val = (
                frame(path, p + di + dj, segment)[0]
                - frame(path, p + di - dj, segment)[0]
                - frame(path, p - di + dj, segment)[0]
                + frame(path, p - di - dj, segment)[0]
            ) / (4 * H * H)
            assert hess_e[i, j] == pytest.approx(val, abs=1e-6)
    if name.startswith("spline"):
        assert abs(dkappa) > 1e-3  # the spline case really exercises kappa'


# ------------------------------------------------------- LOS / ILOS derivatives in time
P0 = np.array([0.5, 0.8])
V = np.array([0.3, 0.1])
A = np.array([0.4, 0.3])
W = np.array([1.3, 0.9])


def cm(t):
    """A smooth synthetic CM trajectory p(t) = p0 + v t + a sin(w t), with p', p''."""
    return P0 + V * t + A * np.sin(W * t), V + A * W * np.cos(W * t), -A * W**2 * np.sin(W * t)


def los_cases():
    return [
        ("line", Line(point=(1.0, -2.0), direction=(1.0, 2.0)), 0),
        ("circle", Circle(center=(0.0, 3.5), radius=2.5), 0),
        ("circle-cw", Circle(center=(1.0, -1.0), radius=3.0, clockwise=True), 0),
        ("waypoints", Waypoints(points=WAYPOINTS), 2),
        ("spline", Spline(points=((-1.0, 0.0), (1.5, 1.8), (4.0, 0.5), (6.0, 2.0))), 0),
    ]


@pytest.mark.parametrize("sigma", [0.0, 0.7])
@pytest.mark.parametrize("name,path,segment", los_cases(), ids=lambda v: str(v)[:12])
def test_los_reference_derivatives_match_differences_in_time(name, path, segment, sigma):
    """theta_ref(t) = los_reference(p(t), y_int(t)): with y_int integrated alongside
    (DOP853, rtol 1e-13) from the law y_int' = Delta e/((e + sigma y_int)^2 + Delta^2),
    theta_ref' and theta_ref'' = dd0 + g . p'' equal central differences in t."""
    params, points = path.kernel()
    delta = 1.2

    def e_of(t):
        p, _, _ = cm(t)
        return path_frame(params, points, p[0], p[1], float(segment))[0]

    def rhs(t, y):
        e = e_of(t)
        return [delta * e / ((e + sigma * y[0]) ** 2 + delta**2)]

    sol = solve_ivp(rhs, (0.0, 3.0), [0.3], method="DOP853", rtol=1e-13, atol=1e-14,
                    dense_output=True)  # fmt: skip

    def ref(t):
        p, dp, ddp = cm(t)
        y = float(sol.sol(t)[0]) if sigma else 0.0
        th, dth, dd0, gx, gy, ydot, e = los_reference(params, points, p, dp, y, float(segment),
                                                      delta, sigma)  # fmt: skip
        return th, dth, dd0 + gx * ddp[0] + gy * ddp[1], ydot, e, y

    h = 1e-4
    for t in (0.7, 1.6, 2.5):
        th, dth, ddth, ydot, e, y = ref(t)
        thp, dthp, _, _, _, yp = ref(t + h)
        thm, dthm, _, _, _, ym = ref(t - h)
        assert dth == pytest.approx(angle_diff(thp, thm) / (2 * h), rel=1e-6, abs=1e-8)
        assert ddth == pytest.approx((dthp - dthm) / (2 * h), rel=1e-6, abs=1e-7)
        # theta_ref itself and y_int' against their closed forms
        gamma = path_frame(params, points, *cm(t)[0], float(segment))[1]
        assert angle_diff(th, gamma - math.atan((e + sigma * y) / delta)) == pytest.approx(
            0, abs=1e-14
        )
        assert ydot == pytest.approx(delta * e / ((e + sigma * y) ** 2 + delta**2), rel=1e-14)
        if sigma:
            assert ydot == pytest.approx((yp - ym) / (2 * h), rel=1e-7, abs=1e-9)
        assert e == pytest.approx(e_of(t), abs=1e-15)


def test_guidance_classes_call_the_same_kernel():
    path = Circle(center=(0.0, 3.5), radius=2.5)
    p, dp, ddp = cm(1.1)
    for g, sigma, y in ((LOSGuidance(1.2, path=path), 0.0, 0.0),
                        (IntegralLOS(1.2, integral_gain=0.7, path=path), 0.7, 0.4)):  # fmt: skip
        th, dth, ddth = g.reference(p, dp, ddp, y_int=y)
        k = los_reference(*path.kernel(), p, dp, y, 0.0, 1.2, sigma)
        assert (th, dth) == (k[0], k[1])
        assert ddth == pytest.approx(k[2] + k[3] * ddp[0] + k[4] * ddp[1], rel=1e-15)
    assert LOSGuidance(2.0).state_names == () and IntegralLOS(2.0).state_names == ("y_int",)


# ------------------------------------------------------------------ way-point switching
def test_waypoint_switch_inside_and_outside_the_acceptance_circle():
    pts = np.asarray(WAYPOINTS)
    R = 0.5
    for loop in (False, True):
        for k in range(len(pts) - 1):
            end = pts[k + 1]
            for angle in np.linspace(0, 2 * math.pi, 7):
                u = np.array([math.cos(angle), math.sin(angle)])
                inside = end + (R - 1e-9) * u
                outside = end + (R + 1e-9) * u
                assert waypoint_switch(pts, outside, float(k), R, loop) == k
                new = waypoint_switch(pts, inside, float(k), R, loop)
                if k < len(pts) - 2:
                    assert new == k + 1
                else:  # the last way-point: back to the first segment, or keep the last
                    assert new == (0 if loop else k)
            # exactly on the circle counts as inside (|p - w| <= R)
            on = end + np.array([R, 0.0])
            assert waypoint_switch(pts, on, float(k), R, loop) != k or (
                k == len(pts) - 2 and not loop
            )
    # only the active segment's end matters: inside another way-point's circle, nothing
    assert waypoint_switch(pts, pts[2], 0.0, R, False) == 0


def test_controller_jump_switches_the_segment_state():
    from snake_control import PathFollowingController

    snake = snake_pin.load("paper")
    wp = Waypoints(points=WAYPOINTS, accept_radius=0.5, loop=True)
    ctrl = PathFollowingController(snake, guidance=IntegralLOS(1.0, integral_gain=0.1, path=wp))
    assert ctrl.state_names == ("phi_o", "phi_o_dot", "y_int", "segment")
    z = np.array([0.1, 0.2, 0.3, 0.0])
    xdot = np.zeros(snake.layout.size)
    far = snake.straight_state(p=(0.0, 0.0))
    assert ctrl.jump(0.0, far, xdot, z) is None
    near = snake.straight_state(p=(4.0, 0.45))
    np.testing.assert_array_equal(ctrl.jump(0.0, near, xdot, z), [0.1, 0.2, 0.3, 1.0])
    z_last = np.array([0.1, 0.2, 0.3, 2.0])
    at_end = snake.straight_state(p=(-1.0, 5.3))
    np.testing.assert_array_equal(ctrl.jump(0.0, at_end, xdot, z_last), [0.1, 0.2, 0.3, 0.0])
    assert (
        PathFollowingController(snake, guidance=LOSGuidance(1.0)).jump(0.0, near, xdot, z) is None
    )


# ---------------------------------------------------------------------------- parsing
def test_parse_path_forms():
    assert parse_path("line:0,0,1,0") == Line()
    line = parse_path(" LINE:1,2,0,3 ")
    assert line.point == (1.0, 2.0) and line.direction == (0.0, 1.0)
    assert parse_path("circle:0,0,2") == Circle(center=(0, 0), radius=2.0)
    assert parse_path("circle:1,-1,0.5,cw") == Circle(center=(1, -1), radius=0.5, clockwise=True)
    wp = parse_path("waypoints:0,0;5,2;10,0")
    assert wp == Waypoints(points=((0, 0), (5, 2), (10, 0)))
    assert parse_path("spline:0,0;4,1;8,0") == Spline(points=((0, 0), (4, 1), (8, 0)))
    closed = parse_path("spline-closed:2,0;0,1.5;-2,0;0,-1.5")
    assert closed.closed and closed == Spline(points=CLOSED_POINTS, closed=True)
    for path in (line, wp, closed, Circle(radius=3.0, clockwise=True)):
        assert path_from_dict(path.describe()) == path


@pytest.mark.parametrize(
    "build,match",
    [
        (lambda: Waypoints(points=[(0.0, 0.0)]), "at least 2"),
        (lambda: Waypoints(points=[]), "points"),
        (lambda: Waypoints(points=[(0, 0), (1, 1), (1, 1)]), "same point"),
        (lambda: Spline(points=[(0, 0), (1, 1)]), "at least 3"),
        (lambda: Spline(points=[(0, 0), (0, 0), (1, 1)]), "same point"),
        (lambda: Spline(points=[(0, 0), (1, 0), (1, 1), (0, 0)], closed=True), None),
        (lambda: Circle(radius=0.0), "radius"),
        (lambda: Circle(radius=-1.0), "radius"),
        (lambda: Circle(radius=math.nan), "radius"),
        (lambda: Circle(center=(math.nan, 0.0)), "finite"),
        (lambda: Line(point=(0.0, math.nan)), "finite"),
        (lambda: Line(direction=(0.0, 0.0)), "nonzero"),
        (lambda: Waypoints(points=[(0, 0), (math.nan, 1)]), "non-finite"),
        (lambda: Waypoints(points=[(0, 0), (1, 1)], accept_radius=0.0), "accept_radius"),
        (lambda: parse_path("circle:0,0,-2"), "radius"),
        (lambda: parse_path("waypoints:0,0"), "at least 2"),
        (lambda: parse_path("waypoints:0,0;nan,1"), "non-finite"),
        (lambda: parse_path("ellipse:0,0,1,2"), "unknown path kind"),
        (lambda: parse_path("0,0,1,0"), "KIND:VALUES"),
        (lambda: parse_path("line:0,0,1"), "4 numbers"),
        (lambda: parse_path("line:a,b,c,d"), "not a list of numbers"),
        (lambda: path_from_dict({"type": "Ellipse"}), "type among"),
        (lambda: path_from_dict({"type": "Circle", "diameter": 2}), "bad parameters"),
    ],
)
def test_bad_paths_are_path_errors(build, match):
    if match is None:  # a closed spline given its closing point: accepted, not repeated
        assert build().closed
        return
    with pytest.raises(snake_control.errors.PathError, match=match):
        build()


@pytest.mark.parametrize(
    "build,match",
    [
        (lambda: LOSGuidance(look_ahead=0.0), "look_ahead"),
        (lambda: LOSGuidance(look_ahead=-1.0), "look_ahead"),
        (lambda: LOSGuidance(look_ahead=math.nan), "look_ahead"),
        (lambda: IntegralLOS(look_ahead=0.0), "look_ahead"),
        (lambda: IntegralLOS(look_ahead=1.0, integral_gain=-0.1), "integral_gain"),
        (lambda: IntegralLOS(look_ahead=1.0, integral_gain=math.nan), "integral_gain"),
        (lambda: LOSGuidance(look_ahead=1.0, path="circle:0,0,2"), "Path"),
        (lambda: LOSGuidance(look_ahead=1.0, direction=(0.0, 0.0)), "nonzero"),
        (lambda: LOSGuidance(look_ahead=1.0, point=(math.nan, 0.0)), "finite"),
    ],
)
def test_bad_guidance_is_a_guidance_error(build, match):
    with pytest.raises(snake_control.errors.GuidanceError, match=match):
        build()


def test_along_track_of_many_points_is_the_projection_on_a_line_and_the_pointwise_value_elsewhere():
    rng = np.random.default_rng(7)
    pts = rng.uniform(-5.0, 5.0, (50, 2))  # [m]
    line = Line(point=(1.0, -2.0), direction=(3.0, 4.0))
    expected = (pts - np.array([1.0, -2.0])) @ np.array([0.6, 0.8])  # unit direction
    np.testing.assert_allclose(line.along_track_of(pts), expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose([line.along_track(p) for p in pts], expected, rtol=0, atol=1e-12)
    circle = Circle(center=(0.5, 0.0), radius=2.0)
    angles = np.mod(np.arctan2(pts[:, 1], pts[:, 0] - 0.5), 2 * np.pi)
    np.testing.assert_allclose(circle.along_track_of(pts), 2.0 * angles, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "spec",
    [
        "line:1,2,0.3,-1",
        "circle:0,0,3",
        "circle:1,1,2,cw",
        "waypoints:0,0;4,0;4,4",
        "spline:0,0;2,1;4,0;6,2",
    ],  # fmt: skip
)
def test_cross_track_of_many_points_is_each_points_cross_track_error(spec):
    path = parse_path(spec)
    points = np.random.default_rng(1).uniform(-5.0, 5.0, (50, 2))  # [m]
    expected = [path.cross_track_error(p) for p in points]
    np.testing.assert_allclose(path.cross_track_of(points), expected, rtol=0, atol=1e-12)


def test_cross_track_of_a_line_is_the_signed_distance_to_the_left():
    path = parse_path("line:1,2,3,4")  # direction (0.6, 0.8)
    points = np.array([[1.0, 2.0], [1.0 - 0.8, 2.0 + 0.6], [4.0 + 1.6, 6.0 - 1.2]])  # [m]
    np.testing.assert_allclose(path.cross_track_of(points), [0.0, 1.0, -2.0], atol=1e-12)
    for bad in ([[0.0, np.nan]], [1.0, 2.0], "points"):
        with pytest.raises(snake_control.errors.PathError, match="points must be"):
            path.cross_track_of(bad)
