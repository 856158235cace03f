"""kiteguard report DIR of a study: report.html holds every stage's numbers beside the paper's.

The study directory is made of the committed results under studies/ (tests/study_fixture.py).
"""

from __future__ import annotations

import base64
import html
import json
import re
import shutil
from pathlib import Path

import pytest
from study_fixture import CASE_FOLDERS, OMEGAS, STUDIES, make_study, needs_studies

from kiteguard.analysis.avoidance import paper_reference as paper
from kiteguard.analysis.avoidance.case_figure import fly_case, write_traces
from kiteguard.analysis.avoidance.evaluate import study_predictor
from kiteguard.analysis.cli import main
from kiteguard.analysis.reports.mechanism import run_mechanism
from kiteguard.analysis.reports.study_report import NOT_RUN, write_report

pytestmark = needs_studies
PNG = b"\x89PNG\r\n\x1a\n"
IMG = re.compile(r"<img src='([^']*)'")
WHY = re.compile(r"<td class='why'>([^<]*)</td>")


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_study(tmp_path_factory.mktemp("study") / "study")


@pytest.fixture(scope="module")
def page(study: Path) -> str:
    assert main(["report", str(study)]) == 0
    return (study / "report.html").read_text()


def _text(page: str) -> str:
    """The page's visible text: tags out, entities decoded, runs of white space one space."""
    text = re.sub(r"<[^>]+>", " ", re.sub(r"<style>.*?</style>", "", page, flags=re.S))
    return re.sub(r"\s+", " ", html.unescape(text))


def test_every_stage_number_is_in_the_report(study: Path, page: str) -> None:
    text = _text(page)
    for w in OMEGAS:
        summary = json.loads((study / "sweep" / f"w{w}" / "summary.json").read_text())
        campaign = json.loads((study / "power" / f"w{w}" / "campaign.json").read_text())
        row = re.search(rf" {w} {summary['p_f']:.3g} {summary['cov']:.2g} "
                        rf"{summary['n_evaluations']} {summary['n_failure_evaluations']} 0 "
                        rf"{campaign['cycle_power_W']['mean']:.0f} ± ", text)
        assert row, f"no sweep row of omega_0r {w}"
    for s in stages(study):
        assert f"{s['name']} {s['kind']} {s['folder']} done {s['wall_time_s']:.1f}" in text
    detection = json.loads((study / "evaluate" / "detection.json").read_text())
    for r in detection["predictors"]:
        assert f"{r['predictor']} {100 * r['pr_fp']:.2f} % ({r['n_false_alarms']}/" \
               f"{r['n_fp_trials']})" in text
        assert f"{100 * r['pr_fn']:.2f} % ({r['n_missed']}/{r['n_fn_trials']})" in text
    for line in (study / "model" / "features.csv").read_text().splitlines()[1:]:
        assert line.split(",")[1] in text
    assert "Test rupture 564 flown with threshold:0.12 : avoided." in text
    # the committed studies keep no raw data: the mechanism and the case flights' signals
    # are all that is missing, each saying how to make it
    assert text.count(NOT_RUN) == 2
    assert f"the rupture mechanism: {NOT_RUN}" in text and "kiteguard mechanism" in text
    assert f"the case flights' signals: {NOT_RUN}" in text and "remove case/" in text


def stages(study: Path) -> list[dict]:
    return json.loads((study / "stages.json").read_text())["stages"]


def test_the_paper_is_beside_ours_and_every_difference_has_a_sentence(page: str) -> None:
    text = _text(page)
    for ref in paper.DETECTION[:-1]:
        assert f"{100 * ref['pr_fp']:.2f} %" in text and f"{100 * ref['pr_fn']:.2f} %" in text
    for feature, _ in paper.FEATURES:
        assert feature in text
    assert "2e-07" in text and str(paper.TRAINING_RUPTURES) in text
    reasons = WHY.findall(page)
    assert len(reasons) >= 25 and all(len(r) > 40 and r.endswith(".") for r in reasons)
    # computed from the data: 5.1e-4 / 2e-7, and the 0.99 peak quantile of the campaign
    assert "Ours is 2550 times the paper's" in text
    assert "their 0.99 quantile is F_set + 12.5 %" in text


def test_the_page_is_self_contained(study: Path, page: str) -> None:
    sources = IMG.findall(page)
    assert len(sources) == 8  # sweep, CCDFs, selection, confusion, 2 losses, fp_fn, case
    for src in sources:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1]).startswith(PNG)
    confusion = base64.b64encode((study / "model" / "confusion.png").read_bytes()).decode()
    assert f"data:image/png;base64,{confusion}'" in page
    assert "<script" not in page and "http://" not in page and "https://" not in page
    assert "<link" not in page


def test_a_zero_miss_rate_is_reported_as_a_bound(tmp_path: Path) -> None:
    study = make_study(tmp_path / "study")
    path = study / "evaluate" / "detection.json"
    detection = json.loads(path.read_text())
    row = next(r for r in detection["predictors"] if r["predictor"] == "threshold+8%")
    row.update(n_missed=0, pr_fn=0.0, avoided_fraction=1.0)
    path.write_text(json.dumps(detection))
    text = _text(write_report(study).read_text())
    # Clopper-Pearson upper bound of 0 of 32: 1 - 0.025 ** (1 / 32) = 10.9 %
    assert "None of our 32 ruptures is missed, which bounds Pr(FN) only below 10.9 %" in text


def test_missing_stages_read_not_run_yet(tmp_path: Path) -> None:
    study = make_study(tmp_path / "study")
    for folder in ("power", "evaluate", "ranking_measured", "case", "model"):
        shutil.rmtree(study / folder)
    rows = stages(study)
    for s in rows:
        if s["folder"] in ("evaluate", "ranking_measured", "case", "model") \
                or s["folder"].startswith("power"):
            s.update(status="pending", wall_time_s=None, finished=None)
    (study / "stages.json").write_text(json.dumps({"stages": rows}))
    text = _text(write_report(study).read_text())
    for what in ("the power campaigns", "the trained model", "the evaluation",
                 "with our measured inputs", "the case figure"):
        assert f"{what}: {NOT_RUN}" in text
    assert "evaluate evaluate evaluate " + NOT_RUN in text
    assert "p_f at the reference omega_0r 0.05 rad/s" in text  # the sweep is still there


def test_a_study_with_only_its_pipeline_file_reads_not_run_yet(tmp_path: Path) -> None:
    study = make_study(tmp_path / "study")
    for path in study.iterdir():
        if path.name != "pipeline.json":
            shutil.rmtree(path) if path.is_dir() else path.unlink()
    text = _text(write_report(study).read_text())
    assert text.count(NOT_RUN) >= len(CASE_FOLDERS) + 2
    assert "<img" not in (study / "report.html").read_text()


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """The committed study with a mechanism and case flights of a real tiny study (the
    project profile rated at 1.7 kN: about a third of its runs rupture)."""
    root = tmp_path_factory.mktemp("flown")
    ss = root / "ss"
    assert main(["ss", "project", "--set", "upset.above=1700", "--out", str(ss),
                 "--n-per-level", "12", "--max-levels", "1", "--seed", "4",
                 "--keep-csv", "all", "--workers", "2"]) == 0
    study = make_study(root / "study")
    pipeline = json.loads((study / "pipeline.json").read_text())
    pipeline["pipeline"]["upset"]["above"] = 1700.0  # the tiny study's rating
    (study / "pipeline.json").write_text(json.dumps(pipeline))
    result = run_mechanism(ss, study / "mechanism")
    write_traces(fly_case(ss, study_predictor(ss, "threshold:0.02")), study / "case")
    return write_report(study).parent, result


def test_the_mechanism_and_the_case_flights_are_drawn(flown: tuple[Path, dict]) -> None:
    study, result = flown
    page = (study / "report.html").read_text()
    text = _text(page)
    assert NOT_RUN not in text
    assert len(IMG.findall(page)) == 8 + 4  # airspeed-alpha, winch acceleration, reel, wind
    s, sep = result["summary"], result["airspeed_alpha"]["separation"]
    assert f"{s['n_upset_runs']} upset runs of ss , {s['n_measured']} measured" in text
    for row in result["rows"]:
        assert f" {row['id']} {row['g']:.0f} {row['t_upset_s']:.4g} " in text
    # the classifier's line, accuracy and MCC beside the figure
    assert f"{sep['w_airspeed_per_m_s']:.4g} v_a + {sep['w_alpha_per_deg']:.4g} alpha_deg" in text
    assert f"training accuracy {sep['accuracy']:.3f}" in text and f"MCC {sep['mcc']:.3f}" in text
    for quantity in ("flight mode at the upset", "bang-bang precursor", "airspeed at the upset",
                     "winch acceleration before the rupture", "wind speed around the trigger",
                     "winch acceleration in the 1.2 s after the trigger"):
        assert quantity in text
    assert "Lead times: not available: no evaluation of this study" in text
    reasons = WHY.findall(page)
    assert all(len(r) > 40 and r.endswith(".") for r in reasons)


def test_the_committed_paper_study_shows_its_mechanism(tmp_path: Path) -> None:
    """studies/paper_project_reduced holds the mechanism and the case flights: every section
    is there, the numbers are those of mechanism.json; without them the page says how to
    make them."""
    study = Path(shutil.copytree(STUDIES / "paper_project_reduced", tmp_path / "paper"))
    page = write_report(study).read_text()
    text = _text(page)
    assert NOT_RUN not in text
    result = json.loads((study / "mechanism" / "mechanism.json").read_text())
    s = result["summary"]
    assert f"{s['n_bang_bang']} of {s['n_measured']} ({100 * s['bang_bang_share']:.0f} %)" in text
    for p in result["lead_times"]["predictors"]:
        assert f"{p['predictor']} {p['n']} {p['n_no_alarm']} {p['n_in_time']} " in text
    assert "lead time before the upset" in text and "winch acceleration before the rupture" \
        in text
    for alt in ("airspeed over alpha", "winch acceleration", "reel speed",
                "wind speed around the trigger"):
        assert f"alt='{alt}'" in page
    shutil.rmtree(study / "mechanism")
    (study / "case" / "case_traces.json").unlink()
    text = _text(write_report(study).read_text())
    assert f"the rupture mechanism: {NOT_RUN}" in text
    assert f"the case flights' signals: {NOT_RUN}" in text


def test_nominal_windows_per_3e4_cycles_beside_the_paper_s() -> None:
    """studies/paper_project_reduced's 33 115 windows of 1400 cycles, 6 s apart: the
    paper's 7.1e5 per 3e4, 30 times fewer than the overlapping reading of its text."""
    from kiteguard.analysis.reports.study_report import segments_row

    name, ours, theirs, why = segments_row(33115, 1400, {"segmentation": "disjoint",
                                                         "window_shift": 6.0})
    assert (ours, theirs) == ("7.1e+05", "7.1e+05")
    assert "overlapping windows (Delta T_s 0.2 s) would give about 2.1e+07" in why
    assert "fits the disjoint reading" in why
    _, ours, _, why = segments_row(33115 * 30, 1400, {"segmentation": "overlapping",
                                                      "window_shift": 0.2})
    assert ours == "2.13e+07" and "fits the disjoint reading" in why


def test_both_false_alarm_readings_and_both_peak_quantiles_stand_side_by_side() -> None:
    from kiteguard.analysis.avoidance.ranking import check_rows
    from kiteguard.analysis.reports.study_report import detection_section

    row = {"predictor": "threshold+8%", "pr_fp": 0.1, "n_fp_trials": 100,
           "n_false_alarms": 10, "pr_fn": 0.5, "n_fn_trials": 4, "n_missed": 2,
           "pr_fp_test_ss": 0.3, "n_fp_test_ss_trials": 200, "n_false_alarms_test_ss": 60}
    rows = check_rows([row])
    for r in rows:
        r["pr_fp_ci"] = r["pr_fn_ci"] = None if r["n_fp_trials"] is None else [0.05, 0.2]
    page = detection_section((rows, {"peak_q99_first_level": 0.125, "fp_seeds": 100,
                                     "force_set_traction": 1600.0}), 0.11, [])
    assert "10.00 % (10/100)" in page and "30.00 % (60/200)" in page
    assert "F_set + 12.5 % (first SS level); F_set + 11.0 % (endurance campaign)" in page
    assert "the paper&#x27;s reading" in page and "3 times our Monte Carlo rate" in page
    assert "separate Monte Carlo simulation run" in page
    assert "our nominal cycle peaks spread wider" in page  # F_set + 12.5 % against + 7 %


@pytest.mark.parametrize(("q99", "reading"), [
    (0.125, "spread wider"), (0.05, "spread narrower"),
    (0.071, "the 0.99 quantiles of the nominal cycle peaks agree")])
def test_a_false_alarm_rate_apart_from_the_paper_s_is_read_from_the_peak_quantiles(
        q99: float, reading: str) -> None:
    from kiteguard.analysis.avoidance.ranking import check_rows
    from kiteguard.analysis.reports.study_report import _fp_sentence

    row = check_rows([{"predictor": "threshold+10%", "pr_fp": 0.0007, "n_fp_trials": 20000,
                       "n_false_alarms": 14, "pr_fn": 0.01, "n_fn_trials": 1000}])[0]
    row["pr_fp_ci"] = [0.0004, 0.00118]  # the paper's 0.13 % lies above it
    ref = {"pr_fp": 0.0013}
    assert reading in _fp_sentence(row, ref, q99)


def test_the_loss_inputs_are_our_sample_averages_beside_the_campaign_s_and_the_paper_s() -> None:
    from kiteguard.analysis.reports.study_report import loss_inputs_section

    header = {"p_f_test_study": 1e-3, "loss_inputs": {
        "P_pc": 3500.0, "t_pc": 135.0, "P_em": 650.0, "n_cycles": 1990, "n_false_alarms": 40}}
    rows = [{"predictor": "threshold+8%", "p_em_W": 600.0}]
    page = loss_inputs_section((rows, header), {"power_W": 3600.0, "duration_s": 140.0,
                                                "cycles": 240})
    assert "3.50 kW (1990 nominal cycles of the evaluation); 3.60 kW (power campaign" in page
    assert "2.25 min (1990 nominal cycles" in page and "0.65 kW over all 40 false alarms" in page


def test_the_page_opens_with_the_headline_and_ends_with_the_settings(page: str) -> None:
    order = [page.index(f"id='{a}'") for a in ("headline", "sweep", "model", "detection",
                                                "ranking", "case", "settings")]
    assert order == sorted(order)
    headline = _text(page[order[0]:order[1]])
    for words in ("p_f per cycle at omega_0r 0.05 rad/s", "at 2 x omega_0r",
                  f"{paper.TRAINING_RUPTURES} ({paper.TRAINING_CYCLES})",
                  "Pr(FP), thresholds F_set + 8 .. 16 %", "0.48 % / 0.13 %",
                  "lowest loss, the paper's inputs", "SVM: Pr(FP)"):
        assert words in headline, words
