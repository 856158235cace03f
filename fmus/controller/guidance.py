"""Guidance: the desired flight direction and its rate, as course and path-angle rate commands.

Traction (after Rapp et al. 2019): on the sphere of the current radius the
aircraft follows the lemniscate of :mod:`.path`. The closest point q_C gives
the angular cross-track error delta; the path tangent is transported from q_C
to the aircraft; the commanded heading in the tangential plane tau is that
tangent's heading plus the intercept angle atan(-e / delta_0), e the signed
error (positive right of the path). The desired velocity is that heading in
the tangential plane plus the radial velocity of the reel-out, so the
commanded path keeps the aircraft on the sphere that the winch moves (a slack
tether is taken up again). While the winch reels in, the radial velocity
wanted is zero: an aircraft that followed the winch inwards would never let
the tether take up tension (the transition, where the reel-in is to keep
tension and airspeed, lost both that way). The feed-forward rate of the
flight direction is the path's own 3-D curvature times the speed, d u / dt =
v kappa, which includes the sphere's curvature (the turn that keeps a path on
the sphere).

Retraction: a straight line between two points (the trigger point and the
re-entry waypoint); the desired direction points at a look-ahead point on the
line, no feed-forward.

Both end in the same law, converted to course chi_k and path angle gamma_k
of the inertial velocity in O: nu_chi = chi_dot_ff + K_chi wrap(chi* - chi),
nu_gamma = gamma_dot_ff + K_gamma (gamma* - gamma).
"""

from __future__ import annotations

import math

from numba import njit

from .numerics import Mat, Vec, add, cross, divide, dot, norm, scale, sub, unit


@njit(cache=True)
def rotation_wo(direction: float) -> Mat:
    """M_WO: from O (north-east-down) to W (x downwind, z up) for a wind towards ``direction``."""
    c, s = math.cos(direction), math.sin(direction)
    return ((c, s, 0.0), (s, -c, 0.0), (0.0, 0.0, -1.0))


@njit(cache=True)
def course_and_path_angle(u_o: Vec) -> tuple[float, float]:
    """Course chi and path angle gamma (climb positive) of a direction in O."""
    return math.atan2(u_o[1], u_o[0]), -math.asin(min(max(u_o[2] / norm(u_o), -1.0), 1.0))


@njit(cache=True)
def angle_rates(u_o: Vec, du_o: Vec) -> tuple[float, float]:
    """(chi_dot, gamma_dot) of a unit direction u in O moving at du/dt.

    From u = (cos g cos c, cos g sin c, -sin g): gamma_dot = -du_z / cos g and
    chi_dot = (-sin c du_x + cos c du_y) / cos g.
    """
    chi, gamma = course_and_path_angle(u_o)
    cg = max(math.cos(gamma), 1e-3)
    return ((-math.sin(chi) * du_o[0] + math.cos(chi) * du_o[1]) / cg, -du_o[2] / cg)


@njit(cache=True)
def wrap(angle: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def rodrigues(v: Vec, axis: Vec, angle: float) -> Vec:
    """v rotated by ``angle`` about the unit ``axis``."""
    c, s = math.cos(angle), math.sin(angle)
    return add(add(scale(c, v), scale(s, cross(axis, v))), scale(dot(axis, v) * (1.0 - c), axis))


@njit(cache=True)
def traction_direction(p_w: Vec, v_w: Vec, v_radial: float, q: Vec, t: Vec, t2: Vec,
                       lookahead: float, direction: float) -> tuple[Vec, Vec, float]:
    """Desired flight direction u*, its feed-forward rate du/dt (both W) and the error e_p (m).

    ``q``, ``t``, ``t2`` are the closest path point (:func:`.path.closest_s`) on
    the unit sphere, the tangent and its derivative there (:func:`.path.path_w`),
    ``lookahead`` delta_0 as an angle, ``direction`` +1 to fly towards growing
    s, -1 towards falling s, ``v_radial`` the reel speed (the sphere moves
    with the tether; reeling in, negative, asks for no radial speed). e_p is
    the signed great-circle distance to the path, positive right of it.
    """
    r = norm(p_w)
    p_hat = divide(p_w, r)
    t_hat = unit(scale(direction, t))
    right = cross(scale(-1.0, q), t_hat)  # y_C: right of the direction of travel
    delta = math.acos(min(max(dot(p_hat, q), -1.0), 1.0))
    error = math.copysign(delta, dot(p_hat, right))
    # transport the tangent from q_C to the aircraft (rotation taking q into p_hat)
    axis = cross(q, p_hat)
    axis_norm = norm(axis)
    tangent = rodrigues(t_hat, divide(axis, axis_norm), delta) if axis_norm > 1e-12 else t_hat
    # tangential plane at the aircraft: x_tau to the zenith, y_tau = z_tau x x_tau
    x_tau = unit(sub((0.0, 0.0, 1.0), scale(p_hat[2], p_hat)))
    y_tau = cross(scale(-1.0, p_hat), x_tau)
    heading = math.atan2(dot(tangent, y_tau), dot(tangent, x_tau)) + math.atan2(-error, lookahead)
    v_measured = dot(v_w, p_hat)
    v_tangential = math.sqrt(max(dot(v_w, v_w) - v_measured * v_measured, 1.0))
    along = add(scale(math.cos(heading), x_tau), scale(math.sin(heading), y_tau))
    u = unit(add(scale(v_tangential, along), scale(max(v_radial, 0.0), p_hat)))
    # 3-D curvature of the path r q(s): (t' - (t' . t_hat) t_hat) / (r |t|^2)
    kappa = divide(sub(t2, scale(dot(t2, t_hat), t_hat)), r * dot(t, t))
    return u, scale(v_tangential, kappa), error * r


@njit(cache=True)
def line_direction(p_o: Vec, start_o: Vec, end_o: Vec, lookahead: float
                   ) -> tuple[Vec, float, float]:
    """Direction to a look-ahead point on the line start -> end (O), cross-track error, progress.

    Returns u*, the distance from the line (m) and the fraction of the line
    covered (1 at ``end_o``).
    """
    d = sub(end_o, start_o)
    length = norm(d)
    d_hat = divide(d, length)
    relative = sub(p_o, start_o)
    along = dot(relative, d_hat)
    offset = sub(relative, scale(along, d_hat))
    return unit(sub(scale(lookahead, d_hat), offset)), norm(offset), along / length
