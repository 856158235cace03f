"""The paper's own detection results and loss inputs, the "paper" column of every ranking.

Rapp & Schmehl, Table up_det_p ("Upset detection performance"): Pr(FP) per
pumping cycle and Pr(not prevented | rupture) of the five thresholds
F_t > F_t,set (1 + q) and the SVM, estimated from 20 803 Monte Carlo cycles
without rupture and 764 replayed ruptures (Sec. "Results"); Table param_ranges:
the loss inputs (:class:`~.loss.LossParameters`' defaults). The rows are in the
detection-table format of :mod:`.ranking`, as printed (percentages to 0.01 %,
so "0 %" is fewer than about one false alarm in 20 803 cycles), plus the
"no predictor" row every ranking adds.
"""

from __future__ import annotations

from typing import Any

from .loss import LossParameters

N_FP_TRIALS = 20803
"""Monte Carlo cycles without rupture the paper counted false alarms in."""
N_FN_TRIALS = 764
"""Rupture flights the paper replayed with each predictor."""

NO_PREDICTOR = "no predictor"


def threshold_name(margin: float) -> str:
    """Name of the threshold predictor F_t > F_t,set (1 + q), e.g. ``F_t,set+8%``."""
    return f"F_t,set+{100 * margin:g}%"


def _row(predictor: str, kind: str, pr_fp: float, pr_fn: float,
         margin: float | None = None) -> dict[str, Any]:
    row = {"predictor": predictor, "kind": kind, "pr_fp": pr_fp, "pr_fn": pr_fn,
           "n_fp_trials": N_FP_TRIALS, "n_fn_trials": N_FN_TRIALS}
    return row if margin is None else {**row, "margin": margin}


DETECTION: list[dict[str, Any]] = [
    *(_row(threshold_name(q), "threshold", fp, fn, q) for q, fp, fn in (
        (0.08, 0.0048, 0.0), (0.10, 0.0013, 0.0), (0.12, 0.0004, 0.0026),
        (0.14, 0.0001, 0.0144), (0.16, 0.0, 0.0720))),
    _row("SVM", "svm", 0.0, 0.0079),
    {"predictor": NO_PREDICTOR, "kind": "none", "pr_fp": 0.0, "pr_fn": 1.0,
     "n_fp_trials": None, "n_fn_trials": None},
]
"""Table up_det_p as detection-table rows, then "no predictor" (exact, no trials)."""

LOSS_PARAMETERS = LossParameters()
"""Table param_ranges: P_em 0.4 kW, P_pc 3.9 kW, t_pc 2.5 min, p_f 2e-7; E_misc 0."""


def row(predictor: str) -> dict[str, Any]:
    """The paper's row of ``predictor`` (KeyError when the paper has none)."""
    for r in DETECTION:
        if r["predictor"] == predictor:
            return r
    raise KeyError(f"the paper has no predictor {predictor!r}; it has "
                   f"{[r['predictor'] for r in DETECTION]}")

TRAINING_RUPTURES = 4221
"""Tether ruptures the paper's training subset simulation produced (Sec. "Setup")."""
TRAINING_CYCLES = 30_000
"""Pumping cycles simulated in that one subset simulation."""
TRAINING_WINDOWS = 710_000
"""Windows without rupture cut from those cycles."""
PEAK_Q99_MARGIN = 0.07
"""The 0.99 quantile of the nominal cycle's peak F_t is F_t,set (1 + 0.07) (Sec. "Setup")."""

FEATURES: list[tuple[str, float]] = [
    ("crest factor of F_t", 0.960),
    ("time-reversal asymmetry of e_p, tau = 1 s", 0.983),
    ("maximum slope of F_t", 0.992),
    ("mean of F_t", 0.9935),
    ("maximum amplitude above 1 Hz of alpha", 0.9951),
    ("median amplitude of F_t", 0.9957),
    ("minimum of alpha", 0.9959),
    ("variance of a_z_tau", 0.9965),
    ("variance of F_t", 0.9965),
]
"""Table featue_table: the selected features in order with the cumulative MCC. The paper
prints the MCC ten times too large (9.60 ... 9.965; an MCC is at most 1)."""
