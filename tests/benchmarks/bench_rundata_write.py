"""What keeping a run's data costs a worker: formatting and gzip level of ``rundata.write``.

Run as ``python tests/benchmarks/bench_rundata_write.py [--repeats 20]``. Flies one
``paper`` cycle in process, keeps the study's default signals (:data:`KEPT_SIGNALS`, as
``kiteguard ss --keep-csv all`` does) and writes them with each gzip level; printed: the
best time of the text formatting, of the compression, and the file size. With level 9
(gzip's default) the compression took about a third of the paper training study's wall
time (``studies/paper/ss_cost``).
"""

from __future__ import annotations

import argparse
import gzip
import tempfile
import time
from pathlib import Path

from kiteguard.analysis.awe import awe_observers
from kiteguard.analysis.runs import rundata
from kiteguard.orchestrator.master import System
from kiteguard.orchestrator.scenario import load_scenario


def _best(repeats: int, work) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    result = System(load_scenario("paper"), execution="in_process",
                    observers=awe_observers()).run(seed=1)
    names, data = rundata.select(result.columns, result.data, None)

    def text() -> bytes:
        return rundata.text(result.time, names, data)

    raw = text()
    print(f"{len(result.time)} rows x {len(names) + 1} columns, {len(raw) / 1e3:.0f} kB of text; "
          f"formatting {_best(args.repeats, text) * 1e3:.1f} ms")
    for level in (9, 6, 4, 1):
        seconds = _best(args.repeats, lambda level=level: gzip.compress(raw, compresslevel=level,
                                                                      mtime=0))
        size = len(gzip.compress(raw, compresslevel=level, mtime=0))
        print(f"gzip level {level}: {seconds * 1e3:5.1f} ms, {size / 1e3:6.1f} kB")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "run.csv.gz"
        seconds = _best(args.repeats, lambda: rundata.write(path, result.time, names, data))
        print(f"rundata.write (level {rundata.COMPRESSION}): {seconds * 1e3:.1f} ms, "
              f"{path.stat().st_size / 1e3:.1f} kB")


if __name__ == "__main__":
    main()
