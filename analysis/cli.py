"""Arguments and handlers of the study subcommands ``kiteguard ss`` and ``kiteguard mc``.

The ``kiteguard`` command line adds these to its parser and calls the
handlers, so the study options live beside the code that uses them.
"""

from __future__ import annotations

import argparse
import json
import sys

from .executors import KEEP_CSV
from .rundata import KEPT_SIGNALS
from .runner import MAX_ERROR_FRACTION, StudyError
from .subset import DEFAULT_PROPOSAL, PROPOSALS, TooManyErrors


def _signals(text: str) -> list[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


def _runner_args(p: argparse.ArgumentParser, default_workers: str) -> None:
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None,
                       help=f"local worker processes (default: {default_workers})")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="Dask scheduler address, e.g. tcp://host:8786")
    p.add_argument("--resume", action="store_true",
                   help="continue the study in --out without re-running recorded evaluations")
    p.add_argument("--timeout", type=float, default=None, metavar="SECONDS",
                   help="wall-time limit of one run: a run that takes longer is killed and "
                        "recorded as a time-out (default: none)")
    p.add_argument("--keep-csv", choices=KEEP_CSV, default="none",
                   help="which runs keep their data in DIR/csv as .csv.gz (default none; "
                        "failures: every run that is not ok or reaches the threshold; step B "
                        "needs failures and nominal runs: all)")
    p.add_argument("--signals", type=_signals, default=None, metavar="LIST",
                   help="comma-separated role.variable columns the kept data hold, or 'all' "
                        f"(default: the {len(KEPT_SIGNALS)} signals steps B and C read, "
                        "kiteguard.analysis.rundata.KEPT_SIGNALS)")
    p.add_argument("--max-error-fraction", type=float, default=MAX_ERROR_FRACTION,
                   metavar="F", help="share of runs without a result (errors, time-outs) "
                                     "above which the study warns and exits with 1 "
                                     f"(default {MAX_ERROR_FRACTION})")


def add_ss(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """The ``ss`` subcommand's parser (without ``--set`` and ``--fmu-dir``)."""
    p = sub.add_parser("ss", help="subset simulation of a scenario or an analytic problem",
                       description="Estimate a failure probability by subset simulation and "
                                   "write DIR/settings.json, records.jsonl, theta/, levels.json, "
                                   "summary.json and ccdf.json/.png. A scenario gives g = max "
                                   "tether force (failure at 2000 N; a crash is a failure of "
                                   "its own kind); a file with a 'problem:' key is an analytic "
                                   "reference problem (see scenarios/ss_linear.yaml).")
    p.add_argument("file", help="scenario or analytic problem YAML, or a built-in scenario")
    p.add_argument("--out", required=True, help="study directory")
    _runner_args(p, "all cores for a scenario, in-process for a problem")
    p.add_argument("--seed", type=int, default=None, help="seed of the study (default: file or 0)")
    p.add_argument("--n-per-level", type=int, default=None,
                   help="samples per level (default: file or 1000)")
    p.add_argument("--max-levels", type=int, default=None,
                   help="stop after this many levels (default: file or 20)")
    p.add_argument("--threshold", type=float, default=None,
                   help="failure threshold of g (default: 2000 N, or the problem's)")
    p.add_argument("--adapt-every", type=int, default=None, metavar="CHAINS",
                   help="chains per adaptation group, which run together as one batch (default: "
                        "file or 10; with many workers use at least the number of workers)")
    p.add_argument("--proposal", choices=PROPOSALS, default=None,
                   help="MCMC proposal: mma (modified Metropolis, the paper's) or acs "
                        f"(adaptive conditional sampling) (default: file or {DEFAULT_PROPOSAL})")
    return p


def run_ss(args: argparse.Namespace) -> int:
    """Run ``kiteguard ss``; exit code 0, 1 (too many runs without a result) or 2 (bad input)."""
    from pathlib import Path

    from .study import run_file

    try:
        summary = run_file(Path(args.file), Path(args.out), args.workers, args.scheduler,
                           args.resume, args.seed, args.n_per_level, args.threshold,
                           args.overrides, args.fmu_dir, progress=True,
                           keep_csv=args.keep_csv, signals=args.signals, timeout=args.timeout,
                           proposal=args.proposal, max_levels=args.max_levels,
                           adapt_every=args.adapt_every,
                           max_error_fraction=args.max_error_fraction)
    except (StudyError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except TooManyErrors as exc:
        print(f"error: {exc}: the study cannot go on (see the records' errors in "
              f"{args.out}/records.jsonl)", file=sys.stderr)
        return 1
    print(json.dumps({k: v for k, v in summary.items() if k != "levels"}, indent=1))
    return 1 if summary["errors"]["over_limit"] else 0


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
    _runner_args(p, "2")
    return p


def run_mc(args: argparse.Namespace) -> int:
    """Run ``kiteguard mc``; exit code 0, 1 (too many runs without a result) or 2 (bad input)."""
    from pathlib import Path

    from .campaign import run_campaign

    try:
        stats = run_campaign(args.scenario, Path(args.out), args.seeds, args.first_seed,
                             args.workers or (None if args.scheduler else 2), args.overrides,
                             str(args.fmu_dir) if args.fmu_dir else None, progress=True,
                             resume=args.resume, scheduler=args.scheduler,
                             keep_csv=args.keep_csv, signals=args.signals,
                             timeout=args.timeout, max_error_fraction=args.max_error_fraction)
    except (StudyError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(stats, indent=1))
    return 1 if stats["errors"]["over_limit"] else 0
