"""Command-line paths no other test takes: build --force, export-ssp --no-noise-inputs,
ss on a Dask scheduler, mc's exit codes, and an AWE study that keeps CSVs, run with one and
two workers and resumed after a cut journal."""

from __future__ import annotations

import gzip
import json
import shutil
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from kiteguard.analysis.cli import main
from kiteguard.orchestrator.build import fmu_path
from kiteguard.orchestrator.registry import roles
from kiteguard.orchestrator.scenario import builtin_scenarios

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}


def test_build_force_rebuilds_what_a_plain_build_keeps(tmp_path: Path, capsys) -> None:
    assert main(["build", "--out", str(tmp_path)]) == 0
    stamps = {r: fmu_path(r, tmp_path).stat().st_mtime_ns for r in roles()}
    assert main(["build", "--out", str(tmp_path)]) == 0
    assert {r: fmu_path(r, tmp_path).stat().st_mtime_ns for r in roles()} == stamps
    assert main(["build", "--out", str(tmp_path), "--force"]) == 0
    for role in roles():
        assert fmu_path(role, tmp_path).stat().st_mtime_ns != stamps[role]
        assert zipfile.is_zipfile(fmu_path(role, tmp_path))
    assert str(fmu_path("wind", tmp_path)) in capsys.readouterr().out


def _system_connectors(package: Path) -> list[str]:
    with zipfile.ZipFile(package) as zf:
        ssd = ET.fromstring(zf.read("SystemStructure.ssd"))
    return [c.get("name") for c in ssd.findall("ssd:System/ssd:Connectors/ssd:Connector", NS)]


def test_export_ssp_without_noise_inputs(tmp_path: Path, fmu_dir: Path, capsys) -> None:
    scenario = str(builtin_scenarios()["default"])
    with_noise, without = tmp_path / "noise.ssp", tmp_path / "plain.ssp"
    assert main(["export-ssp", scenario, str(with_noise), "--fmu-dir", str(fmu_dir)]) == 0
    assert main(["export-ssp", scenario, str(without), "--no-noise-inputs",
                 "--fmu-dir", str(fmu_dir)]) == 0
    assert sorted(_system_connectors(with_noise)) == ["eta_u", "eta_v", "eta_w"]
    assert _system_connectors(without) == []
    capsys.readouterr()


def test_ss_on_a_dask_scheduler_equals_local_workers(tmp_path: Path, capsys) -> None:
    distributed = pytest.importorskip("distributed")
    problem = tmp_path / "p.yaml"
    problem.write_text("problem: linear\ndimension: 10\nbeta: 2.0\nn_per_level: 50\n")
    assert main(["ss", str(problem), "--out", str(tmp_path / "local"), "--workers", "1"]) == 0
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        assert main(["ss", str(problem), "--out", str(tmp_path / "dask"),
                     "--scheduler", cluster.scheduler_address]) == 0
    local, dask = (json.loads((tmp_path / d / "summary.json").read_text())
                   for d in ("local", "dask"))
    assert dask["p_f"] == local["p_f"] and dask["thresholds"] == local["thresholds"]
    capsys.readouterr()


def test_mc_exit_codes(tmp_path: Path, fmu_dir: Path, capsys) -> None:
    args = ["mc", "default", "--seeds", "2", "--set", "stop_time=1.0", "--workers", "1",
            "--fmu-dir", str(fmu_dir), "--out", str(tmp_path / "mc")]
    assert main(args) == 0
    assert main(args) == 2  # the folder holds a campaign: --resume needed
    assert main(args + ["--resume"]) == 0
    assert main(["mc", "no-such-scenario", "--seeds", "1", "--out", str(tmp_path / "x")]) == 2
    capsys.readouterr()


def _records(study: Path) -> list[dict]:
    lines = (study / "records.jsonl").read_text().splitlines()
    return sorted((json.loads(line) for line in lines), key=lambda r: r["id"])


def _kept(study: Path, record: dict) -> bytes:
    with gzip.open(study / record["csv"]) as f:
        return f.read()


@pytest.mark.slow
def test_an_awe_study_keeping_csvs_is_worker_count_independent_and_resumes(
        tmp_path: Path, fmu_dir: Path, capsys) -> None:
    def study(name: str, workers: int, *extra: str) -> Path:
        out = tmp_path / name
        assert main(["ss", "default", "--out", str(out), "--workers", str(workers),
                     "--n-per-level", "10", "--max-levels", "2", "--threshold", "1e9",
                     "--set", "stop_time=3.0", "--keep-csv", "all", "--fmu-dir", str(fmu_dir),
                     *extra]) == 0
        return out

    one, two = study("one", 1), study("two", 2)
    settings = json.loads((one / "settings.json").read_text())
    assert settings["problem"]["file"] == "default"  # a built-in scenario, by its name
    reference = _records(one)
    assert len(reference) == 19  # 10 at level 0, one chain of 9
    assert [(r["id"], r["g"], r["status"]) for r in _records(two)] == \
        [(r["id"], r["g"], r["status"]) for r in reference]
    assert all(_kept(two, r) == _kept(one, r) for r in reference)

    # a kill after 12 records: the journal holds 12 lines, the later runs' CSVs are gone
    cut = tmp_path / "cut"
    shutil.copytree(two, cut)
    lines = (cut / "records.jsonl").read_text().splitlines(keepends=True)
    (cut / "records.jsonl").write_text("".join(lines[:12]))
    for line in lines[12:]:
        (cut / json.loads(line)["csv"]).unlink()
    (cut / "summary.json").unlink()
    # made before built-ins were recorded by name: the absolute path of the same file, kept
    settings["problem"]["file"] = str(builtin_scenarios()["default"].resolve())
    (cut / "settings.json").write_text(json.dumps(settings))
    study("cut", 2, "--resume")
    assert json.loads((cut / "settings.json").read_text()) == settings
    assert [(r["id"], r["g"]) for r in _records(cut)] == [(r["id"], r["g"]) for r in reference]
    assert all(_kept(cut, r) == _kept(one, r) for r in reference)
    summary = json.loads((cut / "summary.json").read_text())
    assert summary["n_reused_on_resume"] == 12
    assert summary["p_f"] == json.loads((one / "summary.json").read_text())["p_f"]
    capsys.readouterr()
