"""The closed loop's figures pinned to a few per cent (see tests/closed_loop_pins.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from closed_loop_pins import PINS, TOLERANCE, figures


def test_nominal_cycle_and_endurance_match_their_pins(fmu_dir: Path) -> None:
    pinned = json.loads(PINS.read_text())
    now = figures(fmu_dir)
    assert now.keys() == pinned.keys()
    off = {}
    for run, values in pinned.items():
        assert now[run].keys() == values.keys()
        for name, value in values.items():
            tolerance = 0 if name == "cycles_completed" else TOLERANCE * abs(value)
            if now[run][name] != pytest.approx(value, abs=tolerance):
                off[f"{run}.{name}"] = (value, now[run][name])
    assert not off, f"moved beyond {TOLERANCE:.0%} (pinned, now): {off}"
