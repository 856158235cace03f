"""Exact RBF SVC against the Nystroem pipeline, and step B's costs at the paper's scale.

Run as ``python tests/benchmarks/bench_svm_scale.py [--windows 20000] [--max-features 5]
[--jobs 2] [--components 500] [--skip-paper]``. Data: synthetic 5 s windows at 10 Hz of the
paper's 7 signals (``tests/synthetic.py``: F_t ramps up in upset windows,
``--ramp`` N per sample; everything else is noise) with the paper's class
ratio, 4221 upset to 7.1e5 nominal windows.

1. Subsample (``--windows``): :func:`kiteguard.analysis.prediction.train.train` (hold-out
   split, greedy selection with the ridge surrogate up to
   ``--max-features``, final Nystroem pipeline); then exact
   ``SVC(rbf)`` behind the same SMOTE and scaler, same kernel
   (gamma = 1 / n_features, C = 1), on the same selected features and fit rows,
   scored on the same hold-out, each at its own cut (the SVM's zero, fitted on
   balanced classes) and at the cut of best MCC on the real training rows (what
   ``train`` ships). Exact SVC is also fitted on half the rows to get its
   growth exponent.
   The final pipeline with ``--components`` Nystroem components is refitted on
   the same rows, to show what fewer components cost in MCC.
2. Paper scale (4221 upset + 7.1e5 nominal windows): the whole of
   :func:`~kiteguard.analysis.prediction.train.train` as ``kiteguard train`` runs it
   (hold-out split, feature extraction of 7 signals x 20 features, greedy
   selection with the ridge surrogate on ``--jobs`` threads, final
   Nystroem fit with ``--components``), each stage timed, with the peak
   memory of the process and the hold-out MCC; then Mahalanobis SMOTE alone,
   as the selection runs it (one CV fold, all features) and as the final fit
   does (selected features).

The final pipeline holds the Nystroem features (8 B) and liblinear's copy of
them (16 B per value) at once, ~24 B x samples x components: ~27 GB for the
paper's ~1.14e6 balanced training vectors with 1000 components, more than
this machine's 23 GB; ``train`` refuses up front what does not fit, so part 2
uses ``--components`` (default 500, ~14 GB).
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from imblearn.pipeline import Pipeline
from sklearn.metrics import matthews_corrcoef
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # tests/: synthetic windows

from synthetic import synthetic_windows  # noqa: E402

from kiteguard.analysis.prediction.predictor import BestMccCut, NystroemSVM  # noqa: E402
from kiteguard.analysis.prediction.segmentation import DEFAULT_SIGNALS  # noqa: E402
from kiteguard.analysis.prediction.selection import MahalanobisSMOTE, cv_splits  # noqa: E402
from kiteguard.analysis.prediction.surrogate import best_threshold  # noqa: E402
from kiteguard.analysis.prediction.train import TrainResult, train  # noqa: E402
from kiteguard.fmus.monitor.features import extract  # noqa: E402

FS = 10.0
N = 50  # 5 s at 10 Hz
SIGNALS = [s.name for s in DEFAULT_SIGNALS]
PAPER_UPSET, PAPER_NOMINAL = 4221, 710_000
N_SPLITS = 10
N_COMPONENTS = 1000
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
    n_bal = 2 * int(np.sum(y[fit] == 1))
    print(f"\n1. Subsample: {len(y)} windows ({n_upset} upset, {np.mean(y == -1):.2%}), "
          f"hold-out {len(held)} ({np.sum(y[held] == -1)} upset); fit on {len(fit)} "
          f"-> {n_bal} after SMOTE; {d} selected features: {', '.join(result.selection.names)}")
    print(f"   greedy selection ({N_SPLITS}-fold CV, {n_fits} candidate scores, "
          f"n_jobs={args.jobs}): "
          f"{result.timings['select_s']:.1f} s, {result.timings['select_s'] / n_fits * 1e3:.1f} "
          "ms per candidate")
    header = (f"   {'model':44s} {'fit s':>8s} {'predict s':>10s} {'MCC, own cut':>13s} "
              f"{'MCC, best cut':>14s}  size")
    print(header + "\n   " + "-" * (len(header) - 3))

    def row(label: str, model: Any, t_fit: float, own_cut: float, best_cut: float,
            size: str) -> None:
        """Hold-out MCC at the model's own cut (SVM's zero) and at its best-MCC training cut."""
        decision, t_pred = timed(model.decision_function, X[held])
        own, best = (matthews_corrcoef(y[held], np.where(decision > c, 1, -1))
                     for c in (own_cut, best_cut))
        print(f"   {label:44s} {t_fit:8.2f} {t_pred:10.3f} {own:13.4f} {best:14.4f}  {size}")

    row("exact SVC(rbf)", exact, t_exact, 0.0,
        best_threshold(exact.decision_function(X[fit]), y[fit] == 1),
        f"{exact[-1].n_support_.sum()} support vectors")
    offset = result.model.header["training"]["final"]["decision_offset"]
    row(f"Nystroem({N_COMPONENTS}) + LinearSVC (train's)", result.pipeline[-1],
        result.timings["fit_s"], -offset, 0.0, f"{N_COMPONENTS} components")
    fewer, t_fewer = timed(BestMccCut(NystroemSVM(n_components=args.components)).fit, X[fit],
                           y[fit])
    offset = fewer.offset_
    row(f"Nystroem({args.components}) + LinearSVC", fewer, t_fewer, -offset, 0.0,
        f"{args.components} components")
    a, b = power_law((n_bal / 2, n_bal), (t_half, t_exact))
    paper_bal = 2 * round(0.8 * PAPER_NOMINAL)
    rows.append(("exact SVC fit, paper scale", f"{paper_bal:.2e} balanced",
                 f"~{a * paper_bal ** b / 3600:.3g} h ESTIMATED: n^{b:.2f} from "
                 f"{t_half:.3g} s / {t_exact:.3g} s at {n_bal // 2} / {n_bal}"))
    return result.selection.names


def smote_costs(windows: dict[str, np.ndarray], y: np.ndarray, result: TrainResult
                ) -> list[tuple[str, str, str]]:
    """Mahalanobis SMOTE as the selection runs it (one CV fold, all features) and the final fit."""
    _, X = extract(windows, FS)
    fit = np.setdiff1d(np.arange(len(y)), result.holdout)
    X, y = X[fit], y[fit]
    train_rows, _ = cv_splits(y, N_SPLITS, 0)[0]
    sampler = MahalanobisSMOTE(random_state=0, ridge=1e-9)
    (_, y_fold), t_fold = timed(sampler.fit_resample, X[train_rows], y[train_rows])
    (_, y_all), t_all = timed(sampler.fit_resample, X[:, result.selection.indices], y)
    return [(f"SMOTE of one selection fold, {X.shape[1]} features",
             f"+{len(y_fold) - len(train_rows):.3g} synthetic", f"{t_fold:.3g} s"),
            (f"SMOTE of the final fit, {len(result.selection.indices)} features",
             f"+{len(y_all) - len(y):.3g} synthetic", f"{t_all:.3g} s")]


def paper_scale(args: argparse.Namespace, rows: list[tuple[str, str, str]]) -> None:
    """Part 2: the whole of ``train`` at the paper's size, stage by stage."""
    (windows, y), t_gen = timed(synthetic_windows, PAPER_UPSET, PAPER_NOMINAL, seed=2, n=N,
                                signals=SIGNALS, ramp=args.ramp)
    print(f"\n2. Paper scale: generated {len(y)} windows x {len(SIGNALS)} signals in "
          f"{t_gen:.1f} s; training ...", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        result, total = timed(train, windows, y, FS, tmp, n_splits=N_SPLITS,
                              n_components=args.components, n_jobs=args.jobs, seed=0)
    training = result.model.header["training"]
    timings = training["timings"]
    selection = result.selection
    n_bal = 2 * round(0.8 * PAPER_NOMINAL)
    rows.append(("feature extraction (7 signals x 20)", f"{len(y)} windows",
                 f"{timings['features_s']:.3g} s ({len(y) / timings['features_s']:.3g} "
                 "windows/s)"))
    rows.append((f"greedy selection, {N_SPLITS}-fold, {args.jobs} threads",
                 f"{len(selection.history)} features + 1",
                 f"{timings['select_s']:.3g} s: {', '.join(selection.names)} "
                 f"(CV MCC {selection.history[-1].mcc:.4f})"))
    rows.extend(smote_costs(windows, y, result))
    rows.append((f"final fit, Nystroem({args.components})", f"~{n_bal:.3g} balanced",
                 f"{timings['fit_s']:.3g} s"))
    rows.append(("whole train() incl. hold-out prediction", f"{len(result.holdout)} held out",
                 f"{total:.3g} s, hold-out MCC {training['holdout']['mcc']:.4f}, peak "
                 f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6:.3g} GB"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--windows", type=int, default=20_000, help="subsample size")
    parser.add_argument("--max-features", type=int, default=5, help="subsample selection cap")
    parser.add_argument("--ramp", type=float, default=12.0, help="F_t ramp (N per sample)")
    parser.add_argument("--jobs", type=int, default=2, help="n_jobs of the subsample CV")
    parser.add_argument("--components", type=int, default=500,
                        help="Nystroem components of the paper-scale final fit")
    parser.add_argument("--skip-paper", action="store_true", help="part 1 only")
    args = parser.parse_args()
    rows: list[tuple[str, str, str]] = []
    t0 = time.perf_counter()
    subsample(args, rows)
    if not args.skip_paper:
        paper_scale(args, rows)
    print(f"\nFigures ({PAPER_UPSET} upset + {PAPER_NOMINAL} nominal windows at paper scale; "
          f"benchmark wall time {time.perf_counter() - t0:.0f} s)")
    width = max(len(r[0]) for r in rows)
    for what, size, value in rows:
        print(f"  {what:{width}s}  {size:>20s}  {value}")


if __name__ == "__main__":
    main()
