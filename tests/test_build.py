"""FMU build: valid FMI 2.0 CS FMUs with units, caching, shared-interpreter guard."""

from __future__ import annotations

import json
import shutil
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from kiteguard.fmus.common.roles import load_role
from kiteguard.orchestrator.build import SOURCE_DIR, build, fmu_path, source_hash
from kiteguard.orchestrator.master import System
from kiteguard.orchestrator.registry import roles
from kiteguard.orchestrator.scenario import load_scenario


@pytest.mark.parametrize("role", roles())
def test_fmu_validates_without_problems(fmu_dir: Path, role: str) -> None:
    assert validate_fmu(str(fmu_path(role, fmu_dir))) == []


@pytest.mark.parametrize("role", roles())
def test_fmu_declares_role_variables_with_units(fmu_dir: Path, role: str) -> None:
    md = read_model_description(str(fmu_path(role, fmu_dir)))
    assert md.fmiVersion == "2.0" and md.coSimulation is not None
    units = {u.name for u in md.unitDefinitions}
    variables = {v.name: v for v in md.modelVariables}
    for spec in load_role(role)["variables"]:
        v = variables[spec["name"]]
        assert (v.causality, v.type) == (spec["causality"], spec["type"])
        if v.type == "Real":
            assert v.unit == spec["unit"] and v.unit in units
        if v.causality == "output":
            assert v.initial == "approx" and v.start is not None
    for v in md.modelVariables:
        if v.type == "Real":
            assert v.unit in units, f"{role}.{v.name} has no declared unit"


def test_build_is_skipped_while_sources_are_unchanged(fmu_dir: Path) -> None:
    before = {r: fmu_path(r, fmu_dir).stat().st_mtime_ns for r in roles()}
    build(fmu_dir)
    assert {r: fmu_path(r, fmu_dir).stat().st_mtime_ns for r in roles()} == before


def test_build_reruns_when_the_stamp_differs(tmp_path: Path) -> None:
    paths = build(tmp_path)
    stamp = tmp_path / "build-stamp.json"
    stamp.write_text(json.dumps({"source_hash": "0" * 12}))
    for p in paths.values():
        p.write_bytes(b"stale")
    build(tmp_path)
    assert json.loads(stamp.read_text())["source_hash"] == source_hash()
    assert all(zipfile.is_zipfile(p) for p in paths.values())


def test_source_hash_changes_with_the_sources(tmp_path: Path) -> None:
    copy = tmp_path / "fmus"
    shutil.copytree(SOURCE_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert source_hash(copy) == source_hash()
    (copy / "wind" / "model.py").write_text((copy / "wind" / "model.py").read_text() + "\n# x\n")
    assert source_hash(copy) != source_hash()


def test_fmus_bundle_the_hashed_package_only(fmu_dir: Path) -> None:
    digest = source_hash()
    for role in roles():
        names = zipfile.ZipFile(fmu_path(role, fmu_dir)).namelist()
        top = {n.split("/")[1] for n in names if n.startswith("resources/") and n.count("/") > 1}
        assert top == {f"kiteguard_fmus_{digest}", "pythonfmu"}
        assert f"resources/kiteguard_{role}_{digest}.py" in names


@pytest.mark.slow
def test_running_fmus_use_their_bundled_code_not_the_installed_package(fmu_dir: Path) -> None:
    """All pythonfmu FMUs share one interpreter: the hashed name keeps their modules apart."""
    System(load_scenario("default", ["stop_time=0.1"]), fmu_dir).run()
    bundled = sys.modules[f"kiteguard_fmus_{source_hash()}.wind.model"]
    installed = sys.modules["kiteguard.fmus.wind.model"] if "kiteguard.fmus.wind.model" in \
        sys.modules else None
    assert Path(bundled.__file__).parent.parent.parent.name == "resources"
    assert installed is None or installed is not bundled


@pytest.mark.slow  # over 10 s (FMU builds or numba compiles in a new folder)
def test_slave_module_namespace_survives_pythonfmu_instantiation(fmu_dir: Path) -> None:
    """pythonfmu 0.7.0 drops a borrowed reference to the entry module's __dict__ on
    instantiation; the entry script's guard must leave one reference more than plain
    Python would (module + getrefcount's argument), never one less."""
    import gc

    System(load_scenario("default", ["stop_time=0.1"]), fmu_dir).run()
    gc.collect()
    for role in roles():
        module = sys.modules[f"kiteguard_{role}_{source_hash()}"]
        assert sys.getrefcount(module.__dict__) >= 3
