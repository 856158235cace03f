"""Repeated-run accuracy of the subset-simulation engine on every benchmark class.

Run as ``python tests/benchmarks/bench_subset.py [--reps 200] [--ot-reps 100] [--n 1000]``.
For each problem and proposal (modified Metropolis ``mma``, adaptive conditional
sampling ``acs``): mean p_hat / p_f with its standard error, empirical c.o.v.
over the repetitions, mean in-run (Au-Beck) c.o.v., mean number of levels. If
``openturns`` is importable, its ``SubsetSampling`` (default proposal, p_s = 0.1,
n per level) runs the same problems with the same budget beside. The targets
checked per problem and proposal: mean within +-10 % of p_f, c.o.v. across runs
at most OpenTURNS'. Exit status 1 if a check of the default proposal fails.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

import numpy as np

from kiteguard.analysis.generation.limit_states import Problem, make_problem
from kiteguard.analysis.generation.subset import DEFAULT_PROPOSAL, PROPOSALS, subset_simulation
from kiteguard.analysis.runs.outcomes import Vectorised

PROBLEMS: list[tuple[str, dict[str, Any]]] = [
    ("linear", {"dimension": 1000, "beta": 5.069}),
    ("four_branch", {}),
    ("parabolic", {}),
    ("convex_linear", {}),
    ("sum_of_exponentials", {}),
    ("sphere", {"dimension": 20}),
    ("sphere", {"dimension": 50}),
    ("sphere", {"dimension": 200}),
    ("two_modes", {"dimension": 100, "beta": 5.0}),
    ("paraboloid", {"dimension": 100, "beta": 3.0, "curvature": 0.05}),
    ("hyperbolic", {}),
]


def label(name: str, params: dict[str, Any]) -> str:
    """Row name: the problem and its dimension if it has one."""
    return f"{name}, d = {params['dimension']}" if "dimension" in params else name


def stats(problem: Problem, p_hat: np.ndarray, cov_in: np.ndarray, levels: np.ndarray,
          seconds: float) -> dict[str, float]:
    """Summary figures of repeated estimates."""
    mean = float(np.mean(p_hat))
    emp = float(np.std(p_hat, ddof=1) / mean) if mean > 0 else math.inf
    return {"p_f": problem.p_f, "reps": len(p_hat), "mean_ratio": mean / problem.p_f,
            "sem_ratio": float(np.std(p_hat, ddof=1) / math.sqrt(len(p_hat)) / problem.p_f),
            "cov_empirical": emp, "cov_in_run": float(np.mean(cov_in)),
            "levels": float(np.mean(levels)), "seconds": seconds}


def run_ours(problem: Problem, reps: int, n: int, proposal: str) -> dict[str, float]:
    """Our engine, seeds 0..reps-1."""
    ls = Vectorised(problem.g)
    start = time.perf_counter()
    res = [subset_simulation(ls, problem.dimension, problem.threshold, n, seed=s,
                             proposal=proposal) for s in range(reps)]
    return stats(problem, np.array([r.p_f for r in res]), np.array([r.cov for r in res]),
                 np.array([len(r.levels) for r in res]), time.perf_counter() - start)


def run_openturns(problem: Problem, reps: int, n: int) -> dict[str, float]:
    """OpenTURNS SubsetSampling (default proposal), same p_s and samples per level."""
    import openturns as ot

    def g_sample(x: Any) -> np.ndarray:
        return problem.g(np.asarray(x))[:, None]

    fn = ot.PythonFunction(problem.dimension, 1, func_sample=g_sample)
    x = ot.RandomVector(ot.Normal(problem.dimension))
    event = ot.ThresholdEvent(ot.CompositeRandomVector(fn, x), ot.GreaterOrEqual(),
                              problem.threshold)
    p_hat, cov_in, levels = [], [], []
    start = time.perf_counter()
    for s in range(reps):
        ot.RandomGenerator.SetSeed(s)
        algo = ot.SubsetSampling(event)
        algo.setConditionalProbability(0.1)
        algo.setBlockSize(n)
        algo.setMaximumOuterSampling(1)
        algo.run()
        r = algo.getResult()
        p_hat.append(r.getProbabilityEstimate())
        cov_in.append(r.getCoefficientOfVariation())
        levels.append(algo.getStepsNumber())
    return stats(problem, np.array(p_hat), np.array(cov_in), np.array(levels),
                 time.perf_counter() - start)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=200, help="repetitions of our engine")
    parser.add_argument("--ot-reps", type=int, default=100, help="repetitions of OpenTURNS")
    parser.add_argument("--ot-reps-linear", type=int, default=20,
                        help="OpenTURNS repetitions of the d = 1000 problem (~35 s each)")
    parser.add_argument("--n", type=int, default=1000, help="samples per level")
    parser.add_argument("--only", default=None, help="run only problems whose row contains this")
    parser.add_argument("--json", default=None, help="also write the figures to this file")
    args = parser.parse_args()
    try:
        import openturns  # noqa: F401

        have_ot = True
    except ImportError:
        have_ot = False
    table: dict[str, dict[str, dict[str, float]]] = {}
    print(f"{'problem':24s} {'engine':10s} {'reps':>4s} {'p_f':>9s} {'mean/pf':>8s} "
          f"{'sem':>6s} {'cov emp':>8s} {'cov run':>8s} {'levels':>6s} {'s':>6s}")
    for name, params in PROBLEMS:
        row = label(name, params)
        if args.only and args.only not in row:
            continue
        problem = make_problem(name, **params)
        runs = {p: (lambda pr, p=p: run_ours(pr, args.reps, args.n, p)) for p in PROPOSALS}
        if have_ot:
            reps = args.ot_reps_linear if name == "linear" else args.ot_reps
            runs["openturns"] = lambda pr, reps=reps: run_openturns(pr, reps, args.n)
        table[row] = {}
        for engine, fn in runs.items():
            r = fn(problem)
            table[row][engine] = r
            print(f"{row:24s} {engine:10s} {r['reps']:4d} {r['p_f']:9.3e} "
                  f"{r['mean_ratio']:8.3f} {r['sem_ratio']:6.3f} {r['cov_empirical']:8.3f} "
                  f"{r['cov_in_run']:8.3f} {r['levels']:6.2f} {r['seconds']:6.1f}", flush=True)
    checks: dict[str, dict[str, bool]] = {}
    for row, engines in table.items():
        for proposal in PROPOSALS:
            r = engines[proposal]
            ok = {"mean within 10 %": abs(r["mean_ratio"] - 1.0) <= 0.1}
            if "openturns" in engines:
                ok["cov <= OpenTURNS"] = (r["cov_empirical"]
                                          <= engines["openturns"]["cov_empirical"])
            checks[f"{row} / {proposal}"] = ok
            print(f"{row:24s} {proposal}: " + ", ".join(
                f"{k}: {'ok' if v else 'FAILED'}" for k, v in ok.items()))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"reps": args.reps, "n": args.n, "table": table, "checks": checks}, f,
                      indent=1)
    default_ok = all(all(v.values()) for k, v in checks.items()
                     if k.endswith(f"/ {DEFAULT_PROPOSAL}"))
    return 0 if default_ok else 1


if __name__ == "__main__":
    sys.exit(main())
