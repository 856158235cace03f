"""Summarise a model trained with ``--selection-cv balanced`` beside studies/paper/model.

Writes OUT/training.json (the model's ``training`` header without the arrays, plus the
hold-out MCC re-weighted to equal classes, the prevalence of the balanced CV's test folds)
and copies features.md and selection.png. Usage: python summarise.py MODEL_DIR OUT
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

from kiteguard.analysis.prediction.surrogate import mcc


def mcc_at_equal_classes(tp: int, fn: int, fp: int, tn: int) -> float:
    """The MCC of the same hit and false-alarm rates with as many upsets as nominal windows."""
    tpr, fpr = tp / (tp + fn), fp / (fp + tn)
    return float(mcc(tpr, 1.0 - tpr, fpr, 1.0 - fpr))


def main(model_dir: Path, out: Path) -> None:
    out = out.resolve()
    training = json.loads((model_dir / "model.json").read_text())["training"]
    (tp, fn), (fp, tn) = training["holdout"]["confusion"]
    reference = json.loads((out.parent / "model" / "train.json").read_text())
    c = reference["holdout_confusion"]
    summary = {
        "training": training,
        "holdout_mcc_at_equal_classes": mcc_at_equal_classes(tp, fn, fp, tn),
        "real_reading": {
            "model": "../model/train.json",
            "cv_mcc": reference["features"][-1]["cv_mcc"],
            "holdout_mcc": reference["holdout_mcc"],
            "holdout_mcc_at_equal_classes": mcc_at_equal_classes(c["tp"], c["fn"], c["fp"],
                                                                 c["tn"]),
        },
    }
    (out / "training.json").write_text(json.dumps(summary, indent=1) + "\n")
    for name in ("features.md", "selection.png"):
        shutil.copy(model_dir / name, out / name)


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
