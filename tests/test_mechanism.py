"""kiteguard mechanism: a hand-made run gives its known row; a real tiny study gives one row
per upset run, each peak its run's g."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from kiteguard.analysis.cli import main
from kiteguard.analysis.prediction.segmentation import read_csv
from kiteguard.analysis.reports.mechanism import (
    ACCEL,
    AIRSPEED,
    ALPHA,
    COUNT,
    FORCE,
    LEAD_CLASSES,
    MODE,
    REEL,
    lead_class,
    limit_states,
    limit_switches,
    nominal_points,
    run_mechanism,
)
from kiteguard.analysis.runs import rundata
from kiteguard.fmus.common.vehicle import REEL_ACCEL_LIMIT


def test_the_mechanism_signals_are_kept() -> None:
    assert {FORCE, ACCEL, REEL, AIRSPEED, ALPHA, MODE, COUNT} <= set(rundata.KEPT_SIGNALS)


def test_limit_switches_count_upper_lower_changes_across_gaps() -> None:
    a = np.array([5, 5, 0, -5, -4.9, 1, 4.95, 0, 0, 5, -5])
    states = limit_states(a)
    assert states.tolist() == [1, 1, 0, -1, -1, 0, 1, 0, 0, 1, -1]
    assert limit_switches(states) == 3
    assert limit_switches(limit_states(np.full(5, REEL_ACCEL_LIMIT))) == 0


def _hand_made() -> dict[str, np.ndarray]:
    """10 s at 10 Hz: a cycle rise at 1 s, traction from 3 s, F_t ramps 1500 -> 2100 N
    (rows 60-80) and down; a known bang-bang in the 2 s before the upset (row 77, 7.7 s)."""
    i = np.arange(101)
    force = np.where(i < 60, 1500.0, np.where(i <= 80, 1500.0 + 30 * (i - 60),
                                             2100.0 - 50 * (i - 80)))
    accel = np.zeros(101)
    accel[40:57] = np.where(np.arange(17) % 2, -5.0, 5.0)  # before the window: not counted
    accel[56] = -5.0  # the window's first row (57) is +5: a switch only if 56 were in it
    accel[57:62], accel[64:68], accel[68:71], accel[71:73] = 5.0, -5.0, 4.95, -2.0
    accel[73:76] = -4.9
    return {"time": i / 10, FORCE: force, ACCEL: accel, REEL: 0.1 * i,
            AIRSPEED: 30 + 0.1 * i, ALPHA: np.radians(0.05 * i),
            MODE: np.where(i < 30, 4.0, 1.0), COUNT: np.where(i < 10, 0.0, 1.0)}


def _fake_study(folder: Path, cols: dict[str, np.ndarray], g: float) -> Path:
    """A study folder of one upset run whose kept data are ``cols``."""
    names = [k for k in cols if k != "time"]
    rundata.write(folder / "csv" / "run.csv.gz", cols["time"], names,
                  np.column_stack([cols[k] for k in names]))
    upset = {"signal": FORCE, "above": 2000.0}
    (folder / "summary.json").write_text(json.dumps(
        {"threshold": 2000.0, "problem": {"kind": "scenario", "signal": FORCE, "upset": upset}}))
    (folder / "records.jsonl").write_text(json.dumps(
        {"id": 7, "status": "ok", "g": g, "level": 0, "csv": "csv/run.csv.gz"}) + "\n")
    return folder


def test_a_hand_made_bang_bang_run_gives_its_known_row(tmp_path: Path) -> None:
    study = _fake_study(tmp_path / "study", _hand_made(), 2100.0)
    assert main(["mechanism", str(study)]) == 0
    result = json.loads((study / "mechanism.json").read_text())
    (row,) = result["rows"]
    expected = {"id": 7, "g": 2100.0, "t_upset_s": 7.7, "t_in_cycle_s": 6.7,
                "t_in_mode_s": 4.7, "cycle": 1, "flight_mode": 1,
                "flight_mode_name": "traction", "force_at_upset_N": 2010.0,
                "force_rise_2s_N": 510.0, "limit_switches": 3, "bang_bang": True,
                "peak_time_s": 8.0, "peak_force_N": 2100.0, "reel_speed_at_peak_m_s": 8.0,
                "airspeed_at_peak_m_s": 38.0, "alpha_at_peak_deg": 4.0,
                "airspeed_at_upset_m_s": 37.7, "alpha_at_upset_deg": 3.85,
                "accel_at_limit_share": 15 / 21, "data": "csv/run.csv.gz"}
    for key, value in expected.items():
        assert row[key] == (pytest.approx(value, abs=1e-6) if isinstance(value, float)
                            else value), key
    summary = result["summary"]
    assert summary["by_flight_mode"] == {"traction": 1} and summary["bang_bang_share"] == 1.0
    assert result["lead_times"]["available"] is False  # no evaluation beside it
    assert result["airspeed_alpha"]["separation"] is None  # no nominal run
    text = (study / "mechanism.md").read_text()
    assert "| 7 | 2100 | 7.7 | 6.7 | traction | 4.7 | 510 | 71 % | 3 | 2100 |" in text


def test_nominal_samples_do_not_depend_on_the_journal_s_order(tmp_path: Path) -> None:
    """Two workers append records in the order runs finish: the sample is drawn by id."""
    study = _fake_study(tmp_path / "study", _hand_made(), 1900.0)
    cols = _hand_made()
    names = [k for k in cols if k != "time"]
    records = []
    for i in range(6):
        data = np.column_stack([cols[k] + (i if k == AIRSPEED else 0.0) for k in names])
        rundata.write(study / "csv" / f"run{i}.csv.gz", cols["time"], names, data)
        records.append({"id": i, "status": "ok", "g": 1900.0, "level": 0,
                        "csv": f"csv/run{i}.csv.gz"})
    journal = study / "records.jsonl"
    points = []
    for order in (records, records[::-1]):
        journal.write_text("".join(json.dumps(r) + "\n" for r in order))
        points.append(nominal_points([study], n=3, seed=1))
    assert points[0] == points[1] and len(points[0]["airspeed_m_s"]) == 3


def test_a_run_without_kept_data_has_a_row_saying_so(tmp_path: Path) -> None:
    study = _fake_study(tmp_path / "study", _hand_made(), 2100.0)
    (study / "csv" / "run.csv.gz").unlink()
    result = run_mechanism(study)
    assert result["rows"] == [{"id": 7, "g": 2100.0, "level": 0, "data": "not kept"}]
    assert result["summary"]["n_without_data"] == 1


def test_lead_times_come_from_the_evaluation_journals(tmp_path: Path) -> None:
    study = _fake_study(tmp_path / "test_ss", _hand_made(), 2100.0)
    evaluation = tmp_path / "evaluate"
    (evaluation / "threshold_8_" / "fn").mkdir(parents=True)
    (evaluation / "detection.json").write_text(json.dumps({
        "test_study": str(study.resolve()),
        "predictors": [{"predictor": "none"}, {"predictor": "threshold+8%"},
                       {"predictor": "threshold+12%"}, {"predictor": "threshold+16%"}]}))
    (evaluation / "threshold_8_" / "fn" / "records.jsonl").write_text(json.dumps(
        {"id": 7, "status": "ok", "g": 1800.0,
         "run": {"alarm": True, "first_alarm_time_s": 6.5}}) + "\n")
    # flagged after a step between two logged rows: an alarm whose time is not known
    (evaluation / "threshold_12_" / "fn").mkdir(parents=True)
    (evaluation / "threshold_12_" / "fn" / "records.jsonl").write_text(json.dumps(
        {"id": 7, "status": "ok", "g": 2150.0,
         "run": {"alarm": True, "first_alarm_time_s": None}}) + "\n")
    result = run_mechanism(study)  # the evaluation found beside the study
    lead = result["lead_times"]
    early, unlogged = lead["predictors"]
    assert early["predictor"] == "threshold+8%" and early["ruptures"][0]["lead_time_s"] == \
        pytest.approx(1.2) and early["n_in_time"] == 1 and early["n_no_alarm"] == 0
    assert early["misses_by_lead"][">= 0.5"] == {"ruptures": 1, "missed": 0}
    assert unlogged["n_no_alarm"] == 0 and unlogged["n_alarm_between_rows"] == 1
    assert unlogged["misses_by_lead"]["alarm between rows"] == {"ruptures": 1, "missed": 1}
    assert sum(c["ruptures"] for c in unlogged["misses_by_lead"].values()) == 1
    assert lead["missing"] == ["threshold+16%"] and "not in the folder" in lead["reason"]
    md = (study / "mechanism.md").read_text()
    assert "| threshold+12% | 0 / 0 | 1 / 1 | 0 / 0 |" in md


@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real subset simulation of the paper profile rated at 1.62 kN (most runs fail)."""
    out = tmp_path_factory.mktemp("mechanism") / "ss"
    assert main(["ss", "paper", "--set", "upset.above=1620", "--out", str(out),
                 "--n-per-level", "10", "--max-levels", "1", "--seed", "3",
                 "--keep-csv", "failures", "--workers", "2"]) == 0
    return out


def test_a_real_tiny_study_gives_one_row_per_upset_run(tiny_study: Path) -> None:
    assert main(["mechanism", str(tiny_study)]) == 0
    result = json.loads((tiny_study / "mechanism.json").read_text())
    summary = json.loads((tiny_study / "summary.json").read_text())
    rows, s = result["rows"], result["summary"]
    assert len(rows) == summary["n_failure_evaluations"] == s["n_measured"] > 0
    for row in rows:
        assert row["peak_force_N"] == pytest.approx(row["g"], rel=1e-8)
        assert row["force_at_upset_N"] >= 1620.0 and row["t_upset_s"] <= row["peak_time_s"]
        assert 0.0 <= row["accel_at_limit_share"] <= 1.0
        assert row["bang_bang"] == (row["limit_switches"] >= 2)
        assert row["t_in_cycle_s"] <= row["t_upset_s"] and row["t_in_mode_s"] >= 0
    assert sum(s["by_flight_mode"].values()) == len(rows)
    assert s["median"]["peak_force_N"] == pytest.approx(float(np.median([r["g"] for r in rows])))
    assert math.isclose(s["bang_bang_share"], sum(r["bang_bang"] for r in rows) / len(rows))


def test_fly_measures_the_runs_whose_data_were_not_kept(tiny_study: Path, tmp_path: Path) -> None:
    """--fly on a copy without csv/: the same rows as from the kept data (bit for bit runs)."""
    import shutil

    kept = run_mechanism(tiny_study, tmp_path / "kept")["rows"]
    bare = tmp_path / "bare"
    shutil.copytree(tiny_study, bare, ignore=shutil.ignore_patterns("csv", "mechanism*"))
    assert main(["mechanism", str(bare), "--fly", "--workers", "2"]) == 0
    flown = json.loads((bare / "mechanism.json").read_text())["rows"]
    assert all(r["data"].startswith("mechanism_runs/csv/") for r in flown)
    assert [{k: v for k, v in r.items() if k != "data"} for r in flown] == \
        [{k: v for k, v in r.items() if k != "data"} for r in kept]


def test_fly_also_flies_the_runs_kept_without_a_mechanism_signal(tiny_study: Path,
                                                                 tmp_path: Path) -> None:
    """Data kept before winch_acceleration was a kept signal: --fly flies those runs again
    and measures what the full data give; without --fly the fields stay None."""
    import shutil

    full = run_mechanism(tiny_study, tmp_path / "full")["rows"]
    old = tmp_path / "old"
    shutil.copytree(tiny_study, old, ignore=shutil.ignore_patterns("mechanism*"))
    for path in (old / "csv").glob("*.csv.gz"):
        cols = read_csv(path)
        names = [n for n in cols if n not in ("time", "tether_winch.winch_acceleration")]
        rundata.write(path, cols["time"], names, np.column_stack([cols[n] for n in names]))
    unmeasured = run_mechanism(old, tmp_path / "unmeasured")["rows"]
    assert all(r["limit_switches"] is None for r in unmeasured)
    assert main(["mechanism", str(old), "--fly", "--workers", "2"]) == 0
    flown = json.loads((old / "mechanism.json").read_text())["rows"]
    assert all(r["data"].startswith("mechanism_runs/csv/") for r in flown)
    assert [{k: v for k, v in r.items() if k != "data"} for r in flown] == \
        [{k: v for k, v in r.items() if k != "data"} for r in full]


@pytest.mark.parametrize(("lead", "alarm", "name"), [
    (None, False, "no alarm"), (None, True, "alarm between rows"), (0.0, True, "< 0.1"),
    (0.19999999999, True, "0.2-0.3"),  # 90.4 - 90.2 in floating point: a lead of two rows
    (0.3, True, "0.3-0.4"), (0.4999999999, True, ">= 0.5"), (3.0, True, ">= 0.5")])
def test_a_lead_time_falls_in_the_class_of_its_logged_rows(lead: float | None, alarm: bool,
                                                            name: str) -> None:
    assert lead_class(lead, alarm) == name and name in LEAD_CLASSES
