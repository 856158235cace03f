"""Train the SVM upset predictor and write the monitor's model file (paper step B).

Pipeline: window features (``fmus/monitor/features.py``, the code the
monitor runs online) -> a stratified hold-out split (by run when runs are
known) -> greedy forward selection
(:func:`~kiteguard.analysis.selection.forward_select`: stratified 10-fold CV,
folds grouped by run when runs are known, each training fold balanced once by
Mahalanobis SMOTE, a ridge least-squares classifier per candidate, mean MCC,
relative-gain stop) -> the final predictor on the selected features.

The final model is :func:`~kiteguard.analysis.selection.rbf_pipeline`:
Mahalanobis SMOTE -> StandardScaler -> Nystroem map of the RBF kernel ->
LinearSVC, an approximate RBF SVM. It is final rather than exact ``SVC``
because its fit time grows about linearly with the balanced vectors (n^1.1)
where exact ``SVC`` grows as n^1.8-n^3 with the number of support vectors,
at the same hold-out MCC (tests/benchmarks/bench_svm_scale.py). Its memory is
~24 B per vector and component (Nystroem features plus liblinear's copy):
~27 GB for the paper's ~1.1e6 balanced training vectors with 1000
components; :func:`train` checks this against the available memory before
it starts and names the largest number of components that fits.
SMOTE is a pipeline step, so it only resamples the training data passed to
``fit``; data held out for testing is never resampled. The fitted decision is
then shifted so that its zero cut is the one of largest MCC on the real
training windows (:func:`move_cut_to_best_mcc`), the rule the selection
scored candidates with: the SVM's own cut, fitted on balanced classes, flags
too many nominal windows at the real class ratio.

Hold-out: the first of ``holdout_folds`` (5) stratified folds is split off
before selection; selection and the final fit only see the rest, so the
confusion matrix and MCC on it are an honest estimate for unseen runs. (CV
predictions of the selection folds would not be: the selection chose the
features by their score on exactly those folds.) The written model is the one
evaluated, i.e. fitted on 4/5 of the windows.

The model file (:mod:`kiteguard.fmus.monitor.svm`) holds everything the
monitor needs to reproduce the decision values with numpy alone; the report
files beside it (:mod:`.train_report`) show the ordered feature list, the
selection's convergence and the hold-out confusion matrix.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from datetime import datetime, timezone
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np
from imblearn.pipeline import Pipeline
from sklearn.metrics import confusion_matrix, matthews_corrcoef

from kiteguard.fmus.monitor.features import DEFAULT_F_HIGH, DEFAULT_TAUS, extract
from kiteguard.fmus.monitor.svm import SvmModel, load_model, save_model

from .segmentation import DEFAULT_SIGNALS, Segmentation, Signal, segment_runs, study_upset
from .selection import Selection, cv_splits, forward_select, rbf_pipeline
from .surrogate import best_threshold
from .train_report import LABELS, write_report

__all__ = ["TrainResult", "export", "load_model", "main_train", "result_csvs", "train",
           "train_study"]

MODEL_FILE = "model.json"
BYTES_PER_VALUE = 24  # the final fit holds the Nystroem features (8 B) and liblinear's copy (16 B)


def available_memory() -> float | None:
    """Bytes of memory available to a new allocation (Linux MemAvailable), None if unknown."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def check_final_fit_memory(n_balanced: int, n_components: int,
                           limit: float | None) -> None:
    """Raise before any work if the final fit would need more than ``limit`` bytes."""
    need = BYTES_PER_VALUE * n_balanced * min(n_components, n_balanced)
    if limit is not None and need > limit:
        fits = int(limit // (BYTES_PER_VALUE * n_balanced))
        raise MemoryError(
            f"the final fit on {n_balanced} balanced vectors with {n_components} Nystroem "
            f"components needs about {need / 1e9:.1f} GB ({BYTES_PER_VALUE} B per vector and "
            f"component), more than the {limit / 1e9:.1f} GB available: give fewer components "
            f"(--components, at most {fits} here) or use a larger machine")


@dataclass
class TrainResult:
    """What :func:`train` made: model file, numpy model, fitted pipeline, selection, report.

    ``holdout``: indices of the held-out windows (never used for selection or
    fit); ``confusion``: the pipeline's confusion matrix on them (rows true,
    columns predicted, labels -1, +1); ``report``: the report files by kind.
    """

    path: Path
    model: SvmModel
    pipeline: Pipeline
    selection: Selection
    timings: dict[str, float]
    holdout: np.ndarray
    confusion: np.ndarray
    report: dict[str, Path]


def export(pipeline: Pipeline, signals: Sequence[str], sample_rate: float, window_len: int,
           taus: Sequence[int], f_high: float, features: Sequence[str],
           header: Mapping[str, Any] | None = None) -> SvmModel:
    """Numpy model of a fitted :func:`rbf_pipeline` (scaler, Nystroem, LinearSVC arrays)."""
    scale, nystroem, clf = (pipeline.named_steps[k] for k in ("scale", "map", "clf"))
    if list(clf.classes_) != [-1, 1]:
        raise ValueError(f"labels must be -1 (upset) and +1 (nominal), got {clf.classes_}")
    gamma = nystroem.gamma if nystroem.gamma is not None else 1.0 / scale.n_features_in_
    return SvmModel(
        signals=list(signals), sample_rate=float(sample_rate), window_len=int(window_len),
        taus=[int(t) for t in taus], f_high=float(f_high), features=list(features),
        mean=np.asarray(scale.mean_, dtype=float), scale=np.asarray(scale.scale_, dtype=float),
        components=np.asarray(nystroem.components_, dtype=float),
        normalization=np.asarray(nystroem.normalization_, dtype=float), gamma=float(gamma),
        coef=np.asarray(clf.coef_[0], dtype=float), intercept=float(clf.intercept_[0]),
        header=dict(header or {}))


def move_cut_to_best_mcc(pipeline: Pipeline, X: np.ndarray, y: np.ndarray) -> float:
    """Shift a fitted :func:`rbf_pipeline`'s decision so that 0 is its best-MCC cut on (X, y).

    SMOTE trains the SVM on balanced classes, so its zero cut balances the
    errors of a 50/50 mix; at the real class ratio (~1 upset in 170 windows)
    that flags many nominal windows. The cut of largest MCC on the real
    training rows (:func:`~.surrogate.best_threshold`, the rule the feature
    selection scored its candidates with) is subtracted from the intercept,
    so ``predict``, the exported model and the monitor all use it. Returns
    the offset; 0 (no shift) when no cut beats flagging nothing or everything.
    """
    clf = pipeline.named_steps["clf"]
    offset = float(best_threshold(pipeline.decision_function(X), y == clf.classes_[1]))
    if not np.isfinite(offset):
        return 0.0
    clf.intercept_ = clf.intercept_ - offset
    return offset


def train(windows_by_signal: Mapping[str, np.ndarray], labels: np.ndarray, fs: float,
          out_dir: str | Path, *, groups: np.ndarray | None = None,
          taus: Sequence[int] = DEFAULT_TAUS, f_high: float = DEFAULT_F_HIGH,
          n_splits: int = 10, rel_tol: float = 1e-4, max_features: int | None = None,
          n_components: int = 1000, gamma: float | None = None, C: float = 1.0,
          holdout_folds: int = 5, seed: int = 0, n_jobs: int | None = None,
          memory_limit: float | None = None,
          metadata: Mapping[str, Any] | None = None) -> TrainResult:
    """Hold out 1 / ``holdout_folds`` of the windows, select features and fit on the rest.

    Writes ``out_dir/model.json`` (+ ``.npz``) and the report files. The
    header's ``training.holdout`` holds the hold-out counts, confusion
    matrix and MCC. ``windows_by_signal``: signal -> (n_windows, window_len)
    at ``fs`` Hz; ``labels``: -1 upset, +1 nominal; ``groups``: run of each
    window (hold-out and CV folds keep runs whole). ``seed`` drives the
    hold-out, the CV folds, SMOTE and Nystroem. ``metadata`` is stored in
    the header's ``training`` entry. ``memory_limit``: bytes the final fit may
    use, checked before any work (None: the memory available now; math.inf:
    no check).
    """
    y = np.asarray(labels)
    window_lens = {np.shape(w)[1] for w in windows_by_signal.values()}
    if len(window_lens) != 1:
        raise ValueError(f"signals have different window lengths: {sorted(window_lens)}")
    timings: dict[str, float] = {}

    fit_rows, test_rows = cv_splits(y, holdout_folds, seed, groups)[0]
    if not np.any(y[test_rows] == -1):
        raise ValueError("the hold-out has no upset window: give more upset runs or fewer "
                         "hold-out folds")
    y_fit = y[fit_rows]
    check_final_fit_memory(2 * int(max(np.sum(y_fit == -1), np.sum(y_fit == 1))), n_components,
                           available_memory() if memory_limit is None else memory_limit)

    t0 = time.perf_counter()
    names, X = extract(windows_by_signal, fs, taus, f_high)
    timings["features_s"] = time.perf_counter() - t0
    X_fit = X[fit_rows]
    fit_groups = None if groups is None else np.asarray(groups)[fit_rows]

    t0 = time.perf_counter()
    selection = forward_select(X_fit, y_fit, names, n_splits=n_splits, rel_tol=rel_tol,
                               max_features=max_features, seed=seed, groups=fit_groups,
                               n_jobs=n_jobs)
    timings["select_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    pipeline = rbf_pipeline(seed, gamma=gamma, n_components=n_components, C=C)
    X_selected = X_fit[:, selection.indices]
    pipeline.fit(X_selected, y_fit)
    offset = move_cut_to_best_mcc(pipeline, X_selected, y_fit)
    timings["fit_s"] = time.perf_counter() - t0

    y_test = y[test_rows]
    predicted = pipeline.predict(X[np.ix_(test_rows, selection.indices)])
    confusion = confusion_matrix(y_test, predicted, labels=list(LABELS))
    holdout_mcc = float(matthews_corrcoef(y_test, predicted))
    smote = pipeline.named_steps["smote"]
    training = {
        "n_windows": {"upset": int(np.sum(y == -1)), "nominal": int(np.sum(y == 1))},
        "n_synthetic": int(sum(smote.sampling_strategy_.values())),
        "n_runs": None if groups is None else int(len(np.unique(groups))),
        "holdout": {
            "split": f"first of {holdout_folds} stratified folds"
                     + ("" if groups is None else ", runs kept whole")
                     + ", split off before selection, used for neither selection nor fit",
            "n_windows": {"upset": int(np.sum(y_test == -1)),
                          "nominal": int(np.sum(y_test == 1))},
            "labels": list(LABELS),
            "confusion": confusion.tolist(),
            "confusion_layout": "rows true, columns predicted, in the order of labels",
            "mcc": holdout_mcc,
        },
        "selection": {
            "surrogate": "per fold, once: StandardScaler -> MahalanobisSMOTE (all candidate "
                         "features) -> StandardScaler; per candidate: ridge least-squares "
                         "direction (alpha 1), threshold of largest training-row MCC",
            "n_splits": n_splits, "rel_tol": rel_tol, "max_features": max_features,
            "history": [asdict(s) for s in selection.history],
            "rejected": None if selection.rejected is None else asdict(selection.rejected),
        },
        "final": {"model": "MahalanobisSMOTE -> StandardScaler -> Nystroem(rbf) -> LinearSVC",
                  "n_components": int(pipeline.named_steps["map"].components_.shape[0]),
                  "C": C, "seed": seed, "decision_offset": offset,
                  "decision_offset_rule": "subtracted from the LinearSVC intercept: the cut "
                                          "of largest MCC on the real (not synthetic) "
                                          "training windows"},
        "timings": timings,
        **dict(metadata or {}),
    }
    header = {"kiteguard_version": version("kiteguard"),
              "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
              "training": training}
    model = export(pipeline, list(windows_by_signal), fs, window_lens.pop(), taus, f_high,
                   selection.names, header)
    path = save_model(model, Path(out_dir) / MODEL_FILE)
    report = write_report(selection, confusion, out_dir,
                          title=f"final model on {len(test_rows)} held-out windows, "
                                f"MCC {holdout_mcc:.4f}")
    return TrainResult(path, load_model(path), pipeline, selection, timings, test_rows,
                       confusion, report)


def result_csvs(runs: Sequence[str | Path]) -> list[Path]:
    """Result CSVs (``.csv``, ``.csv.gz``): each path as given, each folder searched recursively."""
    paths: list[Path] = []
    for run in runs:
        run = Path(run)
        if run.is_dir():
            paths.extend(sorted([*run.rglob("*.csv"), *run.rglob("*.csv.gz")]))
        elif run.is_file():
            paths.append(run)
        else:
            raise FileNotFoundError(f"no such run CSV or folder: {run}")
    if not paths:
        raise ValueError(f"no result CSVs in {[str(r) for r in runs]}")
    return paths


def train_study(runs: Sequence[str | Path], out_dir: str | Path,
                seg: Segmentation | None = None,
                signals: Sequence[Signal] = DEFAULT_SIGNALS, **kwargs: Any) -> TrainResult:
    """Segment result CSVs (files or folders of them) and :func:`train` on the windows.

    CV folds are grouped by run, so overlapping windows of one run never
    straddle train and test. ``seg`` None: the paper's segmentation, labelled by the
    upset of the study the first folder holds (:func:`~.segmentation.study_upset`), else
    by 2 kN of the tether force at the aircraft. ``kwargs`` go to :func:`train`.
    """
    if seg is None:
        upset = next((u for u in map(study_upset, runs) if u is not None), None)
        seg = Segmentation() if upset is None else Segmentation(upset_column=upset[0],
                                                                upset_limit=upset[1])
    paths = result_csvs(runs)
    t0 = time.perf_counter()
    segments = segment_runs(paths, seg, signals)
    segment_s = time.perf_counter() - t0
    metadata = {"segmentation": asdict(seg), "n_csv": len(paths), "segment_s": segment_s,
                **kwargs.pop("metadata", {})}
    return train(segments.windows, segments.labels, segments.sample_rate, out_dir,
                 groups=segments.run, metadata=metadata, **kwargs)


def main_train(study_dir: str | Path, out_dir: str | Path, n_components: int = 1000,
               n_jobs: int | None = None, window: float | None = None,
               window_shift: float | None = None, reaction_shift: float | None = None,
               upset_signal: str | None = None, upset_limit: float | None = None) -> int:
    """``kiteguard train STUDY_DIR --out MODEL_DIR``: train on every CSV under STUDY_DIR.

    The runs are labelled by the upset the study counted (its signal and limit, from its
    ``summary.json`` or ``campaign.json``) unless ``upset_signal`` / ``upset_limit`` say
    otherwise; the window, its shift Delta T_s and the reaction shift Delta T_r default to
    :class:`~.segmentation.Segmentation`'s. Prints the selected features with their CV MCC,
    the hold-out confusion matrix and MCC, and the files written; returns the exit code 0.
    """
    base = Segmentation()
    signal, limit = study_upset(study_dir) or (base.upset_column, base.upset_limit)
    seg = Segmentation(window=base.window if window is None else window,
                       reaction_shift=(base.reaction_shift if reaction_shift is None
                                       else reaction_shift),
                       window_shift=base.window_shift if window_shift is None else window_shift,
                       upset_column=signal if upset_signal is None else upset_signal,
                       upset_limit=limit if upset_limit is None else upset_limit)
    print(f"labels: upset where {seg.upset_column} > {seg.upset_limit:g}; windows of "
          f"{seg.window:g} s every {seg.window_shift:g} s, reaction shift "
          f"{seg.reaction_shift:g} s")
    result = train_study([study_dir], out_dir, seg, n_components=n_components, n_jobs=n_jobs)
    training = result.model.header["training"]
    counts = training["n_windows"]
    print(f"windows: {counts['upset']} upset, {counts['nominal']} nominal "
          f"from {training['n_csv']} runs")
    for i, step in enumerate(result.selection.history, 1):
        print(f"{i:3d}  {step.feature:32s}  CV MCC {step.mcc:.4f}")
    (tp, fn), (fp, tn) = result.confusion
    print(f"hold-out ({len(result.holdout)} windows): upset predicted {tp} / missed {fn}, "
          f"nominal flagged {fp} / passed {tn}, MCC {training['holdout']['mcc']:.4f}")
    print(f"model: {result.path}")
    for path in result.report.values():
        print(f"report: {path}")
    return 0
