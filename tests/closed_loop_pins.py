"""Closed-loop regression pins: one `nominal` cycle and a small `endurance` campaign.

``tests/test_closed_loop_pins.py`` flies both (in process, 1.3 s) and compares them with
``tests/data/closed_loop_pins.json`` to ``TOLERANCE``: a changed aerodynamic constant, gain or
sign that still keeps the physics bands of ``tests/test_controller.py`` shows here. After an
intended change of the plant or the controller, re-pin with ``python tests/closed_loop_pins.py``
and say in the commit why the figures moved.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from kiteguard.analysis.awe import awe_observers
from kiteguard.orchestrator.master import System
from kiteguard.orchestrator.scenario import load_scenario

PINS = Path(__file__).resolve().parent / "data" / "closed_loop_pins.json"
TOLERANCE = 0.03  # relative; the cycle counts exactly
ENDURANCE_SEEDS, ENDURANCE_STOP = (1, 2), 900.0  # s: five or six cycles a seed
CYCLE_FIELDS = ("duration_s", "mean_power_W", "rms_force_error_traction_N",
                "rms_path_error_traction_m", "max_tether_force_N")


def _run(name: str, fmu_dir: Path, overrides: list[str], seed: int | None) -> dict[str, Any]:
    summary = System(load_scenario(name, overrides), fmu_dir, execution="in_process",
                     observers=awe_observers()).run(seed=seed).summary
    if summary["status"] != "ok":
        raise AssertionError(f"{name} seed {seed}: {summary['error']}")
    return summary


def figures(fmu_dir: Path) -> dict[str, dict[str, float]]:
    """The pinned figures: the nominal cycle's, and the endurance cycles' means and extremes."""
    nominal = _run("nominal", fmu_dir, [], None)
    (cycle,) = nominal["cycles"]
    pinned = {"nominal": {**{k: cycle[k] for k in CYCLE_FIELDS},
                          "min_airspeed_m_s": nominal["min_airspeed_m_s"]}}
    runs = [_run("endurance", fmu_dir, [f"stop_time={ENDURANCE_STOP}"], seed)
            for seed in ENDURANCE_SEEDS]
    cycles = [c for s in runs for c in s["cycles"]]
    pinned["endurance"] = {
        "cycles_completed": sum(s["cycles_completed"] for s in runs),
        **{f"{k} (mean of cycles)": float(np.mean([c[k] for c in cycles])) for k in CYCLE_FIELDS},
        "max_tether_force_N": max(s["max_tether_force_N"] for s in runs),
        "min_airspeed_m_s": min(s["min_airspeed_m_s"] for s in runs)}
    return pinned


def main() -> None:
    from kiteguard.orchestrator.build import build, default_fmu_dir

    fmu_dir = default_fmu_dir()
    build(fmu_dir)
    PINS.write_text(json.dumps(figures(fmu_dir), indent=1) + "\n")
    print(PINS.read_text())


if __name__ == "__main__":
    main()
