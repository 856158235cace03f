"""Path-loop inversion (paper Eqs. bank_set, alpha_set, ftxyz) against flight mechanics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kiteguard.fmus.common.vehicle import ALPHA_MAX, ALPHA_MIN, MASS
from kiteguard.fmus.common.vehicle import GRAVITY as G
from kiteguard.fmus.controller.inversion import (
    airspeed_missing,
    alpha_for_lift,
    bank_and_lift,
    force_within_lift,
    lift_coefficient,
    rotation_ko,
    tether_force_set_k,
)

RHO, AREA = 1.225, 3.0
BANK_LIMIT = math.radians(60.0)  # rad, a bank limit for the clipping test
FAR = np.array([1e9, 0.0, 0.0])  # tether direction irrelevant when F_set = 0


def test_level_flight_needs_lift_equal_to_weight() -> None:
    mu, lift = bank_and_lift(0.0, 0.0, 25.0, 0.3, 0.0, FAR, 0.0, 25.0, MASS, RHO, BANK_LIMIT)
    assert mu == 0.0
    assert lift == pytest.approx(MASS * G / (0.5 * RHO * 25.0**2 * AREA))


def test_coordinated_turn_bank_is_atan_of_v_chi_dot_over_g() -> None:
    v, chi_dot = 25.0, 0.3
    mu, lift = bank_and_lift(chi_dot, 0.0, v, 0.0, 0.0, FAR, 0.0, v, MASS, RHO, BANK_LIMIT)
    assert mu == pytest.approx(math.atan(v * chi_dot / G))
    assert lift * 0.5 * RHO * v * v * AREA == pytest.approx(MASS * G / math.cos(mu))
    assert bank_and_lift(5.0, 0.0, v, 0.0, 0.0, FAR, 0.0, v, MASS, RHO, BANK_LIMIT)[0] == BANK_LIMIT


def test_set_point_tether_force_in_k() -> None:
    """Flying north level at 45 deg elevation north of the station: the tether pulls back
    and down by F / sqrt 2 each, none sideways."""
    m = np.array(rotation_ko(0.7, -0.2))
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-15)
    f = tether_force_set_k(np.array([100.0, 0.0, -100.0]), 0.0, 0.0, 1600.0)
    np.testing.assert_allclose(f, [-1600 / math.sqrt(2), 0.0, 1600 / math.sqrt(2)], atol=1e-9)
    _, lift_tether = bank_and_lift(0.0, 0.0, 30.0, 0.0, 0.0, np.array([100.0, 0.0, -100.0]),
                                   1600.0, 30.0, MASS, RHO, BANK_LIMIT)
    assert lift_tether * 0.5 * RHO * 30.0**2 * AREA == pytest.approx(
        MASS * G + 1600 / math.sqrt(2))


def test_avoidance_set_point_lowers_the_lift_and_changes_the_bank() -> None:
    """A kite crossing the wind window: F_set 1600 N -> 10 N (the avoidance manoeuvre)."""
    position = np.array([150.0, 80.0, -120.0])
    args = (0.2, 0.0, 30.0, math.radians(100.0), 0.0, position)
    mu_high, lift_high = bank_and_lift(*args, 1600.0, 30.0, MASS, RHO, BANK_LIMIT)
    mu_low, lift_low = bank_and_lift(*args, 10.0, 30.0, MASS, RHO, BANK_LIMIT)
    assert lift_low < 0.3 * lift_high
    assert abs(mu_low - mu_high) > math.radians(5.0)


def test_alpha_for_lift_inverts_the_lift_curve() -> None:
    alphas = np.linspace(ALPHA_MIN, ALPHA_MAX, 200)
    lifts = [lift_coefficient(a) for a in alphas]
    assert np.all(np.diff(lifts) > 0.0)  # monotonic over the fit's range
    for a in alphas[1:-1:7]:
        assert alpha_for_lift(lift_coefficient(a)) == pytest.approx(a, abs=1e-10)
    assert alpha_for_lift(10.0) == ALPHA_MAX and alpha_for_lift(-10.0) == ALPHA_MIN


def test_lift_priority_gives_up_just_enough_tension_for_the_turn() -> None:
    """Lift priority: a tension the lift budget cannot carry with the turn is cut to the
    largest one it can, whose inversion needs exactly that C_L; a larger budget (the
    controller's ``lift_priority_alpha``) keeps more of it."""
    position = np.array([300.0, -200.0, -250.0])
    turn = (-0.5, 0.0, 27.0, math.radians(100.0), 0.0, position)  # a tight turn at a lobe tip
    granted = []
    for alpha in (math.radians(9.0), math.radians(10.0)):
        budget = lift_coefficient(alpha)
        granted.append(force_within_lift(*turn, 1600.0, 27.0, MASS, RHO, budget))
        assert 0.0 < granted[-1] < 1600.0
        _, lift = bank_and_lift(*turn, granted[-1], 27.0, MASS, RHO, math.pi)
        assert lift == pytest.approx(budget, rel=1e-9)
    assert granted[1] > granted[0]
    # a set point within the budget is left alone
    easy = (0.0, 0.0, 30.0, math.radians(100.0), 0.0, position)
    assert force_within_lift(*easy, 500.0, 30.0, MASS, RHO, lift_coefficient(ALPHA_MAX)) == 500.0


def test_airspeed_missing_gives_the_lift_force_at_the_largest_c_l() -> None:
    """The airspeed reserve: at v + dv the budget C_L gives the lift force the turn needs at v."""
    position = np.array([300.0, -200.0, -250.0])
    turn = (-0.5, 0.0, 27.0, math.radians(100.0), 0.0, position)  # as in the lift-priority test
    v, budget = 27.0, lift_coefficient(ALPHA_MAX)
    _, needed = bank_and_lift(*turn, 1600.0, v, MASS, RHO, math.pi)
    assert needed > budget
    dv = airspeed_missing(needed, budget, v)
    assert budget * (v + dv) ** 2 == pytest.approx(needed * v * v, rel=1e-12)
    assert airspeed_missing(0.9 * budget, budget, v) == 0.0
