"""Training report files beside the model (paper Table "Ordered feature list", Fig. convergence).

:func:`write_report` writes into the model folder

- ``features.csv`` and ``features.md``: the selected features in the order
  the greedy selection added them, with the cumulative CV mean MCC after each
  and its relative gain (the stop criterion), like the paper's ordered list;
  the markdown file also names the rejected next candidate;
- ``selection.png``: cumulative MCC against the number of features;
- ``confusion.png``: the final model's confusion matrix on the held-out
  windows (counts and row shares; upset = -1 is the positive class).

Figures are pyplot-free ``Figure`` objects on the Agg canvas, so writing
them needs no display and leaves no global figure state.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from ..figures import figure, save
from .selection import Selection, relative_gain

FEATURES_CSV = "features.csv"
FEATURES_MD = "features.md"
SELECTION_PNG = "selection.png"
CONFUSION_PNG = "confusion.png"
LABELS = (-1, 1)
"""Class order of the confusion matrix: rows true, columns predicted."""
CLASS_NAMES = ("upset (-1)", "nominal (+1)")


def feature_table(selection: Selection) -> list[dict[str, Any]]:
    """Rows rank, feature, cumulative MCC, relative gain (None for the first) of the history."""
    rows = []
    for k, step in enumerate(selection.history):
        gain = None if k == 0 else relative_gain(selection.history[k - 1].mcc, step.mcc)
        rows.append({"rank": k + 1, "feature": step.feature, "mcc": step.mcc,
                     "relative_gain": gain})
    return rows


def write_feature_table(selection: Selection, out_dir: str | Path) -> tuple[Path, Path]:
    """``features.csv`` (full precision) and ``features.md`` (the paper's table) in ``out_dir``."""
    out = Path(out_dir)
    rows = feature_table(selection)
    csv_path = out / FEATURES_CSV
    with open(csv_path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["rank", "feature", "mcc", "relative_gain"])
        writer.writeheader()
        writer.writerows({**r, "mcc": repr(r["mcc"]),
                          "relative_gain": "" if r["relative_gain"] is None
                          else repr(r["relative_gain"])} for r in rows)
    lines = ["| # | Feature | Cumulative MCC | Relative gain |", "|---:|---|---:|---:|"]
    lines += [f"| {r['rank']} | `{r['feature']}` | {r['mcc']:.4f} | "
              f"{'' if r['relative_gain'] is None else format(r['relative_gain'], '.2e')} |"
              for r in rows]
    if selection.rejected is not None and selection.history:
        gain = relative_gain(selection.history[-1].mcc, selection.rejected.mcc)
        lines += ["", f"Stopped before `{selection.rejected.feature}`: cumulative MCC "
                      f"{selection.rejected.mcc:.4f}, relative gain {gain:.2e}."]
    md_path = out / FEATURES_MD
    md_path.write_text("\n".join(lines) + "\n")
    return csv_path, md_path


def plot_convergence(selection: Selection, path: str | Path) -> Path:
    """Cumulative CV MCC against the number of selected features; the rejected step hollow."""
    fig = figure(figsize=(7, 4.5), layout="constrained")
    ax = fig.subplots()
    mcc = [s.mcc for s in selection.history]
    k = np.arange(1, len(mcc) + 1)
    ax.plot(k, mcc, "o-", color="C0", label="selected")
    for ki, step in zip(k, selection.history, strict=True):
        ax.annotate(step.feature, (ki, step.mcc), textcoords="offset points", xytext=(4, -10),
                    fontsize=7, rotation=-30)
    if selection.rejected is not None and mcc:
        ax.plot([k[-1], k[-1] + 1], [mcc[-1], selection.rejected.mcc], ":", color="C0")
        ax.plot([k[-1] + 1], [selection.rejected.mcc], "o", mfc="none", color="C0",
                label=f"rejected: {selection.rejected.feature}")
    ax.set_xlabel("number of features")
    ax.set_ylabel("cumulative CV mean MCC")
    ax.set_xticks(np.arange(1, len(mcc) + 1 + (selection.rejected is not None)))
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("Greedy forward feature selection")
    path = Path(path)
    save(fig, path)
    return path


def plot_confusion(matrix: np.ndarray, path: str | Path, title: str = "") -> Path:
    """2x2 confusion matrix (rows true, columns predicted, :data:`LABELS` order) as a PNG."""
    m = np.asarray(matrix)
    share = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
    fig = figure(figsize=(4.8, 4.2), layout="constrained")
    ax = fig.subplots()
    ax.imshow(share, cmap="Blues", vmin=0.0, vmax=1.0)
    for (i, j), count in np.ndenumerate(m):
        ax.text(j, i, f"{count}\n{share[i, j]:.1%}", ha="center", va="center",
                color="white" if share[i, j] > 0.5 else "black")
    ax.set_xticks([0, 1], CLASS_NAMES)
    ax.set_yticks([0, 1], CLASS_NAMES)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title, fontsize=9)
    path = Path(path)
    save(fig, path)
    return path


def write_report(selection: Selection, confusion: np.ndarray, out_dir: str | Path,
                 title: str = "") -> dict[str, Path]:
    """All report files in ``out_dir``: feature table, convergence and confusion figures."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = write_feature_table(selection, out)
    return {"features_csv": csv_path, "features_md": md_path,
            "selection_png": plot_convergence(selection, out / SELECTION_PNG),
            "confusion_png": plot_confusion(confusion, out / CONFUSION_PNG, title)}
