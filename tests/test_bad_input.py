"""Bad input never reaches a traceback: generated malformed scenarios, theta files, FMUs.

A hypothesis strategy mutates the built-in ``default`` scenario (or its text) in
one place it knows to be wrong; ``kiteguard check`` must then exit 2 with one
``error:`` line per problem, naming the file and the bad key, and raise nothing.
A smaller set goes through ``kiteguard run`` in a child process: no signal, no
hang, exit 2.
"""

from __future__ import annotations

import contextlib
import copy
import io
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kiteguard.analysis.cli import main
from kiteguard.orchestrator.scenario import builtin_scenarios

BASE = yaml.safe_load(builtin_scenarios()["default"].read_text())
NAN, INF = float("nan"), float("inf")
BAD_POSITIVE = [NAN, INF, -INF, 0.0, -1.0, 1e308, 1e-300, "soon", True, [1.0], {"a": 1}, None]
NOT_INTEGER = [2.0, 1.5, "1", True, None, NAN, -1]
WORDS = st.text("abcdefghijklmnopqrstuvwxyz_", min_size=3, max_size=12)

# (key path, wrong values): every value is wrong at that key for the default scenario.
VALUES: list[tuple[tuple[str, ...], list]] = [
    (("stop_time",), BAD_POSITIVE + [0.005, 20.003, 1e9]),
    (("step_size",), BAD_POSITIVE + [0.3, 100.0]),
    (("noise", "seed"), NOT_INTEGER),
    (("components", "wind", "step_size"), BAD_POSITIVE + [0.015]),
    (("logging", "interval"), BAD_POSITIVE + [0.015]),
    (("components", "wind", "parameters", "intensity"), [1.5, "2", 2**40, -2**40, NAN, [2], 7,
                                                          -1]),
    (("components", "wind", "parameters", "speed_ref"), [-1.0, 1e6, NAN]),
    (("components", "tether_winch", "parameters", "length0"), [NAN, INF, "far", [1.0], None,
                                                               -3.0, 0.0, 1e7]),
    (("components", "tether_winch", "parameters", "segments"), [0, 1, 10**6, 2.5]),
    (("components", "controller", "parameters", "initial_mode"), [99, -1, 5, 1.0]),
    (("components", "controller", "parameters", "omega_0r"), [0.0, -0.05, 1e3]),
    (("components", "monitor", "parameters", "model_path"), ["/no/such/model.json",
                                                             "relative.json", 3]),
    (("components", "aircraft", "parameters", "position0_O_z"), [NAN, -INF, "high", {}]),
    (("components", "monitor", "parameters", "margin"), [NAN, INF, "x", []]),
    (("components", "aircraft", "fmu"), ["no_such.fmu", "builtin:wind", "", 3, None,
                                         "x" * 300 + ".fmu"]),
    (("name",), ["..", ".", "a b", "x" * 300, "", 3]),
    (("execution",), ["fast", 1, None]),
    (("order",), [["wind"], ["wind", "wind"], "wind", ["nope"]]),
    (("logging", "signals"), [["aircraft.altitude"], ["noise.eta_x"], [], "some", [3]]),
    (("logging", "output"), [3, ["a"], None]),
]
# (connection target, wrong source), and mappings that cannot be right.
CONNECTIONS = [("aircraft.wind_O_x", "wind.nothing"), ("aircraft.nothing", 1.0),
               ("aircraft.wind_O_x", True), ("controller.upset_flag", 0.5),
               ("controller.upset_flag", "wind.wind_O_x"), ("aircraft.wind_O_x", NAN),
               ("wind.position_O_z", "noise.eta_q"), ("aircraft.wind_O_x", [1])]
MAPPINGS = [{"no_such_variable": "x"}, {"margin": {"name": "m", "scale": 0}},
            {"upset_flag": {"name": "upset_flag", "scale": 2.0}},
            {"upset_score": {"name": "s", "scale": NAN}},
            {"upset_flag": "same", "upset_score": "same"}]
TEXTS = ["key: [unclosed\n", "- a list\n", "42\n", "stop_time: 1\nstop_time: 2\n",
         "a:\n" + "".join("  " * k + f"k{k}:\n" for k in range(1, 200)) + "  " * 200 + "v: 1\n"]


def _set(data: dict, path: tuple[str, ...], value: object) -> dict:
    data = copy.deepcopy(data)
    node = data
    for part in path[:-1]:
        node = node.setdefault(part, {})
    node[path[-1]] = value
    return data


@st.composite
def malformed(draw: st.DrawFn) -> tuple[dict | str | bytes, str]:
    """A wrong scenario (data, YAML text or raw bytes) and a key its error must name."""
    kind = draw(st.sampled_from(["value", "unknown", "key type", "connection", "mapping",
                                 "manipulator", "text", "bytes"]))
    if kind == "value":
        path, values = draw(st.sampled_from(VALUES))
        return _set(BASE, path, draw(st.sampled_from(values))), ".".join(path[:2])
    if kind == "unknown":
        where = draw(st.sampled_from([(), ("noise",), ("logging",), ("components", "wind"),
                                      ("components",)]))
        word = draw(WORDS)
        return _set(BASE, where + (word,), 1), word
    if kind == "key type":
        where = draw(st.sampled_from([(), ("components",), ("connections",), ("noise",),
                                      ("components", "wind", "parameters")]))
        data = copy.deepcopy(BASE)
        node = data
        for part in where:
            node = node.setdefault(part, {})
        node[draw(st.sampled_from([1, None, True, 2.5]))] = 1
        return data, ".".join(where) or "is not a string"
    if kind == "connection":
        target, source = draw(st.sampled_from(CONNECTIONS))
        return _set(BASE, ("connections", target), source), target.split(".")[0]
    if kind == "mapping":
        return _set(BASE, ("components", "monitor", "mapping"),
                    draw(st.sampled_from(MAPPINGS))), "components.monitor"
    if kind == "manipulator":
        item = draw(st.sampled_from([
            {"override": "controller.no_input", "value": 1.0},
            {"override": "controller.upset_flag", "value": 0.5},
            {"override": "controller.upset_flag", "value": True, "start": 5.0, "stop": 1.0},
            {"override": "controller.upset_flag"}, {"value": True},
            {"override": "controller.upset_flag", "value": True, "start": NAN}]))
        return _set(BASE, ("manipulators",), [item]), "manipulators"
    if kind == "text":
        return draw(st.sampled_from(TEXTS)), ""
    return draw(st.sampled_from([b"stop_time: \xff\xfe\n", b"\x00\x01\x02", b"\xc3("])), ""


def _check(path: Path, *extra: str) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["check", str(path), "--execution", "in_process", *extra])
    return code, err.getvalue()


def _write(folder: Path, scenario: dict | str | bytes) -> Path:
    path = folder / "bad.yaml"
    if isinstance(scenario, bytes):
        path.write_bytes(scenario)
    else:
        text = scenario if isinstance(scenario, str) else yaml.safe_dump(scenario,
                                                                         allow_unicode=True)
        path.write_text(text)
    return path


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(case=malformed())
def test_check_refuses_every_malformed_scenario(case: tuple, tmp_path: Path) -> None:
    scenario, key = case
    path = _write(tmp_path, scenario)
    code, err = _check(path)
    lines = err.strip().splitlines()
    assert code == 2, (scenario, err)
    assert lines and all(line.startswith(f"error: {path}") for line in lines), err
    assert key in err, (key, err)


@pytest.mark.parametrize("value", ["[", "{a: [}", "!!python/object:os.system x"])
def test_bad_set_value_is_refused(value: str, tmp_path: Path) -> None:
    code, err = _check(builtin_scenarios()["default"], "--set", f"stop_time={value}")
    assert code == 2 and "--set stop_time=" in err


def test_yaml_1_2_numbers_on_the_command_line(tmp_path: Path) -> None:
    assert _check(builtin_scenarios()["default"], "--set", "step_size=1e-2")[0] == 0


THETAS = {
    "short.npy": np.zeros((5, 3)), "flat.npy": np.zeros(600), "cube.npy": np.zeros((200, 3, 2)),
    "strings.npy": np.array([["a", "b", "c"]] * 200), "complex.npy": np.zeros((200, 3)) + 1j,
    "nan.npy": np.full((200, 3), np.nan), "objects.npy": np.array([{"a": 1}] * 200),
    "empty.csv": "", "header.csv": "eta_u,eta_v,eta_w\n", "columns.csv": "a,b\n1,2\n",
    "ragged.csv": "eta_u,eta_v,eta_w\n1,2\n", "text.npy": "not numpy",
}


@pytest.mark.parametrize("name", sorted(THETAS))
def test_bad_theta_file_is_refused(name: str, tmp_path: Path) -> None:
    content = THETAS[name]
    if isinstance(content, str):
        (tmp_path / name).write_text(content)
    else:
        np.save(tmp_path / name, content, allow_pickle=True)
    data = _set(_set(BASE, ("noise",), {"theta": name}), ("stop_time",), 20.0)
    code, err = _check(_write(tmp_path, data))
    assert code == 2 and "noise.theta" in err and name in err, err


def _broken_fmus(fmu_dir: Path, folder: Path) -> dict[str, Path]:
    """The built-in monitor FMU without its resources/, its binaries/, its XML; not a zip."""
    source = fmu_dir / "kiteguard_monitor.fmu"
    out = {}
    for drop in ("resources/", "binaries/", "modelDescription.xml"):
        path = folder / f"no_{drop.strip('/').replace('.', '_')}.fmu"
        with zipfile.ZipFile(source) as src, zipfile.ZipFile(path, "w") as dst:
            for item in src.infolist():
                if not item.filename.startswith(drop):
                    dst.writestr(item, src.read(item))
        out[drop] = path
    (folder / "not_a_zip.fmu").write_text("hello")
    out["zip"] = folder / "not_a_zip.fmu"
    return out


def test_broken_fmus_are_refused_by_check_and_run(tmp_path: Path, fmu_dir: Path) -> None:
    for what, fmu in _broken_fmus(fmu_dir, tmp_path).items():
        path = _write(tmp_path, _set(BASE, ("components", "monitor", "fmu"), str(fmu)))
        code, err = _check(path, "--fmu-dir", str(fmu_dir))
        assert code == 2 and "components.monitor.fmu" in err, (what, err)
        run = subprocess.run([sys.executable, "-m", "kiteguard.analysis.cli", "run", str(path),
                              "--fmu-dir", str(fmu_dir), "--out", str(tmp_path / "out")],
                             capture_output=True, text=True, timeout=120)
        assert run.returncode == 2 and "Traceback" not in run.stderr, (what, run.stderr)


@pytest.mark.parametrize("output", ["/etc/hostname", "/proc/nope/x"])
def test_unwritable_output_is_refused_before_the_run(output: str, tmp_path: Path,
                                                     fmu_dir: Path) -> None:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", "default", "--set", "stop_time=1", "--fmu-dir", str(fmu_dir),
                     "--out", output])
    assert code == 2 and "logging.output" in err.getvalue()
