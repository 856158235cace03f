"""Kill an ``ss`` and an ``mc`` study with SIGKILL at random moments and check the result.

Run as ``python tests/benchmarks/bench_kills.py [--kills 20] [--fmu-dir DIR]``. Each study
runs once uninterrupted, then again from scratch with ``--kills`` SIGKILLs (every start
after the first with ``--resume``) at random points (after a random number of new records,
or during start-up). Printed: the kills that hit a running study, whether every record
(by id) and the final summary / campaign statistics equal the uninterrupted study's, each
id exactly once, and that no sandbox process is left behind. The ss study is an analytic
problem with a 10 ms evaluation on two sandbox workers; the mc campaign runs the ``default``
scenario (2 s per run) for 60 seeds on two workers.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kill_harness import (  # noqa: E402
    compare,
    kill_and_resume,
    kiteguard,
    sandboxes,
    wait_for_no_sandboxes,
)


def study(name: str, command: list[str], reference: list[str], result_file: str, kills: int,
          step: tuple[int, int], tmp: Path) -> bool:
    """Run the reference, then the killed study; print and return whether all checks hold."""
    import subprocess

    before = sandboxes()
    subprocess.run([*reference, "--out", str(tmp / f"{name}-reference")], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    started = time.perf_counter()
    result = kill_and_resume(command, tmp / f"{name}-killed", kills, seed=7, step=step)
    check = compare(tmp / f"{name}-reference", tmp / f"{name}-killed", result_file)
    left = wait_for_no_sandboxes(before)
    print(f"{name}: {result['kills']} kills hit a running study in "
          f"{time.perf_counter() - started:.0f} s; records after each kill: "
          f"{result['records_after_each_kill']}; final exit code {result['exit_code']}")
    print(f"{name}: {check}; sandboxes left: {len(left)}")
    return result["exit_code"] == 0 and result["kills"] == kills and all(check.values()) \
        and not left


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=20)
    parser.add_argument("--fmu-dir", default=None)
    args = parser.parse_args()
    fmu = ["--fmu-dir", args.fmu_dir] if args.fmu_dir else []
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        text = "problem: linear\ndimension: 100\nbeta: 4.5\nn_per_level: 500\n"
        (tmp / "fast.yaml").write_text(text)
        (tmp / "slow.yaml").write_text(text + "delay_s: 0.01\n")
        ok = study("ss", kiteguard("ss", str(tmp / "slow.yaml"), "--workers", "2"),
                   kiteguard("ss", str(tmp / "fast.yaml"), "--workers", "2"), "summary.json",
                   args.kills, (1, 150), tmp)
        mc = ("mc", "default", "--seeds", "60", "--set", "stop_time=2.0", "--workers", "2",
              *fmu)
        ok &= study("mc", kiteguard(*mc), kiteguard(*mc), "campaign.json", args.kills, (1, 4),
                    tmp)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
