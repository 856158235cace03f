"""Kill a study's process at random moments, resume it, and compare with an uninterrupted run.

Shared by tests/test_runner.py and tests/benchmarks/bench_kills.py (benchmarks put
tests/ on ``sys.path``).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

VOLATILE = ("wall_time_s", "n_reused_on_resume", "n_evaluated_this_session")


def kiteguard(*args: str) -> list[str]:
    """The command line of ``kiteguard ARGS`` in this interpreter."""
    return [sys.executable, "-c", "import sys; from kiteguard.analysis.cli import main; "
            "sys.exit(main())", *args]


def kill_and_resume(command: list[str], out: Path, kills: int, seed: int,
                    step: tuple[int, int], early: float = 0.2) -> dict[str, Any]:
    """Start ``command --out out`` and SIGKILL it ``kills`` times (every start after the
    first with ``--resume``), then let it finish.

    A session is killed once ``records.jsonl`` has grown by a random number of records in
    ``step`` (inclusive), or, with probability ``early``, at a random time in its first
    second (during start-up). Returns the kills that hit a running study, the records after
    each kill and the final exit code.
    """
    rng = np.random.default_rng(seed)
    records = out / "records.jsonl"
    hit, lines = 0, []
    for k in range(kills + 1):
        args = [*command, "--out", str(out), *(["--resume"] if k else [])]
        start = _count(records)
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if k == kills:
            code = proc.wait(timeout=900)
            break
        if rng.random() < early:
            deadline, target = time.monotonic() + rng.uniform(0.0, 1.0), None
        else:
            deadline, target = math.inf, start + int(rng.integers(step[0], step[1] + 1))
        while proc.poll() is None and time.monotonic() < deadline and (
                target is None or _count(records) < target):
            time.sleep(0.005)
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            hit += 1
        proc.wait()
        lines.append(_count(records))
    return {"kills": hit, "records_after_each_kill": lines, "exit_code": code}


def _count(path: Path) -> int:
    return path.read_bytes().count(b"\n") if path.exists() else 0


def records(out: Path) -> list[dict[str, Any]]:
    """The study's records as written, in file order."""
    return [json.loads(line) for line in (out / "records.jsonl").read_text().splitlines()]


def stable(obj: Any) -> Any:
    """``obj`` without the fields that differ between sessions (wall times, resume counts)."""
    if isinstance(obj, dict):
        return {k: stable(v) for k, v in obj.items() if k not in VOLATILE}
    if isinstance(obj, list):
        return [stable(v) for v in obj]
    return obj


def compare(reference: Path, killed: Path, result_file: str) -> dict[str, Any]:
    """Compare two study directories: the result file and every record, by id."""
    ref, got = records(reference), records(killed)
    ids = [r["id"] for r in got]
    by_id = {r["id"]: stable(r) for r in ref}
    return {
        "records": len(got), "unique_ids": len(set(ids)) == len(ids),
        "same_ids": sorted(ids) == sorted(by_id),
        "same_records": all(stable(r) == by_id.get(r["id"]) for r in got),
        "same_result": stable(json.loads((killed / result_file).read_text()))
        == stable(json.loads((reference / result_file).read_text())),
    }


def wait_for_no_sandboxes(before: set[int], timeout: float = 10.0) -> set[int]:
    """Wait until the sandboxes started since ``before`` are gone (they notice a killed
    parent); return those still running."""
    deadline = time.monotonic() + timeout
    while True:
        left = sandboxes() - before
        if not left or time.monotonic() > deadline:
            return left
        time.sleep(0.2)


def sandboxes() -> set[int]:
    """Pids of the running sandbox processes of this user and this interpreter (sandboxes
    start as ``sys.executable -m kiteguard.analysis.runs.sandbox``; another checkout's test run on
    the same machine has its own interpreter and is not counted)."""
    pids = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes()
            state = (entry / "stat").read_text().split()[2]
            uid = (entry / "status").read_text().split("Uid:")[1].split()[0]
        except (OSError, IndexError):
            continue
        if (b"kiteguard.analysis.runs.sandbox" in cmdline and state != "Z"
                and int(uid) == os.getuid()
                and cmdline.split(b"\0")[0] == os.fsencode(sys.executable)):
            pids.add(int(entry.name))
    return pids
