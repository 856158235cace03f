"""The rupture mechanism, measured: one row per upset run of a study, and what they share.

``kiteguard mechanism STUDY [--evaluation EVAL] [--nominal STUDY2] [--fly]`` writes
``mechanism.json`` and ``mechanism.md`` (into STUDY, or ``--out``). The paper names two
precursors of a tether rupture (Results): the winch acceleration "jumps between the
maximum and the minimum acceleration limit with increasing frequency" before the break
(Figs. w_acc_without_pred, w_v_ro_without_pred), and an airspeed above 37 m/s
(Fig. va_over_alpha_upset). This module measures both on our upset runs instead of
assuming them.

Per upset run (status ok, g at or above the study's threshold: the ruptures
:func:`..avoidance.evaluate.test_ruptures` replays), from its kept data (``--keep-csv failures``):

- the upset: its first sample (the study's :class:`~kiteguard.orchestrator.upset.Upset`,
  the severity at or above the threshold, the record's own rule), the time in the
  pumping cycle (since the last ``cycle_count`` rise, or the first sample after the
  launch) and in the flight mode, the flight mode then;
- over the :data:`WINDOW` before it, ``[t_u - 2 s, t_u]``: the rise of F_t
  (``force_kite`` at the upset minus 2 s before), the share of samples with the winch
  acceleration at a limit (``|a| >= 0.98 REEL_ACCEL_LIMIT``) and the number of switches
  between the upper and the lower limit (a sample between the limits does not end a
  stay at one); :data:`BANG_BANG_SWITCHES` or more is the paper's bang-bang precursor;
- at the run's peak of F_t (the run's g for the default upset): its time, F_t, the reel
  speed, the airspeed and alpha; the airspeed and alpha at the upset too.

Beside the rows: a summary (counts by flight mode, medians, the bang-bang share); where
an evaluation of this study exists, each predictor's lead time per rupture (the upset
time minus the first alarm of the flight with the predictor: before its first alarm a
predictor changes nothing, so both times lie on the same trajectory); and the airspeed
and alpha of seeded random traction samples of nominal runs, with a linear classifier
(logistic regression, balanced class weights) that separates them from the upsets
(Figs. va_over_alpha_upset / _noupset). A run whose data were not kept has a row with
its id and g only; ``--fly`` flies those again from their stored theta (bit for bit the
study's run) and keeps their data under ``OUT/mechanism_runs``.
"""

from __future__ import annotations

import bisect
import gzip
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from kiteguard.fmus.common.vehicle import (
    LAUNCH,
    REEL_ACCEL_LIMIT,
    RETRACTION,
    TO_RETRACTION,
    TO_TRACTION,
    TRACTION,
)
from kiteguard.orchestrator.upset import Upset

from ..awe import REACTION_SHIFT
from ..prediction.segmentation import read_csv, study_upset
from ..runs.execution import DEFAULT_EXECUTION, ExecutionOptions
from ..runs.layout import StudyLayout, relative_path
from ..runs.outcomes import OK
from ..runs.runner import StudyError, read_records, write_json

FORCE = "tether_winch.force_kite"
ACCEL = "tether_winch.winch_acceleration"
REEL = "tether_winch.reel_speed"
AIRSPEED = "aircraft.airspeed"
ALPHA = "aircraft.alpha"
MODE = "controller.flight_mode"
COUNT = "controller.cycle_count"
SIGNALS = (FORCE, ACCEL, REEL, AIRSPEED, ALPHA, MODE, COUNT)
"""What a row is measured from (all in :data:`~kiteguard.analysis.runs.rundata.KEPT_SIGNALS`)."""

WINDOW = 2.0  # s before the upset the precursors are measured over
AT_LIMIT = 0.98  # |a| at or above this share of REEL_ACCEL_LIMIT is "at the limit"
BANG_BANG_SWITCHES = 2  # limit switches in the window that make a bang-bang precursor
PAPER_AIRSPEED = 37.0  # m/s: above it the paper finds an upset likely whatever alpha
N_NOMINAL = 500  # nominal runs sampled (one traction sample each) for the airspeed-alpha plane
MODE_NAMES = {LAUNCH: "launch", TRACTION: "traction", TO_RETRACTION: "to retraction",
              RETRACTION: "retraction", TO_TRACTION: "to traction"}
MECHANISM_MD = "mechanism.md"  # beside the layout's mechanism.json
FLOWN = "mechanism_runs"  # the journal of the runs flown again (--fly)
_TOL = 1e-9  # s: logged times are sums of steps

MEASURED = ("t_upset_s", "t_in_cycle_s", "t_in_mode_s", "force_rise_2s_N",
            "accel_at_limit_share", "limit_switches", "peak_force_N", "reel_speed_at_peak_m_s",
            "airspeed_at_peak_m_s", "alpha_at_peak_deg", "airspeed_at_upset_m_s",
            "alpha_at_upset_deg")
"""The numeric fields of a row, in the order the summary and the markdown give them."""


def limit_states(accel: np.ndarray, limit: float = REEL_ACCEL_LIMIT) -> np.ndarray:
    """Per sample +1 at the upper limit, -1 at the lower, 0 between (``|a| < 0.98 limit``)."""
    a = np.asarray(accel, dtype=float)
    return np.where(a >= AT_LIMIT * limit, 1, np.where(a <= -AT_LIMIT * limit, -1, 0))


def limit_switches(states: np.ndarray) -> int:
    """Switches between the upper and the lower limit: sign changes of the nonzero states."""
    at = np.asarray(states)[np.asarray(states) != 0]
    return int(np.count_nonzero(at[1:] != at[:-1]))


def _at(values: np.ndarray | None, i: int) -> float | None:
    return None if values is None else float(values[i])


def _deg(values: np.ndarray | None, i: int) -> float | None:
    return None if values is None else math.degrees(float(values[i]))


def measure(cols: Mapping[str, np.ndarray], upset: Upset) -> dict[str, Any] | None:
    """The mechanism fields of one run's columns (``time`` and :data:`SIGNALS`); None if the
    run holds no upset. A signal the data lack leaves its fields None."""
    t = np.asarray(cols["time"], dtype=float)
    iu = next(iter(np.flatnonzero(upset.severity(t, cols[upset.signal]) >= upset.threshold)),
              None)
    if iu is None:
        return None
    iu = int(iu)
    get = {name: (np.asarray(cols[name], dtype=float) if name in cols else None)
           for name in SIGNALS}
    t_u = float(t[iu])
    i0 = int(np.searchsorted(t, t_u - WINDOW - _TOL))
    row: dict[str, Any] = {"t_upset_s": t_u, "t_in_cycle_s": None, "t_in_mode_s": None,
                           "cycle": None, "flight_mode": None, "flight_mode_name": None}
    mode, count = get[MODE], get[COUNT]
    if mode is not None:
        m = np.rint(mode[:iu + 1]).astype(int)
        row["flight_mode"] = int(m[-1])
        row["flight_mode_name"] = MODE_NAMES.get(int(m[-1]), str(int(m[-1])))
        changed = np.flatnonzero(m[1:] != m[:-1])
        row["t_in_mode_s"] = t_u - float(t[changed[-1] + 1 if changed.size else 0])
        if count is not None:
            c = np.rint(count[:iu + 1])
            rises = np.flatnonzero(c[1:] > c[:-1])
            flying = np.flatnonzero(m != LAUNCH)
            start = rises[-1] + 1 if rises.size else (flying[0] if flying.size else 0)
            row["t_in_cycle_s"] = t_u - float(t[start])
            row["cycle"] = int(c[-1])
    force, accel = get[FORCE], get[ACCEL]
    row["force_at_upset_N"] = _at(force, iu)
    row["force_rise_2s_N"] = None if force is None else float(force[iu] - force[i0])
    if accel is None:
        row.update(accel_at_limit_share=None, limit_switches=None, bang_bang=None)
    else:
        states = limit_states(accel[i0:iu + 1])
        switches = limit_switches(states)
        row.update(accel_at_limit_share=float(np.mean(states != 0)), limit_switches=switches,
                   bang_bang=switches >= BANG_BANG_SWITCHES)
    ip = int(np.nanargmax(force)) if force is not None else iu
    row.update(peak_time_s=float(t[ip]), peak_force_N=_at(force, ip),
               reel_speed_at_peak_m_s=_at(get[REEL], ip),
               airspeed_at_peak_m_s=_at(get[AIRSPEED], ip),
               alpha_at_peak_deg=_deg(get[ALPHA], ip),
               airspeed_at_upset_m_s=_at(get[AIRSPEED], iu),
               alpha_at_upset_deg=_deg(get[ALPHA], iu))
    return row


# ---- a study's records ---------------------------------------------------------------------

def study_threshold(folder: Path) -> tuple[Upset, float]:
    """The upset a study (subset simulation or campaign) counted and the g it was rated at."""
    upset = study_upset(folder)
    if upset is None:
        raise StudyError(f"{folder}: no summary.json or campaign.json (not a finished study)")
    return upset, upset.threshold


def upset_records(folder: Path) -> list[dict[str, Any]]:
    """The study's upset runs: ok records with g at or above its threshold, by id."""
    _, threshold = study_threshold(folder)
    return [r for r in read_records(folder) if r["status"] == OK and r["g"] is not None
            and r["g"] >= threshold]


def _fly_missing(study: Path, out: Path, missing: Sequence[int], options: ExecutionOptions,
                 fmu_dir: str | None) -> dict[int, Path]:
    """Fly the upset runs ``missing`` again from their theta (resuming any flights of an
    earlier call); their kept CSVs by id."""
    from ..avoidance.evaluate import _fly, test_ruptures
    from ..runs.executors import AWEModel
    from ..runs.outcomes import Sample

    summary, ruptures = test_ruptures(study)
    problem = summary["problem"]
    upset, threshold = study_threshold(study)
    folder = out / FLOWN
    model = AWEModel(problem["file"], tuple(problem.get("overrides") or ()), fmu_dir,
                     upset=upset, keep_csv="all", csv_dir=str(StudyLayout(folder).csv.resolve()),
                     threshold=threshold, execution=options.execution)
    model.check()
    items = [(key, Sample(u=u), {"test_id": key}) for key, u in ruptures if key in missing]
    records = _fly(folder, {"study": str(study.resolve()), "part": "mechanism",
                            "upset": upset.to_json(), "threshold": threshold}, model, items,
                   replace(options, resume=True), None)
    return {k: folder / r["csv"] for k, r in records.items() if r.get("csv")}


def study_rows(study: Path, out: Path | None = None, fly: bool = False,
               options: ExecutionOptions = DEFAULT_EXECUTION,
               fmu_dir: str | None = None) -> list[dict[str, Any]]:
    """One row per upset run of ``study``: :func:`measure` of its kept data, or (data not
    kept, ``fly`` False) its id and g with ``data`` "not kept". With ``fly``, runs whose kept
    data lack one of :data:`SIGNALS` (kept before it was a kept signal) are flown again too."""
    upset, _ = study_threshold(study)
    records = upset_records(study)
    kept = {int(r["id"]): study / r["csv"] for r in records
            if r.get("csv") and (study / r["csv"]).is_file()}
    if fly:
        kept = {k: path for k, path in kept.items() if set(SIGNALS) <= set(csv_header(path))}
    missing = [int(r["id"]) for r in records if int(r["id"]) not in kept]
    if fly and missing:
        kept.update(_fly_missing(study, out or study, missing, options, fmu_dir))
    rows = []
    for r in records:
        key = int(r["id"])
        row: dict[str, Any] = {"id": key, "g": r["g"], "level": r.get("level")}
        path = kept.get(key)
        measured = measure(read_csv(path), upset) if path is not None else None
        if path is None:
            row["data"] = "not kept"
        elif measured is None:
            row["data"] = "no upset sample in the kept data"
        else:
            row["data"] = _shown(path, study, out or study)
            row.update(measured)
        rows.append(row)
    return rows


def csv_header(path: Path) -> list[str]:
    """The column names of a kept ``.csv.gz`` (its first line)."""
    with gzip.open(path, "rt") as f:
        return f.readline().strip().split(",")


def _shown(path: Path, *folders: Path) -> str:
    """``path`` relative to the first of ``folders`` that holds it (else as it is)."""
    for folder in folders:
        if path.resolve().is_relative_to(folder.resolve()):
            return str(path.resolve().relative_to(folder.resolve()))
    return str(path)


def _median(values: Sequence[float | None]) -> float | None:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.median(finite)) if finite else None


def summarise(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Counts by flight mode, the medians of :data:`MEASURED`, the bang-bang share."""
    measured = [r for r in rows if "t_upset_s" in r]
    modes: dict[str, int] = {}
    for r in measured:
        name = r["flight_mode_name"] or "unknown"
        modes[name] = modes.get(name, 0) + 1
    judged = [r for r in measured if r.get("bang_bang") is not None]
    airspeed = [r["airspeed_at_upset_m_s"] for r in measured
                if r.get("airspeed_at_upset_m_s") is not None]
    return {
        "n_upset_runs": len(rows), "n_measured": len(measured),
        "n_without_data": len(rows) - len(measured),
        "by_flight_mode": dict(sorted(modes.items(), key=lambda kv: -kv[1])),
        "median": {k: _median([r.get(k) for r in measured]) for k in MEASURED},
        "n_bang_bang": sum(bool(r["bang_bang"]) for r in judged),
        "bang_bang_share": (sum(bool(r["bang_bang"]) for r in judged) / len(judged)
                            if judged else None),
        "airspeed_above_paper_share": (sum(v > PAPER_AIRSPEED for v in airspeed) / len(airspeed)
                                       if airspeed else None),
    }


# ---- lead times from an evaluation ---------------------------------------------------------

def find_evaluation(study: Path) -> Path | None:
    """The evaluation of ``study`` beside it (a pipeline's ``evaluate/``), if its
    detection.json names this study."""
    table = StudyLayout(study.parent).evaluate.detection
    if table.is_file() and (table.parent / json.loads(table.read_text()).get("test_study", "")
                            ).resolve() == study.resolve():  # relative to it, or absolute
        return table.parent
    return None


LEAD_BINS = (0.1, 0.2, 0.3, 0.4, 0.5)
"""Lower edges (s) of the lead-time classes of :func:`lead_times`' misses by lead: below
the first, each edge up to the next, the last and above (leads are multiples of the
logging interval, so the classes hold whole rows)."""


def lead_class(lead: float | None, alarm: bool) -> str:
    """The class of a rupture's lead time: "no alarm", "alarm between rows" (the flag was
    set after a step but at no logged row, so its time is not known), or a range in s."""
    if lead is None:
        return "alarm between rows" if alarm else "no alarm"
    i = bisect.bisect_right(LEAD_BINS, lead + 1e-6)  # the edges at or below it, within 1 us
    if i == 0:
        return f"< {LEAD_BINS[0]:g}"
    if i == len(LEAD_BINS):
        return f">= {LEAD_BINS[-1]:g}"
    return f"{LEAD_BINS[i - 1]:g}-{LEAD_BINS[i]:g}"


LEAD_CLASSES = ("no alarm", "alarm between rows", *(lead_class(x, True) for x in (0.0, *LEAD_BINS)))
"""The classes of :func:`lead_class`, in order."""


def misses_by_lead(predictor: Mapping[str, Any], classes: Sequence[str]) -> list[str]:
    """"missed / ruptures" per lead-time class of one predictor of :func:`lead_times`."""
    by = predictor["misses_by_lead"]
    return [f"{by[c]['missed']} / {by[c]['ruptures']}" for c in classes]


def lead_times(rows: Sequence[dict[str, Any]], evaluation: Path | None,
               threshold: float) -> dict[str, Any]:
    """Per predictor of the evaluation, per rupture: its first alarm, lead time (upset minus
    alarm) and whether the flight with it still ruptured (or crashed) at ``threshold``; and
    the misses per lead-time class (:func:`lead_class`), which show how much warning the
    avoidance needs. ``available`` False with the reason when the inputs are missing."""
    from ..avoidance.evaluate import Predictor, _missed

    if evaluation is None:
        return {"available": False, "reason": "no evaluation of this study (kiteguard "
                                              "evaluate STUDY --out EVAL, then --evaluation EVAL)"}
    table = json.loads(StudyLayout(evaluation).detection.read_text())
    upsets = {r["id"]: r["t_upset_s"] for r in rows if r.get("t_upset_s") is not None}
    out: dict[str, Any] = {"available": True, "evaluation": str(evaluation),
                           "lead_classes": list(LEAD_CLASSES), "predictors": []}
    absent = []
    for p in table["predictors"]:
        if p["predictor"] == "none":
            continue
        journal = StudyLayout(evaluation).journal(Predictor(p["predictor"]).slug, "fn")
        if not journal.records.is_file():
            absent.append(p["predictor"])
            continue
        flights = {int(r["id"]): r for r in read_records(journal.root)}
        per = []
        for key, t_u in sorted(upsets.items()):
            flight = flights.get(key)
            run = (flight or {}).get("run") or {}
            alarm = run.get("first_alarm_time_s")
            per.append({"id": key, "first_alarm_s": alarm,
                        "lead_time_s": None if alarm is None else t_u - alarm,
                        "alarm": bool(run.get("alarm", alarm is not None)),
                        "missed": None if flight is None else _missed(flight, threshold)})
        leads = [e["lead_time_s"] for e in per if e["lead_time_s"] is not None]
        by_class = {c: {"ruptures": 0, "missed": 0} for c in LEAD_CLASSES}
        for e in per:
            c = by_class[lead_class(e["lead_time_s"], e["alarm"])]
            c["ruptures"] += 1
            c["missed"] += bool(e["missed"])
        out["predictors"].append({
            "predictor": p["predictor"], "ruptures": per, "n": len(per),
            "n_missed": p.get("n_missed"),
            "n_no_alarm": sum(not e["alarm"] for e in per),
            "n_alarm_between_rows": sum(e["alarm"] and e["lead_time_s"] is None for e in per),
            "n_in_time": sum(v >= REACTION_SHIFT for v in leads),
            "median_lead_time_s": _median(leads),
            "misses_by_lead": by_class})
    if absent:
        out["missing"] = absent
        out["reason"] = (f"the evaluation's journals of {', '.join(absent)} "
                         "(<predictor>/fn/records.jsonl, which hold each flight's first alarm) "
                         "are not in the folder")
        out["available"] = bool(out["predictors"])
    if not upsets:
        out.update(available=False, reason="no upset run with its data measured")
    return out


# ---- the airspeed-alpha plane --------------------------------------------------------------

def nominal_points(studies: Sequence[Path], n: int = N_NOMINAL, seed: int = 0
                   ) -> dict[str, Any]:
    """One random traction sample (airspeed, alpha) of each of up to ``n`` random nominal
    runs (ok, g below the threshold, data kept) of ``studies``: seeded, and drawn from the
    runs in the order of their ids, not of the journal (the order the workers finished
    them in), so reproducible."""
    rng = np.random.default_rng(seed)
    pool = []
    for study in studies:
        _, threshold = study_threshold(study)
        pool += [study / r["csv"] for r in read_records(study) if r["status"] == OK
                 and r["g"] is not None and r["g"] < threshold and r.get("csv")
                 and (study / r["csv"]).is_file()]
    chosen = [pool[i] for i in sorted(rng.permutation(len(pool))[:n])]
    airspeed, alpha = [], []
    for path in chosen:
        cols = read_csv(path)
        if AIRSPEED not in cols or ALPHA not in cols or MODE not in cols:
            continue
        rows = np.flatnonzero(np.rint(cols[MODE]) == TRACTION)
        if rows.size:
            i = int(rng.choice(rows))
            airspeed.append(float(cols[AIRSPEED][i]))
            alpha.append(math.degrees(float(cols[ALPHA][i])))
    return {"seed": seed, "n_nominal_runs_kept": len(pool), "airspeed_m_s": airspeed,
            "alpha_deg": alpha, "studies": [str(s) for s in studies]}


def separation(upset: tuple[Sequence[float], Sequence[float]],
               nominal: tuple[Sequence[float], Sequence[float]]) -> dict[str, Any] | None:
    """Logistic regression (balanced class weights) of upset against nominal on (airspeed,
    alpha in deg): the line w_v v_a + w_a alpha + b = 0, its training accuracy and MCC."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.metrics import balanced_accuracy_score, matthews_corrcoef

    x = np.column_stack([np.concatenate([upset[0], nominal[0]]),
                         np.concatenate([upset[1], nominal[1]])])
    y = np.concatenate([np.ones(len(upset[0]), int), np.zeros(len(nominal[0]), int)])
    if len(set(y)) < 2 or len(y) < 4:
        return None
    mean, scale = x.mean(axis=0), x.std(axis=0)
    scale[scale == 0] = 1.0
    clf = LogisticRegression(class_weight="balanced").fit((x - mean) / scale, y)
    w = clf.coef_[0] / scale
    b = float(clf.intercept_[0] - np.sum(clf.coef_[0] * mean / scale))
    predicted = clf.predict((x - mean) / scale)
    return {"classifier": "sklearn LogisticRegression(class_weight='balanced') on "
                          "standardised (airspeed, alpha)",
            "w_airspeed_per_m_s": float(w[0]), "w_alpha_per_deg": float(w[1]), "b": b,
            "line": "w_airspeed * v_a + w_alpha * alpha_deg + b = 0, upset on the positive side",
            "accuracy": float(np.mean(predicted == y)),
            "balanced_accuracy": float(balanced_accuracy_score(y, predicted)),
            "mcc": float(matthews_corrcoef(y, predicted)),
            "n_upset": int(y.sum()), "n_nominal": int(len(y) - y.sum())}


# ---- the result ----------------------------------------------------------------------------

def run_mechanism(study: str | Path, out: str | Path | None = None,
                  evaluation: str | Path | None = None,
                  nominal: Sequence[str | Path] | None = None, fly: bool = False,
                  n_nominal: int = N_NOMINAL, seed: int = 0,
                  options: ExecutionOptions = DEFAULT_EXECUTION,
                  fmu_dir: str | None = None) -> dict[str, Any]:
    """Measure ``study``'s upset runs; write ``OUT/mechanism.json`` and ``mechanism.md``.

    ``evaluation`` (default: ``evaluate/`` beside the study if it names it) gives the lead
    times; ``nominal`` (default: the study itself) the nominal traction samples; ``fly``
    runs go as ``options`` say (:class:`ExecutionOptions`; they always resume).
    """
    study = Path(study)
    target = Path(out) if out is not None else study
    target.mkdir(parents=True, exist_ok=True)
    upset, threshold = study_threshold(study)
    rows = study_rows(study, target, fly, options, fmu_dir)
    evaluation = Path(evaluation) if evaluation is not None else find_evaluation(study)
    nominal_studies = [Path(s) for s in nominal] if nominal else [study]
    points = nominal_points(nominal_studies, n_nominal, seed)
    points["studies"] = [relative_path(s, target) for s in nominal_studies]
    measured = [r for r in rows if r.get("airspeed_at_upset_m_s") is not None
                and r.get("alpha_at_upset_deg") is not None]
    at_upset = {"airspeed_m_s": [r["airspeed_at_upset_m_s"] for r in measured],
                "alpha_deg": [r["alpha_at_upset_deg"] for r in measured]}
    times = lead_times(rows, evaluation, threshold)
    if times["available"]:
        times["evaluation"] = relative_path(evaluation, target)
    result = {
        "study": relative_path(study, target), "upset": upset.to_json(), "threshold": threshold,
        "window_s": WINDOW, "accel_limit_m_s2": REEL_ACCEL_LIMIT, "at_limit": AT_LIMIT,
        "bang_bang_switches": BANG_BANG_SWITCHES,
        "summary": summarise(rows), "rows": rows, "lead_times": times,
        "airspeed_alpha": {
            "upset": at_upset, "nominal": points,
            "separation": separation((at_upset["airspeed_m_s"], at_upset["alpha_deg"]),
                                     (points["airspeed_m_s"], points["alpha_deg"]))},
    }
    (target / MECHANISM_MD).write_text(markdown(result))
    write_json(StudyLayout(target).mechanism_json, result)  # last: the pipeline stage's done marker
    return result


def _f(x: Any, digits: int = 3) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    return f"{x:.{digits}g}" if isinstance(x, float) else str(x)


def markdown(result: dict[str, Any]) -> str:
    """The rows, the summary, the lead times and the separating line as markdown."""
    s = result["summary"]
    head = ("| id | g | t upset (s) | in cycle (s) | mode | in mode (s) | F_t rise 2 s (N) "
            "| at accel limit | limit switches | peak F_t (N) | reel speed (m/s) "
            "| airspeed (m/s) | alpha (deg) |")
    lines = [f"# The rupture mechanism of {result['study']}", "",
             f"Upset: {Upset.from_json(result['upset']).describe()}. Precursors over the "
             f"{result['window_s']:g} s before the upset; at the limit: |a| >= "
             f"{result['at_limit']:g} x {result['accel_limit_m_s2']:g} m/s2; bang-bang: >= "
             f"{result['bang_bang_switches']} switches between the limits. Reel speed, "
             "airspeed and alpha at the run's peak of F_t.", "", head,
             "|" + "---|" * (head.count("|") - 1)]
    for r in result["rows"]:
        if "t_upset_s" not in r:
            lines.append(f"| {r['id']} | {_f(r['g'], 5)} | {r['data']} |" + " |" * 10)
            continue
        share = r["accel_at_limit_share"]
        lines.append(
            f"| {r['id']} | {_f(r['g'], 5)} | {_f(r['t_upset_s'], 4)} | {_f(r['t_in_cycle_s'])} "
            f"| {r['flight_mode_name']} | {_f(r['t_in_mode_s'])} | {_f(r['force_rise_2s_N'])} "
            f"| {'-' if share is None else f'{100 * share:.0f} %'} | {_f(r['limit_switches'])} "
            f"| {_f(r['peak_force_N'], 5)} | {_f(r['reel_speed_at_peak_m_s'])} "
            f"| {_f(r['airspeed_at_peak_m_s'])} | {_f(r['alpha_at_peak_deg'])} |")
    med = s["median"]
    modes = ", ".join(f"{k} {v}" for k, v in s["by_flight_mode"].items()) or "-"
    share = s["bang_bang_share"]
    lines += ["", "## Summary", "",
              f"- upset runs: {s['n_upset_runs']} ({s['n_measured']} measured, "
              f"{s['n_without_data']} without kept data)",
              f"- flight mode at the upset: {modes}",
              f"- bang-bang precursor (>= {result['bang_bang_switches']} limit switches): "
              f"{s['n_bang_bang']} ({'-' if share is None else f'{100 * share:.0f} %'})",
              "- medians: " + ", ".join(f"{k} {_f(v)}" for k, v in med.items())]
    lt = result["lead_times"]
    lines += ["", "## Lead times (upset minus first alarm)", ""]
    if not lt.get("predictors"):
        lines.append(f"Not available: {lt.get('reason')}.")
    else:
        lines += ["| predictor | ruptures | no alarm | warned >= 0.2 s ahead | median lead (s) |",
                  "|---|---|---|---|---|"]
        lines += [f"| {p['predictor']} | {p['n']} | {p['n_no_alarm']} | {p['n_in_time']} | "
                  f"{_f(p['median_lead_time_s'])} |" for p in lt["predictors"]]
        lines += ["", "Misses by lead time (missed / ruptures; lead in s; \"alarm between "
                  "rows\": the flag was set between logged rows, its time not known):", "",
                  "| predictor | " + " | ".join(lt["lead_classes"]) + " |",
                  "|---" * (len(lt["lead_classes"]) + 1) + "|"]
        lines += ["| " + " | ".join([p["predictor"], *misses_by_lead(p, lt["lead_classes"])])
                  + " |" for p in lt["predictors"]]
        if lt.get("reason"):
            lines.append(f"\n{lt['reason']}.")
    sep = result["airspeed_alpha"]["separation"]
    nominal = result["airspeed_alpha"]["nominal"]
    lines += ["", "## Airspeed over alpha", "",
              f"{len(result['airspeed_alpha']['upset']['airspeed_m_s'])} upsets, "
              f"{len(nominal['airspeed_m_s'])} nominal traction samples (seed {nominal['seed']}, "
              f"of {nominal['n_nominal_runs_kept']} nominal runs kept)."]
    lines.append("" if sep is None else
                 f"{sep['classifier']}: {sep['w_airspeed_per_m_s']:.4g} v_a + "
                 f"{sep['w_alpha_per_deg']:.4g} alpha_deg + {sep['b']:.4g} = 0; training "
                 f"accuracy {sep['accuracy']:.3f}, balanced {sep['balanced_accuracy']:.3f}, "
                 f"MCC {sep['mcc']:.3f}.")
    if sep is None:
        lines.append("No separating line: it needs upsets and nominal runs with their data "
                     "kept (--keep-csv all, or --nominal STUDY).")
    return "\n".join(lines) + "\n"
