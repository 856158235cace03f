"""Where the paper-scale SVM's hold-out errors lie: which runs, how far before the upset.

Re-cuts the training study's runs as the training stage did (the model header's
segmentation), splits off the same hold-out (first of 5 stratified folds, runs kept
whole, seed 0), scores its windows with the committed model and checks the confusion
matrix against ``model/train.json``. Then it counts every false alarm by where its
window lies: in a rupture run k windows (k x Delta T_s) before the upset window, or in
a run without a rupture (then with that run's peak F_t and the window's end relative to
the peak); the MCC the hold-out would have without the windows just before an upset, and
without the runs that came within 5 % (2.5 %) of the rating but did not rupture (the near
misses); and how close to the rating the hold-out's runs without a rupture came.

Usage: python studies/paper/holdout_errors.py RAW_STUDY_DIR  (writes holdout_errors.json
beside this file and prints the table).
"""

from __future__ import annotations

import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
from sklearn.metrics import matthews_corrcoef

from kiteguard.analysis.prediction.segmentation import Segmentation, read_csv, segment_runs
from kiteguard.analysis.prediction.selection import cv_splits
from kiteguard.analysis.prediction.train import result_csvs
from kiteguard.fmus.monitor.features import extract
from kiteguard.fmus.monitor.svm import load_model
from kiteguard.orchestrator.upset import Upset

HERE = Path(__file__).resolve().parent


def main(raw: Path) -> dict:
    t0 = time.perf_counter()
    model = load_model(raw / "model" / "model.json")
    training = model.header["training"]
    s = training["segmentation"]
    seg = Segmentation(window=s["window"], reaction_shift=s["reaction_shift"],
                       window_shift=s["window_shift"], upset=Upset(**s["upset"]))
    paths = result_csvs([raw / "train_ss"])
    segments = segment_runs(paths, seg)
    y, run = segments.labels, segments.run
    _, test = cv_splits(y, 5, 0, run)[0]
    signals = model.used_signals()
    names, x = extract({k: segments.windows[k][test] for k in signals}, model.sample_rate,
                       model.taus, model.f_high)
    x = x[:, [names.index(f) for f in model.features]]
    upset_pred = np.asarray(model.decision(x)) < 0
    y_test = y[test]
    confusion = {"tp": int(np.sum(upset_pred & (y_test == -1))),
                 "fn": int(np.sum(~upset_pred & (y_test == -1))),
                 "fp": int(np.sum(upset_pred & (y_test == 1))),
                 "tn": int(np.sum(~upset_pred & (y_test == 1)))}
    stored = json.loads((raw / "model" / "train.json").read_text())["holdout_confusion"]
    if confusion != stored:
        raise SystemExit(f"hold-out confusion {confusion} is not train.json's {stored}")

    # k: windows back from the run's first (latest) window; 0 is the upset window itself
    first_of_run = np.r_[0, np.flatnonzero(np.diff(run)) + 1]
    k = np.arange(len(y)) - np.repeat(first_of_run, np.diff(np.r_[first_of_run, len(y)]))
    rupture_run = np.zeros(int(run.max()) + 1, dtype=bool)
    rupture_run[run[y == -1]] = True
    k_t, rup_t = k[test], rupture_run[run[test]]
    fp = upset_pred & (y_test == 1)
    where = Counter(f"rupture run, k={kk}" if r and kk <= 3 else
                    ("rupture run, k>=4" if r else "run without rupture")
                    for kk, r in zip(k_t[fp], rup_t[fp], strict=True))
    keep = ~(rup_t & (k_t == 1))
    fp_runs = []  # each false alarm's run: its peak F_t and where the window ends from it
    for i in np.flatnonzero(fp):
        cols = read_csv(paths[run[test][i]])
        force = cols[seg.upset.signal]
        fp_runs.append({"csv": paths[run[test][i]].name, "k": int(k_t[i]),
                        "run_peak_N": round(float(force.max()), 1),
                        "window_end_minus_peak_s": round(float(
                            segments.end_time[test][i] - cols["time"][np.argmax(force)]), 2)})
    non_rupture = np.unique(run[test][~rup_t])
    peaks = np.array([read_csv(paths[r])[seg.upset.signal].max() for r in non_rupture])
    pred_label = np.where(upset_pred, -1, 1)

    def mcc_without_runs_above(peak: float) -> float:
        near = np.isin(run[test], non_rupture[peaks >= peak])
        return float(matthews_corrcoef(y_test[~near], pred_label[~near]))
    out = {
        "command": "python studies/paper/holdout_errors.py RAW_STUDY_DIR",
        "holdout_confusion": confusion,
        "holdout_mcc": float(matthews_corrcoef(y_test, pred_label)),
        "window_shift_s": seg.window_shift,
        "n_holdout_runs": int(len(np.unique(run[test]))),
        "n_holdout_rupture_runs": int(np.sum(rupture_run[np.unique(run[test])])),
        "false_alarms_by_place": dict(sorted(where.items())),
        "false_alarm_runs": int(len(np.unique(run[test][fp]))),
        "holdout_mcc_without_k1_of_rupture_runs": float(
            matthews_corrcoef(y_test[keep], pred_label[keep])),
        "n_k1_windows_of_rupture_runs": int(np.sum(~keep)),
        "holdout_mcc_without_near_miss_runs": {
            f"peak >= {lim} N": mcc_without_runs_above(lim) for lim in (1900, 1950)},
        "false_alarm_windows": fp_runs,
        "holdout_runs_without_rupture_by_peak_N": {
            f">= {lim}": int(np.sum(peaks >= lim)) for lim in (1500, 1800, 1900, 1950)},
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    (HERE / "holdout_errors.json").write_text(json.dumps(out, indent=1) + "\n")
    return out


if __name__ == "__main__":
    print(json.dumps(main(Path(sys.argv[1])), indent=1))
