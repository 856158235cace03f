"""Wind: MIL-F-8785C shear and discrete Dryden turbulence, against their definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kiteguard.fmus.wind import model as wind_model
from kiteguard.fmus.wind.model import (
    FT,
    INTENSITY_SIGMA_HIGH,
    INTENSITY_W20,
    SAMPLE_TIME,
    WindModel,
    dryden_scales,
    shear_speed,
)


def make_wind(**params) -> WindModel:
    wind = WindModel()
    for name, value in params.items():
        setattr(wind, name, value)
    return wind


def turbulence_series(height: float, airspeed: float, n: int, seed: int,
                      intensity: int = 2, direction: float = 0.0,
                      turbulence_w20: float = -1.0) -> np.ndarray:
    """Turbulence (u, v, w along the mean-wind axes) at a fixed point, one row per sample."""
    wind = make_wind(intensity=intensity, direction=direction, turbulence_w20=turbulence_w20)
    wind.position_O_z, wind.airspeed = -height, airspeed
    wind.initialize()
    eta = np.random.default_rng(seed).standard_normal((n, 3))
    mean = shear_speed(height, wind.speed_ref, wind.height_ref, wind.roughness)
    c, s = math.cos(direction), math.sin(direction)
    out = np.empty((n, 3))
    for k in range(n):
        wind.eta_u, wind.eta_v, wind.eta_w = eta[k]
        wind.step(k * SAMPLE_TIME, SAMPLE_TIME)
        x, y = wind.wind_O_x, wind.wind_O_y
        out[k] = (x * c + y * s - mean, -x * s + y * c, wind.wind_O_z)
    return out


def test_mean_profile_is_the_log_shear_formula() -> None:
    wind = make_wind(intensity=0, direction=math.radians(30.0))
    for height in (5.0, 50.0, 300.0, 900.0):
        wind.position_O_z = -height
        wind.initialize()
        wind.step(0.0, 0.1)
        expected = wind.speed_ref * math.log(height / wind.roughness) / math.log(
            wind.height_ref / wind.roughness)
        assert wind.wind_O_x == pytest.approx(expected * math.cos(math.radians(30.0)), rel=1e-12)
        assert wind.wind_O_y == pytest.approx(expected * math.sin(math.radians(30.0)), rel=1e-12)
        assert wind.wind_O_z == 0.0


@pytest.mark.parametrize(("intensity", "airspeed"), [(0, 25.0), (2, 0.0)])
def test_no_turbulence_without_intensity_or_airspeed(intensity: int, airspeed: float) -> None:
    """Intensity 0 (none), or an aircraft at rest in the air (the filters advance with the
    distance flown): strong noise leaves the wind on the mean profile."""
    series = turbulence_series(150.0, airspeed, 50, seed=7, intensity=intensity)
    assert np.all(series == 0.0)


def test_defaults_are_the_documented_ones() -> None:
    """W20 = 9.8 m/s at 20 ft over z0 = 0.15 ft, towards north, moderate turbulence."""
    wind = make_wind()
    assert (wind.speed_ref, wind.height_ref, wind.roughness, wind.direction,
            wind.intensity) == pytest.approx((9.8, 20.0 * 0.3048, 0.15 * 0.3048, 0.0, 2))


def test_default_profile_matches_the_papers_shear_figure() -> None:
    """About 10 m/s near the ground rising to about 20 m/s at 1000 m."""
    wind = make_wind()
    assert shear_speed(10.0, wind.speed_ref, wind.height_ref, wind.roughness) == pytest.approx(
        10.0, abs=1.0)
    assert shear_speed(1000.0, wind.speed_ref, wind.height_ref, wind.roughness) == pytest.approx(
        20.0, abs=0.5)


def test_scales_and_intensities_follow_mil_f_8785c() -> None:
    h_ft = 300.0
    L_uv, L_w, sigma_uv, sigma_w = dryden_scales(h_ft * FT, 2)
    k = 0.177 + 0.000823 * h_ft
    assert L_w == pytest.approx(h_ft * FT) and L_uv == pytest.approx(h_ft / k**1.2 * FT)
    assert sigma_w == pytest.approx(0.1 * 30.0 * 0.514444)
    assert sigma_uv == pytest.approx(sigma_w / k**0.4)
    # the published values, not the module's tables: W20 15 / 30 / 45 kt, sigma above
    # 2000 ft 6.9 / 9.6 / 17.6 ft/s (light, moderate, severe)
    for level, w20_kt, high_ft_s in ((1, 15.0, 6.9), (2, 30.0, 9.6), (3, 45.0, 17.6)):
        assert INTENSITY_W20[level] == pytest.approx(w20_kt * 0.514444)
        assert INTENSITY_SIGMA_HIGH[level] == pytest.approx(high_ft_s * FT)
        k10 = 0.177 + 0.000823 * 10.0  # below 10 ft the scales stay at their 10 ft values
        sigma_w10 = 0.1 * w20_kt * 0.514444
        assert dryden_scales(1.0, level) == pytest.approx(
            (10.0 / k10**1.2 * FT, 10.0 * FT, sigma_w10 / k10**0.4, sigma_w10))
        assert dryden_scales(3000 * FT, level) == pytest.approx(
            (1750 * FT, 1750 * FT, high_ft_s * FT, high_ft_s * FT))
        low, high = dryden_scales(1000 * FT, level), dryden_scales(2000 * FT, level)
        mid = dryden_scales(1500 * FT, level)
        assert mid == pytest.approx(tuple(0.5 * (a + b) for a, b in zip(low, high, strict=True)))


def test_turbulence_w20_sets_the_low_altitude_intensity_only() -> None:
    """The Toolbox block's 'wind speed at 6 m': sigma_w = 0.1 W20 below 1000 ft, the
    category's sigma above 2000 ft, the same interpolation between."""
    w20 = 9.8
    for level in (1, 2, 3):
        low = dryden_scales(300 * FT, level, w20)
        k = 0.177 + 0.000823 * 300.0
        assert low[3] == pytest.approx(0.1 * w20) and low[2] == pytest.approx(0.1 * w20 / k**0.4)
        assert low[:2] == dryden_scales(300 * FT, level)[:2]  # scale lengths unchanged
        assert dryden_scales(3000 * FT, level, w20) == dryden_scales(3000 * FT, level)
        mid = dryden_scales(1500 * FT, level, w20)
        ends = dryden_scales(1000 * FT, level, w20), dryden_scales(2000 * FT, level, w20)
        assert mid == pytest.approx(tuple(0.5 * (a + b) for a, b in zip(*ends, strict=True)))
    assert dryden_scales(300 * FT, 2, -1.0) == dryden_scales(300 * FT, 2)  # negative: the category
    assert dryden_scales(300 * FT, 0, w20)[2:] == (0.0, 0.0)  # intensity 0: no turbulence
    # and the component's turbulence has that variance
    x = turbulence_series(40.0, 25.0, 100_000, seed=3, turbulence_w20=w20)[4000:, 2]
    assert np.std(x) == pytest.approx(0.1 * w20, rel=0.05)


@pytest.mark.parametrize("channel", [0, 1, 2])
def test_variance_and_autocorrelation_follow_the_first_order_dryden_form(channel: int) -> None:
    height, airspeed, n = 40.0, 25.0, 300_000
    x = turbulence_series(height, airspeed, n, seed=channel)[:, channel]
    L_uv, L_w, sigma_uv, sigma_w = dryden_scales(height, 2)
    L, sigma = (L_w, sigma_w) if channel == 2 else (L_uv, sigma_uv)
    x = x[int(20 * L / (airspeed * SAMPLE_TIME)):]  # drop the start-up from zero
    assert np.var(x) == pytest.approx(sigma**2, rel=0.05)
    # First-order (exponential) autocorrelation exp(-V tau / L) of the Dryden form.
    x = x - x.mean()
    for tau in (0.5 * L / airspeed, L / airspeed, 2 * L / airspeed):
        lag = round(tau / SAMPLE_TIME)
        rho = np.dot(x[:-lag], x[lag:]) / np.dot(x, x)
        assert rho == pytest.approx(math.exp(-airspeed * lag * SAMPLE_TIME / L), abs=0.05)


def test_psd_follows_the_first_order_form() -> None:
    from scipy.signal import welch

    height, airspeed, n = 40.0, 25.0, 200_000
    w = turbulence_series(height, airspeed, n, seed=7)[2000:, 2]
    _, L_w, _, sigma_w = dryden_scales(height, 2)
    f, psd = welch(w, fs=1 / SAMPLE_TIME, nperseg=4096)
    a = airspeed * SAMPLE_TIME / L_w
    # One-sided PSD of x <- (1 - a) x + sqrt(2 a) sigma eta sampled at T.
    model = 2 * 2 * a * sigma_w**2 * SAMPLE_TIME / np.abs(
        1 - (1 - a) * np.exp(-2j * np.pi * f * SAMPLE_TIME))**2
    band = (f > 0.02) & (f < 3.0)
    ratio = psd[band] / model[band]
    assert np.median(ratio) == pytest.approx(1.0, abs=0.1)
    assert np.all((ratio > 0.5) & (ratio < 2.0))


def test_turbulence_is_generated_along_the_mean_wind_axes() -> None:
    direction = math.radians(60.0)
    wind = make_wind(direction=direction)
    wind.position_O_z, wind.airspeed = -100.0, 25.0
    wind.initialize()
    mean = shear_speed(100.0, wind.speed_ref, wind.height_ref, wind.roughness)
    wind.eta_u, wind.eta_v, wind.eta_w = 3.0, 0.0, 0.0
    wind.step(0.0, SAMPLE_TIME)
    gust = (wind.wind_O_x - mean * math.cos(direction), wind.wind_O_y - mean * math.sin(direction))
    assert math.atan2(gust[1], gust[0]) == pytest.approx(direction, abs=1e-12)


def test_noise_is_sampled_once_per_10_hz_sample_whatever_the_step() -> None:
    fine = make_wind()
    coarse = make_wind()
    for w in (fine, coarse):
        w.position_O_z, w.airspeed = -100.0, 25.0
        w.initialize()
    eta = np.random.default_rng(3).standard_normal((50, 3))
    for k in range(50):
        coarse.eta_u, coarse.eta_v, coarse.eta_w = eta[k]
        coarse.step(k * 0.1, 0.1)
        for j in range(10):
            fine.eta_u, fine.eta_v, fine.eta_w = eta[k]
            fine.step(k * 0.1 + j * 0.01, 0.01)
    assert (fine.wind_O_x, fine.wind_O_y, fine.wind_O_z) == pytest.approx(
        (coarse.wind_O_x, coarse.wind_O_y, coarse.wind_O_z), rel=1e-12)


def test_same_theta_gives_the_same_wind() -> None:
    a = turbulence_series(100.0, 25.0, 500, seed=11)
    b = turbulence_series(100.0, 25.0, 500, seed=11)
    assert np.array_equal(a, b)


def test_kernel_reads_and_writes_the_role_arrays_in_contract_order() -> None:
    inputs = {wind_model.IN_ETA: ("eta_u", "eta_v", "eta_w"),
              wind_model.IN_POSITION_Z: ("position_O_z",), wind_model.IN_AIRSPEED: ("airspeed",)}
    outputs = {wind_model.OUT_WIND: ("wind_O_x", "wind_O_y", "wind_O_z")}
    for layout, names in ((inputs, WindModel.INPUTS), (outputs, WindModel.OUTPUTS)):
        for start, block in layout.items():
            assert names[start:start + len(block)] == block
