"""Pumping-cycle summary fields: hand-made signals with known answers, and real runs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kiteguard.analysis.awe import awe_observers, cycle_summary
from kiteguard.fmus.common.vehicle import RUPTURE_FORCE
from kiteguard.orchestrator.master import System, run_scenario
from kiteguard.orchestrator.scenario import load_scenario
from kiteguard.orchestrator.upset import Upset

DT = 0.1  # s, the logging interval of the synthetic runs

# Two full pumping cycles and the start of a third: (flight mode, rows).
# launch 2 s | traction 10 s, to-retraction 1 s, retraction 5 s, to-traction 1 s (cycle 1:
# 2 s .. 19 s) | the same again (cycle 2: 19 s .. 36 s) | traction 4 s, not completed.
PHASES = [(0, 20)] + [(4, 10), (1, 100), (2, 10), (3, 50)] * 2 + [(4, 10), (1, 31)]


def two_cycles(prefix: dict[str, str] | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Logged rows of two synthetic cycles at constant tension and reel speed."""
    p = {"controller": "controller", "tether_winch": "tether_winch", "aircraft": "aircraft",
         **(prefix or {})}
    mode = np.concatenate([np.full(n, m, dtype=float) for m, n in PHASES])
    t = np.arange(mode.size) * DT
    count = np.zeros(mode.size)
    count[190:] += 1  # the first row of the second transition to traction, t = 19 s
    count[360:] += 1  # t = 36 s
    traction = mode == 1
    # Set point 1000 -/+ 30 N alternating in traction (error rms exactly 30 N); 0 N elsewhere,
    # where an error of 1000 N would spoil the rms if those rows were counted.
    force_set = np.where(traction, 1000.0 + 30.0 * (-1.0) ** np.arange(mode.size), 0.0)
    altitude = np.full(mode.size, 100.0)
    altitude[250] = 40.0  # a dip in cycle 2, t = 25 s
    columns = {
        "noise.eta_u": np.zeros(mode.size),
        f"{p['controller']}.flight_mode": mode,
        f"{p['controller']}.cycle_count": count,
        f"{p['controller']}.tether_force_set": force_set,
        f"{p['controller']}.path_error": np.where(traction, 2.0, 50.0),
        f"{p['tether_winch']}.force_ground": np.full(mode.size, 1000.0),
        f"{p['tether_winch']}.reel_speed": np.full(mode.size, 2.0),
        f"{p['aircraft']}.position_O_z": -altitude,
        f"{p['aircraft']}.airspeed": 25.0 + np.sin(t),
        f"{p['aircraft']}.alpha": 0.1 * np.cos(t),
    }
    return t, columns


@pytest.mark.parametrize("prefix", [None, {"controller": "ctl", "tether_winch": "winch",
                                           "aircraft": "kite"}])
def test_two_cycles_at_constant_power_have_exact_energy_and_power(prefix) -> None:
    t, columns = two_cycles(prefix)
    s = cycle_summary(t, columns)
    assert s["cycles_completed"] == 2 and len(s["cycles"]) == 2
    first, second = s["cycles"]
    assert first["start_time_s"] == pytest.approx(2.0)  # first row after the launch
    assert first["end_time_s"] == pytest.approx(19.0) == second["start_time_s"]
    assert second["end_time_s"] == pytest.approx(36.0)
    for cycle in (first, second):
        assert cycle["duration_s"] == pytest.approx(17.0)
        assert cycle["energy_J"] == pytest.approx(1000.0 * 2.0 * 17.0)
        assert cycle["mean_power_W"] == pytest.approx(2000.0)
        assert cycle["traction_duration_s"] == pytest.approx(10.0)
        assert cycle["retraction_duration_s"] == pytest.approx(5.0)
        assert cycle["transition_duration_s"] == pytest.approx(2.0)
        assert cycle["rms_force_error_traction_N"] == pytest.approx(30.0)
        assert cycle["rms_path_error_traction_m"] == pytest.approx(2.0)
        assert cycle["max_tether_force_N"] == pytest.approx(1000.0)
    assert first["min_altitude_m"] == pytest.approx(100.0)
    assert second["min_altitude_m"] == pytest.approx(40.0)
    assert s["mean_cycle_power_W"] == pytest.approx(2000.0)
    assert s["min_altitude_m"] == pytest.approx(40.0)
    assert s["min_airspeed_m_s"] == pytest.approx(25.0 + np.sin(t).min())
    assert s["alpha_min_rad"] == pytest.approx(-0.1, abs=1e-4)
    assert s["alpha_max_rad"] == pytest.approx(0.1)
    assert s["upset"] is False and s["first_upset_time_s"] is None
    assert s["crashed"] is False and s["crash_reason"] is None
    json.dumps(s, allow_nan=False)


def test_energy_is_the_trapezoid_of_a_varying_power_with_sign_change() -> None:
    """P = F (a - b t) is linear in t, so the trapezoid rule is exact; the cycle mean is the
    energy over the duration, and the run mean the energy sum over the duration sum."""
    t, columns = two_cycles()
    columns["tether_winch.reel_speed"] = 4.0 - 0.2 * t  # reels in after t = 20 s
    s = cycle_summary(t, columns)

    def energy(t0: float, t1: float) -> float:
        return 1000.0 * (4.0 * (t1 - t0) - 0.1 * (t1 ** 2 - t0 ** 2))

    first, second = s["cycles"]
    assert first["energy_J"] == pytest.approx(energy(2.0, 19.0))
    assert second["energy_J"] == pytest.approx(energy(19.0, 36.0)) and second["energy_J"] < 0
    assert second["mean_power_W"] == pytest.approx(energy(19.0, 36.0) / 17.0)
    assert s["mean_cycle_power_W"] == pytest.approx(energy(2.0, 36.0) / 34.0)


def test_threshold_ratios_refer_to_the_traction_set_point_and_the_warning_time() -> None:
    """F_ref = the run's largest set point (1030 N); the warning ratio stops 0.2 s before
    the first sample above 2 kN (t = 30 s, cycle 2)."""
    t, columns = two_cycles()
    force = columns["tether_winch.force_ground"]
    force[[290, 298, 299, 300]] = [1200.0, 1500.0, 1900.0, 2100.0]  # t = 29, 29.8, 29.9, 30 s
    first, second = cycle_summary(t, columns)["cycles"]
    assert first["peak_force_ratio"] == pytest.approx(1000.0 / 1030.0)
    assert first["warning_force_ratio"] is None
    assert second["peak_force_ratio"] == pytest.approx(2100.0 / 1030.0)
    assert second["warning_force_ratio"] == pytest.approx(1500.0 / 1030.0)
    force[290:300] = 2500.0  # above 2 kN from t = 29 s: the upset starts earlier
    assert cycle_summary(t, columns)["cycles"][1]["warning_force_ratio"] == pytest.approx(
        1000.0 / 1030.0)


def test_upset_is_the_first_sample_above_the_rupture_force() -> None:
    t = np.arange(51) * DT
    force = np.full(t.size, 1500.0)
    force[10] = RUPTURE_FORCE  # at the threshold: not above it
    force[30], force[35] = 2500.0, 2600.0
    s = cycle_summary(t, {"tether_winch.force_ground": force})
    assert RUPTURE_FORCE == 2000.0
    assert s["upset"] is True and s["first_upset_time_s"] == pytest.approx(3.0)
    assert s["max_tether_force_N"] == pytest.approx(2600.0)
    force[30] = force[35] = 1999.0
    s = cycle_summary(t, {"tether_winch.force_ground": force})
    assert s["upset"] is False and s["first_upset_time_s"] is None


def test_rupture_is_decided_by_the_force_at_the_aircraft_not_at_the_ground() -> None:
    """F_t is the force at the kite end (paper); the ground tension is only reported beside it.

    The two cycles hold 1000 N at the ground; the kite end carries the tether's weight on top
    and, in cycle 2 at t = 30 s, a peak above 2 kN that the ground never sees.
    """
    t, columns = two_cycles()
    kite = np.full(t.size, 1050.0)
    kite[300] = 2050.0
    columns["tether_winch.force_kite"] = kite
    s = cycle_summary(t, columns)
    assert s["upset"] is True and s["first_upset_time_s"] == pytest.approx(30.0)
    assert s["max_tether_force_N"] == 2050.0 and s["max_ground_force_N"] == 1000.0
    first, second = s["cycles"]
    assert first["max_tether_force_N"] == 1050.0 and second["max_tether_force_N"] == 2050.0
    assert second["max_ground_force_N"] == 1000.0
    assert second["peak_force_ratio"] == pytest.approx(2050.0 / 1030.0)
    # the winch's tracking error and the power stay on the ground tension
    assert second["rms_force_error_traction_N"] == pytest.approx(30.0)
    assert second["energy_J"] == pytest.approx(1000.0 * 2.0 * second["duration_s"])
    kite[300] = 1900.0
    columns["tether_winch.force_ground"][300] = 2100.0  # a ground peak alone is no rupture
    assert cycle_summary(t, columns)["upset"] is False


def test_a_study_sample_is_one_pumping_cycle_and_g_is_its_kite_end_peak() -> None:
    """``paper``: the run ends at the end of its first retraction; g = max F_t over it."""
    from kiteguard.analysis.runs.executors import AWEModel
    from kiteguard.analysis.runs.outcomes import Sample

    scenario = load_scenario("paper")
    assert scenario.upset == Upset("tether_winch.force_kite", RUPTURE_FORCE)
    result = System(scenario, execution="in_process", observers=awe_observers()).run(seed=3)
    s = result.summary
    assert s["end_reason"] == "stop_when" and s["cycles_completed"] == 1
    (cycle,) = s["cycles"]
    assert cycle["end_time_s"] == pytest.approx(result.time[-1])  # the run ends with its cycle
    count = result.signal("controller.cycle_count")
    assert count[-1] == 1 and np.all(count[:-1] == 0)
    outcome = AWEModel("paper").build()(Sample(seed=3))
    assert outcome.g == result.signal("tether_winch.force_kite").max() == s["max_tether_force_N"]
    assert outcome.g > result.signal("tether_winch.force_ground").max()  # weight on top


def test_fields_whose_signals_are_missing_are_left_out() -> None:
    t, columns = two_cycles()
    plant_free = {k: v for k, v in columns.items() if k.startswith(("controller.", "noise."))
                  and not k.endswith(".path_error")}
    s = cycle_summary(t, plant_free)
    assert s["cycles_completed"] == 2
    assert {"energy_J", "mean_power_W", "max_tether_force_N", "rms_force_error_traction_N",
            "rms_path_error_traction_m", "min_altitude_m"}.isdisjoint(s["cycles"][0])
    assert s["cycles"][0]["duration_s"] == pytest.approx(17.0)
    assert {"mean_cycle_power_W", "upset", "first_upset_time_s", "max_tether_force_N",
            "min_airspeed_m_s", "alpha_min_rad", "alpha_max_rad", "min_altitude_m"}.isdisjoint(s)
    no_mode = {k: v for k, v in columns.items() if not k.endswith(".flight_mode")}
    s = cycle_summary(t, no_mode)
    assert s["cycles_completed"] == 2 and "cycles" not in s and "mean_cycle_power_W" not in s
    assert cycle_summary(t, {}) == {"crashed": False, "crash_reason": None}
    empty = cycle_summary(np.zeros(0), {k: v[:0] for k, v in columns.items()})
    assert empty["cycles_completed"] == 0 and empty["cycles"] == []
    assert empty["mean_cycle_power_W"] is None and empty["max_tether_force_N"] is None
    json.dumps(empty, allow_nan=False)


def test_no_completed_cycle_gives_a_null_mean_power_and_nan_becomes_null() -> None:
    t, columns = two_cycles()
    columns["controller.cycle_count"] = np.zeros(t.size)
    columns["aircraft.airspeed"] = np.full(t.size, np.nan)
    s = cycle_summary(t, columns)
    assert s["cycles_completed"] == 0 and s["cycles"] == [] and s["mean_cycle_power_W"] is None
    assert s["min_airspeed_m_s"] is None
    json.dumps(s, allow_nan=False)


GROUND = ("scenarios/default.yaml: component 'aircraft', t = 11.55 s: fmi2DoStep returned "
          "fmi2Discard; FMU says: aircraft at t = 11.55 s: crashed: altitude -0.19 m is below "
          "the ground")


def test_crash_from_a_ground_contact_error_or_a_logged_altitude_at_zero() -> None:
    t, columns = two_cycles()
    assert cycle_summary(t, columns, GROUND) == {**cycle_summary(t, columns), "crashed": True,
                                                 "crash_reason": GROUND}
    third_party = "x.yaml: component 'aircraft', t = 3 s: fmi2DoStep returned fmi2Discard"
    assert cycle_summary(t, columns, third_party)["crashed"] is True
    other = ("x.yaml: component 'wind', variable 'wind_O_x', t = 0 s: output is nan "
             "(not finite)")
    discard_elsewhere = "x.yaml: component 'controller', t = 3 s: fmi2DoStep returned fmi2Discard"
    for error in (other, discard_elsewhere):
        s = cycle_summary(t, columns, error)
        assert s["crashed"] is False and s["crash_reason"] is None
    columns["aircraft.position_O_z"][300:] = 0.0  # on the ground from t = 30 s
    s = cycle_summary(t, columns)
    assert s["crashed"] is True and "t = 30 s" in s["crash_reason"]


def test_nominal_run_summary_has_the_cycle_fields(tmp_path: Path, fmu_dir: Path) -> None:
    result = run_scenario("nominal", tmp_path, seed=1, fmu_dir=fmu_dir,
                          overrides=["stop_time=3.0"], observers=awe_observers())
    written = json.loads((tmp_path / "summary.json").read_text())
    for key in ("cycles_completed", "cycles", "mean_cycle_power_W", "crashed", "crash_reason",
                "upset", "first_upset_time_s", "max_tether_force_N", "min_airspeed_m_s",
                "alpha_min_rad", "alpha_max_rad", "min_altitude_m"):
        assert key in written and written[key] == result.summary[key]
    json.dumps(result.summary, allow_nan=False)
    s = result.summary
    # 3 s into the transition: no cycle completed yet.
    assert s["cycles_completed"] == 0 and s["cycles"] == [] and s["mean_cycle_power_W"] is None
    assert s["crashed"] is False and s["upset"] is False
    # F_t is the force at the aircraft (the paper's); the ground tension is reported beside
    assert s["max_tether_force_N"] == result.signal("tether_winch.force_kite").max()
    assert s["max_ground_force_N"] == result.signal("tether_winch.force_ground").max()
    assert s["min_altitude_m"] == -result.signal("aircraft.position_O_z").max()
    assert 200 < s["min_altitude_m"] < 300 and 15 < s["min_airspeed_m_s"] < 40
    assert s["alpha_min_rad"] == result.signal("aircraft.alpha").min() < s["alpha_max_rad"]


def test_a_run_ending_on_the_ground_is_a_crash(fmu_dir: Path) -> None:
    """A kite without lift falls: the summary of the failed run says crashed, with its error."""
    system = System(load_scenario("nominal", ["components.aircraft.parameters.rho=0.0",
                                              "stop_time=60"]), fmu_dir,
                    observers=awe_observers())
    s = system.run(seed=1).summary
    assert s["status"] == "error"
    assert s["crashed"] is True and s["crash_reason"] == s["error"]
    assert 0 < s["min_altitude_m"] < 5  # the last logged row, just above the ground
    json.dumps(s, allow_nan=False)
