"""Balancing and greedy forward feature selection (paper Sec. "Upset Condition Prediction").

- :class:`MahalanobisSMOTE`: imbalanced-learn's SMOTE with the k nearest
  neighbours under the Mahalanobis distance of the minority class. Whitening
  with the Cholesky factor C of the minority covariance (Sigma = C C^T,
  z = C^-1 x) makes Euclidean distances in z Mahalanobis distances in x;
  SMOTE interpolates linearly, so mapping the synthetic points back with C
  is exact. Same neighbours as a Mahalanobis ball tree, ~20x faster
  (11.5 s against 234 s for 640k synthetic points from 60k minority, 9-D).
- :func:`forward_select`: greedy forward selection, stratified 10-fold CV,
  mean Matthews correlation coefficient, stop when the relative MCC gain of
  the best candidate is below 1e-4 (paper; Fulcher 2014).
  Candidates are scored by the fast linear surrogate of :mod:`.surrogate`.
  Two readings of the CV (:data:`CV_READINGS`): ``real`` (default) balances
  each training fold by SMOTE and scores on the fold's real windows, runs kept
  whole, so SMOTE only ever sees training rows; ``balanced`` is the paper's
  text ("based on the balanced training set ... 10-fold cross-validation"):
  SMOTE balances all windows once and the folds split the balanced set, so
  synthetic windows are scored too, beside the real ones they were made from.
- :func:`rbf_pipeline`: an RBF SVM for the ~1e6 balanced windows, where exact
  ``SVC`` (n^2 or worse) is impractical: a Nystroem map of the Gaussian
  kernel plus ``LinearSVC``. Below a few 1e4 samples exact ``SVC`` is faster.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from imblearn import FunctionSampler
from imblearn.over_sampling import SMOTE
from imblearn.pipeline import Pipeline
from joblib import Parallel, delayed
from scipy.linalg import solve_triangular
from sklearn.base import clone
from sklearn.kernel_approximation import Nystroem
from sklearn.metrics import make_scorer, matthews_corrcoef
from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold, cross_val_score
from sklearn.preprocessing import StandardScaler
from sklearn.svm import LinearSVC

from . import CV_READINGS, N_COMPONENTS
from .surrogate import balance_fold, cv_candidate_mcc

MCC = make_scorer(matthews_corrcoef)


def whitening(x: np.ndarray, ridge: float = 0.0) -> np.ndarray:
    """Lower Cholesky factor C of the covariance of ``x`` (rows are samples).

    z = C^-1 x whitens; ``ridge`` adds ridge * mean variance to the diagonal
    for (near-)singular covariances.
    """
    cov = np.atleast_2d(np.cov(x, rowvar=False))
    if ridge > 0:
        cov = cov + ridge * np.mean(np.diag(cov)) * np.eye(len(cov))
    try:
        return np.linalg.cholesky(cov)
    except np.linalg.LinAlgError as err:
        raise ValueError("minority covariance is singular; give MahalanobisSMOTE a ridge > 0"
                         ) from err


class MahalanobisSMOTE(SMOTE):
    """SMOTE whose k-NN use the Mahalanobis distance of the oversampled class.

    Oversamples exactly one class (binary problems). Original samples are
    returned unchanged; synthetic ones are interpolated in whitened space
    and mapped back.
    """

    def __init__(self, *, sampling_strategy="auto", random_state=None, k_neighbors=5,
                 ridge: float = 0.0) -> None:
        super().__init__(sampling_strategy=sampling_strategy, random_state=random_state,
                         k_neighbors=k_neighbors)
        self.ridge = ridge

    def _fit_resample(self, X, y):
        if not self.ridge >= 0:
            raise ValueError(f"ridge must be >= 0, got {self.ridge}")
        targets = [c for c, n in self.sampling_strategy_.items() if n > 0]
        if not targets:
            return X, y
        if len(targets) > 1:
            raise ValueError("MahalanobisSMOTE oversamples one class only")
        chol = whitening(X[y == targets[0]], self.ridge)
        z = solve_triangular(chol, X.T, lower=True).T
        z_res, y_res = super()._fit_resample(z, y)
        synthetic = z_res[len(X):] @ chol.T
        return np.vstack([X, synthetic]), y_res


def rbf_pipeline(seed: int = 0, gamma: float | None = None, n_components: int = N_COMPONENTS,
                 C: float = 1.0, k_neighbors: int = 5, ridge: float = 1e-9) -> Pipeline:
    """Mahalanobis SMOTE -> StandardScaler -> Nystroem RBF map -> LinearSVC.

    ``gamma`` = 1 / sigma^2 of the paper's kernel exp(-|x - x_j|^2 / sigma^2) in
    standardised features; None is 1 / n_features, which on unit-variance data is
    what ``SVC(gamma="scale")`` uses.
    """
    return Pipeline([
        ("smote", MahalanobisSMOTE(random_state=seed, k_neighbors=k_neighbors, ridge=ridge)),
        ("scale", StandardScaler()),
        ("map", Nystroem(gamma=gamma, n_components=n_components, random_state=seed)),
        ("clf", LinearSVC(C=C, dual=False)),
    ])


@dataclass(frozen=True)
class Step:
    """One selection step: the feature added and the cumulative CV mean MCC with it."""

    feature: str
    index: int
    mcc: float


@dataclass
class Selection:
    """Selected features in order, the per-step history and the rejected last candidate."""

    history: list[Step] = field(default_factory=list)
    rejected: Step | None = None

    @property
    def indices(self) -> list[int]:
        """Column indices of the selected features, most significant first."""
        return [s.index for s in self.history]

    @property
    def names(self) -> list[str]:
        """Names of the selected features, most significant first."""
        return [s.feature for s in self.history]


def cv_splits(y: np.ndarray, n_splits: int = 10, seed: int = 0,
              groups: np.ndarray | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """Stratified folds, fixed once so every candidate sees the same splits.

    With ``groups`` (e.g. the run of each window) whole groups stay in one
    fold, so overlapping windows of one run never straddle train and test.
    """
    if groups is None:
        folds = StratifiedKFold(n_splits, shuffle=True, random_state=seed)
    else:
        folds = StratifiedGroupKFold(n_splits, shuffle=True, random_state=seed)
    return list(folds.split(np.zeros(len(y)), y, groups))


def cv_mcc(make_pipeline: Callable[[], Pipeline], X: np.ndarray, y: np.ndarray,
           splits: Sequence[tuple[np.ndarray, np.ndarray]], n_jobs: int | None = None) -> float:
    """Mean test-fold MCC of a fresh pipeline over ``splits``."""
    return float(np.mean(cross_val_score(make_pipeline(), X, y, cv=splits, scoring=MCC,
                                         n_jobs=n_jobs)))


def balanced_set(X: np.ndarray, y: np.ndarray, sampler: SMOTE) -> tuple[np.ndarray, np.ndarray]:
    """All rows and ``sampler``'s synthetic ones (``cv="balanced"``), in ``X``'s units.

    The sampler sees standardised columns, as in each fold of the ``real`` reading
    (:func:`~.surrogate.balance_fold`); real rows come first, unchanged. The rows come
    in column order, as the selection reads them, so it needs no second copy.
    """
    scaler = StandardScaler().fit(X)
    x_bal, y_bal = clone(sampler).fit_resample(scaler.transform(X), y)
    rows = np.empty(x_bal.shape, order="F")
    rows[:len(X)] = X
    rows[len(X):] = scaler.inverse_transform(x_bal[len(X):])
    return rows, np.asarray(y_bal)


def relative_gain(prev: float, new: float) -> float:
    """(new - prev) / |prev|, the stop criterion's gain; the plain difference when prev is 0."""
    return (new - prev) / abs(prev) if prev != 0 else new - prev


def forward_select(X: np.ndarray, y: np.ndarray, names: Sequence[str], *,
                   sampler: SMOTE | None = None, alpha: float = 1.0, n_splits: int = 10,
                   rel_tol: float = 1e-4, max_features: int | None = None, seed: int = 0,
                   groups: np.ndarray | None = None, n_jobs: int | None = None,
                   cv: str = "real", verbose: bool = False) -> Selection:
    """Greedy forward selection by CV mean MCC with the paper's relative-gain stop.

    Each step tries every remaining feature added to the selected ones and
    keeps the best; it stops before adding a feature whose relative gain
    (m_k - m_{k-1}) / |m_{k-1}| is below ``rel_tol``, or at ``max_features``.
    Candidates are scored by :mod:`.surrogate` (ridge direction, MCC-optimal
    threshold). ``cv`` "real": on folds whose training rows ``sampler`` (default:
    :class:`MahalanobisSMOTE` with ``seed``) balances once, scored on the real
    test rows; "balanced": ``sampler`` balances all rows once and plain stratified
    folds split the balanced set (``groups`` ignored). ``n_jobs`` threads balance the
    folds and score the candidates. ``verbose`` shows a progress bar of each step's
    candidates on stderr.
    """
    if cv not in CV_READINGS:
        raise ValueError(f"cv {cv!r} is not one of {', '.join(CV_READINGS)}")
    X = np.asarray(X, dtype=float)
    y = np.asarray(y)
    if X.shape[1] != len(names):
        raise ValueError(f"{X.shape[1]} columns but {len(names)} names")
    if sampler is None:
        sampler = MahalanobisSMOTE(random_state=seed, ridge=1e-9)
    if cv == "balanced":
        X, y = balanced_set(X, y, sampler)
        sampler, groups = FunctionSampler(), None  # the folds are balanced already
    X = np.asfortranarray(X)  # contiguous columns: one is added per candidate
    with Parallel(n_jobs=n_jobs, prefer="threads", return_as="generator") as parallel:
        folds = list(parallel(delayed(balance_fold)(X, y, train, test, sampler)
                              for train, test in cv_splits(y, n_splits, seed, groups)))
        result = Selection()
        remaining = list(range(X.shape[1]))
        limit = X.shape[1] if max_features is None else min(max_features, X.shape[1])
        while remaining and len(result.history) < limit:
            chosen = result.indices
            x_chosen = np.asfortranarray(X[:, chosen])
            scored = parallel(delayed(cv_candidate_mcc)(folds, X, y, x_chosen, chosen, j, alpha)
                              for j in remaining)
            if verbose:
                from tqdm import tqdm

                scored = tqdm(scored, total=len(remaining), unit="candidate",
                              desc=f"feature {len(result.history) + 1}")
            scores = list(scored)
            best = int(np.argmax(scores))
            step = Step(names[remaining[best]], remaining[best], float(scores[best]))
            if result.history and relative_gain(result.history[-1].mcc, step.mcc) < rel_tol:
                result.rejected = step
                break
            result.history.append(step)
            remaining.pop(best)
    return result
