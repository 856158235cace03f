"""``kiteguard study``: the pipeline file, its errors, and a small real study end to end,
killed with SIGKILL and continued by the same command to the same result."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from kiteguard.analysis.avoidance.case_figure import TRACES, read_traces
from kiteguard.analysis.awe import TETHER_RUPTURE
from kiteguard.analysis.cli import main
from kiteguard.analysis.pipeline import UPSET_KINDS, load_pipeline, resolve_upset
from kiteguard.orchestrator.errors import ScenarioError
from kiteguard.orchestrator.upset import Upset

# A rating of 1.7 kN makes ruptures common (p_f about 0.1-0.3 per cycle on the project
# profile), so studies of 40-100 runs hold enough of them to train and to replay; the
# thresholds are set below it so that they can avoid some.
TINY = """\
description: a tiny real study for the test suite
scenario: project
upset: {kind: rupture, above: 1700.0}
omega_0r: [0.05, 0.1]
reference_omega_0r: 0.05
sweep: {n_per_level: 40, max_levels: 2}
power: {seeds: 1, stop_time: 300.0}
train_study: {n_per_level: 100, max_levels: 2}
test_study: {n_per_level: 40, max_levels: 2}
training: {components: 50}
false_alarms: {cycles: 10}
predictors: [threshold:0.02, svm]
case: {predictor: threshold:0.02}
"""

RESULT_KEYS = ("predictor", "n_fn_trials", "n_missed", "n_fp_trials", "n_false_alarms",
               "energy_per_false_alarm_J", "pr_fp_eq")


def _study(file: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "kiteguard.analysis.cli", "study", str(file), "--out",
            str(out), "--workers", "2"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The tiny pipeline file and its finished study (about a minute on 2 cores)."""
    root = tmp_path_factory.mktemp("pipeline")
    file = root / "tiny.yaml"
    file.write_text(TINY)
    out = root / "study"
    done = subprocess.run(_study(file, out), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return file, out


def _results(out: Path) -> dict[str, Any]:
    """What a study found, without paths and timings."""
    detection = json.loads((out / "evaluate" / "detection.json").read_text())
    ranking = json.loads((out / "ranking" / "ranking.json").read_text())
    for row in ranking["predictors"]:
        row.pop("overrides", None)  # the model's path names the study's folder
    return {
        "p_f": {d.name: json.loads((d / "summary.json").read_text())["p_f"]
                for d in sorted((out / "sweep").iterdir())},
        "power": {d.name: json.loads((d / "campaign.json").read_text())["cycle_power_W"]
                  for d in sorted((out / "power").iterdir())},
        "train": json.loads((out / "model" / "train.json").read_text()),
        "detection": [{k: r.get(k) for k in RESULT_KEYS} for r in detection["predictors"]],
        "ranking": ranking,
        "case": json.loads((out / "case" / "case.json").read_text()),
    }


@pytest.mark.slow
def test_the_tiny_study_runs_every_stage(tiny: tuple[Path, Path]) -> None:
    _, out = tiny
    stages = json.loads((out / "stages.json").read_text())["stages"]
    assert [s["kind"] for s in stages] == ["sweep", "sweep", "power", "power", "train_ss",
                                           "test_ss", "train", "evaluate", "mechanism",
                                           "ranking", "ranking", "case"]
    assert all(s["status"] == "done" and s["wall_time_s"] > 0 for s in stages)
    settings = json.loads((out / "pipeline.json").read_text())
    assert settings["pipeline"]["upset"] == {"kind": "rupture",
                                             "signal": "tether_winch.force_kite",
                                             "above": 1700.0}
    assert {"kiteguard", "numpy", "python"} <= set(settings["versions"])
    # every stage rated the pipeline's upset, not the scenario's own 2 kN
    for study in ("sweep/w0.05", "train_ss", "test_ss"):
        summary = json.loads((out / study / "summary.json").read_text())
        assert summary["threshold"] == 1700.0
        assert summary["problem"]["upset"] == {"signal": "tether_winch.force_kite",
                                               "above": 1700.0}
    omega = [json.loads((out / "sweep" / w / "settings.json").read_text())
             for w in ("w0.05", "w0.1")]
    assert [o["problem"]["overrides"][-1] for o in omega] == [
        "components.controller.parameters.omega_0r=0.05",
        "components.controller.parameters.omega_0r=0.1"]
    found = _results(out)
    rows = {r["predictor"]: r for r in found["detection"]}
    assert list(rows)[0] == "none" and "threshold+2%" in rows and "svm-model" in rows
    assert rows["none"]["n_fn_trials"] > 0 and rows["none"]["n_missed"] == rows["none"][
        "n_fn_trials"]
    assert rows["threshold+2%"]["n_missed"] < rows["none"]["n_missed"]  # it avoids some
    assert found["train"]["n_windows"]["upset"] > 0 and found["train"]["features"]
    assert found["case"]["avoided"] is True and (out / "case" / "case.png").stat().st_size
    assert found["case"]["peak_with_N"] < 1700.0 < found["case"]["peak_without_N"]
    assert (out / "ranking_measured" / "loss_over_downtime.png").is_file()
    # the mechanism of every test rupture, flown again (the test study keeps no data), with
    # each predictor's lead time and the training study's nominal samples
    mechanism = json.loads((out / "mechanism" / "mechanism.json").read_text())
    test = json.loads((out / "test_ss" / "summary.json").read_text())
    assert len(mechanism["rows"]) == test["n_failure_evaluations"]
    assert all(r["peak_force_N"] == pytest.approx(r["g"], rel=1e-8) for r in mechanism["rows"])
    leads = {p["predictor"]: p for p in mechanism["lead_times"]["predictors"]}
    assert set(leads) == {"threshold+2%", "svm-model"}
    assert leads["threshold+2%"]["n"] == len(mechanism["rows"])
    assert mechanism["airspeed_alpha"]["separation"] is not None
    traces = read_traces(out / "case" / TRACES)  # both flights, around the trigger
    assert set(traces) == {"with", "without"}
    assert all(len(f["time"]) and "tether_winch.winch_acceleration" in f
               for f in traces.values())


@pytest.mark.slow
def test_the_avoidance_ends_with_each_predictor_in_the_loop(tiny: tuple[Path, Path]) -> None:
    """Every flight in which a predictor (threshold or SVM) raised the flag still flies its
    pumping cycle to the end of the retraction: the avoidance ends and traction resumes."""
    _, out = tiny
    for slug in ("threshold_2_", "svm-model"):
        flights = [json.loads(line) for part in ("fn", "fp") for line in
                   (out / "evaluate" / slug / part / "records.jsonl").read_text().splitlines()]
        alarmed = [r["run"] for r in flights if r["run"].get("alarm")]
        assert alarmed, slug
        assert all(r["end_reason"] == "stop_when" and r["cycles_completed"] == 1
                   for r in alarmed), slug


@pytest.mark.slow
def test_the_tiny_study_report_renders_in_chromium(tiny: tuple[Path, Path]) -> None:
    """The report of a real pipeline run: every section there, every image loads."""
    from headless import chromium, load

    _, out = tiny
    report = out / "report.html"
    text = report.read_text()
    assert "not run yet" not in text and "a tiny real study for the test suite" in text
    assert "The upset of this study (rupture): tether_winch.force_kite above 1700" in text
    if chromium() is None:
        pytest.skip("chromium is not installed: `apt-get install -y chromium` (Debian)")
    page = load(report, {
        "images": "Array.from(document.images).map(i => i.complete && i.naturalWidth > 0)",
        "sections": "Array.from(document.querySelectorAll('h2[id]')).map(h => h.id)"})
    assert page.errors == []
    assert len(page.values["images"]) == text.count("<img ") >= 6
    assert all(page.values["images"])
    assert page.values["sections"] == ["headline", "sweep", "studies", "model", "detection",
                                       "mechanism", "ranking", "case", "settings"]


@pytest.mark.slow
def test_a_killed_study_continues_to_the_same_result(tiny: tuple[Path, Path],
                                                     tmp_path: Path) -> None:
    """SIGKILL in the middle of the evaluation, then the same command: the same numbers."""
    file, finished = tiny
    out = tmp_path / "study"
    # steps A and B as the finished study has them (the same settings, so the pipeline
    # finds them done): the kill falls in the evaluation, where most of the runs are
    out.mkdir()
    for name in ("pipeline.json", "sweep", "power", "train_ss", "test_ss", "model"):
        (shutil.copytree if (finished / name).is_dir() else shutil.copy)(
            finished / name, out / name)
    proc = subprocess.Popen(_study(file, out), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    journal = out / "evaluate" / "svm-model" / "fp" / "records.jsonl"
    deadline = time.monotonic() + 600
    while not (journal.is_file() and journal.read_text().count("\n") >= 2):
        assert proc.poll() is None, "the study ended before it could be killed"
        assert time.monotonic() < deadline
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (out / "evaluate" / "detection.json").exists()
    again = subprocess.run(_study(file, out), capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "[7/12]" not in again.stderr and "[8/12]" in again.stderr  # only what is left
    assert _results(out) == _results(finished)
    evaluation = [s for s in json.loads((out / "stages.json").read_text())["stages"]
                  if s["kind"] == "evaluate"]
    assert evaluation[0]["resumed"] is True


@pytest.mark.slow
def test_a_directory_of_other_settings_is_refused(tiny: tuple[Path, Path], tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    file, out = tiny
    other = tmp_path / "other.yaml"
    other.write_text(TINY.replace("cycles: 10", "cycles: 11"))
    assert main(["study", str(other), "--out", str(out), "--no-report"]) == 2
    assert "holds a study of other settings" in capsys.readouterr().err


def test_bad_pipeline_files_name_the_file_and_the_key(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    cases = {
        "sweep: {n_per_levle: 40}": "sweep.n_per_levle",
        "upset: {kind: signal, above: 3}": "upset",
        "upset: {kind: stal}": "upset.kind",
        "reference_omega_0r: 0.3": "reference_omega_0r",
        "predictors: [threshold:big]": "predictors.0",
        "test_study: {seed: 10}": "test_study.seed",  # the training study's own seed
    }
    for text, key in cases.items():
        file = tmp_path / "bad.yaml"
        file.write_text(f"scenario: project\n{text}\n")
        assert main(["study", str(file), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert str(file) in err and key in err, (text, err)
    file.write_text("scenario: project\n")
    assert main(["study", str(file), "--out", str(tmp_path / "o"), "--scale", "tiny"]) == 2
    assert "no scale 'tiny'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # nothing is started on a bad file


def test_upset_kinds_and_their_keys() -> None:
    assert resolve_upset({}) == TETHER_RUPTURE
    assert resolve_upset({"kind": "rupture", "above": 2400}) == replace(TETHER_RUPTURE,
                                                                        limit=2400.0)
    assert resolve_upset({"kind": "stall", "for": 0.5}) == Upset(
        "aircraft.alpha", UPSET_KINDS["stall"].limit, hold=0.5)
    assert resolve_upset({"kind": "winch_saturation"}).hold == 2.0
    assert resolve_upset({"kind": "crash"}) == Upset("aircraft.position_O_z", 0.0)
    assert resolve_upset({"kind": "signal", "signal": "aircraft.airspeed", "below": 12.0,
                          "for": 1.0}) == Upset("aircraft.airspeed", 12.0, True, 1.0)
    assert resolve_upset({"kind": "path_error", "above": 50}) == Upset(
        "controller.path_error", 50.0)


def test_the_shipped_pipeline_at_both_scales() -> None:
    paper = load_pipeline("paper")
    smoke = load_pipeline("paper", "smoke")
    assert paper["false_alarms"]["cycles"] == 20000 and smoke["false_alarms"]["cycles"] < 1000
    assert paper["predictors"] == smoke["predictors"] and len(paper["predictors"]) == 6
    assert paper["omega_0r"] == [0.025, 0.05, 0.075, 0.1]
    assert paper["upset"] == {"kind": "rupture", "signal": "tether_winch.force_kite",
                              "above": 2000.0}
    assert smoke["sweep"]["seed"] == paper["sweep"]["seed"]  # only the sizes shrink
    with pytest.raises(ScenarioError, match="false_alarms.cycles"):
        load_pipeline("paper", overrides=["false_alarms.cycles=0"])


def test_the_paper_scale_is_the_paper_s_size_and_every_scale_says_what_it_is() -> None:
    """3e4-run training and test studies (10 levels of 3300 at the paper profile's p_f of
    2.5e-10), 2e4 false-alarm cycles; reduced keeps its 500 runs a level; each scale has its
    line in --help."""
    from kiteguard.analysis.pipeline import scale_descriptions, sized_n_per_level

    assert sized_n_per_level(30000, 1e-3) == 10710 and sized_n_per_level(30000, 2e-7) == 4690
    assert sized_n_per_level(30000, 0.5) == 30000  # one level: plain Monte Carlo
    paper, reduced = load_pipeline("paper"), load_pipeline("paper", "reduced")
    for study in ("train_study", "test_study"):
        n = paper[study]["n_per_level"]
        assert n == 3300 and 2.5e4 <= n + 9 * 0.9 * n <= 3.1e4
        assert reduced[study]["n_per_level"] == 500
    assert paper["false_alarms"]["cycles"] >= 20000 > reduced["false_alarms"]["cycles"]
    descriptions = scale_descriptions()
    assert set(descriptions) == {"paper", "reduced", "smoke"} and all(descriptions.values())
    assert "3e4" in descriptions["paper"] and "6 times fewer" in descriptions["reduced"]
    assert load_pipeline("paper", overrides=["train_study.n_per_level=1000"])[
        "train_study"]["n_per_level"] == 1000  # an explicit n wins over the sizing
    with pytest.raises(ScenarioError, match="sweep"):
        load_pipeline("paper", overrides=["sweep.runs=3000"])  # runs needs expected_p_f


def test_the_paper_pipeline_flies_the_paper_profile_in_its_power_campaigns() -> None:
    """The endurance campaign's overrides are the `paper` scenario's controller and wind
    keys (all but the initial mode, which a campaign of many cycles starts in its own)."""
    from kiteguard.orchestrator.scenario import load_scenario

    paper = load_pipeline("paper")
    assert paper["scenario"] == "paper"
    components = load_scenario("paper").components
    expected = {f"components.{role}.parameters.{k}": v for role in ("controller", "wind")
                for k, v in components[role].parameters.items() if k != "initial_mode"}
    given = dict(o.split("=", 1) for o in paper["power"]["overrides"])
    assert given.keys() == expected.keys()
    assert all(json.loads(given[k]) == v for k, v in expected.items())


def test_the_segmentation_is_the_paper_text_s_or_ours() -> None:
    """disjoint (default): 6 s apart; overlapping: Segmentation's 0.2 s; a shift that
    contradicts the named reading is refused with the key."""
    assert load_pipeline("paper")["training"]["window_shift"] == 6.0
    overlapping = load_pipeline("paper", overrides=["training.segmentation=overlapping"])
    assert overlapping["training"]["window_shift"] == 0.2
    assert load_pipeline("paper", overrides=["training.segmentation=overlapping",
                                             "training.window_shift=1.0"]
                         )["training"]["window_shift"] == 1.0
    with pytest.raises(ScenarioError, match="training.window_shift"):
        load_pipeline("paper", overrides=["training.window_shift=0.2"])


MICRO = """\
scenario: project
upset: {kind: rupture, above: 1700.0}
omega_0r: [0.05]
sweep: {n_per_level: 20, max_levels: 1}
power: {run: false}
train_study: {n_per_level: 20, max_levels: 1}
test_study: {n_per_level: 20, max_levels: 1}
false_alarms: {cycles: 4}
predictors: [threshold:0.02]
"""


@pytest.mark.slow
def test_a_study_on_a_dask_scheduler_equals_local_workers(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    """--scheduler: the same stages, the same numbers as local workers."""
    distributed = pytest.importorskip("distributed")
    file = tmp_path / "micro.yaml"
    file.write_text(MICRO)
    assert main(["study", str(file), "--out", str(tmp_path / "local"), "--workers", "2",
                 "--no-report"]) == 0
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        assert main(["study", str(file), "--out", str(tmp_path / "dask"), "--scheduler",
                     cluster.scheduler_address, "--no-report"]) == 0
    found = {}
    for where in ("local", "dask"):
        out = tmp_path / where
        found[where] = (
            [json.loads((out / s / "summary.json").read_text())["p_f"]
             for s in ("sweep/w0.05", "train_ss", "test_ss")],
            [{k: r.get(k) for k in RESULT_KEYS} for r in json.loads(
                (out / "evaluate" / "detection.json").read_text())["predictors"]])
    assert found["dask"] == found["local"]
    assert found["local"][1][0]["n_fn_trials"] > 0  # there were ruptures to replay
    assert not (tmp_path / "local" / "model").exists()  # no svm: no training stage
    assert main(["report", str(tmp_path / "local")]) == 0
    page = (tmp_path / "local" / "report.html").read_text()
    assert "the power campaigns: not part of this pipeline (power.run is false)" in page
    assert "the trained model: not part of this pipeline (no svm among its predictors)" in page
    capsys.readouterr()
