"""Window features: every convention pinned against an independent implementation.

References: scipy.stats (moments, MAD), plain Python loops (hctsa CO_trev,
cumulative-sum range, slope, ratios), an explicit DFT sum, pycatch22's
CO_trev_1_num and tsfresh's calculators (after converting their
conventions, which differ from ours, by hand).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from kiteguard.fmus.monitor import features as ft

RTOL = 1e-9
FS = 10.0
TAUS = (1, 2, 3, 10)


@pytest.fixture(params=[50, 51], ids=["even", "odd"])
def windows(request: pytest.FixtureRequest) -> np.ndarray:
    """Random windows: offset random walks plus noise and a sinusoid (no values near 0)."""
    rng = np.random.default_rng(20240611 + request.param)
    n_win, n = 30, request.param
    t = np.arange(n) / FS
    walk = np.cumsum(rng.normal(size=(n_win, n)), axis=1)
    noise = rng.standard_t(4, size=(n_win, n))
    wave = rng.uniform(0.5, 2.0, (n_win, 1)) * np.sin(2 * np.pi * 1.7 * t)
    return 5.0 + walk + noise + wave + rng.uniform(-1, 1, (n_win, 1)) * 3


def column(x: np.ndarray, name: str, taus: tuple[int, ...] = TAUS) -> np.ndarray:
    """One named feature column of ``x``."""
    return ft.signal_features(x, FS, taus)[:, ft.base_names(taus).index(name)]


def co_trev_loop(s: list[float], tau: int) -> float:
    """hctsa CO_trev normalised form, mean(d^3) / mean(d^2)^1.5, as a plain loop."""
    d = [s[i] - s[i - tau] for i in range(tau, len(s))]
    return (sum(v ** 3 for v in d) / len(d)) / (sum(v ** 2 for v in d) / len(d)) ** 1.5


def test_names() -> None:
    names = ft.feature_names(["F_t", "alpha"], taus=(1, 4))
    per_signal = 12 + 2 + 4
    assert len(names) == 2 * per_signal
    assert names[0] == "F_t.mean" and names[per_signal] == "alpha.mean"
    assert "F_t.trev_tau4" in names and "alpha.fft_max_above_1hz" in names
    assert len(set(names)) == len(names)


def test_moments_against_scipy(windows: np.ndarray) -> None:
    """mean/median/rms; variance ddof 1; skew biased; kurtosis biased and not excess."""
    np.testing.assert_allclose(column(windows, "mean"), windows.mean(axis=1), rtol=RTOL)
    np.testing.assert_allclose(column(windows, "median"),
                               [stats.scoreatpercentile(w, 50) for w in windows], rtol=RTOL)
    np.testing.assert_allclose(column(windows, "rms"),
                               [math.sqrt(sum(v * v for v in w) / len(w)) for w in windows],
                               rtol=RTOL)
    np.testing.assert_allclose(column(windows, "var"), stats.tvar(windows, axis=1), rtol=RTOL)
    np.testing.assert_allclose(column(windows, "skew"),
                               stats.skew(windows, axis=1, bias=True), rtol=RTOL)
    np.testing.assert_allclose(column(windows, "kurtosis"),
                               stats.kurtosis(windows, axis=1, fisher=False, bias=True),
                               rtol=RTOL)
    np.testing.assert_allclose(column(windows, "mad"),
                               stats.median_abs_deviation(windows, axis=1, scale=1.0),
                               rtol=RTOL)


def test_kurtosis_is_not_excess() -> None:
    """A long normal sample has kurtosis ~3 (not ~0) and skew ~0."""
    x = np.random.default_rng(1).normal(size=(1, 200_000))
    assert column(x, "kurtosis")[0] == pytest.approx(3.0, abs=0.05)
    assert column(x, "skew")[0] == pytest.approx(0.0, abs=0.02)


def test_mad_is_median_not_mean_deviation() -> None:
    """MAD of [1, 2, 3, 4, 100] is 1 (median deviation); the mean deviation would be 30.4."""
    x = np.array([[1.0, 2.0, 3.0, 4.0, 100.0]])
    assert column(x, "mad", taus=(1,))[0] == 1.0


def test_loop_features(windows: np.ndarray) -> None:
    """max, min, ratios, cumulative-sum range, slope and CO_trev against plain loops."""
    rows = [list(map(float, w)) for w in windows]
    rms = [math.sqrt(sum(v * v for v in w) / len(w)) for w in rows]
    np.testing.assert_allclose(column(windows, "max"), [max(w) for w in rows], rtol=RTOL)
    np.testing.assert_allclose(column(windows, "min"), [min(w) for w in rows], rtol=RTOL)
    np.testing.assert_allclose(column(windows, "crest"),
                               [max(abs(v) for v in w) / r for w, r in zip(rows, rms, strict=True)],
                               rtol=RTOL)
    np.testing.assert_allclose(column(windows, "ptp_ratio"),
                               [(max(w) - min(w)) / r for w, r in zip(rows, rms, strict=True)],
                               rtol=RTOL)
    sums = [[sum(w[: k + 1]) for k in range(len(w))] for w in rows]
    np.testing.assert_allclose(column(windows, "cumsum_range"),
                               [max(s) - min(s) for s in sums], rtol=RTOL)
    np.testing.assert_allclose(column(windows, "max_slope"),
                               [max((w[i + 1] - w[i]) * FS for i in range(len(w) - 1))
                                for w in rows], rtol=RTOL)
    for tau in TAUS:
        np.testing.assert_allclose(column(windows, f"trev_tau{tau}"),
                                   [co_trev_loop(w, tau) for w in rows], rtol=RTOL)


def test_crest_uses_absolute_peak() -> None:
    """A negative spike sets the crest factor: max |x| / rms."""
    x = np.array([[1.0, 1.0, -4.0, 1.0]])
    assert column(x, "crest", taus=(1,))[0] == pytest.approx(4.0 / math.sqrt(19.0 / 4.0), rel=RTOL)


def test_trev_against_pycatch22(windows: np.ndarray) -> None:
    """pycatch22 CO_trev_1_num = mean(diff(z)^3), z-scored with ddof 1: undo that by hand."""
    pycatch22 = pytest.importorskip("pycatch22")
    ours = column(windows, "trev_tau1")
    for w, value in zip(windows, ours, strict=True):
        z = (w - w.mean()) / w.std(ddof=1)
        num = pycatch22.CO_trev_1_num(list(map(float, w)))
        np.testing.assert_allclose(num, np.mean(np.diff(z) ** 3), rtol=RTOL)
        np.testing.assert_allclose(value * np.mean(np.diff(z) ** 2) ** 1.5, num, rtol=RTOL)


def test_tsfresh_conventions(windows: np.ndarray) -> None:
    """tsfresh: variance ddof 0, skew/kurtosis unbiased (kurtosis excess): convert and match."""
    fc = pytest.importorskip("tsfresh.feature_extraction.feature_calculators")
    n = windows.shape[1]
    for i, w in enumerate(windows):
        row = ft.signal_features(w[None, :], FS, TAUS)[0]
        get = dict(zip(ft.base_names(TAUS), row, strict=True))
        np.testing.assert_allclose(fc.mean(w), get["mean"], rtol=RTOL)
        np.testing.assert_allclose(fc.median(w), get["median"], rtol=RTOL)
        np.testing.assert_allclose(fc.root_mean_square(w), get["rms"], rtol=RTOL)
        np.testing.assert_allclose(fc.maximum(w), get["max"], rtol=RTOL)
        np.testing.assert_allclose(fc.minimum(w), get["min"], rtol=RTOL)
        np.testing.assert_allclose(fc.variance(w) * n / (n - 1), get["var"], rtol=RTOL)
        g1, g2 = get["skew"], get["kurtosis"] - 3.0
        np.testing.assert_allclose(fc.skewness(w), g1 * math.sqrt(n * (n - 1)) / (n - 2),
                                   rtol=RTOL)
        np.testing.assert_allclose(fc.kurtosis(w),
                                   ((n + 1) * g2 + 6) * (n - 1) / ((n - 2) * (n - 3)), rtol=RTOL)
        np.testing.assert_allclose(fc.absolute_maximum(w) / get["rms"], get["crest"], rtol=RTOL)
        # tsfresh's time_reversal_asymmetry_statistic is another statistic
        # (mean of x_{t+2l}^2 x_{t+l} - x_{t+l} x_t^2): not comparable, by design.
        if i == 0:
            params = [{"attr": "abs", "coeff": k} for k in range(1, n // 2 + 1)]
            absx = np.array([v for _, v in fc.fft_coefficient(w, params)])
            amp = absx * 2 / n
            if n % 2 == 0:
                amp[-1] /= 2
            np.testing.assert_allclose(np.median(amp), get["fft_median"], rtol=RTOL)
            np.testing.assert_allclose(amp.max(), get["fft_max"], rtol=RTOL)


def test_fft_against_direct_dft(windows: np.ndarray) -> None:
    """Single-sided amplitude spectrum from an explicit DFT sum; DC excluded; > 1 Hz."""
    n = windows.shape[1]
    k = np.arange(1, n // 2 + 1)
    basis = np.exp(-2j * np.pi * np.outer(k, np.arange(n)) / n)
    amp = np.abs(windows @ basis.T) * 2 / n
    if n % 2 == 0:
        amp[:, -1] /= 2
    high = k * FS / n > 1.0
    np.testing.assert_allclose(column(windows, "fft_median"), np.median(amp, axis=1), rtol=RTOL)
    np.testing.assert_allclose(column(windows, "fft_max"), amp.max(axis=1), rtol=RTOL)
    np.testing.assert_allclose(column(windows, "fft_max_above_1hz"), amp[:, high].max(axis=1),
                               rtol=RTOL)


def test_long_windows_take_numpy_s_fft_with_the_same_numbers(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Past DFT_MAX samples the spectrum is numpy's rfft: the same features to rounding,
    and a window alone gives its batch row bit for bit."""
    rng = np.random.default_rng(7)
    spectral = ["fft_median", "fft_max", "fft_max_above_1hz"]
    for n in (50, ft.DFT_MAX + 3):
        x = 5.0 + np.cumsum(rng.normal(size=(20, n)), axis=1)
        k = np.arange(1, n // 2 + 1)
        amp = np.abs(x @ np.exp(-2j * np.pi * np.outer(k, np.arange(n)) / n).T) * 2 / n
        if n % 2 == 0:
            amp[:, -1] /= 2
        table = ft.signal_features(x, FS, TAUS, names=spectral)
        monkeypatch.setattr(ft, "DFT_MAX", 0)
        fft = ft.signal_features(x, FS, TAUS, names=spectral)
        monkeypatch.undo()
        np.testing.assert_allclose(fft, table, rtol=1e-12)
        np.testing.assert_allclose(table[:, 1], amp.max(axis=1), rtol=RTOL)
    assert ft.plan(n, FS, TAUS, names=spectral).spectra(x).shape == (20, n // 2 + 1)
    np.testing.assert_array_equal(ft.signal_features(x[3:4], FS, TAUS)[0],
                                  ft.signal_features(x, FS, TAUS)[3])


def test_fft_amplitude_and_band() -> None:
    """A 0.4 Hz sinusoid of amplitude 3 on a bin plus 1.6 Hz of amplitude 0.5 and a DC offset."""
    n = 50
    t = np.arange(n) / FS
    x = (7.0 + 3.0 * np.sin(2 * np.pi * 0.4 * t) + 0.5 * np.cos(2 * np.pi * 1.6 * t))[None, :]
    assert column(x, "fft_max")[0] == pytest.approx(3.0, rel=1e-12)
    assert column(x, "fft_max_above_1hz")[0] == pytest.approx(0.5, rel=1e-12)
    assert column(x, "fft_median")[0] == pytest.approx(0.0, abs=1e-12)
    nyquist = np.cos(np.pi * np.arange(n))[None, :]
    assert column(nyquist, "fft_max")[0] == pytest.approx(1.0, rel=1e-12)


def test_frequency_boundary_is_strict() -> None:
    """A bin exactly at 1 Hz is not 'above 1 Hz'."""
    n = 50
    x = np.cos(2 * np.pi * 1.0 * np.arange(n) / FS)[None, :]
    assert column(x, "fft_max")[0] == pytest.approx(1.0, rel=1e-12)
    assert column(x, "fft_max_above_1hz")[0] == pytest.approx(0.0, abs=1e-12)


def test_constant_window_gives_zeros_not_nan() -> None:
    x = np.zeros((2, 50))
    x[1] = 4.0
    out = ft.signal_features(x, FS, TAUS)
    assert np.isfinite(out).all()
    get = dict(zip(ft.base_names(TAUS), out[1], strict=True))
    assert get["skew"] == get["kurtosis"] == get["ptp_ratio"] == get["trev_tau1"] == 0.0
    assert get["crest"] == 1.0 and get["cumsum_range"] == pytest.approx(196.0)


def test_extract_stacks_signals(windows: np.ndarray) -> None:
    names, matrix = ft.extract({"a": windows, "b": 2 * windows}, FS, TAUS)
    per = len(ft.base_names(TAUS))
    assert matrix.shape == (windows.shape[0], 2 * per)
    assert names[per] == "b.mean"
    np.testing.assert_allclose(matrix[:, per], 2 * matrix[:, 0], rtol=RTOL)
    with pytest.raises(ValueError, match="different numbers"):
        ft.extract({"a": windows, "b": windows[:3]}, FS, TAUS)


def test_extract_is_each_signal_s_features(windows: np.ndarray) -> None:
    """The stacked matrix holds each signal's own features, bit for bit."""
    _, matrix = ft.extract({"a": windows, "b": windows[::-1]}, FS, TAUS)
    whole = np.hstack([ft.signal_features(w, FS, TAUS) for w in (windows, windows[::-1])])
    np.testing.assert_array_equal(matrix, whole)


def test_single_window_equals_batch_row(windows: np.ndarray) -> None:
    """Online (one window) and offline (batch) give the same numbers."""
    batch = ft.signal_features(windows, FS, TAUS)
    np.testing.assert_array_equal(ft.signal_features(windows[7:8], FS, TAUS)[0], batch[7])


def test_subset_equals_full_columns(windows: np.ndarray) -> None:
    """Computing only some features (the online monitor) gives the same numbers, in order."""
    names = ["fft_median", "crest", "trev_tau10", "var", "min"]
    full = ft.signal_features(windows, FS, TAUS)
    cols = [ft.base_names(TAUS).index(name) for name in names]
    np.testing.assert_array_equal(ft.signal_features(windows, FS, TAUS, names=names),
                                  full[:, cols])
    with pytest.raises(ValueError, match="unknown features"):
        ft.signal_features(windows, FS, TAUS, names=["mean", "trev_tau7"])


def test_bad_inputs() -> None:
    with pytest.raises(ValueError, match="2-D"):
        ft.signal_features(np.zeros(50), FS)
    with pytest.raises(ValueError, match="too short"):
        ft.signal_features(np.zeros((1, 10)), FS, taus=(10,))
    with pytest.raises(ValueError, match="no FFT bin"):
        ft.signal_features(np.zeros((1, 50)), 2.0)


def test_the_default_base_features_are_the_papers() -> None:
    """The paper's 20 base features per signal; time reversal at lags 1, 2, 3 and 10 samples."""
    names = ft.base_names(ft.DEFAULT_TAUS, ft.DEFAULT_F_HIGH)
    assert len(names) == 20 and len(set(names)) == 20
    assert [n for n in names if n.startswith("trev_")] == [
        "trev_tau1", "trev_tau2", "trev_tau3", "trev_tau10"]

