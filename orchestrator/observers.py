"""Observers: what watches a run without changing it.

An observer ``attach``es to the plan before the first run (the built-in ones
switch on work the stepping kernel does natively, so a step makes no Python
call) and ``finish``es each run with fields for its summary. The recorder, the CSV
stream and the NaN/Inf check are generic; an application adds its own observers (the
AWE layer's pumping-cycle metrics, :mod:`kiteguard.analysis.awe`) through
``System(observers=...)``.
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from .plan import PlanBuilder, pointer


class Observer(Protocol):
    def attach(self, builder: PlanBuilder) -> None:
        """Lay out what the observer needs in the plan (once per System)."""

    def finish(self, result: Any) -> dict[str, Any]:
        """Summary fields of a finished (or failed) run."""


class RowObserver(Protocol):
    """An observer that also sees the recorded rows as they come (between kernel calls)."""

    def new_rows(self, recorder: TimeSeriesRecorder, first: int, last: int) -> None:
        """Rows ``first..last-1`` of ``recorder`` are new."""


class TimeSeriesRecorder:
    """Records ``columns`` of the bus every ``every`` base steps, into one preallocated array."""

    def __init__(self, columns: list[str], bus_index: list[int], every: int,
                 interval: float) -> None:
        self.columns = columns
        self.every = every
        self.interval = interval  # s between rows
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


class CsvFile:
    """Streams the recorded rows into a CSV as the run goes, so a failure or kill keeps them.

    The file is opened (and its header written) before the first step; the format is
    :func:`~.master.write_csv`'s, so a streamed file equals one written at the end.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self._file: Any = None

    def attach(self, builder: PlanBuilder) -> None:
        pass

    def open(self, recorder: TimeSeriesRecorder) -> None:
        """Create the file with its header; raises OSError before anything runs."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "w")  # noqa: SIM115 (open for the whole run)
        self._file.write(",".join(["time"] + recorder.columns) + "\n")
        self._file.flush()

    def new_rows(self, recorder: TimeSeriesRecorder, first: int, last: int) -> None:
        if self._file is None or last <= first:
            return
        table = np.column_stack([np.arange(first, last) * recorder.interval,
                                 recorder.rows[first:last]])
        np.savetxt(self._file, table, delimiter=",", fmt="%.17g")
        self._file.flush()

    def finish(self, result: Any) -> dict[str, Any]:
        if self._file is not None:
            self._file.close()
            self._file = None
        return {"csv": str(self.path)}


class FiniteCheck:
    """Stops a run at the first step after which an output on the bus is NaN or infinite."""

    def attach(self, builder: PlanBuilder) -> None:
        builder.plan.check_finite = 1

    def finish(self, result: Any) -> dict[str, Any]:
        return {}


def standard_observers() -> list[Any]:
    """The observers a System has besides the recorder unless it is given others: NaN check."""
    return [FiniteCheck()]
