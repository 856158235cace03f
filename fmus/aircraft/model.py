"""6-DoF rigid-body AP2-class aircraft (paper: "Aircraft, Ground Station and Wind Models").

Frames: O is north-east-down with its origin at the ground station; B is the
body frame (x forward, y right, z down). The state is position_O,
velocity_O (inertial), the attitude quaternion q (B -> O, scalar first) and
the body rates omega_B:

    d position_O / dt = velocity_O
    m d velocity_O / dt = R(q) (F_aero_B + F_prop_B) + F_tether_O + m g z_O
    d q / dt = q * (0, omega_B) / 2
    J d omega_B / dt = M_aero_B - omega_B x J omega_B

The tether force acts at the centre of gravity (no moment, as in the paper).
The aerodynamic model and its continuation outside the validity of the fit
are in :mod:`.aero`. The airspeed vector is velocity_O minus wind_O.

Propeller (Beard & McLain p. 53), along x_B:
T = rho S_p C_p ((k_motor throttle)^2 - Va^2) / 2, floored at zero (a
windmilling propeller is not modelled: the launch motor folds). Chosen AP2
values: the Aerosonde S_p = 0.2027 m2, C_p = 1 with k_motor = 40 m/s, giving
199 N static thrust (T/W 0.55) and 149 N at 20 m/s; at full throttle with
delta_e = -0.03 rad the aircraft climbs steadily at about 20 m/s airspeed
and 19 deg flight-path angle (6.6 m/s climb rate).

Actuators: first order with bandwidth 35 rad/s, rate limit 115 deg/s and
deflection limits 20/20/30 deg (paper table): per half sub-step the exact
exponential approach to the (limited) command, its change limited by the
rate, which is exact both below and at the rate limit. The surfaces start
at zero deflection; the outputs delta_a/e/r are the actual deflections.

Integration: classic RK4 with ``substeps`` per communication step, inputs
held; the actuators are sampled at the RK4 stage times; the quaternion is
normalised after every sub-step. ``rho = 0`` switches off aerodynamics and
propeller (both scale with the air density) and ``gravity = 0`` the weight:
a torque-free rigid body, used to check the integrator.

A step is one call of a numba kernel (cached on disk) that reads the role
inputs, advances the state and writes the role outputs, all in preallocated
arrays: it allocates nothing and leaves no work to Python.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import carray, njit

from ..common.compiled import EXCEPTION, OK, compiled
from ..common.parameters import Parameter, defaults
from ..common.ports import Ports
from ..common.vehicle import (
    ACTUATOR_BANDWIDTH,
    ACTUATOR_RATE,
    AIR_DENSITY,
    AREA,
    CHORD,
    DEFLECTION_LIMITS,
    DET_XZ,
    GRAVITY,
    JX,
    JXZ,
    JY,
    JZ,
    MASS,
    PROP_AREA,
    PROP_C,
    PROP_K,
    SPAN,
)
from .aero import coefficients

MIN_AIRSPEED = 1e-6  # m/s, below it alpha, beta and the aerodynamic forces are zero
BODY_SIZE = 13  # position_O (3), velocity_O (3), quaternion B -> O (w, x, y, z), omega_B (3)
STATE_SIZE = BODY_SIZE + 3  # and the surface deflections (aileron, elevator, rudder)
# Rows of the work array: the four RK4 stage derivatives, a stage state, the inputs held
# over a step (wind_O (3), tether force + weight in O (3), rho S / 2, rho S_p C_p / 2,
# (k_motor throttle)^2, the mass) and the surfaces' row: commands within the limits (0:3),
# mid-step deflections (3:6).
K1, K2, K3, K4, STAGE, HELD, SURFACES = range(7)
S_SUBSTEPS, S_RHO, S_GRAVITY, S_MASS = range(4)  # the settings array
CRASHED = 1  # status of a step that ended below the ground
# Positions in the role arrays (contract order, tests/test_aircraft.py checks them).
IN_COMMANDS, IN_THROTTLE, IN_TETHER_FORCE, IN_WIND = 0, 3, 4, 7
OUT_POSITION, OUT_VELOCITY, OUT_ACCEL, OUT_QUAT, OUT_EULER, OUT_OMEGA = 0, 3, 6, 9, 13, 16
OUT_AIR_DATA, OUT_A_Z_TAU, OUT_DEFLECTIONS = 19, 22, 23


def euler_to_quat(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of B -> O for z-y-x Euler angles (yaw, then pitch, then roll)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


@njit(cache=True)
def rotation(w: float, x: float, y: float, z: float) -> tuple[float, ...]:
    """Row-major rotation matrix B -> O (v_O = R v_B) of a unit quaternion."""
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))


class RigidBodyAircraft(Ports):
    """AP2 6-DoF aircraft filling the ``aircraft`` role."""

    ROLE = "aircraft"
    PARAMETERS = (
        Parameter("position0_O_x", 0.0, "m", "initial position, north", minimum=-1e5, maximum=1e5),
        Parameter("position0_O_y", 0.0, "m", "initial position, east", minimum=-1e5, maximum=1e5),
        Parameter("position0_O_z", -100.0, "m", "initial position, down",
                  minimum=-2e4, maximum=0.0),
        Parameter("velocity0_O_x", 0.0, "m/s", "initial inertial velocity, north",
                  minimum=-300.0, maximum=300.0),
        Parameter("velocity0_O_y", 0.0, "m/s", "initial inertial velocity, east",
                  minimum=-300.0, maximum=300.0),
        Parameter("velocity0_O_z", 0.0, "m/s", "initial inertial velocity, down",
                  minimum=-300.0, maximum=300.0),
        Parameter("roll0", 0.0, "rad", "initial z-y-x Euler roll angle of B relative to O",
                  minimum=-7.0, maximum=7.0),
        Parameter("pitch0", 0.0, "rad", "initial z-y-x Euler pitch angle of B relative to O",
                  minimum=-math.pi / 2, maximum=math.pi / 2),
        Parameter("yaw0", 0.0, "rad", "initial z-y-x Euler yaw angle of B relative to O",
                  minimum=-7.0, maximum=7.0),
        Parameter("omega0_B_x", 0.0, "rad/s", "initial body roll rate p",
                  minimum=-50.0, maximum=50.0),
        Parameter("omega0_B_y", 0.0, "rad/s", "initial body pitch rate q",
                  minimum=-50.0, maximum=50.0),
        Parameter("omega0_B_z", 0.0, "rad/s", "initial body yaw rate r",
                  minimum=-50.0, maximum=50.0),
        Parameter("rho", AIR_DENSITY, "kg/m3", "air density (0 switches off aerodynamics and "
                  "propeller)", minimum=0.0, maximum=2.0),
        Parameter("gravity", GRAVITY, "m/s2", "gravitational acceleration (0 switches off the "
                  "weight)", minimum=0.0, maximum=30.0),
        Parameter("mass", MASS, "kg", "aircraft mass (the inertia stays the AP2's, and the "
                  "controller's inversion keeps the nominal mass: a mass uncertainty)",
                  minimum=1.0, maximum=1000.0),
        Parameter("substeps", 2, "1", "RK4 sub-steps per communication step", "Integer",
                  minimum=1, maximum=100),
    )

    def __init__(self) -> None:
        super().__init__()
        for name, value in defaults(self.PARAMETERS).items():
            setattr(self, name, value)
        self._state = np.zeros(STATE_SIZE)
        self._work = np.zeros((SURFACES + 1, BODY_SIZE))
        self.initialize()

    def initialize(self) -> None:
        """Set the state from the parameters and the outputs from the initial inputs."""
        self._state[:BODY_SIZE] = (
            self.position0_O_x, self.position0_O_y, self.position0_O_z,
            self.velocity0_O_x, self.velocity0_O_y, self.velocity0_O_z,
            *euler_to_quat(self.roll0, self.pitch0, self.yaw0),
            self.omega0_B_x, self.omega0_B_y, self.omega0_B_z)
        self._state[BODY_SIZE:] = 0.0
        self._settings = np.array([max(int(self.substeps), 1), self.rho, self.gravity,
                                   self.mass], dtype=float)
        _start(self.inputs, self.outputs, self._state, self._work, *self._settings[S_RHO:])

    def step(self, t: float, h: float) -> None:
        """Advance from t to t + h with the inputs held."""
        status = _step(self.inputs, self.outputs, self._state, self._work, self._settings, h)
        if status != OK:
            raise RuntimeError(self.failure(status))

    def failure(self, status: int) -> str:
        """What the step's ``status`` means (the words of its exception)."""
        return f"crashed: altitude {-self._state[2]:.2f} m is below the ground"

    def compiled_step(self) -> tuple[int, list[np.ndarray]]:
        """:meth:`step` as a C function and its arrays (:mod:`..common.compiled`)."""
        return _compiled_step(), [self.inputs, self.outputs, self._state, self._work,
                                  self._settings]


@njit(cache=True)
def _start(inputs: np.ndarray, outputs: np.ndarray, state: np.ndarray, work: np.ndarray,
           rho: float, gravity: float, mass: float) -> None:
    """Outputs of the current state for the current inputs."""
    _hold(inputs, rho, gravity, mass, work)
    _publish(state, work, outputs)


@njit(cache=True)
def _step(inputs: np.ndarray, outputs: np.ndarray, state: np.ndarray, work: np.ndarray,
          settings: np.ndarray, h: float) -> int:
    """One communication step h in ``settings[S_SUBSTEPS]`` RK4 sub-steps; ``CRASHED`` if it
    ends below the ground, else ``OK``."""
    substeps = int(settings[S_SUBSTEPS])
    _hold(inputs, settings[S_RHO], settings[S_GRAVITY], settings[S_MASS], work)
    advance(state, work, h / substeps, substeps)
    _publish(state, work, outputs)
    return CRASHED if state[2] > 0.0 else OK


N_INPUTS, N_OUTPUTS = len(RigidBodyAircraft.INPUTS), len(RigidBodyAircraft.OUTPUTS)


def _step_arrays(t: float, h: float, arrays: Any) -> int:
    """:func:`_step` on the arrays inputs, outputs, state, work, settings (compiled step)."""
    try:
        return _step(carray(arrays[0], N_INPUTS), carray(arrays[1], N_OUTPUTS),
                     carray(arrays[2], STATE_SIZE), carray(arrays[3], (SURFACES + 1, BODY_SIZE)),
                     carray(arrays[4], 4), h)
    except Exception:
        return EXCEPTION


_compiled_step = compiled(_step_arrays)


@njit(cache=True)
def _hold(inputs: np.ndarray, rho: float, gravity: float, mass: float,
          work: np.ndarray) -> None:
    """Collect the inputs held over a step into the work array (see ``HELD``, ``SURFACES``)."""
    held, commands = work[HELD], work[SURFACES, :3]
    for i in range(3):
        held[i] = inputs[IN_WIND + i]
        held[3 + i] = inputs[IN_TETHER_FORCE + i]
        commands[i] = min(max(inputs[IN_COMMANDS + i], -DEFLECTION_LIMITS[i]),
                          DEFLECTION_LIMITS[i])
    held[5] += mass * gravity
    held[6] = 0.5 * rho * AREA
    held[7] = 0.5 * rho * PROP_AREA * PROP_C
    outflow = PROP_K * min(max(inputs[IN_THROTTLE], 0.0), 1.0)
    held[8] = outflow * outflow
    held[9] = mass


@njit(cache=True)
def _publish(state: np.ndarray, work: np.ndarray, outputs: np.ndarray) -> None:
    """Role outputs of the current state (accel_O from the held inputs)."""
    d = work[K1]
    airspeed, alpha, beta = derivative(state, state[BODY_SIZE:], work[HELD], d)
    for i in range(3):
        outputs[OUT_POSITION + i] = state[i]
        outputs[OUT_VELOCITY + i] = state[3 + i]
        outputs[OUT_ACCEL + i] = d[3 + i]
        outputs[OUT_OMEGA + i] = state[10 + i]
        outputs[OUT_DEFLECTIONS + i] = state[BODY_SIZE + i]
    for i in range(4):
        outputs[OUT_QUAT + i] = state[6 + i]
    r00, _, _, r10, _, _, r20, r21, r22 = rotation(state[6], state[7], state[8], state[9])
    outputs[OUT_EULER] = math.atan2(r21, r22)
    outputs[OUT_EULER + 1] = math.asin(min(max(-r20, -1.0), 1.0))
    outputs[OUT_EULER + 2] = math.atan2(r10, r00)
    outputs[OUT_AIR_DATA] = airspeed
    outputs[OUT_AIR_DATA + 1] = alpha
    outputs[OUT_AIR_DATA + 2] = beta
    x, y, z = state[0], state[1], state[2]
    dist = math.sqrt(x * x + y * y + z * z)
    outputs[OUT_A_Z_TAU] = -(d[3] * x + d[4] * y + d[5] * z) / dist if dist > 0.0 else 0.0


@njit(cache=True)
def derivative(s: np.ndarray, surf: np.ndarray, held: np.ndarray,
               out: np.ndarray) -> tuple[float, float, float]:
    """Time derivative of state ``s`` into ``out`` for the held inputs and deflections.

    Returns the air data (airspeed, alpha, beta) of ``s``.
    """
    vx, vy, vz = s[3], s[4], s[5]
    qw, qx, qy, qz = s[6], s[7], s[8], s[9]
    p, q, r = s[10], s[11], s[12]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation(qw, qx, qy, qz)
    ax, ay, az = vx - held[0], vy - held[1], vz - held[2]  # airspeed vector in O
    u = r00 * ax + r10 * ay + r20 * az  # airspeed vector in B: R^T (v_O - wind_O)
    v = r01 * ax + r11 * ay + r21 * az
    w = r02 * ax + r12 * ay + r22 * az
    va = math.sqrt(u * u + v * v + w * w)
    fx_b = fy_b = fz_b = l_b = m_b = n_b = 0.0
    alpha = beta = 0.0
    if va > MIN_AIRSPEED:
        alpha = math.atan2(w, u)
        beta = math.asin(min(max(v / va, -1.0), 1.0))
        k = 0.5 / va
        cx, cy, cz, cl, cm, cn = coefficients(alpha, beta, p * SPAN * k, q * CHORD * k,
                                              r * SPAN * k, surf[0], surf[1], surf[2])
        qbar_s = held[6] * va * va
        fx_b, fy_b, fz_b = qbar_s * cx, qbar_s * cy, qbar_s * cz
        l_b, m_b, n_b = qbar_s * SPAN * cl, qbar_s * CHORD * cm, qbar_s * SPAN * cn
    fx_b += max(held[7] * (held[8] - va * va), 0.0)
    # Euler's equations: J omega_dot = M - omega x (J omega), J with the xz product.
    hx, hy, hz = JX * p + JXZ * r, JY * q, JXZ * p + JZ * r
    mx = l_b - (q * hz - r * hy)
    my = m_b - (r * hx - p * hz)
    mz = n_b - (p * hy - q * hx)
    out[0], out[1], out[2] = vx, vy, vz
    out[3] = (r00 * fx_b + r01 * fy_b + r02 * fz_b + held[3]) / held[9]
    out[4] = (r10 * fx_b + r11 * fy_b + r12 * fz_b + held[4]) / held[9]
    out[5] = (r20 * fx_b + r21 * fy_b + r22 * fz_b + held[5]) / held[9]
    out[6] = 0.5 * (-qx * p - qy * q - qz * r)
    out[7] = 0.5 * (qw * p + qy * r - qz * q)
    out[8] = 0.5 * (qw * q - qx * r + qz * p)
    out[9] = 0.5 * (qw * r + qx * q - qy * p)
    out[10] = (JZ * mx - JXZ * mz) / DET_XZ
    out[11] = my / JY
    out[12] = (JX * mz - JXZ * mx) / DET_XZ
    return va, alpha, beta


@njit(cache=True)
def advance(s: np.ndarray, work: np.ndarray, dt: float, n: int) -> None:
    """``n`` RK4 sub-steps of ``dt`` of state ``s`` (body and deflections), in place."""
    half = 0.5 * dt
    gain = 1.0 - math.exp(-ACTUATOR_BANDWIDTH * half)
    max_change = ACTUATOR_RATE * half
    k1, k2, k3, k4, stage, held = work[K1], work[K2], work[K3], work[K4], work[STAGE], work[HELD]
    surf, commands, surf_mid = s[BODY_SIZE:], work[SURFACES, :3], work[SURFACES, 3:6]
    for _ in range(n):
        _actuate(surf, commands, gain, max_change, surf_mid)
        derivative(s, surf, held, k1)
        for i in range(BODY_SIZE):
            stage[i] = s[i] + half * k1[i]
        derivative(stage, surf_mid, held, k2)
        for i in range(BODY_SIZE):
            stage[i] = s[i] + half * k2[i]
        derivative(stage, surf_mid, held, k3)
        for i in range(BODY_SIZE):
            stage[i] = s[i] + dt * k3[i]
        _actuate(surf_mid, commands, gain, max_change, surf)
        derivative(stage, surf, held, k4)
        for i in range(BODY_SIZE):
            s[i] += dt / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        norm = math.sqrt(s[6] * s[6] + s[7] * s[7] + s[8] * s[8] + s[9] * s[9])
        for i in range(6, 10):
            s[i] /= norm


@njit(cache=True)
def _actuate(surf: np.ndarray, commands: np.ndarray, gain: float, max_change: float,
             out: np.ndarray) -> None:
    """Deflections ``out`` after one half sub-step of the rate-limited first-order actuators.

    ``gain`` = 1 - exp(-bandwidth dt) (exact first-order step), ``max_change`` =
    rate limit times dt; the commands are already inside the deflection limits,
    so the result is too. ``out`` may be ``surf``.
    """
    for i in range(3):
        change = gain * (commands[i] - surf[i])
        out[i] = surf[i] + min(max(change, -max_change), max_change)
