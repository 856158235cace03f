"""Reference flight path of the traction phase: a lemniscate on the unit sphere.

Paper Eqs. lemniscate and path_in_W (Rapp & Schmehl): in the path frame P the
figure of eight is

    lambda_p(s) = b sin s / (1 + (a/b cos s)^2),
    phi_p(s)    = a sin s cos s / (1 + (a/b cos s)^2),   s in [0, 2 pi),

a point p_P = (cos lambda cos phi, sin lambda cos phi, sin phi); P is the wind
frame W (x downwind, z up, y to the left looking downwind) tilted by the path
elevation phi_r about -y_W: p_W = M_WP(phi_r) p_P. ``a`` and ``b`` are
angles (rad): arc lengths divided by the current radius, so the figure keeps
its size in metres while the tether reels out.

The guidance needs the target on the path, its tangent and the tangent's
derivative in W, and the parameter s of the point closest to the aircraft
(Newton on the stationary point of p_hat . q(s), warm-started). The path
rotation (paper Eq. time_constant_rot) filters phi_r from phi_0 to phi_set
with bandwidth omega_0r and holds it while the aircraft is more than
``FREEZE`` (1 deg) of elevation above the target. The pumping-cycle
controller builds on this module.
"""

from __future__ import annotations

import math

from numba import njit

from .numerics import Mat, Vec, add, dot, follow, mat_vec, norm, scale, unit

NEWTON_STEPS = 10  # at most this many Newton steps of the closest-point search
NEWTON_TOLERANCE = math.radians(0.1)  # rad, stop when the Newton step is below it
FREEZE = math.radians(1.0)  # rad, elevation gap above which the path rotation holds


@njit(cache=True)
def _quotient(n: float, n1: float, n2: float, d: float, d1: float, d2: float
              ) -> tuple[float, float, float]:
    """n / d and its first two derivatives from those of n and d."""
    first = (n1 * d - n * d1) / (d * d)
    second = ((n2 * d - n * d2) * d - 2.0 * d1 * (n1 * d - n * d1)) / d**3
    return n / d, first, second


@njit(cache=True)
def lemniscate(s: float, a: float, b: float) -> tuple[float, float, float, float, float,
                                                       float]:
    """(lambda, phi) of the path at s and their first and second derivatives in s.

    Returns lambda, phi, dlambda/ds, dphi/ds, d2lambda/ds2, d2phi/ds2 (quotient rule on
    lambda = b sin s / D, phi = (a/2) sin 2s / D, D = 1 + (a/b)^2 cos^2 s).
    """
    k = (a / b) ** 2
    sin, cos = math.sin(s), math.cos(s)
    d = 1.0 + k * cos * cos
    d1 = -k * math.sin(2.0 * s)  # dD/ds
    d2 = -2.0 * k * math.cos(2.0 * s)
    # numerators and their derivatives
    nl, nl1, nl2 = b * sin, b * cos, -b * sin
    nf, nf1, nf2 = 0.5 * a * math.sin(2.0 * s), a * math.cos(2.0 * s), -2.0 * a * math.sin(2.0 * s)

    lam, lam1, lam2 = _quotient(nl, nl1, nl2, d, d1, d2)
    phi, phi1, phi2 = _quotient(nf, nf1, nf2, d, d1, d2)
    return lam, phi, lam1, phi1, lam2, phi2


@njit(cache=True)
def rotation_wp(phi_r: float) -> Mat:
    """M_WP: the path frame P tilted by phi_r about -y_W (paper Eq. path_in_W)."""
    c, s = math.cos(phi_r), math.sin(phi_r)
    return ((c, 0.0, -s), (0.0, 1.0, 0.0), (s, 0.0, c))


@njit(cache=True)
def path_w(s: float, a: float, b: float, phi_r: float) -> tuple[Vec, Vec, Vec]:
    """Target q(s), tangent dq/ds and its derivative d2q/ds2 on the unit sphere, frame W."""
    lam, phi, lam1, phi1, lam2, phi2 = lemniscate(s, a, b)
    cl, sl, cp, sp = math.cos(lam), math.sin(lam), math.cos(phi), math.sin(phi)
    point = (cl * cp, sl * cp, sp)
    d_lam = (-sl * cp, cl * cp, 0.0)  # dp/dlambda
    d_phi = (-cl * sp, -sl * sp, cp)  # dp/dphi
    d_lam_lam = (-cl * cp, -sl * cp, 0.0)
    d_lam_phi = (sl * sp, -cl * sp, 0.0)
    d_phi_phi = (-cl * cp, -sl * cp, -sp)
    tangent = add(scale(lam1, d_lam), scale(phi1, d_phi))
    curvature = add(add(scale(lam1 * lam1, d_lam_lam), scale(2.0 * lam1 * phi1, d_lam_phi)),
                    add(scale(phi1 * phi1, d_phi_phi),
                        add(scale(lam2, d_lam), scale(phi2, d_phi))))
    m = rotation_wp(phi_r)
    return mat_vec(m, point), mat_vec(m, tangent), mat_vec(m, curvature)


@njit(cache=True)
def closest_s(direction_w: Vec, s0: float, a: float, b: float, phi_r: float
              ) -> tuple[float, int]:
    """Path parameter of the point closest to the unit direction ``direction_w``.

    Newton on f(s) = p_hat . dq/ds = 0 (the stationary point of p_hat . q(s)),
    s <- s - f / f', warm-started at ``s0``, at most ``NEWTON_STEPS`` steps,
    stopping when |ds| < ``NEWTON_TOLERANCE``. Returns s in [0, 2 pi) and the steps used.
    (No default arguments: numba re-dispatches every call that omits one.)
    """
    p_hat = unit(direction_w)
    s = s0
    for iteration in range(1, NEWTON_STEPS + 1):
        _, tangent, curvature = path_w(s, a, b, phi_r)
        slope = dot(p_hat, curvature)
        if slope == 0.0:
            break
        ds = dot(p_hat, tangent) / slope
        s -= ds
        if abs(ds) < NEWTON_TOLERANCE:
            return s % (2.0 * math.pi), iteration
    return s % (2.0 * math.pi), NEWTON_STEPS


@njit(cache=True)
def _elevation(v: Vec) -> float:
    """Signed angle between v and its projection onto the x_W y_W plane."""
    horizontal = (v[0], v[1], 0.0)
    cosine = dot(horizontal, v) / (norm(horizontal) * norm(v))
    return math.copysign(math.acos(min(max(cosine, -1.0), 1.0)), v[2])


@njit(cache=True)
def elevation_gap(aircraft_w: Vec, target_w: Vec) -> float:
    """Delta_phi of the paper: elevation of the aircraft minus that of the target (rad).

    Each elevation is the angle between the vector and its projection onto the
    x_W y_W plane (arccos form of the paper, signed here by the z_W component).
    """
    return _elevation(aircraft_w) - _elevation(target_w)


@njit(cache=True)
def rotate(phi_r: float, h: float, gap: float, phi_set: float, omega_0r: float) -> float:
    """phi_r after a step h of the path rotation (paper Eq. time_constant_rot).

    d phi_r / dt = omega_0r (phi_set - phi_r), integrated exactly, held while
    the elevation gap ``gap`` exceeds ``FREEZE``. Each transition phase starts
    it again at phi_0.
    """
    return follow(phi_r, phi_set, omega_0r, h) if gap <= FREEZE else phi_r
