"""Packaging: import names under the kiteguard namespace, console script help."""

from __future__ import annotations

import subprocess
import sys

import pytest

from kiteguard.analysis.cli import main

SUBCOMMANDS = ["build", "check", "run", "export-ssp", "ss", "train", "report"]


@pytest.mark.parametrize("name", ["analysis", "orchestrator", "fmus", "scenarios"])
def test_no_bare_top_level_package(name: str, tmp_path) -> None:
    """A user's own analysis.py must not be shadowed by (or shadow) ours."""
    code = f"import importlib.util, sys; sys.exit(importlib.util.find_spec({name!r}) is not None)"
    assert subprocess.run([sys.executable, "-c", code], cwd=tmp_path).returncode == 0


def test_namespaced_packages_import() -> None:
    import kiteguard.analysis
    import kiteguard.fmus
    import kiteguard.orchestrator  # noqa: F401


@pytest.mark.parametrize("command", [[]] + [[c] for c in SUBCOMMANDS])
def test_help_on_every_subcommand(command: list[str], capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(command + ["--help"])
    assert exc.value.code == 0
    assert "usage: kiteguard" in capsys.readouterr().out


def test_console_script_installed(tmp_path) -> None:
    out = subprocess.run(["kiteguard", "--help"], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0 and "export-ssp" in out.stdout
