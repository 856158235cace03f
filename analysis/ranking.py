"""Rank upset predictors by their misses, false alarms and loss rate (paper Sec. "Results").

Reads a detection table and writes, beside the paper's figures (Table up_det_p,
Figs. fp_fn_curve and loss_over_downtime), ``ranking.json``, ``ranking.md``,
``fp_fn_curve.png`` and ``loss_over_downtime.png``:

    python -m kiteguard.analysis.ranking TABLE.json --out DIR [--p-f 2e-7] [--p-em 400]
        [--p-pc 3900] [--t-pc 150] [--e-misc 0] [--max-days 90]

Detection table (what ``kiteguard evaluate`` writes): a JSON list, one object per
predictor, with the keys

- ``predictor`` (str, unique): its name; the paper's are ``F_t,set+8%`` ..
  ``F_t,set+16%`` and ``SVM`` (:mod:`.paper_reference`);
- ``pr_fp``: Pr(FP), cycles with a false alarm / nominal cycles flown with the
  predictor in the loop;
- ``pr_fn``: Pr(not prevented | rupture), ruptures that still happened / rupture
  thetas replayed with the predictor and the avoidance in the loop;
- ``n_fp_trials``, ``n_fn_trials``: the nominal cycles and the ruptures these
  come from; ``null`` for a row that is exact by definition;

and optionally ``kind`` (``threshold``, ``svm``, ``none`` or another family's
name; sets the marker), ``margin`` (q of a threshold predictor), ``n_fp`` and
``n_fn`` (the counts; default round(pr x trials)), ``pr_fp_cdf`` (a threshold's
Pr(FP) from Eq. pr_false_pos and the cycle peaks' CDF, shown beside the counted
one), ``p_em`` (the measured P_em of this predictor's false alarms in W: energy
lost per false alarm / t_pc; default the loss parameters') and ``paper`` (the name
of the paper's row to compare with; default the same name). Other keys are kept.
"No predictor" is the row ``pr_fp`` 0, ``pr_fn`` 1 (every rupture happens, nothing
ever triggers); it is added when no row has that name.

The downtime axis runs from 1 h to ``--max-days`` (90 d): a miss is a tether
rupture, so at best an emergency landing, inspection, a new tether and a relaunch
(a day, with spares on site), at worst a damaged aircraft to repair or replace
(weeks to a season). Below a day every predictor's loss is its false-alarm term;
the paper's own ranking changes first at 67 d (+12 % undercuts the SVM,
tests/test_loss.py), so 90 d shows where a long downtime starts to favour fewer
misses over fewer false alarms.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import beta

from . import paper_reference as paper
from .loss import DAY, LossParameters, break_even_downtime, relative_loss

TABLE_DOWNTIMES_DAYS = (1.0, 7.0, 30.0, 90.0)
"""Downtimes (d) the markdown table and the JSON's ranking give L / E_pc at."""
CONFIDENCE = 0.95
REQUIRED = ("predictor", "pr_fp", "pr_fn", "n_fp_trials", "n_fn_trials")


def no_predictor_row() -> dict[str, Any]:
    """The "no predictor" row: nothing ever triggers, every rupture happens."""
    return {"predictor": paper.NO_PREDICTOR, "kind": "none", "pr_fp": 0.0, "pr_fn": 1.0,
            "n_fp_trials": None, "n_fn_trials": None}


def check_rows(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Validated copies of detection-table rows, with "no predictor" appended if missing."""
    out, seen = [], set()
    for i, row in enumerate(rows):
        missing = [k for k in REQUIRED if k not in row]
        if missing:
            raise ValueError(f"detection table row {i} ({row.get('predictor')!r}) lacks "
                             f"{missing}")
        name = row["predictor"]
        if name in seen:
            raise ValueError(f"predictor {name!r} appears twice in the detection table")
        seen.add(name)
        for key in ("pr_fp", "pr_fn", "pr_fp_cdf"):
            if key in row and row[key] is not None and not 0.0 <= row[key] <= 1.0:
                raise ValueError(f"{name}: {key} = {row[key]} is no probability")
        out.append(dict(row))
    if paper.NO_PREDICTOR not in seen:
        out.append(no_predictor_row())
    return out


def confidence_interval(k: int, n: int | None, level: float = CONFIDENCE
                        ) -> list[float] | None:
    """Clopper-Pearson interval of a binomial probability from k of n (None without trials)."""
    if n is None or n <= 0:
        return None
    a = (1.0 - level) / 2
    low = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    high = 1.0 if k == n else float(beta.ppf(1 - a, k + 1, n - k))
    return [low, high]


def _count(row: dict[str, Any], key: str) -> int | None:
    trials = row[f"n_{key}_trials"]
    if trials is None:
        return None
    return int(row.get(f"n_{key}", round(row[f"pr_{key}"] * trials)))


def row_params(row: dict[str, Any], params: LossParameters) -> LossParameters:
    """The loss parameters of one predictor: its own measured P_em if it has one."""
    p_em = row.get("p_em")
    return params if p_em is None else replace(params, P_em=float(p_em))


def first_place(rows: Sequence[dict[str, Any]], params: LossParameters,
                days: np.ndarray) -> list[dict[str, Any]]:
    """Which predictor loses least over ``days``: spans with exact break-even edges.

    The best row is found on the grid; where it changes between two grid points
    the edge is the exact :func:`~.loss.break_even_downtime` of the two.
    """
    losses = np.array([relative_loss(r["pr_fp"], r["pr_fn"], days * DAY, row_params(r, params))
                       for r in rows])
    best = np.argmin(losses, axis=0)
    spans, start = [], float(days[0])
    for k in range(1, len(days) + 1):
        if k < len(days) and best[k] == best[k - 1]:
            continue
        a = rows[best[k - 1]]
        if k == len(days):
            end = float(days[-1])
        else:
            b = rows[best[k]]
            # equal P_em (the usual case): the exact edge; else the grid's
            edge = (break_even_downtime((a["pr_fp"], a["pr_fn"]), (b["pr_fp"], b["pr_fn"]),
                                        row_params(a, params)) / DAY
                    if row_params(a, params) == row_params(b, params) else math.inf)
            end = edge if days[k - 1] <= edge <= days[k] else float(days[k])
        spans.append({"predictor": a["predictor"], "from_days": start, "to_days": end})
        start = end
    return spans


def rank(rows: Sequence[dict[str, Any]], params: LossParameters = paper.LOSS_PARAMETERS,
         max_days: float = 90.0) -> dict[str, Any]:
    """The ranking of a detection table: every row with its intervals, losses and paper row.

    ``params``: the loss inputs (default the paper's; measured ones from a study
    instead); the paper's rows are always evaluated with the paper's inputs.
    """
    rows = check_rows(rows)
    days = np.array(TABLE_DOWNTIMES_DAYS)
    predictors = []
    for row in rows:
        entry = {**row,
                 "pr_fp_ci": confidence_interval(_count(row, "fp") or 0, row["n_fp_trials"]),
                 "pr_fn_ci": confidence_interval(_count(row, "fn") or 0, row["n_fn_trials"]),
                 "relative_loss": relative_loss(row["pr_fp"], row["pr_fn"], days * DAY,
                                                row_params(row, params)).tolist()}
        try:
            ref = paper.row(row.get("paper", row["predictor"]))
        except KeyError:
            ref = None
        entry["paper_row"] = None if ref is None else {
            "predictor": ref["predictor"], "pr_fp": ref["pr_fp"], "pr_fn": ref["pr_fn"],
            "relative_loss": relative_loss(ref["pr_fp"], ref["pr_fn"], days * DAY,
                                           paper.LOSS_PARAMETERS).tolist()}
        predictors.append(entry)
    grid = downtime_grid(max_days)
    return {
        "loss_parameters": asdict(params),
        "paper_loss_parameters": asdict(paper.LOSS_PARAMETERS),
        "confidence": CONFIDENCE,
        "downtimes_days": list(TABLE_DOWNTIMES_DAYS),
        "max_days": max_days,
        "predictors": predictors,
        "order_by_loss": [{"downtime_days": d, "predictors": [
            predictors[i]["predictor"]
            for i in np.argsort([p["relative_loss"][k] for p in predictors], kind="stable")]}
            for k, d in enumerate(TABLE_DOWNTIMES_DAYS)],
        "lowest_loss": first_place(rows, params, grid),
        "paper_lowest_loss": first_place(paper.DETECTION, paper.LOSS_PARAMETERS, grid),
    }


def downtime_grid(max_days: float, n: int = 1000) -> np.ndarray:
    """Delta T_nop (d) of the loss figure: 1 h to ``max_days``."""
    if not max_days > 1 / 24:
        raise ValueError(f"the downtime range must end after 1 h, got {max_days} d")
    return np.linspace(1 / 24, max_days, n)


def _percent(p: float | None, digits: int = 2) -> str:
    return "–" if p is None else f"{100 * p:.{digits}f} %"


def _ci(ci: list[float] | None) -> str:
    return "" if ci is None else f" ({100 * ci[0]:.2g}–{100 * ci[1]:.2g})"


def markdown(result: dict[str, Any]) -> str:
    """The ranking as markdown: detection beside the paper's, L / E_pc of both, lowest loss."""
    days = result["downtimes_days"]
    level = f"{100 * result['confidence']:g} %"
    lines = [
        f"Pr(FP) per cycle without rupture and Pr(not prevented | rupture), counted ({level} "
        "Clopper-Pearson interval, in %), beside the paper's (Table up_det_p):", "",
        "| predictor | Pr(FP) | paper | Pr(not prevented \\| rupture) | paper |",
        "|---|---:|---:|---:|---:|",
    ]
    for p in result["predictors"]:
        ref = p["paper_row"]
        fp = _percent(p["pr_fp"]) + _ci(p["pr_fp_ci"])
        if p.get("pr_fp_cdf") is not None:
            fp += f"; Eq. pr_false_pos: {_percent(p['pr_fp_cdf'])}"
        lines.append(f"| {p['predictor']} | {fp} | {_percent(ref and ref['pr_fp'])} | "
                     f"{_percent(p['pr_fn'])}{_ci(p['pr_fn_ci'])} | "
                     f"{_percent(ref and ref['pr_fn'])} |")
    head = "| predictor | " + " | ".join(f"{d:g} d" for d in days) + " |"
    rule = "|---|" + "---:|" * len(days)
    params = result["loss_parameters"]
    lines += ["", "L / E_pc of Eq. (loss) at the downtime Delta T_nop, with p_f {p_f:g}, P_em "
              "{P_em:g} W, P_pc {P_pc:g} W, t_pc {t_pc:g} s, E_misc {E_misc:g} J:".format(**params),
              "", head, rule]
    lines += [f"| {p['predictor']} | " + " | ".join(f"{v:.3g}" for v in p["relative_loss"])
              + " |" for p in result["predictors"]]
    refs = [p["paper_row"] for p in result["predictors"] if p["paper_row"] is not None]
    if refs:
        lines += ["", "The paper's rows with its own inputs (Table param_ranges):", "", head, rule]
        lines += [f"| {r['predictor']} | " + " | ".join(f"{v:.3g}" for v in r["relative_loss"])
                  + " |" for r in refs]
    for key, who in (("lowest_loss", "Lowest loss"), ("paper_lowest_loss", "Paper's lowest")):
        spans = ", ".join(f"{s['predictor']} from {s['from_days']:.3g} to {s['to_days']:.3g} d"
                          for s in result[key])
        lines += ["", f"{who} over 1 h to {result['max_days']:g} d of downtime: {spans}."]
    return "\n".join(lines) + "\n"


_MARKERS = {"threshold": "o", "svm": "*", "none": "s"}
_OTHER_MARKERS = "D^vP<>"


def _marker(kind: str, others: dict[str, str]) -> str:
    if kind in _MARKERS:
        return _MARKERS[kind]
    return others.setdefault(kind, _OTHER_MARKERS[len(others) % len(_OTHER_MARKERS)])


_PALETTE = ("C0", "C1", "C2", "C3", "C4", "C5", "C6", "C8", "C9")  # no grey: the paper's


def _colors(rows: Sequence[dict[str, Any]]) -> dict[str, str]:
    """One colour per predictor, its paper row's in both loss panels ("no predictor" black)."""
    names = [r["predictor"] for r in paper.DETECTION]
    names += [r["predictor"] for r in rows if r.get("paper", r["predictor"]) not in names]
    colors = {name: "k" if name == paper.NO_PREDICTOR else _PALETTE[k % len(_PALETTE)]
              for k, name in enumerate(names)}
    return {**colors, **{r["predictor"]: colors[r.get("paper", r["predictor"])] for r in rows}}


def _thresholds(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    return sorted((r for r in rows if r.get("kind") == "threshold"),
                  key=lambda r: r.get("margin", 0.0))


def fp_fn_figure(result: dict[str, Any], path: Path) -> Path:
    """Fig. fp_fn_curve: Pr(not prevented | rupture) over Pr(FP), ours beside the paper's.

    Thresholds are joined by a line in the order of their margin; the error bars
    are the confidence intervals. "No predictor" (0, 100 %) is left out, as in the
    paper.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_title("predictors in the loop: misses against false alarms")
    rows = [p for p in result["predictors"] if p.get("kind") != "none"]
    refs = [r for r in paper.DETECTION if r["kind"] != "none"]
    line = _thresholds(refs)
    ax.plot([100 * r["pr_fp"] for r in line], [100 * r["pr_fn"] for r in line], color="0.6",
            lw=1, ls="--", zorder=1)
    others: dict[str, str] = {}
    colors = _colors(rows)
    for r in refs:
        ax.scatter(100 * r["pr_fp"], 100 * r["pr_fn"], marker=_marker(r["kind"], others),
                   facecolors="none", edgecolors="0.5", s=60, zorder=2)
    ax.plot([], [], ls="--", marker="o", color="0.5", mfc="none", label="paper (Table up_det_p)")
    line = _thresholds(rows)
    ax.plot([100 * r["pr_fp"] for r in line], [100 * r["pr_fn"] for r in line], color="C0",
            lw=1.5, zorder=3, label="thresholds" if line else None)
    for r in rows:
        x, y = 100 * r["pr_fp"], 100 * r["pr_fn"]
        err = [[abs(x - 100 * c) for c in r["pr_fp_ci"]] if r["pr_fp_ci"] else [0, 0],
               [abs(y - 100 * c) for c in r["pr_fn_ci"]] if r["pr_fn_ci"] else [0, 0]]
        color = "C0" if r.get("kind") == "threshold" else colors[r["predictor"]]
        ax.errorbar(x, y, xerr=np.c_[err[0]], yerr=np.c_[err[1]], fmt="none", ecolor=color,
                    alpha=0.5, lw=1, zorder=3)
        ax.scatter(x, y, marker=_marker(r.get("kind", "other"), others), color=color, s=60,
                   zorder=4, label=None if r.get("kind") == "threshold" else r["predictor"])
        ax.annotate(r["predictor"], (x, y), textcoords="offset points", xytext=(5, 4),
                    fontsize=7)
    ax.set_xlabel("Pr(FP) per cycle without rupture [%]")
    ax.set_ylabel("Pr(not prevented | rupture) [%]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    return path


def loss_figure(result: dict[str, Any], path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    """Fig. loss_over_downtime: L / E_pc against Delta T_nop, the paper's inputs and ours.

    Left: the paper's Table up_det_p and Table param_ranges; right: the detection
    table with the given loss parameters. Log scale: the predictors' losses lie
    two orders of magnitude below "no predictor"'s at long downtimes.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    days = downtime_grid(result["max_days"])
    params = LossParameters(**result["loss_parameters"])
    fig = Figure(figsize=(10.0, 4.4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharey=True)
    panels = ((axes[0], paper.DETECTION, paper.LOSS_PARAMETERS,
               "paper: Table up_det_p, param_ranges"),
              (axes[1], check_rows(rows), params, "this detection table, "
               f"p_f {params.p_f:.2g}, P_em {params.P_em:.3g} W"))
    colors = _colors(rows)
    for ax, table, p, title in panels:
        for r in table:
            y = relative_loss(r["pr_fp"], r["pr_fn"], days * DAY, row_params(r, p))
            ax.plot(days, np.where(y > 0, y, np.nan), lw=1.5, label=r["predictor"],
                    color=colors[r["predictor"]],
                    ls="--" if r["predictor"] == paper.NO_PREDICTOR else "-")
        ax.set_yscale("log")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("downtime after a miss, Delta T_nop [d]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("L / E_pc")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    return path


def write(rows: Sequence[dict[str, Any]], out_dir: str | Path,
          params: LossParameters = paper.LOSS_PARAMETERS,
          max_days: float = 90.0) -> dict[str, Path]:
    """Rank ``rows`` and write ranking.json, ranking.md and the two figures into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = rank(rows, params, max_days)
    paths = {"json": out / "ranking.json", "markdown": out / "ranking.md"}
    paths["json"].write_text(json.dumps(result, indent=1) + "\n")
    paths["markdown"].write_text(markdown(result))
    paths["fp_fn_curve"] = fp_fn_figure(result, out / "fp_fn_curve.png")
    paths["loss_over_downtime"] = loss_figure(result, out / "loss_over_downtime.png", rows)
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m kiteguard.analysis.ranking TABLE.json --out DIR [loss parameters]``."""
    default = LossParameters()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("table", type=Path, help="detection table (JSON list of rows)")
    parser.add_argument("--out", type=Path, required=True, help="folder to write into")
    parser.add_argument("--p-f", type=float, default=default.p_f,
                        help="rupture probability per cycle (default: the paper's 2e-7)")
    parser.add_argument("--p-em", type=float, default=default.P_em,
                        help="power lost over a cycle with a false alarm, W (paper: 400)")
    parser.add_argument("--p-pc", type=float, default=default.P_pc,
                        help="mean pumping-cycle power, W (paper: 3900)")
    parser.add_argument("--t-pc", type=float, default=default.t_pc,
                        help="mean pumping-cycle duration, s (paper: 150)")
    parser.add_argument("--e-misc", type=float, default=default.E_misc,
                        help="further cost of a miss, J (paper: 0)")
    parser.add_argument("--max-days", type=float, default=90.0,
                        help="end of the downtime axis, d (default 90)")
    args = parser.parse_args(argv)
    rows = json.loads(args.table.read_text())
    if not isinstance(rows, list):
        parser.error(f"{args.table}: a detection table is a JSON list of rows")
    params = LossParameters(p_f=args.p_f, P_em=args.p_em, P_pc=args.p_pc, t_pc=args.t_pc,
                            E_misc=args.e_misc)
    for path in write(rows, args.out, params, args.max_days).values():
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
