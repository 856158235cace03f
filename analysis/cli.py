"""The ``kiteguard`` command line: build, check, run, export-ssp, ss, mc, train, evaluate,
mechanism, ranking, case-figure, tradeoff, alpha-limit, compare, study, report.

It sits above both the master (:mod:`kiteguard.orchestrator`) and the analysis, so
neither imports the other's front end: one table of handlers, one mapping from the
errors a user can cause to exit code 2 with one ``error:`` line each.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path

from kiteguard.orchestrator.errors import ScenarioError
from kiteguard.orchestrator.scenario import EXECUTIONS

from .avoidance import FP_SEEDS, NOMINAL_FIRST_SEED, PAPER_MARGINS
from .generation.subset import (
    ADAPT_EVERY,
    DEFAULT_PROPOSAL,
    MAX_LEVELS,
    N_PER_LEVEL,
    PROPOSALS,
    TooManyErrors,
)
from .prediction import CV_READINGS, N_COMPONENTS
from .runs.execution import DEFAULT_EXECUTION, ExecutionOptions
from .runs.executors import KEEP_CSV
from .runs.rundata import KEPT_SIGNALS
from .runs.runner import MAX_ERROR_FRACTION, StudyError

DEFAULT_SCENARIO = "nominal"


def _fmu_dir_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fmu-dir", type=Path, default=None,
                   help="folder of the built-in FMUs (default: $KITEGUARD_FMU_DIR or "
                        "~/.cache/kiteguard/fmus)")


def _execution_arg(p: argparse.ArgumentParser, default: str | None) -> None:
    shown = default or "the scenario's execution key, else fmu"
    p.add_argument("--execution", choices=EXECUTIONS, default=default,
                   help="how the built-in components run: as FMUs through FMI, or as their "
                        f"plain models in this process (default: {shown})")


def _set_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set stop_time=10 or "
                        "--set components.wind.parameters.intensity=3 (repeatable)")


def _signals(text: str) -> list[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


def _execution_args(p: argparse.ArgumentParser, resume: bool = True) -> None:
    """The :class:`ExecutionOptions` of a study command, with their one set of defaults
    (``resume`` False: the command always continues what it finds)."""
    default = DEFAULT_EXECUTION
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=default.workers,
                       help="local worker processes (default: "
                            f"{default.workers or 'all cores'})")
    where.add_argument("--scheduler", default=default.scheduler, metavar="ADDRESS",
                       help="Dask scheduler address, e.g. tcp://host:8786 (default: "
                            f"{default.scheduler or 'local workers'})")
    p.add_argument("--timeout", type=float, default=default.timeout, metavar="SECONDS",
                   help="wall-time limit of one run: a run that takes longer is killed and "
                        f"recorded as a time-out (default: {default.timeout or 'none'})")
    if resume:
        p.add_argument("--resume", action="store_true", default=default.resume,
                       help="continue the study in --out without re-running recorded "
                            "evaluations")
    _execution_arg(p, default.execution)


def _execution(args: argparse.Namespace) -> ExecutionOptions:
    """The execution options a study command was given."""
    given = vars(args)
    return ExecutionOptions(**{f.name: given[f.name] for f in fields(ExecutionOptions)
                               if f.name in given})


def _runner_args(p: argparse.ArgumentParser) -> None:
    _execution_args(p)
    p.add_argument("--keep-csv", choices=KEEP_CSV, default="none",
                   help="which runs keep their data in DIR/csv as .csv.gz (default none; "
                        "failures: every run that is not ok or reaches the threshold; step B "
                        "needs failures and nominal runs: all)")
    p.add_argument("--signals", type=_signals, default=None, metavar="LIST",
                   help="comma-separated role.variable columns the kept data hold, or 'all' "
                        f"(default: the {len(KEPT_SIGNALS)} signals steps B and C read, "
                        "kiteguard.analysis.runs.rundata.KEPT_SIGNALS)")
    p.add_argument("--max-error-fraction", type=float, default=MAX_ERROR_FRACTION,
                   metavar="F", help="share of runs without a result (errors, time-outs) "
                                     "above which the study warns and exits with 1 "
                                     f"(default {MAX_ERROR_FRACTION})")


def add_ss(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """The ``ss`` subcommand's parser (without ``--set`` and ``--fmu-dir``)."""
    p = sub.add_parser("ss", help="subset simulation of a scenario or an analytic problem",
                       description="Estimate a failure probability by subset simulation and "
                                   "write DIR/settings.json, records.jsonl, theta/, levels.json, "
                                   "summary.json and ccdf.json/.png. A scenario gives g = its "
                                   "upset's measure (default the maximum of the tether force "
                                   "at the aircraft, failure above 2000 N; the scenario key "
                                   "'upset' sets signal, above/below and a hold time 'for'; a "
                                   "crash is a failure of its own kind); a file with a "
                                   "'problem:' key is an analytic reference problem (see "
                                   "scenarios/ss_linear.yaml), evaluated in this process "
                                   "unless --workers or --scheduler is given.")
    p.add_argument("file", help="scenario or analytic problem YAML, or a built-in scenario")
    p.add_argument("--out", required=True, help="study directory")
    _runner_args(p)
    p.add_argument("--seed", type=int, default=None, help="seed of the study (default: file or 0)")
    p.add_argument("--n-per-level", type=int, default=None,
                   help=f"samples per level (default: file or {N_PER_LEVEL})")
    p.add_argument("--max-levels", type=int, default=None,
                   help=f"stop after this many levels (default: file or {MAX_LEVELS})")
    p.add_argument("--threshold", type=float, default=None,
                   help="failure threshold of g (default: the scenario's upset limit, 2000 N "
                        "of the tether force at the aircraft unless it says otherwise; or the "
                        "problem's)")
    p.add_argument("--adapt-every", type=int, default=None, metavar="CHAINS",
                   help="chains per adaptation group, which run together as one batch (default: "
                        f"file or {ADAPT_EVERY}; with many workers use at least the number of "
                        "workers)")
    p.add_argument("--proposal", choices=PROPOSALS, default=None,
                   help="MCMC proposal: mma (modified Metropolis, the paper's) or acs "
                        f"(adaptive conditional sampling) (default: file or {DEFAULT_PROPOSAL})")
    return p


def add_mc(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """The ``mc`` subcommand's parser (without ``--set`` and ``--fmu-dir``)."""
    p = sub.add_parser("mc", help="Monte Carlo campaign: a scenario over many seeds",
                       description="Run the scenario once per seed, record each run in "
                                   "DIR/records.jsonl and write the per-cycle statistics and "
                                   "the probabilities of rupture and crash to "
                                   "DIR/campaign.json; --resume continues with the seeds not "
                                   "yet recorded.")
    p.add_argument("scenario", help="built-in scenario name or YAML file")
    p.add_argument("--out", required=True, help="campaign directory")
    p.add_argument("--seeds", type=int, default=20, help="number of seeds (default 20)")
    p.add_argument("--first-seed", type=int, default=0, help="first seed (default 0)")
    _runner_args(p)
    return p


def _add_ranking(sub: argparse._SubParsersAction) -> None:
    from .avoidance.loss import MAX_DOWNTIME_DAYS, LossParameters

    default = LossParameters()  # the paper's Table param_ranges
    p = sub.add_parser("ranking", help="rank predictors by misses, false alarms and loss (step C)",
                       description="Rank the predictors of a detection table by their misses, "
                                   "false alarms and loss rate beside the paper's (Table "
                                   "up_det_p, Figs. fp_fn_curve and loss_over_downtime); write "
                                   "DIR/ranking.json, ranking.md, fp_fn_curve.png and "
                                   "loss_over_downtime.png.")
    p.add_argument("table", type=Path,
                   help="detection table: evaluate's detection.json or a JSON list of rows")
    p.add_argument("--out", type=Path, required=True, help="folder to write into")
    p.add_argument("--measured", action="store_true",
                   help="p_f of the test study, P_pc and t_pc of its nominal cycles and "
                        "P_em of their false alarms (sample averages; each predictor's own P_em "
                        "where it has false alarms) instead of --p-f, --p-pc, --t-pc, --p-em")
    p.add_argument("--p-f", type=float, default=default.p_f,
                   help=f"rupture probability per cycle (default: the paper's {default.p_f:g})")
    p.add_argument("--p-em", type=float, default=default.P_em,
                   help="power lost over a cycle with a false alarm, W (default: the paper's "
                        f"{default.P_em:g})")
    p.add_argument("--p-pc", type=float, default=default.P_pc,
                   help=f"mean pumping-cycle power, W (default: the paper's {default.P_pc:g})")
    p.add_argument("--t-pc", type=float, default=default.t_pc,
                   help="mean pumping-cycle duration, s (default: the paper's "
                        f"{default.t_pc:g})")
    p.add_argument("--e-misc", type=float, default=default.E_misc,
                   help=f"further cost of a miss, J (default: the paper's {default.E_misc:g})")
    p.add_argument("--max-days", type=float, default=MAX_DOWNTIME_DAYS,
                   help=f"end of the downtime axis, d (default {MAX_DOWNTIME_DAYS:g})")


def _add_case_figure(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("case-figure", help="one rupture flown with and without avoidance",
                       description="Replay a rupture theta of TEST_STUDY twice, without a "
                                   "predictor and with SPEC in the loop, and draw the paper's "
                                   "case figure (3-D path, F_t, alpha, roll and pitch to the "
                                   "tangential plane, reel speed) into FIG.png; the flights' "
                                   "signals around the trigger go to case_traces.json beside "
                                   "it.")
    p.add_argument("test_study", type=Path, help="folder of a finished 'kiteguard ss' study")
    p.add_argument("--predictor", required=True, metavar="SPEC",
                   help="none, threshold:Q, extrapolated:Q:T or svm:MODEL_DIR")
    p.add_argument("--id", type=int, default=None,
                   help="record id of the rupture (default: the rupture of lowest id)")
    p.add_argument("--out", type=Path, required=True, metavar="FIG.png", help="PNG file")


def _profile_point(text: str) -> tuple[str, Path, Path]:
    """``PROFILE=SS_DIR:MC_DIR`` as (profile, subset-simulation folder, campaign folder)."""
    profile, _, dirs = text.partition("=")
    ss_dir, _, mc_dir = dirs.partition(":")
    if not (profile and ss_dir and mc_dir):
        raise argparse.ArgumentTypeError(f"{text!r} names no SS_DIR:MC_DIR pair after its '='")
    return profile, Path(ss_dir), Path(mc_dir)


def _add_tradeoff(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("tradeoff", help="power against reliability over omega_0r",
                       description="Power against reliability over the path-rotation "
                                   "bandwidth omega_0r (the paper's Fig. "
                                   "power_gain_over_reliab_loss): each point is a subset "
                                   "simulation and a Monte Carlo campaign at one omega_0r; "
                                   "writes DIR/tradeoff.json, tradeoff.md and tradeoff.png.")
    p.add_argument("--out", type=Path, required=True, help="folder for the table and figure")
    p.add_argument("points", nargs="+", type=_profile_point, metavar="PROFILE=SS_DIR:MC_DIR",
                   help="a profile's 'kiteguard ss' and 'kiteguard mc' folders at one "
                        "omega_0r (repeatable)")


def _study_pair(text: str) -> tuple[Path, Path]:
    """``SS_DIR:MC_DIR`` as (subset-simulation folder, campaign folder)."""
    ss_dir, _, mc_dir = text.partition(":")
    if not (ss_dir and mc_dir):
        raise argparse.ArgumentTypeError(f"{text!r} is no SS_DIR:MC_DIR pair")
    return Path(ss_dir), Path(mc_dir)


def _named_study(text: str) -> tuple[str, Path]:
    """``NAME=STUDY_DIR`` as (name, folder)."""
    name, _, folder = text.partition("=")
    if not (name and folder):
        raise argparse.ArgumentTypeError(f"{text!r} is no NAME=STUDY_DIR")
    return name, Path(folder)


def _add_compare(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="subset-simulation studies side by side",
                       description="The CCDFs of subset-simulation studies on one figure and "
                                   "their p_f in a table, the ratios against the first: writes "
                                   "DIR/compare.json, compare.md and ccdf.png.")
    p.add_argument("--out", type=Path, required=True, help="folder to write into")
    p.add_argument("studies", nargs="+", type=_named_study, metavar="NAME=STUDY_DIR",
                   help="a finished 'kiteguard ss' folder and the name it is shown by")


def _add_alpha_limit(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("alpha-limit", help="the airspeed-dependent angle-of-attack limit",
                       description="The paper's suggested prevention: fit the controller's "
                                   "alpha_set limit to a 'kiteguard mechanism' result's "
                                   "separating line (fit), or write the loss-ranking row of "
                                   "flying with it (row).")
    steps = p.add_subparsers(dest="step", required=True, metavar="STEP")
    q = steps.add_parser("fit", help="the limit's parameters from a mechanism result",
                         description="Write DIR/alpha_limit.json (the controller parameters "
                                     "and the --set lines that fly them) and alpha_limit.png.")
    q.add_argument("mechanism", type=Path, help="folder holding mechanism.json")
    q.add_argument("--out", type=Path, required=True, help="folder to write into")
    q.add_argument("--margin-deg", type=float, default=0.0,
                   help="place the limit this far below the line, deg (default 0)")
    q.add_argument("--floor-deg", type=float, default=None,
                   help="the least limit, deg (default the controller's: the aerodynamic "
                        "model's -6)")
    q = steps.add_parser("row", help="the limit as a row of the loss ranking",
                         description="Write DIR/alpha_limit_row.json, a detection table for "
                                     "'kiteguard ranking --measured': Pr(FP) 1 at the mean "
                                     "power the limit costs, Pr(not prevented | rupture) the "
                                     "ratio of p_f with and without it.")
    for flag in ("--without", "--with"):
        q.add_argument(flag, dest=flag[2:] + "_dirs", type=_study_pair, required=True,
                       metavar="SS_DIR:MC_DIR", help=f"a subset simulation and a power "
                       f"campaign {flag[2:]} the limit")
    q.add_argument("--out", type=Path, required=True, help="folder to write into")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="kiteguard",
        description="FMI 2.0 co-simulation of rigid-wing airborne wind energy pumping cycles.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("build", help="build the built-in component FMUs",
                       description="Package every component under fmus/ as an FMI 2.0 "
                                   "co-simulation FMU (skipped while the sources are unchanged).")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: $KITEGUARD_FMU_DIR or ~/.cache/kiteguard/fmus)")
    p.add_argument("--force", action="store_true", help="rebuild even if the sources are unchanged")

    p = sub.add_parser("check", help="validate a scenario and its FMUs without running",
                       description="Validate the scenario against the schema and every FMU "
                                   "against its role; print every problem.")
    p.add_argument("scenario", type=Path)
    _set_arg(p)
    _fmu_dir_arg(p)
    _execution_arg(p, None)

    p = sub.add_parser("run", help="run a scenario, write the CSV and summary.json",
                       description="Run one scenario and write DIR/<scenario>.csv and "
                                   "DIR/summary.json.")
    p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                   help="scenario file, or the name of a built-in scenario "
                        "(default: 'nominal'; see scenarios/)")
    p.add_argument("--out", type=Path, default=None,
                   help="run directory (default: the scenario's logging.output or "
                        "results/<scenario>)")
    p.add_argument("--seed", type=int, default=None, help="seed of the noise input theta")
    _set_arg(p)
    _fmu_dir_arg(p)
    _execution_arg(p, None)

    p = sub.add_parser("export-ssp", help="export a scenario's system as an SSP 1.0 package",
                       description="Write an SSP 1.0 package (SystemStructure.ssd, FMUs under "
                                   "resources/) that other FMI masters load.")
    p.add_argument("scenario", type=Path)
    p.add_argument("output", type=Path, help="the .ssp file to write")
    p.add_argument("--no-noise-inputs", dest="noise_inputs", action="store_false",
                   help="leave out the system noise inputs eta_u/v/w (for masters without "
                        "system-level connectors, e.g. libcosim); the noise inputs of the "
                        "components then keep their start value 0")
    _set_arg(p)
    _fmu_dir_arg(p)

    p = sub.add_parser("report", help="figures of a run, or the HTML report of a study",
                       description="Of a study directory (a 'kiteguard study' output, with a "
                                   "pipeline.json): write DIR/report.html, every stage's "
                                   "results beside the paper's. Of a run directory (a "
                                   "'kiteguard run' output): write PNG figures into it: 3-D "
                                   "flight path with the tether, tether force and set point, "
                                   "reel speed and power, flight mode.")
    p.add_argument("run_dir", type=Path, metavar="DIR")

    p = sub.add_parser("evaluate", help="fly predictors in the loop against a test study (step C)",
                       description="Replay every rupture of TEST_STUDY (a subset simulation "
                                   "of a scenario, independent of the training study) with each "
                                   "predictor and the avoidance in the loop, and fly nominal "
                                   "cycles without and with it: misses, false alarms, their "
                                   "energy; writes DIR/detection.json and detection.md.")
    p.add_argument("test_study", type=Path, help="folder of a finished 'kiteguard ss' study")
    p.add_argument("--out", type=Path, required=True, help="evaluation directory")
    p.add_argument("--predictor", action="append", default=None, metavar="SPEC",
                   help="none, threshold:Q (F_t > (1 + Q) F_set,traction), extrapolated:Q:T "
                        "(the same on F_t + T dF_t/dt) or svm:MODEL_DIR; repeat for several "
                        "(default: the paper's threshold:0.08 ... 0.16)")
    p.add_argument("--fp-seeds", type=int, default=FP_SEEDS,
                   help=f"nominal cycles flown for the false alarms (default {FP_SEEDS}; the "
                        "paper 2e4)")
    p.add_argument("--first-seed", type=int, default=NOMINAL_FIRST_SEED,
                   help=f"first seed of the nominal cycles (default {NOMINAL_FIRST_SEED})")
    p.add_argument("--no-shortcut", dest="shortcut", action="store_false",
                   help="fly every predictor over every nominal cycle (default: threshold "
                        "predictors, and the first other one as the baseline's shadow, only "
                        "over the cycles their baseline alarms in, the same result; "
                        "docs/studies.md)")
    _execution_args(p)
    _fmu_dir_arg(p)

    p = sub.add_parser("mechanism", help="the rupture mechanism of a study's upset runs",
                       description="For every upset run of STUDY (a 'kiteguard ss' or 'mc' "
                                   "folder with its kept data, --keep-csv failures): the upset's "
                                   "time in the cycle and flight mode, the F_t rise, the share "
                                   "at the winch acceleration limit and the limit switches over "
                                   "the last 2 s, reel speed, airspeed and alpha at the peak; "
                                   "a summary; each predictor's lead time where an evaluation "
                                   "exists; airspeed over alpha against nominal traction "
                                   "samples with a separating line. Writes mechanism.json and "
                                   "mechanism.md (see docs/mechanism.md).")
    p.add_argument("study", type=Path, help="folder of a finished study")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: STUDY)")
    p.add_argument("--evaluation", type=Path, default=None, metavar="EVAL_DIR",
                   help="a 'kiteguard evaluate' folder of STUDY, for the lead times "
                        "(default: evaluate/ beside STUDY if its detection.json names STUDY)")
    p.add_argument("--nominal", type=Path, action="append", default=None, metavar="STUDY2",
                   help="studies whose nominal runs (kept with --keep-csv all) give the "
                        "nominal traction samples (default: STUDY; repeatable)")
    p.add_argument("--nominal-samples", type=int, default=None, metavar="N",
                   help="nominal runs sampled, one random traction sample each (default 500)")
    p.add_argument("--seed", type=int, default=0, help="seed of the nominal sampling (default 0)")
    p.add_argument("--fly", action="store_true",
                   help="fly the upset runs whose data were not kept, or were kept without "
                        "a signal the mechanism reads, again from their theta (bit for bit "
                        "the study's runs) and keep them in OUT/mechanism_runs")
    _execution_args(p, resume=False)
    _fmu_dir_arg(p)

    p = sub.add_parser("study", help="a whole study from one pipeline file: steps A, B, C and "
                                     "the report",
                       description="Run the pipeline file (or a built-in one: paper) into DIR: "
                                   "subset simulations over omega_0r, power campaigns, the "
                                   "training and test studies, the predictor, the evaluation, "
                                   "the ranking, the case figure, then DIR/report.html. "
                                   "Every stage is resumable: after a kill the same command "
                                   "continues where it stopped.")
    p.add_argument("pipeline", help="pipeline YAML, or a built-in pipeline (paper)")
    p.add_argument("--out", type=Path, required=True, help="study directory")
    from .pipeline import scale_descriptions

    scales = "; ".join(f"{name}: {text}" for name, text in scale_descriptions().items())
    p.add_argument("--scale", default="paper",
                   help="paper (the sizes as written) or a scale the file lists. The built-in "
                        f"pipeline's: {scales.replace('%', '%%')}")
    p.add_argument("--no-report", action="store_true", help="skip DIR/report.html")
    _execution_args(p, resume=False)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a pipeline key, e.g. --set false_alarms.cycles=2000")
    _fmu_dir_arg(p)

    p = sub.add_parser("train", help="train the SVM upset predictor on result CSVs",
                       description="Segment every result CSV under STUDY_DIR, select features "
                                   "by 10-fold CV MCC, fit the Nystroem RBF SVM and write "
                                   "MODEL_DIR/model.json (+ model.npz) for the monitor's "
                                   "model_path parameter.")
    p.add_argument("study_dir", type=Path, help="folder with result CSVs (searched recursively)")
    p.add_argument("--out", type=Path, required=True, help="model directory")
    p.add_argument("--components", type=int, default=N_COMPONENTS,
                   help=f"Nystroem components of the final RBF SVM (default {N_COMPONENTS}; its "
                        "fit needs about 24 B per balanced vector and component)")
    p.add_argument("--jobs", type=int, default=2,
                   help="threads for the feature selection (default 2)")
    p.add_argument("--selection-cv", choices=CV_READINGS, default="real",
                   help="what the selection's 10 CV folds score: real (default): the real "
                        "windows of each test fold, SMOTE on the training folds only, runs "
                        "kept whole; balanced: the paper's text, folds of the SMOTE-balanced "
                        "set, synthetic windows scored too")
    p.add_argument("--window", type=float, default=None, help="window length in s (default 5)")
    p.add_argument("--window-shift", type=float, default=None,
                   help="shift Delta T_s between windows in s (default 0.2; the paper's 7.1e5 "
                        "windows of 3e4 cycles are about one per 6 s)")
    p.add_argument("--reaction-shift", type=float, default=None,
                   help="Delta T_r in s: the upset window ends this long before the upset "
                        "(default 0.2)")
    p.add_argument("--upset-signal", default=None,
                   help="column of the upset (default: the study's own upset, "
                        "from its summary.json / campaign.json, else tether_winch.force_kite)")
    p.add_argument("--upset-limit", type=float, default=None,
                   help="the upset's limit (default: the study's threshold, "
                        "else 2000 N)")

    for add in (add_ss, add_mc):
        p = add(sub)
        _set_arg(p)
        _fmu_dir_arg(p)
    _add_ranking(sub)
    _add_case_figure(sub)
    _add_tradeoff(sub)
    _add_alpha_limit(sub)
    _add_compare(sub)
    return parser


def _build(args: argparse.Namespace) -> int:
    from kiteguard.orchestrator.build import build, default_fmu_dir

    for role, path in build(args.out or default_fmu_dir(), force=args.force).items():
        print(f"{role}: {path}")
    return 0


def _check(args: argparse.Namespace) -> int:
    from kiteguard.orchestrator.interface import check
    from kiteguard.orchestrator.scenario import load_scenario

    scenario = load_scenario(args.scenario, args.overrides)
    checked = check(scenario, args.fmu_dir, args.execution)
    print(f"{args.scenario}: ok ({len(scenario.components)} components, "
          f"execution {checked.execution})")
    return 0


def _run(args: argparse.Namespace) -> int:
    from kiteguard.orchestrator.master import run_scenario

    from .awe import awe_observers

    summary = run_scenario(args.scenario, args.out, args.seed, args.overrides, args.fmu_dir,
                           progress=True, execution=args.execution,
                           observers=awe_observers()).summary
    print(json.dumps(summary, indent=1))
    if summary["status"] != "ok":
        print(f"error: {summary['error']}", file=sys.stderr)
        return 1
    return 0


def _export_ssp(args: argparse.Namespace) -> int:
    from kiteguard.orchestrator.scenario import load_scenario
    from kiteguard.orchestrator.ssp import export_ssp

    scenario = load_scenario(args.scenario, args.overrides)
    print(export_ssp(scenario, args.output, args.fmu_dir, args.noise_inputs))
    return 0


def _report(args: argparse.Namespace) -> int:
    from .reports.run_report import report
    from .reports.study_report import is_study, write_report

    if is_study(args.run_dir):
        print(write_report(args.run_dir))
        return 0
    for path in report(args.run_dir):
        print(path)
    return 0


def _train(args: argparse.Namespace) -> int:
    from .prediction.train import study_segmentation, train_study

    seg = study_segmentation(args.study_dir, args.window, args.window_shift,
                             args.reaction_shift, args.upset_signal, args.upset_limit)
    print(f"labels: upset where {seg.upset.describe()}; windows of "
          f"{seg.window:g} s every {seg.window_shift:g} s, reaction shift "
          f"{seg.reaction_shift:g} s")
    result = train_study([args.study_dir], args.out, seg, n_components=args.components,
                         n_jobs=args.jobs, selection_cv=args.selection_cv, progress=True)
    training = result.model.header["training"]
    counts = training["n_windows"]
    print(f"windows: {counts['upset']} upset, {counts['nominal']} nominal "
          f"from {training['n_csv']} runs")
    for i, step in enumerate(result.selection.history, 1):
        print(f"{i:3d}  {step.feature:32s}  CV MCC {step.mcc:.4f}")
    (tp, fn), (fp, tn) = result.confusion
    print(f"hold-out ({len(result.holdout)} windows): upset predicted {tp} / missed {fn}, "
          f"nominal flagged {fp} / passed {tn}, MCC {training['holdout']['mcc']:.4f}")
    print(f"model: {result.path}")
    for path in result.report.values():
        print(f"report: {path}")
    return 0


def _ss(args: argparse.Namespace) -> int:
    from .generation.subset_study import run_file
    from .runs.layout import StudyLayout

    try:
        summary = run_file(Path(args.file), Path(args.out), _execution(args), args.seed,
                           args.n_per_level, args.threshold, args.overrides, args.fmu_dir,
                           progress=True, keep_csv=args.keep_csv, signals=args.signals,
                           proposal=args.proposal, max_levels=args.max_levels,
                           adapt_every=args.adapt_every,
                           max_error_fraction=args.max_error_fraction)
    except TooManyErrors as exc:
        print(f"error: {exc}: the study cannot go on (see the records' errors in "
              f"{StudyLayout(args.out).records})", file=sys.stderr)
        return 1
    print(json.dumps({k: v for k, v in summary.items() if k != "levels"}, indent=1))
    return 1 if summary["errors"]["over_limit"] else 0


def _mc(args: argparse.Namespace) -> int:
    from .generation.campaign import run_campaign

    stats = run_campaign(args.scenario, Path(args.out), args.seeds, args.first_seed,
                         args.overrides, str(args.fmu_dir) if args.fmu_dir else None,
                         progress=True, options=_execution(args), keep_csv=args.keep_csv,
                         signals=args.signals, max_error_fraction=args.max_error_fraction)
    print(json.dumps(stats, indent=1))
    return 1 if stats["errors"]["over_limit"] else 0


def _evaluate(args: argparse.Namespace) -> int:
    from .avoidance.evaluate import evaluate, markdown

    specs = args.predictor or [f"threshold:{q}" for q in PAPER_MARGINS]
    rows = evaluate(args.test_study, args.out, specs, args.fp_seeds, args.first_seed,
                    _execution(args), str(args.fmu_dir) if args.fmu_dir else None,
                    progress=True, shortcut=args.shortcut)
    print(markdown(rows), end="")
    print(f"written: {args.out / 'detection.json'}, {args.out / 'detection.md'}")
    return 0


def _mechanism(args: argparse.Namespace) -> int:
    from .reports.mechanism import MECHANISM_MD, N_NOMINAL, markdown, run_mechanism
    from .runs.layout import StudyLayout

    out = args.out or args.study
    result = run_mechanism(args.study, out, args.evaluation, args.nominal, args.fly,
                           args.nominal_samples or N_NOMINAL, args.seed, _execution(args),
                           str(args.fmu_dir) if args.fmu_dir else None)
    print(markdown(result), end="")
    print(f"written: {StudyLayout(out).mechanism_json}, {out / MECHANISM_MD}")
    return 0


def _ranking(args: argparse.Namespace) -> int:
    from .avoidance.loss import LossParameters
    from .avoidance.ranking import ranking_inputs, write

    given = LossParameters(p_f=args.p_f, P_em=args.p_em, P_pc=args.p_pc, t_pc=args.t_pc,
                           E_misc=args.e_misc)
    rows, params = ranking_inputs(args.table, given, args.measured)
    for path in write(rows, args.out, params, args.max_days, args.measured).values():
        print(path)
    return 0


def _case_figure(args: argparse.Namespace) -> int:
    from .avoidance.case_figure import FORCE, draw, fly_case, write_traces
    from .avoidance.evaluate import study_predictor

    case = fly_case(args.test_study, study_predictor(args.test_study, args.predictor), args.id)
    print(draw(case, args.out))
    for path in write_traces(case, args.out.parent):
        print(path)
    print(json.dumps({"id": case["id"],
                      "peak_without_N": float(case["without"].signal(FORCE).max()),
                      "peak_with_N": float(case["with"].signal(FORCE).max())}))
    return 0


def _tradeoff(args: argparse.Namespace) -> int:
    from .reports.tradeoff import point, write

    print(write([point(*given) for given in args.points], args.out))
    return 0


def _alpha_limit(args: argparse.Namespace) -> int:
    from .avoidance import alpha_limit

    if args.step == "fit":
        result = alpha_limit.fit(args.mechanism, args.out, args.margin_deg, args.floor_deg)
        print(" ".join(f"--set {line}" for line in result["set"]))
        print(f"written: {args.out / alpha_limit.ALPHA_LIMIT_JSON}, "
              f"{args.out / alpha_limit.ALPHA_LIMIT_PNG}")
    else:
        print(json.dumps(alpha_limit.row(args.without_dirs, args.with_dirs, args.out), indent=1))
        print(f"written: {args.out / alpha_limit.ROW_JSON}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from .reports.compare import compare, markdown

    print(markdown(compare(args.studies, args.out)["studies"]), end="")
    print(f"written: {args.out / 'compare.md'}, {args.out / 'ccdf.png'}")
    return 0


def _study(args: argparse.Namespace) -> int:
    from .pipeline import run_pipeline

    path = run_pipeline(args.pipeline, args.out, args.scale, args.overrides, _execution(args),
                        str(args.fmu_dir) if args.fmu_dir else None,
                        report=not args.no_report,
                        command=" ".join(["kiteguard", *sys.argv[1:]]))
    print(f"written: {path}")
    return 0


HANDLERS: dict[str, Callable[[argparse.Namespace], int]] = {
    "build": _build, "check": _check, "run": _run, "export-ssp": _export_ssp,
    "report": _report, "train": _train, "ss": _ss, "mc": _mc, "evaluate": _evaluate,
    "mechanism": _mechanism, "ranking": _ranking, "case-figure": _case_figure,
    "tradeoff": _tradeoff, "study": _study, "alpha-limit": _alpha_limit,
    "compare": _compare,
}


USER_ERRORS = (StudyError, FileNotFoundError, MemoryError, ValueError)
"""Errors of the input (scenario, study folder, data), not of kiteguard: exit 2."""


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return HANDLERS[args.command](args)
    except ScenarioError as exc:
        for problem in exc.problems:
            print(f"error: {problem}", file=sys.stderr)
        return 2
    except USER_ERRORS as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
