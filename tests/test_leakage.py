"""No leakage between the windows of one run: the selection folds and the hold-out keep runs
whole, as observed on the folds the real code balances and scores."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("imblearn")

from synthetic import synthetic_windows  # noqa: E402

from kiteguard.analysis.prediction import selection as sel  # noqa: E402
from kiteguard.analysis.prediction import train as tr  # noqa: E402


def _runs(labels: np.ndarray, n_runs: int, seed: int) -> np.ndarray:
    """A run id per window, every run holding windows of both classes (as a segmented run)."""
    return np.random.default_rng(seed).integers(0, n_runs, size=len(labels))


@pytest.fixture()
def seen_folds(monkeypatch: pytest.MonkeyPatch) -> list[tuple[np.ndarray, np.ndarray]]:
    """The (train, test) rows of every fold the selection balances, recorded on the way."""
    folds: list[tuple[np.ndarray, np.ndarray]] = []
    real = sel.balance_fold

    def recording(X, y, train, test, sampler):  # noqa: ANN001, ANN202 (same as the real one)
        folds.append((np.asarray(train), np.asarray(test)))
        return real(X, y, train, test, sampler)

    monkeypatch.setattr(sel, "balance_fold", recording)
    return folds


def _assert_runs_whole(folds: list[tuple[np.ndarray, np.ndarray]], groups: np.ndarray,
                       n_splits: int) -> None:
    assert len(folds) == n_splits
    for train, test in folds:
        assert not set(groups[train]) & set(groups[test])
        assert len(train) + len(test) == len(groups)
    assert sorted(np.concatenate([test for _, test in folds])) == list(range(len(groups)))


def test_selection_folds_keep_runs_whole(seen_folds: list) -> None:
    rng = np.random.default_rng(4)
    y = np.r_[-np.ones(60, int), np.ones(240, int)]
    X = rng.normal(size=(300, 3)) + np.outer(y == -1, [2.0, 0.0, 0.0])
    groups = _runs(y, 30, seed=5)
    result = sel.forward_select(X, y, ["a", "b", "c"], n_splits=5, max_features=1, seed=1,
                                groups=groups)
    assert result.names == ["a"]  # the selection really ran on these folds
    _assert_runs_whole(seen_folds, groups, 5)


def test_train_holds_out_whole_runs_and_selects_on_whole_runs(seen_folds: list,
                                                              tmp_path: Path) -> None:
    windows, labels = synthetic_windows(60, 300, seed=8)
    groups = _runs(labels, 24, seed=9)
    result = tr.train(windows, labels, 10.0, tmp_path, groups=groups, n_splits=4,
                      max_features=1, n_components=50, seed=2)
    fit_rows = np.setdiff1d(np.arange(len(labels)), result.holdout)
    assert 0 < len(result.holdout) < len(labels)
    assert not set(groups[result.holdout]) & set(groups[fit_rows])
    _assert_runs_whole(seen_folds, groups[fit_rows], 4)  # selection sees the fit rows only
