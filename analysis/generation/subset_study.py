"""Persistent, resumable subset-simulation (or Monte Carlo) studies in a study directory.

Layout of ``OUT/`` (besides the runner's ``settings.json`` and ``records.jsonl``,
see :mod:`kiteguard.analysis.runs.runner`):

- each record also holds ``level``, ``chain``, ``step``, ``parent`` / ``origin``
  (ids of the state the candidate was proposed from and of the chain's seed;
  -1 at level 0), ``seed`` (the study's RNG seed), ``batch`` / ``row`` (where
  theta is stored);
- ``theta/b<batch>.npy``: every batch's input array (rows = samples), written
  before the batch is evaluated, so theta of record ``r`` is
  ``np.load(f"theta/b{r['batch']:06d}.npy")[r['row']]`` (a scenario's flat theta: the
  noise, then its uncertain parameters, as ``settings.json``'s ``problem`` says);
- ``levels.json``: the levels finished so far (threshold, p, gamma, c.o.v., counts);
- ``csv/``: the kept run data (``--keep-csv``), one ``.csv.gz`` per run;
- ``summary.json``, ``ccdf.json`` and ``ccdf.png``: the result, written at the end; a study
  of a scenario records in ``summary.json`` the controller's ``omega_0r`` it flew (a number).

The names are those of :class:`~kiteguard.analysis.runs.layout.StudyLayout`.

Resume: the engine is deterministic given its seed and the outcomes, so a
resumed study replays it from the start, takes every recorded evaluation from
``records.jsonl`` (checking that the regenerated batch equals the stored
theta) and evaluates only the missing ones: it ends with the same result as
an uninterrupted study.

How a run enters the estimate (:mod:`kiteguard.analysis.generation.subset`): ``ok``
gives g; ``crash`` is a failure at every threshold and counts as P(crash)
unless its g already reached the threshold; ``error`` and ``timeout`` are left
out (level 0) or rejected (chains) and reported; a study whose share of them
passes ``max_error_fraction`` says so on stderr and in ``summary.json``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..awe import OMEGA_PARAMETER, TETHER_RUPTURE, controller_parameter
from ..runs.execution import DEFAULT_EXECUTION, ExecutionOptions
from ..runs.layout import StudyLayout
from ..runs.outcomes import Batch, Evaluator, OnResult, Sample
from ..runs.runner import (
    MAX_ERROR_FRACTION,
    Journal,
    StudyError,
    clean,
    error_report,
    open_executor,
    run_ensemble,
    warn_errors,
    write_json,
)
from . import ccdf
from .subset import (
    ADAPT_EVERY,
    DEFAULT_PROPOSAL,
    MAX_LEVELS,
    N_PER_LEVEL,
    P_S,
    Level,
    MonteCarloResult,
    SampleIds,
    SubsetResult,
    monte_carlo,
    subset_simulation,
)

__all__ = ["RunStore", "StudyError", "run_file", "run_study"]


class RunStore:
    """The :class:`~.subset.Recorder` writing (and replaying) a study."""

    def __init__(self, journal: Journal, max_error_fraction: float = MAX_ERROR_FRACTION) -> None:
        self.journal = journal
        self.out = journal.out
        self.layout = journal.layout
        self.max_error_fraction = max_error_fraction
        self.levels: list[dict[str, Any]] = []
        self._batch = 0
        self._warned = False
        self.layout.theta_dir.mkdir(parents=True, exist_ok=True)

    def evaluate(self, limit_state: Evaluator, u: np.ndarray, ids: SampleIds,
                 on_result: OnResult | None) -> Batch:
        """Evaluate the rows not yet recorded, record each as it completes."""
        b = self._batch
        self._batch += 1
        path = self.layout.theta(b)
        if path.exists():
            if not np.array_equal(np.load(path), u):
                raise StudyError(f"{path}: the replayed batch differs from the stored one")
        else:
            tmp = path.with_suffix(".tmp.npy")
            np.save(tmp, u)
            os.replace(tmp, path)
        seed = self.journal.settings.get("seed")
        items = [(ids.first_id + i, Sample(u=u[i]),
                  {"level": ids.level, "chain": int(ids.chain[i]), "step": ids.step,
                   "parent": int(ids.parent[i]), "origin": int(ids.origin[i]), "seed": seed,
                   "batch": b, "row": i}) for i in range(len(u))]
        return Batch.of(run_ensemble(self.journal, limit_state, items, on_result))

    def level_done(self, level: Level) -> None:
        """Rewrite ``levels.json`` with the levels finished so far; warn about errors."""
        self.levels = [lv for lv in self.levels if lv["index"] < level.index]
        self.levels.append(level.as_dict())
        write_json(self.layout.levels, self.levels)
        report = error_report(self.journal.records(), self.max_error_fraction)
        if report["over_limit"] and not self._warned:
            warn_errors(report, f"{self.out} (level {level.index})")
            self._warned = True


def run_study(out: Path, limit_state: Evaluator, dimension: int, threshold: float,
              method: str = "subset", n_per_level: int = N_PER_LEVEL, p_s: float = P_S,
              n_samples: int = 10_000, seed: int = 0, max_levels: int = MAX_LEVELS,
              adapt_every: int = ADAPT_EVERY, proposal: str = DEFAULT_PROPOSAL,
              problem: dict[str, Any] | None = None, resume: bool = False,
              progress: bool = False, max_error_fraction: float = MAX_ERROR_FRACTION,
              recorded: dict[str, Any] | None = None,
              ) -> tuple[SubsetResult | MonteCarloResult, dict[str, Any]]:
    """Run (or resume) a study in ``out``; returns the result and the written summary.

    ``problem`` describes the limit state (stored in the settings, checked on
    resume and copied to the summary, e.g. the exact p_f of a reference problem).
    ``recorded``: settings a later stage reads, as numbers (a scenario's omega_0r), written
    to the summary only, so that studies made before they were recorded still resume.
    """
    settings: dict[str, Any] = {"method": method, "dimension": dimension,
                                "threshold": threshold, "seed": seed,
                                "problem": problem or {}}
    if method == "subset":
        settings.update(n_per_level=n_per_level, p_s=p_s, max_levels=max_levels,
                        adapt_every=adapt_every, proposal=proposal)
    elif method == "monte_carlo":
        settings.update(n_samples=n_samples)
    else:
        raise ValueError(f"unknown method {method!r}")
    journal = Journal(out, settings, resume)
    store = RunStore(journal, max_error_fraction)
    try:
        result: SubsetResult | MonteCarloResult
        if method == "subset":
            result = subset_simulation(limit_state, dimension, threshold, n_per_level, p_s,
                                       seed, max_levels, adapt_every, proposal=proposal,
                                       recorder=store, progress=progress)
        else:
            result = monte_carlo(limit_state, dimension, threshold, n_samples, seed,
                                 recorder=store, progress=progress)
    finally:
        journal.close()
    report = error_report(journal.records(), max_error_fraction)
    summary = {**result.summary(), "problem": problem or {}, **(recorded or {}),
               "seed": seed,
               "n_simulations": result.n_evaluations,
               "n_reused_on_resume": journal.n_reused,
               "n_evaluated_this_session": journal.n_evaluated, "errors": report}
    if isinstance(result, SubsetResult):
        summary["cov_lower"] = result.cov
    exact = (problem or {}).get("p_f_exact")
    if exact:
        summary["p_f_ratio"] = result.p_f / exact
    summary = clean(summary)
    # summary.json last: a study that has one is finished (the pipeline's stage marker)
    ccdf.write(Path(out), result.ccdf, threshold, str((problem or {}).get("name")
                                                       or (problem or {}).get("file", "")))
    write_json(StudyLayout(out).summary, summary)
    warn_errors(report, str(out))
    return result, summary


def _recorded_file(path: str | Path, out: Path, resume: bool) -> str:
    """The scenario as the study records it (:func:`scenario_reference`). A study made before
    built-in scenarios were recorded by name holds the absolute path of the same file: it
    keeps it, so that it still resumes."""
    from kiteguard.orchestrator.scenario import scenario_reference

    reference = scenario_reference(path)
    stored = StudyLayout(out).settings
    if resume and stored.is_file():
        old = (json.loads(stored.read_text()).get("problem") or {}).get("file")
        if old and Path(old).is_file() and scenario_reference(old) == reference:
            return str(old)
    return reference


SETTINGS_KEYS = ("n_per_level", "p_s", "seed", "max_levels", "adapt_every", "proposal")


def run_file(path: Path, out: Path, options: ExecutionOptions = DEFAULT_EXECUTION,
             seed: int | None = None, n_per_level: int | None = None,
             threshold: float | None = None, overrides: list[str] | None = None,
             fmu_dir: Path | None = None, progress: bool = False, keep_csv: str = "none",
             signals: list[str] | None = None, proposal: str | None = None,
             max_levels: int | None = None, adapt_every: int | None = None,
             max_error_fraction: float = MAX_ERROR_FRACTION) -> dict[str, Any]:
    """Subset simulation of a YAML file: an analytic problem (``problem:`` key) or a scenario.

    ``path`` may also name a built-in scenario (``default``, ...).

    A scenario gives g = max of its ``upset`` signal (default the tether force at the
    aircraft; failure above its limit, 2000 N by default, unless ``threshold``), d = 3 *
    samples_needed(stop_time) + its number of uncertain parameters, run as ``options`` say
    (:class:`ExecutionOptions`: local sandboxes or a Dask scheduler, a per-run time limit,
    resume). An analytic file holds
    ``problem`` and its parameters (e.g. ``dimension``, ``beta``) plus optional
    :data:`SETTINGS_KEYS` and ``delay_s``; it is evaluated in this process unless workers or
    a scheduler are given. ``keep_csv`` (scenarios: none, failures or all) chooses which runs
    keep their ``signals`` in ``out/csv`` (step B trains on them; the record names the
    file). Returns the summary written to ``out/summary.json``.
    """
    import yaml

    from kiteguard.orchestrator.scenario import builtin_scenarios, load_scenario, resolve_scenario

    from ..runs.executors import KEEP_CSV, AWEModel
    from ..runs.outcomes import Vectorised
    from .limit_states import AnalyticModel, make_problem

    path = resolve_scenario(path)
    if not Path(path).is_file():
        raise StudyError(f"{path}: no such scenario or problem file (built-in scenarios: "
                         f"{', '.join(builtin_scenarios())})")
    data = yaml.safe_load(Path(path).read_text())
    in_file = {k: data.pop(k) for k in SETTINGS_KEYS if isinstance(data, dict) and k in data}
    model: Any
    recorded: dict[str, Any] = {}
    if isinstance(data, dict) and "problem" in data:
        name = data.pop("problem")
        delay = float(data.pop("delay_s", 0.0))
        ref = make_problem(name, **data)
        model = AnalyticModel(name, tuple(sorted(data.items())), delay)
        dimension, g_star = ref.dimension, ref.threshold if threshold is None else threshold
        problem = {"kind": "analytic", "name": name, "params": data, "p_f_exact": ref.p_f,
                   "p_f_source": ref.source}
        in_process = options.workers is None and not options.scheduler and not delay
    else:
        if keep_csv not in KEEP_CSV:
            raise StudyError(f"keep_csv must be one of {', '.join(KEEP_CSV)}, got {keep_csv!r}")
        scenario = load_scenario(path, list(overrides or ()))
        upset = scenario.upset or TETHER_RUPTURE
        g_star = upset.threshold if threshold is None else threshold
        model = AWEModel(str(path), tuple(overrides or ()),
                         str(fmu_dir) if fmu_dir is not None else None, upset=upset,
                         keep_csv=keep_csv,
                         csv_dir=str(StudyLayout(out).csv.resolve()), threshold=g_star,
                         signals=tuple(signals) if signals else None,
                         execution=options.execution)
        model.check()
        dimension = model.dimension
        problem = {"kind": "scenario", "file": _recorded_file(path, out, options.resume),
                   "overrides": list(overrides or ()), "signal": upset.signal,
                   "upset": upset.to_json(),
                   "theta_layout": "theta = u.reshape(-1, 3)", "keep_csv": keep_csv,
                   "signals": list(signals) if signals else None,
                   "timeout_s": options.timeout}
        columns = scenario.noise_columns
        if scenario.scalar_names or len(columns) > 3:  # else the layout made before the keys
            split = dimension - len(scenario.scalar_names)
            problem["theta_layout"] = (f"noise = u[:{split}].reshape(-1, {len(columns)}) "
                                       f"(columns {', '.join(columns)}); u[{split}:]: the "
                                       "standard-normal values of theta_scalars, in order")
            problem["theta_scalars"] = scenario.scalar_names
            problem["uncertain"] = {e.name: e.to_json() for e in scenario.uncertain}
            problem["sensor_noise"] = {e.name: e.to_json() for e in scenario.sensor_noise}
        recorded[OMEGA_PARAMETER] = controller_parameter(scenario, OMEGA_PARAMETER)
        in_process = False
    settings = {"n_per_level": n_per_level or in_file.get("n_per_level", N_PER_LEVEL),
                "p_s": in_file.get("p_s", P_S),
                "max_levels": max_levels or in_file.get("max_levels", MAX_LEVELS),
                "adapt_every": adapt_every or in_file.get("adapt_every", ADAPT_EVERY),
                "proposal": proposal or in_file.get("proposal", DEFAULT_PROPOSAL),
                "seed": seed if seed is not None else in_file.get("seed", 0)}
    common = {"problem": problem, "recorded": recorded, "resume": options.resume,
              "progress": progress,
              "max_error_fraction": max_error_fraction, **settings}
    if in_process:
        return run_study(out, Vectorised(ref.g), dimension, g_star, **common)[1]
    with open_executor(model, options) as executor:
        return run_study(out, executor, dimension, g_star, **common)[1]
