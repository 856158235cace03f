"""The built-in FMUs in a plain C host, as a Modelica tool loads them: ``tests/fmi_host.c``
links no Python, preloads nothing and runs with an environment that names no Python but
``KITEGUARD_PYTHON`` (or a ``python3`` on ``PATH``); the FMU's loader starts that Python."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from cfmu import require_compiler
from fmpy import extract, read_model_description

from kiteguard.orchestrator.build import fmu_path
from kiteguard.orchestrator.fmu_cache import extracted
from kiteguard.orchestrator.registry import roles

HOST_SOURCE = Path(__file__).with_name("fmi_host.c")
REPOSITORY = Path(__file__).resolve().parent.parent
STEPS = 100


@pytest.fixture(scope="module")
def host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    exe = tmp_path_factory.mktemp("host") / "fmi_host"
    subprocess.run([require_compiler(), "-O1", "-o", str(exe), str(HOST_SOURCE), "-ldl", "-lm"],
                   check=True)
    return exe


def bare_environment(**variables: str) -> dict[str, str]:
    """No PYTHONHOME, PYTHONPATH, VIRTUAL_ENV, no venv on PATH; numba's cache folder only,
    so that the models' kernels compiled by earlier runs are found; then ``variables``."""
    env = {"PATH": "/usr/bin:/bin"}
    if "NUMBA_CACHE_DIR" in os.environ:
        env["NUMBA_CACHE_DIR"] = os.environ["NUMBA_CACHE_DIR"]
    return env | variables


def run_host(host: Path, folder: str, md, zero_inputs: bool,
             env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """The C host on the extracted FMU; ``env`` defaults to naming this Python."""
    reals = [v for v in md.modelVariables if v.type == "Real"]
    args = [f"o:{v.valueReference}" for v in reals if v.causality == "output"]
    if zero_inputs:
        args += [f"i:{v.valueReference}" for v in reals if v.causality == "input"]
    return subprocess.run([str(host), folder, md.coSimulation.modelIdentifier, md.guid,
                           str(STEPS), "0.01", *args],
                          env=env or bare_environment(KITEGUARD_PYTHON=sys.executable),
                          capture_output=True, text=True, timeout=300)


def assert_runs(result: subprocess.CompletedProcess, md) -> None:
    """The host exited 0 and printed one finite value per Real output."""
    assert result.returncode == 0, result.stderr
    values = [float(line.split()[1]) for line in result.stdout.splitlines()]
    n_outputs = sum(v.causality == "output" and v.type == "Real" for v in md.modelVariables)
    assert len(values) == n_outputs and all(math.isfinite(x) for x in values)


@pytest.mark.slow  # over 10 s (FMU builds or numba compiles in a new folder)
@pytest.mark.parametrize("inputs", ["start values", "zeros"])
@pytest.mark.parametrize("role", roles())
def test_a_plain_c_host_runs_the_fmu(host: Path, fmu_dir: Path, role: str, inputs: str) -> None:
    path = fmu_path(role, fmu_dir)
    md = read_model_description(str(path))
    assert_runs(run_host(host, extracted(path), md, inputs == "zeros"), md)


def test_the_python3_on_path_serves_when_kiteguard_python_is_unset(host: Path,
                                                                    fmu_dir: Path) -> None:
    path = fmu_path("wind", fmu_dir)
    md = read_model_description(str(path))
    env = bare_environment(PATH=f"{Path(sys.executable).parent}:/usr/bin:/bin")
    assert_runs(run_host(host, extracted(path), md, False, env), md)


def test_the_fmu_names_no_path_of_the_build(fmu_dir: Path) -> None:
    for role in roles():
        with zipfile.ZipFile(fmu_path(role, fmu_dir)) as fmu:
            texts = [fmu.read(n) for n in fmu.namelist() if not n.startswith("binaries/")]
            assert fmu.read("resources/kiteguard_python.txt") == b"requires numba numpy\n"
        assert not any(sys.prefix.encode() in text for text in texts), role


def other_python_version() -> str | None:
    """The executable of a Python other than 3.11: on PATH or an installation beside this
    one's (pyenv's layout), or None."""
    candidates = [shutil.which(f"python3.{minor}") for minor in (12, 13, 10)]
    candidates += sorted(map(str, Path(sys.base_prefix).parent.glob("*/bin/python3")))
    for candidate in filter(None, candidates):
        done = subprocess.run([candidate, "-c", "import sys\n"
                               "if sys.version_info[:2] != (3, 11): print(sys.executable)"],
                              capture_output=True, text=True)
        if done.returncode == 0 and done.stdout.strip():
            return done.stdout.strip()
    return None


def test_a_c_host_is_told_which_python_is_missing_what(host: Path, fmu_dir: Path,
                                                       tmp_path: Path) -> None:
    """Each way the loader can fail to find a Python gives fmi2Instantiate an fmi2Error
    message that names it and the variable to set."""
    bare = tmp_path / "bare-venv"  # a real Python 3.11 environment without numpy and numba
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(bare)], check=True)
    cases = [
        ({"PATH": str(tmp_path)}, "KITEGUARD_PYTHON is not set and there is no python3 on "
                                  f"PATH ({tmp_path})"),
        ({"KITEGUARD_PYTHON": "/nonexistent/python3"},
         "cannot run KITEGUARD_PYTHON=/nonexistent/python3: No such file or directory"),
        ({"KITEGUARD_PYTHON": str(bare / "bin" / "python3")},
         f"KITEGUARD_PYTHON={bare}/bin/python3 cannot import numba, numpy"),
        ({"PATH": f"{bare}/bin:/usr/bin:/bin"},
         f"{bare}/bin/python3 (the python3 on PATH) cannot import numba, numpy"),
    ]
    other = other_python_version()
    if other:
        cases.append(({"KITEGUARD_PYTHON": other}, "the FMU needs Python 3.11"))
    path = fmu_path("wind", fmu_dir)
    md = read_model_description(str(path))
    for variables, message in cases:
        result = run_host(host, extracted(path), md, False, bare_environment(**variables))
        assert result.returncode == 1, (variables, result.stderr)
        assert "status 3" in result.stderr and "fmi2Instantiate: " in result.stderr
        assert message in result.stderr, (variables, result.stderr)
        assert "set KITEGUARD_PYTHON to the python3 of a Python 3.11 environment" \
            in result.stderr


def make_venv(folder: Path) -> Path:
    """A new venv at ``folder`` with kiteguard installed from a copy of this repository
    (pip builds in the tree it is given); its python3."""
    source = folder.parent / "kiteguard"
    shutil.copytree(REPOSITORY, source, ignore=shutil.ignore_patterns(
        ".git", "*.so", "build", "*.egg-info", "results", "__pycache__", ".venv*", "*.fmu"))
    subprocess.run([sys.executable, "-m", "venv", str(folder)], check=True)
    python = folder / "bin" / "python3"
    subprocess.run([str(python), "-m", "pip", "install", "-q", str(source)], check=True,
                   timeout=900)
    return python


@pytest.mark.slow
def test_an_fmu_built_in_one_venv_runs_from_another_after_the_first_is_removed(
        host: Path, tmp_path: Path) -> None:
    """Built from a copy of the sources in one venv, every FMU runs in the C host from a
    second venv at another path (the python3 on PATH) once the first and the copy are gone."""
    if not (REPOSITORY / "orchestrator" / "fmu_loader.c").is_file():
        pytest.skip("pip installs kiteguard's source tree, which this run lacks (tests only)")
    first = make_venv(tmp_path / "build-machine" / "venv")
    fmus, cache = tmp_path / "fmus", tmp_path / "build-machine" / "cache"
    subprocess.run([str(first.parent / "kiteguard"), "build"], check=True,
                   env=os.environ | {"KITEGUARD_FMU_DIR": str(fmus),
                                     "XDG_CACHE_HOME": str(cache)})
    shutil.rmtree(tmp_path / "build-machine")
    second = make_venv(tmp_path / "user" / "somewhere" / "env")
    env = bare_environment(PATH=f"{second.parent}:/usr/bin:/bin")
    for role in roles():
        path = fmu_path(role, fmus)
        md = read_model_description(str(path))
        folder = tmp_path / "extracted" / role
        extract(str(path), str(folder))
        assert_runs(run_host(host, str(folder), md, True, env), md)
