"""The plain component models of a built-in scenario stepped in Python, timed per model.

The benchmarks compare a run through FMI with this loop to split the wall time into
each model's own compute and the rest (pythonfmu calls and the master). Inputs come
from the role contracts' default sources among the scenario's components (and the
noise), or from the scenario's constant connections, in the master's order and rates.
"""

from __future__ import annotations

import time

from kiteguard.fmus.aircraft.model import RigidBodyAircraft
from kiteguard.fmus.common.roles import role_variables
from kiteguard.fmus.controller.model import PumpingCycleController
from kiteguard.fmus.tether_winch.model import ParticleTetherWinch
from kiteguard.fmus.wind.model import WindModel
from kiteguard.orchestrator.scenario import NOISE_RATE, load_scenario
from kiteguard.orchestrator.theta import theta_from_seed

MODELS = {"wind": WindModel, "aircraft": RigidBodyAircraft,
          "tether_winch": ParticleTetherWinch, "controller": PumpingCycleController}


def models_alone(scenario_name: str, stop: float, seed: int = 0) -> dict[str, float]:
    """Wall time (s) of each plain model over ``stop`` s of the scenario."""
    scenario = load_scenario(scenario_name)
    h = scenario.step_size
    models = {role: MODELS[role]() for role in MODELS if role in scenario.components}
    constants = {key: value for key, value in scenario.connections.items()
                 if not isinstance(value, str)}
    sources = {role: [(v["name"], *v["source"].split(".")) for v in role_variables(role, "input")
                      if f"{role}.{v['name']}" not in constants
                      and v.get("source", ".").split(".")[0] in (*models, "noise")]
               for role in models}
    theta = theta_from_seed(seed, stop)
    every = {role: round(scenario.components[role].step_size / h) for role in models}

    def feed(role: str, t: float) -> None:
        for name, source, variable in sources[role]:
            value = theta[int(t * NOISE_RATE + 1e-9), "uvw".index(variable[-1])] \
                if source == "noise" else getattr(models[source], variable)
            setattr(models[role], name, value)

    for role, model in models.items():
        for name, value in scenario.components[role].parameters.items():
            setattr(model, name, value)
        for key, value in constants.items():
            target, name = key.split(".")
            if target == role:
                setattr(model, name, value)
        feed(role, 0.0)
        model.initialize()
    spent = dict.fromkeys(models, 0.0)
    for i in range(round(stop / h)):
        for role, model in models.items():
            if i % every[role]:
                continue
            feed(role, i * h)
            started = time.perf_counter()
            model.step(i * h, every[role] * h)
            spent[role] += time.perf_counter() - started
    return spent


def best_of(repeat: int, scenario_name: str, stop: float, seed: int = 0) -> dict[str, float]:
    """:func:`models_alone` of the repetition with the least total compute."""
    return min((models_alone(scenario_name, stop, seed) for _ in range(repeat)),
               key=lambda spent: sum(spent.values()))
