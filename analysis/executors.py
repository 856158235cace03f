"""Batch limit states evaluated in worker processes (local 'spawn' pool or Dask distributed).

A *model* is a small picklable, hashable spec that a worker turns once into a
per-sample function ``u -> g`` and keeps in a worker-local cache
(``_MODELS``): for the AWE system that is one :class:`~kiteguard.orchestrator.
master.System`, built once per process (a pythonfmu FMU can be instantiated
only once per process) and reused for every run, which resets its FMUs.
Evaluations in one process are serialised by a lock, so a Dask worker with
several threads still never runs (or builds) two Systems at once; start
Dask workers with ``--nthreads 1`` to get one simulation per process.

Both executors implement :class:`~kiteguard.analysis.subset.LimitState`: they
stream results through ``on_result`` as samples complete. A sample whose
evaluation raises (including a failed build, or a worker process that died)
gets status error with the message; it is never given a ``g``.
"""

from __future__ import annotations

import hashlib
import math
import multiprocessing
import threading
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from .subset import Batch, OnResult

FORCE_SIGNAL = "tether_winch.force_ground"


class Model(Protocol):
    """Spec of a per-sample limit state, built once per worker process."""

    def build(self) -> Callable[[np.ndarray], float]: ...


@dataclass(frozen=True)
class AWEModel:
    """g(u) = max over the run of a logged signal (default: the ground tether force, N).

    ``u`` has d = 3 * samples_needed(stop_time) entries; theta = ``u.reshape(-1, 3)``
    (10 Hz samples of eta_u, eta_v, eta_w). With ``keep_csv`` "all" every run, with
    "failures" every run at or above ``threshold`` (and every failed simulation, up to
    its failure) writes its CSV to ``csv_dir`` as :func:`csv_name` (the folder must be
    reachable from every worker).
    """

    scenario: str
    overrides: tuple[str, ...] = ()
    fmu_dir: str | None = None
    signal: str = FORCE_SIGNAL
    keep_csv: str = "none"  # which runs write their CSV to csv_dir: none, failures or all
    csv_dir: str | None = None
    threshold: float = math.inf  # g at or above it is a failure (for keep_csv "failures")

    @property
    def dimension(self) -> int:
        """Number of standard-normal inputs of one run."""
        from kiteguard.orchestrator.scenario import load_scenario
        from kiteguard.orchestrator.theta import samples_needed

        return 3 * samples_needed(load_scenario(self.scenario, list(self.overrides)).stop_time)

    def build(self) -> Callable[[np.ndarray], float]:
        """Load the scenario and its FMUs once; return the per-sample g."""
        from kiteguard.orchestrator.master import System, write_csv
        from kiteguard.orchestrator.scenario import load_scenario

        system = System(load_scenario(self.scenario, list(self.overrides)), self.fmu_dir)

        def g(u: np.ndarray) -> float:
            result = system.run(theta=np.asarray(u, dtype=float).reshape(-1, 3))
            ok = result.summary["status"] == "ok"
            value = float(np.max(result.signal(self.signal))) if ok else math.nan
            if self.keep_csv == "all" or (self.keep_csv == "failures"
                                          and not (ok and value < self.threshold)):
                write_csv(result, Path(str(self.csv_dir)) / csv_name(u))
            if not ok:
                raise RuntimeError(f"simulation failed: {result.summary['error']}")
            return value

        return g


def csv_name(u: np.ndarray) -> str:
    """File name of a sample's kept CSV: a hash of its theta, so any process can find it."""
    data = np.ascontiguousarray(u, dtype=np.float64).tobytes()
    return hashlib.sha256(data).hexdigest()[:16] + ".csv"


@dataclass(frozen=True)
class AnalyticModel:
    """One of :mod:`kiteguard.analysis.limit_states`, as a per-sample model."""

    problem: str
    params: tuple[tuple[str, Any], ...] = ()

    def build(self) -> Callable[[np.ndarray], float]:
        """The problem's vectorised g applied to one sample."""
        from .limit_states import make_problem

        fn = make_problem(self.problem, **dict(self.params)).g
        return lambda u: float(fn(np.asarray(u, dtype=float)[None, :])[0])


_MODELS: dict[Any, Callable[[np.ndarray], float] | str] = {}  # worker-local: model -> g or error
_LOCK = threading.Lock()


def _model(model: Model) -> Callable[[np.ndarray], float] | str:
    """The worker's built model (built on first use), or the build's error message."""
    if model not in _MODELS:
        try:
            _MODELS[model] = model.build()
        except Exception as exc:  # recorded for every sample of this worker
            _MODELS[model] = f"model build failed: {type(exc).__name__}: {exc}"
    return _MODELS[model]


def warm(model: Model) -> None:
    """Build the model in this process now (pool initializer; errors are kept for later)."""
    with _LOCK:
        _model(model)


def evaluate_one(model: Model, index: int, u: np.ndarray) -> tuple[int, float, str | None]:
    """Evaluate one sample in this worker: ``(index, g, error)``."""
    with _LOCK:
        fn = _model(model)
        if isinstance(fn, str):
            return index, math.nan, fn
        try:
            value = fn(u)
        except Exception as exc:
            return index, math.nan, f"{type(exc).__name__}: {exc}"
    if not math.isfinite(value):
        return index, math.nan, f"non-finite g: {value}"
    return index, value, None


def _collect(n: int, on_result: OnResult | None) -> tuple[np.ndarray, list[str | None],
                                                          Callable[[int, float, str | None],
                                                                   None]]:
    g = np.full(n, math.nan)
    errors: list[str | None] = ["not evaluated"] * n

    def put(index: int, value: float, error: str | None) -> None:
        g[index], errors[index] = value, error
        if on_result is not None:
            on_result(index, value, error)

    return g, errors, put


class ProcessExecutor:
    """Local worker processes ('spawn'); each builds its model once and keeps it."""

    def __init__(self, model: Model, workers: int) -> None:
        self.model = model
        self.workers = workers
        self._pool = self._start()

    def _start(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=warm, initargs=(self.model,))

    def __call__(self, u: np.ndarray, on_result: OnResult | None = None) -> Batch:
        g, errors, put = _collect(len(u), on_result)
        pending: dict[Future[tuple[int, float, str | None]], int] = {
            self._pool.submit(evaluate_one, self.model, i, row): i for i, row in enumerate(u)}
        broken = False
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                i = pending.pop(fut)
                try:
                    put(*fut.result())
                except BrokenProcessPool as exc:
                    broken = True
                    put(i, math.nan, f"worker process died: {exc}")
        if broken:  # the pool cannot be used again: start a fresh one
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._start()
        return Batch(g, errors)

    def close(self) -> None:
        """Stop the worker processes."""
        self._pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> ProcessExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class DaskExecutor:
    """Dask distributed workers (``client.submit``); models cached per worker process."""

    def __init__(self, model: Model, client: Any) -> None:
        self.model = model
        self.client = client

    def __call__(self, u: np.ndarray, on_result: OnResult | None = None) -> Batch:
        from distributed import as_completed

        g, errors, put = _collect(len(u), on_result)
        futures = {self.client.submit(evaluate_one, self.model, i, row, pure=False): i
                   for i, row in enumerate(u)}
        for fut in as_completed(list(futures)):
            i = futures[fut]
            if fut.status == "finished":
                put(*fut.result())
            else:
                put(i, math.nan, f"dask task {fut.status}: {fut.exception()!r}")
        return Batch(g, errors)
