"""Closed-loop speed: one 150 s pumping cycle of wind, aircraft, tether_winch and controller.

Run as ``python tests/benchmarks/bench_closed_loop.py``. Prints the wall time and
real-time factor of the ``nominal`` scenario through FMI (best of ``--repeat``),
and splits it into each plain model's own compute (the same models stepped in a
Python loop, wired from the role contracts' default sources, in the master's
order and rates, :mod:`plain_loop`) and the rest (pythonfmu calls and the master).
"""

from __future__ import annotations

import argparse

from plain_loop import best_of

from kiteguard.orchestrator.master import System
from kiteguard.orchestrator.scenario import load_scenario

STOP = 150.0


def through_fmi(repeat: int) -> tuple[float, int]:
    system = System(load_scenario("nominal", [f"stop_time={STOP}"]))
    walls = []
    for _ in range(repeat):
        result = system.run(seed=1)
        assert result.summary["status"] == "ok", result.summary["error"]
        walls.append(result.summary["wall_time_s"])
    return min(walls), result.summary["steps"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs; the best counts")
    args = parser.parse_args()
    wall, steps = through_fmi(args.repeat)
    h = STOP / steps
    compute = best_of(args.repeat, "nominal", STOP, seed=1)
    print(f"{STOP:.0f} s pumping cycle (nominal, seed 1), {steps} steps of {h} s")
    print(f"through FMI:  {wall:7.3f} s wall, real-time factor {STOP / wall:6.1f}")
    for name, seconds in compute.items():
        print(f"  model {name:13s} {seconds:7.3f} s  ({seconds / steps * 1e6:6.1f} us/step)")
    rest = wall - sum(compute.values())
    fmu_steps = steps * (3 + 0.1)  # the wind steps every 10th communication step
    print(f"  FMI + master       {rest:7.3f} s  ({rest / fmu_steps * 1e6:6.1f} us per FMU-step)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
