"""The AP2 aerodynamic model written out by hand: an independent reference for the plant.

Transcribed from the published table of Malz et al. (2019), "A reference model for airborne
wind energy systems for optimization and control" (Renewable Energy 140), as awebox ships it
(``awebox/opts/kite_data/ampyx_data.py``), term by term as formulas rather than through the
model's data structure, so a mistyped constant in ``fmus/common/vehicle.py`` or a wrong
evaluation in ``fmus/aircraft/aero.py`` shows as a difference. Outside alpha -6..9 deg it
continues as ``fmus/aircraft/aero.py`` documents: the static alpha curves of CX, CZ, Cm along
their tangent at the nearer edge, every multiplier held at its edge value.
"""

from __future__ import annotations

import math

ALPHA_LOW, ALPHA_HIGH = math.radians(-6.0), math.radians(9.0)


def _static(alpha: float) -> tuple[float, float, float]:
    """The static alpha curves CX, CZ, Cm, continued along the tangent at the nearer edge."""
    a = min(max(alpha, ALPHA_LOW), ALPHA_HIGH)
    x = alpha - a  # 0 inside the fit
    cx = -0.0293 + 0.4784 * a + 2.5549 * a**2 + (0.4784 + 2 * 2.5549 * a) * x
    cz = -0.5526 - 5.0676 * a + 5.7736 * a**2 + (-5.0676 + 2 * 5.7736 * a) * x
    cm = -0.0307 - 0.6027 * alpha
    return cx, cz, cm


def coefficients(alpha: float, beta: float = 0.0, p: float = 0.0, q: float = 0.0,
                 r: float = 0.0, da: float = 0.0, de: float = 0.0, dr: float = 0.0
                 ) -> tuple[float, float, float, float, float, float]:
    """(CX, CY, CZ, Cl, Cm, Cn) at angles in rad and non-dimensional rates."""
    cx0, cz0, cm0 = _static(alpha)
    a = min(max(alpha, ALPHA_LOW), ALPHA_HIGH)
    a2 = a * a
    cx = cx0 + (-0.6029 + 4.4124 * a) * q + (-0.0106 + 0.1115 * a) * de
    cy = ((-0.1855 - 0.0299 * a + 0.0936 * a2) * beta
          + (-0.1022 - 0.0140 * a + 0.0496 * a2) * p
          + (0.1694 + 0.1368 * a) * r
          + (-0.0514 - 0.0024 * a + 0.0579 * a2) * da
          + (0.10325 + 0.0268 * a - 0.1036 * a2) * dr)
    cz = (cz0 + (-7.5560 + 0.1251 * a + 6.1486 * a2) * q
          + (-0.315 - 0.0013 * a + 0.2923 * a2) * de)
    cl = ((-0.0630 - 0.0003 * a + 0.0312 * a2) * beta
          + (-0.5632 - 0.0247 * a + 0.2813 * a2) * p
          + (0.1811 + 0.6448 * a) * r
          + (-0.2489 - 0.0087 * a + 0.2383 * a2) * da
          + (0.00436 - 0.0013 * a) * dr)
    cm = (cm0 + (-11.3022 - 0.0026 * a + 5.2885 * a2) * q
          + (-1.0427 - 0.0061 * a + 0.9974 * a2) * de)
    cn = ((0.0577 - 0.0849 * a) * beta
          + (-0.0565 - 0.9137 * a) * p
          + (-0.0553 + 0.0290 * a + 0.0257 * a2) * r
          + (0.01903 - 0.1147 * a) * da
          + (-0.0404 - 0.0117 * a + 0.04089 * a2) * dr)
    return cx, cy, cz, cl, cm, cn
