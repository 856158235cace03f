"""Train the SVM upset predictor and write the monitor's model file (paper step B).

:func:`train` is hold-out, fit, write: the first of ``holdout_folds`` (5)
stratified folds (runs kept whole when runs are known) is split off; the
predictor of :func:`~.predictor.make_predictor` (window features -> greedy
forward selection -> Mahalanobis SMOTE, StandardScaler, Nystroem RBF map,
LinearSVC -> the cut of largest MCC on the real training windows) is fitted on
the rest; its confusion matrix on the hold-out is an honest estimate for unseen
runs (CV predictions of the selection folds would not be: the selection chose
the features by their score on exactly those folds). The written model is the
one evaluated, fitted on 4/5 of the windows.

The final SVM is Nystroem + LinearSVC rather than exact ``SVC`` because its fit
time grows about linearly with the balanced vectors (n^1.1) where exact ``SVC``
grows as n^1.8-n^3, at the same hold-out MCC (tests/benchmarks/bench_svm_scale.py).
Its memory is ~24 B per vector and component (Nystroem features plus
liblinear's copy): ~27 GB for the paper's ~1.1e6 balanced training vectors with
1000 components; :func:`train` checks this against the available memory before
it starts and names the largest number of components that fits.

The model file (:mod:`kiteguard.fmus.monitor.svm`) holds everything the
monitor needs to reproduce the decision values (numpy and numba only); the report
files beside it (:mod:`.train_report`) show the ordered feature list, the
selection's convergence and the hold-out confusion matrix.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from datetime import datetime, timezone
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.metrics import confusion_matrix, matthews_corrcoef
from sklearn.pipeline import Pipeline

from kiteguard.fmus.monitor.features import DEFAULT_F_HIGH, DEFAULT_TAUS
from kiteguard.fmus.monitor.svm import SvmModel, load_model, save_model

from . import N_COMPONENTS
from .predictor import export, make_predictor, stack_windows
from .segmentation import DEFAULT_SIGNALS, Segmentation, Signal, segment_runs, study_upset
from .selection import Selection, cv_splits
from .train_report import LABELS, write_report

__all__ = ["TrainResult", "load_model", "result_csvs", "study_segmentation", "train",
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
    """What :func:`train` made: model file, numpy model, fitted predictor, selection, report.

    ``pipeline``: the fitted :func:`~.predictor.make_predictor` (windows in;
    ``pipeline[-1]`` is its SVM with the MCC cut, on the selected features);
    ``holdout``: indices of the held-out windows (never used for selection or
    fit); ``confusion``: the predictor's confusion matrix on them (rows true,
    columns predicted, labels -1, +1); ``timings``: seconds of the feature
    extraction, the selection, the final fit and the whole fit; ``report``: the
    report files by kind.
    """

    path: Path
    model: SvmModel
    pipeline: Pipeline
    selection: Selection
    timings: dict[str, float]
    holdout: np.ndarray
    confusion: np.ndarray
    report: dict[str, Path]


def train(windows_by_signal: Mapping[str, np.ndarray], labels: np.ndarray, fs: float,
          out_dir: str | Path, *, groups: np.ndarray | None = None,
          taus: Sequence[int] = DEFAULT_TAUS, f_high: float = DEFAULT_F_HIGH,
          n_splits: int = 10, rel_tol: float = 1e-4, max_features: int | None = None,
          n_components: int = N_COMPONENTS, gamma: float | None = None, C: float = 1.0,
          holdout_folds: int = 5, seed: int = 0, n_jobs: int | None = None,
          selection_cv: str = "real", memory_limit: float | None = None,
          metadata: Mapping[str, Any] | None = None, progress: bool = False) -> TrainResult:
    """Hold out 1 / ``holdout_folds`` of the windows, select features and fit on the rest.

    Writes ``out_dir/model.json`` (+ ``.npz``) and the report files. The
    header's ``training.holdout`` holds the hold-out counts, confusion
    matrix and MCC. ``windows_by_signal``: signal -> (n_windows, window_len)
    at ``fs`` Hz; ``labels``: -1 upset, +1 nominal; ``groups``: run of each
    window (hold-out and CV folds keep runs whole). ``seed`` drives the
    hold-out, the CV folds, SMOTE and Nystroem. ``selection_cv``: what the
    selection's folds score (``CV_READINGS``: the real windows, runs
    whole, or the SMOTE-balanced set as the paper's text reads); the hold-out is
    real windows either way. ``metadata`` is stored in
    the header's ``training`` entry. ``memory_limit``: bytes the final fit may
    use, checked before any work (None: the memory available now; math.inf:
    no check). ``progress`` shows the feature selection's progress bars.
    """
    y = np.asarray(labels)
    signals = list(windows_by_signal)
    window_lens = {np.shape(w)[1] for w in windows_by_signal.values()}
    if len(window_lens) != 1:
        raise ValueError(f"signals have different window lengths: {sorted(window_lens)}")

    fit_rows, test_rows = cv_splits(y, holdout_folds, seed, groups)[0]
    if not np.any(y[test_rows] == -1):
        raise ValueError("the hold-out has no upset window: give more upset runs or fewer "
                         "hold-out folds")
    y_fit = y[fit_rows]
    check_final_fit_memory(2 * int(max(np.sum(y_fit == -1), np.sum(y_fit == 1))), n_components,
                           available_memory() if memory_limit is None else memory_limit)

    predictor = make_predictor(signals, fs, taus=taus, f_high=f_high, n_splits=n_splits,
                               rel_tol=rel_tol, max_features=max_features,
                               n_components=n_components, gamma=gamma, C=C, seed=seed,
                               n_jobs=n_jobs, selection_cv=selection_cv, verbose=progress)
    t0 = time.perf_counter()
    predictor.fit(stack_windows(windows_by_signal, signals, fit_rows), y_fit,
                  select__groups=None if groups is None else np.asarray(groups)[fit_rows])
    features, select, cut = (predictor.named_steps[k] for k in ("features", "select", "svm"))
    timings = {"features_s": features.fit_time_s_, "select_s": select.fit_time_s_,
               "fit_s": cut.fit_time_s_, "total_fit_s": time.perf_counter() - t0}
    selection = select.selection_

    y_test = y[test_rows]
    predicted = predictor.predict(stack_windows(windows_by_signal, signals, test_rows))
    confusion = confusion_matrix(y_test, predicted, labels=list(LABELS))
    holdout_mcc = float(matthews_corrcoef(y_test, predicted))
    smote = cut.estimator_.pipeline_.named_steps["smote"]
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
            "cv": selection_cv, "n_splits": n_splits, "rel_tol": rel_tol,
            "max_features": max_features,
            "history": [asdict(s) for s in selection.history],
            "rejected": None if selection.rejected is None else asdict(selection.rejected),
        },
        "final": {"model": "MahalanobisSMOTE -> StandardScaler -> Nystroem(rbf) -> LinearSVC",
                  "n_components": int(cut.estimator_.components_.shape[0]),
                  "C": C, "seed": seed, "decision_offset": cut.offset_,
                  "decision_offset_rule": "subtracted from the LinearSVC intercept: the cut "
                                          "of largest MCC on the real (not synthetic) "
                                          "training windows"},
        "timings": timings,
        **dict(metadata or {}),
    }
    header = {"kiteguard_version": version("kiteguard"),
              "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
              "training": training}
    path = save_model(export(predictor, header), Path(out_dir) / MODEL_FILE)
    report = write_report(selection, confusion, out_dir,
                          title=f"final model on {len(test_rows)} held-out windows, "
                                f"MCC {holdout_mcc:.4f}")
    return TrainResult(path, load_model(path), predictor, selection, timings, test_rows,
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
        seg = Segmentation() if upset is None else Segmentation(upset=upset)
    paths = result_csvs(runs)
    t0 = time.perf_counter()
    segments = segment_runs(paths, seg, signals)
    segment_s = time.perf_counter() - t0
    metadata = {"segmentation": asdict(seg), "n_csv": len(paths), "segment_s": segment_s,
                **kwargs.pop("metadata", {})}
    return train(segments.windows, segments.labels, segments.sample_rate, out_dir,
                 groups=segments.run, metadata=metadata, **kwargs)


def study_segmentation(study_dir: str | Path, window: float | None = None,
                       window_shift: float | None = None, reaction_shift: float | None = None,
                       upset_signal: str | None = None,
                       upset_limit: float | None = None) -> Segmentation:
    """How ``kiteguard train`` cuts and labels the runs of the study in ``study_dir``.

    The runs are labelled by the upset the study counted (its signal and limit, from its
    ``summary.json`` or ``campaign.json``) unless ``upset_signal`` / ``upset_limit`` say
    otherwise; the window, its shift Delta T_s and the reaction shift Delta T_r default to
    :class:`~.segmentation.Segmentation`'s.
    """
    base = Segmentation()
    upset = study_upset(study_dir) or base.upset
    if upset_signal is not None:
        upset = replace(upset, signal=upset_signal)
    if upset_limit is not None:
        upset = replace(upset, limit=upset_limit)
    return Segmentation(window=base.window if window is None else window,
                        reaction_shift=(base.reaction_shift if reaction_shift is None
                                        else reaction_shift),
                        window_shift=base.window_shift if window_shift is None else window_shift,
                        upset=upset)
