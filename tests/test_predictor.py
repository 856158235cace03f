"""The predictor as one scikit-learn estimator: standard CV tools run on all of it."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

pytest.importorskip("imblearn")

from sklearn.base import clone  # noqa: E402
from sklearn.metrics import matthews_corrcoef  # noqa: E402
from sklearn.model_selection import StratifiedGroupKFold, cross_val_score  # noqa: E402
from synthetic import synthetic_windows  # noqa: E402

from kiteguard.analysis.prediction import predictor as pr  # noqa: E402
from kiteguard.analysis.prediction.surrogate import best_threshold  # noqa: E402
from kiteguard.fmus.monitor.features import extract  # noqa: E402

FS = 10.0


@pytest.fixture(scope="module")
def data() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    windows, y = synthetic_windows(45, 360, seed=11, ramp=12.0)
    runs = np.random.default_rng(12).integers(0, 30, size=len(y))  # every run: both classes
    return pr.stack_windows(windows, list(windows)), y, runs


def small(**kwargs: Any) -> Any:
    return pr.make_predictor(["F_t", "a_z_tau"], FS, n_splits=3, max_features=2,
                             n_components=60, seed=1, **kwargs)


def test_cross_val_score_runs_the_whole_predictor_per_fold(
        data: tuple[np.ndarray, np.ndarray, np.ndarray], monkeypatch: pytest.MonkeyPatch) -> None:
    W, y, runs = data
    seen: list[np.ndarray] = []
    real = pr.forward_select

    def recording(X: np.ndarray, y: np.ndarray, names: list[str], **kwargs: Any) -> Any:
        seen.append(kwargs["groups"])
        return real(X, y, names, **kwargs)

    monkeypatch.setattr(pr, "forward_select", recording)
    cv = StratifiedGroupKFold(3, shuffle=True, random_state=0)
    scores = cross_val_score(small(), W, y, groups=runs, cv=cv, scoring="matthews_corrcoef",
                             params={"select__groups": runs})
    assert scores.mean() > 0.8
    splits = list(cv.split(W, y, runs))
    for (train, test), groups in zip(splits, seen, strict=True):  # selection inside each fold
        np.testing.assert_array_equal(groups, runs[train])
        assert not set(groups) & set(runs[test])
    by_hand = [matthews_corrcoef(y[test], clone(small()).fit(
        W[train], y[train], select__groups=runs[train]).predict(W[test]))
        for train, test in splits]
    np.testing.assert_array_equal(scores, by_hand)


def test_steps_keep_the_selection_order_and_the_cut(
        data: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    W, y, runs = data
    model = small().fit(W, y, select__groups=runs)
    select, cut = model.named_steps["select"], model.named_steps["svm"]
    names = list(select.get_feature_names_out())
    assert names == select.selection_.names and names[0].startswith("F_t.")
    _, X = extract({"F_t": W[:, 0], "a_z_tau": W[:, 1]}, FS)
    np.testing.assert_array_equal(model[:-1].transform(W), X[:, select.selection_.indices])
    assert select.get_support().sum() == len(names)
    decision = model.decision_function(W)
    np.testing.assert_array_equal(model.predict(W), np.where(decision > 0, 1, -1))
    assert cut.offset_ != 0.0  # SMOTE's balanced classes put the SVM's own cut elsewhere
    assert best_threshold(decision, y == 1) == pytest.approx(0.0, abs=1e-12)
    assert model.get_params()["svm__estimator__n_components"] == 60  # a plain sklearn object
    with pytest.raises(ValueError, match="2 signals"):
        model.predict(W[:, :1])
