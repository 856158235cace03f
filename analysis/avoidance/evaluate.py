"""Step C: predictors flown in the loop, their misses and false alarms by re-simulation.

A *predictor* is a monitor component whose ``upset_flag`` drives the controller's
avoidance manoeuvre (paper Sec. "Upset condition avoidance"): ``none`` (no monitor),
``threshold:Q`` (the paper's F_t > (1 + Q) F_set,traction), ``extrapolated:Q:T`` (the
same rule on F_t + T dF_t/dt, a family beyond the paper's) or ``svm:MODEL`` (a model
file of ``kiteguard train``). Each is judged on the same system, the scenario and
overrides of an independent test study (a subset simulation with its own seed, never
used in training, as the paper insists):

- **Misses.** Every rupture of the test study (a record with status ok and g at or
  above its threshold) is flown again from its theta with the predictor in the loop.
  A rupture (or a crash) that still happens is a miss (FN), one avoided a TP. The same
  theta without a predictor is flown too: it must give the study's g again, bit for bit.
  Pr(not prevented | rupture) = n_FN / (n_FN + n_TP).
- **False alarms.** Nominal cycles (seeds ``first_seed`` ...) are flown without and
  with the predictor. A seed whose cycle ruptures without a predictor is not a trial;
  in the others, an alarm is a false positive. Pr(FP) = n_FP / trials, and each false
  alarm's energy cost is the baseline cycle's energy minus the cycle's with the
  predictor; over the baseline cycle time that is our counterpart of the paper's P_em.
- For threshold predictors Pr(FP) also follows from Eq. (pr_false_pos) with the CDF of
  the baseline cycles' peak ratio F_t / F_set,traction: 1 - F((1 + q)) - p_f. Before its
  first alarm a threshold predictor changes nothing, so the two agree up to the runs in
  which the first alarm comes only after a rupture.
- **The shortcut** (``shortcut``, on by default): that is exact at the monitor's own
  steps. Every baseline record holds ``watched_force_peak_N`` (:class:`~..awe.MonitorView`:
  the largest F_t after a 0.01 s step that began on the figure of eight, the pairs the
  monitor judges), so :func:`rule_alarms` tells which nominal seeds a threshold:Q would
  alarm in; only those are flown with it (for their energy and their record), every
  other seed's record is the baseline's without an alarm. The first predictor whose
  alarm the peak does not decide (svm, extrapolated) rides along in the baseline's
  nominal flights as a *shadow*: its monitor scores but never raises the flag, so the
  flight is the baseline's, and the record's ``upset_score_peak`` tells whether it
  would have alarmed (:func:`score_alarms`); it too is flown only over those seeds. Any
  further such predictor is flown over every seed.
- **The paper's reading of Pr(FP)** beside ours: 764 + 20 803 = 21 567 suggests the
  paper counted false alarms in the non-rupture samples of its test subset simulation,
  not in Monte Carlo cycles. For threshold predictors the test study's own records give
  that count without a flight (their watched peaks, :func:`rule_alarms`):
  ``pr_fp_test_ss`` of ``n_fp_test_ss_trials`` runs, samples conditioned on the levels,
  so not nominal cycles. ``peak_q99_first_level`` is the 0.99 quantile of the cycle peak
  F_t / F_set,traction over the test study's first level (plain Monte Carlo), where the
  paper chose its thresholds from.

Every (predictor, part) has its own journal under ``out/<predictor>/{fn,fp}`` (the one
resumable runner: kill-safe, ``resume`` continues, local or Dask workers), and the
result is ``out/detection.json`` and ``out/detection.md``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..awe import SCORE_PEAK, TETHER_RUPTURE, WATCHED_FORCE_PEAK, controller_parameter
from ..prediction.segmentation import study_upset
from ..runs.execution import DEFAULT_EXECUTION, ExecutionOptions
from ..runs.layout import StudyLayout, relative_path
from ..runs.outcomes import CRASH, OK, Sample
from ..runs.runner import (
    MAX_ERROR_FRACTION,
    StudyError,
    error_report,
    fly,
    read_records,
    write_json,
)
from . import FP_SEEDS, NOMINAL_FIRST_SEED
from .ranking import counted, percent

MONITOR = "components.monitor."


@dataclass(frozen=True)
class Predictor:
    """A predictor: its name, and the scenario overrides that fly it in the loop."""

    name: str
    overrides: tuple[str, ...] = ()
    margin: float | None = None  # threshold predictors: q

    @property
    def slug(self) -> str:
        """Folder name of its journals."""
        return "".join(c if c.isalnum() or c in "._-" else "_" for c in self.name)


MODEL_PATH = f"{MONITOR}parameters.model_path="
SHADOW = f"{MONITOR}parameters.shadow=true"
"""The override that flies a predictor's monitor as a shadow (scores, never alarms)."""


def relative_model(override: str, folder: Path) -> str:
    """An SVM's model-path override with the path relative to ``folder`` (the monitor flies
    the absolute one; the detection table records where the model lies from it)."""
    if not override.startswith(MODEL_PATH):
        return override
    return MODEL_PATH + json.dumps(relative_path(json.loads(override[len(MODEL_PATH):]),
                                                 folder))


def parse_predictor(spec: str, force_set_traction: float) -> Predictor:
    """``none``, ``threshold:Q`` (Q a fraction: 0.08), ``extrapolated:Q:T`` (T in s) or
    ``svm:MODEL`` (model.json or its folder)."""
    kind, _, arg = spec.partition(":")
    if kind == "none" and not arg:
        return Predictor("none")
    monitor = (f"{MONITOR}fmu=builtin:monitor",)
    if kind == "threshold":
        try:
            q = float(arg)
        except ValueError:
            raise StudyError(f"predictor {spec!r}: the margin must be a number, e.g. "
                             "threshold:0.08") from None
        return Predictor(f"threshold+{100 * q:g}%", monitor + (
            f"{MONITOR}parameters.margin={q!r}",
            f"{MONITOR}parameters.force_set_traction={force_set_traction!r}"), q)
    if kind == "extrapolated":
        try:
            q, lead = (float(x) for x in arg.split(":"))
        except ValueError:
            raise StudyError(f"predictor {spec!r}: expected extrapolated:Q:T, e.g. "
                             "extrapolated:0.12:0.5") from None
        return Predictor(f"extrapolated+{100 * q:g}%-{lead:g}s", monitor + (
            f"{MONITOR}parameters.margin={q!r}",
            f"{MONITOR}parameters.force_set_traction={force_set_traction!r}",
            f"{MONITOR}parameters.lead_time={lead!r}"))
    if kind == "svm":
        path = Path(arg)
        path = path / "model.json" if path.is_dir() else path
        if not path.is_file():
            raise StudyError(f"predictor {spec!r}: no model file {path}")
        return Predictor(f"svm-{path.resolve().parent.name}", monitor + (
            f"{MODEL_PATH}{json.dumps(str(path.resolve()))}",))
    raise StudyError(f"predictor {spec!r}: expected none, threshold:Q, extrapolated:Q:T or "
                     "svm:MODEL")


def traction_set_point(scenario: str, overrides: Sequence[str]) -> float:
    """F_set,traction of the scenario's controller (its parameter, else the default): what a
    threshold predictor's rule refers to."""
    from kiteguard.orchestrator.scenario import load_scenario

    return float(controller_parameter(load_scenario(scenario, list(overrides)),
                                      "force_set_traction"))


def study_predictor(study: Path, spec: str) -> Predictor:
    """The predictor of ``spec`` (:func:`parse_predictor`) for the system of a test ``study``
    (its scenario's F_set,traction)."""
    problem = test_summary(study)["problem"]
    return parse_predictor(spec, traction_set_point(problem["file"],
                                                    problem.get("overrides") or ()))


def test_summary(study: Path) -> dict[str, Any]:
    """The summary of a finished subset simulation of a scenario in ``study``."""
    summary_path = StudyLayout(study).summary
    if not summary_path.is_file():
        raise StudyError(f"{study}: no summary.json (not a finished subset simulation)")
    summary = json.loads(summary_path.read_text())
    if (summary.get("problem") or {}).get("kind") != "scenario":
        raise StudyError(f"{study}: not a study of a scenario")
    return summary


def test_ruptures(study: Path) -> tuple[dict[str, Any], list[tuple[int, np.ndarray]]]:
    """The test study's summary and its ruptures: (id, u) of the ok records with g >= threshold,
    by id."""
    layout = StudyLayout(study)
    summary = test_summary(study)
    threshold = float(summary["threshold"])
    ruptures = []
    for r in read_records(study):
        if r["status"] == OK and r["g"] is not None and r["g"] >= threshold:
            u = np.load(layout.theta(r["batch"]))[r["row"]]
            ruptures.append((int(r["id"]), u))
    return summary, ruptures


def non_rupture_peaks(study: Path) -> list[float | None]:
    """The watched F_t peaks of the test study's runs that ended ok below its threshold
    (None for a run recorded before kiteguard kept the peak)."""
    threshold = float(test_summary(study)["threshold"])
    return [(r.get("run") or {}).get(WATCHED_FORCE_PEAK) for r in read_records(study)
            if r["status"] == OK and r["g"] is not None and r["g"] < threshold]


def first_level_q99(study: Path, force_set_traction: float) -> float | None:
    """The 0.99 quantile of g / F_set,traction over the study's first level (its plain
    Monte Carlo samples; g is the cycle's peak F_t), as a margin q: the paper's thresholds
    lie above it. None without ok runs."""
    peaks = [r["g"] for r in read_records(study) if r["level"] == 0 and r["status"] == OK
             and r["g"] is not None]
    return float(np.quantile(peaks, 0.99)) / force_set_traction - 1.0 if peaks else None


def _cycle(run: dict[str, Any] | None) -> dict[str, Any]:
    """The first completed cycle of a run summary ({} if there is none)."""
    cycles = (run or {}).get("cycles") or []
    return cycles[0] if cycles else {}


def rule_alarms(peak: float | None, margin: float, force_set_traction: float) -> bool:
    """Whether threshold:``margin`` alarms in a run whose watched F_t peak is ``peak``: the
    monitor's own score (:func:`~kiteguard.fmus.monitor.model.threshold_score`), monotone in
    F_t, so the peak decides it for every step of the run."""
    from kiteguard.fmus.monitor.model import threshold_score

    return peak is not None and threshold_score(peak, margin, force_set_traction) > 0.0


def score_alarms(peak: float | None) -> bool:
    """Whether a shadow monitor whose largest ``upset_score`` over the run's steps is
    ``peak`` would have alarmed: its flag is ``upset_score > 0`` at every step."""
    return peak is not None and peak > 0.0


def shortcut_split(baseline: dict[int, dict[str, Any]],
                   items: list[tuple[int, Sample, dict[str, Any]]],
                   alarms: Callable[[dict[str, Any]], bool | None]
                   ) -> tuple[list[tuple[int, Sample, dict[str, Any]]], dict[int, dict[str, Any]]]:
    """The nominal ``items`` a predictor must fly, and the records of the others.

    ``alarms(run)`` says from a baseline run summary whether the predictor would alarm in
    it (None: the summary cannot say, e.g. a journal of an older kiteguard). A seed is
    flown when it would alarm, did not end ok, or cannot tell; the record of any other
    seed is its baseline record with the monitor's silence: the same flight, no alarm.
    """
    flown, derived = [], {}
    for item in items:
        record = baseline[item[0]]
        run = record.get("run") or {}
        if record["status"] != OK or alarms(run) is not False:
            flown.append(item)
        else:
            derived[item[0]] = {**record, "shortcut": True,
                                "run": {**run, "alarm": False, "first_alarm_time_s": None}}
    return flown, derived


def _fly(journal_dir: Path, settings: dict[str, Any], model: Any,
         items: list[tuple[int, Sample, dict[str, Any]]], options: ExecutionOptions,
         progress: str | None) -> dict[int, dict[str, Any]]:
    """Records by id of ``items`` flown by ``model``, through a resumable journal."""
    return {int(r["id"]): r for r in fly(journal_dir, settings, model, items, options,
                                          progress)}


def evaluate(study: str | Path, out: str | Path, predictors: Sequence[str],
             fp_seeds: int = FP_SEEDS, first_seed: int = NOMINAL_FIRST_SEED,
             options: ExecutionOptions = DEFAULT_EXECUTION, fmu_dir: str | None = None,
             progress: bool = False,
             max_error_fraction: float = MAX_ERROR_FRACTION,
             shortcut: bool = True) -> list[dict[str, Any]]:
    """Fly ``predictors`` (specs of :func:`parse_predictor`) against the test ``study``.

    The flights go as ``options`` say (:class:`ExecutionOptions`); ``shortcut`` flies a
    threshold predictor, and the first other one as the baseline's shadow, only over the
    nominal seeds its baseline alarms in (module docstring), False flies every predictor
    over every seed. Writes
    ``out/detection.json`` (one row per predictor, "none" first) and ``out/detection.md``;
    returns the rows.
    """
    from kiteguard.orchestrator.scenario import scenario_reference

    from ..runs.executors import AWEModel

    study, out = Path(study), Path(out)
    layout = StudyLayout(out)
    summary, ruptures = test_ruptures(study)
    problem = summary["problem"]
    scenario, overrides = problem["file"], tuple(problem.get("overrides") or ())
    threshold = float(summary["threshold"])
    upset = study_upset(study) or TETHER_RUPTURE
    f_trac = traction_set_point(scenario, overrides)
    parsed = [parse_predictor("none", f_trac)] + [
        parse_predictor(s, f_trac) for s in predictors if s != "none"]
    if len({p.slug for p in parsed}) != len(parsed):
        raise StudyError(f"predictors named twice: {list(predictors)}")

    fn_items = [(key, Sample(u=u), {"test_id": key}) for key, u in ruptures]
    fp_items = [(first_seed + i, Sample(seed=first_seed + i), {"seed": first_seed + i})
                for i in range(fp_seeds)]
    shadow = next((p for p in parsed[1:] if p.margin is None), None) if shortcut else None

    def model_of(extra: tuple[str, ...]) -> AWEModel:
        model = AWEModel(scenario, overrides + extra, fmu_dir, upset=upset,
                         threshold=threshold, execution=options.execution)
        model.check()
        return model

    flown: dict[str, dict[str, dict[int, dict[str, Any]]]] = {}
    for p in parsed:
        model = fp_model = model_of(p.overrides)
        base = {"test_study": str(study.resolve()), "scenario": scenario,
                "overrides": list(overrides), "predictor": p.name,
                "predictor_overrides": list(p.overrides), "upset": upset.to_json(),
                "threshold": threshold}
        fp_settings = {**base, "part": "false alarms", "first_seed": first_seed,
                       "seeds": fp_seeds}
        items, derived = fp_items, {}
        if p.name == "none" and shadow is not None:
            fp_settings["shadow"] = {"predictor": shadow.name,
                                     "overrides": [*shadow.overrides, SHADOW]}
            fp_model = model_of((*shadow.overrides, SHADOW))
        elif shortcut and p.margin is not None:
            items, derived = shortcut_split(
                flown["none"]["fp"], fp_items,
                lambda run, q=p.margin: (rule_alarms(run[WATCHED_FORCE_PEAK], q, f_trac)
                                         if WATCHED_FORCE_PEAK in run else None))
            fp_settings["shortcut"] = "the seeds whose baseline alarms by the rule"
        elif p is shadow:
            items, derived = shortcut_split(
                flown["none"]["fp"], fp_items,
                lambda run: score_alarms(run[SCORE_PEAK]) if SCORE_PEAK in run else None)
            fp_settings["shortcut"] = "the seeds whose baseline's shadow of it alarms"
        flown[p.name] = {
            "fn": _fly(layout.journal(p.slug, "fn").root, {**base, "part": "misses"}, model,
                       fn_items, options, f"{p.name}: ruptures" if progress else None),
            "fp": {**derived, **_fly(layout.journal(p.slug, "fp").root, fp_settings, fp_model,
                                     items, options,
                                     f"{p.name}: nominal" if progress else None)},
        }
    rows = detection_table(parsed, flown, threshold, summary, max_error_fraction)
    peaks = non_rupture_peaks(study)
    for p, row in zip(parsed, rows, strict=True):
        if p.margin is not None and peaks and None not in peaks:
            alarms = sum(rule_alarms(x, p.margin, f_trac) for x in peaks)
            row.update(n_fp_test_ss_trials=len(peaks), n_false_alarms_test_ss=alarms,
                       pr_fp_test_ss=alarms / len(peaks))
    for p, row in zip(parsed, rows, strict=True):  # the model path as the folder names it
        row["overrides"] = [relative_model(o, out) for o in p.overrides]
    (out / "detection.md").write_text(markdown(rows))  # detection.json last: the done marker
    write_json(layout.detection, {
        "test_study": relative_path(study, out), "scenario": scenario_reference(scenario),
        "overrides": list(overrides),
        "upset": upset.to_json(), "threshold": threshold, "p_f_test_study": summary["p_f"],
        "fp_seeds": fp_seeds, "first_seed": first_seed, "force_set_traction": f_trac,
        "shortcut": shortcut, "peak_q99_first_level": first_level_q99(study, f_trac),
        "loss_inputs": sample_loss_inputs(flown, rows, threshold),
        "predictors": rows})
    return rows


def _missed(record: dict[str, Any], threshold: float) -> bool | None:
    """A rupture (g at or above the threshold) or a crash; None for a run without a result."""
    if record["status"] == CRASH:
        return True
    if record["status"] != OK or record["g"] is None:
        return None
    return record["g"] >= threshold


def detection_table(predictors: Sequence[Predictor],
                    flown: dict[str, dict[str, dict[int, dict[str, Any]]]], threshold: float,
                    summary: dict[str, Any], max_error_fraction: float) -> list[dict[str, Any]]:
    """One row per predictor: misses, false alarms, their energy, the Eq. (pr_false_pos) value."""
    none_fn, none_fp = flown["none"]["fn"], flown["none"]["fp"]
    reproduced = {k for k, r in none_fn.items() if _missed(r, threshold)}
    trials = {k for k, r in none_fp.items() if _missed(r, threshold) is False}
    baseline_energy = {k: _cycle(r.get("run")).get("energy_J") for k, r in none_fp.items()}
    peaks = np.array([_cycle(none_fp[k].get("run")).get("peak_force_ratio") or 0.0
                      for k in sorted(trials)])
    p_f_campaign = (sum(_missed(r, threshold) is True for r in none_fp.values())
                    / max(len(none_fp), 1))
    rows = []
    for p in predictors:
        fn, fp = flown[p.name]["fn"], flown[p.name]["fp"]
        missed = [k for k in sorted(reproduced) if _missed(fn[k], threshold)]
        alarms = [k for k in sorted(trials) if (fp[k].get("run") or {}).get("alarm")]
        costs = []
        for k in alarms:
            e0, e1 = baseline_energy[k], _cycle(fp[k].get("run")).get("energy_J")
            t0 = _cycle(none_fp[k].get("run")).get("duration_s")
            if e0 is not None and e1 is not None and t0:
                costs.append((e0 - e1, t0))
        n_fn = len(reproduced)
        row: dict[str, Any] = {
            "predictor": p.name, "overrides": list(p.overrides),
            "n_fn_trials": n_fn, "n_missed": len(missed),
            "pr_fn": len(missed) / n_fn if n_fn else None,
            "avoided_fraction": 1 - len(missed) / n_fn if n_fn else None,
            "fn_cycles_completed": sum(bool((fn[k].get("run") or {}).get("cycles_completed"))
                                       for k in reproduced),
            "n_fp_trials": len(trials), "n_false_alarms": len(alarms),
            "n_fp_flown": sum(not r.get("shortcut") for r in fp.values()),
            "pr_fp": len(alarms) / len(trials) if trials else None,
            "pr_fp_cov": (math.sqrt((1 - len(alarms) / len(trials)) / len(alarms))
                          if alarms else None),
            "energy_per_false_alarm_J": float(np.mean([c[0] for c in costs])) if costs else None,
            "p_em_W": (float(np.mean([c[0] / c[1] for c in costs])) if costs else None),
            "errors": {"fn": error_report(list(fn.values()), max_error_fraction)["counts"],
                       "fp": error_report(list(fp.values()), max_error_fraction)["counts"]},
        }
        if p.margin is not None:  # Eq. (pr_false_pos): 1 - F(q*) - p_f over all baseline runs
            n_all = len(none_fp)
            above = int(np.sum(peaks > 1.0 + p.margin))
            row["pr_fp_eq"] = above / n_all if n_all else None
            row["pr_fp_eq_note"] = (f"{above} of {n_all} baseline cycles peak above "
                                    f"(1 + q) F_set,traction without a rupture "
                                    f"(1 - F(q*) - p_f, p_f = {p_f_campaign:.3g} here)")
        rows.append(row)
    rows[0]["unreproduced_ruptures"] = sorted(set(none_fn) - reproduced)
    rows[0]["test_study_p_f"] = summary["p_f"]
    return rows


def sample_loss_inputs(flown: dict[str, dict[str, dict[int, dict[str, Any]]]],
                       rows: Sequence[dict[str, Any]], threshold: float) -> dict[str, Any]:
    """P_pc, t_pc and P_em as sample averages of this evaluation's Monte Carlo cycles.

    P_pc is the baseline nominal cycles' energy over their time, t_pc their mean duration
    (the cycles without rupture, the false-alarm trials); P_em the mean of every predictor's
    measured P_em weighted by its false alarms (None without one). The paper estimates
    its inputs "using sample averages from the Monte Carlo simulations" (Sec. "Results").
    """
    cycles = [_cycle(r.get("run")) for r in flown["none"]["fp"].values()
              if _missed(r, threshold) is False]
    cycles = [c for c in cycles if c.get("energy_J") is not None and c.get("duration_s")]
    weights = [(r["p_em_W"], r["n_false_alarms"]) for r in rows if r.get("p_em_W") is not None]
    alarms = sum(n for _, n in weights)
    duration = sum(c["duration_s"] for c in cycles)
    return {"P_pc": sum(c["energy_J"] for c in cycles) / duration if cycles else None,
            "t_pc": duration / len(cycles) if cycles else None,
            "P_em": sum(p * n for p, n in weights) / alarms if alarms else None,
            "n_cycles": len(cycles), "n_false_alarms": alarms}


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The detection table as markdown, one line per predictor."""
    lines = ["| predictor | Pr(FP) (false alarms / nominal cycles) | Pr(FP), test study "
             "(alarms / non-rupture runs) | Pr(FP), Eq. pr_false_pos "
             "| Pr(not prevented \\| rupture) (misses / ruptures) | energy per false alarm "
             "| P_em |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        energy, p_em = r["energy_per_false_alarm_J"], r["p_em_W"]
        lines.append(
            f"| {r['predictor']} | {counted(r, 'fp')} | {counted(r, 'fp_test_ss')} | "
            f"{percent(r.get('pr_fp_eq'))} | {counted(r, 'fn')} | "
            f"{'–' if energy is None else f'{energy / 1e3:.1f} kJ'} | "
            f"{'–' if p_em is None else f'{p_em / 1e3:.2f} kW'} |")
    return "\n".join(lines) + "\n"
