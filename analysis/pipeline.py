"""A whole study from one file: the paper's steps A -> B -> C, resumable, and its report.

``kiteguard study PIPELINE.yaml --out DIR [--scale smoke|paper]`` reads a pipeline file
(validated by ``schema/pipeline.schema.json``; every problem names the file and the key)
and runs its stages in order, each into a folder of DIR written by the command a user
would run by hand:

===================  =====================================  ==========================
stage                what                                   folder (done when it holds)
===================  =====================================  ==========================
sweep                subset simulation at each omega_0r     sweep/w<omega> (summary.json)
power                Monte Carlo power campaign, each omega power/w<omega> (campaign.json)
train_ss, test_ss    training and independent test studies  train_ss, test_ss (summary.json)
train                the predictor (``kiteguard train``)    model (train.json)
evaluate             predictors in the loop (step C)        evaluate (detection.json)
mechanism            the test ruptures' mechanism, lead     mechanism (mechanism.json)
                     times (``kiteguard mechanism``)
ranking              loss with the paper's and our inputs   ranking, ranking_measured
case                 the case figure of an avoided rupture  case (case.json)
===================  =====================================  ==========================

then writes ``DIR/report.html`` (:mod:`.reports.study_report`). ``DIR/pipeline.json`` holds the
resolved settings, versions and machine; ``DIR/stages.json`` every stage's wall time.

Resume: every stage is one of the resumable studies (journals that survive a kill -9)
or a deterministic function of finished ones, so the same command after a kill continues
where it stopped and gives the identical result; a DIR made with other settings is
refused. The upset (``upset: {kind, ...}``) is set as the scenario key ``upset`` of every
stage (:mod:`kiteguard.orchestrator.upset`), so it is the g of the studies, the labels of
the training and the miss of the evaluation alike.
"""

from __future__ import annotations

import copy
import datetime
import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from importlib import metadata
from pathlib import Path
from typing import Any

from kiteguard.fmus.common.vehicle import ALPHA_MAX, OMEGA_0R, REEL_SPEED_MAX
from kiteguard.orchestrator.errors import Problem, ScenarioError
from kiteguard.orchestrator.upset import Upset

from .awe import OMEGA_KEY, TETHER_RUPTURE
from .runs.execution import DEFAULT_EXECUTION, ExecutionOptions
from .runs.layout import POWER, SWEEP, StudyLayout, omega_folder
from .runs.runner import StudyError, read_records, write_json

SCHEMA_PATH = Path(__file__).resolve().parent / "schema" / "pipeline.schema.json"
PAPER_SCALE = "paper"  # the sizes as written (the paper's), plus scales.paper
SUBSETS = ("sweep", "train_study", "test_study")  # the sections that size a subset simulation

UPSET_KINDS: dict[str, Upset] = {
    "rupture": TETHER_RUPTURE,
    "path_error": Upset("controller.path_error", 30.0),
    "stall": Upset("aircraft.alpha", ALPHA_MAX, hold=1.0),
    "winch_saturation": Upset("tether_winch.reel_speed", REEL_SPEED_MAX - 0.01, hold=2.0),
    "crash": Upset("aircraft.position_O_z", 0.0),
}
"""The upset kinds a pipeline names, with their default signal, limit and hold. There is
no stall model: 'stall' is alpha beyond the aero fit (9 deg); 'crash' is z_O >= 0 (the
ground), which also ends the run as a crash."""

DISJOINT_SHIFT = 6.0
"""s between windows in the ``disjoint`` segmentation: 5 s windows 6 s apart, about the
paper's 7.1e5 nominal windows per 3e4 cycles."""


def window_shifts() -> dict[str, float]:
    """Delta T_s of each ``training.segmentation``: ``overlapping`` the paper's text (windows
    "only shifted by Delta T_s and not by the window length"; ``Segmentation``'s 0.2 s),
    ``disjoint`` ours (:data:`DISJOINT_SHIFT`, the paper's count)."""
    from .prediction.segmentation import Segmentation

    return {"overlapping": Segmentation().window_shift, "disjoint": DISJOINT_SHIFT}


def defaults() -> dict[str, Any]:
    """Settings of every key a pipeline file leaves out.

    Each value that has a definition elsewhere is read from it: the reference omega_0r
    (the controller's), the window and reaction shift (``Segmentation``), the first
    false-alarm seed (step C's), the loss inputs (the paper's, ``LossParameters``). The
    window shift follows ``training.segmentation`` (:func:`window_shifts`) unless given.
    """
    from .avoidance import NOMINAL_FIRST_SEED, PAPER_MARGINS
    from .avoidance.loss import MAX_DOWNTIME_DAYS, LossParameters
    from .prediction import N_COMPONENTS
    from .prediction.segmentation import Segmentation

    segmentation = Segmentation()
    return {
        "description": "", "overrides": [], "upset": {"kind": "rupture"},
        "omega_0r": [0.025, 0.05, 0.075, 0.1], "reference_omega_0r": OMEGA_0R,
        "sweep": {"seed": 0, "n_per_level": 500, "max_levels": 12},
        "power": {"run": True, "scenario": "endurance", "overrides": [], "seeds": 20,
                  "first_seed": 1, "stop_time": 1800.0},
        "train_study": {"seed": 10, "n_per_level": 500, "max_levels": 12},
        "test_study": {"seed": 11, "n_per_level": 500, "max_levels": 12},
        "training": {"segmentation": "disjoint", "window": segmentation.window,
                     "reaction_shift": segmentation.reaction_shift,
                     "components": N_COMPONENTS},
        "false_alarms": {"cycles": 20000, "first_seed": NOMINAL_FIRST_SEED, "shortcut": True},
        "predictors": [*(f"threshold:{q:g}" for q in PAPER_MARGINS), "svm"],
        "case": {},
        "loss": {**asdict(LossParameters()), "max_days": MAX_DOWNTIME_DAYS},
    }


def sized_n_per_level(runs: int, expected_p_f: float) -> int:
    """n per level at which a subset simulation of ``expected_p_f`` totals about ``runs``.

    With p_0 = 0.1 it needs m = ceil(log p_f / log p_0) levels; the first draws n runs, every
    later one n (1 - p_0) (its n p_0 seeds are the last level's), so n = runs / (1 + (m - 1)
    (1 - p_0)), a whole multiple of 1 / p_0. The paper's 3e4 at 2e-7 is 7 levels of about
    4700; ours at 1e-3, 3 levels of about 10 700.
    """
    from .generation.subset import P_S

    levels = max(1, math.ceil(math.log(expected_p_f) / math.log(P_S) - 1e-9))
    return max(1, round(runs / (1 + (levels - 1) * (1 - P_S)) * P_S)) * round(1 / P_S)


def _sized(layer: dict[str, Any]) -> dict[str, Any]:
    """``layer`` with every subset section given as ``runs`` and ``expected_p_f`` sized to its
    ``n_per_level`` (:func:`sized_n_per_level`), so a later layer's n_per_level replaces it;
    an n_per_level beside them (``--set``) wins."""
    out = copy.deepcopy(layer)
    for key in SUBSETS:
        section = out.get(key) or {}
        if "runs" in section:
            sized = sized_n_per_level(section.pop("runs"), section.pop("expected_p_f"))
            section.setdefault("n_per_level", sized)
    return out


def scale_descriptions(path: str | Path = PAPER_SCALE) -> dict[str, str]:
    """The scales of a pipeline file (a path or a built-in name), each with its one line."""
    import yaml

    path = Path(path)
    if not path.is_file() and str(path) in builtin_pipelines():
        path = builtin_pipelines()[str(path)]
    scales = (yaml.safe_load(path.read_text()) or {}).get("scales") or {}
    return {PAPER_SCALE: "the sizes as written", **{
        name: str(scale.get("description", "")) for name, scale in scales.items()}}


def builtin_pipelines() -> dict[str, Path]:
    """The pipeline files shipped with kiteguard (scenarios/studies/), by name."""
    from kiteguard import scenarios

    folder = Path(next(iter(scenarios.__path__))) / "studies"
    return {p.stem: p for p in sorted(folder.glob("*.yaml"))}


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` laid on it, mappings merged key by key."""
    out = copy.deepcopy(base)
    for key, value in over.items():
        out[key] = (_merge(out[key], value) if isinstance(value, dict)
                    and isinstance(out.get(key), dict) else copy.deepcopy(value))
    return out


def resolve_upset(spec: dict[str, Any]) -> Upset:
    """The :class:`Upset` of a pipeline's ``upset`` key (its kind's, changed by the keys)."""
    kind = spec.get("kind", "rupture")
    base = UPSET_KINDS.get(kind, Upset("", float("nan")))  # kind 'signal' states both
    if kind == "signal" and not ("signal" in spec and ("above" in spec or "below" in spec)):
        raise ValueError("kind 'signal' needs 'signal' and 'above' or 'below'")
    below = "below" in spec or (base.below and "above" not in spec)
    limit = spec.get("below" if below else "above", base.limit)
    return Upset(spec.get("signal", base.signal), float(limit), below,
                 float(spec.get("for", base.hold)))


def load_pipeline(path: str | Path, scale: str = PAPER_SCALE,
                  overrides: Sequence[str] = ()) -> dict[str, Any]:
    """The resolved pipeline: defaults, the file (with ``--set`` overrides), its scale.

    Raises :class:`ScenarioError` naming the file and the key of every problem.
    """
    from kiteguard.orchestrator.scenario import read_validated

    path = Path(path)
    if not path.is_file() and str(path) in builtin_pipelines():
        path = builtin_pipelines()[str(path)]
    file = str(path)
    data = read_validated(path, list(overrides), json.loads(SCHEMA_PATH.read_text()),
                          "a study pipeline")
    scales = data.pop("scales", {})
    if scale != PAPER_SCALE and scale not in scales:
        raise ScenarioError([Problem(file, f"no scale {scale!r}: the file defines "
                                     f"{', '.join([PAPER_SCALE, *scales])}", key="scales")])
    layer = {k: v for k, v in scales.get(scale, {}).items() if k != "description"}
    resolved = _merge(_merge(defaults(), _sized(data)), _sized(layer))
    try:
        upset = resolve_upset(resolved["upset"])
    except ValueError as exc:
        raise ScenarioError([Problem(file, str(exc), key="upset")]) from None
    resolved["upset"] = {"kind": resolved["upset"].get("kind", "rupture"), **upset.to_json()}
    training = resolved["training"]
    training.setdefault("window_shift", window_shifts()[training["segmentation"]])
    if (training["window_shift"] < training["window"]) != (
            training["segmentation"] == "overlapping"):
        raise ScenarioError([Problem(file, f"window_shift {training['window_shift']:g} s "
                                     f"with {training['window']:g} s windows is not "
                                     f"{training['segmentation']}: set training.segmentation "
                                     "overlapping for a shift below the window, disjoint for "
                                     "one at or above it", key="training.window_shift")])
    if resolved["reference_omega_0r"] not in resolved["omega_0r"]:
        raise ScenarioError([Problem(file, f"{resolved['reference_omega_0r']} is not one of "
                                     f"omega_0r {resolved['omega_0r']}",
                                     key="reference_omega_0r")])
    if resolved["test_study"]["seed"] == resolved["train_study"]["seed"]:
        raise ScenarioError([Problem(file, "the test study must be independent of the training "
                                     "study: give it a seed of its own (both are "
                                     f"{resolved['test_study']['seed']})",
                                     key="test_study.seed")])
    resolved["case"].setdefault("predictor", next(
        (p for p in resolved["predictors"] if p != "none"), "none"))
    return resolved


def versions() -> dict[str, str]:
    """Versions of Python and the packages a study's numbers depend on."""
    out = {"python": platform.python_version()}
    for name in ("kiteguard", "numpy", "scipy", "numba", "scikit-learn", "imbalanced-learn",
                 "fmpy", "pythonfmu", "dask", "distributed"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


def machine() -> dict[str, Any]:
    """The machine a stage ran on: platform, processor, cores, memory."""
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    except (ValueError, OSError, AttributeError):
        memory = None
    return {"platform": platform.platform(), "processor": cpu, "cpus": os.cpu_count(),
            "memory_GiB": None if memory is None else round(memory, 1)}


@dataclass
class Stage:
    """One step of the pipeline: where it writes, the file that says it is done, the work,
    and the omega_0r it flies (a study's, recorded in stages.json as a number)."""

    name: str
    kind: str
    folder: StudyLayout
    marker: Path
    work: Callable[[Path], None]
    omega_0r: float | None = None


class Pipeline:
    """The stages of one resolved pipeline, run into ``out``."""

    def __init__(self, settings: dict[str, Any], out: Path,
                 options: ExecutionOptions = DEFAULT_EXECUTION, fmu_dir: str | None = None,
                 progress: bool = True) -> None:
        self.s, self.out = settings, Path(out)
        self.layout = StudyLayout(self.out)
        self.options = replace(options, resume=True)  # every stage continues where it stopped
        self.fmu_dir, self.progress = fmu_dir, progress
        upset = json.dumps({k: v for k, v in settings["upset"].items() if k != "kind"})
        self.upset_override = f"upset={upset}"

    def scenario_overrides(self, omega: float) -> list[str]:
        """The scenario's overrides at one omega_0r, the pipeline's upset included."""
        return [*self.s["overrides"], self.upset_override, f"{OMEGA_KEY}={omega!r}"]

    def stages(self) -> list[Stage]:
        s, at = self.s, self.layout
        out: list[Stage] = []
        for omega in s["omega_0r"]:
            sweep = at.sweep(omega)
            out.append(Stage(f"{SWEEP} {omega_folder(omega)}", SWEEP, sweep, sweep.summary,
                             lambda d, w=omega: self._subset(d, s["sweep"], w, "none"), omega))
        if s["power"]["run"]:
            for omega in s["omega_0r"]:
                power = at.power(omega)
                out.append(Stage(f"{POWER} {omega_folder(omega)}", POWER, power,
                                 power.campaign, lambda d, w=omega: self._power(d, w), omega))
        ref = s["reference_omega_0r"]
        out += [
            Stage("training study", "train_ss", at.train_ss, at.train_ss.summary,
                  lambda d: self._subset(d, s["train_study"], ref, "all"), ref),
            Stage("test study", "test_ss", at.test_ss, at.test_ss.summary,
                  lambda d: self._subset(d, s["test_study"], ref, "none"), ref),
        ]
        if "svm" in s["predictors"]:
            out.append(Stage("training", "train", at.model, at.model.train_json, self._train))
        ranking, measured = at.ranking(measured=False), at.ranking(measured=True)
        out += [
            Stage("evaluation", "evaluate", at.evaluate, at.evaluate.detection, self._evaluate),
            Stage("rupture mechanism", "mechanism", at.mechanism, at.mechanism.mechanism_json,
                  self._mechanism),
            Stage("ranking", "ranking", ranking, ranking.ranking_json,
                  lambda d: self._ranking(d, measured=False)),
            Stage("ranking, measured inputs", "ranking", measured, measured.ranking_json,
                  lambda d: self._ranking(d, measured=True)),
            Stage("case figure", "case", at.case, at.case.case_json, self._case),
        ]
        return out

    # -- the stages' work ------------------------------------------------------------

    def _subset(self, folder: Path, sizes: dict[str, Any], omega: float, keep: str) -> None:
        from .generation.subset_study import run_file

        run_file(Path(self.s["scenario"]), folder, self.options, seed=sizes["seed"],
                 n_per_level=sizes["n_per_level"], max_levels=sizes["max_levels"],
                 overrides=self.scenario_overrides(omega), fmu_dir=self.fmu_dir,
                 progress=self.progress, keep_csv=keep)

    def _power(self, folder: Path, omega: float) -> None:
        from .generation.campaign import run_campaign

        p = self.s["power"]
        run_campaign(p["scenario"], folder, p["seeds"], p["first_seed"],
                     overrides=[*p["overrides"], self.upset_override, f"{OMEGA_KEY}={omega!r}",
                                f"stop_time={float(p['stop_time'])!r}"],
                     fmu_dir=self.fmu_dir, progress=self.progress, options=self.options)

    def _train(self, folder: Path) -> None:
        from .prediction.segmentation import Segmentation, study_upset
        from .prediction.train import train_study

        t = self.s["training"]
        study = self.layout.train_ss
        seg = Segmentation(window=t["window"], reaction_shift=t["reaction_shift"],
                           window_shift=t["window_shift"],
                           upset=study_upset(study.root) or TETHER_RUPTURE)
        result = train_study([study.root], folder, seg, n_components=t["components"],
                             progress=self.progress)
        training = result.model.header["training"]
        (tp, fn), (fp, tn) = result.confusion
        write_json(StudyLayout(folder).train_json, {
            "features": [{"feature": h.feature, "cv_mcc": h.mcc}
                         for h in result.selection.history],
            "n_windows": training["n_windows"], "holdout_mcc": training["holdout"]["mcc"],
            "holdout_confusion": {"tp": int(tp), "fn": int(fn), "fp": int(fp), "tn": int(tn)}})

    def spec(self, predictor: str) -> str:
        """A pipeline's predictor as a :func:`.avoidance.evaluate.parse_predictor` spec ("svm"
        is the model this study trains)."""
        return f"svm:{self.layout.model.root.resolve()}" if predictor == "svm" else predictor

    def _evaluate(self, folder: Path) -> None:
        from .avoidance.evaluate import evaluate

        fa = self.s["false_alarms"]
        evaluate(self.layout.test_ss.root, folder,
                 [self.spec(p) for p in self.s["predictors"]],
                 fp_seeds=fa["cycles"],
                 first_seed=fa["first_seed"], options=self.options, fmu_dir=self.fmu_dir,
                 progress=self.progress, shortcut=fa["shortcut"])

    def _mechanism(self, folder: Path) -> None:
        """The mechanism of the test ruptures (the ones the evaluation replays, so the lead
        times join by id), flown again from their theta since the test study keeps no data;
        the nominal traction samples from the training study, which keeps every run."""
        from .reports.mechanism import run_mechanism

        at = self.layout
        run_mechanism(at.test_ss.root, folder, at.evaluate.root, [at.train_ss.root], fly=True,
                      options=self.options,
                      fmu_dir=self.fmu_dir)

    def _ranking(self, folder: Path, measured: bool) -> None:
        """The ranking with the pipeline's loss inputs (the paper's), or ``measured``: the
        test study's p_f and the evaluation's sample averages of P_em, P_pc and t_pc."""
        from .avoidance.loss import LossParameters
        from .avoidance.ranking import ranking_inputs, write

        loss = self.s["loss"]
        given = LossParameters(p_f=loss["p_f"], P_em=loss["P_em"], P_pc=loss["P_pc"],
                               t_pc=loss["t_pc"], E_misc=loss["E_misc"])
        rows, params = ranking_inputs(self.layout.evaluate.detection, given, measured)
        write(rows, folder, params, loss["max_days"], measured)

    def _case(self, folder: Path) -> None:
        from .avoidance.case_figure import FORCE, draw, fly_case, write_traces
        from .avoidance.evaluate import parse_predictor

        spec = self.spec(self.s["case"]["predictor"])
        table = json.loads(self.layout.evaluate.detection.read_text())
        predictor = parse_predictor(spec, table["force_set_traction"])
        avoided = self._avoided(predictor.slug, float(table["threshold"]))
        if avoided is None and not table["predictors"][0]["n_fn_trials"]:
            write_json(StudyLayout(folder).case_json, {"test_id": None,
                                                       "predictor": predictor.name,
                                              "avoided": None,
                                              "note": "the test study has no rupture"})
            return
        case = fly_case(self.layout.test_ss.root, predictor, avoided)
        draw(case, folder / "case.png")
        write_traces(case, folder)
        force = {k: float(case[k].signal(FORCE).max()) for k in ("with", "without")}
        write_json(StudyLayout(folder).case_json, {
            "test_id": case["id"], "predictor": predictor.name,
            "avoided": avoided is not None, "peak_with_N": force["with"],
            "peak_without_N": force["without"]})

    def _avoided(self, slug: str, threshold: float) -> int | None:
        """Id of the first test rupture that ``slug`` avoided in the evaluation, if any."""
        evaluation = self.layout.evaluate
        reproduced = {r["id"] for r in read_records(evaluation.journal("none", "fn").root,
                                                    missing_ok=True)
                      if r["status"] == "ok" and r["g"] is not None and r["g"] >= threshold}
        for r in read_records(evaluation.journal(slug, "fn").root, missing_ok=True):
            if r["id"] in reproduced and r["status"] == "ok" and r["g"] < threshold:
                return int(r["id"])
        return None

    # -- running -----------------------------------------------------------------

    def run(self) -> list[dict[str, Any]]:
        """Run every stage not done yet; write stages.json after each; return its entries."""
        stages = self.stages()
        book = self.layout.stages
        known = ({e["folder"]: e for e in json.loads(book.read_text())["stages"]}
                 if book.is_file() else {})
        entries = [known.get(self.layout.relative(st.folder), self._entry(st)) for st in stages]
        for k, (stage, entry) in enumerate(zip(stages, entries, strict=True), 1):
            folder = stage.folder.root
            if stage.marker.is_file():
                continue
            print(f"[{k}/{len(stages)}] {stage.name} -> {folder}", file=sys.stderr, flush=True)
            resumed = folder.exists()
            started = time.perf_counter()
            folder.mkdir(parents=True, exist_ok=True)
            try:
                stage.work(folder)
            except (StudyError, ValueError) as exc:
                raise StudyError(f"stage '{stage.name}' ({folder}): {exc}") from exc
            entry.update({"status": "done", "wall_time_s": round(time.perf_counter() - started,
                                                                 2),
                          "resumed": resumed, "machine": machine()["processor"],
                          "finished": datetime.datetime.now(datetime.timezone.utc)
                          .isoformat(timespec="seconds")})
            write_json(book, {"stages": entries})
        write_json(book, {"stages": entries})
        return entries

    def _entry(self, stage: Stage) -> dict[str, Any]:
        """A stage's stages.json entry before it runs (its omega_0r, if it flies one, as a
        number)."""
        omega = {} if stage.omega_0r is None else {"omega_0r": stage.omega_0r}
        return {"name": stage.name, "kind": stage.kind,
                "folder": self.layout.relative(stage.folder), **omega, "status": "pending"}


def run_pipeline(path: str | Path, out: str | Path, scale: str = PAPER_SCALE,
                 overrides: Sequence[str] = (), options: ExecutionOptions = DEFAULT_EXECUTION,
                 fmu_dir: str | None = None, progress: bool = True, report: bool = True,
                 command: str | None = None) -> Path:
    """Run (or continue) the pipeline of ``path`` into ``out``; return the report's path
    (or stages.json without ``report``)."""
    out = Path(out)
    settings = load_pipeline(path, scale, overrides)
    stored = StudyLayout(out).pipeline
    record = {"file": str(Path(path)), "scale": scale,
              "scale_description": scale_descriptions(path).get(scale, ""),
              "pipeline": settings}
    if stored.is_file():
        old = json.loads(stored.read_text())
        if {k: old.get(k) for k in ("scale", "pipeline")} != json.loads(json.dumps(
                {"scale": scale, "pipeline": settings})):
            raise StudyError(f"{out} holds a study of other settings (see {stored}); choose "
                             "another --out or run it with its own file and scale")
    else:
        out.mkdir(parents=True, exist_ok=True)
        write_json(stored, {**record, "command": command or " ".join(sys.argv),
                            "versions": versions(), "machine": machine(),
                            "started": datetime.datetime.now(datetime.timezone.utc)
                            .isoformat(timespec="seconds")})
    Pipeline(settings, out, options, fmu_dir, progress).run()
    if not report:
        return StudyLayout(out).stages
    from .reports.study_report import write_report

    return write_report(out)
