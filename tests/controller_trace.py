"""Controller traces: closed-loop inputs recorded once, replayed open loop.

``python tests/controller_trace.py`` writes the pinned trace
``tests/data/controller_trace.npz`` that tests/test_controller.py replays. Its
segments are a pumping cycle compressed to 50 s by the controller's
parameters (traction with the airspeed reserve, the avoidance for a 0.5 s
forced upset flag, transition to retraction, the tether length limit,
retraction, the transition to traction and traction again) and 3 s of a
launch. The inputs are recorded in closed loop with the plain models, kept
every ``HOLD`` steps as float32 and held in between; the outputs are what the
controller gives for those inputs, as means over blocks of ``EVERY`` steps (a
change at any one step shows in its block). tests/benchmarks/bench_controller.py
times a replay of the nominal cycle's inputs.

The closed loop steps the scenario's plain models in Python in the master's
order and rates, wired from the role contracts' default sources, as
tests/benchmarks/plain_loop.py does.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from kiteguard.fmus.aircraft.model import RigidBodyAircraft
from kiteguard.fmus.common.roles import role_variables
from kiteguard.fmus.controller.model import PumpingCycleController
from kiteguard.fmus.tether_winch.model import ParticleTetherWinch
from kiteguard.fmus.wind.model import WindModel
from kiteguard.orchestrator.scenario import NOISE_RATE, load_scenario
from kiteguard.orchestrator.theta import theta_from_seed

TRACE = Path(__file__).resolve().parent / "data" / "controller_trace.npz"
MODELS = {"wind": WindModel, "aircraft": RigidBodyAircraft,
          "tether_winch": ParticleTetherWinch, "controller": PumpingCycleController}
INPUTS = [v["name"] for v in role_variables("controller", "input")]
OUTPUTS = [v["name"] for v in role_variables("controller", "output")]
HOLD = 5  # controller steps per stored input row
EVERY = 10  # controller steps per stored output row (their mean)
CONTROLLER = "components.controller.parameters."
LAUNCH_START = (200.0, 0.0, -120.0)  # m, in O
SEGMENTS = {  # scenario, stop time, overrides, forced upset flag (from, to)
    "cycle": ("nominal", 50.0, [CONTROLLER + "initial_mode=1",
                                CONTROLLER + "transition_end=0.05",
                                CONTROLLER + "tether_length_max=365",
                                CONTROLLER + "tether_length_limit=370"], (5.0, 5.5)),
    "launch": ("default", 3.0, [CONTROLLER + "initial_mode=0",
                                "components.aircraft.parameters.velocity0_O_x=-10.0",
                                "components.aircraft.parameters.velocity0_O_z=0.0",
                                "components.aircraft.parameters.pitch0=0.1",
                                "components.tether_winch.parameters.length0="
                                f"{math.hypot(LAUNCH_START[0], LAUNCH_START[2])}"]
               + [f"components.aircraft.parameters.position0_O_{axis}={value}"
                  for axis, value in zip("xyz", LAUNCH_START, strict=True)], None),
}


def record(scenario_name: str, stop: float, seed: int = 1, overrides: list[str] | None = None,
           upset: tuple[float, float] | None = None
           ) -> tuple[dict[str, float], np.ndarray, float]:
    """Controller settings, inputs and step of a closed-loop run of the scenario's plain models.

    The settings are the controller parameters the scenario sets (the others
    keep their defaults). Row 0 of the inputs is what the controller has at
    ``initialize()``, row i + 1 what it has at step i. ``upset`` forces the
    upset flag from..to (s).
    """
    scenario = load_scenario(scenario_name, overrides)
    h = scenario.step_size
    models = {role: MODELS[role]() for role in MODELS}
    controller = models["controller"]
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
    steps = round(stop / h)
    inputs = np.empty((steps + 1, len(INPUTS)))
    inputs[0] = [getattr(controller, name) for name in INPUTS]
    for i in range(steps):
        for role, model in models.items():
            if i % every[role]:
                continue
            feed(role, i * h)
            if role == "controller":
                if upset is not None:
                    controller.upset_flag = upset[0] <= i * h + 1e-9 < upset[1]
                inputs[i + 1] = [getattr(controller, name) for name in INPUTS]
            model.step(i * h, every[role] * h)
    return dict(scenario.components["controller"].parameters), inputs, h


def load_inputs(controller: PumpingCycleController, row: np.ndarray) -> None:
    """Set the controller's inputs by name (as the FMU slave does)."""
    for name, value in zip(INPUTS, row, strict=True):
        setattr(controller, name, value)


def start(settings: dict[str, float], row: np.ndarray) -> PumpingCycleController:
    """A controller with these parameter settings, initialised with the input row."""
    controller = PumpingCycleController()
    for name, value in settings.items():
        setattr(controller, name, value)
    load_inputs(controller, row)
    controller.initialize()
    return controller


def replay(settings: dict[str, float], inputs: np.ndarray, h: float) -> np.ndarray:
    """Outputs (steps x outputs) of the controller fed the input rows of :func:`record`."""
    controller = start(settings, inputs[0])
    outputs = np.empty((len(inputs) - 1, len(OUTPUTS)))
    for i, row in enumerate(inputs[1:]):
        load_inputs(controller, row)
        controller.step(i * h, h)
        outputs[i] = [getattr(controller, name) for name in OUTPUTS]
    return outputs


def held(stored: np.ndarray) -> np.ndarray:
    """The input rows replayed from a stored segment: row 0, then each kept row HOLD times."""
    return np.concatenate([stored[:1], np.repeat(stored[1:], HOLD, axis=0)]).astype(float)


def block_means(outputs: np.ndarray) -> np.ndarray:
    """Means of the output rows over consecutive blocks of ``EVERY`` steps."""
    blocks = len(outputs) // EVERY
    return outputs[:blocks * EVERY].reshape(blocks, EVERY, -1).mean(axis=1)


def write_trace() -> None:
    """Record the segments and write ``TRACE``."""
    arrays: dict[str, np.ndarray] = {}
    for segment, (scenario_name, stop, overrides, upset) in SEGMENTS.items():
        settings, inputs, h = record(scenario_name, stop, 1, overrides, upset)
        stored = np.concatenate([inputs[:1], inputs[1::HOLD]]).astype(np.float32)
        outputs = replay(settings, held(stored), h)
        arrays[f"{segment}_setting_names"] = np.array(list(settings))
        arrays[f"{segment}_setting_values"] = np.array(list(settings.values()), float)
        arrays[f"{segment}_inputs"] = stored
        arrays[f"{segment}_outputs"] = block_means(outputs)
        arrays[f"{segment}_step"] = np.array(h)
    TRACE.parent.mkdir(exist_ok=True)
    np.savez_compressed(TRACE, **arrays)


if __name__ == "__main__":
    write_trace()
