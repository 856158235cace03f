"""What collecting n outcomes costs the parent: as_completed against a wait() per completion.

Run as ``python tests/benchmarks/bench_executor_collect.py [--jobs 3300 20000]``. Two threads
run n jobs of 0.5 ms (a stand-in for the sandboxes' runs), the parent collects them as
:class:`~kiteguard.analysis.runs.executors.LocalExecutor` did before (``wait`` with
``FIRST_COMPLETED`` in a loop, which walks every pending future each time) and as it does
now (``as_completed``); printed: the parent's CPU and wall seconds. 3300 is one level of the
paper-scale subset simulations, 20 000 the evaluation's nominal cycles.
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, as_completed, wait


def _job(i: int) -> int:
    time.sleep(0.0005)
    return i


def _wait_loop(futures: dict) -> None:
    pending = set(futures)
    while pending:
        _, pending = wait(pending, return_when=FIRST_COMPLETED)


def _as_completed(futures: dict) -> None:
    for _ in as_completed(futures):
        pass


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, nargs="+", default=[3300, 20000])
    args = parser.parse_args()
    for n in args.jobs:
        for name, collect in (("wait per completion", _wait_loop), ("as_completed", _as_completed)):
            with ThreadPoolExecutor(2) as pool:
                cpu, wall = time.process_time(), time.perf_counter()
                collect({pool.submit(_job, i): i for i in range(n)})
                print(f"{n:6d} jobs, {name:20s} CPU {time.process_time() - cpu:7.2f} s, "
                      f"wall {time.perf_counter() - wall:7.2f} s")


if __name__ == "__main__":
    main()
