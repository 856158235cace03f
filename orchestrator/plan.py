"""The plan the compiled fixed-step algorithm walks: ctypes mirrors of ``_stepper.c``.

:class:`PlanBuilder` lays out one :class:`Plan` per System: the signal bus, one
:class:`Slave` record per component in stepping order (with its :class:`Group`
calls for an FMU), the noise feed and the recorder. It owns every array the
plan points into, so the pointers stay valid as long as the builder lives.
The layouts are checked against the C ``sizeof`` at import.
"""

from __future__ import annotations

import ctypes
from ctypes import POINTER, Structure, c_double, c_int64, c_uint, c_void_p, py_object

import numpy as np

from . import _stepper

FMI_STATUS = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal",
              5: "fmi2Pending"}
KINDS = {"Real": _stepper.KIND_REAL, "Integer": _stepper.KIND_INTEGER,
         "Boolean": _stepper.KIND_BOOLEAN}
KIND_NAMES = {v: k for k, v in KINDS.items()}


class Group(Structure):
    _fields_ = [("kind", c_int64), ("function", c_void_p), ("vrs", POINTER(c_uint)),
                ("n", c_int64), ("values", c_void_p), ("bus_index", POINTER(c_int64)),
                ("scale", POINTER(c_double)), ("offset", POINTER(c_double)),
                ("add_index", POINTER(c_int64))]


class CompiledStep(Structure):
    _fields_ = [("function", c_void_p), ("arrays", POINTER(POINTER(c_double)))]


class Slave(Structure):
    _fields_ = [("kind", c_int64), ("every", c_int64), ("step_size", c_double),
                ("handle", c_void_p), ("do_step", c_void_p), ("n_set", c_int64),
                ("n_get", c_int64), ("groups", POINTER(Group)),
                ("step", py_object), ("inputs", POINTER(c_double)),
                ("input_index", POINTER(c_int64)), ("input_add", POINTER(c_int64)),
                ("n_inputs", c_int64),
                ("outputs", POINTER(c_double)), ("output_index", POINTER(c_int64)),
                ("n_outputs", c_int64), ("compiled", POINTER(CompiledStep))]


class Plan(Structure):
    _fields_ = [("bus", POINTER(c_double)), ("bus_size", c_int64), ("h", c_double),
                ("n_slaves", c_int64), ("slaves", POINTER(Slave)),
                ("theta", POINTER(c_double)), ("theta_rows", c_int64),
                ("theta_columns", c_int64), ("noise_index", c_int64),
                ("noise_rate", c_double), ("log", POINTER(c_double)),
                ("log_index", POINTER(c_int64)), ("log_columns", c_int64),
                ("log_every", c_int64), ("log_rows", c_int64), ("check_finite", c_int64),
                ("stop_index", c_int64), ("stop_above", c_double),
                ("peak", POINTER(c_double)), ("peak_index", POINTER(c_int64)),
                ("peak_gate", POINTER(c_int64)), ("peak_mask", POINTER(c_int64)),
                ("peak_open", POINTER(c_int64)), ("n_peaks", c_int64)]


class Outcome(Structure):
    _fields_ = [("steps_done", c_int64), ("rows_done", c_int64), ("code", c_int64),
                ("slave", c_int64), ("status", c_int64), ("kind", c_int64)]


for _struct in (Group, CompiledStep, Slave, Plan, Outcome):
    if ctypes.sizeof(_struct) != _stepper.sizes()[_struct.__name__]:
        raise ImportError(f"orchestrator/plan.py's {_struct.__name__} does not match _stepper.c")


def pointer(array: np.ndarray | None, ctype: type) -> object:
    """A ctypes pointer to ``array``'s data (NULL for None)."""
    return ctypes.cast(array.ctypes.data, POINTER(ctype)) if array is not None else None


class PlanBuilder:
    """Owns the plan's structures and the arrays they point into."""

    def __init__(self, bus: np.ndarray, h: float, signals: dict[str, int] | None = None) -> None:
        self.bus = bus
        self.signals = signals or {}  # bus position of each named signal
        self.plan = Plan(bus=pointer(bus, c_double), bus_size=len(bus), h=h, stop_index=-1)
        self.outcome = Outcome()
        self._keep: list[object] = []  # arrays and structures the plan points into
        self._slaves: list[Slave] = []

    def keep(self, array: np.ndarray) -> np.ndarray:
        """Hold ``array`` for the plan's lifetime and return it."""
        self._keep.append(array)
        return array

    def group(self, kind: str, function: int, vrs: list[int], bus_index: list[int],
              scale: list[float], offset: list[float], add_index: list[int] | None = None
              ) -> tuple[Group, np.ndarray]:
        """One fmi2Set/Get call of an FMU over ``vrs``, unit transform if not identity;
        ``add_index``: per variable a bus position added to it before the transform (-1:
        none).

        Returns the group and its array of bus positions (a manipulator may redirect one).
        """
        values = self.keep(np.zeros(len(vrs), dtype=np.float64 if kind == "Real" else np.int32))
        index = self.keep(np.asarray(bus_index, dtype=np.int64))
        transform = any(s != 1.0 for s in scale) or any(o != 0.0 for o in offset)
        group = Group(kind=KINDS[kind], function=function,
                      vrs=pointer(self.keep(np.asarray(vrs, dtype=np.uint32)), c_uint),
                      n=len(vrs), values=values.ctypes.data, bus_index=pointer(index, c_int64),
                      scale=pointer(self.keep(np.asarray(scale, dtype=np.float64)), c_double)
                      if transform else None,
                      offset=pointer(self.keep(np.asarray(offset, dtype=np.float64)), c_double)
                      if transform else None,
                      add_index=pointer(self.keep(np.asarray(add_index, dtype=np.int64)), c_int64)
                      if add_index and any(i >= 0 for i in add_index) else None)
        return group, index

    def add_slave(self, slave: Slave, groups: list[Group] = ()) -> None:
        if groups:
            array = (Group * len(groups))(*groups)
            self._keep.append(array)
            slave.groups = ctypes.cast(array, POINTER(Group))
        self._slaves.append(slave)

    def index(self, values: list[int]) -> np.ndarray:
        """A kept int64 array of bus positions."""
        return self.keep(np.asarray(values, dtype=np.int64))

    def finish(self) -> None:
        array = (Slave * len(self._slaves))(*self._slaves)
        self._keep.append(array)
        self.plan.slaves = ctypes.cast(array, POINTER(Slave))
        self.plan.n_slaves = len(self._slaves)

    def slave(self, index: int) -> Slave:
        return self.plan.slaves[index]

    # -- calls into the kernel ---------------------------------------------------------
    @property
    def _addresses(self) -> tuple[int, int]:
        return ctypes.addressof(self.plan), ctypes.addressof(self.outcome)

    def run(self, first: int, last: int) -> int:
        return _stepper.run(*self._addresses, first, last)

    def exchange(self, index: int, direction: int) -> int:
        return _stepper.exchange(*self._addresses, index, direction)

    def record(self) -> None:
        _stepper.record(*self._addresses, 0, 0)
