"""Upset predictor of the ``monitor`` role: threshold rule or trained SVM (paper step B).

``model_path`` empty (default): the paper's threshold predictor F_t > (1 + q)
F_set,traction, with F_t the tether force at the aircraft and F_set,traction
the traction set point (``force_set_traction``; its default and the controller's are
``vehicle.TRACTION_FORCE_SET``, 1600 N). The score is F_t / ((1 + q) F_set,traction) - 1
and the flag is set while it is positive. It watches the figure-of-eight
phases only (flight modes 1 traction, 2 and 4 the transitions, where the
paper's ruptures happen); in launch and retraction the score is -1 and the
flag clear. It refers to the traction set point, not the current one, so the
lowered set point of the avoidance manoeuvre (10 N, which the hanging tether
alone exceeds) or of the retraction cannot hold the flag.

``lead_time`` T > 0 (default 0, the paper's rule) makes it an *extrapolating*
threshold, a predictor family beyond the paper's: once F_t is above the traction
set point, the rule is applied to the force expected T ahead, F_t + T dF_t/dt,
with the rate the backward difference of F_t over each step, low-passed at
``rate_bandwidth``. It warns earlier of a fast rise above the set point (the
ruptures of a gust) without lowering the threshold for slow ones; below the set
point (the tension building up at the start of a transition) it is the paper's
rule.

``model_path`` set: the SVM predictor of a model file written by
``analysis/prediction/train.py`` (read by :mod:`.svm`, numpy only). The monitor keeps
a ring buffer of the last window of every signal the selected features
need, sampled at the model's sample rate f_s:

- Sampling instants. The inputs present in ``initialize()`` are the sample
  at the start time; the inputs present in ``step(t, h)`` are the sample at
  the step's end t + h, taken when t + h is a multiple of 1 / f_s (so a
  communication step of 0.01 s samples every 10th step at 10 Hz). Under the
  master's default Gauss-Seidel order (wind, aircraft, tether_winch before
  the monitor) wind, a_z_tau, F_t and alpha are then the values at t + h, as
  in the logged row of time t + h; the controller steps after the monitor,
  so ``path_error`` is its value at t (one step old). A step that skips a
  sample instant (h > 1 / f_s or misaligned) is an error.
- Wind in frame W is computed from the O-frame wind and the wind direction
  with :func:`.svm.wind_w_sample`, the arithmetic of the training
  segmentation's :func:`.svm.wind_w`.
- At each sample with a full window only the selected features of the
  trailing window are computed (:func:`.features.window_features`, per used
  signal only the base features the model uses) and scored
  (:func:`.svm.window_decision`): the compiled kernels the offline predictor runs,
  so the score is bit for bit the offline one.
  ``upset_score = -decision`` (decision > 0 is the SVM's nominal class +1),
  so a positive score means upset, and ``upset_flag = upset_score > 0``, as
  the role says. Before the first full window the score is 0 and the flag
  False; between sample instants both hold their last values.

``shadow`` true: the monitor scores as above but never raises its flag, so the flight is
that of no predictor while ``upset_score`` says, at every step, whether the predictor would
have alarmed (step C's shortcut: a predictor that changes nothing before its first alarm
alarms in a flight iff its shadow's score turns positive in it).

Both predictors' steps are numba kernels (cached on disk) on the role arrays;
an SVM sample is two kernel calls, :func:`_take_sample` and :func:`_score` (with
numpy's rfft of the window between them for a selected spectral feature of a window
longer than :data:`.features.DFT_MAX`). In process the whole step is compiled but for
the first step, a step off the sample grid (whose errors the Python step words) and
that rfft.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import carray, njit

from ..common.compiled import EXCEPTION, OK, PYTHON, compiled
from ..common.parameters import Parameter, defaults
from ..common.ports import Ports
from ..common.vehicle import FIGURE_OF_EIGHT_MODES, TRACTION_FORCE_SET
from .features import base_names, plan
from .svm import (
    INPUT_SIGNALS,
    WIND_SIGNALS,
    SvmModel,
    shared_model,
    wind_w_sample,
    window_decision,
)

_GRID_TOL = 1e-6  # a time is on the sample grid when |t f_s - round(t f_s)| is below this
# Positions in the role arrays (contract order, tests/test_monitor.py checks them).
IN_WIND, IN_DIRECTION, IN_FORCE, IN_FORCE_SET, IN_MODE = 0, 3, 5, 8, 9
OUT_FLAG, OUT_SCORE = 0, 1
MARGIN, REFERENCE, LEAD, BANDWIDTH, SHADOW = range(5)  # the settings array
# The SVM's sample clock: the step end (t + h) f_s from which to sample, f_s, the grid index
# of the newest sample (NaN before the first step) and the samples taken so far.
DUE, RATE, LAST, COUNT = range(4)
# The SVM's sizes and scalars, one float array for the compiled step (:func:`_svm_arrays`).
(N_SIGNALS, WINDOW_LEN, N_CODES, N_TAUS, N_HIGH, DFT_ROWS, DFT_COLS, N_FEATURES,
 N_COMPONENTS, SAMPLE_RATE, GAMMA, INTERCEPT, NEEDS_RFFT) = range(13)


class Monitor(Ports):
    """Upset predictor filling the ``monitor`` role (threshold or SVM, see module doc)."""

    ROLE = "monitor"
    PARAMETERS = (
        Parameter("margin", 0.10, "1", "relative margin q above the tether force set point "
                  "(threshold predictor)", minimum=0.0, maximum=100.0),
        Parameter("model_path", "", "", "SVM model file (model.json written by kiteguard "
                  "train); empty: threshold predictor", "String", is_file=True),
        Parameter("force_set_traction", TRACTION_FORCE_SET, "N",
                  "the traction set point F_set,traction the threshold (1 + q) "
                  "F_set,traction refers to (the controller's force_set_traction)",
                  minimum=1e-6, maximum=1e6),
        Parameter("lead_time", 0.0, "s", "threshold predictor: apply the rule to F_t + "
                  "lead_time dF_t/dt (0: the paper's rule on F_t)", minimum=0.0, maximum=100.0),
        Parameter("rate_bandwidth", 10.0, "rad/s", "low-pass of the F_t rate the "
                  "extrapolation uses", minimum=1e-3, maximum=1e6),
        Parameter("shadow", False, "1", "score, but never raise upset_flag: the flight of no "
                  "predictor, with upset_score > 0 where this one would have alarmed",
                  "Boolean"),
    )

    def __init__(self) -> None:
        super().__init__()
        for name, value in defaults(self.PARAMETERS).items():
            setattr(self, name, value)
        self._svm: SvmModel | None = None

    def initialize(self) -> None:
        self._settings = np.array([self.margin, self.force_set_traction, self.lead_time,
                                   self.rate_bandwidth, bool(self.shadow)], dtype=float)
        if not self.model_path:
            self._svm = None
            self._rate = np.array([self.inputs[IN_FORCE], 0.0])  # last F_t, filtered rate
            _threshold(self.inputs, self.outputs, self._settings, self._rate, 0.0)
            self._silence()
            return
        svm = shared_model(self.model_path)
        self._signals = svm.used_signals()
        unknown = [s for s in self._signals if s not in WIND_SIGNALS and s not in INPUT_SIGNALS]
        if unknown:
            raise ValueError(f"model {self.model_path} needs signals the monitor does not "
                             f"have: {unknown}")
        # each signal's position in [wind in W (3), inputs], the vector a sample is taken of
        self._sources = np.array([WIND_SIGNALS.index(s) if s in WIND_SIGNALS
                                  else len(WIND_SIGNALS) + self.input_index(INPUT_SIGNALS[s])
                                  for s in self._signals])
        # per used signal only the base features the model selected (codes padded with -1);
        # _rows, _cols pick the model's columns from the per-signal outputs
        split = [tuple(f.split(".", 1)) for f in svm.features]
        known = base_names(svm.taus, svm.f_high)
        wanted = [[b for b in known if (sig, b) in split] for sig in self._signals]
        self._codes = np.full((len(self._signals), max(map(len, wanted))), -1, dtype=np.int64)
        for r, names in enumerate(wanted):
            self._codes[r, :len(names)] = [known.index(b) for b in names]
        self._rows = np.array([self._signals.index(sig) for sig, _ in split], dtype=np.int64)
        self._cols = np.array([wanted[self._signals.index(sig)].index(feat)
                               for sig, feat in split], dtype=np.int64)
        self._plan = plan(svm.window_len, svm.sample_rate, svm.taus, svm.f_high,
                          sorted({b for names in wanted for b in names}, key=known.index))
        self._high = self._plan.high.astype(np.int64)  # int64: the compiled step's too
        self._features = np.zeros(self._codes.shape)
        # the kernel's spectra argument when it computes them itself: made once, not per sample
        self._no_spectra = (None if self._plan.needs_rfft
                            else self._plan.spectra(np.empty((len(self._signals), 0))))
        self._svm = svm
        # each sample is written at pos and pos + n, so the window is always the contiguous
        # view [start, start + n) of this double-length buffer (no copy per sample)
        self._buffer = np.zeros((len(self._signals), 2 * svm.window_len))
        self._clock = np.array([-math.inf, svm.sample_rate, math.nan, 0.0])  # due at any step
        self.upset_flag = False
        self.upset_score = 0.0
        self._sample(svm)
        self._silence()

    def step(self, t: float, h: float) -> None:
        if self._svm is None:
            _threshold(self.inputs, self.outputs, self._settings, self._rate, h)
        elif (t + h) * self._clock[RATE] >= self._clock[DUE]:
            self._predict(t, h, self._svm)  # else the step ends before the next sample
        self._silence()

    def compiled_step(self) -> tuple[int, list[np.ndarray]]:
        """:meth:`step` as a C function and its arrays (:mod:`..common.compiled`): the
        threshold predictor's whole step; the SVM's samples on the grid, which hands the
        first step, one off the grid and a window that needs numpy's rfft to the Python
        step."""
        if self._svm is not None:
            return _compiled_svm_step(), self._svm_arrays(self._svm)
        return _compiled_step(), [self.inputs, self.outputs, self._settings, self._rate]

    def _svm_arrays(self, svm: SvmModel) -> list[np.ndarray]:
        """The SVM step's arrays in the order of :func:`_svm_step_arrays`: integer ones as
        float64 views of their bytes, sizes and scalars in one float array, the settings
        (shadow) last."""
        p = self._plan
        sizes = np.zeros(NEEDS_RFFT + 1)
        sizes[[N_SIGNALS, N_CODES]] = self._codes.shape
        sizes[[WINDOW_LEN, N_TAUS, N_HIGH]] = svm.window_len, len(p.taus), len(self._high)
        sizes[[DFT_ROWS, DFT_COLS]] = p.dft_cos.shape
        sizes[[N_FEATURES, N_COMPONENTS]] = svm.components_t.shape
        sizes[[SAMPLE_RATE, GAMMA, INTERCEPT]] = p.sample_rate, svm.gamma, svm.intercept
        sizes[NEEDS_RFFT] = p.needs_rfft
        as_float = [a.view(np.float64) for a in (self._sources, self._codes, p.taus,
                                                  self._high, self._rows, self._cols)]
        return [self._clock, sizes, self.inputs, self.outputs, self._buffer, *as_float,
                *(np.ascontiguousarray(a, dtype=float) for a in (
                    p.dft_cos, p.dft_sin, self._features, svm.mean, svm.scale,
                    svm.components_t, svm.c2, svm.weights)), self._settings]

    def _silence(self) -> None:
        """In shadow mode, clear the flag the step may have raised (the score stays)."""
        if self.shadow:
            self.outputs[OUT_FLAG] = 0.0

    def _predict(self, t: float, h: float, svm: SvmModel) -> None:
        """Take the sample the step ends on, if any; refuse a step that skips one."""
        rate, clock = svm.sample_rate, self._clock
        if math.isnan(clock[LAST]):  # the initial sample belongs to the start time t
            start = t * rate
            _sampled(clock, round(start))
            if abs(start - clock[LAST]) > _GRID_TOL:
                raise ValueError(f"start time {t} s is not on the {rate:g} Hz sample grid")
        last = int(clock[LAST])
        end = (t + h) * rate
        k = round(end)
        if abs(end - k) > _GRID_TOL:
            if math.floor(end) > last:
                raise ValueError(f"step {t} + {h} s skips the sample at "
                                 f"{(last + 1) / rate} s ({rate:g} Hz)")
            return
        if k > last + 1:
            raise ValueError(f"step {t} + {h} s skips the sample at {(last + 1) / rate} s "
                             f"({rate:g} Hz): the communication step must divide 1 / f_s")
        if k == last + 1:
            _sampled(clock, k)
            self._sample(svm)

    def _sample(self, svm: SvmModel) -> None:
        """Push the current inputs into the ring buffer; score the window once it is full."""
        n = svm.window_len
        if not _take_sample(self.inputs, self._buffer, self._sources, self._clock):
            return
        start = int(self._clock[COUNT]) % n  # oldest sample of the window
        window = self._buffer[:, start:start + n]
        p = self._plan
        spectra = p.spectra(window) if self._no_spectra is None else self._no_spectra
        _score(window, spectra, self._codes, p.taus, p.sample_rate, self._high, p.dft_cos,
               p.dft_sin, self._features, self._rows, self._cols, svm.mean, svm.scale,
               svm.components_t, svm.c2, svm.weights, svm.gamma, svm.intercept, self.outputs)


@njit(cache=True)
def threshold_score(force: float, margin: float, reference: float) -> float:
    """The threshold rule's score F / ((1 + q) F_set,traction) - 1: it alarms while positive.
    Monotone in F, so a run's peak of F decides whether the rule ever alarms."""
    return force / ((1.0 + margin) * reference) - 1.0


@njit(cache=True)
def _threshold(inputs: np.ndarray, outputs: np.ndarray, settings: np.ndarray,
               rate: np.ndarray, h: float) -> None:
    """Threshold predictor: score F / ((1 + q) F_set,traction) - 1, flag while positive.

    F = F_t + T dF_t/dt above the traction set point, else F_t (T = ``lead_time``;
    ``rate`` holds the last F_t and the filtered rate, advanced over the step h > 0).
    """
    force = inputs[IN_FORCE]
    if h > 0.0:
        raw = (force - rate[0]) / h
        rate[1] += (1.0 - math.exp(-settings[BANDWIDTH] * h)) * (raw - rate[1])
        rate[0] = force
    score = -1.0
    if round(inputs[IN_MODE]) in FIGURE_OF_EIGHT_MODES:
        expected = force + settings[LEAD] * rate[1] if force > settings[REFERENCE] else force
        score = threshold_score(expected, settings[MARGIN], settings[REFERENCE])
    outputs[OUT_SCORE] = score
    outputs[OUT_FLAG] = 1.0 if score > 0.0 else 0.0


N_INPUTS, N_OUTPUTS = len(Monitor.INPUTS), len(Monitor.OUTPUTS)


def _step_arrays(t: float, h: float, arrays: Any) -> int:
    """The threshold predictor's step on the arrays inputs, outputs, settings, rate,
    silenced in shadow mode (compiled step)."""
    try:
        outputs, settings = carray(arrays[1], N_OUTPUTS), carray(arrays[2], SHADOW + 1)
        _threshold(carray(arrays[0], N_INPUTS), outputs, settings, carray(arrays[3], 2), h)
        _silenced(outputs, settings)
    except Exception:
        return EXCEPTION
    return OK


_compiled_step = compiled(_step_arrays)


@njit(cache=True)
def _silenced(outputs: np.ndarray, settings: np.ndarray) -> None:
    """The compiled steps' :meth:`Monitor._silence`: in shadow mode, clear the flag."""
    if settings[SHADOW] != 0.0:
        outputs[OUT_FLAG] = 0.0


@njit(cache=True)
def _sampled(clock: np.ndarray, k: int) -> None:
    """The newest sample is now grid index k: the clock falls due at the next one."""
    clock[LAST] = k
    clock[DUE] = k + 1 - _GRID_TOL


@njit(cache=True)
def _take_sample(inputs: np.ndarray, buffer: np.ndarray, sources: np.ndarray,
                 clock: np.ndarray) -> bool:
    """Push one sample into the ring buffer; whether its window is full."""
    n = buffer.shape[1] // 2
    count = int(clock[COUNT])
    _push(inputs, buffer, count % n, sources)
    clock[COUNT] = count + 1
    return count + 1 >= n


@njit(cache=True)
def _score(window: np.ndarray, spectra: np.ndarray, codes: np.ndarray, taus: np.ndarray,
           sample_rate: float, high: np.ndarray, dft_cos: np.ndarray, dft_sin: np.ndarray,
           features: np.ndarray, rows: np.ndarray, cols: np.ndarray, mean: np.ndarray,
           scale: np.ndarray, components_t: np.ndarray, c2: np.ndarray, weights: np.ndarray,
           gamma: float, intercept: float, outputs: np.ndarray) -> None:
    """Score the window: upset_score = -decision, upset_flag while it is positive."""
    score = -window_decision(window, spectra, codes, taus, sample_rate, high, dft_cos, dft_sin,
                             features, rows, cols, mean, scale, components_t, c2, weights,
                             gamma, intercept)
    outputs[OUT_SCORE] = score
    outputs[OUT_FLAG] = 1.0 if score > 0.0 else 0.0


def _svm_step_arrays(t: float, h: float, arrays: Any) -> int:
    """The SVM's step (compiled step): nothing before the next sample instant (the outputs
    hold), the sample of a step that ends on it; the Python step's the first step, a step
    off the grid or skipping a sample (its errors) and windows whose spectrum needs numpy."""
    try:
        clock, sizes = carray(arrays[0], COUNT + 1), carray(arrays[1], NEEDS_RFFT + 1)
        end = (t + h) * clock[RATE]
        if end < clock[DUE]:
            return OK
        k = round(end)
        if (math.isnan(clock[LAST]) or sizes[NEEDS_RFFT] != 0.0 or abs(end - k) > _GRID_TOL
                or k != clock[LAST] + 1.0):
            return PYTHON
        n_sig, n, d = int(sizes[N_SIGNALS]), int(sizes[WINDOW_LEN]), int(sizes[N_FEATURES])
        codes_shape = (n_sig, int(sizes[N_CODES]))
        dft_shape = (int(sizes[DFT_ROWS]), int(sizes[DFT_COLS]))
        m = int(sizes[N_COMPONENTS])
        inputs, outputs = carray(arrays[2], N_INPUTS), carray(arrays[3], N_OUTPUTS)
        buffer = carray(arrays[4], (n_sig, 2 * n))
        _sampled(clock, k)
        if _take_sample(inputs, buffer, carray(arrays[5], n_sig).view(np.int64), clock):
            start = int(clock[COUNT]) % n
            _score(buffer[:, start:start + n], np.empty((n_sig, 0), dtype=np.complex128),
                   carray(arrays[6], codes_shape).view(np.int64),
                   carray(arrays[7], int(sizes[N_TAUS])).view(np.int64), sizes[SAMPLE_RATE],
                   carray(arrays[8], int(sizes[N_HIGH])).view(np.int64),
                   carray(arrays[11], dft_shape), carray(arrays[12], dft_shape),
                   carray(arrays[13], codes_shape), carray(arrays[9], d).view(np.int64),
                   carray(arrays[10], d).view(np.int64), carray(arrays[14], d),
                   carray(arrays[15], d), carray(arrays[16], (d, m)), carray(arrays[17], m),
                   carray(arrays[18], m), sizes[GAMMA], sizes[INTERCEPT], outputs)
        _silenced(outputs, carray(arrays[19], SHADOW + 1))
    except Exception:
        return EXCEPTION
    return OK


_compiled_svm_step = compiled(_svm_step_arrays)


@njit(cache=True)
def _push(inputs: np.ndarray, buffer: np.ndarray, pos: int, sources: np.ndarray) -> None:
    """Write one sample of every used signal at pos and pos + n of the double-length buffer.

    ``sources``: each signal's position in [wind in W (3), inputs].
    """
    w = wind_w_sample(inputs[IN_WIND], inputs[IN_WIND + 1], inputs[IN_WIND + 2],
                      inputs[IN_DIRECTION])
    n = buffer.shape[1] // 2
    for r in range(sources.shape[0]):
        k = sources[r]
        value = w[0] if k == 0 else w[1] if k == 1 else w[2] if k == 2 else inputs[k - 3]
        buffer[r, pos] = value
        buffer[r, pos + n] = value
