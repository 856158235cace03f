"""The selection's surrogate against scikit-learn: ridge direction, MCC threshold, fold score."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("imblearn")

from imblearn.pipeline import Pipeline  # noqa: E402
from sklearn.linear_model import RidgeClassifier  # noqa: E402
from sklearn.metrics import matthews_corrcoef  # noqa: E402
from sklearn.preprocessing import FunctionTransformer, StandardScaler  # noqa: E402

from kiteguard.analysis.prediction import selection as sel  # noqa: E402
from kiteguard.analysis.prediction import surrogate as sur  # noqa: E402


def data(n: int = 900, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Six features of very different scales, 8 % rare class depending on columns 0 and 2."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 6)) * [1.0, 5.0, 1e3, 1.0, 0.01, 100.0]
    X[:, 3] += 0.5 * X[:, 0]
    y = np.where(X[:, 0] + X[:, 2] / 1e3 > 2.0, -1, 1)
    return X, y


def test_weights_give_ridge_classifier_decisions_after_full_space_smote() -> None:
    X, y = data()
    cols = [2, 0, 3]
    train, test = sel.cv_splits(y, 5, seed=3)[1]
    fold = sur.balance_fold(X, y, train, test, sel.MahalanobisSMOTE(random_state=4, ridge=1e-9))
    reference = Pipeline([
        ("prescale", StandardScaler()),
        ("smote", sel.MahalanobisSMOTE(random_state=4, ridge=1e-9)),
        ("columns", FunctionTransformer(np.take, kw_args={"indices": cols, "axis": 1})),
        ("scale", StandardScaler()),
        ("clf", RidgeClassifier(alpha=0.5)),
    ]).fit(X[train], y[train])
    v, c = fold.weights(cols, 0.5)
    np.testing.assert_allclose(X[test][:, cols] @ v + c, reference.decision_function(X[test]),
                               rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("rare", [0.03, 0.3, 0.97])  # share of is_high: minority high or low
@pytest.mark.parametrize("tail", [1, 3, 16])  # 1: the bound fails, the full sort decides
def test_best_threshold_is_the_brute_force_mcc_optimum(seed: int, rare: float, tail: int) -> None:
    rng = np.random.default_rng(seed)
    scores = np.round(rng.normal(size=400), 1)  # many ties
    high = rng.random(400) < rare * 2 / (1 + np.exp(-(2 * rng.random() - 1) * 4 * scores))
    t = sur.best_threshold(scores, high, tail=tail)
    cuts = np.r_[-np.inf, np.unique(scores)]
    brute = [matthews_corrcoef(high, scores > c) for c in cuts]
    assert matthews_corrcoef(high, scores > t) == pytest.approx(max(brute), abs=1e-12)
    assert not np.any(scores == t)


def test_mcc_from_counts_equals_scikit_learn() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        truth, guess = rng.random(200) < rng.random(), rng.random(200) < rng.random()
        tp, fn = np.sum(truth & guess), np.sum(truth & ~guess)
        fp, tn = np.sum(~truth & guess), np.sum(~truth & ~guess)
        assert float(sur.mcc(tp, fn, fp, tn)) == pytest.approx(matthews_corrcoef(truth, guess),
                                                               abs=1e-12)


def test_mcc_of_counts_whose_product_overflows_int64() -> None:
    tp, fn, fp, tn = (np.int64(c) for c in (58_000, 2_000, 3_000, 57_000))
    expected = (58e3 * 57e3 - 3e3 * 2e3) / np.sqrt(61e3 * 60e3 * 60e3 * 59e3)
    assert float(sur.mcc(tp, fn, fp, tn)) == pytest.approx(expected, rel=1e-12)


def test_best_threshold_ends_and_degenerate_labels() -> None:
    scores = np.array([0.0, 1.0, 2.0, 3.0])
    assert sur.best_threshold(scores, np.array([False, False, True, True])) == 1.5
    assert sur.best_threshold(scores, np.ones(4, bool)) == -np.inf  # MCC 0 everywhere


def test_candidate_score_is_the_mean_test_mcc_of_the_rule() -> None:
    X, y = data(seed=1)
    folds = [sur.balance_fold(X, y, tr, te, sel.MahalanobisSMOTE(random_state=0, ridge=1e-9))
             for tr, te in sel.cv_splits(y, 4, seed=0)]
    expected = []
    for f in folds:
        v, c = f.weights([0, 2], 1.0)
        score = X[:, [0, 2]] @ v + c
        t = sur.best_threshold(score[f.train], y[f.train] == 1)
        expected.append(matthews_corrcoef(y[f.test], np.where(score[f.test] > t, 1, -1)))
    got = sur.cv_candidate_mcc(folds, X, y, X[:, [0]], [0], 2, 1.0)
    assert got == pytest.approx(np.mean(expected), rel=1e-12)
    assert got > 0.9  # the rule is linear in columns 0 and 2


def test_balance_fold_needs_two_classes() -> None:
    X, _ = data(n=50)
    with pytest.raises(ValueError, match="two classes"):
        sur.balance_fold(X, np.ones(50, int), np.arange(40), np.arange(40, 50),
                         sel.MahalanobisSMOTE())
