"""Plant speed: each plain model's step, and 150 s of wind + aircraft + tether_winch through FMI.

Run as ``python tests/benchmarks/bench_plant.py``. Prints

- the cost of one ``model.step(t, h)`` of each plain plant model with its
  inputs already in ``model.inputs``, as a master hands them over: the
  inputs of the ``nominal`` cycle (150 s, seed 1) are recorded in the closed
  loop of plain models (:mod:`plain_loop`) and replayed into a fresh model,
  the timer around the step alone (its own cost subtracted); the monitor's
  threshold predictor, whose cost does not depend on its inputs, steps on
  fixed ones;
- the wall time and real-time factor of the ``tethered_glider`` scenario
  (three FMUs, 0.01 s communication step) stretched to 150 s, split into the
  models' own compute (the same plain models stepped in a Python loop,
  :mod:`plain_loop`) and the rest (pythonfmu calls and the master).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import plain_loop
from plain_loop import best_of, timer_cost

from kiteguard.fmus.monitor.model import Monitor
from kiteguard.orchestrator.master import System
from kiteguard.orchestrator.registry import builtin_model_class
from kiteguard.orchestrator.scenario import load_scenario

STOP = 150.0
PLANT = ("wind", "aircraft", "tether_winch")

Trace = dict[str, Any]  # parameters, inputs at initialisation, and (t, h, inputs) per step


def through_fmi(repeat: int) -> tuple[float, int]:
    system = System(load_scenario("tethered_glider", [f"stop_time={STOP}",
                                                      "logging.interval=1.0"]))
    walls = []
    for _ in range(repeat):
        result = system.run()
        assert result.summary["status"] == "ok", result.summary["error"]
        walls.append(result.summary["wall_time_s"])
    return min(walls), result.summary["steps"]


def record(scenario: str, seed: int) -> dict[str, Trace]:
    """Each plant model's parameters and inputs over ``STOP`` s of the plain closed loop."""
    traces: dict[str, Trace] = {}

    def recording(role: str, cls: type) -> type:
        class Recording(cls):  # type: ignore[misc, valid-type]
            def initialize(self) -> None:
                traces[role] = {"parameters": {p.name: getattr(self, p.name)
                                               for p in self.PARAMETERS},
                                "start": self.inputs.copy(), "steps": []}
                super().initialize()

            def step(self, t: float, h: float) -> None:
                traces[role]["steps"].append((t, h, self.inputs.copy()))
                super().step(t, h)

        return Recording

    plain_loop.models_alone(scenario, STOP, seed, {role: recording(role, builtin_model_class(role))
                                                   for role in PLANT})
    return traces


def step_cost(cls: type, trace: Trace) -> float:
    """Mean wall time (s) of ``step`` of a fresh ``cls`` model replaying ``trace``."""
    model = cls()
    for name, value in trace["parameters"].items():
        setattr(model, name, value)
    model.inputs[:] = trace["start"]
    model.initialize()
    inputs, clock = model.inputs, time.perf_counter
    spent = 0.0
    for t, h, row in trace["steps"]:
        inputs[:] = row
        started = clock()
        model.step(t, h)
        spent += clock() - started
    return spent / len(trace["steps"])


def monitor_cost(steps: int = 15_000) -> float:
    """Mean wall time (s) of a step of the threshold monitor on fixed inputs."""
    model = Monitor()
    model.tether_force_set, model.tether_force_ground = 1600.0, 1500.0
    model.initialize()
    clock = time.perf_counter
    spent = 0.0
    for i in range(steps):
        started = clock()
        model.step(0.01 * i, 0.01)
        spent += clock() - started
    return spent / steps


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs; the best counts")
    args = parser.parse_args()
    traces = record("nominal", seed=1)
    overhead = timer_cost()
    print(f"step of each plain model, nominal cycle ({STOP:.0f} s, seed 1) replayed, "
          f"inputs in model.inputs:")
    for role in PLANT:
        trace = traces[role]
        cost = min(step_cost(builtin_model_class(role), trace) for _ in range(args.repeat))
        h = trace["steps"][0][1]
        print(f"  {role:13s} {(cost - overhead) * 1e6:6.2f} us/step  "
              f"({len(trace['steps'])} steps of {h:g} s)")
    cost = min(monitor_cost() for _ in range(args.repeat))
    print(f"  {'monitor':13s} {(cost - overhead) * 1e6:6.2f} us/step  (threshold predictor)")

    wall, steps = through_fmi(args.repeat)
    h = STOP / steps
    compute = best_of(args.repeat, "tethered_glider", STOP)
    total_compute = sum(compute.values())
    print(f"{STOP:.0f} s of wind + aircraft + tether_winch (tethered_glider), {steps} steps of "
          f"{h} s")
    print(f"through FMI:  {wall:7.3f} s wall, real-time factor {STOP / wall:6.1f}")
    for name, seconds in compute.items():
        print(f"  model {name:13s} {seconds:7.3f} s  ({seconds / steps * 1e6:6.1f} us/step)")
    rest = wall - total_compute
    print(f"  FMI + master       {rest:7.3f} s  ({rest / steps / 3 * 1e6:6.1f} us per FMU-step)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
