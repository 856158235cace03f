"""The study report: ``kiteguard report DIR`` of a ``kiteguard study`` writes DIR/report.html.

One self-contained page (figures as base64 PNG data URIs, inline CSS, no script, no
network) of every stage of the paper's steps A -> B -> C that the study directory holds:

- the headline results beside the paper's (:func:`headline_section`);
- step A: p_f against omega_0r with the mean cycle power (``sweep/w*/``, ``power/w*/``),
  the CCDFs, the training and test studies (``train_ss/``, ``test_ss/``);
- step B: the ordered feature list, the selection's convergence and the confusion
  matrix (``model/``);
- step C: the detection table (``evaluate/``), the rupture mechanism of the test
  ruptures and airspeed over alpha (``mechanism/``, :mod:`.mechanism_report`), the loss
  inputs, the rankings with the paper's and with our inputs (``ranking/``,
  ``ranking_measured/``), the case figure and the case's winch acceleration, reel speed
  and wind around the trigger (``case/``);
- at the end, the settings (``pipeline.json``), versions, machine and every stage's wall
  time (``stages.json``).

Beside ours, the paper's numbers (:mod:`..avoidance.paper_reference`, :data:`.tradeoff.PAPER`),
each difference explained in one sentence computed from the data. A stage whose folder
is missing (still running, or not part of the pipeline) reads "not run yet".
"""

from __future__ import annotations

import base64
import csv
import datetime
import html
import json
import math
import re
from collections.abc import Collection, Sequence
from pathlib import Path
from typing import Any

from kiteguard.orchestrator.upset import Upset

from ..avoidance import paper_reference as paper
from ..avoidance.ranking import (
    check_rows,
    confidence_interval,
    counted,
    load_table,
    percent,
    percent_interval,
)
from ..awe import TETHER_RUPTURE, study_omega_0r
from ..figures import figure, png
from ..runs.layout import PIPELINE, POWER, STAGES, SWEEP, StudyLayout
from .tradeoff import PAPER as PAPER_OMEGA
from .tradeoff import REFERENCE_OMEGA

REPORT_HTML = "report.html"
NOT_RUN = "not run yet"
Z = 2.0
"""Half-width, in standard deviations, at which two estimates are said to differ."""
PRINTED = 5e-5
"""Half the step the paper prints its percentages in (0.01 %): "0 %" is below 0.005 %."""

CSS = """
body{font:15px/1.45 system-ui,sans-serif;margin:0 auto;max-width:76rem;padding:0 1.2rem 3rem;
color:#1b1b1b}
h1{font-size:1.6rem;margin-top:1.2rem}h2{border-bottom:2px solid #ccd;padding-bottom:.2rem;
margin-top:2.2rem}h3{margin-top:1.4rem}
nav a{margin-right:1rem}
.scroll{overflow-x:auto}
table{border-collapse:collapse;margin:.6rem 0;font-size:.9rem}
th,td{border:1px solid #ccd;padding:.25rem .5rem;text-align:right;vertical-align:top}
td{white-space:nowrap}th{background:#eef}
.l,.why{text-align:left}td.l,td.why{white-space:normal}td.why{min-width:22rem;max-width:38rem}
img{max-width:100%;height:auto;display:block;margin:.6rem 0}
.row{display:flex;flex-wrap:wrap;gap:0 2rem}.row figure{flex:1 1 28rem;margin:0}
figcaption{font-size:.85rem;color:#555}
.missing{color:#a33;font-style:italic}
code{font-size:.9em}
"""


# ---- small helpers -------------------------------------------------------------------------

def _json(path: Path) -> Any | None:
    """The parsed JSON file, or None when it does not exist (a stage not run yet)."""
    return json.loads(path.read_text()) if path.is_file() else None


def _g(x: float | None, digits: int = 3) -> str:
    return "–" if x is None else f"{x:.{digits}g}"


def _table(head: Sequence[str], rows: Sequence[Sequence[Any]],
           left: Collection[int] = (0,), why: bool = False) -> str:
    """An HTML table: numbers right-aligned, the ``left`` columns text, the last prose (why)."""
    def cell(k: int, value: Any, tag: str) -> str:
        cls = "why" if why and k == len(head) - 1 else "l" if k in left else ""
        return f"<{tag}{f' class={cls!r}' if cls else ''}>{html.escape(str(value))}</{tag}>"
    lines = ["<div class='scroll'><table>",
             "<tr>" + "".join(cell(k, h, "th") for k, h in enumerate(head)) + "</tr>"]
    lines += ["<tr>" + "".join(cell(k, v, "td") for k, v in enumerate(r)) + "</tr>"
              for r in rows]
    return "\n".join(lines + ["</table></div>"])


def _beside(rows: Sequence[tuple[str, str, str, str]]) -> str:
    """The comparison table: quantity, ours, the paper's, one sentence on the difference."""
    if not rows:
        return ""
    return ("<h3>Beside the paper</h3>"
            + _table(("quantity", "ours", "paper", "why they differ"), rows,
                     left=(0, 1, 2), why=True))


def _missing(what: str, folder: str) -> str:
    return (f"<p class='missing'>{html.escape(what)}: {NOT_RUN} "
            f"(no <code>{html.escape(folder)}</code>).</p>")


def _not_part(what: str, why: str) -> str:
    """A stage the pipeline leaves out (not one still to come)."""
    return f"<p class='missing'>{html.escape(what)}: not part of this pipeline ({why}).</p>"


def _data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _img(png: bytes, alt: str, caption: str = "") -> str:
    cap = f"<figcaption>{html.escape(caption)}</figcaption>" if caption else ""
    return (f"<figure><img src='{_data_uri(png)}' alt='{html.escape(alt, quote=True)}'>"
            f"{cap}</figure>")


def _img_file(path: Path, alt: str, caption: str = "") -> str:
    """A PNG of a stage folder embedded, or "not run yet" when it is absent."""
    if not path.is_file():
        return _missing(alt, f"{path.parent.name}/{path.name}")
    return _img(path.read_bytes(), alt, caption)


def _flatten(value: Any, prefix: str = "") -> list[tuple[str, str]]:
    """Nested settings as (dotted key, value) rows; lists of scalars stay on one row."""
    if isinstance(value, dict):
        rows = []
        for k, v in value.items():
            rows += _flatten(v, f"{prefix}.{k}" if prefix else str(k))
        return rows
    text = value if isinstance(value, str) else json.dumps(value)
    return [(prefix, text)]


def _times(x: float) -> str:
    return f"{x:.0f}" if x >= 100 else f"{x:.3g}"


def _how_often(ratio: float) -> str:
    """How often ours ruptures against the paper, from the p_f ratio ours / paper's."""
    return "that much more often" if ratio > 1 else f"{_times(1 / ratio)} times less often"


def _fewer(ours: int, theirs: int) -> str:
    """``theirs / ours`` times fewer, or the share when ours is within a factor 2."""
    ratio = theirs / max(ours, 1)
    return (f"{ratio:.0f} times fewer" if ratio >= 2 else
            f"{ours / theirs:.2g} times as many")


def _differs(lo: float, hi: float, printed: float) -> bool:
    """Whether our interval misses every value the paper's printed percentage stands for."""
    return hi < printed - PRINTED or lo > printed + PRINTED


# ---- settings ------------------------------------------------------------------------------

def settings_section(d: Path, pipeline: dict[str, Any]) -> str:
    """Pipeline settings, versions, machine and the stages' wall times."""
    parts = ["<h2 id='settings'>Settings, versions, machine, stages</h2>",
             _table(("key", "value"), _flatten({k: pipeline.get(k) for k in
                                                ("file", "scale", "command")}), left=(0, 1))]
    parts.append("<div class='row'>")
    for key, title in (("pipeline", "Pipeline"), ("versions", "Versions"),
                       ("machine", "Machine")):
        rows = _flatten(pipeline.get(key) or {})
        parts.append(f"<div><h3>{title}</h3>"
                     + (_table(("key", "value"), rows, left=(0, 1)) if rows
                        else _missing(title, f"{PIPELINE}: {key}")) + "</div>")
    parts.append("</div>")
    parts.append("<h3>Stages</h3>")
    stages = (_json(StudyLayout(d).stages) or {}).get("stages")
    if not stages:
        return "\n".join(parts + [_missing("stages", STAGES)])
    rows, total = [], 0.0
    for s in stages:
        done = s.get("status") == "done" and (d / str(s.get("folder", ""))).exists()
        wall = s.get("wall_time_s")
        total += wall if done and wall is not None else 0.0
        rows.append((s.get("name", ""), s.get("kind", ""), s.get("folder", ""),
                     "done" if done else NOT_RUN,
                     "–" if wall is None or not done else f"{wall:.1f}",
                     s.get("finished") or "–"))
    parts.append(_table(("stage", "kind", "folder", "status", "wall time (s)", "finished"),
                        rows, left=(0, 1, 2, 3)))
    parts.append(f"<p>Wall time of the stages done: {total:.0f} s ({total / 3600:.2f} h).</p>")
    return "\n".join(parts)


# ---- step A --------------------------------------------------------------------------------

def sweep_points(d: Path) -> list[dict[str, Any]]:
    """One row per ``sweep/w*`` study: omega_0r, p_f, c.o.v., runs, ruptures, and its power."""
    layout = StudyLayout(d)
    campaigns = {}
    for power in layout.omega_studies(POWER):
        campaign = _json(power.campaign)
        if campaign is not None:
            campaigns[round(study_omega_0r(campaign), 9)] = campaign
    points = []
    for sweep in layout.omega_studies(SWEEP):
        summary = _json(sweep.summary)
        if summary is None:
            continue
        omega = study_omega_0r(summary)
        campaign = campaigns.get(round(omega, 9))
        point = {"omega_0r": omega, "folder": sweep.root, "p_f": summary["p_f"],
                 "cov": summary.get("cov"), "runs": summary.get("n_evaluations"),
                 "ruptures": summary.get("n_failure_evaluations"),
                 "crashes": summary.get("n_crashes"), "threshold": summary.get("threshold"),
                 "power_W": None, "power_se_W": None, "cycles": None, "duration_s": None,
                 "peak_q99_N": None}
        if campaign is not None and campaign.get("cycles"):
            power, cycles = campaign["cycle_power_W"], campaign["cycles"]
            point.update(power_W=power["mean"], power_se_W=power["std"] / math.sqrt(cycles),
                         cycles=cycles, duration_s=campaign["cycle_duration_s"]["mean"],
                         peak_q99_N=campaign.get("cycle_force_peak_q99_N"))
        points.append(point)
    return sorted(points, key=lambda p: p["omega_0r"])


def reference_point(points: Sequence[dict[str, Any]], omega: float) -> dict[str, Any] | None:
    """The sweep point at the reference omega_0r, if the sweep holds it."""
    return next((p for p in points if math.isclose(p["omega_0r"], omega)), None)


def _ratio_sentence(p: dict[str, Any], ref: dict[str, Any], paper_ratio: float) -> str:
    """Our p_f ratio against the reference beside the paper's, with its significance."""
    ratio = p["p_f"] / ref["p_f"]
    sigma = math.hypot(p["cov"] or 0.0, ref["cov"] or 0.0)
    noise = math.exp(Z * sigma)
    measured = (f"our ratio {ratio:.3g} is within the factor {noise:.2g} that {Z:g} c.o.v. "
                "of the two studies allow, so no change is measured" if
                abs(math.log(ratio)) <= Z * sigma else
                f"our p_f changes by {ratio:.3g} (beyond the factor {noise:.2g} of {Z:g} c.o.v.)")
    scaled = ref["p_f"] * paper_ratio
    room = (f"; the paper's factor on our reference p_f would give {scaled:.2g}, "
            "more than a probability can be" if scaled > 1 else "")
    return f"The paper's p_f grows by {_times(paper_ratio)}; {measured}{room}."


def _sweep_beside(points: Sequence[dict[str, Any]], ref: dict[str, Any] | None,
                  omega_ref: float) -> list[tuple[str, str, str, str]]:
    rows = []
    paper_pf = paper.LOSS_PARAMETERS.p_f
    if ref is not None:
        rows.append((f"p_f at the reference omega_0r {omega_ref:g} rad/s",
                     f"{ref['p_f']:.3g} (c.o.v. {_g(ref['cov'], 2)})", f"{paper_pf:.2g}",
                     f"Ours is {_times(ref['p_f'] / paper_pf)} times the paper's: this plant and "
                     f"controller rupture {_how_often(ref['p_f'] / paper_pf)} at the same "
                     "rating, a different system rather than a sampling difference (c.o.v. "
                     f"{_g(ref['cov'], 2)})." if ref["p_f"] > 0 else
                     f"No rupture in {ref['runs']} runs reaches the threshold."))
    for p in points:
        key = next((o for o in PAPER_OMEGA if math.isclose(o / REFERENCE_OMEGA,
                                                           p["omega_0r"] / omega_ref)), None)
        if key is None or ref is None or p is ref:
            continue
        gain_paper, pf_paper = PAPER_OMEGA[key]
        if p["p_f"] > 0 and ref["p_f"] > 0:
            rows.append((f"p_f ratio at {p['omega_0r'] / omega_ref:g} x omega_0r",
                         f"{p['p_f'] / ref['p_f']:.3g}", _times(pf_paper / paper_pf),
                         _ratio_sentence(p, ref, pf_paper / paper_pf)))
        if p["power_W"] is not None and ref["power_W"] is not None:
            gain = p["power_W"] / ref["power_W"] - 1
            se = math.hypot(p["power_se_W"], ref["power_se_W"]) / ref["power_W"]
            rows.append((f"power gain at {p['omega_0r'] / omega_ref:g} x omega_0r",
                         f"{100 * gain:+.1f} % (± {100 * se:.1f})", f"{100 * gain_paper:+.0f} %",
                         f"Our mean cycle goes from {ref['duration_s']:.0f} s to "
                         f"{p['duration_s']:.0f} s "
                         f"({100 * (p['duration_s'] / ref['duration_s'] - 1):+.1f} %) and its "
                         f"power by {100 * gain:+.1f} %, {gain_paper / gain:.2g} times less than "
                         "the paper's gain; the paper gives no cycle durations to say where "
                         "its larger gain comes from." if gain else
                         "Our power does not change."))
    return rows


def _sweep_figure(points: Sequence[dict[str, Any]], omega_ref: float) -> bytes:
    """p_f against omega_0r (log) beside the paper's, and the power gain where measured."""
    with_power = [p for p in points if p["power_W"] is not None]
    ref = reference_point(points, omega_ref)
    fig = figure(figsize=(10, 3.8), layout="constrained")
    axes = fig.subplots(1, 2 if with_power and ref and ref["power_W"] else 1, squeeze=False)[0]
    ax = axes[0]
    shown = [p for p in points if p["p_f"] > 0]
    ax.errorbar([p["omega_0r"] for p in shown], [p["p_f"] for p in shown],
                yerr=[[p["p_f"] * min(p["cov"] or 0.0, 0.99) for p in shown],
                      [p["p_f"] * (p["cov"] or 0.0) for p in shown]],
                fmt="o-", color="C0", capsize=3, label="ours (±1 c.o.v.)")
    ax.plot([o / REFERENCE_OMEGA * omega_ref for o in PAPER_OMEGA],
            [v[1] for v in PAPER_OMEGA.values()], "k^--", label="paper")
    ax.set_yscale("log")
    ax.set_xlabel("omega_0r (rad/s)")
    ax.set_ylabel("p_f per pumping cycle")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    if len(axes) > 1:
        ax = axes[1]
        ax.errorbar([p["omega_0r"] for p in with_power],
                    [100 * (p["power_W"] / ref["power_W"] - 1) for p in with_power],
                    yerr=[100 * p["power_se_W"] / ref["power_W"] for p in with_power],
                    fmt="o-", color="C0", capsize=3, label="ours (± standard error)")
        ax.plot([o / REFERENCE_OMEGA * omega_ref for o in PAPER_OMEGA],
                [100 * v[0] for v in PAPER_OMEGA.values()], "k^--", label="paper")
        ax.set_xlabel("omega_0r (rad/s)")
        ax.set_ylabel("mean cycle power gain (%)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return png(fig)


def _ccdf_figure(curves: Sequence[tuple[str, dict[str, Any], str]]) -> bytes:
    """Every study's CCDF P(g >= x) on one semilog axis; the failure threshold dotted."""
    fig = figure(figsize=(8, 4.2), layout="constrained")
    ax = fig.subplots()
    for k, (label, ccdf, style) in enumerate(curves):
        shown = [q for q in ccdf["points"] if q["p"] > 0]
        ax.step([q["g"] for q in shown], [q["p"] for q in shown], where="post", ls=style,
                color=f"C{k % 10}", label=label)
    for threshold in {c[1]["threshold"] for c in curves}:
        ax.axvline(threshold, color="C3", lw=1.0, ls=":")
    ax.set_yscale("log")
    ax.set_xlabel("x (g: the upset signal's maximum over a cycle)")
    ax.set_ylabel("P(g ≥ x)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return png(fig)


def sweep_section(d: Path, points: Sequence[dict[str, Any]], omega_ref: float,
                  power_run: bool = True) -> str:
    """Step A: the p_f-vs-omega_0r table and figure, the CCDFs, the paper's points beside."""
    parts = ["<h2 id='sweep'>Step A: p_f against omega_0r</h2>"]
    if not points:
        return "\n".join(parts + [_missing("the omega_0r sweep", "sweep/w*/summary.json")])
    ref = reference_point(points, omega_ref)
    rows = []
    for p in points:
        gain = (None if p["power_W"] is None or ref is None or ref["power_W"] is None
                else p["power_W"] / ref["power_W"] - 1)
        ratio = p["p_f"] / ref["p_f"] if ref and ref["p_f"] > 0 else None
        rows.append((f"{p['omega_0r']:g}", f"{p['p_f']:.3g}", _g(p["cov"], 2), p["runs"],
                     p["ruptures"], p["crashes"],
                     "–" if p["power_W"] is None else
                     f"{p['power_W']:.0f} ± {p['power_se_W']:.0f} ({p['cycles']})",
                     "–" if gain is None else f"{100 * gain:+.1f} %", _g(ratio)))
    parts.append(_table(("omega_0r (rad/s)", "p_f", "c.o.v.", "runs", "rupture runs",
                         "crashes", "mean cycle power (W, cycles)", "power gain",
                         "p_f ratio"), rows, left=()))
    if not power_run:
        parts.append(_not_part("the power campaigns", "power.run is false"))
    elif not any(p["power_W"] is not None for p in points):
        parts.append(_missing("the power campaigns", "power/w*/campaign.json"))
    parts.append("<p>p_f: upset per pumping cycle by subset simulation, its in-run c.o.v.; "
                 "rupture runs: distinct runs in the failure domain; power: the Monte Carlo "
                 "campaign's mean cycle power ± its standard error. Gains and ratios against "
                 f"omega_0r = {omega_ref:g} rad/s.</p>")
    parts.append(_img(_sweep_figure(points, omega_ref), "p_f and power gain against omega_0r",
                      "Left: p_f per cycle; right: mean cycle power gain; the paper's points "
                      "(Fig. power_gain_over_reliab_loss) black."))
    parts.append(_beside(_sweep_beside(points, ref, omega_ref)))
    curves = [(f"omega_0r {p['omega_0r']:g}", c, "-") for p in points
              if (c := _json(p["folder"] / "ccdf.json")) is not None]
    curves += [(name, c, "--") for name in ("train_ss", "test_ss")
               if (c := _json(d / name / "ccdf.json")) is not None]
    parts.append("<h3>CCDFs</h3>")
    parts.append(_img(_ccdf_figure(curves), "CCDFs of every study",
                      "P(g ≥ x) of every sweep study (solid) and of the training and test "
                      "studies (dashed); the failure threshold dotted.") if curves
                 else _missing("CCDFs", "sweep/w*/ccdf.json"))
    return "\n".join(parts)


def studies_section(d: Path) -> str:
    """The training and test subset simulations beside the paper's."""
    parts = ["<h2 id='studies'>Step A: training and test studies</h2>"]
    layout = StudyLayout(d)
    summaries = {"train_ss": _json(layout.train_ss.summary),
                 "test_ss": _json(layout.test_ss.summary)}
    rows = [(name, s.get("seed"), f"{s['p_f']:.3g}", _g(s.get("cov"), 2), s["n_evaluations"],
             s["n_failure_samples"], s["n_failure_evaluations"])
            for name, s in summaries.items() if s is not None]
    if rows:
        parts.append(_table(("study", "seed", "p_f", "c.o.v.", "runs", "rupture samples",
                             "rupture runs"), rows))
    for name, s in summaries.items():
        if s is None:
            parts.append(_missing(f"the {name.split('_')[0]} study", f"{name}/summary.json"))
    train, test = summaries["train_ss"], summaries["test_ss"]
    beside = []
    if train is not None:
        beside.append(("training ruptures (runs)", f"{train['n_failure_samples']} "
                       f"({train['n_evaluations']} runs)",
                       f"{paper.TRAINING_RUPTURES} ({paper.TRAINING_CYCLES} runs)",
                       f"Our study ran {train['n_evaluations']} cycles against the paper's "
                       f"{paper.TRAINING_CYCLES}, so step B learns from "
                       + _fewer(train["n_failure_samples"], paper.TRAINING_RUPTURES)
                       + " rupture samples."))
    if test is not None and test["n_failure_evaluations"]:
        n = test["n_failure_evaluations"]
        beside.append(("test rupture runs to replay", str(n), str(paper.N_FN_TRIALS),
                       f"With {n} ruptures against the paper's {paper.N_FN_TRIALS}, step C's "
                       "miss rates carry intervals about "
                       f"{math.sqrt(paper.N_FN_TRIALS / n):.2g} times as wide (1/sqrt(N))."))
    if train is not None and test is not None:
        sigma = math.hypot(train.get("cov") or 0.0, test.get("cov") or 0.0)
        ratio = test["p_f"] / train["p_f"] if train["p_f"] > 0 else math.inf
        agree = abs(math.log(ratio)) <= Z * sigma if 0 < ratio < math.inf else False
        beside.append(("test against training p_f", f"{ratio:.3g}", "–",
                       "The two independent studies agree within "
                       f"{Z:g} c.o.v." if agree else
                       f"The two independent studies differ by more than {Z:g} c.o.v."))
    parts.append(_beside(beside))
    return "\n".join(parts)


# ---- step B --------------------------------------------------------------------------------

def _features(model: Path) -> list[dict[str, str]]:
    with open(model / "features.csv", newline="") as f:
        return list(csv.DictReader(f))


def _stop(md: Path) -> tuple[str, float, float] | None:
    """The rejected next feature of features.md, its cumulative MCC and relative gain."""
    match = re.search(r"Stopped before `([^`]+)`: cumulative MCC ([-0-9.]+), relative gain "
                      r"([-+]?[0-9.]+(?:e[-+]?[0-9]+)?)", md.read_text()) if md.is_file() else None
    return None if match is None else (match[1], float(match[2]), float(match[3]))


def segments_row(nominal: int, runs: int, training: dict[str, Any]
                 ) -> tuple[str, str, str, str]:
    """Nominal windows per 3e4 cycles beside the paper's 7.1e5, and the other reading's.

    The other segmentation's count is scaled by the ratio of the shifts (each cycle gives
    about its length over Delta T_s windows), so it is an estimate.
    """
    from ..pipeline import window_shifts

    shift, reading = float(training["window_shift"]), training.get("segmentation", "disjoint")
    other = "disjoint" if reading == "overlapping" else "overlapping"
    other_shift = window_shifts()[other]
    ours = nominal * paper.TRAINING_CYCLES / runs
    estimate = ours * shift / other_shift
    fits = reading if abs(math.log(ours / paper.TRAINING_WINDOWS)) <= abs(
        math.log(estimate / paper.TRAINING_WINDOWS)) else other
    return (f"nominal windows per {paper.TRAINING_CYCLES:.0e} cycles", f"{ours:.3g}",
            f"{paper.TRAINING_WINDOWS:.2g}",
            f"{nominal} nominal windows from {runs} cycles, {reading} (Delta T_s {shift:g} s); "
            f"{other} windows (Delta T_s {other_shift:g} s) would give about {estimate:.2g}. "
            f"The paper's count fits the {fits} reading; its text describes overlapping "
            "windows.")


def model_section(d: Path, upset_runs: int | None, trained: bool = True,
                  segments: tuple[str, str, str, str] | None = None) -> str:
    """Step B: the ordered feature list beside the paper's, convergence, confusion matrix,
    and the nominal windows per 3e4 cycles (``segments``, :func:`segments_row`)."""
    model = d / "model"
    parts = ["<h2 id='model'>Step B: the predictor</h2>"]
    if not trained:
        return "\n".join(parts + [_not_part("the trained model", "no svm among its "
                                                                  "predictors")])
    if not (model / "features.csv").is_file():
        return "\n".join(parts + [_missing("the trained model", "model/features.csv")])
    ours = _features(model)
    rows = []
    for k in range(max(len(ours), len(paper.FEATURES))):
        o = ours[k] if k < len(ours) else None
        p = paper.FEATURES[k] if k < len(paper.FEATURES) else None
        rows.append((k + 1, o["feature"] if o else "", f"{float(o['mcc']):.4f}" if o else "",
                     p[0] if p else "", f"{p[1]:.4g}" if p else ""))
    parts.append(_table(("#", "ours", "CV MCC", "paper (Table featue_table)", "paper's MCC"),
                        rows, left=(1, 3)))
    stop = _stop(model / "features.md")
    if stop:
        parts.append(f"<p>Stopped before {html.escape(stop[0])}: cumulative MCC {stop[1]:.4f}, "
                     f"relative gain {stop[2]:.2e}.</p>")
    if ours:
        last = float(ours[-1]["mcc"])
        learnt = (f"With {upset_runs} rupture runs to learn from against the paper's "
                  f"{paper.TRAINING_RUPTURES} ruptures, our" if upset_runs is not None
                  else "Our")
        next_one = ("" if stop is None else f" (the next, {stop[0]}, "
                    + ("lowered the CV MCC)" if stop[2] < 0 else
                       "gained less than the stop criterion)"))
        parts.append(_beside([(
            "features selected, final CV MCC", f"{len(ours)}, {last:.3f}",
            f"{len(paper.FEATURES)}, {paper.FEATURES[-1][1]:.4g}",
            f"{learnt} selection stopped after {len(ours)} features at MCC {last:.3f}"
            f"{next_one}; both lists start from the tether force."),
            *([segments] if segments else [])]))
    parts.append("<div class='row'>"
                 + _img_file(model / "selection.png", "selection convergence",
                             "Cumulative CV MCC over the selected features.")
                 + _img_file(model / "confusion.png", "confusion matrix",
                             "Hold-out windows: rows true, columns predicted.")
                 + "</div>")
    return "\n".join(parts)


# ---- step C --------------------------------------------------------------------------------

Q99_SAME = 0.005
"""0.99 quantiles of the cycle peak ratio closer than this (half a percentage point of
F_set) read as the paper's."""


def _fp_sentence(r: dict[str, Any], ref: dict[str, Any], q99: float | None) -> str:
    """Why our Pr(FP) differs from the paper's, from the counts and the nominal peaks."""
    k, n, ci = r["n_false_alarms"], r["n_fp_trials"], r["pr_fp_ci"]
    if not _differs(*ci, ref["pr_fp"]):
        return (f"The paper's {percent(ref['pr_fp'])} lies in our 95 % interval from {n} cycles"
                + (f" (0 of {n} bounds Pr(FP) only below {percent(ci[1])})." if k == 0 else "."))
    times = (f"{_times(r['pr_fp'] / ref['pr_fp'])} times" if ref["pr_fp"] > 0
             else "above the 0.005 % under")
    if r["kind"] == "threshold" and q99 is not None:
        where = "below" if r["margin"] < q99 else "above"
        quantiles = (f"F_set + {100 * q99:.1f} % against the paper's F_set + "
                     f"{100 * paper.PEAK_Q99_MARGIN:g} %")
        if abs(q99 - paper.PEAK_Q99_MARGIN) < Q99_SAME:
            return (f"Ours is {times} the paper's, outside our 95 % interval"
                    f"{percent_interval(ci)} %, though the 0.99 quantiles of the nominal cycle "
                    f"peaks agree ({quantiles}): the difference lies in the tail above them.")
        spread = "wider" if q99 > paper.PEAK_Q99_MARGIN else "narrower"
        return (f"Ours is {times} the paper's: our nominal cycle peaks spread {spread}, their "
                f"0.99 quantile is {quantiles} (this threshold lies {where} it).")
    return (f"Ours ({k} of {n}) is {times} the paper's, outside our 95 % interval"
            f"{percent_interval(ci)} %.")


def _test_ss_fp_sentence(r: dict[str, Any]) -> str:
    """The reading of Pr(FP) counted in the test study's non-rupture runs."""
    counted_in = (f"Counted in the {r['n_fp_test_ss_trials']} runs of the test study that did "
                  "not rupture, the reading 764 + 20 803 = 21 567 suggests")
    rate = (f": subset-simulation samples lean towards the rupture region, so this reads "
            f"{_times(r['pr_fp_test_ss'] / r['pr_fp'])} times our Monte Carlo rate"
            if r["pr_fp"] else "")
    return (f"{counted_in}{rate}. The paper's text counts false alarms \"in a separate Monte "
            "Carlo simulation run\" (Sec. Upset Condition Prediction), our first column.")


def _fn_sentence(r: dict[str, Any], ref: dict[str, Any], rows: Sequence[dict[str, Any]],
                 features: Sequence[str]) -> str:
    """Why our Pr(not prevented | rupture) differs from the paper's, from the counts."""
    k, n, ci = r["n_missed"], r["n_fn_trials"], r["pr_fn_ci"]
    paper_n = ref["n_fn_trials"]
    if not _differs(*ci, ref["pr_fn"]):
        if k == 0:
            return (f"None of our {n} ruptures is missed, which bounds Pr(FN) only below "
                    f"{percent(ci[1], 1)} (about 3/{n}); the paper replayed {paper_n}.")
        return (f"The paper's {percent(ref['pr_fn'])} lies in our 95 % interval from {n} "
                f"ruptures (the paper's {paper_n}).")
    if r["kind"] == "threshold":
        lower = [t for t in rows if t["kind"] == "threshold" and t["margin"] < r["margin"]]
        if lower:
            low = min(lower, key=lambda t: t["margin"])
            if low["n_missed"] >= k:
                return (f"A lower threshold warns no later, yet F_set + {100 * low['margin']:g} % "
                        f"misses {low['n_missed']} of {n} too: warning that much earlier "
                        "prevents none of them, so the limit is how fast this plant and "
                        "controller unload the tether, not this threshold's timing.")
            return (f"At the lower F_set + {100 * low['margin']:g} % (an earlier warning) "
                    f"{k - low['n_missed']} fewer ruptures are missed and {low['n_missed']} "
                    f"of {n} remain, so part of our misses are late warnings.")
    if r["kind"] == "svm" and features:
        return (f"Our SVM on {', '.join(features)} misses {k} of {n}, outside the 95 % "
                f"interval{percent_interval(ci)} %; the paper's, on {len(paper.FEATURES)} features "
                f"learnt from {paper.TRAINING_RUPTURES} ruptures, misses {percent(ref['pr_fn'])}.")
    return (f"The paper's {percent(ref['pr_fn'])} lies outside our 95 % interval"
            f"{percent_interval(ci)} % "
            f"from {n} ruptures, so the difference is not sampling"
            + ("; no lower threshold was flown to tell late warnings from ruptures the "
               "avoidance cannot prevent." if r["kind"] == "threshold" else "."))


Detection = tuple[list[dict[str, Any]], dict[str, Any]]
"""The evaluation's rows and its header (:func:`detection_rows`)."""


def detection_rows(d: Path) -> Detection | None:
    """The evaluation's rows (with kind, margin, paper row, intervals) and its header."""
    path = StudyLayout(d).evaluate.detection
    if not path.is_file():
        return None
    rows, _ = load_table(path)
    rows = check_rows(rows)
    for r in rows:
        for key in ("fp", "fn"):
            k = r.get("n_false_alarms" if key == "fp" else "n_missed")
            r[f"pr_{key}_ci"] = confidence_interval(k, r[f"n_{key}_trials"]) \
                if k is not None else None
    header = {k: v for k, v in json.loads(path.read_text()).items() if k != "predictors"}
    return rows, header


def _q99_row(first: float | None, endurance: float | None) -> tuple[str, str, str, str]:
    """The 0.99 quantile of the nominal cycle peak, the paper's reading and the endurance one."""
    ours = "; ".join(f"F_set + {100 * q:.1f} % ({where})" for q, where in (
        (first, "first SS level"), (endurance, "endurance campaign")) if q is not None)
    return ("0.99 quantile of the cycle peak F_t", ours,
            f"F_set + {100 * paper.PEAK_Q99_MARGIN:g} % (first SS level)",
            "The paper sets its thresholds above the 0.99 quantile of the peaks of its first "
            "subset-simulation level (plain Monte Carlo cycles); the endurance reading is the "
            "same quantile over the cycles of the reference power campaign.")


def detection_section(loaded: Detection | None, q99_endurance: float | None,
                      features: Sequence[str]) -> str:
    """Step C: the detection table beside Table up_det_p, every difference in a sentence.

    Pr(FP) in both readings: over Monte Carlo nominal cycles (ours) and over the test
    study's non-rupture runs (the paper's likely one); the peak quantile the thresholds
    are judged against is the first SS level's where the evaluation has it.
    """
    parts = ["<h2 id='detection'>Step C: predictors in the loop</h2>"]
    if loaded is None:
        return "\n".join(parts + [_missing("the evaluation", "evaluate/detection.json")])
    rows, header = loaded
    q99_first = header.get("peak_q99_first_level")
    q99 = q99_first if q99_first is not None else q99_endurance
    table = []
    for r in rows:
        ref = paper.row(r["paper"]) if r["paper"] else None
        energy, p_em = r.get("energy_per_false_alarm_J"), r.get("p_em_W")
        table.append((
            r["predictor"], counted(r, "fp"), counted(r, "fp_test_ss"),
            percent(r.get("pr_fp_eq")),
            percent(ref and ref["pr_fp"]), counted(r, "fn"),
            percent(ref and ref["pr_fn"]), percent(r.get("avoided_fraction"), 1),
            "–" if energy is None else f"{energy / 1e3:.0f} kJ",
            "–" if p_em is None else f"{p_em / 1e3:.2f} kW"))
    parts.append(_table(("predictor", "Pr(FP), Monte Carlo cycles (k/n, 95 % interval)",
                         "Pr(FP), test study's non-rupture runs (k/n, 95 %)",
                         "Pr(FP) Eq. pr_false_pos", "paper", "Pr(not prevented | rupture)",
                         "paper", "avoided", "energy per false alarm", "P_em"), table))
    parts.append(f"<p>Test study p_f {_g(header.get('p_f_test_study'))}; "
                 f"{header.get('fp_seeds')} nominal cycles flown from seed "
                 f"{header.get('first_seed')}; F_set,traction "
                 f"{header.get('force_set_traction', '–'):g} N; the paper counted its Pr(FP) in "
                 f"{paper.N_FP_TRIALS} cycles and replayed {paper.N_FN_TRIALS} ruptures.</p>")
    beside = [_q99_row(q99_first, q99_endurance)] if q99 is not None else []
    for r in rows:
        ref = paper.row(r["paper"]) if r["paper"] else None
        if ref is None or r["kind"] == "none":
            continue
        if r["pr_fp_ci"] is not None:
            beside.append((f"{r['predictor']}: Pr(FP)", percent(r["pr_fp"]), percent(ref["pr_fp"]),
                           _fp_sentence(r, ref, q99)))
        if r.get("n_fp_test_ss_trials"):
            beside.append((f"{r['predictor']}: Pr(FP), the paper's reading",
                           counted(r, "fp_test_ss"), percent(ref["pr_fp"]),
                           _test_ss_fp_sentence(r)))
        if r["pr_fn_ci"] is not None:
            beside.append((f"{r['predictor']}: Pr(not prevented | rupture)", percent(r["pr_fn"]),
                           percent(ref["pr_fn"]), _fn_sentence(r, ref, rows, features)))
    parts.append(_beside(beside))
    return "\n".join(parts)


def loss_inputs_section(loaded: Detection | None, ref: dict[str, Any] | None) -> str:
    """Table param_ranges beside what this study measured: the sample averages the measured
    ranking uses (the evaluation's nominal cycles and false alarms), the reference power
    campaign's beside them."""
    parts = ["<h3>The loss inputs (Table param_ranges)</h3>",
             "<p>The ranking with the paper's inputs uses the paper's column; the ranking with "
             "our measured inputs the sample averages of our Monte Carlo cycles (as the paper "
             "estimates its own), each predictor's own P_em where it has false alarms.</p>"]
    p_em = [r["p_em_W"] for r in loaded[0] if r.get("p_em_W") is not None] if loaded else []
    sample = (loaded[1].get("loss_inputs") or {}) if loaded else {}
    params = paper.LOSS_PARAMETERS
    rows = []
    if p_em:
        pooled = (f"; {sample['P_em'] / 1e3:.2f} kW over all {sample['n_false_alarms']} "
                  "false alarms" if sample.get("P_em") is not None else "")
        rows.append(("P_em", f"{min(p_em) / 1e3:.2f}–{max(p_em) / 1e3:.2f} kW{pooled}",
                     f"{params.P_em / 1e3:g} kW",
                     "Ours is measured per predictor, the cycle's energy lost to its false "
                     "alarms over the cycle's duration; the paper's is one average."))
    campaign = ref if ref is not None and ref["power_W"] is not None else None
    for key, unit, scale, paper_value in (("P_pc", "kW", 1e3, params.P_pc),
                                          ("t_pc", "min", 60.0, params.t_pc)):
        values = []
        if sample.get(key) is not None:
            values.append(f"{sample[key] / scale:.2f} {unit} ({sample['n_cycles']} nominal "
                          "cycles of the evaluation)")
        if campaign is not None:
            value = campaign["power_W" if key == "P_pc" else "duration_s"]
            values.append(f"{value / scale:.2f} {unit} (power campaign, "
                          f"{campaign['cycles']} cycles)")
        if values:
            first = sample.get(key) if sample.get(key) is not None else value
            rows.append((key, "; ".join(values), f"{paper_value / scale:g} {unit}",
                         f"{100 * (first / paper_value - 1):+.0f} % of the paper's: our plant "
                         "and controller are not the paper's code, and the cause is not "
                         "isolated here."))
    p_f = loaded[1].get("p_f_test_study") if loaded else None
    if p_f:
        rows.append(("p_f", f"{p_f:.3g}", f"{params.p_f:.2g}",
                     f"Our test study's p_f is {_times(p_f / params.p_f)} times the paper's, so "
                     "with our inputs a miss weighs that much more in the loss."))
    return "\n".join(parts + [_beside(rows) if rows else
                              _missing("the loss inputs", "evaluate/ and power/")])


def _spans(spans: Sequence[dict[str, Any]]) -> str:
    return ", ".join(f"{s['predictor']} from {s['from_days']:.3g} to {s['to_days']:.3g} d"
                     for s in spans)


def _ranking_sentence(result: dict[str, Any]) -> str:
    """Why our lowest-loss predictors differ from the paper's, from their detection rates."""
    ours, theirs = result["lowest_loss"], result["paper_lowest_loss"]
    rows = {p["predictor"]: p for p in result["predictors"]}
    lead, p_f = rows[ours[0]["predictor"]], result["loss_parameters"]["p_f"]
    text = ("At short downtimes the loss is almost only the false-alarm term and "
            f"{lead['predictor']} leads")
    if lead["paper"] == theirs[0]["predictor"] and len(ours) > 1 and len(theirs) > 1:
        ref = paper.row(lead["paper"])
        return (f"{text}, as the paper's {ref['predictor']} does; it misses "
                f"{percent(lead['pr_fn'], 1)} of the ruptures against the paper's "
                f"{percent(ref['pr_fn'])}, so the miss term (p_f {p_f:.2g} x Pr(not prevented) x "
                f"downtime) lets {ours[1]['predictor']} overtake it at "
                f"{ours[1]['from_days']:.3g} d, not {theirs[1]['from_days']:.3g} d.")
    if len(ours) == 1:
        return f"{text} over the whole range."
    return (f"{text} (the paper: {theirs[0]['predictor']}); the miss term, p_f {p_f:.2g} x "
            f"Pr(not prevented) x downtime, grows until {ours[-1]['predictor']} leads from "
            f"{ours[-1]['from_days']:.3g} d.")


def ranking_section(d: Path) -> str:
    """The rankings with the paper's and with our loss inputs, their figures."""
    parts = ["<h2 id='ranking'>Step C: loss over downtime</h2>"]
    fp_fn_shown = None
    for measured, title in ((False, "With the paper's loss inputs"),
                            (True, "With our measured inputs")):
        ranking = StudyLayout(d).ranking(measured)
        folder = ranking.root.name
        parts.append(f"<h3>{title} (<code>{folder}/</code>)</h3>")
        result = _json(ranking.ranking_json)
        if result is None:
            parts.append(_missing(title.lower(), f"{folder}/{ranking.ranking_json.name}"))
            continue
        lp = result["loss_parameters"]
        p_em = ("each predictor's measured P_em" if result["measured_p_em"]
                else f"P_em {lp['P_em']:g} W")
        parts.append(f"<p>p_f {lp['p_f']:.3g}, {html.escape(p_em)}, "
                     f"P_pc {lp['P_pc']:g} W, t_pc {lp['t_pc']:g} s, E_misc {lp['E_misc']:g} J."
                     "</p>")
        parts.append(_beside([("lowest loss over downtime", _spans(result["lowest_loss"]),
                               _spans(result["paper_lowest_loss"]), _ranking_sentence(result))]))
        figures = [_img_file(ranking.root / "loss_over_downtime.png", "loss over downtime",
                             "L / E_pc over the downtime after a rupture: the paper's (left), "
                             "ours (right).")]
        fp_fn = ranking.root / "fp_fn_curve.png"
        if fp_fn.is_file() and fp_fn.read_bytes() != fp_fn_shown:
            fp_fn_shown = fp_fn.read_bytes()
            figures.append(_img(fp_fn_shown, "fp fn curve",
                                "Pr(not prevented | rupture) over Pr(FP), ours beside the "
                                "paper's (grey)."))
        parts += figures
    return "\n".join(parts)


def case_section(d: Path, rows: Sequence[dict[str, Any]] | None) -> str:
    """The case figure: one test rupture flown without and with the avoidance."""
    parts = ["<h2 id='case'>Step C: one rupture, without and with the avoidance</h2>"]
    case = _json(StudyLayout(d).case.case_json)
    if case is None or not (d / "case" / "case.png").is_file():
        return "\n".join(parts + [_missing("the case figure", "case/case.png, case/case.json")])
    verdict = "avoided" if case.get("avoided") else "not avoided"
    parts.append(f"<p>Test rupture {html.escape(str(case.get('test_id')))} flown with "
                 f"<code>{html.escape(str(case.get('predictor')))}</code>: {verdict}.</p>")
    parts.append(_img_file(d / "case" / "case.png", "case figure"))
    svm = next((r for r in rows or () if r["kind"] == "svm"), None)
    why = ("The paper shows one rupture its SVM avoids; "
           + (f"our SVM avoids {percent(svm['avoided_fraction'], 0)} of the test ruptures, "
              f"this case is flown with {case.get('predictor')}." if svm is not None
              and svm.get("avoided_fraction") is not None else
              f"this case is flown with {case.get('predictor')}."))
    parts.append(_beside([("case", f"{case.get('predictor')}, {verdict}", "SVM, avoided",
                           why)]))
    return "\n".join(parts)


# ---- the headline ---------------------------------------------------------------------------

def _rates(rows: Sequence[dict[str, Any]], key: str) -> tuple[str, str]:
    """The thresholds' rates in order of margin, ours (with the trials) and the paper's."""
    line = sorted((r for r in rows if r["kind"] == "threshold" and r["paper"]),
                  key=lambda r: r["margin"])
    if not line or all(r.get(f"pr_{key}") is None for r in line):
        return "–", "–"
    n = max(r.get(f"n_{key}_trials") or 0 for r in line)
    return (" / ".join(percent(r.get(f"pr_{key}")) for r in line) + f" ({n})",
            " / ".join(percent(paper.row(r["paper"])[f"pr_{key[:2]}"]) for r in line))


def headline_section(d: Path, points: Sequence[dict[str, Any]], ref: dict[str, Any] | None,
                     omega_ref: float, loaded: Detection | None,
                     train: dict[str, Any] | None) -> str:
    """The results that answer the paper's questions, ours beside its, first on the page;
    each section below has the reading of every difference."""
    rows: list[tuple[str, str, str]] = []
    if ref is not None:
        rows.append((f"p_f per cycle at omega_0r {omega_ref:g} rad/s",
                     f"{ref['p_f']:.3g} (c.o.v. {_g(ref['cov'], 2)})",
                     f"{paper.LOSS_PARAMETERS.p_f:.2g}"))
        double = next((p for p in points if math.isclose(p["omega_0r"], 2 * omega_ref)), None)
        gain, pf = PAPER_OMEGA[2 * REFERENCE_OMEGA]
        if double is not None and ref["p_f"] > 0:
            power = ("" if double["power_W"] is None or ref["power_W"] is None else
                     f", power {100 * (double['power_W'] / ref['power_W'] - 1):+.1f} %")
            rows.append(("at 2 x omega_0r: p_f ratio, power gain",
                         f"x {double['p_f'] / ref['p_f']:.3g}{power}",
                         f"x {pf / paper.LOSS_PARAMETERS.p_f:.3g}, power {100 * gain:+.0f} %"))
    if train is not None:
        rows.append(("training study: rupture runs (runs)",
                     f"{train['n_failure_evaluations']} ({train['n_evaluations']})",
                     f"{paper.TRAINING_RUPTURES} ({paper.TRAINING_CYCLES})"))
    model = d / "model"
    if (model / "features.csv").is_file():
        ours = _features(model)
        rows.append(("SVM: features selected, CV MCC",
                     f"{len(ours)}, {float(ours[-1]['mcc']):.3f}" if ours else "0",
                     f"{len(paper.FEATURES)}, {paper.FEATURES[-1][1]:.4g}"))
    if loaded is not None:
        det = loaded[0]
        fp, fp_paper = _rates(det, "fp")
        fn, fn_paper = _rates(det, "fn")
        test_ss = _rates(det, "fp_test_ss")[0]
        rows += [("Pr(FP), thresholds F_set + 8 .. 16 % (cycles)", fp, fp_paper),
                 *([("Pr(FP), the same, test study's non-rupture runs", test_ss, fp_paper)]
                   if test_ss != "–" else []),
                 ("Pr(not prevented | rupture), the same (ruptures)", fn, fn_paper)]
        for r in det:
            if r["kind"] == "svm" and r["paper"]:
                ref_svm = paper.row(r["paper"])
                rows.append(("SVM: Pr(FP), Pr(not prevented | rupture)",
                             f"{percent(r['pr_fp'])}, {percent(r['pr_fn'])}",
                             f"{percent(ref_svm['pr_fp'])}, {percent(ref_svm['pr_fn'])}"))
    for measured, what in ((False, "the paper's inputs"), (True, "our measured inputs")):
        result = _json(StudyLayout(d).ranking(measured).ranking_json)
        if result is not None:
            rows.append((f"lowest loss, {what}", _spans(result["lowest_loss"]),
                         _spans(result["paper_lowest_loss"]) if not measured else "–"))
    parts = ["<h2 id='headline'>Headline results beside the paper's</h2>"]
    if not rows:
        return "\n".join(parts + [_missing("the results", "sweep/, evaluate/")])
    return "\n".join(parts + [_table(("quantity", "ours", "paper"), rows, left=(0, 1, 2)),
                              "<p>Every number with its reading follows below; the settings, "
                              "versions and wall times are at the end.</p>"])


# ---- the page ------------------------------------------------------------------------------

def is_study(directory: str | Path) -> bool:
    """Whether ``directory`` is a ``kiteguard study`` output (it has a pipeline.json)."""
    return StudyLayout(directory).pipeline.is_file()


def _upset_line(upset: dict[str, Any] | None) -> str:
    """What the study counted as its upset; the report's "rupture" means that upset."""
    if not upset:
        return ""
    kind = upset.get("kind", "rupture")
    sense = "below" if "below" in upset else "above"
    hold = f" for {upset['for']:g} s" if upset.get("for") else ""
    text = (f"The upset of this study ({kind}): {upset.get('signal')} {sense} "
            f"{upset.get(sense):g}{hold} in a pumping cycle.")
    if kind != "rupture":
        text += " Where this report says rupture it means this upset."
    return f"<p><strong>{html.escape(text)}</strong></p>"


def render(directory: str | Path) -> str:
    """The report page of the study in ``directory`` as an HTML string."""
    from .mechanism_report import case_traces_section, mechanism_section

    d = Path(directory)
    pipeline = _json(StudyLayout(d).pipeline)
    if pipeline is None:
        raise FileNotFoundError(f"{d}: no {PIPELINE} (not a study directory)")
    settings = pipeline.get("pipeline") or {}
    omega_ref = float(settings.get("reference_omega_0r", REFERENCE_OMEGA))
    points = sweep_points(d)
    ref = reference_point(points, omega_ref)
    q99 = None
    loaded = detection_rows(d)
    force_set = loaded[1].get("force_set_traction") if loaded else None
    if ref is not None and ref["peak_q99_N"] is not None and force_set:
        q99 = ref["peak_q99_N"] / force_set - 1
    features = [r["feature"] for r in _features(d / "model")] \
        if (d / "model" / "features.csv").is_file() else []
    train = _json(StudyLayout(d).train_ss.summary)
    trained = _json(StudyLayout(d).model.train_json)
    segments = (segments_row(trained["n_windows"]["nominal"], train["n_evaluations"],
                             settings["training"])
                if trained and train and "window_shift" in settings.get("training", {})
                else None)
    sections = [
        headline_section(d, points, ref, omega_ref, loaded, train),
        sweep_section(d, points, omega_ref,
                      bool((settings.get("power") or {}).get("run", True))),
        studies_section(d),
        model_section(d, train["n_failure_evaluations"] if train else None,
                      any(p.split(":")[0] == "svm"
                          for p in settings.get("predictors", ["svm"])), segments),
        detection_section(loaded, q99, features),
        mechanism_section(d),
        loss_inputs_section(loaded, ref),
        ranking_section(d),
        case_section(d, loaded[0] if loaded else None),
        case_traces_section(d, Upset.from_json(settings.get("upset") or TETHER_RUPTURE.to_json())),
        settings_section(d, pipeline),
    ]
    nav = "".join(f"<a href='#{a}'>{t}</a>" for a, t in (
        ("headline", "Headline"), ("sweep", "p_f vs omega_0r"), ("studies", "Studies"),
        ("model", "Predictor"), ("detection", "Detection"), ("mechanism", "Mechanism"),
        ("ranking", "Loss"), ("case", "Case"), ("settings", "Settings")))
    now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    title = f"kiteguard study report: {d.resolve().name}"
    return "\n".join([
        "<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
        "<meta name='viewport' content='width=device-width, initial-scale=1'>",
        f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f"<p>Steps A → B → C of Rapp &amp; Schmehl, upset avoidance; pipeline "
        f"<code>{html.escape(str(pipeline.get('file')))}</code>, scale "
        f"{html.escape(str(pipeline.get('scale')))}"
        + (f" ({html.escape(pipeline['scale_description'])})"
           if pipeline.get("scale_description") else "") + f"; report written {now}.</p>",
        _upset_line(settings.get("upset")),
        f"<nav>{nav}</nav>", *sections, "</body></html>", ""])


def write_report(directory: str | Path) -> Path:
    """Write ``directory/report.html`` from the study's stage folders; return its path."""
    path = Path(directory) / REPORT_HTML
    path.write_text(render(directory), encoding="utf-8")
    return path
