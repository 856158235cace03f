"""AP2 body-axis aerodynamic coefficients: the fit of ``vehicle.AERO_COEFFICIENTS`` evaluated.

Standard body axes B (x forward, y right, z down); angles in rad; rates are
non-dimensional, p^ = p b / (2 Va), q^ = q c / (2 Va), r^ = r b / (2 Va).
Every derivative entry [d0, d1, d2] multiplies its input by
(d0 + d1 alpha + d2 alpha^2); the static alpha entries [a1, a2] add
a1 alpha + a2 alpha^2. Forces and moments follow as
F_B = qbar S [CX, CY, CZ], M_B = qbar S [b Cl, c Cm, b Cn].

Outside the validity of the fit (alpha -6..9 deg, beta +-20 deg,
Va 13..32 m/s) the model is continued as follows; this is the one place
where the choice is made:

- The static alpha curves (CX, CZ, Cm: constant plus alpha entries) are
  continued linearly with their value and slope at the nearer alpha edge.
  Evaluating the quadratics far outside invents physics: CX's +2.55 alpha^2
  turns drag into thrust at high alpha, CZ's +5.77 alpha^2 makes the lift
  peak at 25 deg, a stall at an arbitrary place. Clamping alpha instead would
  flatten the lift at 9 deg, which caps the gust-induced tether-force peaks
  (the upset this project studies) and removes the growth of the pitch
  stiffness; real wings keep roughly their linear lift slope some degrees
  past 9 deg. The continuation is C1, so the dynamics stay smooth for the
  integrator. There is no stall: above about 12-15 deg the lift is
  optimistic, which is conservative for tether-force upsets.
- The alpha-polynomial multipliers of beta, the rates and the surface
  deflections are evaluated at alpha clamped to -6..9 deg (held at the edge
  value: the least-assumption continuation, the fit says nothing beyond).
- beta, the rates and the deflections enter linearly and are not clamped:
  a linear term cannot explode, and clamping beta would remove the
  weathercock and dihedral restoring moments growth in a large sideslip.
- The airspeed is not part of the coefficients; it only scales qbar and the
  non-dimensional rates, so nothing is done outside 13..32 m/s.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..common.vehicle import AERO_COEFFICIENTS, AERO_INPUTS, ALPHA_MAX, ALPHA_MIN


def _table() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The coefficient table as dense arrays: constants (6,), static alpha entries (6, 2) and
    multipliers (6, inputs, 3), zero where an input does not enter."""
    n = len(AERO_COEFFICIENTS)
    constant, static = np.zeros(n), np.zeros((n, 2))
    multipliers = np.zeros((n, len(AERO_INPUTS), 3))
    for i, (c0, alpha, terms) in enumerate(AERO_COEFFICIENTS.values()):
        constant[i], static[i] = c0, alpha
        for name, d in terms.items():
            multipliers[i, AERO_INPUTS.index(name), :len(d)] = d
    return constant, static, multipliers


_CONSTANT, _STATIC, _MULTIPLIERS = _table()


@njit(cache=True)
def _coefficient(i: int, alpha: float, a: float, inputs: tuple[float, ...]) -> float:
    """Coefficient ``i`` of the table at alpha (``a``: alpha clamped to the fit's range)."""
    a2 = a * a
    # the static alpha^2 entry continued by its edge tangent: alpha^2 -> 2 a alpha - a^2
    c = _CONSTANT[i] + (_STATIC[i, 0] * alpha + _STATIC[i, 1] * (2.0 * a * alpha - a2))
    for k in range(len(inputs)):
        d = _MULTIPLIERS[i, k]
        c += (d[0] + d[1] * a + d[2] * a2) * inputs[k]
    return c


@njit(cache=True)
def coefficients(alpha: float, beta: float, p_hat: float, q_hat: float, r_hat: float,
                 da: float, de: float, dr: float
                 ) -> tuple[float, float, float, float, float, float]:
    """Body-axis force and moment coefficients (CX, CY, CZ, Cl, Cm, Cn)."""
    a = min(max(alpha, ALPHA_MIN), ALPHA_MAX)
    inputs = (beta, p_hat, q_hat, r_hat, da, de, dr)
    return (_coefficient(0, alpha, a, inputs), _coefficient(1, alpha, a, inputs),
            _coefficient(2, alpha, a, inputs), _coefficient(3, alpha, a, inputs),
            _coefficient(4, alpha, a, inputs), _coefficient(5, alpha, a, inputs))
