"""Window features of the SVM upset predictor (paper Sec. "Upset Condition Prediction").

The same compiled code runs offline on all training windows and online in the
monitor FMU on the latest window: :func:`window_features`, one numba kernel
that computes the requested features of one window (numpy and numba only: the
FMU bundles ``fmus/`` without scipy or scikit-learn). A window's features are
therefore bit for bit the same whether it is scored alone, in a batch, or
among other requested features; :func:`signal_features` and :func:`extract`
loop it over the rows. The spectrum of a window of up to ``DFT_MAX`` samples
is a DFT against a table of cos and sin inside the kernel (n^2 / 2
multiply-adds: cheaper there than a call to numpy's FFT, which the monitor
would make at every sample); longer windows get ``numpy.fft.rfft`` from the
caller, which transforms each row on its own (tested).

Conventions, each pinned by a test against an independent implementation
(tests/test_features.py):

- ``var``: sample variance, ddof = 1 (MATLAB ``var``, the paper's tool).
- ``skew``: biased moment ratio m3 / m2^1.5 (MATLAB ``skewness``,
  scipy ``skew(bias=True)``).
- ``kurtosis``: biased, not excess, m4 / m2^2 (MATLAB ``kurtosis``,
  scipy ``kurtosis(fisher=False, bias=True)``); 3 for a normal sample.
- ``mad``: median absolute deviation from the median, unscaled
  (scipy ``median_abs_deviation(scale=1)``; not MATLAB's default mean one).
- ``crest``: max |x| / rms (MATLAB ``peak2rms``).
- ``ptp_ratio``: maximum peak-to-peak ratio, (max x - min x) / rms, the
  peak-to-peak amplitude (MATLAB ``peak2peak``) normalised by the rms the
  same way ``peak2rms`` normalises the peak, so it is scale-free like the
  crest factor. This is this project's definition: the paper names the
  feature without a formula.
- ``cumsum_range``: plain range of the cumulative sum, max_k S_k - min_k S_k
  with S_k = x_1 + ... + x_k (not the mean-removed form of Kim et al. 2014).
- ``trev_tau<k>``: time-reversal asymmetry statistic, paper Eq. shift_stat,
  the normalised hctsa ``CO_trev`` form mean(d^3) / mean(d^2)^1.5 with
  d = x(t) - x(t - k samples), raw signal (no z-scoring).
- ``max_slope``: largest forward difference times the sample rate (signed,
  so a fast rise counts, a fast fall does not).
- FFT features use the single-sided amplitude spectrum of the raw window,
  A_0 = |X_0| / n, A_k = 2 |X_k| / n for 0 < k < n/2, A_{n/2} = |X_{n/2}| / n
  (even n), so a sinusoid of amplitude a on a bin gives A_k = a. The DC bin
  is left out (it is the mean, already a feature): ``fft_median`` and
  ``fft_max`` run over bins k >= 1, ``fft_max_above_<f>hz`` over bins with
  frequency strictly above f (1 Hz in the paper).

A ratio whose denominator is zero (a constant window: skew, kurtosis,
crest, ptp_ratio, trev) is set to 0, so the online predictor never sees NaN.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

DEFAULT_TAUS: tuple[int, ...] = (1, 2, 3, 10)
"""Time-reversal lags in samples; 10 samples = 1 s at 10 Hz, the lag the paper selected."""

DEFAULT_F_HIGH = 1.0
"""Frequency in Hz above which ``fft_max_above`` looks (paper: 1 Hz)."""

_FIXED = ("mean", "median", "rms", "var", "max", "min", "ptp_ratio", "skew", "kurtosis",
          "crest", "mad", "cumsum_range")
"""The features before the lags; a feature's code is its column in :func:`base_names`."""
_TREV = len(_FIXED)  # code of the first trev_tau<k>; then max_slope and the three FFT ones


def base_names(taus: Sequence[int] = DEFAULT_TAUS, f_high: float = DEFAULT_F_HIGH) -> list[str]:
    """Feature names of one signal, in the column order of :func:`signal_features`."""
    return [*_FIXED, *(f"trev_tau{int(tau)}" for tau in taus), "max_slope", "fft_median",
            "fft_max", f"fft_max_above_{float(f_high):g}hz"]


def feature_names(signals: Sequence[str], taus: Sequence[int] = DEFAULT_TAUS,
                  f_high: float = DEFAULT_F_HIGH) -> list[str]:
    """``<signal>.<feature>`` names in the column order of :func:`extract`."""
    return [f"{signal}.{name}" for signal in signals for name in base_names(taus, f_high)]


DFT_MAX = 128
"""Longest window whose spectrum the kernel computes itself (table DFT)."""


@dataclass(frozen=True)
class Plan:
    """What :func:`window_features` needs besides the window: codes, lags, rate, FFT bins.

    ``codes``: columns of :func:`base_names` to compute, in output order; ``high``:
    the FFT bins 1 .. n // 2 above f_high; ``spectral``: whether a code needs the
    spectrum; ``dft_cos``, ``dft_sin``: cos and sin of 2 pi j k / n (rows j = 0 .. n - 1,
    columns k = 1 .. n // 2) when the kernel computes the spectrum, else empty.
    """

    codes: np.ndarray
    taus: np.ndarray
    sample_rate: float
    high: np.ndarray
    spectral: bool
    dft_cos: np.ndarray
    dft_sin: np.ndarray

    @property
    def needs_rfft(self) -> bool:
        """Whether a planned feature needs the spectrum and the kernel does not compute it."""
        return self.spectral and self.dft_cos.shape[0] == 0

    def spectra(self, windows: np.ndarray) -> np.ndarray:
        """The rfft of each row of ``windows`` (n_rows, n) that the kernel needs from outside.

        Empty (n_rows, 0) when no planned feature needs the spectrum or the kernel
        computes it (windows up to ``DFT_MAX`` samples).
        """
        if self.needs_rfft:
            return np.fft.rfft(windows, axis=-1)
        return np.empty((*np.shape(windows)[:-1], 0), dtype=complex)


def plan(window_len: int, sample_rate: float, taus: Sequence[int] = DEFAULT_TAUS,
         f_high: float = DEFAULT_F_HIGH, names: Sequence[str] | None = None) -> Plan:
    """Check the settings and plan the features ``names`` (default all) of windows this long.

    Plans are cached (their arrays are shared: read them, never write them).
    """
    return _plan(int(window_len), float(sample_rate), tuple(int(t) for t in taus),
                 float(f_high), None if names is None else tuple(names), DFT_MAX)


@lru_cache(maxsize=64)
def _plan(n: int, sample_rate: float, taus: tuple[int, ...], f_high: float,
          names: tuple[str, ...] | None, dft_max: int) -> Plan:
    if n < 3 or any(not 0 < tau < n for tau in taus):
        raise ValueError(f"window of {n} samples too short for lags {tuple(taus)}")
    high = np.fft.rfftfreq(n, 1.0 / sample_rate)[1:] > f_high
    if not high.any():
        raise ValueError(f"no FFT bin above {f_high} Hz at {sample_rate} Hz sample rate")
    known = base_names(taus, f_high)
    unknown = [] if names is None else [name for name in names if name not in known]
    if unknown:
        raise ValueError(f"unknown features {unknown}; known: {known}")
    codes = np.arange(len(known)) if names is None else np.array([known.index(f) for f in names])
    codes = codes.astype(np.int64)
    spectral = bool(np.any(codes > _TREV + len(taus)))
    if spectral and n <= dft_max:  # the angle 2 pi (j k mod n) / n, reduced exactly
        angle = 2.0 * np.pi * (np.outer(np.arange(n), np.arange(1, n // 2 + 1)) % n) / n
        dft_cos, dft_sin = np.cos(angle), np.sin(angle)
    else:
        dft_cos = dft_sin = np.empty((0, 0))
    return Plan(codes, np.asarray(taus, dtype=np.int64), float(sample_rate), high, spectral,
                dft_cos, dft_sin)


@njit(cache=True)
def _ratio(num: float, den: float) -> float:
    """num / den, 0 where den == 0 (degenerate, constant windows)."""
    return num / den if den != 0.0 else 0.0


@njit(cache=True)
def window_features(x: np.ndarray, spectrum: np.ndarray, codes: np.ndarray, taus: np.ndarray,
                    sample_rate: float, high: np.ndarray, dft_cos: np.ndarray,
                    dft_sin: np.ndarray, out: np.ndarray) -> None:
    """Features ``codes`` (columns of :func:`base_names`) of the window ``x`` into ``out``.

    The spectrum is ``spectrum`` (``numpy.fft.rfft(x)``) if that is not empty, else
    the DFT against the tables ``dft_cos``, ``dft_sin`` (:class:`Plan`). Each
    intermediate (moments, sorted values, amplitudes) is computed by one code path
    whichever features ask for it, and only if one does.
    """
    n = x.shape[0]
    n_tau = taus.shape[0]
    total, squares, hi, lo = 0.0, 0.0, x[0], x[0]
    for i in range(n):
        v = x[i]
        total += v
        squares += v * v
        hi = max(hi, v)
        lo = min(lo, v)
    mean = total / n
    rms = math.sqrt(squares / n)
    m2, m3, m4 = 0.0, 0.0, 0.0
    for i in range(n):
        d = x[i] - mean
        d2 = d * d
        m2 += d2
        m3 += d2 * d
        m4 += d2 * d2
    m2, m3, m4 = m2 / n, m3 / n, m4 / n
    wants_median = wants_spectrum = False
    for c in codes:
        wants_median |= c == 1 or c == 10
        wants_spectrum |= c > _TREV + n_tau
    median = np.median(x) if wants_median else 0.0
    amp = np.zeros(n // 2)
    if wants_spectrum and spectrum.shape[0] > 0:
        for k in range(n // 2):
            amp[k] = abs(spectrum[k + 1]) * (2.0 / n)
    elif wants_spectrum:
        re, im = np.zeros(n // 2), np.zeros(n // 2)
        for j in range(n):
            for k in range(n // 2):  # each bin summed over j in order; vectorises over k
                re[k] += x[j] * dft_cos[j, k]
                im[k] -= x[j] * dft_sin[j, k]
        for k in range(n // 2):
            amp[k] = math.sqrt(re[k] * re[k] + im[k] * im[k]) * (2.0 / n)
    if wants_spectrum and n % 2 == 0:
        amp[-1] *= 0.5
    for k in range(codes.shape[0]):  # codes in base_names order: _FIXED, lags, slope, FFT
        c = codes[k]
        if c == 0:
            v = mean
        elif c == 1:
            v = median
        elif c == 2:
            v = rms
        elif c == 3:
            v = m2 * (n / (n - 1.0))
        elif c == 4:
            v = hi
        elif c == 5:
            v = lo
        elif c == 6:
            v = _ratio(hi - lo, rms)
        elif c == 7:
            v = _ratio(m3, m2 ** 1.5)
        elif c == 8:
            v = _ratio(m4, m2 * m2)
        elif c == 9:
            v = _ratio(max(abs(hi), abs(lo)), rms)
        elif c == 10:
            v = np.median(np.abs(x - median))
        elif c == 11:
            s, s_hi, s_lo = 0.0, -np.inf, np.inf
            for i in range(n):
                s += x[i]
                s_hi = max(s_hi, s)
                s_lo = min(s_lo, s)
            v = s_hi - s_lo
        elif c < _TREV + n_tau:
            tau = taus[c - _TREV]
            d2_sum, d3_sum = 0.0, 0.0
            for i in range(tau, n):
                d = x[i] - x[i - tau]
                d2 = d * d
                d2_sum += d2
                d3_sum += d2 * d
            v = _ratio(d3_sum / (n - tau), (d2_sum / (n - tau)) ** 1.5)
        elif c == _TREV + n_tau:
            v = -np.inf
            for i in range(1, n):
                v = max(v, x[i] - x[i - 1])
            v *= sample_rate
        elif c == _TREV + n_tau + 1:
            v = np.median(amp)
        elif c == _TREV + n_tau + 2:
            v = amp.max()
        else:
            v = 0.0
            for i in range(amp.shape[0]):
                if high[i]:
                    v = max(v, amp[i])
        out[k] = v


@njit(cache=True)
def _rows(x: np.ndarray, spectra: np.ndarray, codes: np.ndarray, taus: np.ndarray,
          sample_rate: float, high: np.ndarray, dft_cos: np.ndarray, dft_sin: np.ndarray,
          out: np.ndarray) -> None:
    for i in range(x.shape[0]):
        window_features(x[i], spectra[i], codes, taus, sample_rate, high, dft_cos, dft_sin,
                        out[i])


def signal_features(windows: np.ndarray, sample_rate: float, taus: Sequence[int] = DEFAULT_TAUS,
                    f_high: float = DEFAULT_F_HIGH,
                    names: Sequence[str] | None = None) -> np.ndarray:
    """Features of one signal for every window: (n_windows, window_len) -> (n_windows, n_feat).

    Columns follow :func:`base_names`, or ``names`` (a subset of them, in that
    order): only what those features need is computed. ``sample_rate`` in Hz
    scales the slope and places the FFT bins.
    """
    x = np.asarray(windows, dtype=float)
    if x.ndim != 2:
        raise ValueError(f"windows must be 2-D (n_windows, window_len), got shape {x.shape}")
    p = plan(x.shape[1], sample_rate, taus, f_high, names)
    out = np.empty((x.shape[0], len(p.codes)))
    _rows(x, p.spectra(x), p.codes, p.taus, p.sample_rate, p.high, p.dft_cos, p.dft_sin, out)
    return out


def extract(windows: Mapping[str, np.ndarray], sample_rate: float,
            taus: Sequence[int] = DEFAULT_TAUS,
            f_high: float = DEFAULT_F_HIGH) -> tuple[list[str], np.ndarray]:
    """All features of all signals: names and matrix (n_windows, n_signals * n_feat).

    ``windows`` maps a signal name to its (n_windows, window_len) array; all
    signals share the rows (window i of every signal covers the same time).
    """
    names = feature_names(list(windows), taus, f_high)
    rows = {np.shape(w)[0] for w in windows.values()}
    if len(rows) > 1:
        raise ValueError(f"signals have different numbers of windows: {sorted(rows)}")
    n = rows.pop() if rows else 0
    per_signal = len(base_names(taus, f_high))
    out = np.empty((n, len(names)))
    for k, w in enumerate(windows.values()):
        out[:, k * per_signal:(k + 1) * per_signal] = signal_features(w, sample_rate, taus,
                                                                      f_high)
    return names, out
