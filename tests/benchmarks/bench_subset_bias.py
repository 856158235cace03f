"""The subset-simulation engine's mean p_hat / p_f on the bias tests' problem, over many seeds.

Run as ``python tests/benchmarks/bench_subset_bias.py [--runs 40000] [--first-seed 1000000]``
(about 2.5 ms a run). Prints the mean with its standard error: the value pinned as
``PINNED_RATIO`` / ``PINNED_SE`` in ``tests/test_subset_statistics.py``, re-pinned after an
intended change of the engine (the seeds are disjoint from the test's 0..999).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # tests/: the shared runs
from subset_bias import N_PER_LEVEL, PROBLEM, runs  # noqa: E402

from kiteguard.analysis.avoidance import NOMINAL_FIRST_SEED  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=40_000)
    parser.add_argument("--first-seed", type=int, default=NOMINAL_FIRST_SEED)
    args = parser.parse_args()
    start = time.perf_counter()
    q0, ratio = runs(range(args.first_seed, args.first_seed + args.runs))
    wall = time.perf_counter() - start
    print(f"{PROBLEM.name} d={PROBLEM.dimension} beta={PROBLEM.threshold} "
          f"n_per_level={N_PER_LEVEL}, {args.runs} runs in {wall:.0f} s")
    print(f"mean p_hat/p_f = {ratio.mean():.4f} +- {ratio.std(ddof=1) / math.sqrt(len(ratio)):.4f}"
          f" (sd {ratio.std(ddof=1):.3f})")
    print(f"mean Phi(-t_0) = {q0.mean():.5f} +- {q0.std(ddof=1) / math.sqrt(len(q0)):.5f}")


if __name__ == "__main__":
    main()
