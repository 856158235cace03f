"""Mahalanobis SMOTE and greedy forward selection on synthetic problems with known answers."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("imblearn")

from imblearn.over_sampling import SMOTE  # noqa: E402
from imblearn.pipeline import Pipeline  # noqa: E402
from sklearn.neighbors import NearestNeighbors  # noqa: E402
from sklearn.preprocessing import StandardScaler  # noqa: E402
from sklearn.svm import LinearSVC  # noqa: E402

from kiteguard.analysis.prediction import selection as sel  # noqa: E402


def correlated(n: int, seed: int) -> np.ndarray:
    """Correlated 3-D Gaussian sample with very different scales."""
    rng = np.random.default_rng(seed)
    mix = np.array([[1.0, 0.0, 0.0], [0.9, 0.3, 0.0], [-0.5, 0.2, 0.1]]) * [1.0, 1e3, 1e-2]
    return rng.normal(size=(n, 3)) @ mix.T


def test_whitened_neighbours_are_mahalanobis_neighbours() -> None:
    x = correlated(40, seed=3)
    chol = sel.whitening(x)
    z = np.linalg.solve(chol, x.T).T
    euclid = NearestNeighbors(n_neighbors=6).fit(z).kneighbors(z, return_distance=False)
    vi = np.linalg.inv(np.cov(x, rowvar=False))
    maha = NearestNeighbors(n_neighbors=6, metric="mahalanobis", metric_params={"VI": vi},
                            algorithm="brute").fit(x).kneighbors(x, return_distance=False)
    np.testing.assert_array_equal(euclid, maha)


def test_mahalanobis_smote_equals_smote_with_mahalanobis_knn() -> None:
    """Same seed: identical synthetic samples as SMOTE given a Mahalanobis k-NN (k + 1)."""
    rng = np.random.default_rng(5)
    minority = correlated(25, seed=4)
    majority = correlated(200, seed=6) + rng.normal(size=3)
    X = np.vstack([majority, minority])
    y = np.r_[np.ones(200, int), -np.ones(25, int)]
    ours_x, ours_y = sel.MahalanobisSMOTE(random_state=11, k_neighbors=4).fit_resample(X, y)
    vi = np.linalg.inv(np.cov(minority, rowvar=False))
    knn = NearestNeighbors(n_neighbors=5, metric="mahalanobis", metric_params={"VI": vi},
                           algorithm="brute")
    ref_x, ref_y = SMOTE(random_state=11, k_neighbors=knn).fit_resample(X, y)
    np.testing.assert_array_equal(ours_y, ref_y)
    np.testing.assert_array_equal(ours_x[:len(X)], X)
    np.testing.assert_allclose(ours_x, ref_x, rtol=1e-9, atol=0)
    assert (ours_y == -1).sum() == 200


def test_smote_is_affine_invariant() -> None:
    """Rescaling a feature rescales the synthetic samples the same way (Mahalanobis k-NN)."""
    x = correlated(30, seed=8)
    X = np.vstack([correlated(120, seed=9) + 3.0, x])
    y = np.r_[np.ones(120, int), -np.ones(30, int)]
    scale = np.array([1e-3, 1.0, 1e4])
    a, _ = sel.MahalanobisSMOTE(random_state=0).fit_resample(X, y)
    b, _ = sel.MahalanobisSMOTE(random_state=0).fit_resample(X * scale, y)
    np.testing.assert_allclose(b, a * scale, rtol=1e-9)


def test_singular_covariance_needs_ridge() -> None:
    X = np.vstack([np.random.default_rng(0).normal(size=(50, 2)), np.zeros((10, 2))])
    X[50:, 0] = np.arange(10)
    y = np.r_[np.ones(50, int), -np.ones(10, int)]
    with pytest.raises(ValueError, match="singular"):
        sel.MahalanobisSMOTE(k_neighbors=3).fit_resample(X, y)
    x_res, _ = sel.MahalanobisSMOTE(k_neighbors=3, ridge=1e-9).fit_resample(X, y)
    np.testing.assert_array_equal(x_res[60:, 1], 0.0)  # stays on the minority's line


def benchmark(n: int = 3000, seed: int = 0) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """8 features; the rare class is x0 + x2 / 1000 > 2.2 with a gap, the rest is noise."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(3 * n, 8)) * [1.0, 5.0, 1e3, 1.0, 0.01, 1.0, 1.0, 100.0]
    X[:, 5] += 0.3 * X[:, 0]  # a noise feature correlated with an informative one
    score = X[:, 0] + X[:, 2] / 1e3
    X = X[np.abs(score - 2.2) > 0.25][:n]
    y = np.where(X[:, 0] + X[:, 2] / 1e3 > 2.2, -1, 1)
    return X, y, [f"f{i}" for i in range(8)]


def test_forward_selection_recovers_informative_features() -> None:
    X, y, names = benchmark()
    assert 0.03 < (y == -1).mean() < 0.1
    result = sel.forward_select(X, y, names, seed=1)
    assert set(result.names[:2]) == {"f0", "f2"}
    assert result.history[-1].mcc >= 0.95
    assert len(result.history) <= 3 and result.rejected is not None
    mccs = [s.mcc for s in result.history]
    assert all(b >= a * (1 + 1e-4) for a, b in zip(mccs, mccs[1:], strict=False))
    assert result.rejected.mcc < mccs[-1] * (1 + 1e-4)


def test_progress_bars_change_nothing_but_stderr(capsys: pytest.CaptureFixture[str]) -> None:
    X, y, names = benchmark(n=600)
    quiet = sel.forward_select(X, y, names, seed=1, n_splits=5)
    assert capsys.readouterr().err == ""
    shown = sel.forward_select(X, y, names, seed=1, n_splits=5, verbose=True)
    err = capsys.readouterr().err
    assert shown == quiet
    assert "feature 1" in err and f"{len(names)}/{len(names)}" in err


def test_max_features_and_name_check() -> None:
    X, y, names = benchmark(n=600)
    result = sel.forward_select(X, y, names, max_features=1, n_splits=5)
    assert len(result.history) == 1 and result.rejected is None
    with pytest.raises(ValueError, match="names"):
        sel.forward_select(X, y, names[:3])


class RecordingSMOTE(sel.MahalanobisSMOTE):
    """Mahalanobis SMOTE recording its input (class-level list: survives clone)."""

    seen: list[np.ndarray] = []

    def _fit_resample(self, X, y):
        RecordingSMOTE.seen.append(X.copy())
        return super()._fit_resample(X, y)


def test_smote_sees_only_training_folds_once() -> None:
    X, y, names = benchmark(n=800)
    RecordingSMOTE.seen.clear()
    splits = sel.cv_splits(y, 10, seed=2)
    result = sel.forward_select(X, y, names, sampler=RecordingSMOTE(random_state=0), seed=2,
                                max_features=2)
    assert len(result.history) == 2
    assert len(RecordingSMOTE.seen) == 10  # once per fold, for every candidate
    for (train, _), seen in zip(splits, RecordingSMOTE.seen, strict=True):
        np.testing.assert_array_equal(seen, StandardScaler().fit_transform(X[train]))


def test_balanced_reading_smotes_all_rows_once_and_folds_the_balanced_set() -> None:
    X, y, names = benchmark(n=800)
    RecordingSMOTE.seen.clear()
    sel.forward_select(X, y, names, sampler=RecordingSMOTE(random_state=0), seed=2,
                       max_features=2, cv="balanced")
    assert len(RecordingSMOTE.seen) == 1  # all rows, before any split
    np.testing.assert_array_equal(RecordingSMOTE.seen[0], StandardScaler().fit_transform(X))
    x_bal, y_bal = sel.balanced_set(X, y, sel.MahalanobisSMOTE(random_state=0, ridge=1e-9))
    np.testing.assert_array_equal(x_bal[:len(X)], X)  # real rows first, unchanged
    assert x_bal.flags.f_contiguous  # as the selection reads it: no second copy
    np.testing.assert_array_equal(y_bal[:len(y)], y)
    assert np.count_nonzero(y_bal == -1) == np.count_nonzero(y_bal == 1) == np.sum(y == 1)
    synthetic = x_bal[len(X):]  # interpolated between minority rows, in X's units
    minority = X[y == -1]
    assert np.all(synthetic >= minority.min(axis=0) - 1e-9)
    assert np.all(synthetic <= minority.max(axis=0) + 1e-9)


def test_balanced_reading_scores_above_the_real_one_where_classes_overlap() -> None:
    """The paper's reading validates on balanced folds: the same rare-class errors weigh less
    against as many positives as negatives, so its MCC is the higher one."""
    rng = np.random.default_rng(4)
    X = rng.normal(size=(3000, 4))
    y = np.where(X[:, 0] + 0.4 * rng.normal(size=3000) > 1.8, -1, 1)  # noisy labels
    names = [f"f{i}" for i in range(4)]
    real = sel.forward_select(X, y, names, seed=3, max_features=1)
    balanced = sel.forward_select(X, y, names, seed=3, max_features=1, cv="balanced")
    assert real.names == balanced.names == ["f0"]
    assert balanced.history[0].mcc > real.history[0].mcc + 0.1
    with pytest.raises(ValueError, match="cv 'paper' is not one of real, balanced"):
        sel.forward_select(X, y, names, cv="paper")


def test_grouped_splits_keep_runs_together() -> None:
    X, y, _ = benchmark(n=1000)
    groups = np.arange(len(y)) // 5
    for train, test in sel.cv_splits(y, 5, seed=0, groups=groups):
        assert set(groups[train]).isdisjoint(groups[test])


def ring(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Rare class on an annulus in (x0, x1 / 100), two noise features: not linearly separable."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 4)) * [1.0, 1e2, 1.0, 0.1]
    y = np.where(np.abs(np.hypot(X[:, 0], X[:, 1] / 1e2) - 2.0) < 0.3, -1, 1)
    return X, y


@pytest.mark.slow
def test_nystroem_rbf_matches_exact_svc() -> None:
    """Nystroem + LinearSVC reaches the CV MCC of exact RBF SVC; a linear model cannot."""
    from sklearn.svm import SVC

    X, y = ring(3000, seed=0)
    splits = sel.cv_splits(y, 5, seed=0)

    def exact() -> Pipeline:
        return Pipeline([("smote", sel.MahalanobisSMOTE(random_state=0)),
                         ("scale", StandardScaler()), ("clf", SVC(C=10, gamma=1.0))])

    mcc_exact = sel.cv_mcc(exact, X, y, splits)
    mcc_nys = sel.cv_mcc(lambda: sel.rbf_pipeline(seed=0, n_components=300, C=10, gamma=1.0),
                         X, y, splits)
    mcc_linear = sel.cv_mcc(lambda: Pipeline([("smote", sel.MahalanobisSMOTE(random_state=0)),
                                              ("scale", StandardScaler()),
                                              ("clf", LinearSVC(dual=False))]), X, y, splits)
    assert mcc_nys >= mcc_exact - 0.03
    assert min(mcc_nys, mcc_exact) > mcc_linear + 0.5


def test_relative_gain_is_the_papers_stop_criterion() -> None:
    assert sel.relative_gain(0.5, 0.6) == pytest.approx(0.2)
    assert sel.relative_gain(-0.5, -0.4) == pytest.approx(0.2)  # relative to |m_{k-1}|
    assert sel.relative_gain(0.0, 0.3) == pytest.approx(0.3)  # plain difference from 0
    assert sel.relative_gain(0.8, 0.8) == 0.0


def test_whitening_ridge_adds_the_mean_variance_to_the_diagonal() -> None:
    x = correlated(50, seed=12)
    cov = np.cov(x, rowvar=False)
    chol = sel.whitening(x, ridge=0.1)
    np.testing.assert_allclose(chol @ chol.T, cov + 0.1 * np.mean(np.diag(cov)) * np.eye(3),
                               rtol=1e-10)


def test_smote_oversamples_exactly_one_class_even_by_one_sample() -> None:
    rng = np.random.default_rng(13)
    X = rng.normal(size=(60, 2))
    y = np.r_[np.zeros(40, int), np.ones(10, int), 2 * np.ones(10, int)]
    with pytest.raises(ValueError, match="one class only"):
        sel.MahalanobisSMOTE(random_state=0).fit_resample(X, y)
    _, y_res = sel.MahalanobisSMOTE(sampling_strategy={1: 11}, random_state=0,
                                    k_neighbors=3).fit_resample(X, y)
    assert np.sum(y_res == 1) == 11 and len(y_res) == 61


def test_defaults_are_the_papers_settings() -> None:
    """10-fold CV, relative-gain stop at 1e-4, ridge direction alpha 1; the SVM map of 1000
    Nystroem components (``kiteguard train --components``), C = 1, SMOTE with 5 neighbours."""
    import inspect

    select = inspect.signature(sel.forward_select).parameters
    assert (select["n_splits"].default, select["rel_tol"].default, select["alpha"].default) \
        == (10, 1e-4, 1.0)
    assert inspect.signature(sel.cv_splits).parameters["n_splits"].default == 10
    pipe = sel.rbf_pipeline()
    assert pipe.named_steps["map"].n_components == 1000 and pipe.named_steps["clf"].C == 1.0
    assert pipe.named_steps["smote"].k_neighbors == 5
    assert pipe.named_steps["smote"].ridge == 1e-9
    assert sel.MahalanobisSMOTE().k_neighbors == 5 and sel.MahalanobisSMOTE().ridge == 0.0
