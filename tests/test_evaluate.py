"""Step C end to end on a small real study: predictors in the loop, misses, false alarms."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from kiteguard.analysis.avoidance.evaluate import (
    evaluate,
    first_level_q99,
    non_rupture_peaks,
    parse_predictor,
    rule_alarms,
    sample_loss_inputs,
    shortcut_split,
    study_predictor,
)
from kiteguard.analysis.awe import SCORE_PEAK, WATCHED_FORCE_PEAK
from kiteguard.analysis.cli import main
from kiteguard.analysis.runs.execution import ExecutionOptions
from kiteguard.analysis.runs.layout import StudyLayout
from kiteguard.analysis.runs.runner import StudyError

THRESHOLD = 1760.0  # N at the aircraft: a few of 20 project cycles exceed it


@pytest.fixture(scope="module")
def test_study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """20 project cycles (one subset-simulation level) rated at 1760 N."""
    out = tmp_path_factory.mktemp("study") / "test"
    assert main(["ss", "project", "--out", str(out), "--workers", "2", "--n-per-level", "20",
                 "--max-levels", "1", "--threshold", str(THRESHOLD), "--seed", "5"]) == 0
    return out


@pytest.fixture(scope="module")
def evaluated(test_study: Path, tmp_path_factory: pytest.TempPathFactory
              ) -> tuple[Path, list[dict]]:
    out = tmp_path_factory.mktemp("evaluation")
    rows = evaluate(test_study, out, ["threshold:0.0", "threshold:0.08"], fp_seeds=6,
                    options=ExecutionOptions(workers=2))
    return out, rows


def test_predictor_specs() -> None:
    assert parse_predictor("none", 1600.0).overrides == ()
    p = parse_predictor("threshold:0.12", 1500.0)
    assert p.name == "threshold+12%" and p.margin == 0.12
    assert "components.monitor.parameters.force_set_traction=1500.0" in p.overrides
    e = parse_predictor("extrapolated:0.16:0.5", 1600.0)
    assert e.name == "extrapolated+16%-0.5s" and e.margin is None  # Eq. pr_false_pos: no
    assert "components.monitor.parameters.lead_time=0.5" in e.overrides
    for bad, words in (("threshold:x", "must be a number"), ("svm:/no/such", "no model file"),
                       ("extrapolated:0.1", "expected extrapolated:Q:T"),
                       ("gbm:1", "expected none")):
        with pytest.raises(StudyError, match=words):
            parse_predictor(bad, 1600.0)


@pytest.mark.slow
def test_every_test_rupture_is_replayed_and_judged(test_study: Path,
                                                   evaluated: tuple[Path, list[dict]]) -> None:
    out, rows = evaluated
    records = [json.loads(line) for line in (test_study / "records.jsonl").read_text()
               .splitlines()]
    ruptures = sorted(r["id"] for r in records if r["g"] >= THRESHOLD)
    assert ruptures, "the fixture needs ruptures"
    none, low, paper = rows
    assert [r["predictor"] for r in rows] == ["none", "threshold+0%", "threshold+8%"]
    # without a predictor every rupture comes back, bit for bit
    assert none["unreproduced_ruptures"] == [] and none["n_missed"] == len(ruptures)
    replayed = {json.loads(line)["id"]: json.loads(line)["g"] for line in
                (out / "none" / "fn" / "records.jsonl").read_text().splitlines()}
    assert replayed == {r["id"]: r["g"] for r in records if r["id"] in ruptures}
    # F_t > F_set,traction flags every rupture long before 1760 N and the avoidance holds it off
    assert low["n_fn_trials"] == len(ruptures) and low["n_missed"] == 0
    assert 0 <= paper["n_missed"] <= len(ruptures)
    for spec, row in (("threshold:0.0", low), ("threshold:0.08", paper)):
        # the avoidance ends: each replayed cycle completes
        assert row["fn_cycles_completed"] == len(ruptures)
        folder = out / parse_predictor(spec, 1600.0).slug / "fn"
        fn = [json.loads(line) for line in (folder / "records.jsonl").read_text().splitlines()]
        assert all(r["run"]["alarm"] and r["run"]["end_reason"] == "stop_when" for r in fn)


@pytest.mark.slow
def test_the_evaluation_writes_the_layout(evaluated: tuple[Path, list[dict]]) -> None:
    out, rows = evaluated
    at = StudyLayout(out)
    journals = [at.journal(parse_predictor(spec, 1600.0).slug, part) for part in ("fn", "fp")
                for spec in ("none", "threshold:0.0", "threshold:0.08")]
    assert {p for p in out.rglob("*") if p.is_file()} == {
        at.detection, out / "detection.md", *(j.settings for j in journals),
        *(j.records for j in journals)}
    assert [r["predictor"] for r in json.loads(at.detection.read_text())["predictors"]] == [
        r["predictor"] for r in rows]


@pytest.mark.slow
def test_false_alarms_cost_energy_and_match_the_cdf_rule(evaluated: tuple[Path, list[dict]]
                                                         ) -> None:
    _, rows = evaluated
    none, low, _ = rows
    assert none["n_false_alarms"] == 0 and none["n_fp_trials"] == low["n_fp_trials"] > 0
    # F_t > 1600 N happens in nearly every traction phase: false alarms that cost energy
    assert low["n_false_alarms"] > 0 and low["energy_per_false_alarm_J"] > 0
    assert low["p_em_W"] > 0
    # in the loop the monitor sees every 0.01 s step, the CDF rule the 0.1 s logged rows
    assert low["n_false_alarms"] >= round(low["pr_fp_eq"] * 6)


@pytest.mark.slow
def test_resume_runs_nothing_again_and_gives_the_same_table(
        test_study: Path, evaluated: tuple[Path, list[dict]]) -> None:
    out, rows = evaluated
    before = {p: p.read_bytes() for p in out.rglob("records.jsonl")}
    again = evaluate(test_study, out, ["threshold:0.0", "threshold:0.08"], fp_seeds=6,
                     options=ExecutionOptions(workers=2, resume=True))
    assert again == rows
    assert {p: p.read_bytes() for p in out.rglob("records.jsonl")} == before
    with pytest.raises(StudyError, match="holds a study already"):
        evaluate(test_study, out, ["threshold:0.0"], fp_seeds=6,
                 options=ExecutionOptions(workers=2))


def test_the_shortcut_flies_the_seeds_the_rule_alarms_in_and_keeps_the_others() -> None:
    """Peaks at, just above and below 1.1 x 1600 N, a crash and an old record without a peak:
    only the alarmed, the not-ok and the unknown are flown; the rest keep the baseline's
    flight with the monitor silent."""
    from kiteguard.analysis.runs.outcomes import Sample

    edge = 1.1 * 1600.0
    assert rule_alarms(edge + 1e-9, 0.1, 1600.0) and not rule_alarms(edge, 0.1, 1600.0)
    assert not rule_alarms(None, 0.1, 1600.0)
    runs = {1: {WATCHED_FORCE_PEAK: edge, "cycles": [{"energy_J": 5.0}]},
            2: {WATCHED_FORCE_PEAK: edge + 1.0}, 3: {WATCHED_FORCE_PEAK: 1000.0}, 4: {},
            5: {WATCHED_FORCE_PEAK: None}}
    baseline = {k: {"id": k, "status": "ok", "g": 1.0, "run": run} for k, run in runs.items()}
    baseline[3]["status"] = "crash"
    items = [(k, Sample(seed=k), {"seed": k}) for k in sorted(runs)]
    flown, derived = shortcut_split(baseline, items, lambda run: (
        rule_alarms(run[WATCHED_FORCE_PEAK], 0.1, 1600.0) if WATCHED_FORCE_PEAK in run
        else None))
    assert [k for k, _, _ in flown] == [2, 3, 4] and sorted(derived) == [1, 5]
    assert derived[1]["run"] == {**runs[1], "alarm": False, "first_alarm_time_s": None}
    assert derived[1]["shortcut"] and derived[1]["g"] == 1.0


@pytest.mark.slow
def test_the_shortcut_gives_the_full_re_flight_record_for_record(test_study: Path,
                                                                 tmp_path: Path) -> None:
    """30 nominal cycles; thresholds F_set + 7 % and + 10 % and an extrapolating threshold,
    which rides along in the baseline as its shadow. Flown over every cycle and by the
    shortcut: the shadowed baseline is the plain one, every predictor's cycles agree in
    outcome, alarm, energy and watched peak, and so does the table; the shortcut flies
    only the alarmed cycles."""
    import shutil

    specs, seeds = ["threshold:0.07", "threshold:0.1", "extrapolated:0.12:0.2"], 30
    full, short = tmp_path / "full", tmp_path / "shortcut"
    options = ExecutionOptions(workers=2, resume=True)
    rows = evaluate(test_study, full, specs, fp_seeds=seeds, options=options, shortcut=False)
    shutil.copytree(full / "none" / "fn", short / "none" / "fn")  # not flown twice
    for spec in specs:
        slug = parse_predictor(spec, 1600.0).slug
        shutil.copytree(full / slug / "fn", short / slug / "fn")
    fast = evaluate(test_study, short, specs, fp_seeds=seeds, options=options)

    def records(folder: Path) -> dict[int, dict]:
        return {r["id"]: r for r in (json.loads(line) for line in
                                     (folder / "records.jsonl").read_text().splitlines())}

    def cycles(folder: Path) -> dict[int, tuple]:
        return {k: (r["status"], r["g"], r["run"].get("alarm", False),
                    r["run"][WATCHED_FORCE_PEAK], r["run"]["cycles"][0]["energy_J"])
                for k, r in records(folder).items()}

    none = cycles(full / "none" / "fp")
    shadowed = records(short / "none" / "fp")
    assert cycles(short / "none" / "fp") == none  # the shadow changes nothing in the flight
    for spec, row, quick in zip(specs, rows[1:], fast[1:], strict=True):
        flown = cycles(full / parse_predictor(spec, 1600.0).slug / "fp")
        alarmed = {k for k, c in flown.items() if c[2]}
        assert 2 <= len(alarmed) < seeds  # the campaign tests both branches
        if spec.startswith("extrapolated"):  # the shadow's score says where it alarms
            assert alarmed == {k for k, r in shadowed.items() if r["run"][SCORE_PEAK] > 0}
        assert cycles(short / parse_predictor(spec, 1600.0).slug / "fp") == {
            k: flown[k] for k in alarmed}
        assert {k: flown[k] for k in flown if k not in alarmed} == {
            k: (*none[k][:2], False, *none[k][3:]) for k in none if k not in alarmed}
        assert quick["n_fp_flown"] == len(alarmed) and row["n_fp_flown"] == seeds
        assert {**quick, "n_fp_flown": seeds} == row
    detection = json.loads(StudyLayout(short).detection.read_text())
    assert detection["shortcut"] is True and detection["peak_q99_first_level"] > 0
    assert not Path(detection["test_study"]).is_absolute()  # relative to the evaluation
    assert (short / detection["test_study"]).resolve() == test_study.resolve()
    for row in detection["predictors"][1:3]:  # the paper's reading, from the test study
        assert row["n_fp_test_ss_trials"] == 18 and 0 <= row["n_false_alarms_test_ss"] <= 18


def test_the_test_study_gives_the_paper_s_reading_and_its_first_level_quantile(
        tmp_path: Path) -> None:
    """Non-rupture runs (ok, g below the threshold) give their watched peaks; the first
    level's 0.99 quantile of g is a margin over F_set,traction."""
    records = [{"id": i, "level": 0, "status": "ok", "g": 1600.0 + i,
                "run": {WATCHED_FORCE_PEAK: 1500.0 + i}} for i in range(100)]
    records += [{"id": 100, "level": 1, "status": "ok", "g": 2100.0, "run": {}},
                {"id": 101, "level": 1, "status": "error", "g": None, "run": {}},
                {"id": 102, "level": 1, "status": "ok", "g": 1990.0,
                 "run": {WATCHED_FORCE_PEAK: 1990.0}}]
    (tmp_path / "records.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    (tmp_path / "summary.json").write_text(json.dumps(
        {"threshold": 2000.0, "p_f": 0.01, "problem": {"kind": "scenario"}}))
    assert non_rupture_peaks(tmp_path) == [1500.0 + i for i in range(100)] + [1990.0]
    assert first_level_q99(tmp_path, 1600.0) == pytest.approx((1600.0 + 98.01) / 1600.0 - 1)


def test_loss_inputs_are_sample_averages_of_the_nominal_cycles_and_false_alarms() -> None:
    """P_pc = energy over time of the baseline cycles without rupture, t_pc their mean
    duration, P_em every predictor's weighted by its false alarms."""
    def record(energy: float, duration: float, g: float = 1700.0) -> dict:
        return {"status": "ok", "g": g, "run": {"cycles": [{"energy_J": energy,
                                                          "duration_s": duration}]}}

    flown = {"none": {"fp": {1: record(400e3, 100.0), 2: record(700e3, 200.0),
                             3: record(1e6, 150.0, g=2100.0)}}}
    rows = [{"p_em_W": None, "n_false_alarms": 0}, {"p_em_W": 100.0, "n_false_alarms": 3},
            {"p_em_W": 500.0, "n_false_alarms": 1}]
    assert sample_loss_inputs(flown, rows, 2000.0) == {
        "P_pc": 1.1e6 / 300.0, "t_pc": 150.0, "P_em": 200.0, "n_cycles": 2,
        "n_false_alarms": 4}


def test_the_detection_table_names_the_model_relative_to_itself(tmp_path: Path) -> None:
    from kiteguard.analysis.avoidance.evaluate import relative_model

    model = tmp_path / "study" / "model" / "model.json"
    flown = f'components.monitor.parameters.model_path="{model}"'
    assert relative_model(flown, tmp_path / "study" / "evaluate") == (
        'components.monitor.parameters.model_path="../model/model.json"')
    assert relative_model("components.monitor.parameters.margin=0.1", tmp_path) == (
        "components.monitor.parameters.margin=0.1")


def test_attitude_to_the_tangential_plane_on_hand_made_poses() -> None:
    """At the northern horizon, nose to the zenith, belly to the ground station: level in tau."""
    import math

    import numpy as np

    from kiteguard.analysis.avoidance.case_figure import tangential_attitude
    from kiteguard.fmus.aircraft.model import euler_to_quat

    p = np.array([[300.0, 0.0, 0.0]] * 3)
    quats = np.array([euler_to_quat(0.0, math.pi / 2, math.pi),
                      euler_to_quat(0.0, math.pi / 2 - 0.2, math.pi),  # nose 0.2 rad outwards
                      euler_to_quat(0.3, math.pi / 2, math.pi)])
    phi, theta = tangential_attitude(p, quats)
    np.testing.assert_allclose(phi[:2], 0.0, atol=1e-12)
    np.testing.assert_allclose(theta, [0.0, -0.2, 0.0], atol=1e-12)
    assert abs(abs(phi[2]) - 0.3) < 1e-12  # a roll about the nose, in the tangential plane


@pytest.mark.slow
def test_case_figure_of_a_test_rupture(test_study: Path, tmp_path: Path) -> None:
    from kiteguard.analysis.avoidance.case_figure import draw, fly_case

    case = fly_case(test_study, study_predictor(test_study, "threshold:0.0"))
    assert case["without"].signal("tether_winch.force_kite").max() >= THRESHOLD
    assert case["with"].signal("monitor.upset_flag").any()
    assert case["with"].signal("tether_winch.force_kite").max() < THRESHOLD  # avoided
    out = draw(case, tmp_path / "case.png")
    assert out.stat().st_size > 50_000


@pytest.mark.slow
def test_the_case_figure_command_draws_both_flights_and_prints_their_peaks(
        test_study: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from kiteguard.analysis.avoidance.case_figure import FORCE, TRACES, fly_case

    figure = tmp_path / "case" / "fig.png"
    capsys.readouterr()
    assert main(["case-figure", str(test_study), "--predictor", "threshold:0.0",
                 "--out", str(figure)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[:2] == [str(figure), str(figure.parent / TRACES)]
    assert figure.stat().st_size > 50_000
    case = fly_case(test_study, study_predictor(test_study, "threshold:0.0"))
    assert json.loads(printed[2]) == {
        "id": case["id"], "peak_without_N": float(case["without"].signal(FORCE).max()),
        "peak_with_N": float(case["with"].signal(FORCE).max())}
