"""Winch tether-force control: PI on the ground force error with a torque feed-forward.

The paper (2021 version) uses a plain PI from the force error to the drum
torque. The feed-forward kept here, tau_ff = -r F_ground + c_f omega, cancels
the measured load torque and the drum friction, so that the drum acceleration
is v_dot = (r / J) (k_p e + integral(k_i e)) and the PI gains set the loop
bandwidth directly (about (r / J) k_p dF/dv_reel, with dF/dv_reel of a few
hundred N per m/s in traction). Without it the drum's own load term r e / J
would already close a force loop of gain r^2 / J dF/dv, tens of rad/s, that
saturates the acceleration limit. The PI part is bounded by the torque of the
drum's acceleration limit, J a_max / r (the acceleration limit applied as a
dynamic torque bound), and the integral is frozen while the bound is active
(anti-windup). A reel-speed floor (set per phase by the controller) keeps the
force loop from reeling in to build tension where the aircraft cannot make
any (high on the sphere in the transition): below the floor the PI output is
replaced by a speed loop that accelerates back to it. An acceleration
ceiling, set by the controller where the wing needs more airspeed for its
turn (the airspeed reserve), caps the reel-out acceleration the PI may ask
for, with the integral frozen there too; the floor has the last word.
"""

from __future__ import annotations

from numba import njit

from ..common.vehicle import DRUM_FRICTION, DRUM_INERTIA, REEL_ACCEL_LIMIT

SPEED_GAIN = 2.0  # 1/s, bandwidth of the reel-speed floor loop


@njit(cache=True)
def holding_torque(force_ground: float, reel_speed: float, drum_radius: float) -> float:
    """Drum torque (N m) that holds the drum at the measured load: -r F_ground + c_f omega."""
    return -drum_radius * force_ground + DRUM_FRICTION * reel_speed / drum_radius


@njit(cache=True)
def torque(integral: float, h: float, force_ground: float, force_set: float, reel_speed: float,
           speed_min: float, accel_max: float, kp: float, ki: float, torque_limit: float,
           drum_radius: float, feedforward: bool = True, offset: float = 0.0
           ) -> tuple[float, float]:
    """Drum torque command (N m) and the integral advanced by h.

    tau = -r F_ground + c_f v / r + sat(k_p e + integral(k_i e)), e = F_ground - F_set;
    ``speed_min`` is the reel-speed floor (m/s), ``accel_max`` the ceiling on
    the reel-out acceleration (m/s2) the PI part may ask for. Without
    ``feedforward``, the paper's plain PI: tau = sat(k_p e + integral(k_i e)) within
    the torque limit (anti-windup there), no floor and no ceiling, plus ``offset`` (N m),
    a feed-forward the controller adds (0 for the paper's PI).
    """
    error = force_ground - force_set
    candidate = integral + ki * error * h
    if not feedforward:
        if abs(offset + kp * error + candidate) < torque_limit \
                or abs(candidate) < abs(integral):
            integral = candidate
        tau = offset + kp * error + integral
        return min(max(tau, -torque_limit), torque_limit), integral
    r = drum_radius
    bound = DRUM_INERTIA * REEL_ACCEL_LIMIT / r  # N m, PI torque at the acceleration limit
    floor = DRUM_INERTIA / r * SPEED_GAIN * (speed_min - reel_speed)
    ceiling = min(DRUM_INERTIA / r * accel_max, bound)
    unbounded = kp * error + candidate
    if (-bound < unbounded < ceiling and unbounded > floor) or abs(candidate) < abs(integral):
        integral = candidate
    pi = min(max(min(kp * error + integral, ceiling), floor, -bound), bound)
    tau = holding_torque(force_ground, reel_speed, r) + pi
    return min(max(tau, -torque_limit), torque_limit), integral
