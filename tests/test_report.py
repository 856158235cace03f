"""kiteguard report: the run's figures are written and show the run's data."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np

from kiteguard.analysis.cli import main
from kiteguard.orchestrator.master import run_scenario


def test_report_writes_the_figures_of_a_run(tmp_path: Path, fmu_dir: Path, capsys) -> None:
    run_scenario("nominal", tmp_path, fmu_dir=fmu_dir, overrides=["stop_time=5"])
    assert main(["report", str(tmp_path)]) == 0
    printed = capsys.readouterr().out.split()
    names = {"flight_path.png", "tether_force.png", "winch.png", "flight_mode.png"}
    assert {Path(p).name for p in printed} == names
    for name in names:
        image = mpimg.imread(tmp_path / name)
        assert image.shape[0] > 200 and image.shape[1] > 200
        assert np.ptp(image[..., :3]) > 0.5  # not blank: lines on a white background


def test_report_of_a_folder_without_a_run_is_an_error(tmp_path: Path, capsys) -> None:
    assert main(["report", str(tmp_path)]) == 2
    assert "not a run directory" in capsys.readouterr().err


def test_report_skips_figures_whose_signals_were_not_logged(tmp_path: Path,
                                                            fmu_dir: Path) -> None:
    run_scenario("tethered_glider", tmp_path, fmu_dir=fmu_dir, overrides=["stop_time=2"])
    assert main(["report", str(tmp_path)]) == 0
    written = {p.name for p in tmp_path.glob("*.png")}
    assert written == {"flight_path.png", "tether_force.png", "winch.png"}  # no controller
