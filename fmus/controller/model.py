"""Cascaded pumping-cycle controller (paper "Control System Description", after Rapp et al. 2019).

Cascade, outer to inner, each loop several times faster than the one around it:

1. State machine: 0 launch (propeller on, straight line to the re-entry
   waypoint), 4 transition to traction (the figure of eight rotated from
   phi_0 down to phi_set with bandwidth omega_0r, frozen while the aircraft
   is more than 1 deg above the target, :class:`.path.PathRotation`; the
   force set point rises with the rotation, from the retraction to the
   traction value, and the mode counts as traction, 1, once
   ``transition_end`` of the rotation is done), 1 traction, 2 transition to
   retraction (the tether length limit was reached between the trigger
   points: wait for the next), 3 retraction (straight glide path from the
   trigger point to the re-entry waypoint at phi_0 and the minimum length,
   winch reeling in at the retraction force; it ends at the waypoint or at the
   minimum tether length, whichever comes first). Retraction is triggered at
   s = pi/2 or 3 pi/2 once the tether is at its maximum length or would
   overrun it by the increment of the previous half figure of eight (paper);
   an aircraft blown off the path that never reaches those points is brought
   back by retracting where it is once the tether reaches
   ``tether_length_limit``.
   ``cycle_count`` rises at each end of retraction.
2. Guidance (:mod:`.guidance`) -> course and path-angle rate pseudo-controls.
3. Path loop (:mod:`.inversion`): bank and angle of attack from the tether force
   **set point** (paper Eqs. bank_set, alpha_set). When the wing cannot give the
   tension and the commanded turn together within the C_L of
   ``lift_priority_alpha``, the tension gives way (lift priority for the path).
   In traction the flight loop asks for (1 + margin) F_set while the winch
   regulates F_set; the margin adapts slowly (integral of alpha_set -
   ``alpha_traction``) so that on average the wing keeps a lift reserve for the
   turns and the winch, not the angle of attack, sets the reel-out speed (the
   two force loops would otherwise leave the reel speed undetermined). A ground
   tension above F_set lowers the force asked of the wing by
   ``force_excess_gain`` times the excess: the winch's +-5 m/s2 cannot reverse a
   reel-in quickly enough for the dives through the middle of the figure, the
   angle of attack can. The airspeed enters through a 2 rad/s low-pass, so the
   inversion does not cancel the wing's force-speed damping of the tether's
   axial mode (about 1 Hz). Where the wing needs more lift than C_L(alpha_max)
   gives (a tight turn at the set-point tension), the winch is told to slow
   the reel-out in proportion to the airspeed missing (airspeed reserve):
   more airspeed, not less tension, is what lets the wing turn. (Lowering the
   winch set point instead reels out faster, which takes airspeed away.) The
   reserve yields once the tension is 10 % above F_set: tension before path.
   Retraction uses the measured force.
4. Attitude and rate loops (:mod:`.flight`): NDI with pseudo-control hedging;
   the rotation of the airspeed vector comes from the measured acceleration,
   whose part along the tether passes a 2 rad/s low-pass: on the tether's
   axial mode the aircraft swings along the tether, nearly along its lift,
   and if the body followed that swing the angle of attack would stay put
   and the lift could not damp it (the mode then rang at +-400 N).
5. Winch (:mod:`.winch`): PI on the ground force error with load feed-forward,
   acceleration bound, the airspeed reserve's acceleration ceiling and a
   reel-speed floor per phase (traction -5 m/s, transition -8 m/s, no reeling
   in below ``tether_length_floor``).

Avoidance (paper step C): while ``upset_flag`` is set, F_set drops to
``force_set_avoidance`` (shaped with ``avoidance_bandwidth``); it returns to
the phase's set point once the flag is clear and F_ground <= ``avoidance_exit_force``.
The paper exits at 1.2 x 10 N; a hanging tether of several hundred metres
alone keeps the ground tension above that (0.0046 kg/m x 800 m x g = 36 N), so
the exit is a parameter, 60 N by default.
"""

from __future__ import annotations

import math

import numpy as np

from ..aircraft.model import MASS
from ..common.parameters import Parameter, defaults
from ..tether_winch.model import SPEED_MIN
from .flight import ReferenceModel, allocate, bank_angle, body_rate_command
from .guidance import (
    angle_rates,
    course_and_path_angle,
    line_direction,
    rotation_wo,
    traction_direction,
    wrap,
)
from .inversion import (
    ALPHA_MIN,
    airspeed_missing,
    alpha_for_lift,
    bank_and_lift,
    force_within_lift,
    lift_coefficient,
)
from .path import PathRotation, closest_s, elevation_gap, path_w
from .winch import WinchForceControl

LAUNCH, TRACTION, TO_RETRACTION, RETRACTION, TO_TRACTION = 0, 1, 2, 3, 4
TRIGGER_POINTS = (0.5 * math.pi, 1.5 * math.pi)
DEG = math.pi / 180.0


def follow(value: float, target: float, bandwidth: float, h: float) -> float:
    """One step h of the first-order filter of ``bandwidth`` (rad/s) from value to target."""
    return value + (1.0 - math.exp(-bandwidth * h)) * (target - value)


class PumpingCycleController:
    """Controller filling the ``controller`` role (see the module docstring)."""

    PARAMETERS = (
        Parameter("wind_direction", 0.0, "rad", "mean wind direction the path is aligned with "
                  "(towards, clockwise from north)"),
        Parameter("rho", 1.225, "kg/m3", "air density of the inversion"),
        # path and cycle
        Parameter("path_width", 200.0, "m", "lemniscate half-width b r (arc length)"),
        Parameter("path_height", 120.0, "m", "lemniscate parameter a r (arc length)"),
        Parameter("path_direction", -1, "1", "-1: fly the figure towards falling s (down in "
                  "the middle, and the re-entry heads upwind like the retraction); +1: rising s",
                  "Integer"),
        Parameter("phi_0", 75.0 * DEG, "rad", "path elevation at the start of the transition"),
        Parameter("phi_set", 30.0 * DEG, "rad", "path elevation in traction"),
        Parameter("omega_0r", 0.05, "rad/s", "bandwidth of the path rotation"),
        Parameter("tether_length_max", 800.0, "m", "tether length that ends the traction"),
        Parameter("tether_length_limit", 850.0, "m", "retraction starts wherever the aircraft "
                  "is once the tether reaches this length (an aircraft off the path may never "
                  "reach the trigger points)"),
        Parameter("tether_length_min", 350.0, "m", "tether length at the re-entry waypoint"),
        Parameter("transition_end", 0.9, "1", "fraction of the path rotation (and of the "
                  "set-point rise) after which the transition counts as traction"),
        # set points
        Parameter("force_set_traction", 1600.0, "N", "tether force set point in traction"),
        Parameter("force_set_retraction", 200.0, "N", "tether force set point in retraction"),
        Parameter("force_set_avoidance", 10.0, "N", "set point while an upset is predicted"),
        Parameter("force_set_bandwidth", 0.5, "rad/s", "set-point filter between phases"),
        Parameter("avoidance_exit_force", 60.0, "N", "the avoidance ends once the flag is "
                  "clear and the ground tension is at or below this"),
        Parameter("avoidance_bandwidth", 4.0, "rad/s", "set-point filter of the avoidance drop"),
        Parameter("alpha_traction", 5.0 * DEG, "rad", "traction: mean angle-of-attack set "
                  "point the force margin adapts to (lift reserve for the turns)"),
        Parameter("margin_gain", 0.5, "1/(rad.s)", "traction: adaptation rate of the force "
                  "margin"),
        Parameter("margin_limit", 0.2, "1", "traction: |force margin| limit"),
        Parameter("force_excess_gain", 0.5, "1", "traction: the path loop asks for this "
                  "much less force per N of ground tension above the set point (the wing "
                  "sheds a load peak faster than the acceleration-limited winch)"),
        Parameter("airspeed_reserve_gain", 1.0, "1/s", "traction: where the path loop needs "
                  "more lift than C_L(alpha_max), the winch slows the reel-out at this gain "
                  "times the airspeed missing (0: off)"),
        Parameter("airspeed_reserve_tension", 1.1, "1", "traction: the airspeed reserve acts "
                  "only while the ground tension is at most this times F_set (above, the "
                  "tension has priority and the winch may reel out)"),
        Parameter("launch_throttle", 1.0, "1", "propeller throttle in launch"),
        # guidance and path loop
        Parameter("lookahead", 60.0, "m", "intercept distance delta_0 r of the traction guidance"),
        Parameter("lookahead_line", 100.0, "m", "look-ahead distance of the straight-line "
                  "guidance"),
        Parameter("k_chi", 1.5, "1/s", "course gain"),
        Parameter("k_gamma", 1.0, "1/s", "path-angle gain"),
        Parameter("airspeed_bandwidth", 2.0, "rad/s", "low-pass of the airspeed in the "
                  "inversion: above it the wing keeps its natural force-speed damping of the "
                  "tether's axial mode (about 1 Hz) instead of cancelling it"),
        Parameter("alpha_max", 9.0 * DEG, "rad", "largest angle-of-attack set point"),
        Parameter("lift_priority_alpha", 10.0 * DEG, "rad", "the tension gives way to the "
                  "commanded turn only where the inversion needs more lift than C_L at this "
                  "angle; above alpha_max the set point saturates first and the winch holds "
                  "the tension (giving way earlier left the slow wing without tension and "
                  "airspeed in the transition)"),
        Parameter("bank_max_traction", 80.0 * DEG, "rad", "bank limit in traction"),
        Parameter("bank_max_retraction", 45.0 * DEG, "rad", "bank limit outside traction"),
        # attitude and rate loops
        Parameter("omega_attitude", 8.0, "rad/s", "bandwidth of the attitude reference models"),
        Parameter("k_attitude", 4.0, "1/s", "attitude error gain"),
        Parameter("k_beta", 2.0, "1/s", "sideslip gain"),
        Parameter("rate_limit", 50.0 * DEG, "rad/s", "body-rate command limit"),
        Parameter("bank_rate_limit", 30.0 * DEG, "rad/s", "rate limit of the bank reference "
                  "(below the body-rate limit, so the roll can follow it)"),
        Parameter("accel_bandwidth", 2.0, "rad/s", "low-pass of the along-tether part of "
                  "the measured acceleration in the kinematic inversion (the body does not "
                  "follow the swing on the tether's axial mode, so the lift damps it)"),
        Parameter("k_rate", 15.0, "1/s", "rate-loop gain"),
        # winch
        Parameter("kp", 0.1, "m", "winch: torque per N of ground force error"),
        Parameter("ki", 0.03, "m/s", "winch: integral gain on the ground force error"),
        Parameter("reel_speed_min_traction", -5.0, "m/s", "winch: reel-speed floor in "
                  "traction"),
        Parameter("reel_speed_min_transition", -8.0, "m/s", "winch: reel-speed floor in the "
                  "transition to traction (reeling in keeps the tension and the airspeed while "
                  "the slow wing climbs to the rotated path)"),
        Parameter("tether_length_floor", 200.0, "m", "winch: no reeling in below this length "
                  "(floor 0 m/s in every mode)"),
        Parameter("torque_limit", 400.0, "N.m", "drum torque limit"),
        Parameter("drum_radius", 0.1, "m", "winch drum radius (must match the winch)"),
        Parameter("initial_mode", LAUNCH, "1", "flight mode at t = 0 (0 launch, 4 transition "
                  "to traction)", "Integer"),
    )

    def __init__(self) -> None:
        for name, value in defaults(self.PARAMETERS).items():
            setattr(self, name, value)
        for name in ("position_O_x", "position_O_y", "position_O_z", "velocity_O_x",
                     "velocity_O_y", "velocity_O_z", "accel_O_x", "accel_O_y", "accel_O_z",
                     "quat_x", "quat_y", "quat_z",
                     "omega_B_x", "omega_B_y", "omega_B_z", "alpha", "beta", "wind_O_x",
                     "wind_O_y", "wind_O_z", "tether_force_ground", "reel_speed"):
            setattr(self, name, 0.0)
        self.quat_w = 1.0
        self.airspeed = 20.0
        self.tether_length = 100.0
        self.upset_flag = False
        self._p = np.zeros(3)
        self._v = np.zeros(3)
        self._q = np.zeros(4)
        self._w = np.zeros(3)
        self._a = np.zeros(3)
        self._air = np.zeros(3)
        self.initialize()

    # -- set-up -----------------------------------------------------------------------
    def initialize(self) -> None:
        self._rotation = PathRotation(self.phi_0, self.phi_set, self.omega_0r)
        self._m_wo = rotation_wo(self.wind_direction)
        self._winch = WinchForceControl(self.kp, self.ki, self.torque_limit, self.drum_radius)
        self._mu_model = ReferenceModel(self.omega_attitude, self.bank_rate_limit)
        self._alpha_model = ReferenceModel(self.omega_attitude)
        self._hedge = np.zeros(3)
        self._airspeed_filtered = self.airspeed
        self._a_radial_filtered = 0.0
        self._lift_max = lift_coefficient(self.lift_priority_alpha)
        self._lift_alpha_max = lift_coefficient(self.alpha_max)
        self._accel_max = math.inf
        self.flight_mode = int(self.initial_mode)
        self.cycle_count = 0
        self.path_s = TRIGGER_POINTS[0]
        self.path_error = 0.0
        self.path_elevation = self.phi_0
        self._trigger_s = TRIGGER_POINTS[0]
        self._last_trigger_length: float | None = None
        self._line_start = np.zeros(3)
        self._line_end = np.zeros(3)
        self._avoiding = False
        self._margin = 0.0
        self.tether_force_set = self.force_set_retraction
        self.throttle_cmd = self.launch_throttle if self.flight_mode == LAUNCH else 0.0
        self.delta_a_cmd = self.delta_e_cmd = self.delta_r_cmd = 0.0
        self.mu_a_set = self.mu_a_ref = self.alpha_set = self.alpha_ref = 0.0
        self.winch_torque_cmd = -self.drum_radius * self.tether_force_set
        self._started = False

    def _read_inputs(self) -> None:
        self._p[:] = (self.position_O_x, self.position_O_y, self.position_O_z)
        self._v[:] = (self.velocity_O_x, self.velocity_O_y, self.velocity_O_z)
        self._q[:] = (self.quat_w, self.quat_x, self.quat_y, self.quat_z)
        self._w[:] = (self.omega_B_x, self.omega_B_y, self.omega_B_z)
        self._a[:] = (self.accel_O_x, self.accel_O_y, self.accel_O_z)
        self._air[:] = (self.velocity_O_x - self.wind_O_x, self.velocity_O_y - self.wind_O_y,
                        self.velocity_O_z - self.wind_O_z)

    def _enter(self, mode: int) -> None:
        """Switch mode: reset integrators, set up the retraction line, count cycles."""
        previous, self.flight_mode = self.flight_mode, mode
        self._winch.reset()
        if mode == RETRACTION or mode == LAUNCH:
            self._line_start = self._p.copy()
            self._line_end = self._waypoint_o()
        if mode == TO_TRACTION:
            self._rotation.reset()
            self.path_s = self._trigger_s
            self._last_trigger_length = None
            if previous == RETRACTION:
                self.cycle_count += 1

    def _waypoint_o(self) -> np.ndarray:
        """Re-entry waypoint: the path at phi_0 and the trigger s, at the minimum length."""
        r = self.tether_length_min
        q, _, _ = path_w(self._trigger_s, self.path_height / r, self.path_width / r, self.phi_0)
        return self._m_wo.T @ q * r

    # -- stepping ---------------------------------------------------------------------
    def step(self, t: float, h: float) -> None:
        self._read_inputs()
        if not self._started:
            self._started = True
            self._enter(self.flight_mode)
        p_w, v_w = self._m_wo @ self._p, self._m_wo @ self._v
        u_o, du_o = self._guidance(h, p_w, v_w)
        self._set_point(h)
        chi, gamma = course_and_path_angle(self._v)
        chi_ref, gamma_ref = course_and_path_angle(u_o)
        chi_dot, gamma_dot = angle_rates(u_o, du_o)
        nu_chi = chi_dot + self.k_chi * wrap(chi_ref - chi)
        nu_gamma = gamma_dot + self.k_gamma * (gamma_ref - gamma)
        self._path_loop(h, nu_chi, nu_gamma, chi, gamma)
        self._attitude_and_rates(h)
        if self.tether_length < self.tether_length_floor:
            floor = 0.0
        elif self.flight_mode in (TRACTION, TO_RETRACTION):
            floor = self.reel_speed_min_traction
        elif self.flight_mode == TO_TRACTION:
            floor = self.reel_speed_min_transition
        else:
            floor = SPEED_MIN
        self.winch_torque_cmd = self._winch.torque(
            h, self.tether_force_ground, self.tether_force_set, self.reel_speed, floor,
            self._accel_max)

    def _guidance(self, h: float, p_w: np.ndarray, v_w: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
        """Mode transitions and the desired direction u* with its rate (both in O)."""
        mode = self.flight_mode
        if mode == LAUNCH or mode == RETRACTION:
            u, self.path_error, progress = line_direction(self._p, self._line_start,
                                                          self._line_end, self.lookahead_line)
            if progress >= 1.0 or (mode == RETRACTION
                                   and self.tether_length <= self.tether_length_min):
                self._enter(TO_TRACTION)
            return u, np.zeros(3)
        r = math.sqrt(p_w @ p_w)
        a, b = self.path_height / r, self.path_width / r
        phi_r = self._rotation.phi_r
        previous = self.path_s
        self.path_s, _ = closest_s(p_w, previous, a, b, phi_r)
        q, t, t2 = path_w(self.path_s, a, b, phi_r)
        self.path_elevation = self._rotation.step(h, elevation_gap(p_w, q))
        u_w, du_w, self.path_error = traction_direction(p_w, v_w, self.reel_speed, q, t, t2,
                                                        self.lookahead / r,
                                                        float(self.path_direction))
        if mode == TO_TRACTION and self._rotation_progress() >= self.transition_end:
            self._enter(TRACTION)
        self._check_retraction(previous)
        return self._m_wo.T @ u_w, self._m_wo.T @ du_w

    def _check_retraction(self, previous_s: float) -> None:
        """Trigger retraction at s = pi/2 or 3 pi/2 when the length limit is (or would be) hit."""
        length = self.tether_length
        sign = 1.0 if self.path_direction > 0 else -1.0
        for point in TRIGGER_POINTS:
            if sign * wrap(previous_s - point) < 0.0 <= sign * wrap(self.path_s - point):
                increment = 0.0 if self._last_trigger_length is None \
                    else length - self._last_trigger_length
                self._last_trigger_length = length
                if length + increment >= self.tether_length_max \
                        or self.flight_mode == TO_RETRACTION:
                    self._trigger_s = point
                    self._enter(RETRACTION)
                return
        if self.flight_mode != TO_RETRACTION and length >= self.tether_length_max:
            self.flight_mode = TO_RETRACTION
        elif self.flight_mode == TO_RETRACTION and length >= self.tether_length_limit:
            self._trigger_s = min(TRIGGER_POINTS, key=lambda p: abs(wrap(self.path_s - p)))
            self._enter(RETRACTION)

    def _rotation_progress(self) -> float:
        """How far the path rotation has come: 0 at phi_0, 1 at phi_set."""
        return (self.phi_0 - self._rotation.phi_r) / (self.phi_0 - self.phi_set)

    def _set_point(self, h: float) -> None:
        """Shaped tether-force set point of the phase, or of the avoidance manoeuvre."""
        if self.upset_flag:
            self._avoiding = True
        elif self._avoiding and self.tether_force_ground <= self.avoidance_exit_force:
            self._avoiding = False
        if self._avoiding:
            target, bandwidth = self.force_set_avoidance, self.avoidance_bandwidth
        elif self.flight_mode == TO_TRACTION:  # rises with the path rotation
            target = self.force_set_retraction + self._rotation_progress() * (
                self.force_set_traction - self.force_set_retraction)
            bandwidth = self.force_set_bandwidth
        elif self.flight_mode in (TRACTION, TO_RETRACTION):
            target, bandwidth = self.force_set_traction, self.force_set_bandwidth
        else:
            target, bandwidth = self.force_set_retraction, self.force_set_bandwidth
        self.tether_force_set = follow(self.tether_force_set, target, bandwidth, h)
        self.throttle_cmd = self.launch_throttle if self.flight_mode == LAUNCH else 0.0

    def _path_loop(self, h: float, nu_chi: float, nu_gamma: float, chi: float, gamma: float
                   ) -> None:
        """mu_a,set and alpha_set from the pseudo-controls and the force (paper Eq. bank_set)."""
        traction = self.flight_mode in (TRACTION, TO_RETRACTION, TO_TRACTION)
        if self._avoiding:
            force = self.tether_force_set
        elif traction:  # the wing gives way to a tension above the set point
            excess = max(self.tether_force_ground - self.tether_force_set, 0.0)
            force = max(self.tether_force_set * (1.0 + self._margin)
                        - self.force_excess_gain * excess, 0.0)
        else:
            force = self.tether_force_ground
        v_k = math.sqrt(self._v @ self._v)
        self._airspeed_filtered = follow(self._airspeed_filtered, self.airspeed,
                                         self.airspeed_bandwidth, h)
        limit = self.bank_max_traction if traction else self.bank_max_retraction
        airspeed = max(self._airspeed_filtered, 5.0)
        self._accel_max = math.inf
        if traction and not self._avoiding and self.tether_force_ground \
                <= self.airspeed_reserve_tension * self.tether_force_set:  # airspeed reserve
            needed = bank_and_lift(nu_chi, nu_gamma, v_k, chi, gamma, self._p, force, airspeed,
                                   MASS, self.rho, limit)[1]
            missing = airspeed_missing(needed, self._lift_alpha_max, airspeed)
            if missing > 0.0 and self.airspeed_reserve_gain > 0.0:
                self._accel_max = -self.airspeed_reserve_gain * missing
        force = force_within_lift(nu_chi, nu_gamma, v_k, chi, gamma, self._p, force, airspeed,
                                  MASS, self.rho, self._lift_max)
        self.mu_a_set, lift = bank_and_lift(nu_chi, nu_gamma, v_k, chi, gamma, self._p, force,
                                            airspeed, MASS, self.rho, limit)
        self.alpha_set = min(max(alpha_for_lift(lift), ALPHA_MIN), self.alpha_max)
        if traction and not self._avoiding:
            self._margin = min(max(self._margin - self.margin_gain * h * (
                self.alpha_set - self.alpha_traction), -self.margin_limit), self.margin_limit)

    def _attitude_and_rates(self, h: float) -> None:
        """Reference models, attitude NDI to body rates, rate NDI to surfaces, hedging.

        The rotation of the airspeed vector enters the kinematic inversion from the
        measured acceleration (d u / dt = a_perp / v_a, wind rate neglected), its
        along-tether part low-passed at ``accel_bandwidth``.
        """
        mu = bank_angle(self._q, self.alpha, self.beta)
        hedge_mu = self._hedge[0] * math.cos(self.alpha) + self._hedge[2] * math.sin(self.alpha)
        mu_ref, mu_rate, _ = self._mu_model.step(h, self.mu_a_set, hedge_mu)
        alpha_ref, alpha_rate, _ = self._alpha_model.step(h, self.alpha_set, self._hedge[1])
        self.mu_a_ref, self.alpha_ref = mu_ref, alpha_ref
        nu_mu = mu_rate + self.k_attitude * wrap(mu_ref - mu)
        nu_alpha = alpha_rate + self.k_attitude * (alpha_ref - self.alpha)
        nu_beta = -self.k_beta * self.beta
        va = max(math.sqrt(self._air @ self._air), 1.0)
        u = self._air / va
        radial = self._p / math.sqrt(self._p @ self._p)
        a_radial = self._a @ radial
        self._a_radial_filtered = follow(self._a_radial_filtered, a_radial,
                                         self.accel_bandwidth, h)
        a = self._a + (self._a_radial_filtered - a_radial) * radial
        chi_dot, gamma_dot = angle_rates(u, (a - (a @ u) * u) / va)
        _, gamma_a = course_and_path_angle(u)
        omega_cmd = body_rate_command(nu_mu, nu_alpha, nu_beta, chi_dot, gamma_dot, mu, gamma_a,
                                      self.alpha, self.beta)
        omega_cmd = np.minimum(np.maximum(omega_cmd, -self.rate_limit), self.rate_limit)
        nu_omega = self.k_rate * (omega_cmd - self._w)
        delta, achieved = allocate(nu_omega, self._w, self.airspeed, self.rho, self.alpha,
                                   self.beta)
        self._hedge = nu_omega - achieved
        self.delta_a_cmd, self.delta_e_cmd, self.delta_r_cmd = delta[0], delta[1], delta[2]
