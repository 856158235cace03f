"""Third-party FMUs: a C FMU with other names and units fills a role through ``mapping``,
and a built-in FMU gives the same outputs under fmpy as under our master."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from cfmu import CFmu, Var, build_fmu, require_compiler
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from kiteguard.orchestrator.build import fmu_path
from kiteguard.orchestrator.errors import ScenarioError
from kiteguard.orchestrator.interface import check_scenario, resolve
from kiteguard.orchestrator.master import System
from kiteguard.orchestrator.scenario import builtin_scenarios, load_scenario

DEFAULT = builtin_scenarios()["default"]

# The built-in threshold predictor (fmus/monitor/model.py) on forces in kN: F_t against
# (1 + q) F_set,traction on the figure of eight (flight modes 1, 2, 4), quiet elsewhere.
MONITOR_CODE = """
    fmi2Real threshold = (1.0 + margin_rel) * F_trac_kN;
    if (!(margin_rel > -1.0)) FAIL("margin_rel must be > -1, got %g", margin_rel);
    score = (mode == 1 || mode == 2 || mode == 4) ? F_kite_kN / fmax(threshold, 1e-12) - 1.0
                                                  : -1.0;
    is_upset = score > 0.0;
"""
# The first 20 s of a cycle (the transition to traction) stay below (1 + q) 1600 N; a low
# reference makes the flag both set and clear, so the comparison sees both values.
TRACTION_SET_POINT = 600.0  # N
MONITOR = CFmu(
    "third_party_monitor",
    (
        Var("vw_north", "input", unit="m/s", description="wind, north"),
        Var("vw_east", "input", unit="m/s", description="wind, east"),
        Var("vw_down", "input", unit="m/s", description="wind, down"),
        Var("wind_heading", "input", unit="rad", description="mean wind heading"),
        Var("acc_radial", "input", unit="m/s2", description="radial acceleration"),
        Var("F_kite_kN", "input", unit="kN", description="tether force at the aircraft"),
        Var("aoa", "input", unit="rad", description="angle of attack"),
        Var("e_path", "input", unit="m", description="path error"),
        Var("F_set_kN", "input", unit="kN", description="tether force set point"),
        Var("mode", "input", "Integer", start=0, description="flight mode"),
        Var("F_trac_kN", "parameter", unit="kN", start=TRACTION_SET_POINT / 1000.0,
            description="traction set point the threshold refers to"),
        Var("margin_rel", "parameter", unit="1", start=0.1, description="relative margin"),
        Var("is_upset", "output", "Boolean", start=False, description="upset predicted"),
        Var("score", "output", unit="1", start=0.0, description="predictor score"),
    ),
    do_step=MONITOR_CODE,
    initialize=MONITOR_CODE,
    description="threshold upset predictor with forces in kN (third-party stand-in)",
)
MARGIN = 0.2
KN = {"scale": 0.001}
MAPPING = {
    "wind_O_x": "vw_north", "wind_O_y": "vw_east", "wind_O_z": "vw_down",
    "wind_direction": "wind_heading", "a_z_tau": "acc_radial",
    "tether_force_kite": {"name": "F_kite_kN", **KN}, "alpha": "aoa",
    "path_error": "e_path", "tether_force_set": {"name": "F_set_kN", **KN}, "flight_mode": "mode",
    "upset_flag": "is_upset", "upset_score": "score",
}


@pytest.fixture(scope="module")
def monitor_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The third-party monitor FMU, compiled once for this module."""
    require_compiler()
    return build_fmu(MONITOR, tmp_path_factory.mktemp("cfmu"))


def _third_party_scenario(folder: Path, fmu: Path, mapping: dict) -> Path:
    """The default scenario with the C monitor (copied next to it) swapped in."""
    data = yaml.safe_load(DEFAULT.read_text())
    data["components"]["monitor"] = {"fmu": fmu.name, "parameters": {"margin_rel": MARGIN},
                                     "mapping": mapping}
    (folder / fmu.name).write_bytes(fmu.read_bytes())
    path = folder / "third_party.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_c_fmu_validates_and_rejects_bad_references(monitor_fmu: Path) -> None:
    assert validate_fmu(str(monitor_fmu)) == []
    md = read_model_description(str(monitor_fmu))
    assert {u.name for u in md.unitDefinitions} == {"1", "m", "m/s", "m/s2", "rad", "kN"}
    folder = extract(str(monitor_fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="probe")
    slave.instantiate(loggingOn=False)
    vr = {v.name: i for i, v in enumerate(MONITOR.variables)}
    try:
        assert slave.getReal([vr["score"], vr["margin_rel"]]) == [0.0, 0.1]
        for call in (lambda: slave.getReal([len(vr)]),  # out of bounds
                     lambda: slave.getReal([vr["is_upset"]]),  # not a Real
                     lambda: slave.setReal([vr["score"]], [1.0])):  # an output
            with pytest.raises(FMICallException) as err:
                call()
            assert err.value.status == 3  # fmi2Error
    finally:
        slave.freeInstance()


def test_third_party_monitor_matches_builtin(monitor_fmu: Path, fmu_dir: Path,
                                             tmp_path: Path) -> None:
    scenario = load_scenario(_third_party_scenario(tmp_path, monitor_fmu, MAPPING))
    assert check_scenario(scenario, resolve(scenario, fmu_dir)[1])[2] == []
    third = System(scenario, fmu_dir).run(seed=1)
    builtin = System(load_scenario(DEFAULT, [
        f"components.monitor.parameters.margin={MARGIN}",
        f"components.monitor.parameters.force_set_traction={TRACTION_SET_POINT}"]),
        fmu_dir).run(seed=1)
    assert builtin.summary["status"] == "ok", f"built-in monitor: {builtin.summary['error']}"
    assert third.summary["status"] == "ok", f"third-party monitor: {third.summary['error']}"
    assert third.columns == builtin.columns
    flag = builtin.signal("monitor.upset_flag")
    assert flag.any() and not flag.all(), "the comparison needs both flag values"
    np.testing.assert_array_equal(third.signal("monitor.upset_flag"), flag)
    np.testing.assert_allclose(third.signal("monitor.upset_score"),
                               builtin.signal("monitor.upset_score"), rtol=1e-12, atol=1e-12)
    others = [i for i, c in enumerate(builtin.columns) if c != "monitor.upset_score"]
    np.testing.assert_array_equal(third.data[:, others], builtin.data[:, others])


@pytest.mark.parametrize(("mapping", "variable", "words"), [
    ({**MAPPING, "tether_force_set": {"name": "F_setpoint_kN", **KN}}, "tether_force_set",
     "has no input 'F_setpoint_kN'"),
    ({k: v for k, v in MAPPING.items() if k != "a_z_tau"}, "a_z_tau", "has no input 'a_z_tau'"),
    ({**MAPPING, "tether_force_kite": "F_kite_kN"}, "tether_force_kite", "unit is 'kN'"),
    ({**MAPPING, "upset_score": "is_upset"}, "upset_score", "type is 'Boolean'"),
])
def test_bad_mapping_names_component_and_variable(monitor_fmu: Path, fmu_dir: Path,
                                                  tmp_path: Path, mapping: dict, variable: str,
                                                  words: str) -> None:
    scenario = load_scenario(_third_party_scenario(tmp_path, monitor_fmu, mapping))
    problems = check_scenario(scenario, resolve(scenario, fmu_dir)[1])[2]
    assert problems and all(p.component == "monitor" and p.variable.startswith(variable)
                            for p in problems), problems
    assert any(words in p.message for p in problems), problems
    with pytest.raises(ScenarioError, match=variable):
        System(scenario, fmu_dir)


# Run in a subprocess: a pythonfmu FMU can be instantiated only once per process.
FMPY_SCRIPT = """
import json
import sys
import numpy as np
from fmpy import simulate_fmu
fmu, table, start, stop, interval, out = sys.argv[1:]
result = simulate_fmu(fmu, stop_time=float(stop), output_interval=float(interval),
                      input=np.load(table), start_values=json.loads(start))
np.save(out, result)
# fmpy loaded the pythonfmu binary itself, without the master's exit guard against
# pythonfmu's unload-hook bug (README, known issues): leave before the C runtime's exit.
import os
os._exit(0)
"""
WIND_PARAMETERS = {"intensity": 3, "direction": 0.4, "speed_ref": 11.0}
WIND_INPUTS = {"position_O_x": 60.0, "position_O_y": -25.0, "position_O_z": -100.0,
               "airspeed": 25.0}
WIND_OUTPUTS = ("wind_O_x", "wind_O_y", "wind_O_z", "shear_speed_ref", "shear_height_ref",
                "shear_roughness", "wind_direction")


def _stepwise_input(theta: np.ndarray, interval: float) -> np.ndarray:
    """fmpy input table holding sample k on [k T, (k+1) T) (a time event at every k T).

    Times are computed as fmpy computes its communication points (``n * interval``),
    so every step starts exactly on an event and takes the value after it.
    """
    n = len(theta)
    times = np.repeat(np.arange(n + 1) * interval, 2)[1:-1]  # 0, T, T, 2T, 2T, ..., nT
    rows = np.repeat(np.arange(n), 2)
    names = ["eta_u", "eta_v", "eta_w", *WIND_INPUTS]
    table = np.zeros(len(times), dtype=[("time", np.float64)] + [(c, np.float64) for c in names])
    table["time"] = times
    for j, c in enumerate(("eta_u", "eta_v", "eta_w")):
        table[c] = theta[rows, j]
    for c, value in WIND_INPUTS.items():
        table[c] = value
    return table


def test_builtin_wind_alone_matches_fmpy(fmu_dir: Path, tmp_path: Path) -> None:
    stop, h = 10.0, 0.1
    theta = np.random.default_rng(7).standard_normal((round(stop / h), 3))
    np.save(tmp_path / "theta.npy", theta)
    connections = {f"wind.{k}": v for k, v in WIND_INPUTS.items()}
    scenario = tmp_path / "wind_alone.yaml"
    scenario.write_text(yaml.safe_dump({
        "name": "wind_alone", "stop_time": stop, "step_size": h, "noise": {"theta": "theta.npy"},
        "components": {"wind": {"fmu": "builtin:wind", "parameters": WIND_PARAMETERS}},
        "connections": connections, "logging": {"interval": h},
    }))
    ours = System(load_scenario(scenario), fmu_dir).run()
    assert ours.summary["status"] == "ok" and ours.summary["theta"].endswith("theta.npy")

    np.save(tmp_path / "table.npy", _stepwise_input(theta, h))
    done = subprocess.run(
        [sys.executable, "-c", FMPY_SCRIPT, str(fmu_path("wind", fmu_dir)),
         str(tmp_path / "table.npy"), json.dumps(WIND_PARAMETERS), str(stop), str(h),
         str(tmp_path / "fmpy.npy")], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    theirs = np.load(tmp_path / "fmpy.npy")
    assert len(theirs) == len(ours.time) == round(stop / h) + 1
    np.testing.assert_allclose(theirs["time"], ours.time, rtol=0, atol=1e-12)
    for name in WIND_OUTPUTS:
        np.testing.assert_allclose(theirs[name], ours.signal(f"wind.{name}"), rtol=0,
                                   atol=1e-12, err_msg=name)
    assert np.ptp(ours.signal("wind.wind_O_z")) > 0.1, "the turbulence must be exercised"
