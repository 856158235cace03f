"""How fast the avoidance manoeuvre unloads the tether: forced flags across traction.

Run as ``python tests/benchmarks/bench_avoidance.py SCENARIO [--seeds 8] [--set KEY=VALUE]``.
Per seed (from 1 000 000 on), the baseline cycle is flown, then flown again with the upset
flag forced for 0.5 s (a ``manipulators`` override of ``controller.upset_flag``) at the first
logged traction instant after ``--after`` s where F_t, the tether force at the aircraft,
exceeds ``--ratio`` times the traction set point. Printed per flag and as medians: the time
from the flag to F_t <= 0.5 F_set, to F_t <= 0.1 F_set and to F_t <= the controller's
``avoidance_exit_force`` (the paper's 1.2 x 10 N), the least F_t and the reel speeds (at
the flag, largest) in the 5 s after it, the share of those 5 s the winch spent at its
upper acceleration limit, and whether the cycle still completes. Beside the median F_t from
1 s to 5 s after the flag it prints the force the aircraft needs to tow a straight tether
of that length round the ground station at its own speed across the tether, D_tow = 0.5
rho C_d d_t v_perp^2 l_t / 4 (the moment of the tether's drag about the ground point: drag
per length grows as (v_perp s / l_t)^2 along it), the part of F_t that no set point can
shed while the aircraft flies across the wind. The paper's system unloads
to its exit in about 1.2 s (Fig. tether_rupture_zoom); the issue's target is <= 2 s in
>= 90 % of forced flags.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from kiteguard.analysis.avoidance import NOMINAL_FIRST_SEED as FIRST_SEED
from kiteguard.analysis.awe import awe_observers
from kiteguard.fmus.common.vehicle import (
    REEL_ACCEL_LIMIT,
    TETHER_DIAMETER,
    TETHER_DRAG_COEFFICIENT,
)
from kiteguard.fmus.controller.model import TRACTION, PumpingCycleController
from kiteguard.fmus.tether_winch.model import ParticleTetherWinch
from kiteguard.orchestrator.master import RunResult, System
from kiteguard.orchestrator.scenario import load_scenario

FLAG_SECONDS = 0.5
RHO = ParticleTetherWinch().rho  # kg/m3, the tether model's air density


def _controller_value(scenario: object, name: str) -> float:
    """A controller parameter of the scenario, else the controller's default."""
    parameters = scenario.components["controller"].parameters  # type: ignore[attr-defined]
    return float(parameters.get(name, getattr(PumpingCycleController(), name)))


def towing_force(run: RunResult) -> np.ndarray:
    """D_tow (N) over the run: the drag moment of a straight tether swept at the aircraft's
    speed across it, about the ground point, per tether length (module docstring)."""
    p = np.stack([run.signal(f"aircraft.position_O_{a}") for a in "xyz"], axis=1)
    v = np.stack([run.signal(f"aircraft.velocity_O_{a}") for a in "xyz"], axis=1)
    radial = p / np.linalg.norm(p, axis=1, keepdims=True)
    across = v - np.sum(v * radial, axis=1, keepdims=True) * radial
    length = run.signal("tether_winch.tether_length")
    return 0.5 * RHO * TETHER_DRAG_COEFFICIENT * TETHER_DIAMETER \
        * np.sum(across * across, axis=1) * length / 4.0


def forced_flag(name: str, overrides: list[str], seed: int, after: float, ratio: float
                ) -> dict[str, object] | None:
    """One seed's forced flag and what followed it; None if no instant qualifies."""
    scenario = load_scenario(name, overrides)
    set_point = _controller_value(scenario, "force_set_traction")
    exit_force = _controller_value(scenario, "avoidance_exit_force")
    base = System(scenario, execution="in_process").run(seed=seed)
    t, force = base.time, base.signal("tether_winch.force_kite")
    mode = base.signal("controller.flight_mode")
    candidates = np.flatnonzero((t > after) & (mode == TRACTION) & (force > ratio * set_point))
    if not len(candidates):
        return None
    start = round(float(t[candidates[0]]), 2)
    flag = {"override": "controller.upset_flag", "value": True, "start": start,
            "stop": start + FLAG_SECONDS}
    run = System(load_scenario(name, [*overrides, f"manipulators=[{json.dumps(flag)}]"]),
                 execution="in_process", observers=awe_observers()).run(seed=seed)
    t, force = run.time, run.signal("tether_winch.force_kite")
    later = t >= start
    window = later & (t < start + 5.0)
    reel = run.signal("tether_winch.reel_speed")
    upper = run.signal("tether_winch.winch_acceleration") >= 0.99 * REEL_ACCEL_LIMIT

    def first_below(level: float) -> float | None:
        hits = np.flatnonzero(later & (force <= level))
        return float(t[hits[0]] - start) if len(hits) else None

    towing = (t >= start + 1.0) & (t < start + 5.0)
    return {"seed": seed, "flag_s": start, "to_half_set_point_s": first_below(0.5 * set_point),
            "to_tenth_set_point_s": first_below(0.1 * set_point),
            "to_exit_force_s": first_below(exit_force),
            "least_force_5s_N": float(force[window].min()),
            "reel_speed_at_flag_m_s": float(reel[later][0]),
            "largest_reel_speed_5s_m_s": float(reel[window].max()),
            "upper_acceleration_limit_share_5s": float(upper[window].mean()),
            "force_1_to_5s_N": float(np.median(force[towing])),
            "towing_force_1_to_5s_N": float(np.median(towing_force(run)[towing])),
            "cycle_completed": run.summary["cycles_completed"] >= 1,
            "status": run.summary["status"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--after", type=float, default=40.0, help="s (default 40)")
    parser.add_argument("--ratio", type=float, default=1.05,
                        help="F_t / F_set that places the flag (default 1.05)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    rows = [row for seed in range(FIRST_SEED, FIRST_SEED + args.seeds)
            if (row := forced_flag(args.scenario, args.set, seed, args.after, args.ratio))]
    for row in rows:
        print(json.dumps(row))
    exits = [r["to_exit_force_s"] for r in rows if r["to_exit_force_s"] is not None]
    halves = [r["to_half_set_point_s"] for r in rows if r["to_half_set_point_s"] is not None]
    tenths = [r["to_tenth_set_point_s"] for r in rows if r["to_tenth_set_point_s"] is not None]
    print(json.dumps({
        "scenario": args.scenario, "overrides": args.set, "flags": len(rows),
        "median_to_half_set_point_s": float(np.median(halves)) if halves else None,
        "reached_tenth_set_point": len(tenths),
        "median_to_tenth_set_point_s": float(np.median(tenths)) if tenths else None,
        "reached_exit_force": len(exits),
        "median_to_exit_force_s": float(np.median(exits)) if exits else None,
        "within_2s": sum(x <= 2.0 for x in exits),
        "median_least_force_5s_N": float(np.median([r["least_force_5s_N"] for r in rows]))
        if rows else None,
        "median_largest_reel_speed_5s_m_s":
        float(np.median([r["largest_reel_speed_5s_m_s"] for r in rows])) if rows else None,
        "median_upper_acceleration_limit_share_5s":
        float(np.median([r["upper_acceleration_limit_share_5s"] for r in rows])) if rows else None,
        "median_force_1_to_5s_N":
        float(np.median([r["force_1_to_5s_N"] for r in rows])) if rows else None,
        "median_towing_force_1_to_5s_N":
        float(np.median([r["towing_force_1_to_5s_N"] for r in rows])) if rows else None,
        "cycles_completed": sum(bool(r["cycle_completed"]) for r in rows)}))


if __name__ == "__main__":
    main()
