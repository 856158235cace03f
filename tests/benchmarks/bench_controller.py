"""Controller speed: microseconds per step over the recorded inputs of the nominal cycle.

Run as ``python tests/benchmarks/bench_controller.py``. Records the controller's
inputs over 150 s of the ``nominal`` scenario (seed 1) in closed loop with the
plain models (:mod:`controller_trace`), replays them open loop into a fresh
controller and times ``step`` alone, best of ``--repeat``. The inputs are set by
name between the timed calls, so the script runs on any version of the
controller; ``BEFORE`` is what it gave for the Python controller of commit
58da228.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # tests/: the trace recorder

from controller_trace import load_inputs, record, start  # noqa: E402

STOP = 150.0
BEFORE = 43.6  # us/step, best of 3 at commit 58da228 (2 cores shared with other jobs)


def replay_time(settings: dict[str, float], inputs: np.ndarray, h: float) -> float:
    """Seconds spent in ``step`` over a replay of the input rows of :func:`record`."""
    controller = start(settings, inputs[0])
    spent = 0.0
    for i, row in enumerate(inputs[1:]):
        load_inputs(controller, row)
        started = time.perf_counter()
        controller.step(i * h, h)
        spent += time.perf_counter() - started
    return spent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="replays; the best counts")
    args = parser.parse_args()
    settings, inputs, h = record("nominal", STOP, seed=1)
    steps = len(inputs) - 1
    best = min(replay_time(settings, inputs, h) for _ in range(args.repeat)) / steps * 1e6
    print(f"controller over {STOP:.0f} s of nominal (seed 1), {steps} steps of {h} s:")
    print(f"  now    {best:6.2f} us/step (best of {args.repeat})")
    print(f"  before {BEFORE:6.2f} us/step (Python controller, commit 58da228)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
