"""Monte Carlo campaigns: statistics of known summaries, and a real resumable campaign."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from kiteguard.analysis.generation.campaign import (
    estimate,
    run_campaign,
    statistics,
    threshold_predictors,
)
from kiteguard.analysis.runs.execution import ExecutionOptions
from kiteguard.analysis.runs.runner import StudyError


def _cycle(power: float, peak: float) -> dict[str, float]:
    return {"mean_power_W": power, "duration_s": 150.0, "max_tether_force_N": peak,
            "rms_force_error_traction_N": 50.0, "rms_path_error_traction_m": 5.0}


def test_statistics_pool_the_cycles_of_all_runs() -> None:
    records = [
        {"seed": 0, "status": "ok", "run": {
            "cycles_completed": 2, "mean_cycle_power_W": 3000.0, "upset": True,
            "cycles": [_cycle(2000.0, 1700.0), _cycle(4000.0, 2100.0)],
            "min_airspeed_m_s": 18.0}},
        {"seed": 1, "status": "crash", "run": {
            "crashed": True, "cycles_completed": 1, "cycles": [_cycle(3000.0, 1800.0)],
            "min_airspeed_m_s": 9.0}},
        {"seed": 2, "status": "error", "run": {"cycles": []}},
        {"seed": 3, "status": "timeout", "run": None},
    ]
    s = statistics(records)
    assert s["runs"] == 4 and s["cycles"] == 3
    assert s["crashed_runs"] == [1] and s["error_runs"] == [2] and s["timeout_runs"] == [3]
    assert s["upset_runs"] == [0]
    assert s["cycle_power_W"]["mean"] == pytest.approx(3000.0)
    assert s["cycle_power_W"]["min"] == 2000.0 and s["cycle_power_W"]["max"] == 4000.0
    assert s["run_mean_power_W"]["mean"] == pytest.approx(3000.0)  # one run reported it
    assert s["cycles_above_rupture"] == 1
    assert s["cycle_force_peak_q99_N"] == pytest.approx(np.quantile([1700, 2100, 1800], 0.99))
    assert s["min_airspeed_m_s"]["min"] == 9.0


def test_campaign_probabilities_count_crashes_and_leave_errors_out() -> None:
    """P(rupture), P(crash), P(either) over the runs with a result; errors are not runs."""
    records = [{"id": i, "seed": i, "g": g, "status": status, "error": None}
               for i, (g, status) in enumerate([(1500.0, "ok"), (2100.0, "ok"), (900.0, "crash"),
                                                (2050.0, "crash"), (None, "error"),
                                                (1700.0, "ok")])]
    mc = estimate(records, 2000.0)
    assert mc.n_evaluations == 6 and mc.n_errors == 1 and mc.n_crashes == 2
    assert mc.exceed.p == pytest.approx(2 / 5) and mc.crash.p == pytest.approx(1 / 5)
    assert mc.p_f == pytest.approx(3 / 5) and mc.cov == pytest.approx(math.sqrt(0.4 / 3))


def test_threshold_predictors_count_false_alarms_and_warnings() -> None:
    cycles = [
        {"max_tether_force_N": 1700.0, "peak_force_ratio": 1.0625},  # fires for q = 0.06 only
        {"max_tether_force_N": 1900.0, "peak_force_ratio": 1.1875},  # fires for q < 0.1875
        {"max_tether_force_N": 2100.0, "peak_force_ratio": 1.31, "warning_force_ratio": 1.09},
        {"max_tether_force_N": 2300.0, "peak_force_ratio": 1.44, "warning_force_ratio": None},
        {"max_tether_force_N": 1500.0},  # no set point logged: left out
    ]
    table = {row["margin"]: row for row in threshold_predictors(cycles, (0.06, 0.08, 0.10))}
    assert [table[q]["false_alarm_cycles"] for q in (0.06, 0.08, 0.10)] == [2, 1, 1]
    assert [table[q]["warned_cycles"] for q in (0.06, 0.08, 0.10)] == [1, 1, 0]
    assert table[0.10]["false_alarm_rate"] == 0.5 and table[0.10]["missed_rate"] == 1.0
    assert table[0.06]["nominal_cycles"] == 2 and table[0.06]["upset_cycles"] == 2
    assert threshold_predictors([])[0]["false_alarm_rate"] is None


def test_campaign_records_every_seed_and_resumes(tmp_path: Path, fmu_dir: Path) -> None:
    one = ExecutionOptions(workers=1)
    args = ("default", tmp_path, 2, 5, ["stop_time=1.0"], str(fmu_dir))
    stats = run_campaign(*args, options=one)
    records = [json.loads(line) for line in (tmp_path / "records.jsonl").read_text()
               .splitlines()]
    assert sorted(r["seed"] for r in records) == [5, 6] and stats["runs"] == 2
    assert stats["error_runs"] == [] and all(r["status"] == "ok" for r in records)
    assert stats["probabilities"]["n_evaluations"] == 2
    # the same directory needs --resume; other settings are refused; a resume adds nothing
    with pytest.raises(StudyError, match="holds a study"):
        run_campaign(*args, options=one)
    resuming = replace(one, resume=True)
    with pytest.raises(StudyError, match="settings differ"):
        run_campaign("default", tmp_path, 3, 5, ["stop_time=1.0"], str(fmu_dir),
                     options=resuming)
    again = run_campaign(*args, options=resuming)
    assert again == stats
    assert len((tmp_path / "records.jsonl").read_text().splitlines()) == 2
    written = json.loads((tmp_path / "campaign.json").read_text())
    assert written["runs"] == 2 and written["scenario"] == "default"
    assert (tmp_path / "ccdf.json").exists()
