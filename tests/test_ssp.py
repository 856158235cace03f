"""SSP 1.0 export: the package read back matches the scenario, wiring and FMUs."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

import fmpy
import pytest

from kiteguard.analysis.cli import main
from kiteguard.fmus.common.roles import load_role
from kiteguard.fmus.common.units import BASE_UNITS
from kiteguard.orchestrator.interface import derive_wiring, resolve
from kiteguard.orchestrator.master import System
from kiteguard.orchestrator.scenario import (
    NOISE_CHANNELS,
    Scenario,
    builtin_scenarios,
    load_scenario,
)
from kiteguard.orchestrator.ssp import SSD_FILE, export_ssp

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "kg": "https://kiteguard.invalid/ssp"}
SCHEMA_DIR = Path(fmpy.__file__).resolve().parent / "ssp" / "schema"

# Unit transforms on both an input (wind) and an output (aircraft), constant
# inputs (Real through a transform, Boolean) and a re-routed noise channel.
MAPPED = """\
name: mapped
stop_time: 5.0
step_size: 0.01
noise: {seed: 3}
components:
  wind:
    fmu: builtin:wind
    step_size: 0.05
    mapping:
      position_O_z: {name: position_O_z, scale: -1.0, offset: 5.0}
      airspeed: {name: airspeed, scale: 3.6}
  aircraft:
    fmu: builtin:aircraft
    parameters: {position0_O_x: 100.0, position0_O_z: -150.0, substeps: 2}
    mapping:
      position_O_x: {name: position_O_x, scale: 2.0, offset: 1.0}
  tether_winch: {fmu: builtin:tether_winch, parameters: {length0: 180.27756377319946}}
  controller: {fmu: builtin:controller, parameters: {kp: 0.2}}
  monitor: {fmu: builtin:monitor}
connections:
  wind.airspeed: 20.0
  wind.eta_w: noise.eta_u
  controller.upset_flag: false
"""


@dataclass
class Exported:
    scenario: Scenario
    path: Path
    files: dict[str, bytes]
    root: ET.Element

    def component(self, role: str) -> ET.Element:
        found = self.root.findall(f"ssd:System/ssd:Elements/ssd:Component[@name='{role}']", NS)
        assert len(found) == 1, role
        return found[0]

    def connectors(self, role: str) -> dict[str, ET.Element]:
        return {c.get("name"): c
                for c in self.component(role).findall("ssd:Connectors/ssd:Connector", NS)}

    def parameter_values(self, role: str) -> dict[str, tuple[str, str]]:
        """FMU variable -> (SSV type, value) of the component's inline parameter sets."""
        path = ("ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/"
                "ssv:ParameterSet/ssv:Parameters/ssv:Parameter")
        values = {}
        for p in self.component(role).findall(path, NS):
            (typed,) = list(p)
            values[p.get("name")] = (typed.tag.split("}")[1], typed.get("value"))
        return values


@pytest.fixture(scope="module", params=["default", "mapped"])
def exported(request: pytest.FixtureRequest, fmu_dir: Path,
             tmp_path_factory: pytest.TempPathFactory) -> Exported:
    folder = tmp_path_factory.mktemp(f"ssp_{request.param}")
    if request.param == "default":
        scenario = load_scenario("default")
    else:
        (folder / "mapped.yaml").write_text(MAPPED)
        scenario = load_scenario(folder / "mapped.yaml")
    path = export_ssp(scenario, folder / f"{request.param}.ssp", fmu_dir)
    with zipfile.ZipFile(path) as zf:
        files = {name: zf.read(name) for name in zf.namelist()}
    return Exported(scenario, path, files, ET.fromstring(files[SSD_FILE]))


def _wires(scenario: Scenario) -> set[tuple[str, str, str, str]]:
    """(start element or '', start connector, end element, end connector) of every wire."""
    wiring, problems = derive_wiring(scenario)
    assert problems == []
    comps = scenario.components
    wires = set()
    for (role, var), src in wiring.sources.items():
        if isinstance(src, tuple):
            start = ("", src[1]) if src[0] == "noise" else (
                src[0], comps[src[0]].fmu_name(src[1]).name)
            wires.add((*start, role, comps[role].fmu_name(var).name))
    return wires


def test_ssd_validates_against_the_ssp_1_0_schema(exported: Exported) -> None:
    etree = pytest.importorskip("lxml.etree")
    if not (SCHEMA_DIR / "SystemStructureDescription.xsd").is_file():
        pytest.skip("SSP 1.0 XSD not installed")
    # Importing the SSV schema too makes the lax ParameterValues content validated.
    wrapper = "".join(
        f'<xs:import namespace="{NS[p]}" schemaLocation="{(SCHEMA_DIR / f).as_uri()}"/>'
        for p, f in (("ssd", "SystemStructureDescription.xsd"),
                     ("ssv", "SystemStructureParameterValues.xsd")))
    schema = etree.XMLSchema(etree.fromstring(
        f'<xs:schema xmlns:xs="http://www.w3.org/2001/XMLSchema">{wrapper}</xs:schema>'))
    doc = etree.fromstring(exported.files[SSD_FILE])
    assert schema.validate(doc), schema.error_log
    assert doc.get("version") == "1.0"
    assert doc.nsmap["ssd"] == NS["ssd"] and doc.nsmap["ssc"] == NS["ssc"]
    assert len(doc.findall("ssd:System/ssd:Elements/ssd:Component/ssd:ParameterBindings", NS))
    from fmpy.ssp.ssd import read_ssd  # an independent reader (validates as well)

    ssd = read_ssd(str(exported.path))
    assert {e.name for e in ssd.system.elements} == set(exported.scenario.components)


def test_one_component_per_role_with_its_fmu(exported: Exported, fmu_dir: Path) -> None:
    sc = exported.scenario
    components = exported.root.findall("ssd:System/ssd:Elements/ssd:Component", NS)
    assert sorted(c.get("name") for c in components) == sorted(sc.components)
    for role in sc.components:
        comp = exported.component(role)
        fmu = resolve(sc, fmu_dir, "fmu")[1][role]
        assert comp.get("type") == "application/x-fmu-sharedlibrary"
        assert comp.get("source") == f"resources/{fmu.name}"
        assert exported.files[comp.get("source")] == fmu.read_bytes()
    assert sorted(exported.files) == sorted(
        [SSD_FILE] + [f"resources/{resolve(sc, fmu_dir, 'fmu')[1][r].name}" for r in sc.components])


def test_connectors_follow_the_role_contract(exported: Exported) -> None:
    sc = exported.scenario
    for role, comp in sc.components.items():
        connectors = exported.connectors(role)
        for spec in load_role(role)["variables"]:
            c = connectors[comp.fmu_name(spec["name"]).name]
            (typed,) = c.findall("ssc:*", NS)
            assert c.get("kind") == spec["causality"]
            assert typed.tag == f"{{{NS['ssc']}}}{spec['type']}"
            assert typed.get("unit") == spec.get("unit")
        for name in comp.parameters:
            assert connectors[name].get("kind") == "parameter"
    system = {c.get("name"): c for c in
              exported.root.findall("ssd:System/ssd:Connectors/ssd:Connector", NS)}
    assert list(system) == list(NOISE_CHANNELS)
    for c in system.values():
        assert c.get("kind") == "input"
        assert c.find("ssc:Real", NS).get("unit") == "1"


def test_connections_are_exactly_the_wiring(exported: Exported) -> None:
    found = [(c.get("startElement", ""), c.get("startConnector"), c.get("endElement"),
              c.get("endConnector"))
             for c in exported.root.findall("ssd:System/ssd:Connections/ssd:Connection", NS)]
    assert len(found) == len(set(found))
    assert set(found) == _wires(exported.scenario)


def test_units_are_defined_with_si_base_units(exported: Exported) -> None:
    used = {e.get("unit") for e in exported.root.iter(f"{{{NS['ssc']}}}Real")} - {None}
    units = exported.root.findall("ssd:Units/ssc:Unit", NS)
    assert {u.get("name") for u in units} == used
    for u in units:
        exponents = {k: int(v) for k, v in u.find("ssc:BaseUnit", NS).attrib.items()}
        assert exponents == BASE_UNITS[u.get("name")]


def test_parameter_values_are_the_scenarios(exported: Exported) -> None:
    sc = exported.scenario
    wiring, _ = derive_wiring(sc)
    for role, comp in sc.components.items():
        values = exported.parameter_values(role)
        expected = dict(comp.parameters)
        for var, src in wiring.of(role).items():
            if not isinstance(src, tuple):
                vmap = comp.fmu_name(var)
                expected[vmap.name] = (src if isinstance(src, bool)
                                       else vmap.scale * src + vmap.offset)
        assert set(values) == set(expected), role
        for name, value in expected.items():
            type_, text = values[name]
            if isinstance(value, bool):
                assert (type_, text) == ("Boolean", str(value).lower())
            else:
                assert type_ in ("Real", "Integer") and float(text) == value


def test_experiment_stepping_and_noise(exported: Exported) -> None:
    sc = exported.scenario
    experiment = exported.root.find("ssd:DefaultExperiment", NS)
    assert float(experiment.get("startTime")) == 0.0
    assert float(experiment.get("stopTime")) == sc.stop_time
    stepping = experiment.find(
        "ssd:Annotations/ssc:Annotation[@type='org.kiteguard.stepping']/kg:Stepping", NS)
    assert float(stepping.get("baseStepSize")) == sc.step_size
    assert stepping.get("order").split() == sc.order
    steps = {c.get("name"): float(c.get("stepSize")) for c in stepping.findall("kg:Component", NS)}
    assert steps == {role: comp.step_size for role, comp in sc.components.items()}
    noise = exported.root.find(
        "ssd:System/ssd:Annotations/ssc:Annotation[@type='org.kiteguard.noise']/kg:Noise", NS)
    assert noise.get("channels").split() == list(NOISE_CHANNELS)
    assert int(noise.get("seed")) == sc.seed


def test_unit_transforms_become_linear_transformations(exported: Exported) -> None:
    expected = {}  # end (element, connector) -> (start element, factor, offset)
    if exported.scenario.name == "mapped":
        expected[("wind", "position_O_z")] = ("aircraft", -1.0, 5.0)  # input: fmu = -si + 5
        for role, var in (("wind", "position_O_x"), ("controller", "position_O_x"),
                          ("tether_winch", "kite_position_O_x")):
            expected[(role, var)] = ("aircraft", 0.5, -0.5)  # output: si = (fmu - 1) / 2
    found = {}
    for c in exported.root.findall("ssd:System/ssd:Connections/ssd:Connection", NS):
        t = c.find("ssc:LinearTransformation", NS)
        if t is not None:
            assert c.get("suppressUnitConversion") == "true"
            found[(c.get("endElement"), c.get("endConnector"))] = (
                c.get("startElement"), float(t.get("factor")), float(t.get("offset")))
    assert found == expected


def test_mapped_constant_is_in_fmu_units(fmu_dir: Path, write_scenario, tmp_path: Path) -> None:
    scenario = load_scenario(write_scenario(MAPPED))
    out = export_ssp(scenario, tmp_path / "sub" / "mapped.ssp", fmu_dir)
    with zipfile.ZipFile(out) as zf:
        root = ET.fromstring(zf.read(SSD_FILE))
    exported = Exported(scenario, out, {}, root)
    assert exported.parameter_values("wind")["airspeed"] == ("Real", "72.0")
    assert exported.parameter_values("controller")["upset_flag"] == ("Boolean", "false")
    assert exported.parameter_values("aircraft")["substeps"] == ("Integer", "2")


def test_cli_export_ssp(fmu_dir: Path, tmp_path: Path, write_scenario, capsys) -> None:
    scenario = builtin_scenarios()["default"]
    out = tmp_path / "default.ssp"
    assert main(["export-ssp", str(scenario), str(out), "--fmu-dir", str(fmu_dir)]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    with zipfile.ZipFile(out) as zf:
        assert SSD_FILE in zf.namelist()
    broken = write_scenario(MAPPED.replace("{name: airspeed, scale: 3.6}", "no_such_variable"),
                            "broken.yaml")
    assert main(["export-ssp", str(broken), str(tmp_path / "broken.ssp"),
                 "--fmu-dir", str(fmu_dir)]) == 2
    assert not (tmp_path / "broken.ssp").exists()


LIBCOSIM_RUN = """
import json, sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy._internal import get_last_error_message
try:
    execution = CosimExecution.from_ssp_file(ssp_path=sys.argv[1], step_size=10_000_000)
except AssertionError:
    sys.exit("libcosim could not load the package: " + get_last_error_message())
assert len(execution.slave_infos()) == 3
observer = CosimObserver.create_last_value()
execution.add_observer(observer)
assert execution.step(), get_last_error_message()  # one 0.01 s step
first = {}
for name in sys.argv[2].split(","):
    instance, variable = name.split(".")
    index = execution.slave_index_from_instance_name(instance)
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    first[name] = observer.last_real_values(index, [refs[variable]])[0]
assert execution.simulate_until(target_time=2_000_000_000), get_last_error_message()
assert abs(execution.status().current_time - 2_000_000_000) < 1000
print(json.dumps(first))
# libcosim loaded the pythonfmu binaries itself, so the master's exit guard is not there to
# run pythonfmu's unload hook early (README, known issues): leave before the C runtime's exit.
import os
sys.stdout.flush()
os._exit(0)
"""


@pytest.mark.slow  # over 10 s (FMU builds or numba compiles in a new folder)
def test_libcosim_loads_and_runs_the_exported_plant(tmp_path: Path, fmu_dir: Path) -> None:
    """Another FMI master (libcosim, the Open Simulation Platform's) runs the package and
    starts from the scenario's state.

    libcosim loads no system-level connectors, hence ``noise_inputs=False``; it
    runs in a child process because pythonfmu FMUs instantiate once per process.
    """
    import subprocess
    import sys

    pytest.importorskip("libcosimpy")
    out = export_ssp(load_scenario("tethered_glider"), tmp_path / "glider.ssp", fmu_dir,
                     noise_inputs=False)
    folder = tmp_path / "unpacked"
    zipfile.ZipFile(out).extractall(folder)
    ssd = ET.parse(folder / SSD_FILE).getroot()
    assert ssd.find("ssd:System/ssd:Connectors", NS) is None
    names = [f"aircraft.{v}" for v in ("position_O_x", "position_O_y", "position_O_z",
                                        "quat_w", "quat_x", "quat_y", "quat_z", "delta_e")]
    names += ["wind.wind_O_x", "wind.wind_O_z", "tether_winch.tether_length"]
    done = subprocess.run([sys.executable, "-c", LIBCOSIM_RUN, str(folder), ",".join(names)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    # after the first step: the package's parameters and bindings reached the FMUs (the later
    # motion differs: libcosim's tether carries no ground force after that step, ours 78 N)
    theirs = json.loads(done.stdout.splitlines()[-1])
    ours = System(load_scenario("tethered_glider", ["stop_time=0.01"]), fmu_dir,
                  execution="in_process").run()
    for name in names:
        assert theirs[name] == pytest.approx(ours.signal(name)[-1], abs=1e-3), name
