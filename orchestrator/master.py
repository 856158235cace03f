"""The co-simulation master: fixed-step Gauss-Seidel stepping of the scenario's FMUs.

Stepping order (documented in the README): at each base step ``t_i = i h``
the noise channels take theta's 10 Hz sample ``floor(10 t_i)``; then each
component due at ``t_i`` (every ``step_size / h``-th base step), in the
scenario's ``order`` (default wind, aircraft, tether_winch, monitor,
controller), gets its inputs from the newest outputs of the others, does
``doStep(t_i, step_size)`` and publishes its outputs. A logged row holds all
signals after the last component's step that ends at the row's time.

All signals live in one float64 vector (the bus). Python lays out a plan of
pointers into preallocated buffers (value references, bus positions, unit
transforms, FMI entry points); the compiled kernel ``_stepper`` walks it, so
a step makes no Python call and allocates nothing. Instances stay loaded: a
:class:`System` runs many times (``fmi2Reset`` between runs), as the
subset-simulation driver needs.
"""

from __future__ import annotations

import ctypes
import json
import math
import sys
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from kiteguard.fmus.common.roles import role_variables

from . import _stepper, fmu_cache
from .cycles import cycle_summary
from .errors import SimulationError
from .interface import Wiring, checked
from .scenario import NOISE_CHANNELS, NOISE_RATE, Scenario, load_scenario
from .theta import noise_samples, theta_from_seed

_FMI_WARNING = 1
_STATUS = {2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal", 5: "fmi2Pending"}
_KINDS = {"Real": 0, "Integer": 1, "Boolean": 2}
_KIND_NAMES = {v: k for k, v in _KINDS.items()}
# Failure codes of the kernel (orchestrator/_stepper.c).
_FAIL_SET, _FAIL_STEP, _FAIL_GET, _FAIL_NOT_FINITE = 1, 2, 3, 4
_CHUNK = 2000  # base steps per kernel call (progress bar and Ctrl-C between calls)


@dataclass
class RunResult:
    """What one run returns: logged time series, column names and the summary."""

    time: np.ndarray
    data: np.ndarray  # shape (rows, signals)
    columns: list[str]  # "role.variable"
    summary: dict[str, Any]

    def signal(self, name: str) -> np.ndarray:
        """The logged series of ``role.variable``."""
        return self.data[:, self.columns.index(name)]


@dataclass
class _Instance:
    """One loaded FMU filling a role, with its constant and parameter values."""

    role: str
    live: fmu_cache.LiveFMU
    every: int  # steps every ``every`` base steps
    step_size: float
    constants: list[tuple[str, int, Any]] = field(default_factory=list)  # (type, vr, value)
    parameters: list[tuple[str, int, Any]] = field(default_factory=list)

    @property
    def slave(self) -> Any:
        return self.live.slave

    @property
    def messages(self) -> list[str]:
        return self.live.messages


def _address(array: np.ndarray | None) -> int:
    return 0 if array is None else array.ctypes.data


def _function(dll: Any, name: str) -> int:
    return ctypes.cast(getattr(dll, name), ctypes.c_void_p).value or 0


class System:
    """A scenario's FMUs, loaded, checked and wired, ready to run many times.

    >>> system = System(load_scenario("default"))
    >>> result = system.run(seed=3)          # arrays and summary, nothing on disk
    >>> result.signal("tether_winch.force_ground").max()
    """

    def __init__(self, scenario: Scenario, fmu_dir: Path | None = None) -> None:
        self.scenario = scenario
        fmu_dir, descriptions, wiring = checked(scenario, fmu_dir)
        self._theta_file = scenario.theta_file
        self._layout_bus(scenario)
        self._buffers: list[np.ndarray] = []  # everything the plan points into
        words: list[int] = [_address(self.bus), 0, 0, 0, 0, 0, 0, len(self.columns),
                            len(scenario.order)]
        self.instances = []
        for role in scenario.order:
            inst, component_words = self._instantiate(role, descriptions[role],
                                                      scenario.fmu_path(role, fmu_dir), wiring)
            self.instances.append(inst)
            words += component_words
        self._plan = np.asarray(words, dtype=np.int64)
        self._steps = np.asarray([scenario.step_size] + [i.step_size for i in self.instances])
        self._start_values = self._output_starts(descriptions)
        self._log_index = np.asarray([self.columns.index(s) for s in
                                      (scenario.log_signals or self.columns)], dtype=np.int64)
        self.log_columns = [self.columns[i] for i in self._log_index]

    # -- set-up ---------------------------------------------------------------------------
    def _layout_bus(self, scenario: Scenario) -> None:
        self.columns = [f"noise.{c}" for c in NOISE_CHANNELS]
        for role in scenario.order:
            self.columns += [f"{role}.{var['name']}" for var in role_variables(role, "output")]
        self._where = {name: i for i, name in enumerate(self.columns)}
        self.bus = np.zeros(len(self.columns))

    def _output_starts(self, descriptions: dict[str, Any]) -> np.ndarray:
        starts = np.zeros(len(self.columns))
        for role, md in descriptions.items():
            comp = self.scenario.components[role]
            by_name = {v.name: v for v in md.modelVariables}
            for var in role_variables(role, "output"):
                vmap = comp.fmu_name(var["name"])
                start = by_name[vmap.name].start
                if start is not None:
                    value = float(start in (True, "true", "1") if var["type"] == "Boolean"
                                  else float(start))
                    index = self._where[f"{role}.{var['name']}"]
                    starts[index] = (value - vmap.offset) / vmap.scale
        return starts

    def _instantiate(self, role: str, md: Any, path: Path,
                     wiring: Wiring) -> tuple[_Instance, list[int]]:
        """Load the FMU and lay out its plan words: inputs to set, outputs to get."""
        scenario = self.scenario
        comp = scenario.components[role]
        live = fmu_cache.live_fmu(path, role)
        inst = _Instance(role, live, round(comp.step_size / scenario.step_size), comp.step_size)
        vr_of = {v.name: v.valueReference for v in md.modelVariables}
        type_of = {v.name: v.type for v in md.modelVariables}
        sets: dict[str, list[tuple[int, int, float, float]]] = {}
        for var, src in wiring.of(role).items():
            vmap = comp.fmu_name(var)
            type_ = type_of[vmap.name]
            if isinstance(src, tuple):
                sets.setdefault(type_, []).append((vr_of[vmap.name], self._where[
                    f"{src[0]}.{src[1]}"], vmap.scale, vmap.offset))
            else:
                inst.constants.append((type_, vr_of[vmap.name], vmap.scale * src + vmap.offset
                                       if type_ == "Real" else src))
        gets: dict[str, list[tuple[int, int, float, float]]] = {}
        for var in role_variables(role, "output"):
            vmap = comp.fmu_name(var["name"])
            gets.setdefault(var["type"], []).append((vr_of[vmap.name], self._where[
                f"{role}.{var['name']}"], vmap.scale, vmap.offset))
        inst.parameters = [(type_of[n], vr_of[n], v) for n, v in comp.parameters.items()]
        dll = live.slave.dll
        words = [live.slave.component, inst.every, _function(dll, "fmi2DoStep"),
                 len(sets), len(gets)]
        for kind, groups in (("Set", sets), ("Get", gets)):
            for type_, entries in groups.items():
                words += self._group_words(_function(dll, f"fmi2{kind}{type_}"), type_, entries)
        return inst, words

    def _group_words(self, function: int, type_: str,
                     entries: list[tuple[int, int, float, float]]) -> list[int]:
        vrs, index, scale, offset = (list(x) for x in zip(*entries, strict=True))
        arrays = [np.asarray(vrs, dtype=np.uint32),
                  np.zeros(len(vrs), dtype=np.float64 if type_ == "Real" else np.int32),
                  np.asarray(index, dtype=np.int64)]
        transform = [None, None]
        if any(s != 1.0 for s in scale) or any(o != 0.0 for o in offset):
            transform = [np.asarray(scale, dtype=np.float64), np.asarray(offset, dtype=np.float64)]
        self._buffers += arrays + [a for a in transform if a is not None]
        return [_KINDS[type_], function, _address(arrays[0]), len(vrs), _address(arrays[1]),
                _address(arrays[2]), _address(transform[0]), _address(transform[1])]

    # -- running --------------------------------------------------------------------------
    def run(self, theta: np.ndarray | None = None, seed: int | None = None,
            stop_time: float | None = None, progress: bool = False) -> RunResult:
        """Run once and return the logged arrays and the summary (nothing is written).

        The noise is ``theta`` (shape (n, 3), 10 Hz standard-normal samples) if
        given, else drawn from ``seed``, else from the scenario's seed or theta
        file. A failed run returns ``status: error`` and the rows up to the failure.
        The summary includes the pumping-cycle fields of :func:`cycle_summary`,
        computed from the logged rows (up to the failure, if the run failed).
        """
        sc = self.scenario
        stop = sc.stop_time if stop_time is None else stop_time
        steps = round(stop / sc.step_size)
        if theta is not None:
            source = "explicit"
        elif seed is None and sc.seed is None and self._theta_file is not None:
            theta, source = noise_samples(self._theta_file, stop), str(self._theta_file)
        else:
            seed = seed if seed is not None else (sc.seed if sc.seed is not None else 0)
            theta, source = theta_from_seed(seed, stop), "seed"
        theta = np.ascontiguousarray(theta, dtype=np.float64)
        needed = math.ceil(stop * NOISE_RATE - 1e-9)
        if theta.ndim != 2 or theta.shape[1] != 3 or theta.shape[0] < needed:
            raise ValueError(f"theta must have shape (>= {needed}, 3) for {stop} s, "
                             f"got {theta.shape}")
        log_every = round(sc.log_interval / sc.step_size)
        log = np.zeros((steps // log_every + 1, len(self._log_index)))
        summary: dict[str, Any] = {
            "scenario": sc.name, "scenario_file": sc.file, "seed": seed, "theta": source,
            "stop_time_s": stop, "step_size_s": sc.step_size, "steps": 0, "status": "ok",
            "error": None,
        }
        started = _time.perf_counter()
        row = 0
        bar = _progress(steps, sc.name) if progress else None
        try:
            self._initialize(theta, stop)
            np.take(self.bus, self._log_index, out=log[0])
            row = 1
            row = self._loop(theta, steps, log, log_every, bar)
        except SimulationError as exc:
            summary["status"], summary["error"] = "error", str(exc)
            summary["steps"], row = exc.steps_done, exc.rows_done
        else:
            summary["steps"] = steps
        finally:
            if bar is not None:
                bar.close()
        summary["wall_time_s"] = _time.perf_counter() - started
        times = np.arange(row) * sc.log_interval
        summary.update(cycle_summary(times, dict(zip(self.log_columns, log[:row].T,
                                                     strict=True)), summary["error"]))
        return RunResult(times, log[:row], list(self.log_columns), summary)

    def _initialize(self, theta: np.ndarray, stop: float) -> None:
        # Until a component has published its outputs, the bus holds their start values.
        self.bus[:] = self._start_values
        self.bus[0:3] = theta[0]
        for index, inst in enumerate(self.instances):
            s, stage = inst.slave, "fmi2Reset"
            try:
                if inst.live.used:
                    status = s.dll.fmi2Reset(s.component)
                    if status > _FMI_WARNING:
                        raise RuntimeError(_STATUS.get(status, status))
                inst.live.used = True
                stage = "fmi2SetupExperiment"
                s.setupExperiment(startTime=0.0, stopTime=stop)
                stage = "fmi2EnterInitializationMode"
                s.enterInitializationMode()
                for type_, vr, value in inst.parameters + inst.constants:
                    stage = f"fmi2Set{type_} of parameter or constant input (vr {vr})"
                    getattr(s, f"set{type_}")([vr], [value])
                self._exchange(index, 0, 0.0)
                stage = "fmi2ExitInitializationMode"
                errors = inst.live.errors
                s.exitInitializationMode()
                if inst.live.errors > errors:
                    raise RuntimeError("the FMU logged an error")
            except SimulationError:
                raise
            except Exception as exc:  # fmpy raises FMICallException; report the FMU's words
                raise SimulationError(self.scenario.file, inst.role, "", 0.0,
                                      f"{stage} failed ({exc}){self._last_message(inst)}"
                                      ) from None
            self._exchange(index, 1, 0.0)
        if not np.isfinite(self.bus.sum()):
            raise self._not_finite(0.0, 0, 0)

    @staticmethod
    def _last_message(inst: _Instance) -> str:
        return f"; FMU says: {inst.messages[-1]}" if inst.messages else ""

    def _exchange(self, index: int, direction: int, t: float) -> None:
        """Set (0) or get (1) the bus variables of component ``index`` through the kernel."""
        status, kind = _stepper.exchange(self._plan.ctypes.data, index, direction)
        if status:
            inst = self.instances[index]
            call = f"fmi2{'Get' if direction else 'Set'}{_KIND_NAMES[kind]}"
            raise SimulationError(self.scenario.file, inst.role, "", t,
                                  f"{call} returned {_STATUS.get(status, status)}"
                                  f"{self._last_message(inst)}")

    def _loop(self, theta: np.ndarray, steps: int, log: np.ndarray, log_every: int,
              bar: Any) -> int:
        plan = self._plan
        plan[1:7] = [theta.ctypes.data, len(theta), log.ctypes.data, self._log_index.ctypes.data,
                     len(self._log_index), log_every]
        done, row = 0, 1
        while done < steps:
            last = min(done + _CHUNK, steps)
            reached, row, code, index, status, kind = _stepper.run(
                plan.ctypes.data, self._steps.ctypes.data, done, last, row)
            if bar is not None:
                bar.update(reached - done)
            done = reached
            if code:
                raise self._failure(code, index, status, kind, done, row)
        return row

    def _failure(self, code: int, index: int, status: int, kind: int, done: int,
                 row: int) -> SimulationError:
        """The error of a kernel failure at base step ``done``."""
        h = self.scenario.step_size
        if code == _FAIL_NOT_FINITE:
            return self._not_finite(done * h, done, row)
        inst = self.instances[index]
        call = {_FAIL_SET: f"fmi2Set{_KIND_NAMES.get(kind, '')}", _FAIL_STEP: "fmi2DoStep",
                _FAIL_GET: f"fmi2Get{_KIND_NAMES.get(kind, '')}"}[code]
        return SimulationError(self.scenario.file, inst.role, "", done * h,
                               f"{call} returned {_STATUS.get(status, status)}"
                               f"{self._last_message(inst)}", done, row)

    def _not_finite(self, t: float, steps_done: int, rows_done: int) -> SimulationError:
        bad = int(np.flatnonzero(~np.isfinite(self.bus))[0])
        role, var = self.columns[bad].split(".", 1)
        return SimulationError(self.scenario.file, role, var, t,
                               f"output is {self.bus[bad]} (not finite)", steps_done, rows_done)


def _progress(total: int, name: str) -> Any:
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=name, unit="step", leave=False)


def write_csv(result: RunResult, path: Path) -> None:
    """CSV with a ``time`` column and one ``role.variable`` column per signal.

    Numbers are written with 17 significant digits, so a run is reproduced
    bit for bit from its CSV and equal runs give byte-identical files.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    table = np.column_stack([result.time, result.data]) if len(result.time) else np.zeros(
        (0, len(result.columns) + 1))
    np.savetxt(path, table, delimiter=",", fmt="%.17g", header=",".join(
        ["time"] + result.columns), comments="")


def run_scenario(path: str | Path, out: Path | None = None, seed: int | None = None,
                 overrides: list[str] | None = None, fmu_dir: Path | None = None,
                 progress: bool = False) -> RunResult:
    """Load, run and write ``OUT/<name>.csv`` and ``OUT/summary.json``."""
    scenario = load_scenario(path, overrides)
    out = Path(out) if out is not None else scenario.output
    result = System(scenario, fmu_dir).run(seed=seed, progress=progress)
    write_csv(result, out / f"{scenario.name}.csv")
    result.summary["csv"] = str(out / f"{scenario.name}.csv")
    (out / "summary.json").write_text(json.dumps(result.summary, indent=1) + "\n")
    return result

