"""Compiled path geometry and guidance: one closest-point frame for every path.

A path is given to the kernels as ``path_params`` (kind first) and ``path_points`` (a
2-D array, its rows by kind). For the CM position p, :func:`path_frame` finds the
closest point on the path and returns its local frame: the signed cross-track error e
[m] (positive to the LEFT of the direction of travel), the tangent angle gamma [rad],
the curvature kappa [1/m] (positive turning left) and its arc-length derivative
kappa' [1/m^2]. Everything the guidance needs follows in closed form
(:func:`frame_derivatives`): at the closest point, with t, n the tangent and the left
normal and w = 1 - kappa e,

    grad e = n,            grad s = t / w,           grad gamma = kappa t / w,
    hess e = -kappa t t^T / w,
    hess s = kappa (n t^T + t n^T) / w^2 + kappa' e t t^T / w^3,
    hess gamma = kappa' t t^T / w^2 + kappa hess s.

Kinds: LINE (a point and a direction), CIRCLE (centre, radius, direction of travel),
POLYLINE (way-points; the active segment is a controller state, switched by
:func:`waypoint_switch`) and SPLINE (a C2 cubic through points, closest point by
sampling and Newton's method).
"""

from __future__ import annotations

import math

import numpy as np

from snake_pin.compile import compiled

__all__ = [
    "CIRCLE",
    "LINE",
    "POLYLINE",
    "SPLINE",
    "cross_track_errors",
    "frame_derivatives",
    "los_reference",
    "path_frame",
    "waypoint_switch",
]

LINE = 0  # path_params [LINE, o_x, o_y, d_x, d_y]   (d unit)
CIRCLE = 1  # [CIRCLE, c_x, c_y, R, s]                (s = +1 counter-clockwise, -1 clockwise)
POLYLINE = 2  # [POLYLINE, R_accept, loop]; path_points: way-points (M, 2)
SPLINE = 3  # [SPLINE, samples per piece]; path_points: (K, 8) cubic pieces, see below
# A SPLINE piece k is x(u) = sum_j X[k, j] u^j, y(u) = sum_j Y[k, j] u^j for u in [0, 1]:
# path_points[k] = [X0, X1, X2, X3, Y0, Y1, Y2, Y3].


@compiled
def _line_frame(px, py, ox, oy, dx, dy):
    e = -dy * (px - ox) + dx * (py - oy)
    return e, math.atan2(dy, dx), 0.0, 0.0


@compiled
def _cubic(c, u):
    """Value and first three derivatives of c0 + c1 u + c2 u^2 + c3 u^3."""
    return (
        c[0] + u * (c[1] + u * (c[2] + u * c[3])),
        c[1] + u * (2.0 * c[2] + 3.0 * u * c[3]),
        2.0 * c[2] + 6.0 * u * c[3],
        6.0 * c[3],
    )


@compiled
def _spline_newton(pieces, k, u, px, py):
    """Newton on g(u) = r'(u) . (r(u) - p) = 0 within piece k, clamped to [0, 1]; returns
    (u, g(u)) (g < 0 at u = 1 or g > 0 at u = 0: the distance still falls past the end)."""
    for _ in range(30):
        x, x1, x2, _x3 = _cubic(pieces[k, :4], u)
        y, y1, y2, _y3 = _cubic(pieces[k, 4:], u)
        g = x1 * (x - px) + y1 * (y - py)
        dg = x1 * x1 + y1 * y1 + x2 * (x - px) + y2 * (y - py)
        if not (dg > 0.0):
            break
        step = g / dg
        u_new = min(1.0, max(0.0, u - step))
        if abs(u_new - u) < 1e-15:
            u = u_new
            break
        u = u_new
    x, x1 = _cubic(pieces[k, :4], u)[:2]
    y, y1 = _cubic(pieces[k, 4:], u)[:2]
    return u, x1 * (x - px) + y1 * (y - py)


@compiled
def _spline_closest(pieces, samples, px, py):
    """(piece, u) of the point of the spline closest to p: sampling, then Newton on u.

    Newton continues into the neighbouring piece when it stops at a piece's end with the
    distance still falling (the closest point just past a knot); a closed spline (its last
    piece ends where the first starts) wraps around.
    """
    n_pieces = pieces.shape[0]
    best_k, best_u, best_d = 0, 0.0, math.inf
    for k in range(n_pieces):
        for j in range(samples + 1):
            u = j / samples
            x = _cubic(pieces[k, :4], u)[0]
            y = _cubic(pieces[k, 4:], u)[0]
            d = (x - px) ** 2 + (y - py) ** 2
            if d < best_d:
                best_k, best_u, best_d = k, u, d
    x_end = _cubic(pieces[n_pieces - 1, :4], 1.0)[0]
    y_end = _cubic(pieces[n_pieces - 1, 4:], 1.0)[0]
    scale = 1.0 + abs(pieces[0, 0]) + abs(pieces[0, 4])
    closed = math.hypot(x_end - pieces[0, 0], y_end - pieces[0, 4]) <= 1e-9 * scale
    k, u = best_k, best_u
    for _ in range(n_pieces + 1):
        u, g = _spline_newton(pieces, k, u, px, py)
        if u >= 1.0 and g < 0.0 and (k < n_pieces - 1 or closed):
            k, u = (k + 1) % n_pieces, 0.0
        elif u <= 0.0 and g > 0.0 and (k > 0 or closed):
            k, u = (k - 1) % n_pieces, 1.0
        else:
            break
    return k, u


@compiled
def _spline_frame(pieces, samples, px, py):
    k, u = _spline_closest(pieces, samples, px, py)
    x, x1, x2, x3 = _cubic(pieces[k, :4], u)
    y, y1, y2, y3 = _cubic(pieces[k, 4:], u)
    speed2 = x1 * x1 + y1 * y1
    speed = math.sqrt(speed2)
    gamma = math.atan2(y1, x1)
    e = (-y1 * (px - x) + x1 * (py - y)) / speed
    cross = x1 * y2 - y1 * x2
    kappa = cross / (speed2 * speed)
    dcross = x1 * y3 - y1 * x3  # d/du of the cross product
    dkappa_du = (dcross * speed2 - 3.0 * cross * (x1 * x2 + y1 * y2)) / (speed2 * speed2 * speed)
    return e, gamma, kappa, dkappa_du / speed


@compiled
def path_frame(path_params, path_points, px, py, segment):
    """(e [m], gamma [rad], kappa [1/m], kappa' [1/m^2]) at the point closest to p.

    ``segment`` is the active segment of a POLYLINE (ignored by the other kinds).
    """
    kind = int(path_params[0])
    if kind == LINE:
        return _line_frame(px, py, path_params[1], path_params[2], path_params[3],
                           path_params[4])  # fmt: skip
    if kind == CIRCLE:
        cx, cy, radius, s = path_params[1], path_params[2], path_params[3], path_params[4]
        dx, dy = px - cx, py - cy
        r = math.hypot(dx, dy)
        if r == 0.0:  # the centre: every point of the circle is closest
            return math.nan, math.nan, s / radius, 0.0
        phi = math.atan2(dy, dx)
        return s * (radius - r), phi + s * 0.5 * math.pi, s / radius, 0.0
    if kind == POLYLINE:
        k = min(max(int(segment), 0), path_points.shape[0] - 2)
        ax, ay = path_points[k, 0], path_points[k, 1]
        bx, by = path_points[k + 1, 0], path_points[k + 1, 1]
        length = math.hypot(bx - ax, by - ay)
        return _line_frame(px, py, ax, ay, (bx - ax) / length, (by - ay) / length)
    return _spline_frame(path_points, int(path_params[1]), px, py)


@compiled
def cross_track_errors(path_params, path_points, points):
    """:func:`path_frame`'s e [m] at each row of ``points`` (T, 2) [m], WORLD: (T,) [m]
    (segment 0: for a polyline, the first segment's line)."""
    e = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        e[i] = path_frame(path_params, path_points, points[i, 0], points[i, 1], 0.0)[0]
    return e


@compiled
def frame_derivatives(e, gamma, kappa, dkappa):
    """Gradients and Hessians w.r.t. p of e and gamma (closest-point formulas above).

    Returns:
        (grad_e (2,), grad_gamma (2,), hess_e (2, 2), hess_gamma (2, 2)) flattened to 14
        floats: grad_e_x, grad_e_y, grad_gamma_x, grad_gamma_y, hess_e_xx, _xy, _yy,
        hess_gamma_xx, _xy, _yy.
    """
    tx, ty = math.cos(gamma), math.sin(gamma)
    nx, ny = -ty, tx
    w = 1.0 - kappa * e
    if not (w > 1e-12):  # p at (or beyond) the centre of curvature: no unique closest point
        w = math.nan
    w2, w3 = w * w, w * w * w
    # hess s = kappa (n t^T + t n^T) / w^2 + kappa' e t t^T / w^3
    s_xx = kappa * 2.0 * nx * tx / w2 + dkappa * e * tx * tx / w3
    s_xy = kappa * (nx * ty + tx * ny) / w2 + dkappa * e * tx * ty / w3
    s_yy = kappa * 2.0 * ny * ty / w2 + dkappa * e * ty * ty / w3
    return (
        nx,
        ny,
        kappa * tx / w,
        kappa * ty / w,
        -kappa * tx * tx / w,
        -kappa * tx * ty / w,
        -kappa * ty * ty / w,
        dkappa * tx * tx / w2 + kappa * s_xx,
        dkappa * tx * ty / w2 + kappa * s_xy,
        dkappa * ty * ty / w2 + kappa * s_yy,
    )


@compiled
def los_reference(path_params, path_points, p, p_dot, y_int, segment, look_ahead, sigma):
    """(Integral) line-of-sight guidance on any path, in the closest-point frame.

    theta_ref = gamma - atan((e + sigma y_int) / Delta) (sigma = 0: plain LOS (26));
    y_int' = Delta e / ((e + sigma y_int)^2 + Delta^2) (Kelasidi et al., ILOS).

    Returns:
        theta_ref [rad], theta_ref' [rad/s], dd0 [rad/s^2], g_x, g_y [rad/m] with
        theta_ref'' = dd0 + g . p_ddot, y_int' [-] (y_int is in [s], sigma in [m/s]),
        and e [m].
    """
    e, gamma, kappa, dkappa = path_frame(path_params, path_points, p[0], p[1], segment)
    gex, gey, ggx, ggy, hexx, hexy, heyy, hgxx, hgxy, hgyy = frame_derivatives(
        e, gamma, kappa, dkappa
    )
    vx, vy = p_dot[0], p_dot[1]
    e_dot = gex * vx + gey * vy
    gamma_dot = ggx * vx + ggy * vy
    pHe = hexx * vx * vx + 2.0 * hexy * vx * vy + heyy * vy * vy
    pHg = hgxx * vx * vx + 2.0 * hgxy * vx * vy + hgyy * vy * vy
    es = e + sigma * y_int
    D = es * es + look_ahead * look_ahead
    y_dot = look_ahead * e / D
    es_dot = e_dot + sigma * y_dot
    # y_int'' = Delta e'/D - Delta e 2 es es'/D^2, with e'' entering only through es''
    y_ddot = look_ahead * e_dot / D - look_ahead * e * 2.0 * es * es_dot / (D * D)
    if not (D > 0.0):
        D = math.nan
    u = es / look_ahead
    u_dot = es_dot / look_ahead
    wu = 1.0 + u * u
    theta = gamma - math.atan(u)
    theta_dot = gamma_dot - u_dot / wu
    # theta'' = gamma'' - u''/wu + 2 u u'^2 / wu^2 with gamma'' = pHg + gg . p_ddot and
    # u'' = (pHe + ge . p_ddot + sigma y_int'') / Delta
    dd0 = pHg - (pHe + sigma * y_ddot) / (look_ahead * wu) + 2.0 * u * u_dot * u_dot / (wu * wu)
    gx = ggx - gex / (look_ahead * wu)
    gy = ggy - gey / (look_ahead * wu)
    return theta, theta_dot, dd0, gx, gy, y_dot, e


@compiled
def waypoint_switch(path_points, p, segment, accept_radius, loop):
    """The active segment after way-point switching: the next segment once the CM is within
    ``accept_radius`` [m] of the current segment's end; at the last way-point, back to the
    first segment if ``loop``, else the last segment is kept (followed past its end)."""
    k = int(segment)
    last = path_points.shape[0] - 2
    end = path_points[k + 1]
    if math.hypot(p[0] - end[0], p[1] - end[1]) <= accept_radius:
        if k < last:
            return k + 1
        if loop:
            return 0
    return k
