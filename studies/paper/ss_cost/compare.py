"""Whether a subset simulation flown again (run.sh) is the paper study's, run for run.

Compares the journals (``records.jsonl``: the same runs, each record the same but for its
wall time), the summaries' p_f and levels and, where the runs' data are kept, every 500th
run's CSV (decompressed); prints what differs and the sum of the runs' wall times in both.
Writes ``compare_<study>.json`` beside this file.

Usage: python studies/paper/ss_cost/compare.py [RAW] [test|train]
"""

from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "eval_cost"))

from compare import _journal, _without_clock  # noqa: E402


def compare(old: Path, new: Path) -> dict:
    before, after = _journal(old / "records.jsonl"), _journal(new / "records.jsonl")
    differing = [i for i in before if i in after
                 and _without_clock(before[i]) != _without_clock(after[i])]
    summaries = [json.loads((d / "summary.json").read_text()) for d in (old, new)]
    kept = [r["csv"] for i, r in sorted(before.items()) if i % 500 == 0 and r.get("csv")]
    keys = ("p_f", "cov", "n_levels", "thresholds", "n_evaluations", "n_failure_samples",
            "levels")
    return {
        "same_runs": len(before) == len(after) and not differing,
        "runs": len(before), "runs_again": len(after), "n_differing": len(differing),
        "differing": differing[:10],
        "summary": {k: [s.get(k) for s in summaries] for k in keys},
        "same_summary": all(summaries[0].get(k) == summaries[1].get(k) for k in keys),
        "wall_s_sum": [round(sum(r["run"]["wall_time_s"] for r in j.values() if r.get("run")), 1)
                       for j in (before, after)],
        "csv_checked": len(kept),
        "csv_differing": [name for name in kept if _csv(old, name) != _csv(new, name)],
    }


def _csv(study: Path, name: str) -> bytes:
    """A kept run's data, decompressed (``name`` relative to the study folder)."""
    return gzip.decompress((study / name).read_bytes())


def main() -> None:
    raw = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("/work/studies-raw/paper_scale")
    study = sys.argv[2] if len(sys.argv) > 2 else "test"
    result = compare(raw / "study" / f"{study}_ss", raw / "ss_cost" / f"{study}_ss")
    (HERE / f"compare_{study}.json").write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
