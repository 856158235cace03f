"""Path-loop inversion: bank angle and angle of attack from the tether-force set point.

Paper Eqs. bank_set, alpha_set and ftxyz (after Rapp et al. 2019): the
pseudo-controls nu_chi, nu_gamma (desired course and flight-path-angle rates)
and the tether force *set point* F_set give the forces the lift must supply
in the kinematic frame K,

    f_t,K = -M_KO(chi_k, gamma_k) p_O / |p_O| F_set,
    f_y = m nu_chi cos(gamma_k) v_k - f_t,y,K,
    f_z = m nu_gamma v_k + cos(gamma_k) m g + f_t,z,K,

and from them mu_a,set ~ mu_k,set = atan(f_y / f_z) and
C_L,set = sqrt(f_y^2 + f_z^2) / (0.5 rho v_a^2 S); alpha_set inverts C_L.
Because F_set, not the measured force, enters, lowering F_set (the avoidance
manoeuvre, 10 N) changes bank and angle of attack at once. The lift curve
inverted is the aircraft model's own (``fmus/aircraft/aero.py``, zero rates,
sideslip and deflections): the controller is model-based (NDI).
"""

from __future__ import annotations

import math

from numba import njit

from ..aircraft.aero import coefficients
from ..common.vehicle import ALPHA_MAX, ALPHA_MIN, AREA, GRAVITY
from .numerics import Mat, Vec, mat_vec, scale, unit

BISECTION_TOLERANCE = 1e-12  # rad


@njit(cache=True)
def rotation_ko(chi: float, gamma: float) -> Mat:
    """M_KO: from O (north-east-down) to the kinematic frame K of course chi, path angle gamma."""
    cc, sc, cg, sg = math.cos(chi), math.sin(chi), math.cos(gamma), math.sin(gamma)
    return ((cc * cg, sc * cg, -sg), (-sc, cc, 0.0), (cc * sg, sc * sg, cg))


@njit(cache=True)
def tether_force_set_k(position_o: Vec, chi: float, gamma: float, force_set: float) -> Vec:
    """Tether force on the aircraft in K if its tension were the set point (paper Eq. ftxyz)."""
    return scale(-force_set, mat_vec(rotation_ko(chi, gamma), unit(position_o)))


@njit(cache=True)
def bank_and_lift(nu_chi: float, nu_gamma: float, v_k: float, chi: float, gamma: float,
                  position_o: Vec, force_set: float, airspeed: float, mass: float,
                  rho: float, bank_limit: float) -> tuple[float, float]:
    """(mu_set, C_L,set) of paper Eqs. bank_set and alpha_set; |mu_set| <= ``bank_limit``."""
    _, f_ty, f_tz = tether_force_set_k(position_o, chi, gamma, force_set)
    f_y = mass * nu_chi * math.cos(gamma) * v_k - f_ty
    f_z = mass * nu_gamma * v_k + math.cos(gamma) * mass * GRAVITY + f_tz
    mu = min(max(math.atan2(f_y, f_z), -bank_limit), bank_limit)
    lift = math.hypot(f_y, f_z) / (0.5 * rho * airspeed * airspeed * AREA)
    return mu, lift


@njit(cache=True)
def force_within_lift(nu_chi: float, nu_gamma: float, v_k: float, chi: float, gamma: float,
                      position_o: Vec, force_set: float, airspeed: float, mass: float,
                      rho: float, lift_max: float) -> float:
    """Largest tension <= ``force_set`` whose inversion needs C_L <= ``lift_max``.

    Lift priority for the path: when the wing cannot give the set-point tension
    and the commanded turn together, the tension gives way (the winch then
    sees the force drop and slows the reel-out). With the lift vector
    f(F) = f_0 + F c (c from the tether direction in K), |f(F)| = L_max is a
    quadratic in F; its larger root is used, or the F of least lift if none.
    """
    if bank_and_lift(nu_chi, nu_gamma, v_k, chi, gamma, position_o, force_set, airspeed, mass,
                     rho, math.pi)[1] <= lift_max:
        return force_set
    _, c_y, c_z = tether_force_set_k(position_o, chi, gamma, -1.0)  # f_y = a + F c_y ...
    a = mass * nu_chi * math.cos(gamma) * v_k
    b = mass * nu_gamma * v_k + math.cos(gamma) * mass * GRAVITY
    c_z = -c_z
    limit = lift_max * 0.5 * rho * airspeed * airspeed * AREA
    qa, qb, qc = c_y * c_y + c_z * c_z, 2.0 * (a * c_y + b * c_z), a * a + b * b - limit * limit
    disc = qb * qb - 4.0 * qa * qc
    force = -qb / (2.0 * qa) if disc < 0.0 else (-qb + math.sqrt(disc)) / (2.0 * qa)
    return min(max(force, 0.0), force_set)


@njit(cache=True)
def lift_coefficient(alpha: float) -> float:
    """C_L of the aircraft model at ``alpha`` (zero rates, sideslip and deflections)."""
    cx, _, cz, _, _, _ = coefficients(alpha, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return -cz * math.cos(alpha) + cx * math.sin(alpha)


@njit(cache=True)
def alpha_for_lift(lift: float) -> float:
    """alpha_set = C_L^-1(lift) by bisection on [-6, 9] deg, clipped to that range.

    C_L rises monotonically over the fit's validity range (tested), so the
    bisection is exact to ``BISECTION_TOLERANCE`` rad.
    """
    low, high = ALPHA_MIN, ALPHA_MAX
    if lift <= lift_coefficient(low):
        return low
    if lift >= lift_coefficient(high):
        return high
    while high - low > BISECTION_TOLERANCE:
        middle = 0.5 * (low + high)
        if lift_coefficient(middle) < lift:
            low = middle
        else:
            high = middle
    return 0.5 * (low + high)


@njit(cache=True)
def airspeed_missing(lift: float, lift_max: float, airspeed: float) -> float:
    """Airspeed to add (m/s) so that C_L ``lift_max`` gives the lift force C_L ``lift`` gives now.

    Lift grows with C_L v^2: lift v^2 = lift_max (v + dv)^2. Zero when ``lift`` <= ``lift_max``.
    """
    return airspeed * (math.sqrt(lift / lift_max) - 1.0) if lift > lift_max else 0.0
