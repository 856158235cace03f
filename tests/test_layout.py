"""The study layout: every file a study writes is the layout's, under the names the committed
studies have; omega_0r is recorded as a number and read back, also from studies made before."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from kiteguard.analysis.awe import OMEGA_KEY, study_omega_0r
from kiteguard.analysis.cli import main
from kiteguard.analysis.pipeline import Pipeline, defaults
from kiteguard.analysis.reports.study_report import render
from kiteguard.analysis.runs.layout import StudyLayout

STUDIES = Path(__file__).resolve().parents[1] / "studies"
DIVE = ["--set", "components.aircraft.parameters.position0_O_z=-0.5",  # every run a crash in
        "--set", "components.aircraft.parameters.velocity0_O_z=20.0",  # its first steps
        "--set", "stop_time=1.0"]
CCDF = {"ccdf.json", "ccdf.png"}  # the result's curve, beside the layout's files
OMEGAS = (0.025, 0.05, 0.075, 0.1)  # the committed studies' omega_0r


def _files(folder: Path) -> set[Path]:
    """The files of ``folder`` but the CCDF's (no figure when no run has a g)."""
    return {p for p in folder.rglob("*") if p.is_file() and p.name not in CCDF}


def test_the_names_are_those_of_the_committed_studies(tmp_path: Path) -> None:
    at = StudyLayout(tmp_path)
    assert [p.relative_to(tmp_path).as_posix() for p in (
        at.settings, at.records, at.csv, at.theta(12), at.levels, at.summary, at.campaign,
        at.detection, at.journal("threshold_8_", "fn").records, at.pipeline, at.stages,
        at.sweep(0.05).summary, at.power(0.1).campaign, at.train_ss.summary,
        at.test_ss.records, at.model.train_json, at.evaluate.detection,
        at.mechanism.mechanism_json, at.ranking(False).ranking_json,
        at.ranking(True).ranking_json, at.case.case_json)] == [
        "settings.json", "records.jsonl", "csv", "theta/b000012.npy", "levels.json",
        "summary.json", "campaign.json", "detection.json", "threshold_8_/fn/records.jsonl",
        "pipeline.json", "stages.json", "sweep/w0.05/summary.json", "power/w0.1/campaign.json",
        "train_ss/summary.json", "test_ss/records.jsonl", "model/train.json",
        "evaluate/detection.json", "mechanism/mechanism.json", "ranking/ranking.json",
        "ranking_measured/ranking.json", "case/case.json"]
    paper = StudyLayout(STUDIES / "paper_project_reduced")
    assert [s.root.name for s in paper.omega_studies("sweep")] == [
        "w0.025", "w0.05", "w0.075", "w0.1"]
    assert all(s.summary.is_file() for s in paper.omega_studies("sweep"))
    assert all(paper.power(w).campaign.is_file() for w in OMEGAS)


def test_the_pipeline_stages_are_the_layout_folders_and_markers(tmp_path: Path) -> None:
    settings = defaults() | {"scenario": "project"}
    stages = Pipeline(settings, tmp_path).stages()
    at, ref, omegas = StudyLayout(tmp_path), settings["reference_omega_0r"], settings["omega_0r"]
    assert [(at.relative(s.folder), s.marker.relative_to(tmp_path).as_posix(), s.omega_0r)
            for s in stages] == [
        *((f"sweep/w{w:g}", f"sweep/w{w:g}/summary.json", w) for w in omegas),
        *((f"power/w{w:g}", f"power/w{w:g}/campaign.json", w) for w in omegas),
        ("train_ss", "train_ss/summary.json", ref), ("test_ss", "test_ss/summary.json", ref),
        ("model", "model/train.json", None), ("evaluate", "evaluate/detection.json", None),
        ("mechanism", "mechanism/mechanism.json", None),
        ("ranking", "ranking/ranking.json", None),
        ("ranking_measured", "ranking_measured/ranking.json", None),
        ("case", "case/case.json", None)]


def test_a_subset_study_and_a_campaign_write_the_layout_and_record_omega(
        tmp_path: Path, fmu_dir: Path) -> None:
    common = [*DIVE, "--fmu-dir", str(fmu_dir), "--workers", "1"]
    omega = ["--set", f"{OMEGA_KEY}=0.075"]
    assert main(["ss", "default", "--out", str(tmp_path / "ss"), "--n-per-level", "10",
                 *common, *omega]) == 0
    ss = StudyLayout(tmp_path / "ss")
    summary = json.loads(ss.summary.read_text())
    assert summary["omega_0r"] == 0.075 and study_omega_0r(summary) == 0.075
    assert "omega_0r" not in json.loads(ss.settings.read_text())["problem"]  # old ones resume
    assert _files(ss.root) == {ss.settings, ss.records, ss.levels, ss.summary, ss.theta(0)}
    assert main(["mc", "default", "--out", str(tmp_path / "mc"), "--seeds", "1",
                 *common]) == 0
    mc = StudyLayout(tmp_path / "mc")
    campaign = json.loads(mc.campaign.read_text())
    assert campaign["omega_0r"] == 0.05 and "omega_0r" not in json.loads(
        mc.settings.read_text())  # no override: the controller's default, as a number
    assert _files(mc.root) == {mc.settings, mc.records, mc.campaign}


def test_the_recorded_field_wins_and_the_fallback_reads_the_overrides() -> None:
    assert study_omega_0r({"omega_0r": 0.1, "overrides": [f"{OMEGA_KEY}=0.025"]}) == 0.1
    assert study_omega_0r({"problem": {"overrides": ["stop_time=3", f"{OMEGA_KEY}=0.025"]}}
                          ) == 0.025
    assert study_omega_0r({"overrides": [f"{OMEGA_KEY}=0.025", f"{OMEGA_KEY}=0.1"]}) == 0.1
    assert study_omega_0r({"problem": {"overrides": [f"{OMEGA_KEY}0=1"]}}) == 0.05  # default


@pytest.mark.parametrize("study", ["ss_project_w0.05", "mc_project_w0.05", "ss_project_w0.1",
                                   "mc_project_w0.025"])
def test_committed_studies_without_the_field_give_their_omega(study: str) -> None:
    at = StudyLayout(STUDIES / "omega_0r" / study)
    data = json.loads((at.summary if study.startswith("ss") else at.campaign).read_text())
    assert "omega_0r" not in data  # written before the field
    assert study_omega_0r(data) == float(study.rsplit("_w", 1)[1])


def test_the_committed_pipeline_study_gives_its_omega_per_folder() -> None:
    paper = StudyLayout(STUDIES / "paper_project_reduced")
    for w in OMEGAS:
        assert study_omega_0r(json.loads(paper.sweep(w).summary.read_text())) == w
        assert study_omega_0r(json.loads(paper.power(w).campaign.read_text())) == w


def test_tradeoff_and_report_of_the_committed_studies_are_remade_byte_for_byte(
        tmp_path: Path) -> None:
    folder = STUDIES / "omega_0r"
    points = [f"{p}={folder}/ss_{p}_w{w}:{folder}/mc_{p}_w{w}"  # the committed order
              for w in ("0.025", "0.05", "0.075", "0.1") for p in ("paper", "project")]
    assert main(["tradeoff", "--out", str(tmp_path), *points]) == 0
    for name in ("tradeoff.md", "tradeoff.json"):
        assert (tmp_path / name).read_bytes() == (folder / name).read_bytes()

    def undated(text: str) -> str:
        return re.sub(r"report written [^<]*<", "report written <", text)

    for study in ("paper_project_reduced", "paper"):
        assert undated(render(STUDIES / study)) == undated(
            (STUDIES / study / "report.html").read_text())
