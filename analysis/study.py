"""Persistent, resumable subset-simulation (or Monte Carlo) studies in a run directory.

Layout of ``OUT/``:

- ``settings.json``: method settings and problem description (a resume must match);
- ``records.jsonl``: one record per evaluated sample, appended and flushed as
  each sample completes: ``id`` (evaluation id, consecutive over the run),
  ``level``, ``chain``, ``step``, ``parent`` / ``origin`` (ids of the state the
  candidate was proposed from and of the chain's seed; -1 at level 0),
  ``seed`` (the run's RNG seed), ``batch`` / ``row`` (where theta is stored),
  ``g``, ``status`` ("ok"/"error"), ``error``;
- ``theta/b<batch>.npy``: every batch's input array (rows = samples), written
  before the batch is evaluated, so theta of record ``r`` is
  ``np.load(f"theta/b{r['batch']:06d}.npy")[r['row']]``;
- ``levels.json``: the levels finished so far (threshold, p, gamma, c.o.v., counts);
- ``summary.json``: the result, written at the end.

Resume: the engine is deterministic given its seed and the ``g`` values, so
a resumed run replays it from the start and takes every completed
evaluation from ``records.jsonl`` (checking that the regenerated batch
equals the stored theta) and evaluates only the missing ones: it ends with
the same result as an uninterrupted run.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import IO, Any

import numpy as np

from .subset import (
    Batch,
    Level,
    LimitState,
    MonteCarloResult,
    OnResult,
    SampleIds,
    SubsetResult,
    monte_carlo,
    subset_simulation,
)


class StudyError(RuntimeError):
    """The run directory does not fit the requested study (exists, other settings, diverged)."""


def _json_float(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


class RunStore:
    """The :class:`~kiteguard.analysis.subset.Recorder` writing (and replaying) a run directory."""

    def __init__(self, out: Path, settings: dict[str, Any], resume: bool = False) -> None:
        self.out = Path(out)
        self.settings = settings
        self.done: dict[int, tuple[float, str | None]] = {}
        self.levels: list[dict[str, Any]] = []
        self.n_reused = 0
        self.n_evaluated = 0
        self._batch = 0
        records = self.out / "records.jsonl"
        stored = self.out / "settings.json"
        if stored.exists():
            if not resume:
                raise StudyError(f"{self.out} holds a study already; resume it or choose "
                                 f"another directory")
            old = json.loads(stored.read_text())
            if old != json.loads(json.dumps(settings)):
                raise StudyError(f"{self.out}: settings differ from the stored study: "
                                 f"{old} != {settings}")
            if records.exists():
                self._load(records)
        (self.out / "theta").mkdir(parents=True, exist_ok=True)
        stored.write_text(json.dumps(settings, indent=1) + "\n")
        self._log: IO[str] = records.open("a")

    def _load(self, records: Path) -> None:
        """Read the completed records; drop a last line cut by a kill."""
        text = records.read_bytes()
        good = text.rfind(b"\n") + 1
        if good < len(text):
            with records.open("r+b") as f:
                f.truncate(good)
        for line in text[:good].decode().splitlines():
            rec = json.loads(line)
            g = math.nan if rec["g"] is None else float(rec["g"])
            self.done[int(rec["id"])] = (g, rec["error"])

    def evaluate(self, limit_state: LimitState, u: np.ndarray, ids: SampleIds,
                 on_result: OnResult | None) -> Batch:
        """Evaluate the rows not yet recorded, record each as it completes."""
        b = self._batch
        self._batch += 1
        path = self.out / "theta" / f"b{b:06d}.npy"
        if path.exists():
            if not np.array_equal(np.load(path), u):
                raise StudyError(f"{path}: the replayed batch differs from the stored one")
        else:
            tmp = path.with_suffix(".tmp.npy")
            np.save(tmp, u)
            os.replace(tmp, path)
        n = len(u)
        g = np.full(n, math.nan)
        errors: list[str | None] = [None] * n
        missing = []
        for i in range(n):
            key = ids.first_id + i
            if key in self.done:
                g[i], errors[i] = self.done[key]
                self.n_reused += 1
                if on_result is not None:
                    on_result(i, g[i], errors[i])
            else:
                missing.append(i)
        if missing:
            rows = np.asarray(missing)

            def record(j: int, value: float, error: str | None) -> None:
                i = int(rows[j])
                g[i], errors[i] = (math.nan if error else value), error
                self._write(ids, b, i, g[i], error, self._kept_csv(u[i]))
                if on_result is not None:
                    on_result(i, g[i], error)

            sub = limit_state(u[rows], record)
            for j, i in enumerate(rows):  # executors that do not stream results
                if ids.first_id + int(i) not in self.done:
                    record(j, float(sub.g[j]), sub.errors[j])
        return Batch(g, errors)

    def _kept_csv(self, u: np.ndarray) -> str | None:
        """Path (relative to the run directory) of the sample's CSV if its run kept one."""
        from .executors import csv_name

        path = self.out / CSV_DIR / csv_name(u)
        return str(path.relative_to(self.out)) if path.is_file() else None

    def _write(self, ids: SampleIds, batch: int, row: int, g: float, error: str | None,
               csv: str | None) -> None:
        key = ids.first_id + row
        rec = {"id": key, "level": ids.level, "chain": int(ids.chain[row]), "step": ids.step,
               "parent": int(ids.parent[row]), "origin": int(ids.origin[row]),
               "seed": self.settings.get("seed"), "batch": batch, "row": row,
               "g": _json_float(g), "status": "error" if error else "ok", "error": error,
               "csv": csv}
        self._log.write(json.dumps(rec) + "\n")
        self._log.flush()
        self.done[key] = (g, error)
        self.n_evaluated += 1

    def level_done(self, level: Level) -> None:
        """Rewrite ``levels.json`` with the levels finished so far."""
        self.levels = [lv for lv in self.levels if lv["index"] < level.index]
        self.levels.append({k: (_json_float(v) if isinstance(v, float) else v)
                            for k, v in level.as_dict().items()})
        (self.out / "levels.json").write_text(json.dumps(self.levels, indent=1) + "\n")

    def close(self) -> None:
        self._log.close()


def _clean(obj: Any) -> Any:
    """Replace non-finite floats by None so the JSON is strict."""
    if isinstance(obj, float):
        return _json_float(obj)
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_clean(v) for v in obj]
    return obj


def run_study(out: Path, limit_state: LimitState, dimension: int, threshold: float,
              method: str = "subset", n_per_level: int = 1000, p_s: float = 0.1,
              n_samples: int = 10_000, seed: int = 0, max_levels: int = 20,
              adapt_every: int = 10, problem: dict[str, Any] | None = None,
              resume: bool = False, progress: bool = False,
              ) -> tuple[SubsetResult | MonteCarloResult, dict[str, Any]]:
    """Run (or resume) a study in ``out``; returns the result and the written summary.

    ``problem`` describes the limit state (stored in the settings, checked on
    resume and copied to the summary, e.g. the exact p_f of a reference problem).
    """
    settings: dict[str, Any] = {"method": method, "dimension": dimension,
                                "threshold": threshold, "seed": seed,
                                "problem": problem or {}}
    if method == "subset":
        settings.update(n_per_level=n_per_level, p_s=p_s, max_levels=max_levels,
                        adapt_every=adapt_every)
    elif method == "monte_carlo":
        settings.update(n_samples=n_samples)
    else:
        raise ValueError(f"unknown method {method!r}")
    store = RunStore(out, settings, resume)
    try:
        result: SubsetResult | MonteCarloResult
        if method == "subset":
            result = subset_simulation(limit_state, dimension, threshold, n_per_level, p_s,
                                       seed, max_levels, adapt_every, recorder=store,
                                       progress=progress)
        else:
            result = monte_carlo(limit_state, dimension, threshold, n_samples, seed,
                                 recorder=store, progress=progress)
    finally:
        store.close()
    summary = {**result.summary(), "problem": problem or {}, "seed": seed,
               "n_simulations": result.n_evaluations,
               "n_reused_on_resume": store.n_reused,
               "n_evaluated_this_session": store.n_evaluated}
    if isinstance(result, SubsetResult):
        summary["cov_lower"] = result.cov
    exact = (problem or {}).get("p_f_exact")
    if exact:
        summary["p_f_ratio"] = result.p_f / exact
    summary = _clean(summary)
    (Path(out) / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    return result, summary


SETTINGS_KEYS = ("n_per_level", "p_s", "seed", "max_levels", "adapt_every")
CSV_DIR = "csv"  # run-directory folder of the kept result CSVs
KEEP_CSV = ("none", "failures", "all")
AWE_THRESHOLD = 2000.0  # N: tether rupture (paper Sec. results)


def run_file(path: Path, out: Path, workers: int | None = None, scheduler: str | None = None,
             resume: bool = False, seed: int | None = None, n_per_level: int | None = None,
             threshold: float | None = None, overrides: list[str] | None = None,
             fmu_dir: Path | None = None, progress: bool = False,
             keep_csv: str = "none") -> dict[str, Any]:
    """Subset simulation of a YAML file: an analytic problem (``problem:`` key) or a scenario.

    ``path`` may also name a built-in scenario (``default``, ...).

    A scenario gives g = max ground tether force (failure at 2000 N unless
    ``threshold``), d = 3 * samples_needed(stop_time), evaluated by ``workers``
    local processes (default: all cores) or the Dask scheduler at ``scheduler``.
    An analytic file holds ``problem`` and its parameters (e.g. ``dimension``,
    ``beta``) plus optional ``n_per_level``, ``p_s``, ``seed``, ``max_levels``,
    ``adapt_every``; it is evaluated in-process unless workers or a scheduler
    are given. ``keep_csv`` (scenarios: none, failures or all) chooses which runs keep
    their result CSV in ``out/csv`` (step B trains on them; the record names the file).
    Returns the summary written to ``out/summary.json``.
    """
    import yaml

    from kiteguard.orchestrator.scenario import builtin_scenarios, resolve_scenario

    from .executors import AnalyticModel, AWEModel, DaskExecutor, Model, ProcessExecutor
    from .limit_states import make_problem
    from .subset import Vectorised

    path = resolve_scenario(path)
    if not Path(path).is_file():
        raise StudyError(f"{path}: no such scenario or problem file (built-in scenarios: "
                         f"{', '.join(builtin_scenarios())})")
    data = yaml.safe_load(Path(path).read_text())
    options = {k: data.pop(k) for k in SETTINGS_KEYS if isinstance(data, dict) and k in data}
    model: Model
    if isinstance(data, dict) and "problem" in data:
        name = data.pop("problem")
        ref = make_problem(name, **data)
        model = AnalyticModel(name, tuple(sorted(data.items())))
        dimension, g_star = ref.dimension, ref.threshold if threshold is None else threshold
        problem = {"kind": "analytic", "name": name, "params": data, "p_f_exact": ref.p_f,
                   "p_f_source": ref.source}
        local: LimitState | None = Vectorised(ref.g) if workers is None and not scheduler \
            else None
    else:
        if keep_csv not in KEEP_CSV:
            raise StudyError(f"keep_csv must be one of {', '.join(KEEP_CSV)}, got {keep_csv!r}")
        g_star = AWE_THRESHOLD if threshold is None else threshold
        model = AWEModel(str(path), tuple(overrides or ()),
                         str(fmu_dir) if fmu_dir is not None else None, keep_csv=keep_csv,
                         csv_dir=str((Path(out) / CSV_DIR).resolve()), threshold=g_star)
        if keep_csv != "none":
            (Path(out) / CSV_DIR).mkdir(parents=True, exist_ok=True)
        dimension = model.dimension
        problem = {"kind": "scenario", "file": str(Path(path).resolve()),
                   "overrides": list(overrides or ()), "signal": model.signal,
                   "theta_layout": "theta = u.reshape(-1, 3)", "keep_csv": keep_csv}
        local = None
    settings = {"n_per_level": n_per_level or options.get("n_per_level", 1000),
                "p_s": options.get("p_s", 0.1), "max_levels": options.get("max_levels", 20),
                "adapt_every": options.get("adapt_every", 10),
                "seed": seed if seed is not None else options.get("seed", 0)}
    client = None
    executor: Any = None
    try:
        if local is not None:
            limit_state = local
        elif scheduler:
            from distributed import Client

            client = Client(scheduler)
            limit_state = DaskExecutor(model, client)
        else:
            executor = ProcessExecutor(model, workers or os.cpu_count() or 1)
            limit_state = executor
        _, summary = run_study(out, limit_state, dimension, g_star, problem=problem,
                               resume=resume, progress=progress, **settings)
    finally:
        if executor is not None:
            executor.close()
        if client is not None:
            client.close()
    return summary
