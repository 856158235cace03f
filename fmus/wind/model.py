"""MIL-F-8785C wind: log shear profile plus discrete Dryden turbulence at 10 Hz, a discrete
gust and a slow shift of the mean wind.

Frames: the world frame O is north-east-down at the ground station. The mean
wind blows towards ``wind_direction`` (clockwise from north). Turbulence
components u, v, w are generated along the mean-wind axes W (u along the mean
wind, v to its right, horizontal, w down) and rotated into O.

The discrete gust is MIL-F-8785C's 1-cosine shape in the distance x the aircraft
has flown through the air since the gust's onset (x integrates the airspeed input,
as in the MATLAB Discrete Wind Gust block): ``v = v_m / 2 (1 - cos(pi x / d_m))``
for 0 <= x <= d_m, then ``v_m``, added along the axes W. With a ``gust_plateau``
of p >= 0 m it falls back after x = d_m + p along the mirrored curve, so the gust
ends at x = 2 d_m + p. The wind shift ramps the shear's reference speed and the
mean direction linearly by their deltas from ``shift_start`` over ``shift_duration``
(0: a step). Both are off by default (zero amplitudes and deltas), and then nothing
of the output changes, bit for bit.

The Dryden filters are the first-order discrete forms of the MATLAB Aerospace
Toolbox block driven by unit-variance noise eta at sample time T = 0.1 s:
``x <- (1 - V T / L) x + sqrt(2 V T / L) sigma eta``. The noise samples are
the component's inputs (the run's theta), taken at each 10 Hz sample instant.
The sampling and the output are a numba kernel (cached on disk) on the role
arrays; :func:`shear_speed` is also the tether's mean-wind profile.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import carray, njit

from ..common.compiled import EXCEPTION, OK, compiled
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
OUT_DIRECTION = 6
NEXT_SAMPLE, GUST_DISTANCE = 3, 4  # in the state array, after the turbulence u, v, w
STATE_SIZE = 5
# Positions in the events array of the gust and the shift parameters (EVENT_PARAMETERS).
EV_GUST, EV_LENGTH, EV_GUST_START, EV_PLATEAU = 0, 3, 4, 5
EV_SHIFT_START, EV_SHIFT_DURATION, EV_SHIFT_SPEED, EV_SHIFT_DIRECTION = 6, 7, 8, 9
EVENT_PARAMETERS = ("gust_u", "gust_v", "gust_w", "gust_length", "gust_start", "gust_plateau",
                    "shift_start", "shift_duration", "shift_speed", "shift_direction")
L_HIGH = 1750.0 * FT  # m, scale length above 2000 ft
# The settings array: the mean wind, the turbulence, then the EVENT_PARAMETERS.
S_SPEED, S_HEIGHT, S_ROUGHNESS, S_DIRECTION, S_INTENSITY, S_W20, S_EVENTS = range(7)
SETTINGS_SIZE = S_EVENTS + len(EVENT_PARAMETERS)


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


@njit(cache=True)
def gust_shape(x: float, length: float, plateau: float) -> float:
    """Share of the gust amplitude x metres into a 1-cosine gust of length d_m ``length``
    (MIL-F-8785C), falling back after a ``plateau`` of >= 0 m (negative: it holds)."""
    if x <= 0.0:
        return 0.0
    if x < length:
        return 0.5 * (1.0 - math.cos(math.pi * x / length))
    back = x - length - plateau
    if plateau < 0.0 or back <= 0.0:
        return 1.0
    if back < length:
        return 0.5 * (1.0 + math.cos(math.pi * back / length))
    return 0.0


@njit(cache=True)
def ramp(t: float, start: float, duration: float) -> float:
    """0 before ``start``, rising linearly to 1 over ``duration`` (0: a step), then 1."""
    if t < start:
        return 0.0
    if duration <= 0.0 or t >= start + duration:
        return 1.0
    return (t - start) / duration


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
        Parameter("gust_u", 0.0, "m/s", "discrete gust amplitude v_m along the mean wind "
                  "(wind axes W, x; 0: no gust)", minimum=-30.0, maximum=30.0),
        Parameter("gust_v", 0.0, "m/s", "discrete gust amplitude v_m to the right of the mean "
                  "wind, horizontal (wind axes W, y)", minimum=-30.0, maximum=30.0),
        Parameter("gust_w", 0.0, "m/s", "discrete gust amplitude v_m downwards (wind axes W, "
                  "z; negative: an updraft)", minimum=-30.0, maximum=30.0),
        Parameter("gust_length", 120.0, "m", "discrete gust length d_m: the distance flown "
                  "through the air from onset to full amplitude", minimum=1.0, maximum=1e4),
        Parameter("gust_start", 0.0, "s", "onset time of the discrete gust",
                  minimum=0.0, maximum=1e7),
        Parameter("gust_plateau", -1.0, "m", "distance flown at full amplitude before the "
                  "gust falls back along the mirrored 1-cosine (negative: it holds, "
                  "MIL-F-8785C's single gust)", minimum=-1.0, maximum=1e5),
        Parameter("shift_start", 0.0, "s", "start of the linear shift of the mean wind",
                  minimum=0.0, maximum=1e7),
        Parameter("shift_duration", 0.0, "s", "duration of the mean-wind shift (0: a step)",
                  minimum=0.0, maximum=1e7),
        Parameter("shift_speed", 0.0, "m/s", "change of the shear's reference speed speed_ref "
                  "over the shift (the whole profile scales with it)",
                  minimum=-60.0, maximum=60.0),
        Parameter("shift_direction", 0.0, "rad", "change of the mean wind direction over the "
                  "shift (positive: clockwise seen from above, north to east)",
                  minimum=-7.0, maximum=7.0),
    )

    def __init__(self) -> None:
        super().__init__()
        for name, value in defaults(self.PARAMETERS).items():
            setattr(self, name, value)
        self.airspeed = 20.0  # the contract's start value
        self._state = np.zeros(STATE_SIZE)  # turbulence u, v, w along W, next sample, gust distance
        self._publish_profile()  # start values a master may hand on before initialisation

    def initialize(self) -> None:
        if self.intensity not in (0, 1, 2, 3):
            raise ValueError(f"intensity must be 0, 1, 2 or 3, got {self.intensity}")
        self._publish_profile()
        self._state[:] = 0.0
        if self.speed_ref + self.shift_speed < 0.0:
            raise ValueError(f"speed_ref + shift_speed must be >= 0, got {self.speed_ref} + "
                             f"{self.shift_speed}")
        self._settings = np.array([self.speed_ref, self.height_ref, self.roughness,
                                   self.direction, self.intensity, self.turbulence_w20,
                                   *(getattr(self, n) for n in EVENT_PARAMETERS)], dtype=float)
        _output(self.inputs, self.outputs, self._state, 0.0, *self._settings[:S_INTENSITY],
                self._settings[S_EVENTS:])

    def step(self, t: float, h: float) -> None:
        _step(self.inputs, self.outputs, self._state, self._settings, t, h)

    def compiled_step(self) -> tuple[int, list[np.ndarray]]:
        """:meth:`step` as a C function and its arrays (:mod:`..common.compiled`)."""
        return _compiled_step(), [self.inputs, self.outputs, self._state, self._settings]

    def _publish_profile(self) -> None:
        """The shear profile outputs: the parameters, for the tether's mean wind."""
        self.shear_speed_ref, self.shear_height_ref = self.speed_ref, self.height_ref
        self.shear_roughness, self.wind_direction = self.roughness, self.direction


@njit(cache=True)
def _step(inputs: np.ndarray, outputs: np.ndarray, state: np.ndarray, settings: np.ndarray,
          t: float, h: float) -> None:
    """Draw the filters forward at every 10 Hz sample instant in [t, t + h), fly the part
    of the step after the gust's onset into it; the wind at t + h."""
    intensity, w20, events = int(settings[S_INTENSITY]), settings[S_W20], settings[S_EVENTS:]
    while state[NEXT_SAMPLE] < t + h - 1e-9:
        if state[NEXT_SAMPLE] >= t - 1e-9:
            _sample(inputs, state, intensity, w20)
        state[NEXT_SAMPLE] += SAMPLE_TIME
    flown = t + h - max(t, events[EV_GUST_START])
    if flown > 0.0:
        state[GUST_DISTANCE] += max(inputs[IN_AIRSPEED], 0.0) * flown
    _output(inputs, outputs, state, t + h, settings[S_SPEED], settings[S_HEIGHT],
            settings[S_ROUGHNESS], settings[S_DIRECTION], events)


N_INPUTS, N_OUTPUTS = len(WindModel.INPUTS), len(WindModel.OUTPUTS)


def _step_arrays(t: float, h: float, arrays: Any) -> int:
    """:func:`_step` on the arrays inputs, outputs, state, settings (compiled step)."""
    try:
        _step(carray(arrays[0], N_INPUTS), carray(arrays[1], N_OUTPUTS),
              carray(arrays[2], STATE_SIZE), carray(arrays[3], SETTINGS_SIZE), t, h)
    except Exception:
        return EXCEPTION
    return OK


_compiled_step = compiled(_step_arrays)


@njit(cache=True)
def _output(inputs: np.ndarray, outputs: np.ndarray, state: np.ndarray, t: float,
            speed_ref: float, height_ref: float, roughness: float, direction: float,
            events: np.ndarray) -> None:
    """The outputs at ``t``: the shifted mean wind (and its profile outputs) and the gust,
    each only when it is on, so that without them every output is as before."""
    if events[EV_SHIFT_SPEED] != 0.0 or events[EV_SHIFT_DIRECTION] != 0.0:
        share = ramp(t, events[EV_SHIFT_START], events[EV_SHIFT_DURATION])
        speed_ref += share * events[EV_SHIFT_SPEED]
        direction += share * events[EV_SHIFT_DIRECTION]
        outputs[OUT_PROFILE] = speed_ref
        outputs[OUT_DIRECTION] = direction
    share = 0.0
    if events[EV_GUST] != 0.0 or events[EV_GUST + 1] != 0.0 or events[EV_GUST + 2] != 0.0:
        share = gust_shape(state[GUST_DISTANCE], events[EV_LENGTH], events[EV_PLATEAU])
    _publish(inputs, outputs, state, speed_ref, height_ref, roughness, direction,
             share * events[EV_GUST], share * events[EV_GUST + 1], share * events[EV_GUST + 2])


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
             height_ref: float, roughness: float, direction: float, gust_u: float,
             gust_v: float, gust_w: float) -> None:
    """wind_O: the mean wind at the aircraft's height plus the turbulence (and the gust
    along W, when it is on), rotated into O."""
    mean = shear_speed(-inputs[IN_POSITION_Z], speed_ref, height_ref, roughness)
    c, s = math.cos(direction), math.sin(direction)
    u, v, w = state[0], state[1], state[2]
    if gust_u != 0.0 or gust_v != 0.0 or gust_w != 0.0:
        u, v, w = u + gust_u, v + gust_v, w + gust_w
    outputs[OUT_WIND] = (mean + u) * c - v * s
    outputs[OUT_WIND + 1] = (mean + u) * s + v * c
    outputs[OUT_WIND + 2] = w
