"""The AWE layer: what the generic master is given to run kiteguard's AWE scenarios.

The master (``orchestrator/``) knows slaves, plan, observers, manipulators and scenarios,
nothing of pumping cycles or tethers; whoever builds a
:class:`~kiteguard.orchestrator.master.System` for an AWE scenario passes it
:func:`awe_observers` (the generic NaN check and the :class:`PumpingCycleMetrics`), and a study
of a scenario without an ``upset`` key counts :data:`TETHER_RUPTURE`.

The :class:`PumpingCycleMetrics` observer adds :func:`cycle_summary` to a run's summary
(also to a failed run's, from the rows logged up to the failure). Signals are found by
variable name, whatever the component is called: the column ``"<component>.<variable>"``
whose variable part is ``flight_mode``, ``cycle_count``, ``tether_force_set``,
``path_error`` (controller), ``force_kite``, ``force_ground``, ``reel_speed`` (tether_winch),
``position_O_z``, ``airspeed``, ``alpha`` (aircraft). A field whose signals were not
logged is left out; nothing raises.

Definitions (``t_i`` the logged times, all quantities SI):

- The tether force F_t is the paper's: the force at the aircraft, ``force_kite`` (its
  magnitude). A tether component that does not log it falls back on ``force_ground``.
  The ground tension, which the winch controller tracks, gives the power and the
  traction force error; its peaks are reported beside F_t's (``max_ground_force_N``).
- Mechanical power ``P = force_ground * reel_speed`` (W, positive while reeling out
  under load), integrated with the trapezoid rule over the logged rows, so energies are
  as fine as the logging interval.
- A cycle is completed when ``cycle_count`` rises (the controller counts at the end of
  each retraction, where the transition to the next traction phase starts). Its
  *boundary sample* is the first logged row with the new count. Cycle 1 spans from the
  first logged sample after the launch (``flight_mode != 0``) before the first rise (the
  first row if there is none) to the first boundary sample; cycle k > 1 spans from the
  (k-1)-th to the k-th boundary sample.
  Consecutive cycles share their boundary sample, so their energies add up to the
  integral over their whole span. A cycle still under way at the end is not listed.
- Per cycle, ``energy_J``, ``max_tether_force_N`` and ``min_altitude_m`` use the closed
  span; so do the threshold predictor's figures: ``peak_force_ratio`` is the largest
  ``F_t / F_ref`` over the rows flown on the figure of eight (modes 1, 2, 4, where the
  monitor watches) with F_ref the largest set point of the run (the traction set point,
  the monitor's ``force_set_traction``), so the paper's rule F_t > F_t,set (1 + q) fires
  in the cycle iff it exceeds 1 + q; ``warning_force_ratio``
  is the same maximum over the rows up to :data:`REACTION_SHIFT` before the cycle's first
  sample above :data:`RUPTURE_FORCE` (None in a cycle without one), so the rule warns in
  time iff it exceeds 1 + q. The traction RMS values use the traction rows of the
  half-open span (the end sample is the next cycle's first traction row); the phase
  durations hold each row's flight mode until the next row, so they add up to
  ``duration_s``.
- ``alarm``, ``first_alarm_time_s``: a monitor's ``upset_flag`` was set (the predictor
  in the loop raised an alarm) after any step, which :class:`MonitorView` sees between
  the logged rows too, and the first logged row with it set.
- ``watched_force_peak_N`` (:class:`MonitorView`): the largest F_t after any step that
  started on the figure of eight, the pairs a threshold monitor judges at its own steps:
  such a monitor alarms in the run iff this peak breaks its rule, which is what step C's
  shortcut for threshold predictors reads off a run flown without one.
- ``upset_score_peak`` (:class:`MonitorView`, runs with a monitor): the largest
  ``upset_score`` after any step; with a monitor in shadow mode (it never raises its
  flag), the predictor would have alarmed in the run iff it is positive, which is what
  step C's shortcut for the SVM reads off the baseline flights.
- ``crashed``: the run stopped with a ground-contact error (the aircraft's ``fmi2DoStep``
  returned ``fmi2Discard``, or the FMU says "below the ground"), or a logged altitude
  ``-position_O_z`` is at or below 0 m.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from kiteguard.fmus.common.vehicle import (
    FIGURE_OF_EIGHT_MODES,
    LAUNCH,
    RETRACTION,
    RUPTURE_FORCE,
    TO_RETRACTION,
    TO_TRACTION,
    TRACTION,
)
from kiteguard.orchestrator.observers import StepPeaks, standard_observers
from kiteguard.orchestrator.upset import Upset

if TYPE_CHECKING:
    from kiteguard.orchestrator.scenario import Scenario

REACTION_SHIFT = 0.2
"""Delta T_r (s) of the paper: a predictor must flag an upset at least this long before
the first sample above :data:`RUPTURE_FORCE` to count as a warning (the reaction time the
avoidance manoeuvre needs; also the segmentation's default)."""

TETHER_RUPTURE = Upset("tether_winch.force_kite", RUPTURE_FORCE)
"""The upset a study counts when its scenario states none: the tether force at the aircraft
(the paper's F_t) above its rating."""

_TIME_TOL = 1e-9  # s: logged times are sums of steps, so 29.8 s may be logged as 29.8000...01
_GROUND_MESSAGE = "below the ground"  # the built-in aircraft's words on ground contact


def cycle_summary(times: np.ndarray, columns: Mapping[str, np.ndarray],
                  error: str | None = None) -> dict[str, Any]:
    """Pumping-cycle, upset and envelope fields of a run, as plain JSON-ready values.

    ``columns`` maps ``"<component>.<variable>"`` to one value per logged row at
    ``times`` (s); ``error`` is the run's error message (``None`` if it succeeded).
    """
    t = np.asarray(times, dtype=np.float64)
    signals = {name.rsplit(".", 1)[-1]: (name, np.asarray(values, dtype=np.float64))
               for name, values in reversed(list(columns.items()))}  # first match wins

    def get(variable: str) -> np.ndarray | None:
        return signals[variable][1] if variable in signals else None

    ground, reel, force_set = get("force_ground"), get("reel_speed"), get("tether_force_set")
    force = get("force_kite") if "force_kite" in signals else ground
    mode, count, path_error = get("flight_mode"), get("cycle_count"), get("path_error")
    z = get("position_O_z")
    altitude = None if z is None else -z
    power = None if ground is None or reel is None else ground * reel
    out: dict[str, Any] = {}

    if count is not None:
        counted = _finite(count)
        out["cycles_completed"] = int(round(counted[-1])) if counted.size else 0
        if mode is not None:
            ratio = None
            if force is not None and force_set is not None and _max(force_set) is not None:
                watched = np.isin(np.rint(mode), FIGURE_OF_EIGHT_MODES)
                ratio = np.where(watched, force / _max(force_set), np.nan)
            cycles = [_cycle(t, a, b, mode, power, force, ground, force_set, ratio,
                             path_error, altitude) for a, b in _cycle_bounds(count, mode)]
            out["cycles"] = cycles
            if power is not None:
                duration = sum(c["duration_s"] for c in cycles)
                energies = [c["energy_J"] for c in cycles]
                out["mean_cycle_power_W"] = (sum(energies) / duration if duration > 0
                                             and None not in energies else None)

    aircraft = next((signals[v][0].rsplit(".", 1)[0] for v in ("position_O_z", "airspeed")
                     if v in signals), "aircraft")
    out.update(_crash(t, altitude, error, aircraft))

    if force is not None:
        above = np.flatnonzero(force > RUPTURE_FORCE)
        out["upset"] = bool(above.size)
        out["first_upset_time_s"] = float(t[above[0]]) if above.size else None
        out["max_tether_force_N"] = _max(force)
    if ground is not None:
        out["max_ground_force_N"] = _max(ground)
    flag = get("upset_flag")
    if flag is not None:
        raised = np.flatnonzero(flag > 0.5)
        out["alarm"] = bool(raised.size)
        out["first_alarm_time_s"] = float(t[raised[0]]) if raised.size else None
    for key, values, reduce in (("min_airspeed_m_s", get("airspeed"), _min),
                                ("alpha_min_rad", get("alpha"), _min),
                                ("alpha_max_rad", get("alpha"), _max),
                                ("min_altitude_m", altitude, _min)):
        if values is not None:
            out[key] = reduce(values)
    return out


def _cycle_bounds(count: np.ndarray, mode: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) row indices of the completed cycles (see the module docstring)."""
    counts = np.rint(count)
    rises = (np.flatnonzero(counts[1:] > counts[:-1]) + 1).tolist()
    if not rises:
        return []
    flying = np.flatnonzero(np.rint(mode[:rises[0]]) != LAUNCH)
    starts = [int(flying[0]) if flying.size else 0] + rises[:-1]
    return list(zip(starts, rises, strict=True))


def _cycle(t: np.ndarray, a: int, b: int, mode: np.ndarray, power: np.ndarray | None,
           force: np.ndarray | None, ground: np.ndarray | None, force_set: np.ndarray | None,
           ratio: np.ndarray | None, path_error: np.ndarray | None,
           altitude: np.ndarray | None) -> dict[str, Any]:
    """The fields of the cycle from row ``a`` to boundary row ``b``."""
    span = slice(a, b + 1)
    duration = float(t[b] - t[a])
    held = np.rint(mode[a:b])  # each row's mode, held until the next row
    dt = np.diff(t[span])
    cycle: dict[str, Any] = {
        "start_time_s": float(t[a]), "end_time_s": float(t[b]), "duration_s": duration,
        "traction_duration_s": float(dt[held == TRACTION].sum()),
        "retraction_duration_s": float(dt[held == RETRACTION].sum()),
        "transition_duration_s": float(dt[(held == TO_RETRACTION) | (held == TO_TRACTION)]
                                       .sum()),
    }
    if power is not None:
        p = power[span]
        energy = _num(float(np.sum(0.5 * (p[1:] + p[:-1]) * dt)))
        cycle["energy_J"] = energy
        cycle["mean_power_W"] = (_num(energy / duration) if energy is not None and duration > 0
                                 else None)
    traction = held == TRACTION
    if ground is not None:
        cycle["max_ground_force_N"] = _max(ground[span])
        if force_set is not None:
            cycle["rms_force_error_traction_N"] = _rms((ground - force_set)[a:b][traction])
    if force is not None:
        cycle["max_tether_force_N"] = _max(force[span])
        if ratio is not None:
            cycle["peak_force_ratio"] = _max(ratio[span])
            above = np.flatnonzero(force[span] > RUPTURE_FORCE)
            warn = (t[span] <= t[a + above[0]] - REACTION_SHIFT + _TIME_TOL if above.size
                    else None)
            cycle["warning_force_ratio"] = (None if warn is None else
                                            _max(ratio[span][warn]) if warn.any() else None)
    if path_error is not None:
        cycle["rms_path_error_traction_m"] = _rms(path_error[a:b][traction])
    if altitude is not None:
        cycle["min_altitude_m"] = _min(altitude[span])
    return cycle


def _crash(t: np.ndarray, altitude: np.ndarray | None, error: str | None,
           aircraft: str) -> dict[str, Any]:
    """``crashed`` and ``crash_reason``: a ground-contact error, else altitude <= 0 logged."""
    if error is not None and (_GROUND_MESSAGE in error or (
            f"component '{aircraft}'" in error and "fmi2DoStep returned fmi2Discard" in error)):
        return {"crashed": True, "crash_reason": error}
    below = np.flatnonzero(altitude <= 0.0) if altitude is not None else np.zeros(0, int)
    if below.size:
        i = int(below[0])
        reason = f"altitude {altitude[i] + 0.0:.3g} m (at or below the ground) at t = {t[i]:.6g} s"
        return {"crashed": True, "crash_reason": reason}
    return {"crashed": False, "crash_reason": None}


def _num(x: float) -> float | None:
    """A plain float, or None for NaN/Inf (JSON has neither)."""
    return float(x) if np.isfinite(x) else None


def _finite(x: np.ndarray) -> np.ndarray:
    return x[np.isfinite(x)]


def _min(x: np.ndarray) -> float | None:
    x = _finite(x)
    return float(x.min()) if x.size else None


def _max(x: np.ndarray) -> float | None:
    x = _finite(x)
    return float(x.max()) if x.size else None


def _rms(x: np.ndarray) -> float | None:
    return _num(float(np.sqrt(np.mean(x * x)))) if x.size else None


class PumpingCycleMetrics:
    """Observer: the pumping-cycle, upset and envelope fields of :func:`cycle_summary`."""

    def attach(self, builder: Any) -> None:
        """Nothing to do while stepping: the fields come from the recorded rows."""

    def finish(self, result: Any) -> dict[str, Any]:
        columns = dict(zip(result.columns, result.data.T, strict=True))
        return cycle_summary(result.time, columns, result.summary["error"])


WATCHED_FORCE_PEAK = "watched_force_peak_N"
SCORE_PEAK = "upset_score_peak"
_FLAG_PEAK = "monitor_flag_peak"


class MonitorView(StepPeaks):
    """Observer: what the monitor sees at every step, not only at the logged rows.

    ``watched_force_peak_N`` is the largest F_t at the aircraft after a step that started
    in a figure-of-eight mode (the threshold monitor steps before the controller, so it
    judges F_t of its step with the mode of the step before); ``upset_score_peak`` the
    largest ``upset_score`` of a monitor after any step (a shadow monitor would have
    alarmed iff it is positive); ``alarm`` is whether a monitor's flag was set after any
    step (the controller latches its avoidance on one step's flag, which a logged row can
    miss).
    """

    def __init__(self) -> None:
        super().__init__({
            WATCHED_FORCE_PEAK: ("tether_winch.force_kite", "controller.flight_mode",
                                 FIGURE_OF_EIGHT_MODES),
            SCORE_PEAK: ("monitor.upset_score", None, ()),
            _FLAG_PEAK: ("monitor.upset_flag", None, ())})

    def finish(self, result: Any) -> dict[str, Any]:
        out = super().finish(result)
        if _FLAG_PEAK in out:
            flag = out.pop(_FLAG_PEAK)
            out["alarm"] = flag is not None and flag > 0.5
        return out


def awe_observers() -> list[Any]:
    """The observers of an AWE run besides the recorder: the NaN check, the cycle metrics
    and the monitor's view of every step (after the metrics: its ``alarm`` is the finer)."""
    return [*standard_observers(), PumpingCycleMetrics(), MonitorView()]


OMEGA_PARAMETER = "omega_0r"
"""The name of the controller's path-rotation bandwidth (rad/s; default
:data:`~kiteguard.fmus.common.vehicle.OMEGA_0R`), the setting the pipeline's sweep and power
stages vary. Each study of a scenario records it under this name, as a number, in its result
(``summary.json``, ``campaign.json``), so a later stage never reads it back from text."""
OMEGA_KEY = f"components.controller.parameters.{OMEGA_PARAMETER}"
"""The scenario override that sets omega_0r."""


def _controller_default(name: str) -> Any:
    """The default of a parameter of kiteguard's controller."""
    from kiteguard.fmus.common.parameters import defaults
    from kiteguard.fmus.controller.model import PumpingCycleController

    return defaults(PumpingCycleController.PARAMETERS)[name]


def controller_parameter(scenario: Scenario, name: str) -> Any:
    """A parameter of a loaded scenario's ``controller`` as it flies: the scenario's value
    (overrides applied), else the controller's default; None if there is no controller."""
    controller = scenario.components.get("controller")
    if controller is None:
        return None
    return controller.parameters.get(name, _controller_default(name))


def study_omega_0r(result: Mapping[str, Any]) -> float:
    """The omega_0r of a study's ``summary.json`` or ``campaign.json``: its field.

    The one fallback, for studies written before kiteguard recorded the field (the
    committed ``studies/omega_0r`` and ``studies/paper_project_reduced``): the last
    :data:`OMEGA_KEY` among the recorded overrides (a summary's ``problem.overrides``, a
    campaign's ``overrides``), else the controller's default, which is what such a study flew.
    """
    from kiteguard.orchestrator.scenario import parse_override

    if result.get(OMEGA_PARAMETER) is not None:
        return float(result[OMEGA_PARAMETER])
    overrides = (result.get("problem") or result).get("overrides") or []
    values = [value for parts, value in map(parse_override, overrides)
              if ".".join(parts) == OMEGA_KEY]
    return float(values[-1] if values else _controller_default(OMEGA_PARAMETER))
