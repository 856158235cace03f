"""Compiled steps against Python steps: one in-process pumping cycle, interleaved A/B.

Run as ``python tests/benchmarks/bench_compiled_steps.py [--rounds 3] [--seeds 5]``. Each
round starts one fresh process per setting of ``KITEGUARD_COMPILED_STEPS`` (``1``: the
kernel calls each model's compiled step, ``0``: its Python ``step``), which flies the
``nominal`` and ``paper`` scenarios in process with the AWE observers, one warm-up run and
then ``seeds`` seeds, and prints the best wall time of a run. Alternating the settings
round by round lets both see the same load of a shared machine. Both settings fly the same
rows bit for bit (``tests/test_execution.py``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

CHILD = r'''
import sys, time
from kiteguard.analysis.awe import awe_observers
from kiteguard.orchestrator.master import System
from kiteguard.orchestrator.scenario import load_scenario
seeds = int(sys.argv[1])
out = []
for name in ("nominal", "paper"):
    system = System(load_scenario(name), execution="in_process", observers=awe_observers())
    system.run(seed=1)
    best = float("inf")
    for seed in range(2, 2 + seeds):
        start = time.perf_counter()
        system.run(seed=seed)
        best = min(best, time.perf_counter() - start)
    out.append(f"{name} {best * 1e3:6.1f} ms")
print(", ".join(out))
'''


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    for _ in range(args.rounds):
        for switch, label in (("1", "compiled steps"), ("0", "Python steps  ")):
            env = dict(os.environ, KITEGUARD_COMPILED_STEPS=switch)
            done = subprocess.run([sys.executable, "-c", CHILD, str(args.seeds)], env=env,
                                  capture_output=True, text=True, check=True)
            print(f"{label}  {done.stdout.strip()}")


if __name__ == "__main__":
    main()
