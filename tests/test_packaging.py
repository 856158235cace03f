"""Packaging: import names under the kiteguard namespace, console script help."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from kiteguard.analysis.cli import HANDLERS, main

SUBCOMMANDS = sorted(HANDLERS)  # every subcommand the command line dispatches


@pytest.mark.parametrize("name", ["analysis", "orchestrator", "fmus", "scenarios"])
def test_no_bare_top_level_package(name: str, tmp_path) -> None:
    """A user's own analysis.py must not be shadowed by (or shadow) ours."""
    code = f"import importlib.util, sys; sys.exit(importlib.util.find_spec({name!r}) is not None)"
    assert subprocess.run([sys.executable, "-c", code], cwd=tmp_path).returncode == 0


def test_namespaced_packages_import_from_this_source_tree() -> None:
    import kiteguard.analysis
    import kiteguard.fmus
    import kiteguard.orchestrator

    for package, folder in ((kiteguard.analysis, "analysis"), (kiteguard.fmus, "fmus"),
                            (kiteguard.orchestrator, "orchestrator")):
        assert Path(package.__file__).parent.name == folder


@pytest.mark.parametrize("command", [[]] + [[c] for c in SUBCOMMANDS])
def test_help_on_every_subcommand(command: list[str], capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(command + ["--help"])
    assert exc.value.code == 0
    assert "usage: kiteguard" in capsys.readouterr().out


def test_console_script_installed(tmp_path) -> None:
    out = subprocess.run(["kiteguard", "--help"], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0
    assert all(name in out.stdout for name in SUBCOMMANDS), out.stdout


def test_every_source_package_is_listed_for_the_wheel() -> None:
    """pyproject.toml lists the packages by name: a subpackage left out misses the wheel."""
    import tomllib

    root = Path(__file__).resolve().parents[1]
    config = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]
    folders = {folder: name for name, folder in config["package-dir"].items()}
    found = {folders[init.relative_to(root).parts[0]]
             + "".join(f".{part}" for part in init.relative_to(root).parts[1:-1])
             for top in folders for init in (root / top).rglob("__init__.py")}
    assert found - set(config["packages"]) == set()
