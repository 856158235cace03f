"""Lemniscate path on the sphere, closest-point Newton and path rotation (controller guidance)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kiteguard.fmus.controller.path import (
    FREEZE,
    closest_s,
    elevation_gap,
    lemniscate,
    path_w,
    rotate,
    rotation_wp,
)

A, B = 0.35, 0.6  # rad: the lemniscate shape parameters (angles on the unit sphere)
S = np.linspace(0.0, 2.0 * math.pi, 37)


def path(s: float, phi_r: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q(s), dq/ds and d2q/ds2 as arrays."""
    q, tangent, curvature = path_w(s, A, B, phi_r)
    return np.array(q), np.array(tangent), np.array(curvature)


def test_first_derivatives_equal_the_closed_forms() -> None:
    """dlambda/ds and dphi/ds against the closed forms of the design note (control.md)."""
    for s in S:
        _, _, lam1, phi1, _, _ = lemniscate(s, A, B)
        c = math.cos(s)
        den = (A**2 * c * c + B**2) ** 2
        assert lam1 == pytest.approx(B**3 * c * (2 * A**2 - A**2 * c * c + B**2) / den,
                                     abs=1e-12)
        assert phi1 == pytest.approx((c * c * (A**3 * B**2 + 2 * A * B**4) - A * B**4) / den,
                                     abs=1e-12)


def test_second_derivatives_and_tangents_match_finite_differences() -> None:
    h = 1e-5
    for s in S:
        _, _, lam1p, phi1p, _, _ = lemniscate(s + h, A, B)
        _, _, lam1m, phi1m, _, _ = lemniscate(s - h, A, B)
        _, _, _, _, lam2, phi2 = lemniscate(s, A, B)
        assert lam2 == pytest.approx((lam1p - lam1m) / (2 * h), abs=1e-8)
        assert phi2 == pytest.approx((phi1p - phi1m) / (2 * h), abs=1e-8)
        q_plus, t_plus, _ = path(s + h, 0.5)
        q_minus, t_minus, _ = path(s - h, 0.5)
        q, tangent, curvature = path(s, 0.5)
        np.testing.assert_allclose(tangent, (q_plus - q_minus) / (2 * h), atol=1e-9)
        np.testing.assert_allclose(curvature, (t_plus - t_minus) / (2 * h), atol=1e-8)
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)


def test_figure_of_eight_shape_and_rotation() -> None:
    """Centre crossing at s = 0 and pi, lobes at s = pi/2 and 3 pi/2; the centre sits at
    elevation phi_r in W, and M_WP is a rotation."""
    assert lemniscate(0.0, A, B)[:2] == pytest.approx((0.0, 0.0))
    assert lemniscate(math.pi / 2, A, B)[:2] == pytest.approx((B, 0.0), abs=1e-15)
    assert lemniscate(3 * math.pi / 2, A, B)[:2] == pytest.approx((-B, 0.0), abs=1e-15)
    phi_r = math.radians(30.0)
    centre, _, _ = path_w(0.0, A, B, phi_r)
    assert math.asin(centre[2]) == pytest.approx(phi_r)
    m = np.array(rotation_wp(phi_r))
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(m) == pytest.approx(1.0)


def test_newton_finds_the_closest_point_of_a_brute_force_search() -> None:
    rng = np.random.default_rng(3)
    phi_r = math.radians(35.0)
    grid = np.linspace(0.0, 2.0 * math.pi, 20001)
    points = np.array([path_w(s, A, B, phi_r)[0] for s in grid])
    for s_true in rng.uniform(0.0, 2.0 * math.pi, 20):
        q, tangent, _ = path(s_true, phi_r)
        normal = np.cross(q, tangent / np.linalg.norm(tangent))
        aircraft = q + 0.02 * rng.standard_normal() * normal  # about 1 deg off, sideways
        s, used = closest_s(aircraft, s_true + 0.15, A, B, phi_r)
        assert used <= 10
        brute = grid[np.argmax(points @ (aircraft / np.linalg.norm(aircraft)))]
        gap = abs((s - brute + math.pi) % (2 * math.pi) - math.pi)
        assert gap < math.radians(0.2)


def test_elevation_gap_is_the_difference_of_elevations() -> None:
    def at(elevation: float, azimuth: float) -> np.ndarray:
        return np.array([math.cos(elevation) * math.cos(azimuth),
                         math.cos(elevation) * math.sin(azimuth), math.sin(elevation)])

    gap = elevation_gap(200.0 * at(0.6, 0.3), at(0.5, -0.2))
    assert gap == pytest.approx(0.1, abs=1e-12)
    assert elevation_gap(at(-0.1, 0.0), at(0.2, 1.0)) == pytest.approx(-0.3, abs=1e-12)


def test_path_rotation_is_a_first_order_filter_frozen_by_the_gap() -> None:
    """From phi_0 = 75 deg to phi_set = 30 deg at 0.05 rad/s (the controller restarts it at
    phi_0 in each transition, tests/test_controller.py)."""
    phi_r, phi_set, dt, t = math.radians(75.0), math.radians(30.0), 0.01, 0.0
    for _ in range(2000):
        phi_r = rotate(phi_r, dt, 0.0, phi_set, 0.05)
        t += dt
    expected = math.radians(30.0) + math.radians(45.0) * math.exp(-0.05 * t)
    assert phi_r == pytest.approx(expected, rel=1e-12)
    assert FREEZE == pytest.approx(math.radians(1.0))
    assert rotate(phi_r, dt, math.radians(1.5), phi_set, 0.05) == phi_r  # 1.5 deg above: frozen
    assert rotate(phi_r, dt, math.radians(-5.0), phi_set, 0.05) < phi_r  # below: rotates on
