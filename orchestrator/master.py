"""The co-simulation master: a fixed-step Gauss-Seidel algorithm over slaves.

Stepping order (documented in ``docs/scenarios.md``): at each base step ``t_i = i h`` the
noise channels take theta's 10 Hz sample ``floor(10 t_i)``; then each component
due at ``t_i`` (every ``step_size / h``-th base step), in the scenario's ``order``,
gets its inputs from the newest outputs of the others, steps from ``t_i`` by its
step size and publishes its outputs. A logged row holds all signals after the
last component's step that ends at the row's time.

All signals live in one float64 vector, the bus: the noise, every role's outputs,
then one slot per constant input and per override. :class:`System` lays out the
plan once (:mod:`.plan`); the compiled kernel walks it, calling FMU slaves
through their FMI entry points and in-process slaves through their ``step``.
Observers (:mod:`.observers`) record and check; manipulators (the noise feed,
the scenario's overrides) change inputs on a schedule. A System runs many times,
as the subset-simulation driver needs; FMU instances are reset between runs.
"""

from __future__ import annotations

import ctypes
import json
import math
import sys
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kiteguard.fmus.common.roles import role_variables

from . import _stepper
from .errors import Problem, ScenarioError, SimulationError
from .interface import Checked, check
from .observers import CsvFile, TimeSeriesRecorder, standard_observers
from .plan import FMI_STATUS, KIND_NAMES, PlanBuilder, pointer
from .registry import builtin_model_class
from .scenario import NOISE_CHANNELS, NOISE_RATE, Scenario, load_scenario
from .slaves import FmuSlave, InProcessSlave, SlaveFailure
from .theta import Theta, read_theta
from .uncertain import bounds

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


class System:
    """A scenario's components, loaded, checked and wired, ready to run many times.

    >>> system = System(load_scenario("default"))
    >>> result = system.run(seed=3)          # arrays and summary, nothing on disk
    >>> result.signal("tether_winch.force_ground").max()

    ``execution`` (``"fmu"`` or ``"in_process"``; default: the scenario's) says how
    the built-in components run; ``observers`` replaces the standard ones (the NaN
    check; the recorder is always there): an application passes its own here, as the
    AWE layer does its pumping-cycle metrics (:func:`kiteguard.analysis.awe.awe_observers`).
    """

    def __init__(self, scenario: Scenario | Checked, fmu_dir: Path | None = None,
                 execution: str | None = None, observers: list[Any] | None = None) -> None:
        checked = scenario if isinstance(scenario, Checked) else check(scenario, fmu_dir,
                                                                       execution)
        self.scenario = sc = checked.scenario
        self.execution = checked.execution
        self.slaves = [self._slave(checked, role) for role in sc.order]
        self._lay_out_bus()
        inputs = {slave.role: self._wire(checked, slave) for slave in self.slaves}
        self._override_sources = [dict(inputs[o.role])[o.variable] for o in sc.overrides]
        self._windows = [o.window(0.0, sc.stop_time) for o in sc.overrides]  # a run's: _draw
        self.bus = np.zeros(len(self.columns) + len(self._slot_values) + len(sc.overrides))
        self.builder = builder = PlanBuilder(self.bus, sc.step_size, self._where)
        builder.plan.noise_rate, builder.plan.noise_index = NOISE_RATE, 0
        builder.plan.theta_columns = len(sc.noise_columns)
        for slave in self.slaves:
            outputs = [(v["name"], self._where[f"{slave.role}.{v['name']}"])
                       for v in role_variables(slave.role, "output")]
            added = {e.variable: self._where[e.column] for e in sc.sensor_noise
                     if e.role == slave.role}
            slave.lay_out(builder, inputs[slave.role], outputs,
                          round(slave.component.step_size / sc.step_size), added)
        builder.finish()
        if sc.stop_when is not None:
            builder.plan.stop_index = self._where[sc.stop_when[0]]
            builder.plan.stop_above = sc.stop_when[1]
        logged = sc.log_signals or self.columns
        self.recorder = TimeSeriesRecorder(list(logged), [self._where[s] for s in logged],
                                           round(sc.log_interval / sc.step_size),
                                           sc.log_interval)
        self.observers = [self.recorder] + (standard_observers() if observers is None
                                            else list(observers))
        for observer in self.observers:
            observer.attach(builder)
        self.log_columns = self.recorder.columns
        self._uncertain = [(entry, next(s for s in self.slaves if s.role == entry.role),
                            *bounds(next(v for v in checked.descriptions[entry.role]
                                         .modelVariables if v.name == entry.parameter)))
                           for entry in sc.uncertain]

    # -- set-up ---------------------------------------------------------------------------
    @staticmethod
    def _slave(checked: Checked, role: str) -> FmuSlave | InProcessSlave:
        comp = checked.scenario.components[role]
        path = checked.paths[role]
        if path is None:
            return InProcessSlave(comp, builtin_model_class(role))
        return FmuSlave(comp, path, checked.descriptions[role])

    def _lay_out_bus(self) -> None:
        """The columns: noise (the wind's, then each sensor noise), then every role's outputs;
        their start values."""
        self.columns = [f"noise.{c}" for c in NOISE_CHANNELS] + [
            e.column for e in self.scenario.sensor_noise]
        for slave in self.slaves:
            self.columns += [f"{slave.role}.{v['name']}" for v in role_variables(slave.role,
                                                                                 "output")]
        self._where = {name: i for i, name in enumerate(self.columns)}
        self._slot_values: list[float] = []
        self._start = np.zeros(len(self.columns))
        for slave in self.slaves:
            for v in role_variables(slave.role, "output"):
                start = slave.start_value(v["name"])
                if start is not None:
                    self._start[self._where[f"{slave.role}.{v['name']}"]] = start

    def _slot(self, value: float) -> int:
        self._slot_values.append(float(value))
        return len(self.columns) + len(self._slot_values) - 1

    def _wire(self, checked: Checked, slave: FmuSlave | InProcessSlave) -> list[tuple[str, int]]:
        """(input, bus position) of every input the kernel sets on ``slave``.

        An FMU gets its wired inputs; its constants are set in initialisation only. An
        in-process model gets every input, constants and unconnected ones from a slot.
        An overridden input always reads a slot the override can redirect, and a noisy one is
        always set by the kernel, which adds its noise.
        """
        sources = checked.wiring.of(slave.role)
        overridden = {o.variable for o in self.scenario.overrides if o.role == slave.role} | {
            e.variable for e in self.scenario.sensor_noise if e.role == slave.role}
        wired = []
        for var in role_variables(slave.role, "input"):
            name = var["name"]
            src = sources.get(name)
            if isinstance(src, tuple):
                wired.append((name, self._where[f"{src[0]}.{src[1]}"]))
            elif src is not None and isinstance(slave, FmuSlave) and name not in overridden:
                slave.set_constant(name, src)
            elif src is not None:
                wired.append((name, self._slot(float(src))))
            elif isinstance(slave, InProcessSlave) or name in overridden:
                wired.append((name, self._slot(slave.start_value(name) or 0.0)))
        return wired

    # -- running --------------------------------------------------------------------------
    def run(self, theta: np.ndarray | Theta | None = None, seed: int | None = None,
            stop_time: float | None = None, progress: bool = False,
            csv: Path | None = None) -> RunResult:
        """Run once and return the logged arrays and the summary.

        The input is ``theta`` if given (a :class:`Theta`, or for a scenario without
        uncertain parameters the noise alone, shape (n, 3), 10 Hz standard-normal
        samples), else drawn from ``seed``, else from the scenario's seed or theta
        file. Each uncertain parameter is set from its part of theta before
        initialisation; the summary's ``uncertain`` holds its z and value.
        A failed run returns ``status: error`` and the rows up to the failure;
        the observers' fields then cover those rows. With
        ``csv`` the rows are streamed into that file as they come (opened first, so
        a bad path fails before the run, with OSError); else nothing is written.
        """
        sc = self.scenario
        stop = sc.stop_time if stop_time is None else stop_time
        steps = round(stop / sc.step_size)
        drawn, seed, source = self._theta(theta, seed, stop)
        theta = self._fed(drawn.noise)
        summary: dict[str, Any] = {
            "scenario": sc.name, "scenario_file": sc.file, "seed": seed, "theta": source,
            "stop_time_s": stop, "step_size_s": sc.step_size, "steps": 0, "status": "ok",
            "error": None,
        }
        if sc.scalar_names:
            summary["uncertain"] = self._draw(drawn.uncertain, stop)
        plan, outcome = self.builder.plan, self.builder.outcome
        plan.theta, plan.theta_rows = pointer(theta, ctypes.c_double), len(theta)
        self.recorder.start(steps)
        streams = [CsvFile(Path(csv))] if csv is not None else []
        for stream in streams:
            stream.open(self.recorder)
        self._row_observers = streams + [o for o in self.observers if hasattr(o, "new_rows")]
        outcome.rows_done = outcome.steps_done = 0
        self._rows_handed = 0
        started = _time.perf_counter()
        bar = _progress(steps, sc.name) if progress else None
        try:
            self._initialize(theta, stop)
            self.builder.record()
            bad = self._first_bad_sample(theta, steps)
            finite = steps if bad is None else min(steps, math.ceil(
                bad / NOISE_RATE / sc.step_size - 1e-9))
            done = self._loop(finite, bar)
            stopped = done < finite
            if not stopped and done < steps:
                raise self._bad_noise(theta, bad)
        except SimulationError as exc:
            summary["status"], summary["error"] = "error", str(exc)
        else:
            summary["steps"] = done
            summary["end_reason"] = "stop_when" if stopped else "stop_time"
        finally:
            if bar is not None:
                bar.close()
        if summary["status"] == "error":
            summary["steps"] = int(outcome.steps_done)
        summary["wall_time_s"] = _time.perf_counter() - started
        rows = int(outcome.rows_done)
        result = RunResult(np.arange(rows) * sc.log_interval, self.recorder.rows[:rows].copy(),
                           list(self.log_columns), summary)
        self._rows_seen(rows)
        for observer in self.observers + streams:
            summary.update(observer.finish(result))
        return result

    def _rows_seen(self, rows: int) -> None:
        """Hand the rows recorded since the last call to the row observers."""
        for observer in self._row_observers:
            observer.new_rows(self.recorder, self._rows_handed, rows)
        self._rows_handed = rows

    def _theta(self, theta: np.ndarray | Theta | None, seed: int | None,
               stop: float) -> tuple[Theta, int | None, str]:
        sc = self.scenario
        names, columns = sc.scalar_names, len(sc.noise_columns)
        if theta is not None:
            source = "explicit"
            if not isinstance(theta, Theta):
                if names:
                    raise ValueError(f"the scenario draws the uncertain parameters {names}: "
                                     "theta must be a Theta with their part")
                theta = Theta(theta)
        elif seed is None and sc.seed is None and sc.theta_file is not None:
            theta, source = read_theta(sc.theta_file, stop, names, columns), str(sc.theta_file)
        else:
            seed = seed if seed is not None else (sc.seed if sc.seed is not None else 0)
            theta, source = Theta.from_seed(seed, stop, len(names), len(sc.sensor_noise)), "seed"
        noise = np.ascontiguousarray(theta.noise, dtype=np.float64)
        needed = math.ceil(stop * NOISE_RATE - 1e-9)
        if noise.ndim != 2 or noise.shape[1] != columns or noise.shape[0] < needed:
            raise ValueError(f"theta must have shape (>= {needed}, {columns}) for {stop} s "
                             f"(columns {sc.noise_columns}), got {noise.shape}")
        uncertain = np.asarray(theta.uncertain, dtype=np.float64)
        if uncertain.shape != (len(names),) or not np.isfinite(uncertain).all():
            raise ValueError(f"theta's uncertain part must be {len(names)} finite values "
                             f"({names}), got {uncertain.tolist()}")
        return Theta(noise, uncertain), seed, source

    def _fed(self, noise: np.ndarray) -> np.ndarray:
        """What the kernel feeds: the wind's noise as drawn, each sensor noise's column turned
        into the noise it adds (:meth:`~.sensor_noise.SensorNoise.added`)."""
        if not self.scenario.sensor_noise:
            return noise
        fed = noise.copy()
        for j, entry in enumerate(self.scenario.sensor_noise, start=len(NOISE_CHANNELS)):
            fed[:, j] = entry.added(noise[:, j], NOISE_RATE)
        return fed

    def _draw(self, z: np.ndarray, stop: float) -> dict[str, dict[str, float]]:
        """Hand each slave its uncertain parameters' values and set this run's override
        windows, for the single values ``z``; return z and value by name."""
        drawn: dict[str, dict[str, float]] = {}
        by_slave: dict[FmuSlave | InProcessSlave, list[tuple[str, float]]] = {}
        for (entry, slave, low, high), zk in zip(self._uncertain, z[:len(self._uncertain)],
                                                  strict=True):
            value = entry.value(float(zk), low, high)
            drawn[entry.name] = {"z": float(zk), "value": value}
            by_slave.setdefault(slave, []).append((entry.parameter, value))
        for slave, values in by_slave.items():
            slave.draw(values)
        onsets = iter(z[len(self._uncertain):])
        self._windows = []
        for k, o in enumerate(self.scenario.overrides):
            zk = float(next(onsets)) if o.onset else None
            self._windows.append(o.window(zk, stop))
            if o.onset:
                drawn[f"manipulators.{k}.start"] = {"z": zk, "value": self._windows[-1][0]}
        return drawn

    def _initialize(self, theta: np.ndarray, stop: float) -> None:
        """Start values on the bus, then each slave in order: initialise, publish outputs."""
        n = len(self.columns)
        self.bus[:n] = self._start
        slots = n + len(self._slot_values)
        self.bus[n:slots] = self._slot_values
        self.bus[slots:] = [0.0 if o.hold else float(o.value) for o in self.scenario.overrides]
        self.bus[0:len(self.scenario.noise_columns)] = theta[0]
        for index, slave in enumerate(self.slaves):
            try:
                slave.initialize(stop, lambda index=index: self._exchange(index, 0, 0.0))
            except SlaveFailure as exc:
                raise SimulationError(self.scenario.file, slave.role, "", 0.0, str(exc)) from None
            self._exchange(index, 1, 0.0)
        self._apply_overrides(0)
        if not np.isfinite(self.bus.sum()):
            raise self._not_finite(0.0)

    def _exchange(self, index: int, direction: int, t: float) -> None:
        """Set (0) or get (1) the bus variables of slave ``index`` through the kernel."""
        if self.builder.exchange(index, direction):
            outcome = self.builder.outcome
            slave = self.slaves[index]
            call = f"fmi2{'Get' if direction else 'Set'}{KIND_NAMES[int(outcome.kind)]}"
            raise SimulationError(self.scenario.file, slave.role, "", t,
                                  f"{call} returned {FMI_STATUS.get(outcome.status)}"
                                  f"{slave.last_message()}")

    def _loop(self, steps: int, bar: Any) -> int:
        """Step to ``steps`` (or the stop condition); return the base steps done."""
        events = sorted({e for e in self._override_events() if 0 < e < steps} | {steps})
        done = 0
        for event in events:
            while done < event:
                last = min(done + _CHUNK, event)
                code = self.builder.run(done, last)
                reached = int(self.builder.outcome.steps_done)
                if bar is not None:
                    bar.update(reached - done)
                self._rows_seen(int(self.builder.outcome.rows_done))
                done = reached
                if code == _stepper.STOPPED:
                    return done
                if code:
                    raise self._failure(code)
            self._apply_overrides(done)
        return done

    def _first_bad_sample(self, theta: np.ndarray, steps: int) -> int | None:
        """The first theta sample a run of ``steps`` takes that is not finite, if any."""
        needed = math.ceil(steps * self.scenario.step_size * NOISE_RATE - 1e-9)
        bad = np.flatnonzero(~np.isfinite(theta[:needed]).all(axis=1))
        return int(bad[0]) if bad.size else None

    def _bad_noise(self, theta: np.ndarray, row: int) -> SimulationError:
        channel = int(np.flatnonzero(~np.isfinite(theta[row]))[0])
        return SimulationError(self.scenario.file, "noise", self.scenario.noise_columns[channel],
                               row / NOISE_RATE, f"theta sample {row} is {theta[row, channel]} "
                               "(not finite)")

    # -- manipulators: the scenario's overrides ---------------------------------------------
    def _override_events(self) -> list[int]:
        h = self.scenario.step_size
        return [round(t / h) for window in self._windows for t in window if math.isfinite(t)]

    def _apply_overrides(self, step: int) -> None:
        """Point each overridden input at its override slot while it is active; a "hold"
        override takes the input's value at its first step."""
        h, base = self.scenario.step_size, len(self.columns) + len(self._slot_values)
        for k, (o, (start, stop)) in enumerate(zip(self.scenario.overrides, self._windows,
                                                   strict=True)):
            slave = next(s for s in self.slaves if s.role == o.role)
            array, position = slave.index_of[o.variable]
            source = self._override_sources[k]
            first = round(start / h)
            active = first <= step < (round(stop / h) if math.isfinite(stop) else math.inf)
            if o.hold and step == first:
                self.bus[base + k] = self.bus[source]
            array[position] = base + k if active else source

    # -- failures -------------------------------------------------------------------------
    def _failure(self, code: int) -> SimulationError:
        outcome = self.builder.outcome
        t = int(outcome.steps_done) * self.scenario.step_size
        if code == _stepper.FAIL_NOT_FINITE:
            return self._not_finite(t)
        slave = self.slaves[int(outcome.slave)]
        if code in (_stepper.FAIL_STEP, _stepper.FAIL_EXCEPTION):
            message = slave.step_failure(int(outcome.status), t)
        else:
            call = "fmi2Set" if code == _stepper.FAIL_SET else "fmi2Get"
            message = (f"{call}{KIND_NAMES.get(int(outcome.kind), '')} returned "
                       f"{FMI_STATUS.get(int(outcome.status))}{slave.last_message()}")
        return SimulationError(self.scenario.file, slave.role, "", t, message)

    def _not_finite(self, t: float) -> SimulationError:
        bad = int(np.flatnonzero(~np.isfinite(self.bus[:len(self.columns)]))[0])
        role, var = self.columns[bad].split(".", 1)
        return SimulationError(self.scenario.file, role, var, t,
                               f"output is {self.bus[bad]} (not finite)")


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
                 progress: bool = False, execution: str | None = None,
                 observers: list[Any] | None = None) -> RunResult:
    """Load, run and write ``OUT/<name>.csv`` and ``OUT/summary.json``.

    ``observers`` as for :class:`System` (``kiteguard run`` passes the AWE layer's).
    """
    scenario = load_scenario(path, overrides)
    out = Path(out) if out is not None else scenario.output
    system = System(scenario, fmu_dir, execution, observers)
    try:
        result = system.run(seed=seed, progress=progress, csv=out / f"{scenario.name}.csv")
        result.summary["execution"] = system.execution
        (out / "summary.json").write_text(json.dumps(result.summary, indent=1) + "\n")
    except OSError as exc:
        raise ScenarioError([Problem(scenario.file, f"cannot write the run directory {out}: "
                                     f"{exc.strerror or exc}", key="logging.output")]) from None
    return result
