"""Every built-in FMU loads after any other in one Python process, whatever the host does
with their extraction folders: ``fmpy.simulate_fmu`` extracts each FMU to a new temporary
folder and removes it after the run, while the bundled package imported from the first one
stays in ``sys.modules``. Each check runs in a fresh process (this one has the package
already)."""

from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path

import pytest

from kiteguard.orchestrator.build import fmu_path
from kiteguard.orchestrator.registry import roles

# Instantiate and free each FMU in a folder of its own, removed afterwards (as fmpy does).
INSTANTIATE = """
import shutil
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
for path in sys.argv[1:]:
    md = read_model_description(path)
    folder = extract(path)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=folder, instanceName="x",
                      modelIdentifier=md.coSimulation.modelIdentifier)
    slave.instantiate()
    slave.freeInstance()
    shutil.rmtree(folder)
    print("loaded", md.modelName, flush=True)
"""
SIMULATE = """
import sys
import numpy as np
from fmpy import simulate_fmu
for path in sys.argv[1:]:
    result = simulate_fmu(path, stop_time=0.2, step_size=0.01)
    outputs = [name for name in result.dtype.names if name != "time"]
    assert outputs and all(np.isfinite(result[name]).all() for name in outputs), path
    print("simulated", path.rsplit("/", 1)[-1], flush=True)
"""


def every_ordered_pair(items: list[str]) -> list[str]:
    """A sequence in which each item directly follows each other item at least once."""
    sequence = [items[0]]
    for a, b in itertools.permutations(items, 2):
        if not any(sequence[i:i + 2] == [a, b] for i in range(len(sequence) - 1)):
            sequence += [a, b] if sequence[-1] != a else [b]
    assert set(zip(sequence, sequence[1:], strict=False)) >= set(itertools.permutations(items, 2))
    return sequence


def run(script: str, paths: list[Path]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", script, *map(str, paths)],
                          capture_output=True, text=True, timeout=600)


# The aircraft's instantiation compiles its kernels anew in each folder (5 s): the fast
# set instantiates the other four in turn, the slow set all five, each after each.
@pytest.mark.parametrize("sequence", [
    pytest.param([r for r in roles() if r != "aircraft"], id="four-in-turn"),
    pytest.param(every_ordered_pair(roles()), id="each-after-each", marks=pytest.mark.slow),
])
def test_every_fmu_instantiates_after_another_whose_folder_is_gone(fmu_dir: Path,
                                                                   sequence: list[str]) -> None:
    result = run(INSTANTIATE, [fmu_path(role, fmu_dir) for role in sequence])
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.split() == [w for r in sequence for w in ("loaded", f"kiteguard_{r}")]


@pytest.mark.slow
def test_fmpy_simulates_each_fmu_in_turn_in_one_process(fmu_dir: Path) -> None:
    paths = [fmu_path(role, fmu_dir) for role in roles()]
    result = run(SIMULATE, paths)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.split() == [w for p in paths for w in ("simulated", p.name)]
