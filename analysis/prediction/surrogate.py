"""The fast classifier that scores feature candidates inside the greedy selection.

Exact SVM fits on ~1e6 balanced vectors per candidate and fold would take
hours at the paper's size (tens of thousands of CV fits). The surrogate
keeps what the selection needs, a linear separator fitted to SMOTE-balanced
folds and judged by MCC, at the cost of a k x k solve per candidate:

- Each training fold is standardised, balanced by SMOTE once in the space of
  all candidate features, and standardised again (:func:`balance_fold`); the
  fold keeps the Gram matrix of the balanced rows. SMOTE interpolates, so a
  column subset of the balanced fold is that subset oversampled along the
  full-space neighbours, and every candidate is judged on the same synthetic
  vectors (their differences are the features', not SMOTE's noise).
- Direction: ridge least squares on the balanced rows
  (:meth:`BalancedFold.weights`, equal to scikit-learn's ``RidgeClassifier``
  on those columns).
- Threshold: the one of largest MCC on the fold's real training rows
  (:func:`best_threshold`). Least squares on a rare class in the tail of the
  data puts its own threshold far into the bulk; choosing it by MCC gives
  the separator the score is about.
- Score: the MCC of that rule on the test rows (:func:`cv_candidate_mcc`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from imblearn.over_sampling import SMOTE
from scipy.linalg import solve
from sklearn.base import clone
from sklearn.preprocessing import StandardScaler


@dataclass(frozen=True)
class BalancedFold:
    """One CV fold, balanced and standardised once for every candidate subset.

    z = (x - center) / scale is the fold's standardisation (both scalers in
    one); ``gram`` = Z^T Z and ``zt`` = Z^T (t - t_mean) over the balanced
    training rows Z with targets t = +1 for ``classes[1]``, -1 for
    ``classes[0]``: the sufficient statistics of least squares on any subset
    of the columns.
    """

    train: np.ndarray
    test: np.ndarray
    center: np.ndarray
    scale: np.ndarray
    gram: np.ndarray
    zt: np.ndarray
    t_mean: float
    classes: np.ndarray

    def weights(self, cols: Sequence[int], alpha: float) -> tuple[np.ndarray, float]:
        """(v, c) with x[cols] @ v + c the ridge decision on raw features.

        Equal to ``RidgeClassifier(alpha).decision_function`` fitted on these
        columns of the balanced, standardised training rows.
        """
        cols = list(cols)
        w = solve(self.gram[np.ix_(cols, cols)] + alpha * np.eye(len(cols)), self.zt[cols],
                  assume_a="pos")
        v = w / self.scale[cols]
        return v, self.t_mean - float(self.center[cols] @ v)


def balance_fold(X: np.ndarray, y: np.ndarray, train: np.ndarray, test: np.ndarray,
                 sampler: SMOTE) -> BalancedFold:
    """Standardise, SMOTE-balance and standardise again the training rows; keep the Gram.

    The first standardisation (affine: Mahalanobis neighbours and
    interpolation do not change) only conditions ``sampler``'s ridge; the
    second is the classifier's scaler, fitted on the balanced rows as in a
    SMOTE -> StandardScaler pipeline. ``sampler`` sees the training rows only.
    """
    classes = np.unique(y)
    if len(classes) != 2:
        raise ValueError(f"feature selection needs two classes, got {classes.tolist()}")
    pre = StandardScaler().fit(X[train])
    x_bal, y_bal = clone(sampler).fit_resample(pre.transform(X[train]), y[train])
    post = StandardScaler(copy=False).fit(x_bal)
    z = post.transform(x_bal)
    t = np.where(y_bal == classes[1], 1.0, -1.0)
    t_mean = float(t.mean())
    return BalancedFold(train=np.asarray(train), test=np.asarray(test),
                        center=pre.mean_ + post.mean_ * pre.scale_, scale=pre.scale_ * post.scale_,
                        gram=z.T @ z, zt=z.T @ (t - t_mean), t_mean=t_mean, classes=classes)


def mcc(tp: np.ndarray, fn: np.ndarray, fp: np.ndarray, tn: np.ndarray) -> np.ndarray:
    """Matthews correlation coefficient from confusion counts; 0 where undefined (as sklearn).

    In floats: the product of four counts overflows int64 from about 5.5e4 per
    count, which the folds of a balanced paper-scale set exceed.
    """
    tp, fn, fp, tn = (np.asarray(c, dtype=float) for c in (tp, fn, fp, tn))
    num = tp * tn - fp * fn
    den = np.sqrt((tp + fp) * (tp + fn) * (tn + fp) * (tn + fn))
    return np.divide(num, den, out=np.zeros(np.shape(num)), where=den > 0)


def best_threshold(scores: np.ndarray, is_high: np.ndarray, tail: int = 16) -> float:
    """The t of largest MCC of the rule ``scores > t`` against ``is_high``.

    Exact: the best of every cut between distinct sorted scores (MCC 0 where
    undefined, as scikit-learn's); t is the midpoint of the cut, -inf or inf at
    the ends; ties go to the cut that puts the fewest rows on the minority's
    side. Fast: a cut that puts P >= m rows on the side of the m minority rows
    has MCC <= sqrt(m (N - P) / (P (N - m))), so only the ``tail`` x m most
    minority-like rows are sorted (a partition finds them) unless no cut among
    them beats that bound for the rest.
    """
    n_high = int(np.count_nonzero(is_high))
    if 2 * n_high < len(scores):  # minority on the high side: mirror
        return -best_threshold(-scores, ~is_high, tail)
    n, m = len(scores), len(scores) - n_high
    k_max = tail * max(m, 1)
    if k_max + 1 < n:
        rows = np.argpartition(scores, k_max)[:k_max + 1]
        order = rows[np.argsort(scores[rows], kind="stable")]
        bound = np.sqrt(m * (n - k_max) / (k_max * (n - m)))
    else:
        order, bound = np.argsort(scores, kind="stable"), -np.inf
    s, high = scores[order], is_high[order]
    high_below = np.r_[0, np.cumsum(high)].astype(float)  # rows below cut k = 0..len(s)
    low_below = np.arange(len(s) + 1) - high_below
    values = mcc(n_high - high_below, high_below, m - low_below, low_below)
    values[1:-1][s[1:] == s[:-1]] = -np.inf  # no cut inside a run of equal scores
    if bound > -np.inf:
        values = values[:-1]  # the last partitioned row only bounds the cut before it
    k = int(np.argmax(values))
    if values[k] < bound:
        return best_threshold(scores, is_high, tail=n)
    return -np.inf if k == 0 else np.inf if k == n else 0.5 * (s[k - 1] + s[k])


def cv_candidate_mcc(folds: Sequence[BalancedFold], X: np.ndarray, y: np.ndarray,
                     x_chosen: np.ndarray, chosen: Sequence[int], j: int, alpha: float) -> float:
    """Mean test MCC over ``folds`` of the surrogate on columns ``chosen + [j]``.

    ``x_chosen`` is ``X[:, chosen]``, gathered once per selection step.
    """
    mccs = []
    for fold in folds:
        v, c = fold.weights([*chosen, j], alpha)
        score = x_chosen @ v[:-1] + X[:, j] * v[-1] + c
        t = best_threshold(score[fold.train], y[fold.train] == fold.classes[1])
        high, truly_high = score[fold.test] > t, y[fold.test] == fold.classes[1]
        tp = np.count_nonzero(high & truly_high)
        fp = np.count_nonzero(high) - tp
        fn = np.count_nonzero(truly_high) - tp
        mccs.append(float(mcc(tp, fn, fp, len(high) - tp - fp - fn)))
    return float(np.mean(mccs))
