"""Attitude and rate loops: nonlinear dynamic inversion from (mu_a, alpha) set points to surfaces.

After Rapp et al. 2019:

- Attitude: second-order reference models (damping 1, bandwidth
  ``omega_attitude``) smooth mu_a,set and alpha_set into mu_a,ref and
  alpha_ref with their rates; nu = ref_dot + K (ref - measured) for mu_a and
  alpha, nu_beta = -K_beta beta. The kinematic inversion (aerodynamic frame
  A: x along the airspeed, banked by mu_a) gives the body-rate command
  omega_B = M_BA [nu_mu - chi_dot sin gamma; gamma_dot cos mu + chi_dot cos gamma sin mu;
                 -gamma_dot sin mu + chi_dot cos gamma cos mu] + M_BA [0; 0; -nu_beta]
            + [0; nu_alpha; 0],
  with chi_dot, gamma_dot the rotation rates of the airspeed vector, saturated
  at +-``rate_limit``.
- Rate: nu_omega = K_omega (omega_cmd - omega), the moment
  M = J nu_omega + omega x J omega, and the surfaces from the aircraft's own
  coefficient model (:mod:`..aircraft.aero`, linear in the deflections):
  delta = B^-1 (M / (qbar S [b, c, b]) - C_moment(delta = 0)).
- Pseudo-control hedging: when the surfaces saturate, the angular
  acceleration the saturated deflections produce falls short of nu_omega;
  that shortfall, mapped back through the kinematic inversion, is taken out of
  the attitude reference models so they do not run away from what the
  aircraft can do.
"""

from __future__ import annotations

import math

from numba import njit

from ..aircraft.aero import coefficients
from ..aircraft.model import rotation
from ..common.vehicle import AREA, CHORD, DEFLECTION_LIMITS, DET_XZ, JX, JXZ, JY, JZ, SPAN
from .numerics import Mat, Vec, add, cross, dot, mat_t_vec, scale, solve, sub


@njit(cache=True)
def rotation_ab(alpha: float, beta: float) -> Mat:
    """M_AB: from the body frame B to the aerodynamic frame A."""
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    return ((ca * cb, sb, sa * cb), (-ca * sb, cb, -sa * sb), (-sa, 0.0, ca))


@njit(cache=True)
def bank_angle(quat: tuple[float, float, float, float], alpha: float, beta: float) -> float:
    """Aerodynamic bank angle mu_a from the attitude (B -> O quaternion) and alpha, beta.

    M_AO = M_AB M_BO is the z-y-x rotation (chi_a, gamma_a, mu_a); mu_a = atan2(m12, m22),
    and the last column of M_AO is M_AB times z_O in B (the last row of M_OB).
    """
    r = rotation(quat[0], quat[1], quat[2], quat[3])
    m_ab = rotation_ab(alpha, beta)
    down_b = (r[6], r[7], r[8])
    return math.atan2(dot(m_ab[1], down_b), dot(m_ab[2], down_b))


@njit(cache=True)
def body_rate_command(nu_mu: float, nu_alpha: float, nu_beta: float, chi_dot: float,
                      gamma_dot: float, mu: float, gamma: float, alpha: float,
                      beta: float) -> Vec:
    """Kinematic inversion of the attitude loop: body rates that give the wanted angle rates."""
    cm, sm, cg, sg = math.cos(mu), math.sin(mu), math.cos(gamma), math.sin(gamma)
    frame = (nu_mu - chi_dot * sg,
             gamma_dot * cm + chi_dot * cg * sm,
             -gamma_dot * sm + chi_dot * cg * cm - nu_beta)
    p, q, r = mat_t_vec(rotation_ab(alpha, beta), frame)
    return p, q + nu_alpha, r


@njit(cache=True)
def _inertia_times(w: Vec) -> Vec:
    """J w, J the aircraft's inertia tensor in B."""
    return (JX * w[0] + JXZ * w[2], JY * w[1], JXZ * w[0] + JZ * w[2])


@njit(cache=True)
def _inertia_solve(m: Vec) -> Vec:
    """J^-1 m."""
    return ((JZ * m[0] - JXZ * m[2]) / DET_XZ, m[1] / JY, (JX * m[2] - JXZ * m[0]) / DET_XZ)


@njit(cache=True)
def _moment_coefficients(alpha: float, beta: float, p_hat: float, q_hat: float, r_hat: float,
                         da: float, de: float, dr: float) -> Vec:
    """(Cl, Cm, Cn) of the aircraft model."""
    _, _, _, cl, cm, cn = coefficients(alpha, beta, p_hat, q_hat, r_hat, da, de, dr)
    return cl, cm, cn


@njit(cache=True)
def allocate(nu_omega: Vec, omega: Vec, airspeed: float, rho: float, alpha: float,
             beta: float) -> tuple[Vec, Vec]:
    """Surface commands (da, de, dr) for the angular acceleration ``nu_omega`` (rad/s2).

    Returns the saturated deflections and the angular acceleration they
    produce (for hedging). Model inversion with the aircraft's coefficients.
    """
    va = max(airspeed, 5.0)
    qs = 0.5 * rho * va * va * AREA
    lever = (qs * SPAN, qs * CHORD, qs * SPAN)
    gyro = cross(omega, _inertia_times(omega))
    moment = add(_inertia_times(nu_omega), gyro)
    wanted = (moment[0] / lever[0], moment[1] / lever[1], moment[2] / lever[2])
    p_hat, q_hat, r_hat = omega[0] * SPAN / (2 * va), omega[1] * CHORD / (2 * va), \
        omega[2] * SPAN / (2 * va)
    base = _moment_coefficients(alpha, beta, p_hat, q_hat, r_hat, 0.0, 0.0, 0.0)
    aileron = sub(_moment_coefficients(alpha, beta, p_hat, q_hat, r_hat, 1.0, 0.0, 0.0), base)
    elevator = sub(_moment_coefficients(alpha, beta, p_hat, q_hat, r_hat, 0.0, 1.0, 0.0), base)
    rudder = sub(_moment_coefficients(alpha, beta, p_hat, q_hat, r_hat, 0.0, 0.0, 1.0), base)
    da, de, dr = solve(aileron, elevator, rudder, sub(wanted, base))
    da = min(max(da, -DEFLECTION_LIMITS[0]), DEFLECTION_LIMITS[0])
    de = min(max(de, -DEFLECTION_LIMITS[1]), DEFLECTION_LIMITS[1])
    dr = min(max(dr, -DEFLECTION_LIMITS[2]), DEFLECTION_LIMITS[2])
    produced = add(add(add(base, scale(da, aileron)), scale(de, elevator)), scale(dr, rudder))
    achieved = _inertia_solve(sub((produced[0] * lever[0], produced[1] * lever[1],
                                   produced[2] * lever[2]), gyro))
    return (da, de, dr), achieved


@njit(cache=True)
def reference_model(value: float, rate: float, h: float, setpoint: float, hedge: float,
                    bandwidth: float, max_rate: float) -> tuple[float, float]:
    """(value, rate) after a step h of x'' = w^2 (set - x) - 2 w x' - hedge (critically damped).

    ``hedge`` is an acceleration the aircraft could not deliver; the rate is
    held within +-``max_rate`` (pseudo-control hedging of the surface and
    body-rate limits: the reference does not run ahead of what the aircraft
    can follow). Semi-implicit Euler: exact discretisation is not needed at w h << 1.
    """
    accel = bandwidth * bandwidth * (setpoint - value) - 2.0 * bandwidth * rate - hedge
    rate = min(max(rate + h * accel, -max_rate), max_rate)
    return value + h * rate, rate
