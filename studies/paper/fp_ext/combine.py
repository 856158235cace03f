"""Pr(FP) of the paper's thresholds from the study's 2e4 nominal cycles and fp_ext's 5e4 more.

The two evaluations fly disjoint seeds (1 000 000 .. and 1 020 000 ..) of the same scenario
and predictors, so their false alarms and trials add up. Prints the table and writes
``combined.md`` beside this file.

Usage: python studies/paper/fp_ext/combine.py  (reads studies/paper/evaluate/detection.json
and studies/paper/fp_ext/evaluate/detection.json)
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from kiteguard.analysis.avoidance.paper_reference import row as paper_row
from kiteguard.analysis.avoidance.ranking import check_rows, confidence_interval

HERE = Path(__file__).resolve().parent
PARTS = (HERE.parent / "evaluate" / "detection.json", HERE / "evaluate" / "detection.json")


def main() -> str:
    tables = [{r["predictor"]: r for r in check_rows(json.loads(p.read_text())["predictors"])}
              for p in PARTS]
    lines = ["| predictor | false alarms / cycles, study | fp_ext | together | Pr(FP) (95 %) "
             "| c.o.v. | paper |", "|---|---|---|---|---|---|---|"]
    for name, first in tables[0].items():
        if first["kind"] != "threshold" or name not in tables[1]:
            continue
        parts = [(r["n_false_alarms"], r["n_fp_trials"]) for r in (first, tables[1][name])]
        k, n = sum(p[0] for p in parts), sum(p[1] for p in parts)
        low, high = confidence_interval(k, n)
        cov = f"{math.sqrt((1 - k / n) / k):.2f}" if k else "-"
        paper = paper_row(first["paper"])["pr_fp"]
        lines.append(f"| {name} | {parts[0][0]} / {parts[0][1]} | {parts[1][0]} / {parts[1][1]} "
                     f"| {k} / {n} | {100 * k / n:.4f} % ({100 * low:.4f}-{100 * high:.4f}) "
                     f"| {cov} | {100 * paper:g} % |")
    text = "\n".join(lines) + "\n"
    (HERE / "combined.md").write_text(text)
    return text


if __name__ == "__main__":
    print(main(), end="")
