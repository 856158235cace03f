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
``freeze`` (1 deg) of elevation above the target. The pumping-cycle
controller builds on this module.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

NEWTON_STEPS = 10  # at most this many Newton steps of the closest-point search
NEWTON_TOLERANCE = math.radians(0.1)  # rad, stop when the Newton step is below it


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
def rotation_wp(phi_r: float) -> np.ndarray:
    """M_WP: the path frame P tilted by phi_r about -y_W (paper Eq. path_in_W)."""
    c, s = math.cos(phi_r), math.sin(phi_r)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


@njit(cache=True)
def path_w(s: float, a: float, b: float, phi_r: float) -> tuple[np.ndarray, np.ndarray,
                                                                np.ndarray]:
    """Target q(s), tangent dq/ds and its derivative d2q/ds2 on the unit sphere, frame W."""
    lam, phi, lam1, phi1, lam2, phi2 = lemniscate(s, a, b)
    cl, sl, cp, sp = math.cos(lam), math.sin(lam), math.cos(phi), math.sin(phi)
    point = np.array([cl * cp, sl * cp, sp])
    d_lam = np.array([-sl * cp, cl * cp, 0.0])  # dp/dlambda
    d_phi = np.array([-cl * sp, -sl * sp, cp])  # dp/dphi
    d_lam_lam = np.array([-cl * cp, -sl * cp, 0.0])
    d_lam_phi = np.array([sl * sp, -cl * sp, 0.0])
    d_phi_phi = np.array([-cl * cp, -sl * cp, -sp])
    tangent = d_lam * lam1 + d_phi * phi1
    curvature = (d_lam_lam * lam1 * lam1 + 2.0 * d_lam_phi * lam1 * phi1
                 + d_phi_phi * phi1 * phi1 + d_lam * lam2 + d_phi * phi2)
    m = rotation_wp(phi_r)
    return m @ point, m @ tangent, m @ curvature


@njit(cache=True)
def closest_s(direction_w: np.ndarray, s0: float, a: float, b: float, phi_r: float
              ) -> tuple[float, int]:
    """Path parameter of the point closest to the unit direction ``direction_w``.

    Newton on f(s) = p_hat . dq/ds = 0 (the stationary point of p_hat . q(s)),
    s <- s - f / f', warm-started at ``s0``, at most ``NEWTON_STEPS`` steps,
    stopping when |ds| < ``NEWTON_TOLERANCE``. Returns s in [0, 2 pi) and the steps used.
    (No default arguments: numba re-dispatches every call that omits one.)
    """
    p_hat = direction_w / np.linalg.norm(direction_w)
    s = s0
    for iteration in range(1, NEWTON_STEPS + 1):
        _, tangent, curvature = path_w(s, a, b, phi_r)
        slope = p_hat @ curvature
        if slope == 0.0:
            break
        ds = (p_hat @ tangent) / slope
        s -= ds
        if abs(ds) < NEWTON_TOLERANCE:
            return s % (2.0 * math.pi), iteration
    return s % (2.0 * math.pi), NEWTON_STEPS


@njit(cache=True)
def _elevation(v: np.ndarray) -> float:
    """Signed angle between v and its projection onto the x_W y_W plane."""
    horizontal = np.array([v[0], v[1], 0.0])
    cosine = (horizontal @ v) / (np.linalg.norm(horizontal) * np.linalg.norm(v))
    return math.copysign(math.acos(min(max(cosine, -1.0), 1.0)), v[2])


@njit(cache=True)
def elevation_gap(aircraft_w: np.ndarray, target_w: np.ndarray) -> float:
    """Delta_phi of the paper: elevation of the aircraft minus that of the target (rad).

    Each elevation is the angle between the vector and its projection onto the
    x_W y_W plane (arccos form of the paper, signed here by the z_W component).
    """
    return _elevation(aircraft_w) - _elevation(target_w)


class PathRotation:
    """First-order filter of the path elevation phi_r (paper Eq. time_constant_rot).

    d phi_r / dt = omega_0r (phi_set - phi_r), phi_r(0) = phi_0, held while the
    elevation gap Delta_phi exceeds ``freeze``; integrated exactly over each step.
    ``reset`` starts it again at phi_0 (the start of each transition phase).
    """

    def __init__(self, phi_0: float, phi_set: float, omega_0r: float,
                 freeze: float = math.radians(1.0)) -> None:
        self.phi_0, self.phi_set, self.omega_0r, self.freeze = phi_0, phi_set, omega_0r, freeze
        self.phi_r = phi_0

    def reset(self) -> None:
        self.phi_r = self.phi_0

    def step(self, dt: float, gap: float) -> float:
        """Advance by ``dt`` with the elevation gap ``gap`` (rad); return phi_r."""
        if gap <= self.freeze:
            self.phi_r += (1.0 - math.exp(-self.omega_0r * dt)) * (self.phi_set - self.phi_r)
        return self.phi_r
