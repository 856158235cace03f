"""Monte Carlo campaign: one scenario over many seeds, and its per-cycle statistics.

``kiteguard mc SCENARIO --seeds N --out DIR`` runs the scenario once per seed
(``first_seed`` .. ``first_seed + N - 1``) through the ensemble runner
(:mod:`kiteguard.analysis.runs.runner`: local sandboxes or Dask workers, a
per-run wall-time limit, one record per run in ``DIR/records.jsonl`` as it
completes; ``--resume`` continues with the seeds not yet recorded, same
settings required). ``DIR/campaign.json`` holds the settings, the controller's
``omega_0r`` the runs flew (a number, for the stages that compare campaigns) and
:func:`statistics` of all recorded runs: the controller's acceptance figures (cycle power
and duration, traction RMS errors, envelope), the runs by status, the direct Monte Carlo
estimates of P(g >= threshold) (g = max ground tether force of the run),
P(crash) and P(either) with their c.o.v., and the distribution of the
per-cycle tether-force peaks, whose 0.99 quantile places the paper's
threshold predictors (step B), and :func:`threshold_predictors`, how those
predictors would have done on the campaign's cycles (open loop: the predictor
flags, nothing reacts). ``ccdf.json`` / ``ccdf.png`` hold the empirical CCDF of g.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from kiteguard.fmus.common.vehicle import RUPTURE_FORCE

from ..awe import OMEGA_PARAMETER, TETHER_RUPTURE, controller_parameter
from ..runs.execution import DEFAULT_EXECUTION, ExecutionOptions
from ..runs.executors import AWEModel
from ..runs.layout import StudyLayout
from ..runs.outcomes import CRASH, ERROR, TIMEOUT, Batch, Sample
from ..runs.runner import (
    MAX_ERROR_FRACTION,
    clean,
    error_report,
    fly,
    record_outcome,
    warn_errors,
    write_json,
)
from . import ccdf
from .subset import MonteCarloResult, monte_carlo_result

THRESHOLD_MARGINS = (0.08, 0.10, 0.12, 0.14, 0.16)
"""The paper's margins q of the threshold predictors F_t > F_t,set (1 + q)."""


def run_campaign(scenario: str, out: Path, seeds: int, first_seed: int = 0,
                 overrides: Sequence[str] = (), fmu_dir: str | None = None,
                 progress: bool = False, options: ExecutionOptions = DEFAULT_EXECUTION,
                 keep_csv: str = "none", signals: Sequence[str] | None = None,
                 threshold: float | None = None,
                 max_error_fraction: float = MAX_ERROR_FRACTION) -> dict[str, Any]:
    """Run (or resume) a campaign in ``out``; return and write its statistics.

    ``threshold`` None: the limit of the scenario's ``upset`` (2 kN of the tether force at
    the aircraft by default), which also names the signal whose maximum is g.
    The runs go as ``options`` say (:class:`ExecutionOptions`).
    """
    from kiteguard.orchestrator.scenario import load_scenario

    out = Path(out)
    layout = StudyLayout(out)
    loaded = load_scenario(str(scenario), list(overrides))
    upset = loaded.upset or TETHER_RUPTURE
    threshold = upset.threshold if threshold is None else threshold
    settings = {"scenario": str(scenario), "overrides": list(overrides),
                "first_seed": first_seed, "seeds": seeds, "signal": upset.signal,
                "upset": upset.to_json(), "threshold": threshold,
                "keep_csv": keep_csv, "signals": list(signals) if signals else None,
                "timeout_s": options.timeout}
    model = AWEModel(str(scenario), tuple(overrides), fmu_dir, upset=upset, keep_csv=keep_csv,
                     csv_dir=str(layout.csv.resolve()), threshold=threshold,
                     signals=tuple(signals) if signals else None,
                     execution=options.execution)
    model.check()
    items = [(i, Sample(seed=first_seed + i), {"seed": first_seed + i}) for i in range(seeds)]
    records = fly(out, settings, model, items, options,
                  f"{Path(scenario).stem} runs" if progress else None)
    mc = estimate(records, threshold)
    stats = clean({**statistics(records, threshold), "probabilities": mc.summary(),
                   "errors": error_report(records, max_error_fraction)})
    # omega_0r beside the settings, not in them: campaigns made before it was recorded resume
    write_json(layout.campaign, {**settings,
                                 OMEGA_PARAMETER: controller_parameter(loaded, OMEGA_PARAMETER),
                                 **stats})
    ccdf.write(out, mc.ccdf, threshold, f"{Path(scenario).stem}: {len(records)} runs")
    warn_errors(stats["errors"], str(out))
    return stats


def estimate(records: Sequence[dict[str, Any]], threshold: float) -> MonteCarloResult:
    """Direct Monte Carlo P(g >= threshold), P(crash), P(either) of the recorded runs."""
    batch = Batch.of([record_outcome(r) for r in records])
    return monte_carlo_result(batch.response[batch.ok], batch.g[batch.ok], threshold,
                              len(records))


def _describe(values: Sequence[float]) -> dict[str, float] | None:
    x = np.asarray([v for v in values if v is not None], dtype=float)
    if x.size == 0:
        return None
    return {"mean": float(x.mean()), "std": float(x.std()), "min": float(x.min()),
            "max": float(x.max())}


def statistics(records: Sequence[dict[str, Any]],
               rupture_force: float = RUPTURE_FORCE) -> dict[str, Any]:
    """Acceptance figures and force-peak distribution of a campaign's records.

    A record holds the run's ``seed``, ``status`` and ``run`` (its summary fields,
    None for a time-out). Cycle figures pool every completed cycle of every run.
    ``cycle_power_W`` and ``cycle_duration_s`` describe single cycles;
    ``run_mean_power_W`` describes the runs' mean cycle power (energy over time of
    its completed cycles).
    """
    runs = [{**(r.get("run") or {}), "seed": r["seed"], "status": r["status"]}
            for r in records]
    cycles = [c for r in runs for c in r.get("cycles") or []]
    peaks = np.asarray([c["max_tether_force_N"] for c in cycles], dtype=float)

    def per_cycle(key: str) -> dict[str, float] | None:
        return _describe([c[key] for c in cycles])

    def per_run(key: str) -> dict[str, float] | None:
        return _describe([r.get(key) for r in runs])

    def seeds(status: str) -> list[int]:
        return [r["seed"] for r in runs if r["status"] == status]

    return {
        "runs": len(runs),
        "crashed_runs": seeds(CRASH),
        "error_runs": seeds(ERROR),
        "timeout_runs": seeds(TIMEOUT),
        "cycles": len(cycles),
        "cycles_per_run": per_run("cycles_completed"),
        "cycle_power_W": per_cycle("mean_power_W"),
        "run_mean_power_W": per_run("mean_cycle_power_W"),
        "cycle_duration_s": per_cycle("duration_s"),
        "traction_force_error_rms_N": per_cycle("rms_force_error_traction_N"),
        "traction_path_error_rms_m": per_cycle("rms_path_error_traction_m"),
        "min_airspeed_m_s": per_run("min_airspeed_m_s"),
        "min_altitude_m": per_run("min_altitude_m"),
        "alpha_min_rad": per_run("alpha_min_rad"),
        "alpha_max_rad": per_run("alpha_max_rad"),
        "cycle_force_peak_N": _describe(peaks.tolist()),
        "cycle_force_peak_q99_N": float(np.quantile(peaks, 0.99)) if peaks.size else None,
        "cycles_above_rupture": int(np.sum(peaks > rupture_force)),
        "upset_runs": [r["seed"] for r in runs if r.get("upset")],
        "threshold_predictors": threshold_predictors(cycles),
    }


def threshold_predictors(cycles: Sequence[dict[str, Any]],
                         margins: Sequence[float] = THRESHOLD_MARGINS) -> list[dict[str, Any]]:
    """Per margin q: false alarms in cycles without an upset, warnings in cycles with one.

    A cycle without an upset (peak at or below 2 kN) is a false alarm if its
    ``peak_force_ratio`` exceeds 1 + q; a cycle with an upset is warned if its
    ``warning_force_ratio`` (up to Delta T_r before the upset) exceeds 1 + q,
    and missed otherwise. Cycles without the ratios (no set point logged) are
    left out. Rates are None where their cycle count is 0.
    """
    rated = [c for c in cycles if c.get("peak_force_ratio") is not None]
    upset = [c for c in rated if (c.get("max_tether_force_N") or 0.0) > RUPTURE_FORCE]
    nominal = [c for c in rated if (c.get("max_tether_force_N") or 0.0) <= RUPTURE_FORCE]
    table = []
    for q in margins:
        false_alarms = sum(c["peak_force_ratio"] > 1 + q for c in nominal)
        warned = sum((c.get("warning_force_ratio") or 0.0) > 1 + q for c in upset)
        table.append({
            "margin": q, "nominal_cycles": len(nominal), "false_alarm_cycles": false_alarms,
            "false_alarm_rate": false_alarms / len(nominal) if nominal else None,
            "upset_cycles": len(upset), "warned_cycles": warned,
            "missed_rate": (len(upset) - warned) / len(upset) if upset else None,
        })
    return table
