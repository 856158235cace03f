"""Attitude and rate loops: nonlinear dynamic inversion from (mu_a, alpha) set points to surfaces.

Design note "Attitude loop" and "Rate loop" (after Rapp et al. 2019):

- Attitude: second-order reference models (damping 1, bandwidth
  ``omega_attitude``) smooth mu_a,set and alpha_set into mu_a,ref and
  alpha_ref with their rates; nu = ref_dot + K (ref - measured) + K_i
  integral for mu_a and alpha, nu_beta = -K_beta beta. The kinematic
  inversion (aerodynamic frame A: x along the airspeed, banked by mu_a)
  gives the body-rate command
  omega_B = M_BA [nu_mu - chi_dot sin gamma; gamma_dot cos mu + chi_dot cos gamma sin mu;
                 -gamma_dot sin mu + chi_dot cos gamma cos mu] + M_BA [0; 0; -nu_beta]
            + [0; nu_alpha; 0],
  with the flight-path rates chi_dot, gamma_dot taken from the guidance
  pseudo-controls, saturated at +-``rate_limit``.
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

import numpy as np
from numba import njit

from ..aircraft.aero import AREA, CHORD, SPAN, coefficients
from ..aircraft.model import JX, JXZ, JY, JZ, LIMITS, rotation

INERTIA = np.array([[JX, 0.0, JXZ], [0.0, JY, 0.0], [JXZ, 0.0, JZ]])
INERTIA_INV = np.linalg.inv(INERTIA)
SURFACE_LIMITS = np.array(LIMITS)


@njit(cache=True)
def rotation_ab(alpha: float, beta: float) -> np.ndarray:
    """M_AB: from the body frame B to the aerodynamic frame A."""
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    return np.array([[ca * cb, sb, sa * cb], [-ca * sb, cb, -sa * sb], [-sa, 0.0, ca]])


@njit(cache=True)
def bank_angle(quat: np.ndarray, alpha: float, beta: float) -> float:
    """Aerodynamic bank angle mu_a from the attitude (B -> O quaternion) and alpha, beta.

    M_AO = M_AB M_BO is the z-y-x rotation (chi_a, gamma_a, mu_a); mu_a = atan2(m12, m22).
    """
    r = rotation(quat[0], quat[1], quat[2], quat[3])
    m_ob = np.array([[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]])
    m_ao = rotation_ab(alpha, beta) @ m_ob.T
    return math.atan2(m_ao[1, 2], m_ao[2, 2])


@njit(cache=True)
def body_rate_command(nu_mu: float, nu_alpha: float, nu_beta: float, chi_dot: float,
                      gamma_dot: float, mu: float, gamma: float, alpha: float,
                      beta: float) -> np.ndarray:
    """Kinematic inversion of the attitude loop: body rates that give the wanted angle rates."""
    cm, sm, cg, sg = math.cos(mu), math.sin(mu), math.cos(gamma), math.sin(gamma)
    frame = np.array([nu_mu - chi_dot * sg,
                      gamma_dot * cm + chi_dot * cg * sm,
                      -gamma_dot * sm + chi_dot * cg * cm - nu_beta])
    omega = rotation_ab(alpha, beta).T @ frame
    omega[1] += nu_alpha
    return omega


@njit(cache=True)
def allocate(nu_omega: np.ndarray, omega: np.ndarray, airspeed: float, rho: float,
             alpha: float, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """Surface commands (da, de, dr) for the angular acceleration ``nu_omega`` (rad/s2).

    Returns the saturated deflections and the angular acceleration they
    produce (for hedging). Model inversion with the aircraft's coefficients.
    """
    va = max(airspeed, 5.0)
    qs = 0.5 * rho * va * va * AREA
    scale = np.array([qs * SPAN, qs * CHORD, qs * SPAN])
    gyro = np.cross(omega, INERTIA @ omega)
    wanted = (INERTIA @ nu_omega + gyro) / scale
    p_hat, q_hat, r_hat = omega[0] * SPAN / (2 * va), omega[1] * CHORD / (2 * va), \
        omega[2] * SPAN / (2 * va)
    base = np.array(coefficients(alpha, beta, p_hat, q_hat, r_hat, 0.0, 0.0, 0.0)[3:])
    effect = np.empty((3, 3))
    for j in range(3):
        unit = np.zeros(3)
        unit[j] = 1.0
        effect[:, j] = np.array(coefficients(alpha, beta, p_hat, q_hat, r_hat, unit[0],
                                             unit[1], unit[2])[3:]) - base
    delta = np.linalg.solve(effect, wanted - base)
    delta = np.minimum(np.maximum(delta, -SURFACE_LIMITS), SURFACE_LIMITS)
    achieved = INERTIA_INV @ ((base + effect @ delta) * scale - gyro)
    return delta, achieved


class ReferenceModel:
    """Second-order reference model x'' = w^2 (set - x) - 2 w x' (critically damped).

    ``hedge`` (an acceleration the aircraft could not deliver) is subtracted
    from x'' and the rate is held within +-``max_rate`` (pseudo-control hedging
    of the surface and body-rate limits: the reference does not run ahead of
    what the aircraft can follow). Exact discretisation is not needed at
    w h << 1; semi-implicit Euler.
    """

    def __init__(self, bandwidth: float, max_rate: float = math.inf) -> None:
        self.bandwidth, self.max_rate = bandwidth, max_rate
        self.value = self.rate = 0.0

    def reset(self, value: float, rate: float = 0.0) -> None:
        self.value, self.rate = value, rate

    def step(self, h: float, setpoint: float, hedge: float = 0.0) -> tuple[float, float, float]:
        """Advance by h; return value, rate and acceleration."""
        w = self.bandwidth
        accel = w * w * (setpoint - self.value) - 2.0 * w * self.rate - hedge
        self.rate = min(max(self.rate + h * accel, -self.max_rate), self.max_rate)
        self.value += h * self.rate
        return self.value, self.rate, accel
