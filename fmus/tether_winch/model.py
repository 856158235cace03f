"""Fechner's particle tether and the drum winch of the ground station.

Tether (Fechner 2015; paper table "Tether parameters"): ``segments`` = n_s
spring-damper segments join n_s + 1 points. Point 0 is the ground station,
fixed at the origin of O; point n_s is the attachment on the kite and moves
with the kite's position and velocity inputs; the n_s - 1 interior points
are the integrated particles (the paper's 5 particles are points 1..5 of
the default n_s = 5: 4 free ones plus the kite end). The unstretched
segment length l_s = l_t / n_s follows the reeled-out length l_t.

- Segment j (point j to j + 1, d = p_{j+1} - p_j, e = d / |d|) pulls with
  T = c_s (|d| - l_s) + d_s (e . (v_{j+1} - v_j) - v_reel / n_s) along e,
  c_s = c0 / l_s, d_s = d0 / l_s. The damper acts on the elongation rate
  d(|d| - l_s)/dt, so reeling out (l_s growing by v_reel / n_s) is not
  damped as if the segment were shortening. T = 0 when slack (|d| < l_s)
  and T >= 0 always (a rope does not push).
- Every point carries m' l_s (the end points half of it). The ground half
  rests on the ground; the kite half adds its weight to the kite force
  (its inertia, < 0.3 % of the kite's, is neglected). Total m' l_t.
- Drag per segment on the perpendicular apparent wind, half to each end:
  F_D = 0.5 rho Cd |v_perp| |d| d_t v_perp, v_a = v_w(h_mid) - (v_j + v_{j+1}) / 2,
  with the log shear mean wind (``shear_speed`` of the wind model, no
  turbulence) at the segment midpoints, sampled once per communication
  step (the midpoints move well under 1 m in one).
- No ground contact.

Winch (paper table "Ground station parameters"): J omega_dot = r F_ground -
c_f omega + tau, v_reel = r omega, with the reel acceleration limited to
+-5 m/s2 and the reel speed to -15..20 m/s.

Integration: semi-implicit (symplectic) Euler, velocity first then
position, one force evaluation per sub-step. For this lightly damped
oscillator chain it is the cheapest stable explicit scheme per unit time
(RK4 allows a 1.4x longer step for 4x the force evaluations), and unlike
implicit Euler it does not damp the slow transverse modes numerically. Its
stability limit for the stiffest axial mode (omega^2 = lam c_s / m, beta =
lam d_s / m, lam = 4 sin^2(pi (n_s - 1) / (2 n_s))) is h_crit = 4 / (beta +
sqrt(beta^2 + 4 omega^2)) (``stable_substep``), e.g. 1.2 ms at l_t = 100 m
and 8.4 ms at 500 m for n_s = 5. Each communication step uses at least
``substeps`` sub-steps and as many more as keep the sub-step at or below
half of h_crit for the shortest tether reachable in the step (0.01 s
steps: 17 sub-steps at 100 m, 8 at 180 m, 3 at 500 m). The kite end moves
along p_kite + v_kite (t - t_i) within a step (first-order hold of the
inputs), so its path stays continuous from step to step. The winch is
advanced in the same sub-steps on the bottom segment's tension.

A step is one call of a numba kernel (cached on disk) that reads the role
inputs, samples the wind, integrates and writes the role outputs in place on
preallocated arrays. The winch state (length, reel speed, reel acceleration)
is the outputs of those names. The tether's and the drum's data (c0, d0, m',
d_t, Cd, J, c_f, the limits) are in :mod:`..common.vehicle`.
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
    AIR_DENSITY,
    DRUM_FRICTION,
    DRUM_INERTIA,
    DRUM_RADIUS,
    GRAVITY,
    REEL_ACCEL_LIMIT,
    REEL_SPEED_MAX,
    REEL_SPEED_MIN,
    TETHER_DAMPING,
    TETHER_DIAMETER,
    TETHER_DRAG_COEFFICIENT,
    TETHER_MASS_PER_LENGTH,
    TETHER_STIFFNESS,
)
from ..wind.model import shear_speed

STABILITY_MARGIN = 0.5  # sub-step as a fraction of the stability limit
# the settings array; S_POINTS (n_s + 1) gives the compiled step the state's shape
S_SUBSTEPS, S_LENGTH_MIN, S_DRUM, S_BRAKE, S_RHO, S_GRAVITY, S_ACCEL_LIMIT, S_POINTS = range(8)
TOO_SHORT = 1  # status of a step refused: the tether is below length_min
# Planes of the tether array (5, n_s + 1, 3), rows j in O: the positions and velocities of
# the points 0 (ground) .. n_s (kite); per segment j (rows 0 .. n_s - 1) the tension force
# on point j, half the drag, and the mean wind at the midpoint (x, y).
P, V, F, G, W = range(5)
# Positions in the role arrays (contract order, tests/test_tether_winch.py checks them).
IN_KITE, IN_TORQUE, IN_SHEAR = 0, 6, 7  # kite position and velocity (6); shear profile (4)
OUT_FORCE_KITE, OUT_FORCE_KITE_NORM, OUT_FORCE_GROUND, OUT_LENGTH = 0, 3, 4, 5
OUT_REEL_SPEED, OUT_ACCELERATION, OUT_POWER = 6, 7, 8


@njit(cache=True)
def stable_substep(segment_length: float, segments: int) -> float:
    """Stability limit (s) of semi-implicit Euler for the stiffest axial tether mode.

    Linear chain of ``segments - 1`` particles of mass m' l_s between fixed ends;
    the limit follows from the Jury conditions omega^2 h^2 + 2 beta h < 4.
    """
    lam = 4.0 * math.sin(0.5 * math.pi * (segments - 1) / segments) ** 2
    mass = TETHER_MASS_PER_LENGTH * segment_length
    omega2 = lam * TETHER_STIFFNESS / segment_length / mass
    beta = lam * TETHER_DAMPING / segment_length / mass
    return 4.0 / (beta + math.sqrt(beta * beta + 4.0 * omega2))


class ParticleTetherWinch(Ports):
    """Particle tether + drum winch filling the ``tether_winch`` role."""

    ROLE = "tether_winch"
    PARAMETERS = (
        Parameter("length0", 100.0, "m", "initial unstretched tether length",
                  minimum=0.1, maximum=1e4),
        Parameter("segments", 5, "1", "tether segments n_s (n_s - 1 integrated particles)",
                  "Integer", minimum=2, maximum=100),
        Parameter("drum_radius", DRUM_RADIUS, "m", "winch drum radius (the controller's model "
                  "of the winch assumes vehicle.DRUM_RADIUS)", minimum=0.01, maximum=2.0),
        Parameter("brake", False, "1", "drum held by its brake: the length stays fixed",
                  "Boolean"),
        Parameter("rho", AIR_DENSITY, "kg/m3", "air density (0 switches off the tether drag)",
                  minimum=0.0, maximum=2.0),
        Parameter("gravity", GRAVITY, "m/s2", "gravitational acceleration (0: weightless tether)",
                  minimum=0.0, maximum=30.0),
        Parameter("substeps", 1, "1", "minimum integration sub-steps per communication "
                  "step (more are taken to stay within half the stability limit)", "Integer",
                  minimum=1, maximum=1000),
        Parameter("accel_limit", REEL_ACCEL_LIMIT, "m/s2", "the drive's |reel acceleration| "
                  "limit (the controller's winch PI keeps the nominal 5 m/s2: a reduced value "
                  "is a degraded drive the controller does not know of)",
                  minimum=0.0, maximum=100.0),
        Parameter("length_min", 10.0, "m", "shortest tether length accepted (the sub-steps "
                  "needed grow as 1 / length)", minimum=0.01, maximum=1e4),
    )

    def __init__(self) -> None:
        super().__init__()
        for name, value in defaults(self.PARAMETERS).items():
            setattr(self, name, value)
        self.shear_height_ref = 6.096  # the contract's start values
        self.shear_roughness = 0.04572
        self.tether_length = float(self.length0)

    def initialize(self) -> None:
        """Check the parameters, allocate the state and hang the tether at rest."""
        n = int(self.segments)
        if n < 2:
            raise ValueError(f"segments must be >= 2, got {self.segments}")
        if self.drum_radius <= 0.0 or self.length_min <= 0.0:
            raise ValueError("drum_radius and length_min must be positive")
        if self.length0 < self.length_min:
            raise ValueError(f"length0 = {self.length0} m is below length_min = "
                             f"{self.length_min} m")
        self.tether_length = float(self.length0)
        self.reel_speed = 0.0
        self.winch_acceleration = 0.0
        self._tether = np.zeros((5, n + 1, 3))
        self._tether[P, n] = self.inputs[IN_KITE:IN_KITE + 3]
        self._tether[V, n] = self.inputs[IN_KITE + 3:IN_KITE + 6]
        self._hang()
        self._settings = np.array([max(int(self.substeps), 1), self.length_min,
                                   self.drum_radius, bool(self.brake), self.rho, self.gravity,
                                   self.accel_limit, n + 1], dtype=float)
        _start(self.inputs, self.outputs, self._tether, self._settings[S_RHO],
               self._settings[S_GRAVITY])

    def step(self, t: float, h: float) -> None:
        """Advance tether and winch from t to t + h (inputs held, kite end on p + v t)."""
        status = _step(self.inputs, self.outputs, self._tether, self._settings, h)
        if status != OK:
            raise ValueError(self.failure(status))

    def failure(self, status: int) -> str:
        """What the step's ``status`` means (the words of its exception)."""
        return (f"tether length {self.tether_length:.3f} m is below length_min "
                f"= {self.length_min} m")

    def compiled_step(self) -> tuple[int, list[np.ndarray]]:
        """:meth:`step` as a C function and its arrays (:mod:`..common.compiled`)."""
        return _compiled_step(), [self.inputs, self.outputs, self._tether, self._settings]

    def points_O(self) -> list[tuple[float, float, float]]:
        """Positions (m, frame O) of the points 0 (ground) .. n_s (kite)."""
        return [tuple(point) for point in self._tether[P].tolist()]

    def velocities_O(self) -> list[tuple[float, float, float]]:
        """Velocities (m/s, frame O) of the points 0 (ground) .. n_s (kite)."""
        return [tuple(velocity) for velocity in self._tether[V].tolist()]

    def point_masses(self) -> list[float]:
        """Masses (kg) of the points 0 .. n_s: m' l_s inside, half of it at the ends."""
        n = int(self.segments)
        m = TETHER_MASS_PER_LENGTH * self.tether_length / n
        return [0.5 * m] + [m] * (n - 1) + [0.5 * m]

    def _hang(self) -> None:
        """Interior particles at rest on the static lumped-mass catenary through the ends.

        Shooting from the ground: in the vertical plane of the kite, the bottom
        segment's tension vector (H, V) fixes every segment's tension (each
        particle adds its weight) and so its stretched length; Newton on (H, V)
        puts the top end on the kite. Without a solution (slack and weightless,
        or a slack tether hanging straight down) the particles go on the
        straight line at rest.
        """
        p = self._tether[P]
        n = len(p) - 1
        kx, ky, kz = p[n].tolist()
        horizontal = math.hypot(kx, ky)
        ux, uy = (kx / horizontal, ky / horizontal) if horizontal > 1e-9 else (1.0, 0.0)
        points = _catenary(horizontal, -kz, self.tether_length, n, self.gravity)
        for i in range(1, n):
            if points is None:
                p[i] = kx * i / n, ky * i / n, kz * i / n
            else:
                s, height = points[i]
                p[i] = s * ux, s * uy, -height


@njit(cache=True)
def _start(inputs: np.ndarray, outputs: np.ndarray, tether: np.ndarray, rho: float,
           gravity: float) -> None:
    """Outputs of the tether as it hangs, for the current inputs and winch state."""
    _sample_wind(inputs, tether)
    force_ground = _forces(tether, outputs[OUT_LENGTH], outputs[OUT_REEL_SPEED], rho)
    _publish(outputs, tether, force_ground, gravity)


@njit(cache=True)
def _step(inputs: np.ndarray, outputs: np.ndarray, tether: np.ndarray, settings: np.ndarray,
          h: float) -> int:
    """One communication step h; ``TOO_SHORT`` (and nothing done) if the tether is below
    length_min, else ``OK``."""
    substeps, length_min = int(settings[S_SUBSTEPS]), settings[S_LENGTH_MIN]
    drum_radius, brake = settings[S_DRUM], settings[S_BRAKE] != 0.0
    rho, gravity, accel_limit = settings[S_RHO], settings[S_GRAVITY], settings[S_ACCEL_LIMIT]
    n = tether.shape[1] - 1
    length = outputs[OUT_LENGTH]
    if length < length_min:
        return TOO_SHORT
    shortest = max(length + REEL_SPEED_MIN * h, length_min)  # in this step
    n_sub = max(substeps, 1,
                math.ceil(h / (STABILITY_MARGIN * stable_substep(shortest / n, n))))
    for a in range(3):
        tether[P, n, a] = inputs[IN_KITE + a]
        tether[V, n, a] = inputs[IN_KITE + 3 + a]
    _sample_wind(inputs, tether)
    force_ground = _advance(inputs, outputs, tether, n_sub, h / n_sub, drum_radius, brake,
                            rho, gravity, accel_limit)
    _publish(outputs, tether, force_ground, gravity)
    return OK


N_INPUTS, N_OUTPUTS = len(ParticleTetherWinch.INPUTS), len(ParticleTetherWinch.OUTPUTS)


def _step_arrays(t: float, h: float, arrays: Any) -> int:
    """:func:`_step` on the arrays inputs, outputs, tether state, settings (compiled step)."""
    try:
        settings = carray(arrays[3], S_POINTS + 1)
        return _step(carray(arrays[0], N_INPUTS), carray(arrays[1], N_OUTPUTS),
                     carray(arrays[2], (5, int(settings[S_POINTS]), 3)), settings, h)
    except Exception:
        return EXCEPTION


_compiled_step = compiled(_step_arrays)


@njit(cache=True)
def _sample_wind(inputs: np.ndarray, tether: np.ndarray) -> None:
    """Log-shear mean wind at the segment midpoints (blows towards wind_direction)."""
    p, w = tether[P], tether[W]
    speed_ref, height_ref, roughness, direction = (inputs[IN_SHEAR], inputs[IN_SHEAR + 1],
                                                   inputs[IN_SHEAR + 2], inputs[IN_SHEAR + 3])
    c, s = math.cos(direction), math.sin(direction)
    for j in range(tether.shape[1] - 1):
        speed = shear_speed(-0.5 * (p[j, 2] + p[j + 1, 2]), speed_ref, height_ref, roughness)
        w[j, 0], w[j, 1] = speed * c, speed * s


@njit(cache=True)
def _publish(outputs: np.ndarray, tether: np.ndarray, force_ground: float,
             gravity: float) -> None:
    """Outputs from the last evaluation: kite force (tension, half drag, half weight), power."""
    n = tether.shape[1] - 1
    top_weight = 0.5 * TETHER_MASS_PER_LENGTH * outputs[OUT_LENGTH] / n * gravity
    for a in range(3):
        outputs[OUT_FORCE_KITE + a] = tether[G, n - 1, a] - tether[F, n - 1, a]
    outputs[OUT_FORCE_KITE + 2] += top_weight
    outputs[OUT_FORCE_KITE_NORM] = math.sqrt(outputs[OUT_FORCE_KITE] ** 2
                                             + outputs[OUT_FORCE_KITE + 1] ** 2
                                             + outputs[OUT_FORCE_KITE + 2] ** 2)
    outputs[OUT_FORCE_GROUND] = force_ground
    outputs[OUT_POWER] = force_ground * outputs[OUT_REEL_SPEED]


@njit(cache=True)
def _forces(tether: np.ndarray, length: float, reel_speed: float, rho: float) -> float:
    """Fill the segment tension forces and half drags; return the ground tension."""
    p, v, f, g, w = tether[P], tether[V], tether[F], tether[G], tether[W]
    n = tether.shape[1] - 1
    l_s = length / n
    c_s, d_s = TETHER_STIFFNESS / l_s, TETHER_DAMPING / l_s
    reel_rate = reel_speed / n  # d l_s / dt
    k_drag = 0.25 * rho * TETHER_DRAG_COEFFICIENT * TETHER_DIAMETER  # half of 0.5 rho Cd d_t
    tension_ground = 0.0
    for j in range(n):
        dx, dy, dz = p[j + 1, 0] - p[j, 0], p[j + 1, 1] - p[j, 1], p[j + 1, 2] - p[j, 2]
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        inv = 1.0 / dist if dist > 1e-9 else 0.0  # coincident points: no direction
        ex, ey, ez = dx * inv, dy * inv, dz * inv
        tension = 0.0
        if dist > l_s:
            tension = c_s * (dist - l_s) + d_s * (
                ex * (v[j + 1, 0] - v[j, 0]) + ey * (v[j + 1, 1] - v[j, 1])
                + ez * (v[j + 1, 2] - v[j, 2]) - reel_rate)
            if tension < 0.0:
                tension = 0.0
            if j == 0:
                tension_ground = tension
        f[j, 0], f[j, 1], f[j, 2] = tension * ex, tension * ey, tension * ez
        ax = w[j, 0] - 0.5 * (v[j, 0] + v[j + 1, 0])
        ay = w[j, 1] - 0.5 * (v[j, 1] + v[j + 1, 1])
        az = -0.5 * (v[j, 2] + v[j + 1, 2])
        along = ax * ex + ay * ey + az * ez
        ax, ay, az = ax - along * ex, ay - along * ey, az - along * ez
        coef = k_drag * dist * math.sqrt(ax * ax + ay * ay + az * az)
        g[j, 0], g[j, 1], g[j, 2] = coef * ax, coef * ay, coef * az
    return tension_ground


@njit(cache=True)
def _advance(inputs: np.ndarray, outputs: np.ndarray, tether: np.ndarray, n_sub: int, dt: float,
             r: float, brake: bool, rho: float, gravity: float, accel_limit: float) -> float:
    """``n_sub`` semi-implicit Euler sub-steps of tether and winch; return the ground tension.

    The kite end starts at the kite's position and moves with its velocity
    (inputs); the points and the winch state in ``outputs`` (length, reel
    speed, reel acceleration) are updated in place.
    """
    p, v, f, g = tether[P], tether[V], tether[F], tether[G]
    n = tether.shape[1] - 1
    length, speed = outputs[OUT_LENGTH], outputs[OUT_REEL_SPEED]
    accel_out, tau = outputs[OUT_ACCELERATION], inputs[IN_TORQUE]
    for k in range(1, n_sub + 1):
        tension_ground = _forces(tether, length, speed, rho)
        l_s = length / n
        scale = dt / (TETHER_MASS_PER_LENGTH * l_s)
        weight = TETHER_MASS_PER_LENGTH * l_s * gravity
        # winch: drum dynamics, then the reel acceleration and speed limits
        if brake:
            new_speed = 0.0
        else:
            accel = r * (r * tension_ground - DRUM_FRICTION * speed / r + tau) / DRUM_INERTIA
            accel = min(max(accel, -accel_limit), accel_limit)
            new_speed = min(max(speed + dt * accel, REEL_SPEED_MIN), REEL_SPEED_MAX)
        accel_out = (new_speed - speed) / dt
        speed = new_speed
        length += dt * speed
        # interior particles: kick with the forces of the old state, then drift
        ax, ay, az = g[0, 0] - f[0, 0], g[0, 1] - f[0, 1], g[0, 2] - f[0, 2] + weight
        for i in range(1, n):
            v[i, 0] += scale * (ax + f[i, 0] + g[i, 0])
            v[i, 1] += scale * (ay + f[i, 1] + g[i, 1])
            v[i, 2] += scale * (az + f[i, 2] + g[i, 2])
            p[i, 0] += dt * v[i, 0]
            p[i, 1] += dt * v[i, 1]
            p[i, 2] += dt * v[i, 2]
            ax, ay, az = g[i, 0] - f[i, 0], g[i, 1] - f[i, 1], g[i, 2] - f[i, 2] + weight
        tk = k * dt
        for a in range(3):
            p[n, a] = inputs[IN_KITE + a] + inputs[IN_KITE + 3 + a] * tk
    outputs[OUT_LENGTH], outputs[OUT_REEL_SPEED], outputs[OUT_ACCELERATION] = \
        length, speed, accel_out
    return _forces(tether, length, speed, rho)


def _catenary(horizontal: float, height: float, length: float, n: int,
              gravity: float) -> list[tuple[float, float]] | None:
    """Points (horizontal, height) 0 .. n of the static lumped-mass catenary, or None."""
    l_s = length / n
    c_s = TETHER_STIFFNESS / l_s
    weight = TETHER_MASS_PER_LENGTH * l_s * gravity
    chord = math.hypot(horizontal, height)
    if chord < 1e-9:
        return None
    pull = max(TETHER_STIFFNESS * (chord / length - 1.0), weight * n)
    tension_h = pull * horizontal / chord
    tension_v = pull * height / chord - 0.5 * weight * (n - 1)
    for _ in range(50):
        s = z = 0.0
        j_hh = j_hv = j_vv = 0.0
        for i in range(n):
            th, tv = tension_h, tension_v + i * weight
            mag = math.hypot(th, tv)
            if mag < 1e-9:
                return None
            k = l_s / mag + 1.0 / c_s
            s += k * th
            z += k * tv
            q = l_s / mag**3
            j_hh += k - q * th * th
            j_hv -= q * th * tv
            j_vv += k - q * tv * tv
        r_h, r_v = horizontal - s, height - z
        if math.hypot(r_h, r_v) < 1e-10 * chord:
            break
        det = j_hh * j_vv - j_hv * j_hv
        if abs(det) < 1e-300:
            return None
        tension_h = max(tension_h + (j_vv * r_h - j_hv * r_v) / det, 0.0)
        tension_v += (j_hh * r_v - j_hv * r_h) / det
    else:
        return None
    points = [(0.0, 0.0)]
    for i in range(n):
        th, tv = tension_h, tension_v + i * weight
        k = l_s / math.hypot(th, tv) + 1.0 / c_s
        points.append((points[-1][0] + k * th, points[-1][1] + k * tv))
    return points
