"""Training report files: ordered feature table, convergence figure, hold-out confusion matrix."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("imblearn")

from sklearn.metrics import confusion_matrix  # noqa: E402
from synthetic import synthetic_windows  # noqa: E402

from kiteguard.analysis.prediction import predictor as pr  # noqa: E402
from kiteguard.analysis.prediction import train as tr  # noqa: E402
from kiteguard.analysis.prediction import train_report as rp  # noqa: E402
from kiteguard.analysis.prediction.selection import Selection, Step  # noqa: E402
from kiteguard.fmus.monitor.features import extract  # noqa: E402

FS = 10.0
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory
            ) -> tuple[tr.TrainResult, dict[str, np.ndarray], np.ndarray]:
    windows, labels = synthetic_windows(40, 600, seed=4, ramp=12.0)
    result = tr.train(windows, labels, FS, tmp_path_factory.mktemp("model"), n_splits=3,
                      max_features=3, n_components=100, seed=2)
    return result, windows, labels


def test_report_files_exist(trained: tuple[tr.TrainResult, dict, np.ndarray]) -> None:
    result, _, _ = trained
    names = {rp.FEATURES_CSV, rp.FEATURES_MD, rp.SELECTION_PNG, rp.CONFUSION_PNG}
    assert {p.name for p in result.report.values()} == names
    for path in result.report.values():
        assert path.parent == result.path.parent and path.stat().st_size > 0
    for key in ("selection_png", "confusion_png"):
        assert result.report[key].read_bytes()[:8] == PNG


def test_table_rows_are_the_selection_history(
        trained: tuple[tr.TrainResult, dict, np.ndarray]) -> None:
    result, _, _ = trained
    history = result.selection.history
    with open(result.report["features_csv"], newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["feature"] for r in rows] == [s.feature for s in history]
    assert [float(r["mcc"]) for r in rows] == [s.mcc for s in history]
    assert [int(r["rank"]) for r in rows] == list(range(1, len(history) + 1))
    assert rows[0]["relative_gain"] == ""
    md = result.report["features_md"].read_text().splitlines()
    table = [line for line in md[2:] if line.startswith("|")]
    assert [line.split("|")[2].strip(" `") for line in table] == [s.feature for s in history]


def test_confusion_matrix_is_the_models_on_the_holdout(
        trained: tuple[tr.TrainResult, dict, np.ndarray]) -> None:
    result, windows, labels = trained
    held = result.holdout
    assert result.confusion.sum() == len(held)
    assert 0 < np.sum(labels[held] == -1) < 40  # stratified: some, not all upset windows
    _, X = extract(windows, FS)
    X_held = X[np.ix_(held, result.selection.indices)]
    expected = confusion_matrix(labels[held], result.pipeline[-1].predict(X_held), labels=[-1, 1])
    np.testing.assert_array_equal(result.confusion, expected)
    numpy_model = np.where(result.model.decision(X_held) > 0, 1, -1)
    np.testing.assert_array_equal(confusion_matrix(labels[held], numpy_model, labels=[-1, 1]),
                                  expected)
    holdout = json.loads(result.path.read_text())["training"]["holdout"]
    assert holdout["confusion"] == expected.tolist() and holdout["labels"] == [-1, 1]
    assert holdout["n_windows"] == {"upset": int(np.sum(labels[held] == -1)),
                                    "nominal": int(np.sum(labels[held] == 1))}


def test_holdout_is_used_for_neither_selection_nor_fit(
        trained: tuple[tr.TrainResult, dict, np.ndarray], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    _, windows, labels = trained
    seen: list[np.ndarray] = []

    def recording_select(X: np.ndarray, *args: object, **kwargs: object) -> Selection:
        seen.append(X.copy())
        return select(X, *args, **kwargs)

    select = pr.forward_select
    monkeypatch.setattr(pr, "forward_select", recording_select)
    result = tr.train(windows, labels, FS, tmp_path, n_splits=3, max_features=1,
                      n_components=50, seed=2)
    _, X = extract(windows, FS)
    held = {row.tobytes() for row in X[result.holdout]}
    assert held.isdisjoint(row.tobytes() for row in seen[0])
    assert len(seen[0]) + len(held) == len(labels)
    n_synthetic = result.model.header["training"]["n_synthetic"]
    scale = result.pipeline[-1].estimator_.pipeline_.named_steps["scale"]
    assert scale.n_samples_seen_ == len(seen[0]) + n_synthetic


def test_markdown_names_the_rejected_candidate(tmp_path: Path) -> None:
    selection = Selection([Step("F_t.crest", 9, 0.5), Step("e_p.trev_tau10", 3, 0.75)],
                          rejected=Step("alpha.min", 1, 0.75001))
    rows = rp.feature_table(selection)
    assert rows[1]["relative_gain"] == pytest.approx(0.5)
    _, md = rp.write_feature_table(selection, tmp_path)
    text = md.read_text()
    assert "| 2 | `e_p.trev_tau10` | 0.7500 | 5.00e-01 |" in text
    assert "Stopped before `alpha.min`" in text and "1.33e-05" in text
    path = rp.plot_convergence(selection, tmp_path / "c.png")
    assert path.read_bytes()[:8] == PNG
