"""Models and the executors that evaluate them in sandboxes: local processes or Dask workers.

A *model* is a small picklable, hashable spec that a sandbox
(:mod:`kiteguard.analysis.runs.sandbox`) turns once into a per-sample function
``Sample -> Outcome`` and keeps: for the AWE system that is one
:class:`~kiteguard.orchestrator.master.System`, built once per sandbox (a
pythonfmu FMU can be instantiated only once per process) and reused for every
run, which resets its FMUs.

:class:`LocalExecutor` drives ``workers`` sandboxes from threads of this
process; :class:`DaskExecutor` submits every sample as a task that runs in a
sandbox of the Dask worker process. Both stream each outcome as it completes
and give the same outcomes bit for bit. ``timeout`` is the per-sample
wall-time limit (s): a run that takes longer is killed and recorded as a
time-out.

How an AWE run becomes an outcome (:meth:`AWEModel.build`): ``g`` is the scenario's
``upset`` measure of its logged signal over the rows logged
(:mod:`kiteguard.orchestrator.upset`; default the maximum of the tether force at the
aircraft); status ``crash`` if the master reports a physical crash (``crashed``:
ground contact, or a logged altitude at or below 0), else ``ok`` if the run completed,
else ``error`` (an FMU error, a non-finite output; the message is kept).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from kiteguard.orchestrator.upset import Upset

from ..awe import TETHER_RUPTURE, awe_observers
from . import rundata, sandbox
from .execution import ExecutionOptions
from .outcomes import CRASH, ERROR, OK, Evaluator, OnResult, Outcome, Sample, complete, outcome_of

KEEP_CSV = ("none", "failures", "all")
WARM_UP_S = 1.0  # s simulated when a sandbox builds a scenario model
_RUN_DROP = ("scenario", "scenario_file", "theta", "stop_time_s", "step_size_s", "seed",
             "status", "error")  # summary fields the record holds elsewhere or the settings


class Model(Protocol):
    """Spec of a per-sample evaluation, built once per sandbox."""

    def build(self) -> Callable[[Sample], Outcome]: ...


@dataclass(frozen=True)
class AWEModel:
    """One scenario run per sample; g = the ``upset``'s measure of a logged signal.

    A sample's ``u`` has d = c * samples_needed(stop_time) + k entries: the 10 Hz
    samples of the scenario's c noise columns (eta_u, eta_v, eta_w, its sensor noises) row
    by row, then its k single values, ``scalar_names``
    (:meth:`~kiteguard.orchestrator.theta.Theta.from_flat`); or it gives a
    ``seed``. With ``keep_csv`` "all" every run, with "failures" every run that
    is not ok or reaches ``threshold``, writes its kept signals (``signals``,
    None: :data:`~kiteguard.analysis.runs.rundata.KEPT_SIGNALS`) to ``csv_dir`` as
    :func:`csv_name` (the folder must be reachable from every worker); the outcome
    names it relative to the folder above ``csv_dir`` (the study directory).
    """

    scenario: str
    overrides: tuple[str, ...] = ()
    fmu_dir: str | None = None
    upset: Upset | None = None  # None: the scenario's
    keep_csv: str = "none"
    csv_dir: str | None = None
    threshold: float = math.inf
    signals: tuple[str, ...] | None = None
    execution: str = ExecutionOptions.execution  # how the built-ins run (same results)

    @property
    def dimension(self) -> int:
        """Number of standard-normal inputs of one run: the noise and the uncertain part."""
        from kiteguard.orchestrator.scenario import load_scenario
        from kiteguard.orchestrator.theta import samples_needed

        scenario = load_scenario(self.scenario, list(self.overrides))
        return len(scenario.noise_columns) * samples_needed(scenario.stop_time) + len(
            scenario.scalar_names)

    def check(self) -> None:
        """Refuse a wrong scenario before any run (raises ScenarioError with every problem)."""
        from kiteguard.orchestrator.interface import check
        from kiteguard.orchestrator.scenario import load_scenario

        check(load_scenario(self.scenario, list(self.overrides)), self.fmu_dir, self.execution)

    def build(self) -> Callable[[Sample], Outcome]:
        """Load the scenario and its FMUs once; return the per-sample evaluation."""
        from kiteguard.orchestrator.master import System
        from kiteguard.orchestrator.scenario import load_scenario
        from kiteguard.orchestrator.theta import Theta

        scenario = load_scenario(self.scenario, list(self.overrides))
        k, columns = len(scenario.scalar_names), len(scenario.noise_columns)
        system = System(scenario, self.fmu_dir, self.execution, awe_observers())
        # the first steps compile the models' kernels (seconds with a cold cache): do it
        # here, so that the per-sample wall-time limit measures simulations only
        system.run(seed=0, stop_time=min(WARM_UP_S, scenario.stop_time))
        upset = self.upset or scenario.upset or TETHER_RUPTURE
        signal = upset.signal
        if signal not in system.log_columns:
            raise ValueError(f"signal {signal!r} is not logged by {self.scenario}")
        if self.keep_csv != "none":  # a declared signal the scenario lacks fails here, once
            rundata.select(system.log_columns, np.zeros((0, len(system.log_columns))),
                           self.signals, also=(signal,))

        def evaluate(sample: Sample) -> Outcome:
            if sample.u is not None:
                result = system.run(theta=Theta.from_flat(sample.u, k, columns))
            else:
                result = system.run(seed=sample.seed)
            summary = result.summary
            g = upset.g(result.time, result.signal(signal))
            if summary.get("crashed"):
                outcome = Outcome(g, CRASH, summary.get("crash_reason"))
            elif summary["status"] == "ok":
                outcome = outcome_of(g)
            else:
                outcome = Outcome(math.nan, ERROR, summary["error"])
            outcome.run = {k: v for k, v in summary.items() if k not in _RUN_DROP}
            failed = outcome.status != OK or outcome.g >= self.threshold
            if self.keep_csv == "all" or (self.keep_csv == "failures" and failed):
                name = csv_name(sample)
                rundata.write(Path(str(self.csv_dir)) / name, result.time,
                              *rundata.select(result.columns, result.data, self.signals,
                                              also=(signal,)))
                outcome.csv = f"{Path(str(self.csv_dir)).name}/{name}"
            return outcome

        return evaluate


def csv_name(sample: Sample) -> str:
    """File name of a sample's kept data: a hash of its theta (or its seed), known to all."""
    if sample.u is None:
        return f"seed{sample.seed}.csv.gz"
    data = np.ascontiguousarray(sample.u, dtype=np.float64).tobytes()
    return hashlib.sha256(data).hexdigest()[:16] + ".csv.gz"


class LocalExecutor(Evaluator):
    """``workers`` local sandboxes, each with its model built once."""

    def __init__(self, model: Model, workers: int, timeout: float | None = None) -> None:
        self.model = model
        self.timeout = timeout
        self._pool = ThreadPoolExecutor(workers, thread_name_prefix="sandbox")
        sandbox.POOL.start(model, workers)

    def map(self, samples: list[Sample], on_result: OnResult | None = None) -> list[Outcome]:
        futures: dict[Future[Outcome], int] = {
            self._pool.submit(sandbox.evaluate, self.model, s, self.timeout): i
            for i, s in enumerate(samples)}
        outcomes: list[Outcome | None] = [None] * len(samples)
        # as_completed waits on every future once; a wait(FIRST_COMPLETED) per completion
        # walks all the pending ones each time, which with 2e4 samples kept this process
        # busy for half a core, beside the sandboxes
        for fut in as_completed(futures):
            i = futures[fut]
            outcomes[i] = fut.result()
            if on_result is not None:
                on_result(i, outcomes[i])
        return complete(outcomes)

    def close(self) -> None:
        """Stop the sandboxes."""
        self._pool.shutdown(wait=True, cancel_futures=True)
        sandbox.POOL.close(self.model)

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class DaskExecutor(Evaluator):
    """Dask distributed workers; each worker process keeps its sandboxes between tasks."""

    def __init__(self, model: Model, client: Any, timeout: float | None = None) -> None:
        self.model = model
        self.client = client
        self.timeout = timeout

    def map(self, samples: list[Sample], on_result: OnResult | None = None) -> list[Outcome]:
        from distributed import as_completed

        futures = {self.client.submit(sandbox.evaluate, self.model, s, self.timeout,
                                      pure=False): i for i, s in enumerate(samples)}
        outcomes: list[Outcome | None] = [None] * len(samples)
        for fut in as_completed(list(futures)):
            i = futures[fut]
            outcomes[i] = (fut.result() if fut.status == "finished" else
                           Outcome(math.nan, ERROR, f"dask task {fut.status}: "
                                                    f"{fut.exception()!r}"))
            if on_result is not None:
                on_result(i, outcomes[i])
        return complete(outcomes)

