"""Window features of the SVM upset predictor (paper Sec. "Upset Condition Prediction").

The same code runs offline on all training windows at once and online in the
monitor FMU on the latest window, so every feature is vectorised over the
rows of an array ``(n_windows, window_len)`` and uses numpy only (the FMU
bundles ``fmus/`` without scipy or scikit-learn).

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

from collections.abc import Callable, Mapping, Sequence
from functools import cached_property, lru_cache, partial

import numpy as np

DEFAULT_TAUS: tuple[int, ...] = (1, 2, 3, 10)
"""Time-reversal lags in samples; 10 samples = 1 s at 10 Hz, the lag the paper selected."""

DEFAULT_F_HIGH = 1.0
"""Frequency in Hz above which ``fft_max_above`` looks (paper: 1 Hz)."""


class _Windows:
    """Windows (rows) and their shared intermediates, each computed once and only when asked.

    The feature functions of :func:`_features` read these, so computing a
    subset of the features skips the intermediates only the others need.
    """

    def __init__(self, x: np.ndarray, sample_rate: float, high: np.ndarray) -> None:
        self.x, self.n, self.sample_rate, self.high = x, x.shape[1], sample_rate, high

    @cached_property
    def mean(self) -> np.ndarray:
        return self.x.mean(axis=1)

    @cached_property
    def median(self) -> np.ndarray:
        return np.median(self.x, axis=1)

    @cached_property
    def c(self) -> np.ndarray:
        return self.x - self.mean[:, None]

    @cached_property
    def c2(self) -> np.ndarray:
        return self.c * self.c

    @cached_property
    def m2(self) -> np.ndarray:
        return self.c2.mean(axis=1)

    @cached_property
    def rms(self) -> np.ndarray:
        return np.sqrt(np.einsum("ij,ij->i", self.x, self.x) / self.n)

    @cached_property
    def max(self) -> np.ndarray:
        return self.x.max(axis=1)

    @cached_property
    def min(self) -> np.ndarray:
        return self.x.min(axis=1)

    @cached_property
    def amp(self) -> np.ndarray:
        """Single-sided amplitude spectrum without the DC bin."""
        amp = np.abs(np.fft.rfft(self.x, axis=1)[:, 1:]) * (2.0 / self.n)
        if self.n % 2 == 0:
            amp[:, -1] *= 0.5
        return amp

    def cumsum_range(self) -> np.ndarray:
        """max - min of the cumulative sum (plain, not mean-removed)."""
        cs = np.cumsum(self.x, axis=1)
        return cs.max(axis=1) - cs.min(axis=1)

    def trev(self, tau: int) -> np.ndarray:
        """Time-reversal asymmetry mean(d^3) / mean(d^2)^1.5, d = x(t) - x(t - tau)."""
        d = self.x[:, tau:] - self.x[:, :-tau]
        d2 = d * d
        return _ratio((d2 * d).mean(axis=1), d2.mean(axis=1) ** 1.5)


Feature = Callable[[_Windows], np.ndarray]


@lru_cache(maxsize=8)
def _features(taus: tuple[int, ...], f_high: float) -> dict[str, Feature]:
    """Feature name -> function of the windows, in column order (defines :func:`base_names`)."""
    return {
        "mean": lambda w: w.mean,
        "median": lambda w: w.median,
        "rms": lambda w: w.rms,
        "var": lambda w: w.m2 * (w.n / (w.n - 1)),
        "max": lambda w: w.max,
        "min": lambda w: w.min,
        "ptp_ratio": lambda w: _ratio(w.max - w.min, w.rms),
        "skew": lambda w: _ratio((w.c2 * w.c).mean(axis=1), w.m2 ** 1.5),
        "kurtosis": lambda w: _ratio((w.c2 * w.c2).mean(axis=1), w.m2 * w.m2),
        "crest": lambda w: _ratio(np.maximum(np.abs(w.max), np.abs(w.min)), w.rms),
        "mad": lambda w: np.median(np.abs(w.x - w.median[:, None]), axis=1),
        "cumsum_range": _Windows.cumsum_range,
        **{f"trev_tau{tau}": partial(_Windows.trev, tau=tau) for tau in taus},
        "max_slope": lambda w: (w.x[:, 1:] - w.x[:, :-1]).max(axis=1) * w.sample_rate,
        "fft_median": lambda w: np.median(w.amp, axis=1),
        "fft_max": lambda w: w.amp.max(axis=1),
        f"fft_max_above_{f_high:g}hz": lambda w: w.amp[:, w.high].max(axis=1),
    }


def base_names(taus: Sequence[int] = DEFAULT_TAUS, f_high: float = DEFAULT_F_HIGH) -> list[str]:
    """Feature names of one signal, in the column order of :func:`signal_features`."""
    return list(_features(tuple(taus), float(f_high)))


def feature_names(signals: Sequence[str], taus: Sequence[int] = DEFAULT_TAUS,
                  f_high: float = DEFAULT_F_HIGH) -> list[str]:
    """``<signal>.<feature>`` names in the column order of :func:`extract`."""
    return [f"{signal}.{name}" for signal in signals for name in base_names(taus, f_high)]


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """num / den with 0 where den == 0 (degenerate, constant windows)."""
    out = np.zeros(np.broadcast_shapes(num.shape, den.shape))
    np.divide(num, den, out=out, where=den != 0)
    return out


def signal_features(windows: np.ndarray, sample_rate: float, taus: Sequence[int] = DEFAULT_TAUS,
                    f_high: float = DEFAULT_F_HIGH,
                    names: Sequence[str] | None = None) -> np.ndarray:
    """Features of one signal for every window: (n_windows, window_len) -> (n_windows, n_feat).

    Columns follow :func:`base_names`, or ``names`` (a subset of them, in that
    order): only what those features need is computed, which the online
    monitor uses to score its window quickly. ``sample_rate`` in Hz scales
    the slope and places the FFT bins.
    """
    x = np.asarray(windows, dtype=float)
    if x.ndim != 2:
        raise ValueError(f"windows must be 2-D (n_windows, window_len), got shape {x.shape}")
    n = x.shape[1]
    if n < 3 or any(not 0 < tau < n for tau in taus):
        raise ValueError(f"window of {n} samples too short for lags {tuple(taus)}")
    high = np.fft.rfftfreq(n, 1.0 / sample_rate)[1:] > f_high
    if not high.any():
        raise ValueError(f"no FFT bin above {f_high} Hz at {sample_rate} Hz sample rate")
    functions = _features(tuple(taus), float(f_high))
    unknown = [] if names is None else [name for name in names if name not in functions]
    if unknown:
        raise ValueError(f"unknown features {unknown}; known: {list(functions)}")
    w = _Windows(x, sample_rate, high)
    return np.column_stack([functions[name](w)
                            for name in (functions if names is None else names)])


EXTRACT_BLOCK = 5000
"""Windows per block of :func:`extract` (measured: 3.1e4 windows/s against 1.4e4 in one pass)."""


def extract(windows: Mapping[str, np.ndarray], sample_rate: float,
            taus: Sequence[int] = DEFAULT_TAUS,
            f_high: float = DEFAULT_F_HIGH) -> tuple[list[str], np.ndarray]:
    """All features of all signals: names and matrix (n_windows, n_signals * n_feat).

    ``windows`` maps a signal name to its (n_windows, window_len) array; all
    signals share the rows (window i of every signal covers the same time).
    Computed ``EXTRACT_BLOCK`` windows at a time, whose temporaries stay in
    the cache: twice the throughput of one pass over 7e5 windows, same values.
    """
    names = feature_names(list(windows), taus, f_high)
    rows = {np.shape(w)[0] for w in windows.values()}
    if len(rows) > 1:
        raise ValueError(f"signals have different numbers of windows: {sorted(rows)}")
    n = rows.pop() if rows else 0
    per_signal = len(base_names(taus, f_high))
    out = np.empty((n, len(names)))
    for k, w in enumerate(windows.values()):
        for start in range(0, n, EXTRACT_BLOCK):
            stop = min(start + EXTRACT_BLOCK, n)
            out[start:stop, k * per_signal:(k + 1) * per_signal] = signal_features(
                np.asarray(w[start:stop]), sample_rate, taus, f_high)
    return names, out
