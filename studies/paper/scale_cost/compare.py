"""Whether one run of the whole `paper` scale (run.sh) made this study's results.

The study's raw folders are gone with the machine that made them; what it committed is here:
every stage's JSON and markdown in `studies/paper`. This compares each of those with the
same file of the new run, field by field, leaving out what a run's clock, machine or
install writes (:data:`CLOCK_KEYS`), and prints the files that differ with their first
differing fields. It also lists the new run's stage wall times. Writes ``compare.json``
beside this file.

Usage: python studies/paper/scale_cost/compare.py NEW_RAW
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
STUDY = HERE.parent
# beside the pipeline, not made by it (each has its own run.sh)
EXTRAS = ("dtr05", "fp_ext", "eval_cost", "ss_cost", "scale_cost", "holdout_errors.json")
# written by a run's clock, machine or install, not by its flights
CLOCK_KEYS = frozenset({
    "wall_time_s", "wall_s", "started", "finished", "resumed", "machine", "platform",
    "processor", "cpus", "memory_GiB", "versions", "n_evaluated_this_session",
    "n_reused_on_resume"})


def _without_clock(value):
    if isinstance(value, dict):
        return {k: _without_clock(v) for k, v in value.items() if k not in CLOCK_KEYS}
    if isinstance(value, list):
        return [_without_clock(v) for v in value]
    return value


def _differences(old, new, path: str = "") -> list[str]:
    """The paths of the fields that differ (a dict's keys, a list's indices)."""
    if isinstance(old, dict) and isinstance(new, dict):
        return [d for k in sorted(set(old) | set(new), key=str)
                for d in (_differences(old[k], new[k], f"{path}/{k}") if k in old and k in new
                          else [f"{path}/{k} ({'only before' if k in old else 'only now'})"])]
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        return [d for i, (a, b) in enumerate(zip(old, new, strict=True))
                for d in _differences(a, b, f"{path}[{i}]")]
    return [] if old == new else [path or "/"]


def _committed() -> list[Path]:
    return sorted(p for p in STUDY.rglob("*") if p.suffix in (".json", ".md")
                  and p.relative_to(STUDY).parts[0] not in EXTRAS and p.name != "README.md")


def compare(raw: Path) -> dict:
    files = {}
    for old in _committed():
        name = old.relative_to(STUDY).as_posix()
        new = raw / name
        if not new.is_file():
            files[name] = ["missing in the new run"]
        elif old.suffix == ".json":
            files[name] = _differences(_without_clock(json.loads(old.read_text())),
                                       _without_clock(json.loads(new.read_text())))
        else:
            files[name] = [] if old.read_text() == new.read_text() else ["text differs"]
    progress = raw / "stages.json"  # written as the stages finish
    stages = json.loads(progress.read_text())["stages"] if progress.is_file() else []
    return {
        "files": len(files), "same": sorted(n for n, d in files.items() if not d),
        "differing": {n: d[:8] + ([f"... {len(d) - 8} more"] if len(d) > 8 else [])
                      for n, d in files.items() if d},
        "stage_wall_s": {s["name"]: s.get("wall_time_s") for s in stages},
        "total_wall_s": round(sum(s.get("wall_time_s") or 0.0 for s in stages), 1),
    }


def main() -> None:
    result = compare(Path(sys.argv[1]))
    (HERE / "compare.json").write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps({k: v for k, v in result.items() if k != "same"}, indent=1))


if __name__ == "__main__":
    main()
