"""The study report's rupture mechanism and the paper's figures it lacked.

Two parts of ``report.html`` (:mod:`.study_report`), from finished stage folders only:

- :func:`mechanism_section` reads ``mechanism/mechanism.json`` (the pipeline's
  ``mechanism`` stage, :mod:`.mechanism`): where the test ruptures happen, the winch
  bang-bang precursor, each predictor's lead time, and airspeed over alpha at the upsets
  and at random nominal traction samples with the separating line (paper Figs.
  va_over_alpha_upset / _noupset);
- :func:`case_traces_section` reads the case stage's two flights around the trigger
  (``case/case_traces.json``, :data:`..avoidance.case_figure.TRACES`): the winch acceleration
  (Figs. w_acc_without_pred / w_acc_with_pred), the reel speed (w_v_ro_*) and the wind
  speed along the mean wind direction around the trigger (v_w_x_rupture_zoom*).

A missing input reads "not run yet" and says how to make it.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from kiteguard.fmus.common.vehicle import REEL_ACCEL_LIMIT
from kiteguard.fmus.monitor.svm import wind_w
from kiteguard.orchestrator.upset import Upset

from ..avoidance.case_figure import FLAG, TRACES, read_traces, trigger_times
from ..avoidance.ranking import percent
from ..figures import figure, png
from ..runs.layout import StudyLayout
from .mechanism import (
    ACCEL,
    AT_LIMIT,
    BANG_BANG_SWITCHES,
    PAPER_AIRSPEED,
    REEL,
    limit_states,
    measure,
    misses_by_lead,
)
from .study_report import _beside, _g, _img, _json, _missing, _table

ROWS_SHOWN = 40  # upset runs listed in the page (all of them are in mechanism.md)
ZOOM = 5.0  # s either side of the trigger in the wind figure (the paper's zoom)
BEFORE, AFTER = 10.0, 4.0  # s shown before and after the trigger in the winch figures
HELD = 1.2  # s after the trigger: the paper's flag-to-unloaded time


def _how(text: str) -> str:
    return f"<p class='missing'>{html.escape(text)}</p>"


# ---- the mechanism -------------------------------------------------------------------------

def _va_alpha_figure(data: dict[str, Any]) -> bytes:
    """Airspeed over alpha: upsets (left), nominal traction samples (right), one line."""
    fig = figure(figsize=(10, 4), layout="constrained")
    axes = fig.subplots(1, 2, sharex=True, sharey=True)
    sets = ((axes[0], data["upset"], "C3", "at the upset"),
            (axes[1], data["nominal"], "C0", "nominal traction samples"))
    sep = data.get("separation")
    alphas = [a for _, d, _, _ in sets for a in d["alpha_deg"]]
    for ax, points, color, title in sets:
        ax.scatter(points["alpha_deg"], points["airspeed_m_s"], s=8, alpha=0.6, color=color)
        ax.set_title(f"{title} ({len(points['alpha_deg'])})", fontsize=9)
        ax.set_xlabel("alpha (deg)")
        ax.axhline(PAPER_AIRSPEED, color="k", lw=0.6, ls=":")
        ax.grid(alpha=0.3)
        if sep is not None and alphas and sep["w_airspeed_per_m_s"]:
            a = np.linspace(min(alphas), max(alphas), 2)
            ax.plot(a, -(sep["w_alpha_per_deg"] * a + sep["b"]) / sep["w_airspeed_per_m_s"],
                    "r-", lw=1.2)
    axes[0].set_ylabel("airspeed (m/s)")
    return png(fig)


def _lead_table(lead: dict[str, Any]) -> str:
    if not lead.get("predictors"):
        return _how(f"Lead times: not available: {lead.get('reason', 'no evaluation')}.")
    rows = [(p["predictor"], p["n"], p["n_no_alarm"], p["n_in_time"],
             _g(p["median_lead_time_s"]),
             _g(min((e["lead_time_s"] for e in p["ruptures"] if e["lead_time_s"] is not None),
                    default=None)))
            for p in lead["predictors"]]
    out = ("<h3>Lead times: upset minus the predictor's first alarm</h3>"
           + _table(("predictor", "ruptures", "no alarm", "warned ≥ 0.2 s ahead",
                     "median lead (s)", "shortest lead (s)"), rows))
    classes = lead.get("lead_classes")
    if classes:  # mechanism files written before the misses by lead time lack them
        out += ("<h3>Misses by lead time: missed / ruptures, by the upset minus the first "
                "alarm at the logged rows (s); \"alarm between rows\": set after a step but "
                "at no logged row</h3>"
                + _table(("predictor", *classes), [(p["predictor"], *misses_by_lead(p, classes))
                                                   for p in lead["predictors"]]))
    return out + (_how(lead["reason"] + ".") if lead.get("reason") else "")


def _mechanism_beside(result: dict[str, Any]) -> list[tuple[str, str, str, str]]:
    """The mechanism beside the paper's words, each difference a computed sentence."""
    s, med = result["summary"], result["summary"]["median"]
    n = s["n_measured"]
    modes = ", ".join(f"{k} {v}" for k, v in s["by_flight_mode"].items())
    traction = s["by_flight_mode"].get("traction", 0)
    rows = [("flight mode at the upset", modes, "traction",
             f"{traction} of our {n} upsets happen in traction as the paper's do"
             + ("." if traction == n else
                f"; the other {n - traction} come in other modes, a mechanism the paper's "
                "system does not show."))]
    if s["bang_bang_share"] is not None:
        share = s["bang_bang_share"]
        rows.append((f"bang-bang precursor (≥ {BANG_BANG_SWITCHES} limit switches in the last "
                     f"{result['window_s']:g} s)",
                     f"{s['n_bang_bang']} of {n} ({percent(share, 0)})",
                     "the winch acceleration jumps between its limits with rising frequency "
                     "before the break",
                     f"Our winch spends a median {percent(med['accel_at_limit_share'], 0)} of the "
                     f"last {result['window_s']:g} s at a limit and switches a median "
                     f"{_g(med['limit_switches'])} times, so "
                     + ("the paper's precursor is ours too." if share >= 0.5 else
                        "most of our ruptures come without the paper's bang-bang precursor: "
                        f"F_t rises a median {_g(med['force_rise_2s_N'])} N in those "
                        f"{result['window_s']:g} s instead.")))
    above = s.get("airspeed_above_paper_share")
    if above is not None:
        rows.append(("airspeed at the upset", f"median {_g(med['airspeed_at_upset_m_s'])} m/s, "
                     f"{percent(above, 0)} above {PAPER_AIRSPEED:g} m/s",
                     f"an upset is likely above {PAPER_AIRSPEED:g} m/s whatever alpha",
                     f"{percent(above, 0)} of our upsets happen above {PAPER_AIRSPEED:g} m/s, at "
                     f"a median alpha of {_g(med['alpha_at_upset_deg'])} deg."))
    rows += _lead_beside(result["lead_times"])
    sep = result["airspeed_alpha"].get("separation")
    if sep is not None:
        rows.append(("linear separation in (alpha, airspeed)", f"MCC {sep['mcc']:.2f}, "
                     f"accuracy {100 * sep['accuracy']:.0f} %", "a linear boundary, no score",
                     f"The line separates our {sep['n_upset']} upsets from {sep['n_nominal']} "
                     f"nominal samples with a training MCC of {sep['mcc']:.2f}; the paper "
                     "shows its line without a score, so only ours is a number."))
    return rows


def _lead_beside(lead: dict[str, Any]) -> list[tuple[str, str, str, str]]:
    """The predictor that warns most ruptures in time: are its misses late warnings?"""
    timed = [p for p in lead.get("predictors") or () if p.get("n_missed") is not None]
    if not timed:
        return []
    p = max(timed, key=lambda p: (p["n_in_time"], -p["n_missed"]))
    late = p["n"] - p["n_in_time"]
    why = (f"{p['predictor']} warns {p['n_in_time']} of our {p['n']} ruptures at least 0.2 s "
           f"ahead (median lead {_g(p['median_lead_time_s'])} s) and misses {p['n_missed']}")
    why += (f": {p['n_missed'] - late} of the ruptures it warned in time are still not "
            "prevented, so the avoidance does not unload the tether fast enough."
            if p["n_missed"] > late else
            ", no more than it warned late, so its misses are late warnings.")
    return [("lead time before the upset", f"{p['predictor']}: median "
             f"{_g(p['median_lead_time_s'])} s, {p['n_in_time']} of {p['n']} ≥ 0.2 s ahead",
             "Delta T_r = 0.2 s is enough: F_set + 8 % prevents every rupture", why)]


def mechanism_section(d: Path) -> str:
    """The mechanism stage: summary, rows, lead times, airspeed over alpha, the paper's."""
    parts = ["<h2 id='mechanism'>Step C: the rupture mechanism</h2>"]
    path = StudyLayout(d).mechanism.mechanism_json
    result = _json(path)
    if result is None:
        return "\n".join(parts + [
            _missing("the rupture mechanism", f"{path.parent.name}/{path.name}"),
            _how("Made by the pipeline's mechanism stage (the same kiteguard study command "
                 "continues with it), or by hand from the raw data the study keeps "
                 "(records.jsonl, theta/, csv/): kiteguard mechanism DIR/test_ss --out "
                 "DIR/mechanism --fly --nominal DIR/train_ss. A committed study without its "
                 "raw data cannot make it.")])
    s = result["summary"]
    parts.append(f"<p>{s['n_upset_runs']} upset runs of <code>"
                 f"{html.escape(Path(result['study']).name)}</code>, {s['n_measured']} measured "
                 f"({s['n_without_data']} without data). Precursors over the "
                 f"{result['window_s']:g} s before the upset; at the limit: |a| ≥ "
                 f"{result['at_limit']:g} × {result['accel_limit_m_s2']:g} m/s².</p>")
    med = s["median"]
    parts.append(_table(("quantity", "median"), [(k, _g(v)) for k, v in med.items()],
                        left=(0,)))
    rows = [r for r in result["rows"] if "t_upset_s" in r][:ROWS_SHOWN]
    parts.append(_table(
        ("id", "g (N)", "t upset (s)", "in cycle (s)", "mode", "F_t rise 2 s (N)",
         "at accel limit", "limit switches", "reel speed at peak (m/s)",
         "airspeed at peak (m/s)", "alpha at peak (deg)"),
        [(r["id"], f"{r['g']:.0f}", _g(r["t_upset_s"], 4), _g(r["t_in_cycle_s"]),
          r["flight_mode_name"], _g(r["force_rise_2s_N"]), percent(r["accel_at_limit_share"], 0),
          _g(r["limit_switches"]), _g(r["reel_speed_at_peak_m_s"]),
          _g(r["airspeed_at_peak_m_s"]), _g(r["alpha_at_peak_deg"])) for r in rows],
        left=(4,)))
    if len(result["rows"]) > len(rows):
        parts.append(f"<p>The first {len(rows)} of {len(result['rows'])} rows; all of them "
                     "are in <code>mechanism/mechanism.md</code>.</p>")
    parts.append(_lead_table(result["lead_times"]))
    parts.append("<h3>Airspeed over alpha (Figs. va_over_alpha_upset / _noupset)</h3>")
    data = result["airspeed_alpha"]
    sep = data.get("separation")
    if sep is None:
        parts.append(_how("No separating line: it needs upsets and nominal runs with their "
                          "data kept (the training study keeps every run; kiteguard "
                          "mechanism --nominal STUDY)."))
    else:
        caption = (f"Red: {sep['classifier']}, {sep['w_airspeed_per_m_s']:.4g} v_a + "
                   f"{sep['w_alpha_per_deg']:.4g} alpha_deg + {sep['b']:.4g} = 0 (upset above); "
                   f"training accuracy {sep['accuracy']:.3f}, balanced "
                   f"{sep['balanced_accuracy']:.3f}, MCC {sep['mcc']:.3f}. Nominal: one random "
                   f"traction sample of each of {len(data['nominal']['alpha_deg'])} nominal runs "
                   f"(seed {data['nominal']['seed']}). Dotted: {PAPER_AIRSPEED:g} m/s.")
        parts.append(_img(_va_alpha_figure(data), "airspeed over alpha", caption))
    parts.append(_beside(_mechanism_beside(result)))
    return "\n".join(parts)


# ---- the case stage's two flights ----------------------------------------------------------

Trace = dict[str, np.ndarray]


def _trigger(flights: dict[str, Trace], upset: Upset) -> tuple[float | None, float | None]:
    """The upset time of the flight without avoidance and the first alarm of the one with."""
    without, with_ = flights["without"], flights["with"]
    return trigger_times(upset, without["time"], without.get(upset.signal), with_["time"],
                         with_.get(FLAG))


def _pair_figure(flights: dict[str, Trace], value: Callable[[Trace], np.ndarray], label: str,
                 span: tuple[float, float], marks: tuple[float | None, float | None],
                 limits: Sequence[float] = ()) -> bytes:
    """Without (left) and with avoidance (right) of one signal over ``span``: the upset
    dashed orange, the trigger dashed green (the paper's marks)."""
    fig = figure(figsize=(10, 3.2), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for ax, key, title in ((axes[0], "without", "without avoidance"),
                           (axes[1], "with", "with avoidance")):
        run = flights[key]
        shown = (run["time"] >= span[0]) & (run["time"] <= span[1])
        ax.plot(run["time"][shown], value(run)[shown], color="C0", lw=1.0)
        for level in limits:
            ax.axhline(level, color="k", lw=0.6, ls=":")
        for t, color in zip(marks, ("C1", "C2"), strict=True):
            if t is not None:
                ax.axvline(t, color=color, lw=1.0, ls="--")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(label)
    return png(fig)


def _wind_x(run: Trace) -> np.ndarray:
    """Wind speed along the mean wind direction (x_W), the monitor's own rotation."""
    return wind_w(*(run[f"wind.wind_O_{k}"] for k in "xyz"), run["wind.wind_direction"])[0]


def _case_beside(flights: dict[str, Trace], upset: Upset, t_upset: float | None,
                 t_alarm: float | None) -> list[tuple[str, str, str, str]]:
    rows = []
    row = measure(flights["without"], upset)
    if row is not None and row["limit_switches"] is not None:
        rows.append(("winch acceleration before the rupture",
                     f"{row['limit_switches']} limit switches, "
                     f"{percent(row['accel_at_limit_share'], 0)} at a limit in the last 2 s",
                     "saturates, then jumps between the limits with rising frequency",
                     f"In the 2 s before this rupture our winch switches "
                     f"{row['limit_switches']} times between its limits, "
                     + ("the paper's bang-bang." if row["bang_bang"] else
                        f"fewer than the {BANG_BANG_SWITCHES} that make the paper's bang-bang, "
                        f"while F_t rises {row['force_rise_2s_N']:.0f} N.")))
    with_ = flights["with"]
    if t_alarm is not None and ACCEL in with_:
        held = (with_["time"] >= t_alarm) & (with_["time"] <= t_alarm + HELD)
        upper = float(np.mean(limit_states(with_[ACCEL][held]) > 0))
        rows.append((f"winch acceleration in the {HELD:g} s after the trigger",
                     f"{percent(upper, 0)} at the upper limit", "stays at the upper limit",
                     f"With the avoidance our winch is at its upper limit (|a| ≥ {AT_LIMIT:g} "
                     f"of the limit) {percent(upper, 0)} of the first {HELD:g} s, "
                     + ("as the paper's stays." if upper >= 0.9 else
                        "where the paper's stays there throughout.")))
    t_ref = t_alarm if t_alarm is not None else t_upset
    if t_ref is not None:
        means = []
        for lo, hi in ((t_ref - ZOOM, t_ref), (t_ref, t_ref + ZOOM)):
            run = flights["without"]
            span = (run["time"] >= lo) & (run["time"] < hi)
            means.append(float(np.mean(_wind_x(run)[span])) if span.any() else math.nan)
        rows.append(("wind speed around the trigger", f"{means[0]:.2f} → {means[1]:.2f} m/s "
                     f"(mean of {ZOOM:g} s before → after)", "no visible change",
                     f"The mean wind along x_W changes by {means[1] - means[0]:+.2f} m/s across "
                     "the trigger in the flight without avoidance, so here too the wind alone "
                     "does not announce the rupture." if abs(means[1] - means[0]) < 1.0 else
                     f"The mean wind along x_W changes by {means[1] - means[0]:+.2f} m/s across "
                     "the trigger, a gust the paper's case does not show."))
    return rows


def case_traces_section(d: Path, upset: Upset) -> str:
    """Figs. w_acc_*, w_v_ro_*, v_w_x_rupture_zoom* from the case stage's two flights."""
    parts = ["<h3>Winch and wind, without and with the avoidance (Figs. w_acc_*, w_v_ro_*, "
             "v_w_x_rupture_zoom*)</h3>"]
    path = StudyLayout(d).case.root / TRACES
    if not path.is_file():
        return "\n".join(parts + [
            _missing("the case flights' signals", f"case/{TRACES}"),
            _how("The case stage keeps them since the mechanism work; remove case/ and run the "
                 "same kiteguard study command to fly the case again (it needs the "
                 "evaluation's journals, evaluate/*/fn/records.jsonl).")])
    flights = read_traces(path)
    t_upset, t_alarm = _trigger(flights, upset)
    t_ref = t_alarm if t_alarm is not None else t_upset
    if t_ref is None:
        return "\n".join(parts + [_how("Neither an upset nor an alarm in the case flights: "
                                       "nothing to show around a trigger.")])
    marks = (t_upset, t_alarm)
    span = (t_ref - BEFORE, max(t_ref, t_upset or t_ref) + AFTER)
    if ACCEL in flights["without"]:
        parts.append(_img(_pair_figure(flights, lambda r: r[ACCEL], "winch acceleration (m/s²)",
                                       span, marks, (REEL_ACCEL_LIMIT, -REEL_ACCEL_LIMIT)),
                          "winch acceleration",
                          "Winch acceleration (Figs. w_acc_without_pred, w_acc_with_pred): the "
                          "upset without avoidance dashed orange, the trigger dashed green, "
                          "the limits dotted."))
    else:
        parts.append(_how(f"No {ACCEL} in the case flights (kept before it was a kept signal)."))
    parts.append(_img(_pair_figure(flights, lambda r: r[REEL], "reel speed (m/s)", span, marks),
                      "reel speed", "Reel-out speed (Figs. w_v_ro_without_pred, "
                                    "w_v_ro_with_pred)."))
    parts.append(_img(_pair_figure(flights, _wind_x, "wind along x_W (m/s)",
                                   (t_ref - ZOOM, t_ref + ZOOM), marks),
                      "wind speed around the trigger",
                      f"Wind speed along the mean wind direction, {ZOOM:g} s either side of the "
                      "trigger (Figs. v_w_x_rupture_zoom_noavoid, v_w_x_rupture_zoom)."))
    parts.append(_beside(_case_beside(flights, upset, t_upset, t_alarm)))
    return "\n".join(parts)
