"""Monte Carlo campaign: one scenario over many seeds, and its per-cycle statistics.

``kiteguard mc SCENARIO --seeds N --out DIR`` runs the scenario once per seed
(``first_seed`` .. ``first_seed + N - 1``) in local worker processes (each builds
its :class:`~kiteguard.orchestrator.master.System` once and resets it per run)
and appends each run's summary to ``DIR/runs.jsonl`` as soon as it completes;
running again continues with the seeds not yet recorded (same settings required).
``DIR/campaign.json`` holds :func:`statistics` of all recorded runs: the
controller's acceptance figures (cycle power and duration, traction RMS errors,
envelope, crashes) and the distribution of the per-cycle tether-force peaks,
whose 0.99 quantile places the paper's threshold predictors (step B), and
:func:`threshold_predictors`, how those predictors would have done on the campaign's
cycles (open loop: the predictor flags, nothing reacts).
"""

from __future__ import annotations

import json
import multiprocessing
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from kiteguard.orchestrator.pumping_cycles import RUPTURE_FORCE

THRESHOLD_MARGINS = (0.08, 0.10, 0.12, 0.14, 0.16)
"""The paper's margins q of the threshold predictors F_t > F_t,set (1 + q)."""

_SYSTEMS: dict[tuple[str, tuple[str, ...], str | None], Any] = {}  # worker-local


def _run(scenario: str, overrides: tuple[str, ...], fmu_dir: str | None, seed: int
         ) -> dict[str, Any]:
    """One run in this worker (its System built on first use): the run's summary."""
    key = (scenario, overrides, fmu_dir)
    try:
        if key not in _SYSTEMS:
            from kiteguard.orchestrator.master import System
            from kiteguard.orchestrator.scenario import load_scenario

            _SYSTEMS[key] = System(load_scenario(scenario, list(overrides)), fmu_dir)
        summary = _SYSTEMS[key].run(seed=seed).summary
    except Exception as exc:  # recorded with the seed, never silently dropped
        summary = {"status": "error", "error": f"{type(exc).__name__}: {exc}"}
    return {**summary, "seed": seed}


def run_campaign(scenario: str, out: Path, seeds: int, first_seed: int = 0, workers: int = 2,
                 overrides: Sequence[str] = (), fmu_dir: str | None = None,
                 progress: bool = False) -> dict[str, Any]:
    """Run (or continue) a campaign in ``out``; return and write its statistics."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    settings = {"scenario": str(scenario), "overrides": list(overrides),
                "first_seed": first_seed, "seeds": seeds}
    settings_file = out / "settings.json"
    if settings_file.exists() and json.loads(settings_file.read_text()) != settings:
        raise ValueError(f"{settings_file}: a campaign with other settings is in {out}")
    settings_file.write_text(json.dumps(settings, indent=1) + "\n")
    records = out / "runs.jsonl"
    done = [json.loads(line) for line in records.read_text().splitlines()] \
        if records.exists() else []
    todo = sorted(set(range(first_seed, first_seed + seeds)) - {r["seed"] for r in done})
    if todo:
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(todo), desc=f"{Path(scenario).stem} runs")
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=context) as pool, \
                records.open("a") as sink:
            jobs = [pool.submit(_run, str(scenario), tuple(overrides), fmu_dir, seed)
                    for seed in todo]
            for job in as_completed(jobs):
                summary = job.result()
                sink.write(json.dumps(summary) + "\n")
                sink.flush()
                done.append(summary)
                if bar is not None:
                    bar.update()
        if bar is not None:
            bar.close()
    stats = statistics(sorted(done, key=lambda r: r["seed"]))
    (out / "campaign.json").write_text(json.dumps({**settings, **stats}, indent=1) + "\n")
    return stats


def _describe(values: Sequence[float]) -> dict[str, float] | None:
    x = np.asarray([v for v in values if v is not None], dtype=float)
    if x.size == 0:
        return None
    return {"mean": float(x.mean()), "std": float(x.std()), "min": float(x.min()),
            "max": float(x.max())}


def statistics(runs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Acceptance figures and force-peak distribution of a list of run summaries.

    Cycle figures pool every completed cycle of every run. ``cycle_power_W`` and
    ``cycle_duration_s`` describe single cycles; ``run_mean_power_W`` describes the
    runs' mean cycle power (energy over time of its completed cycles).
    """
    cycles = [c for r in runs for c in r.get("cycles") or []]
    peaks = np.asarray([c["max_tether_force_N"] for c in cycles], dtype=float)

    def per_cycle(key: str) -> dict[str, float] | None:
        return _describe([c[key] for c in cycles])

    def per_run(key: str) -> dict[str, float] | None:
        return _describe([r.get(key) for r in runs])

    return {
        "runs": len(runs),
        "failed_runs": [r["seed"] for r in runs if r.get("status") != "ok"],
        "crashed_runs": [r["seed"] for r in runs if r.get("crashed")],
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
        "cycles_above_rupture": int(np.sum(peaks > RUPTURE_FORCE)),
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
