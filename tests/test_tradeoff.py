"""The omega_0r trade-off: points from a study and a campaign, gains against the reference."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from kiteguard.analysis.cli import main
from kiteguard.analysis.reports.tradeoff import omega_of, point, relative

KEY = "components.controller.parameters.omega_0r"


def _study(folder: Path, omega: float | None, p_f: float, power: float) -> tuple[Path, Path]:
    overrides = [] if omega is None else [f"{KEY}={omega}"]
    ss, mc = folder / f"ss{omega}", folder / f"mc{omega}"
    ss.mkdir()
    mc.mkdir()
    (ss / "summary.json").write_text(json.dumps({"p_f": p_f, "cov": 0.4, "problem": {
        "overrides": overrides}}))
    (mc / "campaign.json").write_text(json.dumps({"overrides": overrides, "cycles": 100,
                                                  "cycle_power_W": {"mean": power,
                                                                    "std": 200.0}}))
    return ss, mc


def test_gains_and_ratios_are_taken_against_the_reference(tmp_path: Path) -> None:
    ref = point("p", *_study(tmp_path, None, 1e-4, 3000.0))  # default omega_0r: 0.05
    fast = point("p", *_study(tmp_path, 0.1, 1e-2, 3300.0))
    rows = {r["omega_0r"]: r for r in relative([ref, fast])}
    assert rows[0.05]["power_gain"] == 0.0 and rows[0.05]["p_f_ratio"] == 1.0
    assert rows[0.1]["power_gain"] == pytest.approx(0.1)
    assert rows[0.1]["p_f_ratio"] == pytest.approx(100.0)
    assert fast.power_se_W == pytest.approx(20.0)


def test_a_study_and_a_campaign_at_different_bandwidths_are_refused(tmp_path: Path) -> None:
    ss, _ = _study(tmp_path, 0.1, 1e-2, 3300.0)
    _, mc = _study(tmp_path, 0.075, 1e-3, 3200.0)
    with pytest.raises(ValueError, match="omega_0r"):
        point("p", ss, mc)
    assert omega_of(["stop_time=3", f"{KEY}=0.025"]) == 0.025


def test_the_command_writes_table_json_and_figure(tmp_path: Path) -> None:
    points = [f"paper={a}:{b}" for a, b in (_study(tmp_path, None, 0.1, 3000.0),
                                          _study(tmp_path, 0.075, 0.2, 3150.0))]
    assert main(["tradeoff", "--out", str(tmp_path / "out"), *points]) == 0
    table = (tmp_path / "out" / "tradeoff.md").read_text()
    assert "| paper | 0.075 | 0.2 (0.40) | 3150 +- 20 (100) | +5.0 % | 2 | +28 %, 0.00038 |" \
        in table
    assert (tmp_path / "out" / "tradeoff.png").stat().st_size > 1000
    assert len(json.loads((tmp_path / "out" / "tradeoff.json").read_text())) == 2
