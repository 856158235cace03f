"""Scenario files and interface checks: every problem names file, key, component, variable."""

from __future__ import annotations

from pathlib import Path

import pytest

from kiteguard.analysis.cli import main
from kiteguard.orchestrator.errors import ScenarioError
from kiteguard.orchestrator.interface import check_scenario, resolve
from kiteguard.orchestrator.scenario import (
    apply_overrides,
    builtin_scenarios,
    load_scenario,
    scenario_reference,
    schema,
)

BASE = """
stop_time: 1.0
step_size: 0.01
components:
  wind: {fmu: "builtin:wind", step_size: 0.1}
  aircraft: {fmu: "builtin:aircraft"}
  tether_winch: {fmu: "builtin:tether_winch"}
"""


def problems_of(path: Path, fmu_dir: Path, overrides: list[str] | None = None) -> list[str]:
    try:
        scenario = load_scenario(path, overrides)
    except ScenarioError as exc:
        return [str(p) for p in exc.problems]
    return [str(p) for p in check_scenario(scenario, resolve(scenario, fmu_dir)[1])[2]]


def test_schema_is_valid_json_schema() -> None:
    import jsonschema

    jsonschema.Draft202012Validator.check_schema(schema())


def test_valid_scenario_has_no_problems(write_scenario, fmu_dir: Path) -> None:
    assert problems_of(write_scenario(BASE), fmu_dir) == []


def test_mistyped_top_level_key_suggests_the_right_one(write_scenario, fmu_dir) -> None:
    path = write_scenario(BASE + "stop_tme: 3\n")
    [problem] = problems_of(path, fmu_dir)
    assert str(path) in problem and "'stop_tme'" in problem
    assert "did you mean 'stop_time'" in problem


def test_mistyped_component_key_names_the_component(write_scenario, fmu_dir) -> None:
    path = write_scenario(BASE.replace('{fmu: "builtin:aircraft"}',
                                       '{fmu: "builtin:aircraft", paramters: {}}'))
    [problem] = problems_of(path, fmu_dir)
    assert "components.aircraft.paramters" in problem and "component 'aircraft'" in problem
    assert "did you mean 'parameters'" in problem


def test_wrong_type_is_reported_with_its_key(write_scenario, fmu_dir) -> None:
    [problem] = problems_of(write_scenario(BASE.replace("stop_time: 1.0", "stop_time: soon")),
                            fmu_dir)
    assert "key 'stop_time'" in problem and "not of type 'number'" in problem


def test_component_step_must_be_a_multiple_of_the_base_step(write_scenario, fmu_dir) -> None:
    [problem] = problems_of(write_scenario(BASE.replace("step_size: 0.1", "step_size: 0.015")),
                            fmu_dir)
    assert "components.wind.step_size" in problem and "multiple" in problem


def test_missing_fmu_file(write_scenario, fmu_dir) -> None:
    path = write_scenario(BASE.replace('"builtin:aircraft"', "no_such.fmu"))
    [problem] = problems_of(path, fmu_dir)
    assert "FMU not found" in problem and "component 'aircraft'" in problem


def test_fmu_that_does_not_fit_its_role(write_scenario, fmu_dir) -> None:
    """The wind FMU put in the aircraft role: every missing variable is named."""
    wind_fmu = fmu_dir / "kiteguard_wind.fmu"
    path = write_scenario(BASE.replace('"builtin:aircraft"', f'"{wind_fmu}"'))
    problems = problems_of(path, fmu_dir)
    assert any("variable 'delta_e_cmd'" in p and "component 'aircraft'" in p for p in problems)
    assert any("variable 'position_O_x'" in p and "causality is 'input'" in p for p in problems)


def test_unknown_parameter_lists_the_known_ones(write_scenario, fmu_dir) -> None:
    path = write_scenario(BASE.replace('{fmu: "builtin:tether_winch"}',
                                       '{fmu: "builtin:tether_winch", parameters: {lenght0: 5}}'))
    [problem] = problems_of(path, fmu_dir)
    assert "variable 'lenght0'" in problem and "length0" in problem


def test_parameter_of_the_wrong_type(write_scenario, fmu_dir) -> None:
    path = write_scenario(BASE.replace('{fmu: "builtin:wind", step_size: 0.1}',
                                       '{fmu: "builtin:wind", parameters: {intensity: 1.5}}'))
    [problem] = problems_of(path, fmu_dir)
    assert "intensity" in problem and "Integer" in problem


def test_bad_connection_and_logged_signal(write_scenario, fmu_dir) -> None:
    text = BASE + "connections:\n  aircraft.wind_O_x: wind.nothing\nlogging:\n" \
                  "  signals: [aircraft.altitude]\n"
    problems = problems_of(write_scenario(text), fmu_dir)
    assert any("connections.aircraft.wind_O_x" in p and "wind.nothing" in p for p in problems)
    assert any("logging.signals" in p and "aircraft.altitude" in p for p in problems)


def test_overrides_apply_nested_keys_and_connections() -> None:
    data = {"components": {"wind": {"fmu": "builtin:wind"}}}
    out = apply_overrides(data, ["components.wind.parameters.intensity=3", "stop_time=2.5",
                                 "connections.aircraft.wind_O_x=0.0"])
    assert out["components"]["wind"]["parameters"]["intensity"] == 3
    assert out["stop_time"] == 2.5 and out["connections"] == {"aircraft.wind_O_x": 0.0}
    assert "parameters" not in data["components"]["wind"]


def test_check_command_prints_every_problem(write_scenario, fmu_dir, capsys) -> None:
    path = write_scenario(BASE + "stop_tme: 3\nlogging: {intervall: 1}\n")
    assert main(["check", str(path), "--fmu-dir", str(fmu_dir)]) == 2
    err = capsys.readouterr().err
    assert err.count("error:") == 2 and "stop_tme" in err and "logging.intervall" in err


def test_check_command_accepts_the_default_scenario(fmu_dir, capsys) -> None:
    assert main(["check", "default", "--fmu-dir", str(fmu_dir)]) == 0
    assert "ok" in capsys.readouterr().out


@pytest.mark.parametrize("text", ["- a list\n", "key: [unclosed\n"])
def test_not_a_mapping_or_not_yaml(write_scenario, fmu_dir, text: str) -> None:
    [problem] = problems_of(write_scenario(text), fmu_dir)
    assert "scenario.yaml" in problem


def test_a_study_records_a_builtin_scenario_by_name(tmp_path: Path) -> None:
    """By name or by its file, a built-in scenario is recorded by name (the same on every
    machine) and read back; any other file by its absolute path, a copy of a built-in too."""
    paper = builtin_scenarios()["paper"]
    assert scenario_reference("paper") == scenario_reference(paper) == "paper"
    assert load_scenario(scenario_reference(paper)).stop_time == load_scenario(paper).stop_time
    copy = tmp_path / "paper.yaml"
    copy.write_text(paper.read_text())
    assert scenario_reference(copy) == str(copy.resolve())
