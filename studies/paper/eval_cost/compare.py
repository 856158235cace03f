"""Whether the evaluation flown again (run.sh) flew the paper study's flights, run for run.

Compares every journal of the two evaluation folders (``<predictor>/fn`` and ``/fp``
``records.jsonl``): the same runs, and each run's record the same but for its wall time.
Prints what differs (nothing, when the flights are the same), the detection tables'
equality, and the sum of the runs' wall times per part in both, which says where the time
went. Writes ``compare.json`` beside this file.

Usage: python studies/paper/eval_cost/compare.py [RAW]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
IGNORED = ("wall_time_s",)  # a run's own clock: the only field that may differ


def _journal(path: Path) -> dict[int, dict]:
    records = {}
    for line in path.read_text().splitlines():
        record = json.loads(line)
        records[record["id"]] = record
    return records


def _without_clock(record: dict) -> dict:
    run = {k: v for k, v in (record.get("run") or {}).items() if k not in IGNORED}
    return {**record, "run": run}


MODEL_PATH = "components.monitor.parameters.model_path="  # relative to each folder: differs


def _detection(folder: Path) -> list[dict]:
    """The detection table's rows, without the SVM model's path (relative to the folder)."""
    rows = json.loads((folder / "detection.json").read_text())["predictors"]
    return [{**r, "overrides": [o for o in r["overrides"] if not o.startswith(MODEL_PATH)]}
            for r in rows]


def compare(old: Path, new: Path) -> dict:
    parts = {}
    for journal in sorted(old.glob("*/*/records.jsonl")):
        part = journal.parent.relative_to(old).as_posix()
        before, after = _journal(journal), _journal(new / part / "records.jsonl")
        differing = [i for i in before if i in after
                     and _without_clock(before[i]) != _without_clock(after[i])]
        parts[part] = {
            "runs": len(before), "runs_again": len(after),
            "missing": sorted(set(before) - set(after))[:10],
            "extra": sorted(set(after) - set(before))[:10],
            "differing": differing[:10], "n_differing": len(differing),
            "wall_s_sum": {"study": round(sum(r["run"]["wall_time_s"] for r in before.values()
                                              if r.get("run")), 1),
                           "again": round(sum(r["run"]["wall_time_s"] for r in after.values()
                                              if r.get("run")), 1)},
        }
    same = all(p["runs"] == p["runs_again"] and not p["n_differing"] for p in parts.values())
    return {"same_flights": same,
            "same_detection_table": _detection(old) == _detection(new), "parts": parts}


def main() -> None:
    raw = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("/work/studies-raw/paper_scale")
    result = compare(raw / "study" / "evaluate", raw / "eval_cost" / "evaluate")
    (HERE / "compare.json").write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps({k: v for k, v in result.items() if k != "parts"}))
    for part, p in result["parts"].items():
        print(f"{part:24s} {p['runs']:6d} runs, {p['runs_again']:6d} again, "
              f"{p['n_differing']} differ; wall sum {p['wall_s_sum']}")


if __name__ == "__main__":
    main()
