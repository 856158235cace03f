"""The AP2-class AWE system's data, defined once: aircraft, aerodynamics, tether, winch, limits.

The plant models (:mod:`..aircraft`, :mod:`..tether_winch`) and the
controller's internal model of the plant read these numbers from here. SI
units; body frame B: x forward, y right, z down. Sources: the aircraft,
inertia and aerodynamic fit are the Ampyx AP2 reference model (Malz et al.
2019, Licitra's fit, via awebox); actuators, tether and ground station are
the paper's tables; the propeller and the drum radius are this project's
choices for the AP2 (see the aircraft model for the propeller).

Numba's cached kernels freeze these numbers when they are compiled; the cache
folder is keyed on the package's sources (:mod:`..numba_cache`), so an edit
here reaches every kernel on the next import.
"""

from __future__ import annotations

import math

# --- environment -------------------------------------------------------------------------

AIR_DENSITY = 1.225  # kg/m3, ISA sea level (the default of every model's ``rho``)
GRAVITY = 9.81  # m/s2

# --- aircraft: mass, inertia, geometry -------------------------------------------------

MASS = 36.8  # kg
# Inertia tensor in B: [[JX, 0, JXZ], [0, JY, 0], [JXZ, 0, JZ]] kg m2. The off-diagonal
# entry of the tensor is +0.47 (Jxz = -0.47 in the J = [.., -Jxz; ..] notation).
JX, JY, JZ, JXZ = 25.0, 32.0, 56.0, 0.47  # kg m2
DET_XZ = JX * JZ - JXZ * JXZ  # kg2 m4, determinant of the x-z block of the inertia tensor
SPAN = 5.5  # m, reference span b
AREA = 3.0  # m2, reference area S
CHORD = AREA / SPAN  # m, reference chord c

# --- aerodynamic coefficients ----------------------------------------------------------

ALPHA_MIN = math.radians(-6.0)  # rad, validity of the fit in the angle of attack
ALPHA_MAX = math.radians(9.0)  # rad

AERO_INPUTS = ("beta", "p_hat", "q_hat", "r_hat", "delta_a", "delta_e", "delta_r")
"""Inputs the coefficients are linear in: sideslip (rad), non-dimensional body rates
p b / (2 Va), q c / (2 Va), r b / (2 Va), surface deflections (rad)."""

AERO_COEFFICIENTS: dict[str, tuple[float, tuple[float, float], dict[str, tuple[float, ...]]]] = {
    # coefficient: (constant, static alpha entries (a1, a2): a1 alpha + a2 alpha^2,
    #               {input: multiplier (d0, d1, d2): (d0 + d1 alpha + d2 alpha^2) input})
    "CX": (-0.0293, (0.4784, 2.5549),
           {"q_hat": (-0.6029, 4.4124), "delta_e": (-0.0106, 0.1115)}),
    "CY": (0.0, (0.0, 0.0),
           {"beta": (-0.1855, -0.0299, 0.0936), "p_hat": (-0.1022, -0.0140, 0.0496),
            "r_hat": (0.1694, 0.1368), "delta_a": (-0.0514, -0.0024, 0.0579),
            "delta_r": (0.10325, 0.0268, -0.1036)}),
    "CZ": (-0.5526, (-5.0676, 5.7736),
           {"q_hat": (-7.5560, 0.1251, 6.1486), "delta_e": (-0.315, -0.0013, 0.2923)}),
    "Cl": (0.0, (0.0, 0.0),
           {"beta": (-0.0630, -0.0003, 0.0312), "p_hat": (-0.5632, -0.0247, 0.2813),
            "r_hat": (0.1811, 0.6448), "delta_a": (-0.2489, -0.0087, 0.2383),
            "delta_r": (0.00436, -0.0013)}),
    "Cm": (-0.0307, (-0.6027, 0.0),
           {"q_hat": (-11.3022, -0.0026, 5.2885), "delta_e": (-1.0427, -0.0061, 0.9974)}),
    "Cn": (0.0, (0.0, 0.0),
           {"beta": (0.0577, -0.0849), "p_hat": (-0.0565, -0.9137),
            "r_hat": (-0.0553, 0.0290, 0.0257), "delta_a": (0.01903, -0.1147),
            "delta_r": (-0.0404, -0.0117, 0.04089)}),
}
"""Body-axis force (CX, CY, CZ) and moment (Cl, Cm, Cn) coefficients of the AP2 fit;
F_B = qbar S [CX, CY, CZ], M_B = qbar S [b Cl, c Cm, b Cn]."""

# --- actuators and propeller -----------------------------------------------------------

ACTUATOR_BANDWIDTH = 35.0  # rad/s, first-order control surfaces
ACTUATOR_RATE = math.radians(115.0)  # rad/s, deflection rate limit
DEFLECTION_LIMITS = (math.radians(20.0), math.radians(20.0), math.radians(30.0))  # rad,
# aileron, elevator, rudder
PROP_AREA = 0.2027  # m2, propeller disc area S_p
PROP_C = 1.0  # propeller coefficient C_p
PROP_K = 40.0  # m/s, motor constant k_motor (outflow speed at full throttle)

# --- tether ----------------------------------------------------------------------------

TETHER_STIFFNESS = 614600.0  # N, axial stiffness times length c0 (4 mm Dyneema)
TETHER_DAMPING = 473.0  # N s, axial damping times length d0
TETHER_MASS_PER_LENGTH = 0.0046  # kg/m (the paper's "density")
TETHER_DIAMETER = 0.0025  # m
TETHER_DRAG_COEFFICIENT = 1.2
RUPTURE_FORCE = 2000.0  # N, tether tension above which the tether breaks
TRACTION_FORCE_SET = 0.8 * RUPTURE_FORCE  # N, the paper's traction set point, 20 % below
OMEGA_0R = 0.05  # rad/s, the paper's reference bandwidth of the path rotation

# --- winch -----------------------------------------------------------------------------

DRUM_RADIUS = 0.1  # m
DRUM_INERTIA = 0.08  # kg m2
DRUM_FRICTION = 0.6  # N m s/rad, viscous drum friction
REEL_ACCEL_LIMIT = 5.0  # m/s2, |reel acceleration| limit
REEL_SPEED_MIN = -15.0  # m/s, fastest reel-in
REEL_SPEED_MAX = 20.0  # m/s, fastest reel-out

# --- flight modes (the controller's state machine, ``flight_mode`` output) -------------

LAUNCH, TRACTION, TO_RETRACTION, RETRACTION, TO_TRACTION = 0, 1, 2, 3, 4
FIGURE_OF_EIGHT_MODES = (TRACTION, TO_RETRACTION, TO_TRACTION)
"""Modes flown on the (rotated) figure of eight: traction and the transitions, where the
threshold predictor watches F_t."""
FLIGHT_MODES = {LAUNCH: "launch", TRACTION: "traction",
                TO_RETRACTION: "transition to retraction", RETRACTION: "retraction",
                TO_TRACTION: "transition to traction"}
