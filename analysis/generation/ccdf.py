"""The CCDF a study measures, P(g >= x) with its c.o.v., as ``ccdf.json`` and ``ccdf.png``.

One subset-simulation study measures the probability of exceeding every
intermediate threshold, not only the last one: level j's samples, which are
conditional on the previous threshold, give P(g >= x) for x up to the next
(:func:`kiteguard.analysis.generation.subset.ccdf_points`). So one study answers "how
likely is a peak at or above x" for every x up to its last level. A crash
counts as exceeding every x.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..runs.runner import write_json


def write(out: Path, points: list[dict[str, float]], threshold: float, title: str) -> None:
    """Write ``out/ccdf.json`` and the figure ``out/ccdf.png``."""
    write_json(out / "ccdf.json", {"threshold": threshold, "points": points,
                                   "definition": "p = P(g >= x or crash), cov its c.o.v. "
                                                 "(levels uncorrelated)"})
    if any(q["p"] > 0 for q in points):
        figure(out / "ccdf.png", points, threshold, title)


def figure(path: Path, points: list[dict[str, Any]], threshold: float, title: str) -> None:
    """Semilog CCDF with a +-1 c.o.v. band, the level boundaries and the failure threshold."""
    import numpy as np

    from .. import figures

    shown = [q for q in points if q["p"] > 0]  # a log axis has no 0
    x = np.array([q["g"] for q in shown])
    p = np.array([q["p"] for q in shown])
    cov = np.array([q["cov"] if q["cov"] is not None and np.isfinite(q["cov"]) else 0.0
                    for q in shown])
    fig = figures.figure(figsize=(6.4, 4.2))
    ax = fig.subplots()
    ax.fill_between(x, p * np.maximum(1 - cov, 1e-3), p * (1 + cov), color="C0", alpha=0.25,
                    lw=0, label="±1 c.o.v.", step="post")
    ax.step(x, p, where="post", color="C0", label="P(g ≥ x)")
    for j in sorted({q["level"] for q in shown})[1:]:
        ax.axvline(min(q["g"] for q in shown if q["level"] == j), color="0.7", lw=0.6)
    ax.axvline(threshold, color="C3", lw=1.0, ls="--", label="failure threshold")
    ax.set_yscale("log")
    ax.set_xlabel("x (g: max tether force, N, for a scenario)")
    ax.set_ylabel("P(g ≥ x)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    figures.save(fig, path, dpi=120)
