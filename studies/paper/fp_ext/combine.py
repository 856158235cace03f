"""Pr(FP) of the paper's thresholds from the study's 2e4 nominal cycles and fp_ext's parts.

The evaluations fly disjoint seeds (the study 1 000 000 .., ``evaluate`` 5e4 from
1 020 000, ``evaluate2`` 1e5 from 1 070 000, ``evaluate3`` 5e4 from 1 170 000: run.sh) of
the same scenario and predictors, so their false alarms and trials add up. Prints the table
and writes ``combined.md`` beside this file.

Usage: python studies/paper/fp_ext/combine.py  (reads studies/paper/evaluate/detection.json
and studies/paper/fp_ext/evaluate*/detection.json)
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from kiteguard.analysis.avoidance.paper_reference import row as paper_row
from kiteguard.analysis.avoidance.ranking import check_rows, confidence_interval

HERE = Path(__file__).resolve().parent
PARTS = (HERE.parent / "evaluate" / "detection.json",
         *sorted(HERE.glob("evaluate*/detection.json")))


def main() -> str:
    tables = [{r["predictor"]: r for r in check_rows(json.loads(p.read_text())["predictors"])}
              for p in PARTS]
    names = ["study", *(p.parent.name for p in PARTS[1:])]
    lines = [f"| predictor | false alarms / cycles: {' | '.join(names)} | together "
             "| Pr(FP) (95 %) | c.o.v. | paper |", "|---" * (len(names) + 5) + "|"]
    for name, first in tables[0].items():
        if first["kind"] != "threshold" or any(name not in t for t in tables[1:]):
            continue
        parts = [(t[name]["n_false_alarms"], t[name]["n_fp_trials"]) for t in tables]
        k, n = sum(p[0] for p in parts), sum(p[1] for p in parts)
        low, high = confidence_interval(k, n)
        cov = f"{math.sqrt((1 - k / n) / k):.2f}" if k else "-"
        paper = paper_row(first["paper"])["pr_fp"]
        counts = " | ".join(f"{a} / {b}" for a, b in parts)
        lines.append(f"| {name} | {counts} | {k} / {n} | {100 * k / n:.4f} % "
                     f"({100 * low:.4f}-{100 * high:.4f}) | {cov} | {100 * paper:g} % |")
    text = "\n".join(lines) + "\n"
    (HERE / "combined.md").write_text(text)
    return text


if __name__ == "__main__":
    print(main(), end="")
