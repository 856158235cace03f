"""Winch tether-force control: PI on the ground force error with a torque feed-forward.

The paper (2021 version) uses a plain PI from the force error to the drum
torque. The feed-forward kept here, tau_ff = -r F_ground + c_f omega, cancels
the measured load torque and the drum friction, so that the drum
acceleration is v_dot = (r / J) (k_p e + integral(k_i e)) and the PI gains
set the loop bandwidth directly (about (r / J) k_p dF/dv_reel, with
dF/dv_reel of a few hundred N per m/s in traction). Without it the drum's own
load term r e / J would already close a force loop of gain r^2 / J dF/dv,
tens of rad/s, that saturates the acceleration limit. The PI part is bounded
by the torque of the drum's acceleration limit, J a_max / r (design note:
"the acceleration limit applied as a dynamic torque bound"), and the integral
is frozen while the bound is active (anti-windup). A reel-speed floor
(0 m/s in traction) keeps the force loop from reeling in to build tension
where the aircraft cannot make any (high on the sphere in the transition):
below the floor the PI output is replaced by a speed loop that accelerates
back to it. An acceleration ceiling, set by the controller where the wing
needs more airspeed for its turn (the airspeed reserve), caps the reel-out
acceleration the PI may ask for, with the integral frozen there too; the
floor has the last word.
"""

from __future__ import annotations

import math

from ..tether_winch.model import ACCEL_LIMIT, FRICTION, INERTIA  # the feed-forward's drum model


class WinchForceControl:
    """tau = -r F_ground + c_f v / r + sat(k_p e + integral(k_i e)), e = F_ground - F_set."""

    SPEED_GAIN = 2.0  # 1/s, bandwidth of the reel-speed floor loop

    def __init__(self, kp: float, ki: float, torque_limit: float, drum_radius: float) -> None:
        self.kp, self.ki, self.torque_limit, self.drum_radius = kp, ki, torque_limit, drum_radius
        self.bound = INERTIA * ACCEL_LIMIT / drum_radius  # N m, PI torque at the accel limit
        self.integral = 0.0

    def reset(self) -> None:
        self.integral = 0.0

    def torque(self, h: float, force_ground: float, force_set: float, reel_speed: float,
               speed_min: float, accel_max: float = math.inf) -> float:
        """Advance the integral by h and return the drum torque command (N m).

        ``speed_min`` is the reel-speed floor (m/s), ``accel_max`` the ceiling on
        the reel-out acceleration (m/s2) the PI part may ask for.
        """
        r = self.drum_radius
        error = force_ground - force_set
        floor = INERTIA / r * self.SPEED_GAIN * (speed_min - reel_speed)
        ceiling = min(INERTIA / r * accel_max, self.bound)
        candidate = self.integral + self.ki * error * h
        unbounded = self.kp * error + candidate
        if (-self.bound < unbounded < ceiling and unbounded > floor) \
                or abs(candidate) < abs(self.integral):
            self.integral = candidate
        pi = min(max(min(self.kp * error + self.integral, ceiling), floor, -self.bound),
                 self.bound)
        tau = -r * force_ground + FRICTION * reel_speed / r + pi
        return min(max(tau, -self.torque_limit), self.torque_limit)
