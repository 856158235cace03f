"""Observers: what watches a run without changing it.

An observer ``attach``es to the plan before the first run (the built-in ones
switch on work the stepping kernel does natively, so a step makes no Python
call) and ``finish``es each run with fields for its summary. The recorder and
the NaN/Inf check are generic; the pumping-cycle metrics
(:mod:`.pumping_cycles`) are the AWE-specific observer the standard set adds.
"""

from __future__ import annotations

import ctypes
from typing import Any, Protocol

import numpy as np

from .plan import PlanBuilder, pointer


class Observer(Protocol):
    def attach(self, builder: PlanBuilder) -> None:
        """Lay out what the observer needs in the plan (once per System)."""

    def finish(self, result: Any) -> dict[str, Any]:
        """Summary fields of a finished (or failed) run."""


class TimeSeriesRecorder:
    """Records ``columns`` of the bus every ``every`` base steps, into one preallocated array."""

    def __init__(self, columns: list[str], bus_index: list[int], every: int) -> None:
        self.columns = columns
        self.every = every
        self._index = np.asarray(bus_index, dtype=np.int64)
        self.rows = np.zeros((0, len(columns)))

    def attach(self, builder: PlanBuilder) -> None:
        plan = builder.plan
        plan.log_index = pointer(builder.keep(self._index), ctypes.c_int64)
        plan.log_columns, plan.log_every = len(self.columns), self.every
        self._builder = builder

    def start(self, steps: int) -> None:
        """Room for the rows of a run of ``steps`` base steps (plus the initial row)."""
        if len(self.rows) != steps // self.every + 1:
            self.rows = np.zeros((steps // self.every + 1, len(self.columns)))
        plan = self._builder.plan
        plan.log = pointer(self.rows, ctypes.c_double)
        plan.log_rows = len(self.rows)

    def finish(self, result: Any) -> dict[str, Any]:
        return {}


class FiniteCheck:
    """Stops a run at the first step after which an output on the bus is NaN or infinite."""

    def attach(self, builder: PlanBuilder) -> None:
        builder.plan.check_finite = 1

    def finish(self, result: Any) -> dict[str, Any]:
        return {}


def standard_observers() -> list[Any]:
    """The observers every kiteguard run has besides the recorder: NaN check, cycle metrics."""
    from .pumping_cycles import PumpingCycleMetrics

    return [FiniteCheck(), PumpingCycleMetrics()]
