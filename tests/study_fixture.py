"""A ``kiteguard study`` output directory made of the committed results under studies/.

The omega_0r sweep and power campaigns of studies/omega_0r (profile ``project``) and the
case study of studies/case_project_2kN, copied into the layout ``kiteguard study`` writes,
with a pipeline.json and stages.json like its own.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

STUDIES = Path(__file__).resolve().parents[1] / "studies"
needs_studies = pytest.mark.skipif(
    not (STUDIES / "case_project_2kN").is_dir(),
    reason=f"needs the repository's committed studies/ beside tests/ ({STUDIES} is missing; "
           "a copy of tests/ alone, as in the wheel run of .ci/run, has none)")
OMEGAS = ("0.025", "0.05", "0.075", "0.1")
CASE = STUDIES / "case_project_2kN"
CASE_FOLDERS = {"train_ss": "train_ss", "test_ss": "test_ss", "model": "model",
                "evaluate": "evaluation", "ranking": "ranking_paper_inputs",
                "ranking_measured": "ranking_measured"}
"""Study folder -> the case study's folder it is copied from."""
CASE_ID, CASE_PREDICTOR = 564, "threshold:0.12"


def stages() -> list[dict]:
    """Every stage of the fixture, done, with made-up wall times."""
    rows = [(f"sweep w{w}", "sweep", f"sweep/w{w}") for w in OMEGAS]
    rows += [(f"power w{w}", "power", f"power/w{w}") for w in OMEGAS]
    rows += [("train_ss", "train_ss", "train_ss"), ("test_ss", "test_ss", "test_ss"),
             ("train", "train", "model"), ("evaluate", "evaluate", "evaluate"),
             ("ranking", "ranking", "ranking"), ("ranking measured", "ranking",
                                                 "ranking_measured"),
             ("case", "case", "case")]
    return [{"name": n, "kind": k, "folder": f, "status": "done", "wall_time_s": 10.0 + i,
             "finished": "2026-12-15T20:00:00+00:00"} for i, (n, k, f) in enumerate(rows)]


def make_study(out: Path) -> Path:
    """Write the study directory ``out`` and return it."""
    out.mkdir(parents=True, exist_ok=True)
    for w in OMEGAS:
        shutil.copytree(STUDIES / "omega_0r" / f"ss_project_w{w}", out / "sweep" / f"w{w}")
        shutil.copytree(STUDIES / "omega_0r" / f"mc_project_w{w}", out / "power" / f"w{w}")
    for folder, source in CASE_FOLDERS.items():
        shutil.copytree(CASE / source, out / folder)
    (out / "case").mkdir()
    shutil.copy(CASE / f"case_threshold12_id{CASE_ID}.png", out / "case" / "case.png")
    (out / "case" / "case.json").write_text(json.dumps(
        {"test_id": CASE_ID, "predictor": CASE_PREDICTOR, "avoided": True}))
    pipeline = {
        "scenario": "project", "overrides": [],
        "upset": {"kind": "rupture", "signal": "tether_winch.force_kite", "above": 2000.0},
        "omega_0r": [float(w) for w in OMEGAS], "reference_omega_0r": 0.05,
        "sizes": {"sweep": {"n_per_level": 500, "max_levels": 12}, "power": {"seeds": 20}},
        "predictors": ["threshold:0.08", "threshold:0.12", "svm:model"],
        "loss": {"p_f": 2e-7, "P_em": 400.0}}
    (out / "pipeline.json").write_text(json.dumps({
        "file": "scenarios/study_fixture.yaml", "scale": "smoke",
        "command": "kiteguard study scenarios/study_fixture.yaml --out DIR",
        "pipeline": pipeline, "versions": {"kiteguard": "0.1.0", "python": "3.11.7"},
        "machine": {"platform": "Linux", "cpus": 2, "memory_GiB": 23}}))
    (out / "stages.json").write_text(json.dumps({"stages": stages()}))
    return out
