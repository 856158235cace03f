"""Exact RBF SVC against the Nystroem pipeline, and step B's costs at the paper's scale.

Run as ``python tests/benchmarks/bench_svm_scale.py [--windows 20000] [--max-features 5]
[--jobs 2] [--final-gb 8]``. Data: synthetic 5 s windows at 10 Hz of the
paper's 7 signals (``tests/synthetic.py``: F_t ramps up in upset windows,
``--ramp`` N per sample; everything else is noise) with the paper's class
ratio, 4221 upset to 7.1e5 nominal windows.

1. Subsample (``--windows``): :func:`kiteguard.analysis.train.train` (hold-out
   split, greedy selection with the LinearSVC surrogate up to
   ``--max-features``, final Nystroem pipeline); then exact
   ``SVC(rbf)`` behind the same SMOTE and scaler, same kernel
   (gamma = 1 / n_features, C = 1), on the same selected features and fit rows,
   scored on the same hold-out. Exact SVC is also fitted on half the rows to
   get its growth exponent.
2. Paper scale: feature extraction of all windows (7 signals x 20 features),
   Mahalanobis SMOTE of one 9/10 CV training fold (~6.3e5 synthetic, the
   paper's ~6e5), one surrogate CV fit at 1, 4, 7, 10 features and from them
   the full greedy selection (10 folds, 140 candidates, 9 features + the
   rejected step) as an estimate, and the final fit.

The final pipeline holds the Nystroem features (8 B) and liblinear's copy of
them (16 B per value) at once, ~24 B x samples x components: at the paper's
~1.1e6 balanced training vectors ~28 GB. It is therefore timed, each in a
fresh process that reports its peak memory, at the largest balanced size
within ``--final-gb`` and at half of it, and extrapolated with the measured
exponent; every estimate is labelled as such in the printout.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from imblearn.pipeline import Pipeline
from sklearn.metrics import matthews_corrcoef
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # tests/: synthetic windows

from synthetic import synthetic_windows  # noqa: E402

from kiteguard.analysis.segmentation import DEFAULT_SIGNALS  # noqa: E402
from kiteguard.analysis.selection import (  # noqa: E402
    MahalanobisSMOTE,
    cv_mcc,
    cv_splits,
    rbf_pipeline,
    surrogate_pipeline,
)
from kiteguard.analysis.train import train  # noqa: E402
from kiteguard.fmus.monitor.features import extract  # noqa: E402

FS = 10.0
N = 50  # 5 s at 10 Hz
SIGNALS = [s.name for s in DEFAULT_SIGNALS]
PAPER_UPSET, PAPER_NOMINAL = 4221, 710_000
PAPER_SELECTED = 9  # the paper's ordered list; the greedy loop runs one step more (rejected)
N_SPLITS = 10
N_COMPONENTS = 1000
BYTES_PER_VALUE = 24  # Nystroem features (float64) + liblinear's feature_node copy
T = TypeVar("T")


def timed(f: Callable[..., T], *args: Any, **kwargs: Any) -> tuple[T, float]:
    """(result, wall seconds) of one call."""
    t0 = time.perf_counter()
    out = f(*args, **kwargs)
    return out, time.perf_counter() - t0


def exact_svc(seed: int, n_features: int) -> Pipeline:
    """The final pipeline with exact ``SVC`` in place of Nystroem + LinearSVC (same kernel)."""
    return Pipeline([("smote", MahalanobisSMOTE(random_state=seed, ridge=1e-9)),
                     ("scale", StandardScaler()),
                     ("clf", SVC(C=1.0, gamma=1.0 / n_features, cache_size=1000))])


def power_law(sizes: tuple[float, float], times: tuple[float, float]) -> tuple[float, float]:
    """(a, b) of t = a n^b through two measurements."""
    b = np.log(times[1] / times[0]) / np.log(sizes[1] / sizes[0])
    return times[1] / sizes[1] ** b, float(b)


def final_fit(path: str) -> tuple[float, float, int]:
    """Fit :func:`rbf_pipeline` on the arrays in ``path`` (run in a fresh process).

    Returns fit seconds, the process's peak resident memory in GB and the
    number of balanced training vectors.
    """
    with np.load(path) as data:
        X, y = data["X"], data["y"]
    pipeline, seconds = timed(rbf_pipeline(0, n_components=N_COMPONENTS).fit, X, y)
    n_balanced = len(y) + int(sum(pipeline.named_steps["smote"].sampling_strategy_.values()))
    return seconds, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6, n_balanced


def subsample(args: argparse.Namespace, rows: list[tuple[str, str, str]]) -> list[str]:
    """Part 1: exact SVC vs the Nystroem pipeline on ``--windows``; returns the features."""
    n_upset = round(args.windows * PAPER_UPSET / (PAPER_UPSET + PAPER_NOMINAL))
    windows, y = synthetic_windows(n_upset, args.windows - n_upset, seed=1, n=N,
                                   signals=SIGNALS, ramp=args.ramp)
    with tempfile.TemporaryDirectory() as tmp:
        result = train(windows, y, FS, tmp, n_splits=N_SPLITS, max_features=args.max_features,
                       n_components=N_COMPONENTS, n_jobs=args.jobs, seed=0)
    names, X = extract(windows, FS)
    X = X[:, result.selection.indices]
    held = result.holdout
    fit = np.setdiff1d(np.arange(len(y)), held)
    d = X.shape[1]
    steps = len(result.selection.history) + (result.selection.rejected is not None)
    n_fits = N_SPLITS * sum(len(names) - k for k in range(steps))
    half = fit[np.r_[np.flatnonzero(y[fit] == -1)[::2], np.flatnonzero(y[fit] == 1)[::2]]]
    _, t_half = timed(exact_svc(0, d).fit, X[half], y[half])
    exact, t_exact = timed(exact_svc(0, d).fit, X[fit], y[fit])
    pred_exact, p_exact = timed(exact.predict, X[held])
    pred_nys, p_nys = timed(result.pipeline.predict, X[held])
    n_bal = 2 * int(np.sum(y[fit] == 1))
    print(f"\n1. Subsample: {len(y)} windows ({n_upset} upset, {np.mean(y == -1):.2%}), "
          f"hold-out {len(held)} ({np.sum(y[held] == -1)} upset); fit on {len(fit)} "
          f"-> {n_bal} after SMOTE; {d} selected features: {', '.join(result.selection.names)}")
    print(f"   greedy selection ({N_SPLITS}-fold CV, {n_fits} CV fits, n_jobs={args.jobs}): "
          f"{result.timings['select_s']:.1f} s, {result.timings['select_s'] / n_fits * 1e3:.1f} "
          "ms per CV fit")
    header = f"   {'model':44s} {'fit s':>8s} {'predict s':>10s} {'hold-out MCC':>13s}  size"
    print(header + "\n   " + "-" * (len(header) - 3))
    print(f"   {'exact SVC(rbf)':44s} {t_exact:8.2f} {p_exact:10.3f} "
          f"{matthews_corrcoef(y[held], pred_exact):13.4f}  {exact[-1].n_support_.sum()} "
          "support vectors")
    print(f"   {'Nystroem(1000) + LinearSVC (rbf_pipeline)':44s} {result.timings['fit_s']:8.2f} "
          f"{p_nys:10.3f} {matthews_corrcoef(y[held], pred_nys):13.4f}  {N_COMPONENTS} "
          "components")
    a, b = power_law((n_bal / 2, n_bal), (t_half, t_exact))
    paper_bal = 2 * round(0.8 * PAPER_NOMINAL)
    rows.append(("exact SVC fit, paper scale", f"{paper_bal:.2e} balanced",
                 f"~{a * paper_bal ** b / 3600:.3g} h ESTIMATED: n^{b:.2f} from "
                 f"{t_half:.3g} s / {t_exact:.3g} s at {n_bal // 2} / {n_bal}"))
    return result.selection.names


def paper_scale(args: argparse.Namespace, selected: list[str],
                rows: list[tuple[str, str, str]]) -> None:
    """Part 2: extraction, SMOTE, CV fit, selection estimate and final fit at paper scale."""
    (windows, y), t_gen = timed(synthetic_windows, PAPER_UPSET, PAPER_NOMINAL, seed=2, n=N,
                                signals=SIGNALS, ramp=args.ramp)
    print(f"\n2. Paper scale: generated {len(y)} windows x {len(SIGNALS)} signals in "
          f"{t_gen:.1f} s")
    (names, X), t_feat = timed(extract, windows, FS)
    del windows
    rows.append(("feature extraction (7 signals x 20)", f"{len(y)} windows",
                 f"{t_feat:.3g} s measured ({len(y) / t_feat:.3g} windows/s)"))
    splits = cv_splits(y, N_SPLITS, seed=0)
    train_rows = splits[0][0]
    smote = MahalanobisSMOTE(random_state=0, ridge=1e-9)
    cols = [names.index(f) for f in selected]
    for label, c in ((f"{len(cols)} selected features", cols), ("all 140 features", None)):
        Xf = X[train_rows] if c is None else X[np.ix_(train_rows, c)]
        (X_res, _), t_smote = timed(smote.fit_resample, Xf, y[train_rows])
        rows.append((f"Mahalanobis SMOTE, {label}", f"+{len(X_res) - len(Xf):.3g} synthetic",
                     f"{t_smote:.3g} s measured (one 9/10 training fold)"))
        del X_res, Xf

    ordered = selected + [f for f in names if f not in selected]
    per_fit = {}
    for k in (1, 4, 7, 10):
        cv = ordered[:k]
        Xk = X[:, [names.index(f) for f in cv]]
        _, per_fit[k] = timed(cv_mcc, surrogate_pipeline, Xk, y, splits[:1])
        rows.append((f"surrogate CV fit, {k} features", f"{len(train_rows)} -> "
                     f"{2 * int(np.sum(y[train_rows] == 1)):.3g}", f"{per_fit[k]:.3g} s measured"))
    steps = range(1, PAPER_SELECTED + 2)
    total = sum(N_SPLITS * (len(names) - (k - 1)) * np.interp(k, list(per_fit),
                                                              list(per_fit.values()))
                for k in steps)
    n_fits = sum(N_SPLITS * (len(names) - (k - 1)) for k in steps)
    rows.append(("greedy selection (9 + rejected step)", f"{n_fits} CV fits",
                 f"~{total / 3600:.3g} h ESTIMATED serial (~{total / 3600 / 2:.3g} h on 2 "
                 "cores): measured CV-fit times x number of fits, not run"))

    fit_rows = cv_splits(y, 5, seed=0)[0][0]  # train()'s hold-out split
    nominal, upset = fit_rows[y[fit_rows] == 1], fit_rows[y[fit_rows] == -1]
    paper_bal = 2 * len(nominal)
    budget_bal = min(paper_bal, int(args.final_gb * 1e9 / (BYTES_PER_VALUE * N_COMPONENTS)))
    measured = []
    with tempfile.TemporaryDirectory() as tmp, ProcessPoolExecutor(
            1, mp_context=get_context("spawn")) as pool:
        for n_bal in (budget_bal // 2, budget_bal):
            frac = n_bal / paper_bal
            rows_k = np.r_[upset[:max(6, round(frac * len(upset)))],
                           nominal[:round(frac * len(nominal))]]
            path = f"{tmp}/fit.npz"
            np.savez(path, X=X[np.ix_(rows_k, cols)], y=y[rows_k])
            seconds, peak_gb, n_res = pool.submit(final_fit, path).result()
            measured.append((n_res, seconds))
            rows.append((f"final rbf_pipeline fit, {len(cols)} features", f"{n_res:.3g} balanced",
                         f"{seconds:.3g} s measured, peak {peak_gb:.2g} GB"))
    if budget_bal < paper_bal:
        a, b = power_law(*zip(*measured, strict=True))
        for label, n_bal in (("with the 1/5 hold-out", paper_bal),
                             ("all data (paper)", 2 * PAPER_NOMINAL)):
            rows.append((f"final fit {label}", f"{n_bal:.3g} balanced",
                         f"~{a * n_bal ** b:.3g} s ESTIMATED (n^{b:.2f}), needs "
                         f"~{BYTES_PER_VALUE * n_bal * N_COMPONENTS / 1e9:.0f} GB"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--windows", type=int, default=20_000, help="subsample size")
    parser.add_argument("--max-features", type=int, default=5, help="subsample selection cap")
    parser.add_argument("--ramp", type=float, default=12.0, help="F_t ramp (N per sample)")
    parser.add_argument("--jobs", type=int, default=2, help="n_jobs of the subsample CV")
    parser.add_argument("--final-gb", type=float, default=8.0,
                        help="memory budget for the paper-scale final fit")
    parser.add_argument("--skip-paper", action="store_true", help="part 1 only")
    args = parser.parse_args()
    rows: list[tuple[str, str, str]] = []
    t0 = time.perf_counter()
    selected = subsample(args, rows)
    if not args.skip_paper:
        paper_scale(args, selected, rows)
    print(f"\nFigures ({PAPER_UPSET} upset + {PAPER_NOMINAL} nominal windows at paper scale; "
          f"benchmark wall time {time.perf_counter() - t0:.0f} s)")
    width = max(len(r[0]) for r in rows)
    for what, size, value in rows:
        print(f"  {what:{width}s}  {size:>20s}  {value}")


if __name__ == "__main__":
    main()
