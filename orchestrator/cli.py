"""The ``kiteguard`` command line: build, check, run, export-ssp, ss, train, report."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .errors import ScenarioError

DEFAULT_SCENARIO = "nominal"


def _fmu_dir_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fmu-dir", type=Path, default=None,
                   help="folder of the built-in FMUs (default: $KITEGUARD_FMU_DIR or "
                        "~/.cache/kiteguard/fmus)")


def _set_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set stop_time=10 or "
                        "--set components.wind.parameters.intensity=3 (repeatable)")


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

    p = sub.add_parser("report", help="figures of a run: flight path, tether force, winch",
                       description="Write PNG figures into RUN_DIR (a 'kiteguard run' output): "
                                   "3-D flight path with the tether, tether force and set "
                                   "point, reel speed and power, flight mode.")
    p.add_argument("run_dir", type=Path)

    p = sub.add_parser("train", help="train the SVM upset predictor on result CSVs",
                       description="Segment every result CSV under STUDY_DIR, select features "
                                   "by 10-fold CV MCC, fit the Nystroem RBF SVM and write "
                                   "MODEL_DIR/model.json (+ model.npz) for the monitor's "
                                   "model_path parameter.")
    p.add_argument("study_dir", type=Path, help="folder with result CSVs (searched recursively)")
    p.add_argument("--out", type=Path, required=True, help="model directory")
    p.add_argument("--components", type=int, default=1000,
                   help="Nystroem components of the final RBF SVM (default 1000; its fit needs "
                        "about 24 B per balanced vector and component)")
    p.add_argument("--jobs", type=int, default=2,
                   help="threads for the feature selection (default 2)")

    from kiteguard.analysis.cli import add_mc, add_ss

    for add in (add_ss, add_mc):
        p = add(sub)
        _set_arg(p)
        _fmu_dir_arg(p)
    return parser


def _problems_exit(exc: ScenarioError) -> int:
    for problem in exc.problems:
        print(f"error: {problem}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "build":
            from .build import build, default_fmu_dir

            out = args.out or default_fmu_dir()
            for role, path in build(out, force=args.force).items():
                print(f"{role}: {path}")
            return 0
        if args.command == "check":
            from .interface import checked
            from .scenario import load_scenario

            scenario = load_scenario(args.scenario, args.overrides)
            checked(scenario, args.fmu_dir)
            print(f"{args.scenario}: ok ({len(scenario.components)} components)")
            return 0
        if args.command == "run":
            from .master import run_scenario

            result = run_scenario(args.scenario, args.out, args.seed, args.overrides,
                                  args.fmu_dir, progress=True)
            summary = result.summary
            print(json.dumps(summary, indent=1))
            if summary["status"] != "ok":
                print(f"error: {summary['error']}", file=sys.stderr)
                return 1
            return 0
        if args.command == "export-ssp":
            from .scenario import load_scenario
            from .ssp import export_ssp

            scenario = load_scenario(args.scenario, args.overrides)
            print(export_ssp(scenario, args.output, args.fmu_dir, args.noise_inputs))
            return 0
        if args.command == "report":
            from kiteguard.analysis.report import report

            try:
                figures = report(args.run_dir)
            except FileNotFoundError as exc:
                print(f"error: {exc}", file=sys.stderr)
                return 2
            for path in figures:
                print(path)
            return 0
        if args.command == "train":
            from kiteguard.analysis.train import main_train

            try:
                return main_train(args.study_dir, args.out, args.components, args.jobs)
            except (FileNotFoundError, MemoryError, ValueError) as exc:
                print(f"error: {exc}", file=sys.stderr)
                return 2
        if args.command in ("ss", "mc"):
            from kiteguard.analysis.cli import run_mc, run_ss

            return run_ss(args) if args.command == "ss" else run_mc(args)
    except ScenarioError as exc:
        return _problems_exit(exc)
    return 2


if __name__ == "__main__":
    sys.exit(main())
