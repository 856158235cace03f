"""The plain component models of a built-in scenario stepped in Python, timed per model.

The floor of a closed-loop run: no master and no FMI, only each model's own
``step`` between two indexed copies of its ``inputs`` and ``outputs`` arrays. Inputs
come from the role contracts' default sources among the scenario's components (and
the noise), or from the scenario's constant connections, in the master's order and
rates; unconnected inputs keep the model's own values.
"""

from __future__ import annotations

import time

import numpy as np

from kiteguard.fmus.common.roles import role_variables
from kiteguard.orchestrator.registry import builtin_model_class
from kiteguard.orchestrator.scenario import NOISE_CHANNELS, NOISE_RATE, load_scenario
from kiteguard.orchestrator.theta import theta_from_seed


def models_alone(scenario_name: str, stop: float, seed: int = 0,
                 classes: dict[str, type] | None = None) -> dict[str, float]:
    """Wall time (s) of each plain model's ``step`` over ``stop`` s of the scenario (the
    timer's own cost taken off).

    ``classes`` replaces the built-in model class of a role (e.g. to record its inputs).
    """
    scenario = load_scenario(scenario_name, [f"stop_time={stop}"])
    h = scenario.step_size
    roles = [r for r in scenario.order if r != "monitor"]
    classes = classes or {}
    models = {role: classes.get(role, builtin_model_class(role))() for role in roles}
    columns = [f"noise.{c}" for c in NOISE_CHANNELS] + [
        f"{role}.{v['name']}" for role in roles for v in role_variables(role, "output")]
    where = {name: i for i, name in enumerate(columns)}
    bus = np.zeros(len(columns))
    feeds = {}
    for role, model in models.items():
        for name, value in scenario.components[role].parameters.items():
            setattr(model, name, value)
        pairs = [(k, where[v["source"]]) for k, v in enumerate(role_variables(role, "input"))
                 if v["source"] in where and f"{role}.{v['name']}" not in scenario.connections]
        for key, value in scenario.connections.items():
            target, name = key.split(".")
            if target == role and not isinstance(value, str):
                model.inputs[model.input_index(name)] = value
        feeds[role] = (np.asarray([k for k, _ in pairs], dtype=np.intp),
                       np.asarray([i for _, i in pairs], dtype=np.intp),
                       np.asarray([where[f"{role}.{n}"] for n in model.OUTPUTS], dtype=np.intp))
    theta = theta_from_seed(seed, stop)
    every = {role: round(scenario.components[role].step_size / h) for role in models}
    bus[0:3] = theta[0]
    for role, model in models.items():
        to, source, out = feeds[role]
        model.inputs[to] = bus[source]
        model.initialize()
        bus[out] = model.outputs
    spent = dict.fromkeys(models, 0.0)
    clock, tick = time.perf_counter, timer_cost()
    for i in range(round(stop / h)):
        bus[0:3] = theta[int(i * h * NOISE_RATE + 1e-9)]
        for role, model in models.items():
            if i % every[role]:
                continue
            to, source, out = feeds[role]
            model.inputs[to] = bus[source]
            started = clock()
            model.step(i * h, every[role] * h)
            spent[role] += clock() - started - tick
            bus[out] = model.outputs
    return spent


def timer_cost(n: int = 100_000) -> float:
    """Mean cost (s) of the two perf_counter calls around a step, taken off each step."""
    clock = time.perf_counter
    spent = 0.0
    for _ in range(n):
        started = clock()
        spent += clock() - started
    return spent / n


def best_of(repeat: int, scenario_name: str, stop: float, seed: int = 0) -> dict[str, float]:
    """:func:`models_alone` of the repetition with the least total compute."""
    return min((models_alone(scenario_name, stop, seed) for _ in range(repeat)),
               key=lambda spent: sum(spent.values()))
