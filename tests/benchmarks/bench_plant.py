"""Plant speed: 150 s of wind + aircraft + tether_winch through the orchestrator.

Run as ``python tests/benchmarks/bench_plant.py``. Prints the wall time and
real-time factor of the ``tethered_glider`` scenario (three FMUs, 0.01 s
communication step) stretched to 150 s, and splits it into the models' own
compute (the same plain models stepped in a Python loop, :mod:`plain_loop`) and
the rest (pythonfmu calls and the master).
"""

from __future__ import annotations

import argparse

from plain_loop import best_of

from kiteguard.orchestrator.master import System
from kiteguard.orchestrator.scenario import load_scenario

STOP = 150.0


def through_fmi(repeat: int) -> tuple[float, int]:
    system = System(load_scenario("tethered_glider", [f"stop_time={STOP}",
                                                      "logging.interval=1.0"]))
    walls = []
    for _ in range(repeat):
        result = system.run()
        assert result.summary["status"] == "ok", result.summary["error"]
        walls.append(result.summary["wall_time_s"])
    return min(walls), result.summary["steps"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs; the best counts")
    args = parser.parse_args()
    wall, steps = through_fmi(args.repeat)
    h = STOP / steps
    compute = best_of(args.repeat, "tethered_glider", STOP)
    total_compute = sum(compute.values())
    print(f"{STOP:.0f} s of wind + aircraft + tether_winch, {steps} steps of {h} s")
    print(f"through FMI:  {wall:7.3f} s wall, real-time factor {STOP / wall:6.1f}")
    for name, seconds in compute.items():
        print(f"  model {name:13s} {seconds:7.3f} s  ({seconds / steps * 1e6:6.1f} us/step)")
    rest = wall - total_compute
    print(f"  FMI + master       {rest:7.3f} s  ({rest / steps / 3 * 1e6:6.1f} us per FMU-step)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
