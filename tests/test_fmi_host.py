"""The built-in FMUs in a plain C host, as a Modelica tool loads them: ``tests/fmi_host.c``
links no Python, preloads nothing and runs with an environment that names no Python; the
FMU's loader brings the interpreter the build recorded."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
from pathlib import Path

import pytest
from cfmu import require_compiler
from fmpy import read_model_description

from kiteguard.orchestrator.build import PYTHON_CONFIG, fmu_path
from kiteguard.orchestrator.fmu_cache import extracted
from kiteguard.orchestrator.registry import roles

HOST_SOURCE = Path(__file__).with_name("fmi_host.c")
STEPS = 100


@pytest.fixture(scope="module")
def host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    exe = tmp_path_factory.mktemp("host") / "fmi_host"
    subprocess.run([require_compiler(), "-O1", "-o", str(exe), str(HOST_SOURCE), "-ldl", "-lm"],
                   check=True)
    return exe


def bare_environment() -> dict[str, str]:
    """No PYTHONHOME, PYTHONPATH, VIRTUAL_ENV, no venv on PATH; numba's cache folder only,
    so that the models' kernels compiled by earlier runs are found."""
    env = {"PATH": "/usr/bin:/bin"}
    if "NUMBA_CACHE_DIR" in os.environ:
        env["NUMBA_CACHE_DIR"] = os.environ["NUMBA_CACHE_DIR"]
    return env


def run_host(host: Path, folder: str, md, zero_inputs: bool) -> subprocess.CompletedProcess:
    reals = [v for v in md.modelVariables if v.type == "Real"]
    args = [f"o:{v.valueReference}" for v in reals if v.causality == "output"]
    if zero_inputs:
        args += [f"i:{v.valueReference}" for v in reals if v.causality == "input"]
    return subprocess.run([str(host), folder, md.coSimulation.modelIdentifier, md.guid,
                           str(STEPS), "0.01", *args], env=bare_environment(),
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("inputs", ["start values", "zeros"])
@pytest.mark.parametrize("role", roles())
def test_a_plain_c_host_runs_the_fmu(host: Path, fmu_dir: Path, role: str, inputs: str) -> None:
    path = fmu_path(role, fmu_dir)
    md = read_model_description(str(path))
    result = run_host(host, extracted(path), md, inputs == "zeros")
    assert result.returncode == 0, result.stderr
    values = [float(line.split()[1]) for line in result.stdout.splitlines()]
    n_outputs = sum(v.causality == "output" and v.type == "Real" for v in md.modelVariables)
    assert len(values) == n_outputs and all(math.isfinite(x) for x in values)


@pytest.mark.parametrize("config, message", [
    ("executable /usr/bin/python3\n", "names no shared libpython"),
    ("libpython /nonexistent/libpython3.so.1.0\n", "cannot load the FMU's Python"),
])
def test_a_c_host_is_told_why_there_is_no_python(host: Path, fmu_dir: Path, tmp_path: Path,
                                                 config: str, message: str) -> None:
    path = fmu_path("wind", fmu_dir)
    folder = tmp_path / "wind"
    shutil.copytree(extracted(path), folder)
    (folder / "resources" / PYTHON_CONFIG).write_text(config)
    result = run_host(host, str(folder), read_model_description(str(path)), False)
    assert result.returncode == 1
    assert "fmi2Instantiate: " in result.stderr and message in result.stderr
