"""Throughput of a subset-simulation study of ``nominal``: local sandboxes against Dask.

Run as ``python tests/benchmarks/bench_throughput.py [--workers 2] [--n-per-level 20]
[--max-levels 2]``. The same study (what ``kiteguard ss nominal --workers 2`` runs, cut to
``max-levels`` levels) runs on ``workers`` local sandboxes and on a Dask LocalCluster of
``workers`` single-thread worker processes, ``repeat`` times each, alternating, so that both
see the same load of a shared machine. Every worker has built its System before the clock
starts (a study of 3e4 cycles pays that once); the figure is pumping cycles
(``cycles_completed`` of every run) per second of wall time, best of the repetitions, and
the Dask/local ratio (target >= 0.85). All studies must agree bit for bit.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from kiteguard.analysis.generation.subset_study import run_study
from kiteguard.analysis.runs import sandbox
from kiteguard.analysis.runs.executors import AWEModel, DaskExecutor, LocalExecutor
from kiteguard.analysis.runs.outcomes import Evaluator, Sample
from kiteguard.fmus.common.vehicle import RUPTURE_FORCE


def timed_study(executor: Evaluator, model: AWEModel, out: Path, n: int,
                levels: int) -> dict[str, Any]:
    """Run the study on a warm executor; wall time, runs, cycles and the g values."""
    start = time.perf_counter()
    run_study(out, executor, model.dimension, RUPTURE_FORCE, n_per_level=n, max_levels=levels)
    wall = time.perf_counter() - start
    records = [json.loads(line) for line in (out / "records.jsonl").read_text().splitlines()]
    cycles = sum((r["run"] or {}).get("cycles_completed", 0) for r in records)
    g = np.array([r["g"] for r in sorted(records, key=lambda r: r["id"])], dtype=float)
    return {"wall_s": wall, "runs": len(records), "cycles": cycles,
            "runs_per_s": len(records) / wall, "cycles_per_s": cycles / wall, "g": g}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--n-per-level", type=int, default=20)
    parser.add_argument("--max-levels", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=2, help="alternating repetitions")
    parser.add_argument("--fmu-dir", default=None)
    args = parser.parse_args()
    from distributed import Client, LocalCluster

    model = AWEModel("nominal", (), args.fmu_dir)
    warm = [Sample(seed=s) for s in range(args.workers)]
    runs: dict[str, list[dict[str, Any]]] = {"local": [], "dask": []}
    with tempfile.TemporaryDirectory() as tmp, \
            LocalExecutor(model, args.workers) as local, \
            LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                         dashboard_address=None) as cluster, Client(cluster) as client:
        started = time.perf_counter()
        local.map(warm)
        client.run(sandbox.evaluate, model, warm[0], None)  # one sandbox per Dask worker
        print(f"{args.workers} local sandboxes and {args.workers} Dask workers built in "
              f"{time.perf_counter() - started:.1f} s", flush=True)
        executors = {"local": local, "dask": DaskExecutor(model, client)}
        for k in range(args.repeat):  # alternate, so both see the same machine load
            for name, executor in executors.items():
                r = timed_study(executor, model, Path(tmp) / f"{name}{k}", args.n_per_level,
                                args.max_levels)
                runs[name].append(r)
                print(f"{name:6s} {r['runs']:4d} runs, {r['cycles']:4d} cycles in "
                      f"{r['wall_s']:6.1f} s: {r['cycles_per_s']:.3f} cycles/s", flush=True)
    results = {name: max(rs, key=lambda r: r["cycles_per_s"]) for name, rs in runs.items()}
    print(f"best of {args.repeat}:")
    for name, r in results.items():
        print(f"{name:6s} {r['runs']:4d} runs, {r['cycles']:4d} cycles in {r['wall_s']:6.1f} s: "
              f"{r['cycles_per_s']:.3f} cycles/s, {r['runs_per_s']:.3f} runs/s")
    ratio = results["dask"]["cycles_per_s"] / results["local"]["cycles_per_s"]
    first = runs["local"][0]["g"]
    same = all(np.array_equal(r["g"], first, equal_nan=True) for rs in runs.values() for r in rs)
    hours = 3e4 / results["local"]["cycles_per_s"] / 3600
    print(f"dask / local: {ratio:.3f} (target >= 0.85); identical g: {same}; "
          f"a 3e4-cycle study at the local rate: {hours:.1f} h")
    return 0 if ratio >= 0.85 and same else 1


if __name__ == "__main__":
    sys.exit(main())
