"""Closed-loop speed: one 150 s pumping cycle of wind, aircraft, tether_winch and controller.

Run as ``python tests/benchmarks/bench_closed_loop.py``. Prints the wall time and
real-time factor of the ``nominal`` scenario through FMI (best of ``--repeat``),
and splits it into each plain model's own compute (the same models stepped in a
Python loop, wired from the role contracts' default sources, in the master's
order and rates) and the rest (pythonfmu calls and the master).
"""

from __future__ import annotations

import argparse
import time

from kiteguard.fmus.aircraft.model import RigidBodyAircraft
from kiteguard.fmus.common.roles import role_variables
from kiteguard.fmus.controller.model import PumpingCycleController
from kiteguard.fmus.tether_winch.model import ParticleTetherWinch
from kiteguard.fmus.wind.model import WindModel
from kiteguard.orchestrator.master import System
from kiteguard.orchestrator.scenario import load_scenario
from kiteguard.orchestrator.theta import theta_from_seed

STOP = 150.0
MODELS = {"wind": WindModel, "aircraft": RigidBodyAircraft,
          "tether_winch": ParticleTetherWinch, "controller": PumpingCycleController}


def through_fmi(repeat: int) -> tuple[float, int]:
    system = System(load_scenario("nominal", [f"stop_time={STOP}"]))
    walls = []
    for _ in range(repeat):
        result = system.run(seed=1)
        assert result.summary["status"] == "ok", result.summary["error"]
        walls.append(result.summary["wall_time_s"])
    return min(walls), result.summary["steps"]


def models_alone(steps: int, h: float) -> dict[str, float]:
    """Wall time of each plain model over the same run, in s."""
    scenario = load_scenario("nominal")
    models = {role: cls() for role, cls in MODELS.items()}
    sources = {role: [(v["name"], *v["source"].split(".")) for v in role_variables(role, "input")
                      if v.get("source", ".").split(".")[0] in (*models, "noise")]
               for role in models}
    theta = theta_from_seed(1, STOP)
    every = {role: round(scenario.components[role].step_size / h) for role in models}

    def feed(role: str, k: int) -> None:
        for name, source, variable in sources[role]:
            value = theta[k, "uvw".index(variable[-1])] if source == "noise" \
                else getattr(models[source], variable)
            setattr(models[role], name, value)

    for role, model in models.items():
        for name, value in scenario.components[role].parameters.items():
            setattr(model, name, value)
        feed(role, 0)
        model.initialize()
    spent = dict.fromkeys(models, 0.0)
    for i in range(steps):
        for role, model in models.items():
            if i % every[role]:
                continue
            feed(role, i // 10)
            started = time.perf_counter()
            model.step(i * h, every[role] * h)
            spent[role] += time.perf_counter() - started
    return spent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs; the best counts")
    args = parser.parse_args()
    wall, steps = through_fmi(args.repeat)
    h = STOP / steps
    compute = min((models_alone(steps, h) for _ in range(args.repeat)),
                  key=lambda spent: sum(spent.values()))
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
