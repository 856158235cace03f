"""The aircraft's coefficient model against the published AP2 table written out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ap2_reference import ALPHA_HIGH, ALPHA_LOW
from ap2_reference import coefficients as table

from kiteguard.fmus.aircraft.aero import coefficients

NAMES = ("CX", "CY", "CZ", "Cl", "Cm", "Cn")
INPUTS = ("beta", "p", "q", "r", "da", "de", "dr")


def _model(alpha: float, beta: float = 0.0, p: float = 0.0, q: float = 0.0, r: float = 0.0,
           da: float = 0.0, de: float = 0.0, dr: float = 0.0) -> np.ndarray:
    return np.array(coefficients(alpha, beta, p, q, r, da, de, dr))


@pytest.mark.parametrize(("alpha_deg", "inputs", "expected"), [
    # by hand from the table: at alpha = 0 only the constants and the d0 entries remain
    (0.0, {}, (-0.0293, 0.0, -0.5526, 0.0, -0.0307, 0.0)),
    (0.0, {"de": 0.1}, (-0.03036, 0.0, -0.5841, 0.0, -0.13497, 0.0)),
    (0.0, {"beta": 0.2}, (-0.0293, -0.0371, -0.5526, -0.0126, -0.0307, 0.01154)),
    (0.0, {"q": 0.01, "dr": 0.1}, (-0.035329, 0.010325, -0.628160, 0.000436, -0.143722,
                                   -0.00404)),
    # alpha = 0.1 rad: CZ = -0.5526 - 0.50676 + 0.057736, CX = -0.0293 + 0.04784 + 0.025549
    (math.degrees(0.1), {}, (0.044089, 0.0, -1.001624, 0.0, -0.09097, 0.0)),
])
def test_pinned_values_of_the_table(alpha_deg: float, inputs: dict[str, float],
                                    expected: tuple[float, ...]) -> None:
    alpha = math.radians(alpha_deg)
    assert _model(alpha, **inputs) == pytest.approx(expected, abs=1e-12)
    assert table(alpha, **inputs) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("name", INPUTS)
def test_every_multiplier_is_the_table_polynomial(name: str) -> None:
    """Each input alone, at alphas across the fit: every entry of the table separately."""
    for alpha in np.radians([-6.0, -3.0, 0.0, 2.5, 6.0, 9.0]):
        for value in (-0.3, 0.2):
            got = _model(alpha, **{name: value}) - _model(alpha)
            want = np.subtract(table(alpha, **{name: value}), table(alpha))
            assert got == pytest.approx(want, abs=1e-13), (name, alpha)


def _random_inputs(rng: np.random.Generator) -> dict[str, float]:
    return {"beta": rng.uniform(-0.35, 0.35), "p": rng.uniform(-0.1, 0.1),
            "q": rng.uniform(-0.05, 0.05), "r": rng.uniform(-0.1, 0.1),
            "da": rng.uniform(-0.35, 0.35), "de": rng.uniform(-0.35, 0.35),
            "dr": rng.uniform(-0.52, 0.52)}


def test_random_points_inside_the_fit_match_the_table() -> None:
    rng = np.random.default_rng(20)
    for _ in range(300):
        alpha = rng.uniform(ALPHA_LOW, ALPHA_HIGH)
        inputs = _random_inputs(rng)
        assert _model(alpha, **inputs) == pytest.approx(table(alpha, **inputs), abs=1e-12)


@pytest.mark.parametrize("alpha_deg", [-30.0, -12.0, -7.0, 10.0, 12.0, 15.0, 20.0, 40.0])
def test_continuation_outside_the_fit(alpha_deg: float) -> None:
    """Beyond -6..9 deg (the closed loop flies to 11 deg and -6): tangent static curves,
    multipliers held at the edge."""
    rng = np.random.default_rng(round(abs(alpha_deg)))
    alpha = math.radians(alpha_deg)
    for _ in range(20):
        inputs = _random_inputs(rng)
        assert _model(alpha, **inputs) == pytest.approx(table(alpha, **inputs), abs=1e-12)
    edge = ALPHA_HIGH if alpha > 0 else ALPHA_LOW
    slope = np.array([0.4784 + 2 * 2.5549 * edge, -5.0676 + 2 * 5.7736 * edge, -0.6027])
    static = _model(alpha)[[0, 2, 4]]
    assert static == pytest.approx(_model(edge)[[0, 2, 4]] + slope * (alpha - edge), abs=1e-12)


@pytest.mark.parametrize("edge", [ALPHA_LOW, ALPHA_HIGH])
def test_static_curves_are_c1_at_the_edges(edge: float) -> None:
    """Value and alpha slope of CX, CZ, Cm agree on both sides of an edge (the integrator
    sees no kink in the static curves)."""
    h = 1e-6
    below, at, above = (_model(edge + d)[[0, 2, 4]] for d in (-h, 0.0, h))
    assert below == pytest.approx(at, abs=1e-5) and above == pytest.approx(at, abs=1e-5)
    assert (above - at) / h == pytest.approx((at - below) / h, abs=1e-4)
