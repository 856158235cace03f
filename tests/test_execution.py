"""How built-ins run: as FMUs through FMI or as plain models in process, the same run either way.

In process, each built-in's compiled step (a C function the kernel calls) runs the same
arithmetic as its Python ``step``: the same CSV, the same failure messages.

Also the scenario's manipulators: an override holds an input for a time window.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_third_party import MAPPING, MONITOR, _third_party_scenario

from kiteguard.analysis.awe import awe_observers
from kiteguard.analysis.cli import main
from kiteguard.fmus.common import compiled
from kiteguard.orchestrator import _stepper
from kiteguard.orchestrator.errors import ScenarioError
from kiteguard.orchestrator.master import System, run_scenario
from kiteguard.orchestrator.scenario import load_scenario


@pytest.mark.parametrize("name", ["default", "nominal"])
def test_fmu_and_in_process_give_byte_identical_csv(name: str, tmp_path: Path,
                                                    fmu_dir: Path) -> None:
    fmu = run_scenario(name, tmp_path / "fmu", fmu_dir=fmu_dir, execution="fmu",
                       observers=awe_observers())
    in_process = run_scenario(name, tmp_path / "in", fmu_dir=fmu_dir, execution="in_process",
                              observers=awe_observers())
    assert fmu.summary["status"] == in_process.summary["status"] == "ok"
    assert (tmp_path / "fmu" / f"{name}.csv").read_bytes() == \
        (tmp_path / "in" / f"{name}.csv").read_bytes()
    if name == "nominal":  # the whole pumping cycle, not just its start
        assert fmu.summary["cycles_completed"] == 1


def test_third_party_fmu_beside_in_process_builtins(tmp_path: Path, fmu_dir: Path) -> None:
    from cfmu import build_fmu, require_compiler

    require_compiler()
    path = _third_party_scenario(tmp_path, build_fmu(MONITOR, tmp_path / "c"), MAPPING)
    fmu = System(load_scenario(path), fmu_dir, execution="fmu").run(seed=1)
    mixed = System(load_scenario(path), fmu_dir, execution="in_process")
    assert [type(s).__name__ for s in mixed.slaves] == [
        "InProcessSlave", "InProcessSlave", "InProcessSlave", "FmuSlave", "InProcessSlave"]
    result = mixed.run(seed=1)
    assert result.summary["status"] == "ok"
    assert result.signal("monitor.upset_flag").any()  # the C monitor's flag reached the bus
    assert np.array_equal(fmu.data, result.data)


def test_in_process_reports_a_crash_like_the_fmu(fmu_dir: Path) -> None:
    crash = ["stop_time=5", "components.aircraft.parameters.position0_O_z=-1.0",
             "components.aircraft.parameters.velocity0_O_z=10.0"]
    for execution in ("fmu", "in_process"):
        summary = System(load_scenario("default", crash), fmu_dir, execution,
                         awe_observers()).run().summary
        assert summary["status"] == "error" and summary["crashed"] is True, summary["error"]
        assert "component 'aircraft'" in summary["error"]
        assert "below the ground" in summary["error"]


THRESHOLD_MONITOR = ["components.monitor.fmu=builtin:monitor",
                     "components.monitor.parameters.margin=0.02"]


@pytest.mark.parametrize("shadow", [False, True])
def test_compiled_steps_fly_the_python_steps_bit_for_bit(shadow: bool, fmu_dir: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """Plant, controller and a threshold monitor that alarms (F_set + 2 %): the same rows."""
    overrides = [*THRESHOLD_MONITOR, f"components.monitor.parameters.shadow={str(shadow).lower()}",
                 "stop_time=120"]
    runs = {}
    for switch in ("1", "0"):
        monkeypatch.setenv(compiled.SWITCH, switch)
        system = System(load_scenario("paper", overrides), fmu_dir, "in_process")
        runs[switch] = system.run(seed=3)
        if switch == "1":  # after the run's initialisation: every model compiled
            assert all(s._compiled.function is not None for s in system.slaves)  # noqa: SLF001
        else:
            assert all(s._compiled.function is None for s in system.slaves)  # noqa: SLF001
    assert runs["1"].summary["status"] == runs["0"].summary["status"] == "ok"
    assert runs["1"].signal("monitor.upset_score").max() > 0.0  # it alarmed
    assert bool(runs["1"].signal("monitor.upset_flag").any()) is (not shadow)
    assert np.array_equal(runs["1"].data, runs["0"].data)


def test_a_compiled_step_fails_in_the_words_of_the_python_step(
        fmu_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    crash = ["stop_time=5", "components.aircraft.parameters.position0_O_z=-1.0",
             "components.aircraft.parameters.velocity0_O_z=10.0"]
    errors = {}
    for switch in ("1", "0"):
        monkeypatch.setenv(compiled.SWITCH, switch)
        errors[switch] = System(load_scenario("default", crash), fmu_dir,
                                "in_process").run().summary["error"]
    assert "crashed: altitude" in errors["1"]
    assert errors["1"] == errors["0"]


def test_a_compiled_step_that_raised_says_how_to_see_the_exception(fmu_dir: Path) -> None:
    system = System(load_scenario("default"), fmu_dir, "in_process")
    message = system.slaves[1].step_failure(compiled.EXCEPTION, 1.5)
    assert message.startswith(f"step raised {system.slaves[1].role} at t = 1.5 s: its compiled")
    assert f"{compiled.SWITCH}=0" in message


OVERRIDE = ["stop_time=30", "manipulators=[{override: controller.upset_flag, value: true, "
            "start: 20.0, stop: 20.5}]"]


@pytest.mark.parametrize("execution", ["fmu", "in_process"])
def test_override_holds_an_input_in_its_window(execution: str, fmu_dir: Path) -> None:
    scenario = load_scenario("nominal", OVERRIDE)
    forced = System(scenario, fmu_dir, execution).run(seed=1)
    free = System(load_scenario("nominal", ["stop_time=30"]), fmu_dir, execution).run(seed=1)
    t = forced.time
    before = t <= 20.0 + 1e-9
    assert np.array_equal(forced.data[before], free.data[before])  # nothing changes before
    force_set = forced.signal("controller.tether_force_set")
    window = (t > 20.0) & (t <= 20.6)
    assert force_set[window].min() < 0.5 * free.signal("controller.tether_force_set")[window].min()


def test_override_of_a_missing_input_is_refused(fmu_dir: Path) -> None:
    bad = ["manipulators=[{override: controller.no_such_input, value: 1.0}]"]
    with pytest.raises(ScenarioError, match="manipulators.0.*not an input"):
        System(load_scenario("nominal", bad), fmu_dir)
    assert main(["check", "nominal", "--set", bad[0].replace("=", "=", 1)]) == 2


def test_run_cli_chooses_the_execution(tmp_path: Path, fmu_dir: Path) -> None:
    args = ["run", "default", "--set", "stop_time=1", "--fmu-dir", str(fmu_dir)]
    assert main(args + ["--out", str(tmp_path / "a"), "--execution", "in_process"]) == 0
    assert main(args + ["--out", str(tmp_path / "b")]) == 0
    assert (tmp_path / "a" / "default.csv").read_bytes() == \
        (tmp_path / "b" / "default.csv").read_bytes()


def test_the_kernel_and_the_models_agree_on_the_python_status() -> None:
    assert _stepper.COMPILED_PYTHON == compiled.PYTHON
