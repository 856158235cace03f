"""The SVM upset predictor as one scikit-learn estimator (paper step B).

:func:`make_predictor` chains, in a :class:`~sklearn.pipeline.Pipeline`,

1. ``features``: :class:`WindowFeatures`, windows (n, n_signals, window_len) ->
   the 20 features per signal of ``fmus/monitor/features.py``, the code the
   monitor runs online;
2. ``select``: :class:`ForwardSelector`, the greedy forward selection of
   :func:`~.selection.forward_select` (stratified CV folds, grouped by run with
   the fit parameter ``select__groups``), keeping the selected columns in the
   order it added them;
3. ``svm``: :class:`BestMccCut` around :class:`NystroemSVM`: Mahalanobis SMOTE ->
   StandardScaler -> Nystroem RBF map -> LinearSVC (:func:`~.selection.rbf_pipeline`),
   whose zero cut is then moved to the cut of largest MCC on the real training rows.

So ``fit`` / ``predict`` / ``decision_function`` take windows, and the standard
CV tools work on the whole predictor, selection included::

    cross_val_score(make_predictor(signals, 10.0), W, y, groups=runs,
                    cv=StratifiedGroupKFold(5), scoring="matthews_corrcoef",
                    params={"select__groups": runs})

:func:`export` turns a fitted predictor into the monitor's model file
(:class:`~kiteguard.fmus.monitor.svm.SvmModel`). ``decision_function`` is the
model file's decision, computed by the monitor's own compiled kernels
(:func:`~kiteguard.fmus.monitor.features.window_features`,
:func:`~kiteguard.fmus.monitor.svm.row_decision`), so the monitor reproduces it
bit for bit; > 0 means nominal (+1), < 0 upset (-1).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, TransformerMixin, clone
from sklearn.feature_selection import SelectorMixin
from sklearn.pipeline import Pipeline
from sklearn.utils.validation import check_is_fitted

from kiteguard.fmus.monitor.features import DEFAULT_F_HIGH, DEFAULT_TAUS, extract, feature_names
from kiteguard.fmus.monitor.svm import SvmModel, fold_weights, rbf_decision, square_norms

from . import N_COMPONENTS
from .selection import Selection, forward_select, rbf_pipeline
from .surrogate import best_threshold


def stack_windows(windows: Mapping[str, np.ndarray], signals: Sequence[str],
                  rows: np.ndarray | None = None) -> np.ndarray:
    """(n, n_signals, window_len) input of the predictor from signal -> (n, window_len) arrays."""
    return np.stack([np.asarray(windows[s] if rows is None else np.asarray(windows[s])[rows],
                                dtype=float) for s in signals], axis=1)


class WindowFeatures(TransformerMixin, BaseEstimator):
    """Windows (n, n_signals, window_len) at ``sample_rate`` -> every feature of every signal.

    Columns as :func:`~kiteguard.fmus.monitor.features.extract`'s (``<signal>.<feature>``).
    ``fit_time_s_``: seconds of the last ``fit_transform``, the extraction of the
    training windows.
    """

    def __init__(self, signals: Sequence[str] = (), sample_rate: float = 10.0,
                 taus: Sequence[int] = DEFAULT_TAUS, f_high: float = DEFAULT_F_HIGH) -> None:
        self.signals = signals
        self.sample_rate = sample_rate
        self.taus = taus
        self.f_high = f_high

    def _check(self, X: Any) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        if X.ndim != 3 or X.shape[1] != len(self.signals):
            raise ValueError(f"expected windows (n, {len(self.signals)} signals, window_len), "
                             f"got shape {X.shape}")
        return X

    def fit(self, X: Any, y: Any = None) -> WindowFeatures:
        self.window_len_ = self._check(X).shape[2]
        return self

    def transform(self, X: Any) -> np.ndarray:
        check_is_fitted(self, "window_len_")
        X = self._check(X)
        if X.shape[2] != self.window_len_:
            raise ValueError(f"windows of {X.shape[2]} samples, fitted on {self.window_len_}")
        _, out = extract({s: X[:, k] for k, s in enumerate(self.signals)}, self.sample_rate,
                         self.taus, self.f_high)
        return out

    def fit_transform(self, X: Any, y: Any = None, **fit_params: Any) -> np.ndarray:
        t0 = time.perf_counter()
        out = self.fit(X).transform(X)
        self.fit_time_s_ = time.perf_counter() - t0
        return out

    def get_feature_names_out(self, input_features: Any = None) -> np.ndarray:
        return np.array(feature_names(list(self.signals), self.taus, self.f_high), dtype=object)


class ForwardSelector(SelectorMixin, BaseEstimator):
    """Greedy forward selection by CV mean MCC (:func:`~.selection.forward_select`).

    ``fit(X, y, groups=None)``: ``groups`` (the run of each row) keeps runs whole in
    the selection's folds. ``cv``: what the folds score, the real windows or the
    SMOTE-balanced set as the paper's text reads (``CV_READINGS``). ``transform``
    returns the selected columns in the order they were added (most significant
    first), not in column order as
    ``SelectorMixin`` would: that order is the model file's. ``names``: the
    columns' names (default x0, x1, ...). ``selection_``: the
    :class:`~.selection.Selection` with its history; ``fit_time_s_``: seconds.
    """

    def __init__(self, names: Sequence[str] | None = None, n_splits: int = 10,
                 rel_tol: float = 1e-4, max_features: int | None = None, alpha: float = 1.0,
                 seed: int = 0, n_jobs: int | None = None, cv: str = "real",
                 verbose: bool = False) -> None:
        self.names = names
        self.n_splits = n_splits
        self.rel_tol = rel_tol
        self.max_features = max_features
        self.alpha = alpha
        self.seed = seed
        self.n_jobs = n_jobs
        self.cv = cv
        self.verbose = verbose

    def fit(self, X: Any, y: Any, groups: Any = None) -> ForwardSelector:
        t0 = time.perf_counter()
        X = np.asarray(X, dtype=float)
        names = ([f"x{i}" for i in range(X.shape[1])] if self.names is None
                 else list(self.names))
        self.selection_: Selection = forward_select(
            X, np.asarray(y), names, alpha=self.alpha, n_splits=self.n_splits,
            rel_tol=self.rel_tol, max_features=self.max_features, seed=self.seed,
            groups=None if groups is None else np.asarray(groups), n_jobs=self.n_jobs,
            cv=self.cv, verbose=self.verbose)
        self.n_features_in_ = X.shape[1]
        self.fit_time_s_ = time.perf_counter() - t0
        return self

    def _get_support_mask(self) -> np.ndarray:
        check_is_fitted(self, "selection_")
        mask = np.zeros(self.n_features_in_, dtype=bool)
        mask[self.selection_.indices] = True
        return mask

    def transform(self, X: Any) -> np.ndarray:
        check_is_fitted(self, "selection_")
        X = np.asarray(X, dtype=float)
        if X.shape[1] != self.n_features_in_:
            raise ValueError(f"expected {self.n_features_in_} columns, got {X.shape[1]}")
        return X[:, self.selection_.indices]

    def get_feature_names_out(self, input_features: Any = None) -> np.ndarray:
        check_is_fitted(self, "selection_")
        return np.array(self.selection_.names, dtype=object)


class NystroemSVM(ClassifierMixin, BaseEstimator):
    """An approximate RBF SVM: the fitted :func:`~.selection.rbf_pipeline` as plain arrays.

    ``fit`` fits Mahalanobis SMOTE -> StandardScaler -> Nystroem -> LinearSVC
    (``pipeline_``, SMOTE on the training rows only) and keeps the arrays the
    monitor needs (``mean_``, ``scale_``, ``components_``, ``normalization_``,
    ``gamma_``, ``coef_``, ``intercept_``); ``decision_function`` evaluates them with
    the monitor's compiled arithmetic (normalisation folded into ``weights_``), so
    the monitor reproduces it bit for bit. Labels must be -1 (upset) and +1 (nominal).
    """

    def __init__(self, n_components: int = N_COMPONENTS, gamma: float | None = None, C: float = 1.0,
                 k_neighbors: int = 5, ridge: float = 1e-9, random_state: int = 0) -> None:
        self.n_components = n_components
        self.gamma = gamma
        self.C = C
        self.k_neighbors = k_neighbors
        self.ridge = ridge
        self.random_state = random_state

    def fit(self, X: Any, y: Any) -> NystroemSVM:
        pipeline = rbf_pipeline(self.random_state, gamma=self.gamma,
                                n_components=self.n_components, C=self.C,
                                k_neighbors=self.k_neighbors, ridge=self.ridge)
        pipeline.fit(np.asarray(X, dtype=float), np.asarray(y))
        scale, nystroem, clf = (pipeline.named_steps[k] for k in ("scale", "map", "clf"))
        if list(clf.classes_) != [-1, 1]:
            raise ValueError(f"labels must be -1 (upset) and +1 (nominal), got {clf.classes_}")
        self.pipeline_ = pipeline
        self.classes_ = clf.classes_
        self.n_features_in_ = scale.n_features_in_
        self.mean_ = np.asarray(scale.mean_, dtype=float)
        self.scale_ = np.asarray(scale.scale_, dtype=float)
        self.components_ = np.asarray(nystroem.components_, dtype=float)
        self.normalization_ = np.asarray(nystroem.normalization_, dtype=float)
        self.gamma_ = float(nystroem.gamma if nystroem.gamma is not None
                            else 1.0 / scale.n_features_in_)
        self.coef_ = np.asarray(clf.coef_[0], dtype=float)
        self.intercept_ = float(clf.intercept_[0])
        self.components_t_ = np.ascontiguousarray(self.components_.T)
        self.c2_ = square_norms(self.components_)
        self.weights_ = fold_weights(self.normalization_, self.coef_)
        return self

    def decision_function(self, X: Any) -> np.ndarray:
        check_is_fitted(self, "weights_")
        return rbf_decision(np.asarray(X, dtype=float), self.mean_, self.scale_,
                            self.components_t_, self.c2_, self.weights_, self.gamma_,
                            self.intercept_)

    def predict(self, X: Any) -> np.ndarray:
        return np.where(self.decision_function(X) > 0, self.classes_[1], self.classes_[0])


class BestMccCut(ClassifierMixin, BaseEstimator):
    """A binary classifier whose zero cut is moved to the cut of largest MCC on its fit rows.

    SMOTE trains the SVM on balanced classes, so its zero cut balances the
    errors of a 50/50 mix; at the real class ratio (~1 upset in 170 windows)
    that flags many nominal windows. After fitting ``estimator``, the cut of
    largest MCC of its decision on the rows given to ``fit``
    (:func:`~.surrogate.best_threshold`, the rule the feature selection scored
    candidates with) is subtracted from its ``intercept_``, so its decision, its
    predictions and the exported model all use it. ``offset_``: the cut (0 when no
    cut beats flagging nothing or everything); ``fit_time_s_``: seconds.
    """

    def __init__(self, estimator: Any = None) -> None:
        self.estimator = estimator

    def fit(self, X: Any, y: Any) -> BestMccCut:
        t0 = time.perf_counter()
        y = np.asarray(y)
        model = clone(NystroemSVM() if self.estimator is None else self.estimator).fit(X, y)
        if len(model.classes_) != 2:
            raise ValueError(f"BestMccCut needs two classes, got {list(model.classes_)}")
        offset = float(best_threshold(model.decision_function(X), y == model.classes_[1]))
        self.offset_ = offset if np.isfinite(offset) else 0.0
        model.intercept_ = model.intercept_ - self.offset_
        self.estimator_ = model
        self.classes_ = model.classes_
        self.fit_time_s_ = time.perf_counter() - t0
        return self

    def decision_function(self, X: Any) -> np.ndarray:
        check_is_fitted(self, "estimator_")
        return self.estimator_.decision_function(X)

    def predict(self, X: Any) -> np.ndarray:
        return np.where(self.decision_function(X) > 0, self.classes_[1], self.classes_[0])


def make_predictor(signals: Sequence[str], sample_rate: float, *,
                   taus: Sequence[int] = DEFAULT_TAUS, f_high: float = DEFAULT_F_HIGH,
                   n_splits: int = 10, rel_tol: float = 1e-4, max_features: int | None = None,
                   n_components: int = N_COMPONENTS, gamma: float | None = None, C: float = 1.0,
                   seed: int = 0, n_jobs: int | None = None, selection_cv: str = "real",
                   verbose: bool = False) -> Pipeline:
    """The unfitted predictor: features -> forward selection -> SVM with its MCC cut.

    ``seed`` drives the selection's folds and SMOTE, the final SMOTE and Nystroem;
    ``selection_cv`` is the selection's ``cv`` reading; ``verbose`` shows its progress.
    """
    return Pipeline([
        ("features", WindowFeatures(list(signals), sample_rate, list(taus), f_high)),
        ("select", ForwardSelector(feature_names(list(signals), taus, f_high), n_splits=n_splits,
                                   rel_tol=rel_tol, max_features=max_features, seed=seed,
                                   n_jobs=n_jobs, cv=selection_cv, verbose=verbose)),
        ("svm", BestMccCut(NystroemSVM(n_components=n_components, gamma=gamma, C=C,
                                       random_state=seed))),
    ])


def model_of(svm: NystroemSVM, signals: Sequence[str], sample_rate: float, window_len: int,
             taus: Sequence[int], f_high: float, features: Sequence[str],
             header: Mapping[str, Any] | None = None) -> SvmModel:
    """The monitor's model of a fitted :class:`NystroemSVM` on windows of these settings."""
    return SvmModel(
        signals=list(signals), sample_rate=float(sample_rate), window_len=int(window_len),
        taus=[int(t) for t in taus], f_high=float(f_high), features=list(features),
        mean=svm.mean_, scale=svm.scale_, components=svm.components_,
        normalization=svm.normalization_, gamma=svm.gamma_, coef=svm.coef_,
        intercept=float(svm.intercept_), header=dict(header or {}))


def export(predictor: Pipeline, header: Mapping[str, Any] | None = None) -> SvmModel:
    """The monitor's model (:class:`~kiteguard.fmus.monitor.svm.SvmModel`) of a fitted predictor."""
    features, select, cut = (predictor.named_steps[k] for k in ("features", "select", "svm"))
    return model_of(cut.estimator_, features.signals, features.sample_rate,
                    features.window_len_, features.taus, features.f_high,
                    select.selection_.names, header)
