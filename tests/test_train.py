"""Training the SVM upset predictor, its numpy evaluation and the online monitor."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("imblearn")

from sklearn.metrics import matthews_corrcoef  # noqa: E402
from synthetic import synthetic_windows  # noqa: E402

from kiteguard.analysis.awe import TETHER_RUPTURE  # noqa: E402
from kiteguard.analysis.prediction import segmentation as sg  # noqa: E402
from kiteguard.analysis.prediction import train as tr  # noqa: E402
from kiteguard.analysis.prediction.predictor import NystroemSVM, model_of, stack_windows  # noqa: E402
from kiteguard.analysis.prediction.surrogate import best_threshold  # noqa: E402
from kiteguard.fmus.monitor import features as ft  # noqa: E402
from kiteguard.fmus.monitor import svm  # noqa: E402
from kiteguard.fmus.monitor.features import (  # noqa: E402
    DEFAULT_F_HIGH,
    DEFAULT_TAUS,
    extract,
)
from kiteguard.fmus.monitor.model import Monitor  # noqa: E402
from kiteguard.orchestrator.upset import Upset  # noqa: E402

FS = 10.0
N = 50  # 5 s windows at 10 Hz


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tr.TrainResult:
    windows, labels = synthetic_windows(40, 800, seed=1)
    return tr.train(windows, labels, FS, tmp_path_factory.mktemp("model"), n_splits=5,
                    max_features=3, n_components=200, seed=7)


def test_trained_model_separates_held_out_windows(trained: tr.TrainResult) -> None:
    windows, labels = synthetic_windows(200, 4000, seed=2)
    assert matthews_corrcoef(labels, trained.pipeline.predict(stack_windows(windows, list(windows)))
                             ) >= 0.95
    _, X = extract(windows, FS)
    X = X[:, trained.selection.indices]
    decision = trained.model.decision(X)
    assert matthews_corrcoef(labels, np.where(decision > 0, 1, -1)) >= 0.95


def test_numpy_decision_equals_scikit_learn(trained: tr.TrainResult) -> None:
    """The model file's decision is the predictor's, bit for bit, and scikit-learn's function.

    Folding the normalisation into the weights sums in another order than scikit-learn's
    (k @ N^T) @ coef: they agree to the rounding of that product, eps x sum_k |coef_k|
    sum_j |N_kj| k_j (~1e-9 here: the Nystroem basis is ill-conditioned), not bit for bit.
    """
    windows, _ = synthetic_windows(50, 500, seed=3)
    _, X = extract(windows, FS)
    X = X[:, trained.selection.indices]
    model = trained.model
    np.testing.assert_array_equal(trained.pipeline.decision_function(
        stack_windows(windows, list(windows))), model.decision(X))
    assert model.decision(X[5]) == model.decision(X)[5]
    cut = trained.pipeline.named_steps["svm"]
    expected = cut.estimator_.pipeline_.decision_function(X) - cut.offset_  # sklearn's arithmetic
    z = (X - model.mean) / model.scale
    k = np.exp(-model.gamma * ((z[:, None, :] - model.components[None]) ** 2).sum(axis=2))
    rounding = np.finfo(float).eps * (k @ np.abs(model.normalization).T) @ np.abs(model.coef)
    assert np.all(np.abs(model.decision(X) - expected) <= rounding)
    assert np.abs(model.decision(X) - expected).max() > 0  # another order of summation


def test_final_cut_is_the_best_mcc_cut_on_the_training_rows(trained: tr.TrainResult) -> None:
    windows, labels = synthetic_windows(40, 800, seed=1)  # the fixture's windows
    _, X = extract(windows, FS)
    fit = np.setdiff1d(np.arange(len(labels)), trained.holdout)
    decision = trained.model.decision(X[np.ix_(fit, trained.selection.indices)])
    cuts = np.unique(decision)
    cuts = np.r_[cuts[0] - 1, 0.5 * (cuts[1:] + cuts[:-1]), cuts[-1] + 1]
    mccs = [matthews_corrcoef(labels[fit], np.where(decision > c, 1, -1)) for c in cuts]
    assert matthews_corrcoef(labels[fit], np.where(decision > 0, 1, -1)) == max(mccs)
    offset = json.loads(trained.path.read_text())["training"]["final"]["decision_offset"]
    assert offset != 0.0  # SMOTE's balanced classes put the SVM's own cut elsewhere
    assert best_threshold(decision + offset, labels[fit] == 1) == pytest.approx(offset)


def test_model_file_header(trained: tr.TrainResult) -> None:
    header = json.loads(trained.path.read_text())
    assert header["format"] == svm.FORMAT and header["format_version"] == svm.FORMAT_VERSION
    assert header["signals"] == ["F_t", "a_z_tau"] and header["window_len"] == N
    assert header["sample_rate"] == FS and header["window"] == pytest.approx(5.0)
    assert header["features"] == trained.selection.names
    training = header["training"]
    assert training["n_windows"] == {"upset": 40, "nominal": 800}
    assert training["n_synthetic"] > 0
    mccs = [s["mcc"] for s in training["selection"]["history"]]
    assert mccs == [s.mcc for s in trained.selection.history]
    assert training["selection"]["cv"] == "real"
    assert trained.selection.names[0].startswith("F_t.")


def test_load_model_rejects_other_arrays(trained: tr.TrainResult, tmp_path: Path) -> None:
    model = tr.load_model(trained.path)
    path = svm.save_model(model, tmp_path / "model.json")
    np.testing.assert_array_equal(svm.load_model(tmp_path).coef, model.coef)
    with np.load(path.with_suffix(".npz")) as data:
        arrays = dict(data)
    arrays["coef"] = arrays["coef"] + 1.0
    np.savez(path.with_suffix(".npz"), **arrays)
    with pytest.raises(ValueError, match="checksum"):
        svm.load_model(path)


def test_a_shared_model_is_read_again_once_its_files_change(trained: tr.TrainResult,
                                                           tmp_path: Path) -> None:
    path = svm.save_model(tr.load_model(trained.path), tmp_path / "model.json")
    first = svm.shared_model(tmp_path)
    assert svm.shared_model(path) is first  # one read per process
    with np.load(path.with_suffix(".npz")) as data:
        arrays = dict(data)
    arrays["coef"] = arrays["coef"] + 1.0
    np.savez(path.with_suffix(".npz"), **arrays)  # arrays changed, header not: refused
    with pytest.raises(ValueError, match="checksum"):
        svm.shared_model(path)
    changed = svm.save_model(svm.load_model(trained.path), tmp_path / "model.json")
    again = svm.shared_model(changed)
    assert again is not first
    np.testing.assert_array_equal(again.coef, first.coef)
    (tmp_path / "other.json").write_text('{"format": "something else"}')
    with pytest.raises(ValueError, match="not a kiteguard-svm model file"):
        svm.shared_model(tmp_path / "other.json")


def synthetic_run(seed: int, upset_at: float | None, duration: float = 10.0
                  ) -> dict[str, np.ndarray]:
    """A 10 Hz run with noisy signals; with an upset, F_t ramps to 2.5 kN over 1.5 s."""
    rng = np.random.default_rng(seed)
    n = round(duration * FS) + 1
    t = np.arange(n) / FS
    force = 1500.0 + 20.0 * rng.normal(size=n)
    if upset_at is not None:
        force += np.clip((t - upset_at + 1.5) / 1.5, 0, None) * 1000.0
    return {
        "time": t,
        "wind.wind_O_x": 7.0 + rng.normal(size=n), "wind.wind_O_y": 2.0 + rng.normal(size=n),
        "wind.wind_O_z": 0.3 * rng.normal(size=n), "wind.wind_direction": 0.2 + 0.01 * t,
        "aircraft.a_z_tau": rng.normal(size=n), "tether_winch.force_kite": force,
        "aircraft.alpha": 0.1 + 0.01 * rng.normal(size=n),
        "controller.path_error": rng.normal(size=n),
    }


def write_csv(cols: dict[str, np.ndarray], path: Path) -> Path:
    """Write columns as a result CSV (full float precision)."""
    np.savetxt(path, np.column_stack(list(cols.values())), delimiter=",", fmt="%.17g",
               header=",".join(cols), comments="")
    return path


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> tuple[tr.TrainResult, Path]:
    runs = tmp_path_factory.mktemp("runs")
    (runs / "upset").mkdir()
    for i in range(12):
        write_csv(synthetic_run(100 + i, 8.0), runs / "upset" / f"run{i:02d}.csv")
        write_csv(synthetic_run(200 + i, None), runs / f"nominal{i:02d}.csv")
    seg = sg.Segmentation(window_shift=1.0)
    result = tr.train_study([runs], tmp_path_factory.mktemp("model"), seg, n_splits=3,
                            max_features=4, n_components=100, seed=3)
    return result, runs


def test_train_study_counts(study: tuple[tr.TrainResult, Path]) -> None:
    result, _ = study
    training = result.model.header["training"]
    assert training["n_csv"] == 24 and training["n_runs"] == 24
    # upset runs: F_t passes 2 kN at 7.3 s, windows end at 7.1, 6.1, 5.1 s; nominal: 10 .. 5 s
    assert training["n_windows"] == {"upset": 12, "nominal": 12 * 2 + 12 * 6}
    assert result.model.signals == [s.name for s in sg.DEFAULT_SIGNALS]


def run_monitor(model_path: Path, cols: dict[str, np.ndarray], h: float) -> dict[int, float]:
    """Feed a run sample by sample (communication step h) and return the score per sample.

    Off-grid steps see garbage inputs, which the monitor must ignore.
    """
    inputs = {"wind_O_x": "wind.wind_O_x", "wind_O_y": "wind.wind_O_y",
              "wind_O_z": "wind.wind_O_z", "wind_direction": "wind.wind_direction",
              "a_z_tau": "aircraft.a_z_tau", "tether_force_kite": "tether_winch.force_kite",
              "alpha": "aircraft.alpha", "path_error": "controller.path_error"}
    monitor = Monitor()
    monitor.model_path = str(model_path)

    def set_inputs(k: int | None) -> None:
        for name, column in inputs.items():
            setattr(monitor, name, 1e6 if k is None else cols[column][k])

    set_inputs(0)
    monitor.initialize()
    scores = {0: monitor.upset_score}
    per_sample = round(1.0 / (h * FS))
    for j in range(1, (len(cols["time"]) - 1) * per_sample + 1):
        k = j // per_sample if j % per_sample == 0 else None
        set_inputs(k)
        monitor.step((j - 1) * h, h)
        if k is not None:
            scores[k] = monitor.upset_score
            assert monitor.upset_flag == (monitor.upset_score > 0)
    return scores


@pytest.mark.parametrize("name", ["upset/run03.csv", "nominal05.csv"])
@pytest.mark.parametrize("h", [0.1, 0.05])
def test_online_equals_offline(study: tuple[tr.TrainResult, Path], name: str, h: float) -> None:
    result, runs = study
    cols = sg.read_csv(runs / name)
    online = run_monitor(result.path, cols, h)
    assert all(online[k] == 0.0 for k in range(N - 1))  # no full window yet

    segments = sg.segment_runs([cols], sg.Segmentation(window_shift=0.1))
    ends = np.rint(segments.end_time * FS).astype(int)
    assert len(ends) > 20
    offline = -result.pipeline.decision_function(stack_windows(segments.windows,
                                                               result.model.signals))
    np.testing.assert_array_equal([online[k] for k in ends], offline)  # the same kernels


EVERY_KIND = ("F_t.fft_median", "v_w_y.mean", "alpha.fft_max_above_1hz", "F_t.crest",
              "a_z_tau.mad", "e_p.trev_tau10", "v_w_x.median", "v_w_z.cumsum_range",
              "F_t.max_slope", "alpha.kurtosis")
"""Features of every signal and every kind of intermediate (spectrum, sort, lags, W frame)."""


@pytest.mark.parametrize("spectrum", ["table", "numpy"])
def test_online_equals_offline_for_every_kind_of_feature(
        study: tuple[tr.TrainResult, Path], tmp_path: Path, spectrum: str,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A model on wind, spectrum, sorted and lagged features scores online bit for bit,
    with the kernel's table DFT and with numpy's rfft (the one of windows > DFT_MAX)."""
    if spectrum == "numpy":
        monkeypatch.setattr(ft, "DFT_MAX", 0)
    _, runs = study
    signals = [s.name for s in sg.DEFAULT_SIGNALS]
    segments = sg.segment_runs(tr.result_csvs([runs]), sg.Segmentation(window_shift=1.0))
    names, X = extract(segments.windows, segments.sample_rate)
    X = X[:, [names.index(f) for f in EVERY_KIND]]
    svm_ = NystroemSVM(n_components=80, random_state=0).fit(X, segments.labels)
    model = model_of(svm_, signals, FS, N, DEFAULT_TAUS, DEFAULT_F_HIGH, EVERY_KIND)
    path = svm.save_model(model, tmp_path / "model.json")
    cols = sg.read_csv(runs / "upset" / "run05.csv")
    online = run_monitor(path, cols, 0.1)
    one = sg.segment_runs([cols], sg.Segmentation(window_shift=0.1))
    _, X_run = extract(one.windows, one.sample_rate)
    offline = -svm_.decision_function(X_run[:, [names.index(f) for f in EVERY_KIND]])
    ends = np.rint(one.end_time * FS).astype(int)
    np.testing.assert_array_equal([online[k] for k in ends], offline)
    assert np.ptp(offline) > 0.1  # the scores move: a real comparison


def test_monitor_rejects_a_step_that_skips_samples(study: tuple[tr.TrainResult, Path]) -> None:
    result, _ = study
    monitor = Monitor()
    monitor.model_path = str(result.path)
    monitor.initialize()
    monitor.step(0.0, 0.1)
    with pytest.raises(ValueError, match="skips the sample"):
        monitor.step(0.1, 0.15)


def test_threshold_predictor_is_the_default() -> None:
    monitor = Monitor()
    monitor.tether_force_kite, monitor.flight_mode = 1800.0, 1  # in traction
    monitor.initialize()
    assert monitor.upset_score == pytest.approx(1800.0 / 1760.0 - 1.0) and monitor.upset_flag


def test_final_fit_memory_is_checked_before_any_work(tmp_path: Path) -> None:
    windows, labels = synthetic_windows(40, 800, seed=1)
    n_balanced = 2 * 640  # 4/5 of the nominal windows, and as many SMOTE upsets
    need = tr.BYTES_PER_VALUE * n_balanced * 200
    with pytest.raises(MemoryError, match=r"at most 199 here"):
        tr.train(windows, labels, FS, tmp_path, n_components=200, memory_limit=need - 1)
    assert not any(tmp_path.iterdir())


def test_cli_names_the_components_option_when_memory_is_short(
        study: tuple[tr.TrainResult, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    from kiteguard.analysis.cli import main

    monkeypatch.setattr(tr, "available_memory", lambda: 1e4)
    _, runs = study
    assert main(["train", str(runs), "--out", str(tmp_path / "m"), "--components", "50"]) == 2
    assert "--components, at most" in capsys.readouterr().err


def test_cli_labels_by_the_study_s_own_upset_and_takes_the_window_shift(
        study: tuple[tr.TrainResult, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A study at 2.4 kN trains on 2.4 kN labels: the limit flows from its summary.json."""
    import shutil

    from kiteguard.analysis.cli import main

    _, runs = study
    runs_at = tmp_path / "study"
    shutil.copytree(runs, runs_at)
    (runs_at / "summary.json").write_text(json.dumps(
        {"threshold": 2400.0, "problem": {"signal": "tether_winch.force_kite"}}))
    seen = []

    def segment_and_keep(*args: Any) -> sg.Segments:
        seen.append(args[1])
        segments = sg.segment_runs(*args)
        seen.append(segments)
        return segments

    monkeypatch.setattr(tr, "segment_runs", segment_and_keep)
    monkeypatch.setattr(tr, "available_memory", lambda: 1e4)  # stop after the segmentation
    assert main(["train", str(runs_at), "--out", str(tmp_path / "m"), "--window-shift", "2.0",
                 "--components", "50"]) == 2
    seg, segments = seen
    assert (seg.upset, seg.window_shift) == (replace(TETHER_RUPTURE, limit=2400.0), 2.0)
    assert "upset where tether_winch.force_kite above 2400" in capsys.readouterr().out
    # F_t ramps by 1000 N in 1.5 s from 1500 N at 6.5 s (+-20 N noise): above 2.4 kN from
    # about 7.85 s (2 kN: 7.25 s), so the upset windows end 0.2 s before, at 7.6-7.7 s
    upset_ends = segments.end_time[segments.labels == -1]
    assert len(upset_ends) == 12 and np.all((upset_ends > 7.55) & (upset_ends < 7.75))
    seen.clear()
    assert main(["train", str(runs_at), "--out", str(tmp_path / "m"), "--upset-limit", "2000",
                 "--components", "50"]) == 2
    assert seen[0].upset.limit == 2000.0 and seen[0].window_shift == 0.2


def test_study_upset_reads_subset_and_campaign_studies(tmp_path: Path) -> None:
    assert sg.study_upset(tmp_path) is None
    (tmp_path / "campaign.json").write_text(json.dumps({"signal": "a.b", "threshold": 3.0}))
    assert sg.study_upset(tmp_path) == Upset("a.b", 3.0)  # made before 'upset' was recorded
    (tmp_path / "campaign.json").write_text(json.dumps({
        "signal": "a.b", "upset": {"signal": "a.b", "below": 1.0, "for": 2.0},
        "threshold": -0.5}))  # rated at a --threshold of its own: the limit follows it
    assert sg.study_upset(tmp_path) == Upset("a.b", 0.5, below=True, hold=2.0)
    (tmp_path / "summary.json").write_text(json.dumps({"threshold": 2000.0, "problem": {}}))
    with pytest.raises(ValueError, match="names no upset signal"):
        sg.study_upset(tmp_path)


@pytest.mark.slow
def test_the_train_command_prints_what_training_returned(
        study: tuple[tr.TrainResult, Path], tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    from kiteguard.analysis.cli import main

    _, runs = study
    out = tmp_path / "model"
    capsys.readouterr()
    assert main(["train", str(runs), "--out", str(out), "--window-shift", "1.0",
                 "--components", "100", "--jobs", "1", "--selection-cv", "balanced"]) == 0
    printed = capsys.readouterr().out.splitlines()
    model = tr.load_model(out / tr.MODEL_FILE)
    features = [line.split()[1] for line in printed if " CV MCC " in line]
    assert printed[1] == "windows: 12 upset, 96 nominal from 24 runs"
    assert features and features == model.features
    assert model.header["training"]["selection"]["cv"] == "balanced"
    assert f"model: {out / tr.MODEL_FILE}" in printed
