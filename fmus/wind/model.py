"""MIL-F-8785C wind: log shear profile plus discrete Dryden turbulence at 10 Hz.

Frames: the world frame O is north-east-down at the ground station. The mean
wind blows towards ``wind_direction`` (clockwise from north). Turbulence
components u, v, w are generated along the mean-wind axes (u along the mean
wind, v to its right, w down) and rotated into O.

The Dryden filters are the first-order discrete forms of the MATLAB Aerospace
Toolbox block driven by unit-variance noise eta at sample time T = 0.1 s:
``x <- (1 - V T / L) x + sqrt(2 V T / L) sigma eta``. The noise samples are
the component's inputs (the run's theta), taken at each 10 Hz sample instant.
The sampling and the output are a numba kernel (cached on disk) on the role
arrays; :func:`shear_speed` is also the tether's mean-wind profile.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..common.parameters import Parameter, defaults
from ..common.ports import Ports

FT = 0.3048  # m per ft
KT = 0.514444  # m/s per knot
SAMPLE_TIME = 0.1  # s, sample time of the discrete Dryden filters (10 Hz noise)

#: W20 (wind speed at 20 ft) that sets the low-altitude turbulence intensity, indexed by
#: the intensity 1, 2, 3 (0: no turbulence).
INTENSITY_W20 = (0.0, 15.0 * KT, 30.0 * KT, 45.0 * KT)
#: sigma above 2000 ft (the 1750 ft scale length band) in m/s, indexed by the intensity.
INTENSITY_SIGMA_HIGH = (0.0, 6.9 * FT, 9.6 * FT, 17.6 * FT)
# Positions in the role arrays (contract order, tests/test_wind.py checks them).
IN_ETA, IN_POSITION_Z, IN_AIRSPEED = 0, 5, 6
OUT_WIND, OUT_PROFILE = 0, 3  # wind_O (3); shear speed, height, roughness, direction
NEXT_SAMPLE = 3  # in the state array, after the turbulence u, v, w
L_HIGH = 1750.0 * FT  # m, scale length above 2000 ft


@njit(cache=True)
def shear_speed(height: float, speed_ref: float, height_ref: float, roughness: float) -> float:
    """Mean wind speed of the log profile at ``height`` above ground (0 below z0)."""
    if height <= roughness:
        return 0.0
    return speed_ref * math.log(height / roughness) / math.log(height_ref / roughness)


@njit(cache=True)
def _low_altitude(h_ft: float, w20: float) -> tuple[float, float, float, float]:
    """L_u, L_w, sigma_u, sigma_w of the low-altitude forms at h_ft feet for W20 in m/s."""
    k = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * w20
    return h_ft / k**1.2 * FT, h_ft * FT, sigma_w / k**0.4, sigma_w


@njit(cache=True)
def dryden_scales(height: float, intensity: int, w20: float = -1.0
                  ) -> tuple[float, float, float, float]:
    """Scale lengths L_u (= L_v), L_w and intensities sigma_u (= sigma_v), sigma_w in SI.

    Low-altitude forms below 1000 ft with the intensity ``w20`` (m/s; negative:
    the category's, ``INTENSITY_W20``), the 1750 ft values of the category above
    2000 ft, linear interpolation in between; the height is limited to >= 10 ft
    as in the Toolbox block.
    """
    if intensity == 0:
        return 1.0, 1.0, 0.0, 0.0
    if w20 < 0.0:
        w20 = INTENSITY_W20[intensity]
    high = INTENSITY_SIGMA_HIGH[intensity]
    h_ft = max(height / FT, 10.0)
    if h_ft <= 1000.0:
        return _low_altitude(h_ft, w20)
    if h_ft >= 2000.0:
        return L_HIGH, L_HIGH, high, high
    a = (h_ft - 1000.0) / 1000.0
    l_u, l_w, sigma_u, sigma_w = _low_altitude(1000.0, w20)
    return ((1 - a) * l_u + a * L_HIGH, (1 - a) * l_w + a * L_HIGH,
            (1 - a) * sigma_u + a * high, (1 - a) * sigma_w + a * high)


class WindModel(Ports):
    """Wind at the aircraft: shear at its altitude plus Dryden turbulence."""

    ROLE = "wind"
    PARAMETERS = (
        Parameter("speed_ref", 9.8, "m/s", "mean wind speed at the reference height (shear W20)",
                  minimum=0.0, maximum=60.0),
        Parameter("height_ref", 20.0 * FT, "m", "reference height of the shear profile (20 ft)",
                  minimum=0.01, maximum=1000.0),
        Parameter("roughness", 0.15 * FT, "m", "roughness length z0 (0.15 ft, category C)",
                  minimum=0.0001, maximum=5.0),
        Parameter("direction", 0.0, "rad", "direction the mean wind blows towards, from north",
                  minimum=-7.0, maximum=7.0),
        Parameter("intensity", 2, "1", "turbulence: 0 none, 1 light, 2 moderate, 3 severe",
                  "Integer", minimum=0, maximum=3),
        Parameter("turbulence_w20", -1.0, "m/s", "W20 of the low-altitude turbulence "
                  "intensity (the Toolbox block's 'wind speed at 6 m'; negative: the "
                  "intensity category's 15, 30 or 45 kt); above 2000 ft the category's sigma",
                  minimum=-1.0, maximum=60.0),
    )

    def __init__(self) -> None:
        super().__init__()
        for name, value in defaults(self.PARAMETERS).items():
            setattr(self, name, value)
        self.airspeed = 20.0  # the contract's start value
        self._state = np.zeros(4)  # turbulence u, v, w along the mean-wind axes, next sample
        self._publish_profile()  # start values a master may hand on before initialisation

    def initialize(self) -> None:
        if self.intensity not in (0, 1, 2, 3):
            raise ValueError(f"intensity must be 0, 1, 2 or 3, got {self.intensity}")
        self._publish_profile()
        self._state[:] = 0.0
        self._settings = (float(self.speed_ref), float(self.height_ref), float(self.roughness),
                          float(self.direction), int(self.intensity),
                          float(self.turbulence_w20))
        _publish(self.inputs, self.outputs, self._state, *self._settings[:4])

    def step(self, t: float, h: float) -> None:
        _step(self.inputs, self.outputs, self._state, t, h, *self._settings)

    def _publish_profile(self) -> None:
        """The shear profile outputs: the parameters, for the tether's mean wind."""
        self.shear_speed_ref, self.shear_height_ref = self.speed_ref, self.height_ref
        self.shear_roughness, self.wind_direction = self.roughness, self.direction


@njit(cache=True)
def _step(inputs: np.ndarray, outputs: np.ndarray, state: np.ndarray, t: float, h: float,
          speed_ref: float, height_ref: float, roughness: float, direction: float,
          intensity: int, w20: float) -> None:
    """Draw the filters forward at every 10 Hz sample instant in [t, t + h); the wind at t + h."""
    while state[NEXT_SAMPLE] < t + h - 1e-9:
        if state[NEXT_SAMPLE] >= t - 1e-9:
            _sample(inputs, state, intensity, w20)
        state[NEXT_SAMPLE] += SAMPLE_TIME
    _publish(inputs, outputs, state, speed_ref, height_ref, roughness, direction)


@njit(cache=True)
def _sample(inputs: np.ndarray, state: np.ndarray, intensity: int, w20: float) -> None:
    """One sample of the three discrete Dryden filters driven by the noise inputs eta."""
    l_uv, l_w, sigma_uv, sigma_w = dryden_scales(-inputs[IN_POSITION_Z], intensity, w20)
    v_t = max(inputs[IN_AIRSPEED], 0.0) * SAMPLE_TIME
    for i in range(3):
        length, sigma = (l_w, sigma_w) if i == 2 else (l_uv, sigma_uv)
        a = min(v_t / length, 1.0)
        state[i] = (1.0 - a) * state[i] + math.sqrt(2.0 * a) * sigma * inputs[IN_ETA + i]


@njit(cache=True)
def _publish(inputs: np.ndarray, outputs: np.ndarray, state: np.ndarray, speed_ref: float,
             height_ref: float, roughness: float, direction: float) -> None:
    """wind_O: the mean wind at the aircraft's height plus the turbulence, rotated into O."""
    mean = shear_speed(-inputs[IN_POSITION_Z], speed_ref, height_ref, roughness)
    c, s = math.cos(direction), math.sin(direction)
    u, v, w = state[0], state[1], state[2]
    outputs[OUT_WIND] = (mean + u) * c - v * s
    outputs[OUT_WIND + 1] = (mean + u) * s + v * c
    outputs[OUT_WIND + 2] = w
