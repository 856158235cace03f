"""Cost of one pumping cycle with each kind of predictor in the loop (step C's flights).

Run as ``python tests/benchmarks/bench_predictor_cycle.py [--scenario paper] [--repeat 5]
[--model MODEL.json]``. Flies one cycle of the scenario in process with the AWE observers,
as the evaluation does:

- without a monitor (the baseline, and what a threshold predictor's shortcut costs),
- with the threshold monitor (F_set + 12 %),
- with the SVM monitor, in the loop and as the baseline's shadow (``shadow: true``),
  from ``--model`` or, without it, a model fitted here on synthetic windows with
  nine features like the paper's (:mod:`bench_monitor`).

Prints the CPU seconds per cycle of this process (best of ``--repeat`` seeds, so other
jobs on a shared machine count less) and each one's excess over the baseline. The
evaluation's nominal part costs about ``cycles`` x (baseline + shadow excess) / workers.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_monitor import write_model  # noqa: E402

from kiteguard.analysis.awe import awe_observers  # noqa: E402
from kiteguard.orchestrator.master import System  # noqa: E402
from kiteguard.orchestrator.scenario import load_scenario  # noqa: E402

MONITOR = "components.monitor."


def cpu_per_cycle(scenario: str, overrides: list[str], repeat: int) -> float:
    """Best CPU seconds of one cycle over ``repeat`` seeds (after one warm-up run)."""
    system = System(load_scenario(scenario, overrides), execution="in_process",
                    observers=awe_observers())
    system.run(seed=1)
    best = float("inf")
    for seed in range(2, 2 + repeat):
        start = time.process_time()
        summary = system.run(seed=seed).summary
        best = min(best, time.process_time() - start)
        if summary["status"] != "ok":
            raise SystemExit(f"seed {seed}: {summary['status']} {summary.get('error')}")
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--model", type=Path, help="model.json of kiteguard train")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        model = args.model or write_model(Path(tmp), 500)
        svm = [f"{MONITOR}fmu=builtin:monitor", f"{MONITOR}parameters.model_path={model}"]
        cases = {
            "no monitor": [],
            "threshold +12 %": [f"{MONITOR}fmu=builtin:monitor",
                                f"{MONITOR}parameters.margin=0.12"],
            "SVM in the loop": svm,
            "SVM as shadow": [*svm, f"{MONITOR}parameters.shadow=true"],
        }
        costs = {name: cpu_per_cycle(args.scenario, overrides, args.repeat)
                 for name, overrides in cases.items()}
        base = costs["no monitor"]
        for name, cost in costs.items():
            print(f"{name:16s} {cost * 1e3:7.1f} ms CPU per cycle"
                  + (f"  (+{(cost - base) * 1e3:.1f} ms)" if name != "no monitor" else ""))


if __name__ == "__main__":
    main()
