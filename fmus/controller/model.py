"""Cascaded pumping-cycle controller (paper "Control System Description", after Rapp et al. 2019).

Cascade, outer to inner, each loop several times faster than the one around it:

1. State machine: 0 launch (propeller on, straight line to the re-entry
   waypoint), 4 transition to traction (the figure of eight rotated from
   phi_0 down to phi_set, :func:`.path.rotate`, the force set point rising
   with it; it counts as traction once ``transition_end`` of the rotation is
   done), 1 traction, 2 transition to retraction (the tether passed
   ``tether_length_max`` between the trigger points: wait for the next), 3
   retraction (straight glide path from the trigger point to the re-entry
   waypoint at phi_0 and the minimum length; it ends there or at the minimum
   tether length). Retraction starts at s = pi/2 or 3 pi/2 once the tether is
   at its maximum length or would overrun it by the increment of the previous
   half figure of eight, or wherever the aircraft is once the tether reaches
   ``tether_length_limit``. ``cycle_count`` rises at each end of retraction.
2. Guidance (:mod:`.guidance`): course and path-angle rate pseudo-controls.
3. Path loop (:mod:`.inversion`): bank angle and angle of attack from the
   tether-force set point, the tension giving way to the turn beyond the C_L
   of ``lift_priority_alpha``. In traction the wing is asked for (1 + margin)
   F_set less a share of any excess of the ground tension, the margin adapting
   to a mean angle of attack, and where the turn needs more lift than
   C_L(alpha_max) gives, the winch's reel-out acceleration is capped (airspeed
   reserve); retraction uses the measured force. An airspeed-dependent limit
   alpha_set <= max(alpha_limit_intercept + alpha_limit_slope v_a,
   alpha_limit_floor) (off by default; the floor at least the model's ALPHA_MIN)
   acts in traction after the margin has adapted to the unlimited set point.
4. Attitude and rate loops (:mod:`.flight`): NDI with pseudo-control hedging;
   the rotation of the airspeed vector comes from the measured acceleration,
   its along-tether part low-passed.
5. Winch (:mod:`.winch`): PI on the ground force error with load feed-forward,
   acceleration bound and a reel-speed floor per phase.

Avoidance (paper step C): while ``upset_flag`` is set, F_set drops to
``force_set_avoidance``; it returns to the phase's set point once the flag is
clear and F_t, the tether force at the aircraft, is at or below
``avoidance_exit_force`` (the paper's c x 10 N, c = 1.2), or once the retraction
has begun (its own low set point unloads the tether; holding 10 N there would
reel out instead of in).

Inputs that do not describe an aircraft in flight (speed or distance from the
ground station below ``FLYING_SPEED``/``FLYING_DISTANCE``: inputs at their
start values or zero, as a master that steps the controller before the plant
has published gives them) leave the controller where it is: the step changes
no state and the outputs hold their last values (at the start: neutral
surfaces, the retraction set point's winch torque), and the initial mode is
entered at the first step in flight.

A step is one compiled call, :func:`advance`, on float64 arrays allocated
once: the parameters (packed by ``initialize``), the state (:class:`State`)
and the role's inputs and outputs.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import Any

import numpy as np
from numba import carray, njit

from ..common.compiled import EXCEPTION, OK, compiled
from ..common.parameters import Parameter, defaults
from ..common.ports import Ports
from ..common.roles import role_variables
from ..common.vehicle import (
    AIR_DENSITY,
    ALPHA_MIN,
    DRUM_RADIUS,
    MASS,
    OMEGA_0R,
    REEL_SPEED_MIN,
    TRACTION_FORCE_SET,
)
from .flight import allocate, bank_angle, body_rate_command, reference_model
from .guidance import (
    angle_rates,
    course_and_path_angle,
    line_direction,
    rotation_wo,
    traction_direction,
    wrap,
)
from .inversion import (
    airspeed_missing,
    alpha_for_lift,
    bank_and_lift,
    force_within_lift,
    lift_coefficient,
)
from .numerics import (
    Vec,
    add,
    clip,
    divide,
    dot,
    follow,
    load,
    mat_t_vec,
    mat_vec,
    norm,
    scale,
    store,
    sub,
    unit,
)
from .path import closest_s, elevation_gap, path_w, rotate
from .winch import holding_torque, torque

LAUNCH, TRACTION, TO_RETRACTION, RETRACTION, TO_TRACTION = 0, 1, 2, 3, 4
TRIGGER_POINTS = (0.5 * math.pi, 1.5 * math.pi)
DEG = math.pi / 180.0
FLYING_SPEED = 0.1  # m/s: below it the velocity input has no direction to steer
FLYING_DISTANCE = 0.1  # m: below it the position input has no direction from the ground


class State(IntEnum):
    """Entries of the controller's state vector (a 3-vector takes three from its start)."""

    started = 0  # 1 once the first step has entered the initial mode
    mode = 1  # flight mode
    cycles = 2  # completed pumping cycles
    path_s = 3  # s of the closest path point (the warm start of the next search)
    trigger_s = 4  # trigger point of the last retraction, where the path is re-entered
    last_trigger_length = 5  # tether length at the last trigger-point crossing (nan: none)
    phi_r = 6  # path elevation
    force_set = 7  # shaped tether-force set point
    avoiding = 8  # 1 while the avoidance set point is on
    margin = 9  # traction force margin
    airspeed = 10  # low-passed airspeed of the inversion
    a_radial = 11  # low-passed along-tether acceleration
    mu_ref = 12  # bank reference model: value, rate
    mu_rate = 13
    alpha_ref = 14  # angle-of-attack reference model: value, rate
    alpha_rate = 15
    integral = 16  # winch PI integral
    phase_force_set = 26  # the phase's shaped set point, as if no avoidance had been flown
    hedge = 17  # 3: angular acceleration the surfaces could not give (B)
    line_start = 20  # 3: glide path of the launch or retraction (O)
    line_end = 23  # 3


STATE_SIZE = 27


class PumpingCycleController(Ports):
    """Controller filling the ``controller`` role (see the module docstring).

    ``params`` holds the parameters in ``PARAMETERS`` order, packed by
    :meth:`initialize`; ``state`` the entries of :class:`State`.
    """

    ROLE = "controller"
    PARAMETERS = (
        Parameter("wind_direction", 0.0, "rad", "mean wind direction the path is aligned with "
                  "(towards, clockwise from north)",
                  minimum=-7.0, maximum=7.0),
        Parameter("rho", AIR_DENSITY, "kg/m3", "air density of the inversion",
                  minimum=0.0, maximum=2.0),
        # path and cycle
        Parameter("path_width", 200.0, "m", "lemniscate half-width b r (arc length)",
                  minimum=1.0, maximum=2000.0),
        Parameter("path_height", 120.0, "m", "lemniscate parameter a r (arc length)",
                  minimum=1.0, maximum=2000.0),
        Parameter("path_direction", -1, "1", "-1: fly the figure towards falling s (down in "
                  "the middle, and the re-entry heads upwind like the retraction); +1: rising s",
                  "Integer",
                  minimum=-1, maximum=1),
        Parameter("phi_0", 75.0 * DEG, "rad", "path elevation at the start of the transition",
                  minimum=0.0, maximum=math.pi / 2),
        Parameter("phi_set", 30.0 * DEG, "rad", "path elevation in traction",
                  minimum=0.0, maximum=math.pi / 2),
        Parameter("omega_0r", OMEGA_0R, "rad/s", "bandwidth of the path rotation",
                  minimum=1e-4, maximum=10.0),
        Parameter("tether_length_max", 800.0, "m", "tether length that ends the traction",
                  minimum=1.0, maximum=1e4),
        Parameter("tether_length_limit", 850.0, "m", "retraction starts wherever the aircraft "
                  "is once the tether reaches this length (an aircraft off the path may never "
                  "reach the trigger points)",
                  minimum=1.0, maximum=1e4),
        Parameter("tether_length_min", 350.0, "m", "tether length at the re-entry waypoint",
                  minimum=1.0, maximum=1e4),
        Parameter("transition_end", 0.9, "1", "fraction of the path rotation (and of the "
                  "set-point rise) after which the transition counts as traction",
                  minimum=0.0, maximum=1.0),
        # set points
        Parameter("force_set_traction", TRACTION_FORCE_SET, "N",
                  "tether force set point in traction",
                  minimum=0.0, maximum=1e5),
        Parameter("force_set_retraction", 200.0, "N", "tether force set point in retraction",
                  minimum=0.0, maximum=1e5),
        Parameter("force_set_avoidance", 10.0, "N", "set point while an upset is predicted",
                  minimum=0.0, maximum=1e5),
        Parameter("force_set_bandwidth", 0.5, "rad/s", "set-point filter between phases",
                  minimum=1e-3, maximum=1e12),
        Parameter("transition_force_bandwidth", 0.5, "rad/s", "set-point filter in the "
                  "transition to traction (the paper's \"shaped set point change\"; its "
                  "bandwidth is not published)",
                  minimum=1e-3, maximum=1e12),
        Parameter("transition_force_shape", 0, "1", "tether-force set point in the "
                  "transition to traction, shaped by its filter: 0 rises with the path "
                  "rotation from the retraction to the traction value; 1 the traction value "
                  "from the start of the transition; 2 the retraction value until the "
                  "transition counts as traction (1 and 2: the paper's \"shaped set point "
                  "change\", read two ways)", "Integer",
                  minimum=0, maximum=2),
        Parameter("avoidance_exit_force", 12.0, "N", "the avoidance ends once the flag is "
                  "clear and F_t at the aircraft is at or below this (paper: 1.2 x 10 N)",
                  minimum=0.0, maximum=1e5),
        Parameter("avoidance_bandwidth", 4.0, "rad/s", "set-point filter of the avoidance drop",
                  minimum=1e-3, maximum=1e12),
        Parameter("alpha_traction", 5.0 * DEG, "rad", "traction: mean angle-of-attack set "
                  "point the force margin adapts to (lift reserve for the turns)",
                  minimum=-math.pi / 4, maximum=math.pi / 4),
        Parameter("margin_gain", 0.5, "1/(rad.s)", "traction: adaptation rate of the force "
                  "margin",
                  minimum=0.0, maximum=100.0),
        Parameter("margin_limit", 0.2, "1", "traction: |force margin| limit",
                  minimum=0.0, maximum=1.0),
        Parameter("force_excess_gain", 0.5, "1", "traction: the path loop asks for this "
                  "much less force per N of ground tension above the set point (the wing "
                  "sheds a load peak faster than the acceleration-limited winch)",
                  minimum=0.0, maximum=10.0),
        Parameter("airspeed_reserve_gain", 1.0, "1/s", "traction: where the path loop needs "
                  "more lift than C_L(alpha_max), the winch slows the reel-out at this gain "
                  "times the airspeed missing (0: off)",
                  minimum=0.0, maximum=100.0),
        Parameter("airspeed_reserve_tension", 1.1, "1", "traction: the airspeed reserve acts "
                  "only while the ground tension is at most this times F_set (above, the "
                  "tension has priority and the winch may reel out)",
                  minimum=0.0, maximum=10.0),
        Parameter("launch_throttle", 1.0, "1", "propeller throttle in launch",
                  minimum=0.0, maximum=1.0),
        # guidance and path loop
        Parameter("lookahead", 60.0, "m", "intercept distance delta_0 r of the traction guidance",
                  minimum=1.0, maximum=1e4),
        Parameter("lookahead_line", 100.0, "m", "look-ahead distance of the straight-line "
                  "guidance",
                  minimum=1.0, maximum=1e4),
        Parameter("k_chi", 1.5, "1/s", "course gain",
                  minimum=0.0, maximum=100.0),
        Parameter("k_gamma", 1.0, "1/s", "path-angle gain",
                  minimum=0.0, maximum=100.0),
        Parameter("airspeed_bandwidth", 2.0, "rad/s", "low-pass of the airspeed in the "
                  "inversion: above it the wing keeps its natural force-speed damping of the "
                  "tether's axial mode (about 1 Hz) instead of cancelling it",
                  minimum=1e-3, maximum=1e12),
        Parameter("alpha_max", 9.0 * DEG, "rad", "largest angle-of-attack set point",
                  minimum=-math.pi / 4, maximum=math.pi / 4),
        Parameter("alpha_limit_intercept", math.pi / 4, "rad", "traction: the angle-of-attack "
                  "set point is at most alpha_limit_intercept + alpha_limit_slope x the "
                  "inversion's airspeed (the paper's suggested prevention, fitted by "
                  "'kiteguard alpha-limit'); the default lies above alpha_max: off",
                  minimum=-math.pi / 2, maximum=math.pi),
        Parameter("alpha_limit_slope", 0.0, "rad.s/m", "traction: change of the airspeed-"
                  "dependent angle-of-attack limit per m/s of airspeed",
                  minimum=-0.1, maximum=0.1),
        Parameter("alpha_limit_floor", ALPHA_MIN, "rad", "traction: the airspeed-dependent "
                  "limit never falls below this (default the aerodynamic model's -6 deg; a "
                  "falling limit alone drove the paper profile into a dive: "
                  "studies/beyond/alpha_limit)",
                  minimum=ALPHA_MIN, maximum=math.pi / 4),
        Parameter("lift_priority_alpha", 10.0 * DEG, "rad", "the tension gives way to the "
                  "commanded turn only where the inversion needs more lift than C_L at this "
                  "angle; above alpha_max the set point saturates first and the winch holds "
                  "the tension (giving way earlier left the slow wing without tension and "
                  "airspeed in the transition)",
                  minimum=-math.pi / 4, maximum=math.pi / 2),
        Parameter("bank_max_traction", 80.0 * DEG, "rad", "bank limit in traction",
                  minimum=0.0, maximum=math.pi / 2),
        Parameter("bank_max_retraction", 45.0 * DEG, "rad", "bank limit outside traction",
                  minimum=0.0, maximum=math.pi / 2),
        # attitude and rate loops
        Parameter("omega_attitude", 8.0, "rad/s", "bandwidth of the attitude reference models",
                  minimum=1e-3, maximum=1e3),
        Parameter("k_attitude", 4.0, "1/s", "attitude error gain",
                  minimum=0.0, maximum=1e3),
        Parameter("k_beta", 2.0, "1/s", "sideslip gain",
                  minimum=0.0, maximum=1e3),
        Parameter("rate_limit", 50.0 * DEG, "rad/s", "body-rate command limit",
                  minimum=1e-3, maximum=100.0),
        Parameter("bank_rate_limit", 30.0 * DEG, "rad/s", "rate limit of the bank reference "
                  "(below the body-rate limit, so the roll can follow it)",
                  minimum=1e-3, maximum=100.0),
        Parameter("accel_bandwidth", 2.0, "rad/s", "low-pass of the along-tether part of "
                  "the measured acceleration in the kinematic inversion (the body does not "
                  "follow the swing on the tether's axial mode, so the lift damps it)",
                  minimum=1e-3, maximum=1e12),
        Parameter("k_rate", 15.0, "1/s", "rate-loop gain",
                  minimum=0.0, maximum=1e3),
        # winch
        Parameter("kp", 0.1, "m", "winch: torque per N of ground force error",
                  minimum=0.0, maximum=100.0),
        Parameter("ki", 0.03, "m/s", "winch: integral gain on the ground force error",
                  minimum=0.0, maximum=100.0),
        Parameter("reel_speed_min_traction", -5.0, "m/s", "winch: reel-speed floor in "
                  "traction",
                  minimum=-20.0, maximum=0.0),
        Parameter("reel_speed_min_transition", -8.0, "m/s", "winch: reel-speed floor in the "
                  "transition to traction (reeling in keeps the tension and the airspeed while "
                  "the slow wing climbs to the rotated path)",
                  minimum=-20.0, maximum=0.0),
        Parameter("tether_length_floor", 200.0, "m", "winch: no reeling in below this length "
                  "(floor 0 m/s in every mode)",
                  minimum=0.0, maximum=1e4),
        Parameter("winch_load_feedforward", True, "1", "winch: cancel the measured load and "
                  "friction torque and bound the PI part by the drum's acceleration limit, with "
                  "the reel-speed floors and the airspeed reserve's ceiling; false: the paper's "
                  "plain PI from the force error to the torque", "Boolean"),
        Parameter("winch_bumpless", False, "1", "winch: bumpless PI, its integral starting at "
                  "the torque that holds the drum (r F_ground - c_f omega) and kept across mode "
                  "switches; false: zero at the start and at every switch (without the load "
                  "feed-forward the integral carries the whole load torque, about r F)",
                  "Boolean"),
        Parameter("winch_avoidance_feedforward", False, "1", "winch: while the avoidance set "
                  "point departs from the phase's (the drop to 10 N and the return), the "
                  "plain PI adds the load torque the drop releases, -r (F_set - F_set,phase), "
                  "so the drum turns to reel out at once; nominal flight is unchanged; false: "
                  "the paper's PI, whose integral carries the load torque and releases it at "
                  "k_i", "Boolean"),
        Parameter("torque_limit", 400.0, "N.m", "drum torque limit",
                  minimum=0.0, maximum=1e5),
        Parameter("initial_mode", LAUNCH, "1", "flight mode at t = 0 (0 launch, 4 transition "
                  "to traction)", "Integer",
                  minimum=0, maximum=4),
    )


    def __init__(self) -> None:
        super().__init__()
        for name, value in defaults(self.PARAMETERS).items():
            setattr(self, name, value)
        self.inputs[:] = [v["start"] for v in role_variables(self.ROLE, "input")]
        self.params = np.zeros(len(self.PARAMETERS))
        self.state = np.zeros(STATE_SIZE)
        self.initialize()

    def initialize(self) -> None:
        """Pack the parameters; set the state and the outputs from them and the inputs."""
        self.params[:] = [getattr(self, p.name) for p in self.PARAMETERS]
        reset(self.params, self.inputs, self.state, self.outputs)

    def step(self, t: float, h: float) -> None:
        advance(self.params, self.inputs, self.state, self.outputs, h)

    def compiled_step(self) -> tuple[int, list[np.ndarray]]:
        """:meth:`step` as a C function and its arrays (:mod:`..common.compiled`)."""
        return _compiled_step(), [self.params, self.inputs, self.state, self.outputs]


# positions in the arrays, named as the parameters and the role variables
Param = IntEnum("Param", [p.name for p in PumpingCycleController.PARAMETERS], start=0)
Input = IntEnum("Input", PumpingCycleController.INPUTS, start=0)
Output = IntEnum("Output", PumpingCycleController.OUTPUTS, start=0)
N_PARAMS, N_INPUTS, N_OUTPUTS = len(Param), len(Input), len(Output)


def _step_arrays(t: float, h: float, arrays: Any) -> int:
    """:func:`advance` on the arrays params, inputs, state, outputs (compiled step)."""
    try:
        advance(carray(arrays[0], N_PARAMS), carray(arrays[1], N_INPUTS),
                carray(arrays[2], STATE_SIZE), carray(arrays[3], N_OUTPUTS), h)
    except Exception:
        return EXCEPTION
    return OK


_compiled_step = compiled(_step_arrays)


@njit(cache=True)
def reset(params: np.ndarray, inputs: np.ndarray, state: np.ndarray, outputs: np.ndarray
          ) -> None:
    """Initial state and outputs."""
    state[:] = 0.0
    state[State.mode] = params[Param.initial_mode]
    state[State.path_s] = TRIGGER_POINTS[0]
    state[State.trigger_s] = TRIGGER_POINTS[0]
    state[State.last_trigger_length] = math.nan
    state[State.phi_r] = params[Param.phi_0]
    state[State.force_set] = params[Param.force_set_retraction]
    state[State.phase_force_set] = state[State.force_set]
    state[State.airspeed] = inputs[Input.airspeed]
    outputs[:] = 0.0
    outputs[Output.winch_torque_cmd] = -DRUM_RADIUS * state[State.force_set]
    outputs[Output.path_elevation] = state[State.phi_r]
    publish(params, state, outputs)


@njit(cache=True)
def advance(params: np.ndarray, inputs: np.ndarray, state: np.ndarray, outputs: np.ndarray,
            h: float) -> None:
    """One step h of the whole cascade: read ``inputs``, advance ``state``, write ``outputs``."""
    if norm(load(inputs, Input.velocity_O_x)) < FLYING_SPEED or \
            norm(load(inputs, Input.position_O_x)) < FLYING_DISTANCE:
        return  # not in flight: hold (module docstring)
    if state[State.started] == 0.0:  # enter the initial mode with the plant's first outputs
        state[State.started] = 1.0
        enter(params, inputs, state, state[State.mode])
        if params[Param.winch_bumpless] != 0.0:
            state[State.integral] = holding_integral(params, inputs, state[State.force_set])
    u_o, du_o = guidance(params, inputs, state, outputs, h)
    set_point(params, inputs, state, h)
    chi, gamma = course_and_path_angle(load(inputs, Input.velocity_O_x))
    chi_ref, gamma_ref = course_and_path_angle(u_o)
    chi_dot, gamma_dot = angle_rates(u_o, du_o)
    nu_chi = chi_dot + params[Param.k_chi] * wrap(chi_ref - chi)
    nu_gamma = gamma_dot + params[Param.k_gamma] * (gamma_ref - gamma)
    mu_set, alpha_set, accel_max = path_loop(params, inputs, state, h, nu_chi, nu_gamma, chi,
                                             gamma)
    da, de, dr = attitude_and_rates(params, inputs, state, h, mu_set, alpha_set)
    tau, integral = torque(state[State.integral], h, inputs[Input.tether_force_ground],
                           state[State.force_set], inputs[Input.reel_speed],
                           reel_speed_floor(params, inputs, state[State.mode]), accel_max,
                           params[Param.kp], params[Param.ki], params[Param.torque_limit],
                           DRUM_RADIUS, params[Param.winch_load_feedforward] != 0.0,
                           avoidance_torque(params, state))
    state[State.integral] = integral
    outputs[Output.delta_a_cmd] = da
    outputs[Output.delta_e_cmd] = de
    outputs[Output.delta_r_cmd] = dr
    outputs[Output.winch_torque_cmd] = tau
    outputs[Output.mu_a_set] = mu_set
    outputs[Output.alpha_set] = alpha_set
    publish(params, state, outputs)


@njit(cache=True)
def publish(params: np.ndarray, state: np.ndarray, outputs: np.ndarray) -> None:
    """The outputs that are state: mode, cycles, s, F_set, reference models; the throttle."""
    outputs[Output.flight_mode] = state[State.mode]
    outputs[Output.cycle_count] = state[State.cycles]
    outputs[Output.path_s] = state[State.path_s]
    outputs[Output.tether_force_set] = state[State.force_set]
    outputs[Output.mu_a_ref] = state[State.mu_ref]
    outputs[Output.alpha_ref] = state[State.alpha_ref]
    outputs[Output.throttle_cmd] = params[Param.launch_throttle] \
        if state[State.mode] == LAUNCH else 0.0


@njit(cache=True)
def enter(params: np.ndarray, inputs: np.ndarray, state: np.ndarray, mode: float) -> None:
    """Switch mode: reset the winch integral (if so set), set up the glide path, restart the
    rotation, count cycles."""
    previous = state[State.mode]
    state[State.mode] = mode
    if params[Param.winch_bumpless] == 0.0:
        state[State.integral] = 0.0
    if mode == RETRACTION or mode == LAUNCH:
        store(state, State.line_start, load(inputs, Input.position_O_x))
        store(state, State.line_end, waypoint(params, state[State.trigger_s]))
    if mode == TO_TRACTION:
        state[State.phi_r] = params[Param.phi_0]
        state[State.path_s] = state[State.trigger_s]
        state[State.last_trigger_length] = math.nan
        if previous == RETRACTION:
            state[State.cycles] += 1.0


@njit(cache=True)
def waypoint(params: np.ndarray, s: float) -> Vec:
    """Re-entry waypoint (O): the path at phi_0 and the trigger point s, at the minimum length."""
    r = params[Param.tether_length_min]
    q, _, _ = path_w(s, params[Param.path_height] / r, params[Param.path_width] / r,
                     params[Param.phi_0])
    return scale(r, mat_t_vec(rotation_wo(params[Param.wind_direction]), q))


@njit(cache=True)
def guidance(params: np.ndarray, inputs: np.ndarray, state: np.ndarray, outputs: np.ndarray,
             h: float) -> tuple[Vec, Vec]:
    """Mode transitions and the desired direction u* with its rate (both in O).

    Writes the path error and, on the figure of eight, the path elevation.
    """
    mode = state[State.mode]
    if mode == LAUNCH or mode == RETRACTION:
        u, outputs[Output.path_error], progress = line_direction(
            load(inputs, Input.position_O_x), load(state, State.line_start),
            load(state, State.line_end), params[Param.lookahead_line])
        if progress >= 1.0 or (mode == RETRACTION and inputs[Input.tether_length]
                               <= params[Param.tether_length_min]):
            enter(params, inputs, state, TO_TRACTION)
        return u, (0.0, 0.0, 0.0)
    m_wo = rotation_wo(params[Param.wind_direction])
    p_w = mat_vec(m_wo, load(inputs, Input.position_O_x))
    v_w = mat_vec(m_wo, load(inputs, Input.velocity_O_x))
    r = norm(p_w)
    a, b = params[Param.path_height] / r, params[Param.path_width] / r
    phi_r = state[State.phi_r]
    previous = state[State.path_s]
    s, _ = closest_s(p_w, previous, a, b, phi_r)
    state[State.path_s] = s
    q, t, t2 = path_w(s, a, b, phi_r)
    state[State.phi_r] = rotate(phi_r, h, elevation_gap(p_w, q), params[Param.phi_set],
                                params[Param.omega_0r])
    outputs[Output.path_elevation] = state[State.phi_r]
    u_w, du_w, outputs[Output.path_error] = traction_direction(
        p_w, v_w, inputs[Input.reel_speed], q, t, t2, params[Param.lookahead] / r,
        params[Param.path_direction])
    if mode == TO_TRACTION and rotation_progress(params, state) >= params[Param.transition_end]:
        enter(params, inputs, state, TRACTION)
    check_retraction(params, inputs, state, previous)
    return mat_t_vec(m_wo, u_w), mat_t_vec(m_wo, du_w)


@njit(cache=True)
def check_retraction(params: np.ndarray, inputs: np.ndarray, state: np.ndarray,
                     previous_s: float) -> None:
    """Trigger retraction at s = pi/2 or 3 pi/2 when the length limit is (or would be) hit.

    ``previous_s`` is the s of the step before; ``state`` holds the current one.
    """
    length = inputs[Input.tether_length]
    s = state[State.path_s]
    sign = 1.0 if params[Param.path_direction] > 0 else -1.0
    for point in TRIGGER_POINTS:
        if sign * wrap(previous_s - point) < 0.0 <= sign * wrap(s - point):
            last = state[State.last_trigger_length]
            increment = 0.0 if math.isnan(last) else length - last
            state[State.last_trigger_length] = length
            if length + increment >= params[Param.tether_length_max] \
                    or state[State.mode] == TO_RETRACTION:
                state[State.trigger_s] = point
                enter(params, inputs, state, RETRACTION)
            return
    if state[State.mode] != TO_RETRACTION and length >= params[Param.tether_length_max]:
        state[State.mode] = TO_RETRACTION
    elif state[State.mode] == TO_RETRACTION and length >= params[Param.tether_length_limit]:
        first, second = TRIGGER_POINTS
        nearer = abs(wrap(s - first)) <= abs(wrap(s - second))
        state[State.trigger_s] = first if nearer else second
        enter(params, inputs, state, RETRACTION)


@njit(cache=True)
def rotation_progress(params: np.ndarray, state: np.ndarray) -> float:
    """How far the path rotation has come: 0 at phi_0, 1 at phi_set."""
    return (params[Param.phi_0] - state[State.phi_r]) \
        / (params[Param.phi_0] - params[Param.phi_set])


@njit(cache=True)
def set_point(params: np.ndarray, inputs: np.ndarray, state: np.ndarray, h: float) -> None:
    """Shaped tether-force set point of the phase, or of the avoidance manoeuvre."""
    mode = state[State.mode]
    if inputs[Input.upset_flag] != 0.0:
        state[State.avoiding] = 1.0
    elif state[State.avoiding] != 0.0 and (
            inputs[Input.tether_force_kite] <= params[Param.avoidance_exit_force]
            or mode == RETRACTION):  # the retraction unloads the tether by itself
        state[State.avoiding] = 0.0
    shape = params[Param.transition_force_shape]
    if mode == TO_TRACTION and shape == 0.0:
        target = params[Param.force_set_retraction] + rotation_progress(params, state) * (
            params[Param.force_set_traction] - params[Param.force_set_retraction])
    elif (mode == TO_TRACTION and shape == 1.0) or mode == TRACTION or mode == TO_RETRACTION:
        target = params[Param.force_set_traction]
    else:
        target = params[Param.force_set_retraction]
    bandwidth = params[Param.transition_force_bandwidth if mode == TO_TRACTION
                       else Param.force_set_bandwidth]
    state[State.phase_force_set] = follow(state[State.phase_force_set], target, bandwidth, h)
    if state[State.avoiding] != 0.0:
        target, bandwidth = params[Param.force_set_avoidance], params[Param.avoidance_bandwidth]
    state[State.force_set] = follow(state[State.force_set], target, bandwidth, h)


@njit(cache=True)
def path_loop(params: np.ndarray, inputs: np.ndarray, state: np.ndarray, h: float,
              nu_chi: float, nu_gamma: float, chi: float, gamma: float
              ) -> tuple[float, float, float]:
    """mu_a,set, alpha_set (paper Eq. bank_set) and the winch's reel-out acceleration ceiling."""
    mode = state[State.mode]
    traction = mode == TRACTION or mode == TO_RETRACTION or mode == TO_TRACTION
    avoiding = state[State.avoiding] != 0.0
    force_ground, force_set = inputs[Input.tether_force_ground], state[State.force_set]
    if avoiding:
        force = force_set
    elif traction:  # the wing gives way to a tension above the set point
        excess = max(force_ground - force_set, 0.0)
        force = max(force_set * (1.0 + state[State.margin])
                    - params[Param.force_excess_gain] * excess, 0.0)
    else:
        force = force_ground
    p, v_k = load(inputs, Input.position_O_x), norm(load(inputs, Input.velocity_O_x))
    state[State.airspeed] = follow(state[State.airspeed], inputs[Input.airspeed],
                                   params[Param.airspeed_bandwidth], h)
    limit = params[Param.bank_max_traction] if traction else params[Param.bank_max_retraction]
    airspeed, rho = max(state[State.airspeed], 5.0), params[Param.rho]
    accel_max = math.inf
    if traction and not avoiding \
            and force_ground <= params[Param.airspeed_reserve_tension] * force_set:
        needed = bank_and_lift(nu_chi, nu_gamma, v_k, chi, gamma, p, force, airspeed, MASS, rho,
                               limit)[1]
        missing = airspeed_missing(needed, lift_coefficient(params[Param.alpha_max]), airspeed)
        if missing > 0.0 and params[Param.airspeed_reserve_gain] > 0.0:
            accel_max = -params[Param.airspeed_reserve_gain] * missing
    force = force_within_lift(nu_chi, nu_gamma, v_k, chi, gamma, p, force, airspeed, MASS, rho,
                              lift_coefficient(params[Param.lift_priority_alpha]))
    mu_set, lift = bank_and_lift(nu_chi, nu_gamma, v_k, chi, gamma, p, force, airspeed, MASS,
                                 rho, limit)
    alpha_set = min(max(alpha_for_lift(lift), ALPHA_MIN), params[Param.alpha_max])
    if traction and not avoiding:
        margin = state[State.margin] - params[Param.margin_gain] * h * (
            alpha_set - params[Param.alpha_traction])
        state[State.margin] = min(max(margin, -params[Param.margin_limit]),
                                  params[Param.margin_limit])
        alpha_limit = max(params[Param.alpha_limit_intercept]
                          + params[Param.alpha_limit_slope] * airspeed,
                          params[Param.alpha_limit_floor])
        alpha_set = min(alpha_set, alpha_limit)
    return mu_set, alpha_set, accel_max


@njit(cache=True)
def attitude_and_rates(params: np.ndarray, inputs: np.ndarray, state: np.ndarray, h: float,
                       mu_set: float, alpha_set: float) -> Vec:
    """Reference models, attitude NDI to body rates, rate NDI to surfaces, hedging.

    Returns the surface commands. The rotation of the airspeed vector enters the
    kinematic inversion from the measured acceleration (d u / dt = a_perp / v_a,
    wind rate neglected), its along-tether part low-passed at ``accel_bandwidth``.
    """
    alpha, beta = inputs[Input.alpha], inputs[Input.beta]
    quat = (inputs[Input.quat_w], inputs[Input.quat_x], inputs[Input.quat_y],
            inputs[Input.quat_z])
    mu = bank_angle(quat, alpha, beta)
    hedge = load(state, State.hedge)
    hedge_mu = hedge[0] * math.cos(alpha) + hedge[2] * math.sin(alpha)
    omega_attitude, k_attitude = params[Param.omega_attitude], params[Param.k_attitude]
    mu_ref, mu_rate = reference_model(state[State.mu_ref], state[State.mu_rate], h, mu_set,
                                      hedge_mu, omega_attitude, params[Param.bank_rate_limit])
    alpha_ref, alpha_rate = reference_model(state[State.alpha_ref], state[State.alpha_rate], h,
                                            alpha_set, hedge[1], omega_attitude, math.inf)
    state[State.mu_ref], state[State.mu_rate] = mu_ref, mu_rate
    state[State.alpha_ref], state[State.alpha_rate] = alpha_ref, alpha_rate
    nu_mu = mu_rate + k_attitude * wrap(mu_ref - mu)
    nu_alpha = alpha_rate + k_attitude * (alpha_ref - alpha)
    nu_beta = -params[Param.k_beta] * beta
    p, a = load(inputs, Input.position_O_x), load(inputs, Input.accel_O_x)
    air = sub(load(inputs, Input.velocity_O_x), load(inputs, Input.wind_O_x))
    va = max(norm(air), 1.0)
    u = divide(air, va)
    radial = unit(p)
    a_radial = dot(a, radial)
    state[State.a_radial] = follow(state[State.a_radial], a_radial,
                                   params[Param.accel_bandwidth], h)
    a = add(a, scale(state[State.a_radial] - a_radial, radial))
    chi_dot, gamma_dot = angle_rates(u, divide(sub(a, scale(dot(a, u), u)), va))
    _, gamma_a = course_and_path_angle(u)
    command = clip(body_rate_command(nu_mu, nu_alpha, nu_beta, chi_dot, gamma_dot, mu, gamma_a,
                                     alpha, beta), params[Param.rate_limit])
    omega = load(inputs, Input.omega_B_x)
    nu_omega = scale(params[Param.k_rate], sub(command, omega))
    delta, achieved = allocate(nu_omega, omega, inputs[Input.airspeed], params[Param.rho], alpha,
                               beta)
    store(state, State.hedge, sub(nu_omega, achieved))
    return delta


@njit(cache=True)
def holding_integral(params: np.ndarray, inputs: np.ndarray, force_set: float) -> float:
    """Winch PI integral whose torque holds the drum: zero acceleration at the measured load.

    The plain PI's torque is the drum's whole load, -r F_ground + c_f omega; with the load
    feed-forward the integral carries only the residual, zero.
    """
    if params[Param.winch_load_feedforward] != 0.0:
        return 0.0
    force = inputs[Input.tether_force_ground]
    hold = holding_torque(force, inputs[Input.reel_speed], DRUM_RADIUS)
    return hold - params[Param.kp] * (force - force_set)


@njit(cache=True)
def avoidance_torque(params: np.ndarray, state: np.ndarray) -> float:
    """The plain PI's avoidance feed-forward (N m): -r (F_set - F_set,phase) if switched on.

    Zero in nominal flight, where the two set points are one; during the manoeuvre it is
    the load torque the set-point drop releases, which the paper's PI leaves to its integral.
    """
    if params[Param.winch_avoidance_feedforward] != 0.0:
        return -DRUM_RADIUS * (state[State.force_set] - state[State.phase_force_set])
    return 0.0


@njit(cache=True)
def reel_speed_floor(params: np.ndarray, inputs: np.ndarray, mode: float) -> float:
    """The winch's reel-speed floor of the phase (m/s)."""
    if inputs[Input.tether_length] < params[Param.tether_length_floor]:
        return 0.0
    if mode == TRACTION or mode == TO_RETRACTION:
        return params[Param.reel_speed_min_traction]
    if mode == TO_TRACTION:
        return params[Param.reel_speed_min_transition]
    return REEL_SPEED_MIN
