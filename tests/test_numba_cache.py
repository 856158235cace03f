"""Numba's on-disk cache cannot go stale: an edit to a function a kernel calls from another
file reaches the kernel (the hazard of a cache keyed on the kernel's own file only)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from kiteguard.fmus.numba_cache import BASE_VARIABLE, PACKAGE_DIR, source_digest

# aero.coefficients is a kernel in aircraft/aero.py; its table lives in common/vehicle.py
_PROBE = """
import json, sys
from kgcopy.aircraft import aero
cz = aero.coefficients(0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[2]
stats = aero.coefficients.stats
print(json.dumps({"cz": cz, "hits": sum(stats.cache_hits.values()),
                  "misses": sum(stats.cache_misses.values()), "path": stats.cache_path}))
"""


def _probe(root: Path, base: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in (BASE_VARIABLE, "NUMBA_CACHE_DIR")}
    env.update(NUMBA_CACHE_DIR=str(base), PYTHONPATH=str(root))
    out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout)


@pytest.mark.slow  # over 10 s (FMU builds or numba compiles in a new folder)
def test_an_edit_to_a_called_module_reaches_the_cached_kernel(tmp_path: Path) -> None:
    package = tmp_path / "src" / "kgcopy"
    shutil.copytree(PACKAGE_DIR, package, ignore=shutil.ignore_patterns("__pycache__"))
    base = tmp_path / "numba"
    first = _probe(package.parent, base)
    again = _probe(package.parent, base)
    assert first["misses"] == 1 and again["hits"] == 1  # the cache is really used
    assert again["cz"] == first["cz"] and first["path"].startswith(str(base))

    vehicle = package / "common" / "vehicle.py"
    text = vehicle.read_text()
    assert text.count("-5.0676") == 1
    digest = source_digest(package)
    vehicle.write_text(text.replace("-5.0676", "-5.676"))  # the lift slope, 12 % up
    assert source_digest(package) != digest
    edited = _probe(package.parent, base)
    assert edited["cz"] - first["cz"] == pytest.approx(-0.05 * (5.676 - 5.0676), abs=1e-12)
    assert edited["misses"] == 1 and edited["path"] != first["path"]
