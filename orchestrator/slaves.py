"""Slaves: what fills a role in a System, behind one interface.

- :class:`FmuSlave`: an FMI 2.0 co-simulation FMU loaded with fmpy (built-in or
  third-party), called through its C entry points by the stepping kernel;
- :class:`InProcessSlave`: a built-in component's plain model object (the same
  ``fmus/<role>/model.py`` code its FMU bundles), whose ``inputs``/``outputs``
  arrays the kernel copies and whose compiled step (:mod:`kiteguard.fmus.common.compiled`),
  or else ``step(t, h)``, it calls, with no FMI round trip.

Both lay out their part of the plan from the same lists of (role variable, bus
position) and initialise the same way: parameters, inputs from the bus, then
outputs to the bus.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from typing import Any

import numpy as np

from ..fmus.common import compiled
from . import _stepper, fmu_cache
from .plan import FMI_STATUS, CompiledStep, PlanBuilder, Slave, pointer
from .scenario import Component

Wired = list[tuple[str, int]]  # (role variable, bus position)
_FMI_WARNING = 1
_CASTS: dict[str, Callable[[Any], Any]] = {"Real": float, "Integer": int, "Boolean": bool,
                                            "String": str}


def _function(dll: Any, name: str) -> int:
    return ctypes.cast(getattr(dll, name), ctypes.c_void_p).value or 0


class SlaveFailure(RuntimeError):
    """A slave's set-up or initialisation failed; the message says which call and why."""


class FmuSlave:
    """A loaded FMU filling ``role`` (one live instance per FMU file and process)."""

    def __init__(self, component: Component, path: Any, description: Any) -> None:
        self.role = component.role
        self.component = component
        self.description = description
        self.live = fmu_cache.live_fmu(path, component.role)
        self._vr = {v.name: v.valueReference for v in description.modelVariables}
        self._type = {v.name: v.type for v in description.modelVariables}
        self._start = {v.name: v.start for v in description.modelVariables}
        self._parameters = [(self._type[n], self._vr[n], v)
                            for n, v in component.parameters.items()]
        self._constants: list[tuple[str, int, Any]] = []
        self._drawn: list[tuple[str, int, float]] = []  # this run's uncertain parameters
        self.index_of: dict[str, tuple[Any, int]] = {}  # input -> (bus-index array, position)

    def start_value(self, name: str) -> float | None:
        """Start value of role variable ``name`` in SI, if the FMU declares one (an
        unconnected input keeps it)."""
        vmap = self.component.fmu_name(name)
        start = self._start[vmap.name]
        if start is None:
            return None
        value = float(start in (True, "true", "1")) if self._type[vmap.name] == "Boolean" \
            else float(start)
        return (value - vmap.offset) / vmap.scale

    def draw(self, values: list[tuple[str, float]]) -> None:
        """The uncertain Real parameters' values of the next run (name, value)."""
        self._drawn = [("Real", self._vr[name], value) for name, value in values]

    def set_constant(self, name: str, value: Any) -> None:
        """Input ``name`` is the constant ``value``: set in initialisation only."""
        vmap = self.component.fmu_name(name)
        type_ = self._type[vmap.name]
        self._constants.append((type_, self._vr[vmap.name],
                                vmap.scale * value + vmap.offset if type_ == "Real" else value))

    def lay_out(self, builder: PlanBuilder, inputs: Wired, outputs: Wired, every: int,
                added: dict[str, int] | None = None) -> None:
        """Add this slave's record: set groups for ``inputs``, get groups for ``outputs``;
        ``added`` maps an input to the bus position of the noise added to it."""
        added = added or {}
        dll = self.live.slave.dll
        groups = {"Set": [], "Get": []}
        for kind, wired in (("Set", inputs), ("Get", outputs)):
            by_type: dict[str, list[tuple[str, int]]] = {}
            for name, index in wired:
                by_type.setdefault(self._type[self.component.fmu_name(name).name], []).append(
                    (name, index))
            for type_, entries in by_type.items():
                maps = [self.component.fmu_name(n) for n, _ in entries]
                group, index = builder.group(type_, _function(dll, f"fmi2{kind}{type_}"),
                                             [self._vr[m.name] for m in maps],
                                             [i for _, i in entries], [m.scale for m in maps],
                                             [m.offset for m in maps],
                                             [added.get(n, -1) for n, _ in entries])
                if kind == "Set":
                    self.index_of.update({n: (index, k) for k, (n, _) in enumerate(entries)})
                groups[kind].append(group)
        builder.add_slave(Slave(kind=_stepper.SLAVE_FMU, every=every,
                                step_size=self.component.step_size,
                                handle=self.live.slave.component,
                                do_step=_function(dll, "fmi2DoStep"), n_set=len(groups["Set"]),
                                n_get=len(groups["Get"])), groups["Set"] + groups["Get"])

    def initialize(self, stop_time: float, set_inputs: Callable[[], None]) -> None:
        """Reset (after a run), set up, parameters and constants, inputs, exit init mode."""
        s, live, stage = self.live.slave, self.live, "fmi2Reset"
        try:
            if live.used:
                status = s.dll.fmi2Reset(s.component)
                if status > _FMI_WARNING:
                    raise RuntimeError(FMI_STATUS.get(status, status))
            live.used = True
            stage = "fmi2SetupExperiment"
            s.setupExperiment(startTime=0.0, stopTime=stop_time)
            stage = "fmi2EnterInitializationMode"
            s.enterInitializationMode()
            for type_, vr, value in self._parameters + self._drawn + self._constants:
                stage = f"fmi2Set{type_} of parameter or constant input (vr {vr})"
                getattr(s, f"set{type_}")([vr], [value])
            stage = "fmi2Set of the inputs"
            set_inputs()
            stage = "fmi2ExitInitializationMode"
            errors = live.errors
            s.exitInitializationMode()
            if live.errors > errors:
                raise RuntimeError("the FMU logged an error")
        except SlaveFailure:
            raise
        except Exception as exc:  # fmpy raises FMICallException; report the FMU's words
            raise SlaveFailure(f"{stage} failed ({exc}){self.last_message()}") from None

    def last_message(self) -> str:
        return f"; FMU says: {self.live.messages[-1]}" if self.live.messages else ""

    def step_failure(self, status: int, t: float) -> str:
        return f"fmi2DoStep returned {FMI_STATUS.get(status, status)}{self.last_message()}"


class InProcessSlave:
    """A built-in model object filling ``role``, stepped by the kernel without FMI."""

    def __init__(self, component: Component, model_class: type) -> None:
        self.role = component.role
        self.component = component
        self.model = model_class()
        types = {p.name: p.type for p in model_class.PARAMETERS}
        self._parameters = [(n, _CASTS[types[n]](v)) for n, v in component.parameters.items()]
        self._drawn: list[tuple[str, float]] = []  # this run's uncertain parameters
        self._failure = ""
        self.index_of: dict[str, tuple[Any, int]] = {}
        # the compiled step the kernel calls (function None: the Python step), set up anew
        # at each initialisation, where a model may allocate its arrays or change its kind
        self._compiled = CompiledStep()
        self._compiled_arrays: tuple[list[Any], Any] = ([], None)  # arrays, pointer table
        self._use_compiled = compiled.enabled() and hasattr(self.model, "compiled_step")

    def start_value(self, name: str) -> float:
        """The model's own value of role variable ``name`` before initialisation (an
        unconnected input keeps it)."""
        model = self.model
        if name in model.OUTPUTS:
            return float(model.outputs[model.output_index(name)])
        return float(model.inputs[model.input_index(name)])

    def draw(self, values: list[tuple[str, float]]) -> None:
        """The uncertain Real parameters' values of the next run (name, value)."""
        self._drawn = list(values)

    def lay_out(self, builder: PlanBuilder, inputs: Wired, outputs: Wired, every: int,
                added: dict[str, int] | None = None) -> None:
        """Add this slave's record; ``inputs`` must cover every role input, in order;
        ``added`` maps an input to the bus position of the noise added to it."""
        model = self.model
        if [n for n, _ in inputs] != list(model.INPUTS) or \
                [n for n, _ in outputs] != list(model.OUTPUTS):
            raise ValueError(f"{self.role}: in-process slaves take every role variable in order")
        input_index = builder.index([i for _, i in inputs])
        self.index_of = {n: (input_index, k) for k, (n, _) in enumerate(inputs)}
        builder.add_slave(Slave(kind=_stepper.SLAVE_IN_PROCESS, every=every,
                                step_size=self.component.step_size, step=self._step,
                                inputs=pointer(model.inputs, ctypes.c_double),
                                input_index=pointer(input_index, ctypes.c_int64),
                                input_add=pointer(builder.index(
                                    [added.get(n, -1) for n, _ in inputs]),
                                    ctypes.c_int64) if added else None,
                                n_inputs=len(inputs),
                                outputs=pointer(model.outputs, ctypes.c_double),
                                output_index=pointer(builder.index([i for _, i in outputs]),
                                                     ctypes.c_int64),
                                n_outputs=len(outputs),
                                compiled=ctypes.pointer(self._compiled)))

    def _step(self, t: float, h: float) -> None:
        try:
            self.model.step(t, h)
        except Exception as exc:
            self._failure = f"{self.role} at t = {t:.6g} s: {exc}"
            raise

    def initialize(self, stop_time: float, set_inputs: Callable[[], None]) -> None:
        """Parameters, inputs from the bus, then the model's ``initialize()``."""
        try:
            for name, value in self._parameters + self._drawn:
                setattr(self.model, name, value)
            set_inputs()
            self.model.initialize()
        except Exception as exc:
            raise SlaveFailure(f"initialization failed: {exc}") from None
        self._set_up_compiled_step()

    def _set_up_compiled_step(self) -> None:
        """Point the kernel at the model's compiled step and its arrays, if it has one now."""
        step = self.model.compiled_step() if self._use_compiled else None
        if step is None:
            self._compiled.function = None
            return
        address, arrays = step
        for array in arrays:
            if array.dtype != np.float64 or not array.flags.c_contiguous:
                raise SlaveFailure(f"compiled step: an array of {type(self.model).__name__} is "
                                   f"not C-ordered float64 ({array.dtype}, {array.shape})")
        table = (ctypes.POINTER(ctypes.c_double) * len(arrays))(
            *[pointer(a, ctypes.c_double) for a in arrays])
        self._compiled_arrays = (arrays, table)  # alive while the kernel may call
        self._compiled.arrays = ctypes.cast(table, ctypes.POINTER(ctypes.POINTER(
            ctypes.c_double)))
        self._compiled.function = address

    def last_message(self) -> str:
        return f"; model says: {self._failure}" if self._failure else ""

    def step_failure(self, status: int, t: float) -> str:
        """What went wrong in the step from ``t``: the Python step's exception (status 0)
        or the compiled step's status."""
        if status == 0:
            return f"step raised {self._failure}"
        reason = (self.model.failure(status) if status != compiled.EXCEPTION else
                  "its compiled step raised an exception (numba passes no message; "
                  f"{compiled.SWITCH}=0 steps it through Python, whose exception names it)")
        return f"step raised {self.role} at t = {t:.6g} s: {reason}"
