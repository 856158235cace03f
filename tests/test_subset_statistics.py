"""Subset simulation's statistics with power: 1000 small runs against exact order statistics
and the pinned mean of the estimator; the reference problems not run through it elsewhere.

The tolerances are four standard errors of the mean over the runs (and of the pinned value).
A threshold taken one order statistic off (the 3rd and 4th largest of 20 instead of the 2nd
and 3rd) moves the level-0 mean by 23 standard errors and the estimator's mean from 1.20 to
0.87 p_f, 9 standard errors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import dblquad
from scipy.special import gammaln, ndtr, ndtri
from subset_bias import N_PER_LEVEL, P_S, runs

from kiteguard.analysis.generation.limit_states import make_problem
from kiteguard.analysis.generation.subset import subset_simulation
from kiteguard.analysis.runs.outcomes import Vectorised

RUNS = 1000
# mean p_hat / p_f of the engine on subset_bias.PROBLEM, measured over seeds 1e6 .. 1e6 + 4e4
# by `python tests/benchmarks/bench_subset_bias.py`: the estimator's O(1/N) bias at N = 20
# (+6.5 % at N = 500); re-pin with that command after an intended change of the engine.
PINNED_RATIO, PINNED_SE = 1.1973, 0.0059


@pytest.fixture(scope="module")
def sample() -> tuple[np.ndarray, np.ndarray]:
    return runs(range(RUNS))


def _midpoint_exceedance_mean(n: int, k: int) -> float:
    """E[Phi(-t)] with t the midpoint of the k-th and (k+1)-th largest of n iid N(0, 1).

    In u = Phi(-y) these are the k-th and (k+1)-th smallest of n uniforms, joint density
    n! / ((k-1)! (n-k-1)!) u^(k-1) (1-v)^(n-k-1) on u < v.
    """
    c = math.exp(gammaln(n + 1) - gammaln(k) - gammaln(n - k))
    value, _ = dblquad(lambda v, u: c * u ** (k - 1) * (1 - v) ** (n - k - 1)
                       * ndtr(0.5 * (ndtri(u) + ndtri(v))), 0.0, 1.0, lambda u: u, 1.0,
                       epsabs=1e-11, epsrel=1e-10)
    return value


def test_level_zero_threshold_follows_the_order_statistics_law(sample) -> None:
    """The paper's intermediate threshold (mean of the n_c-th and (n_c + 1)-th largest): the
    exact exceedance of the level-0 threshold averages to its closed-form expectation."""
    q0, _ = sample
    n_chains = round(N_PER_LEVEL * P_S)
    exact = _midpoint_exceedance_mean(N_PER_LEVEL, n_chains)
    assert exact == pytest.approx(0.11561, abs=1e-5)  # between 2/21 and 3/21
    assert abs(q0.mean() - exact) < 4 * q0.std(ddof=1) / math.sqrt(RUNS), (q0.mean(), exact)


def test_estimator_mean_is_the_pinned_one(sample) -> None:
    _, ratio = sample
    se = math.hypot(ratio.std(ddof=1) / math.sqrt(RUNS), PINNED_SE)
    assert abs(ratio.mean() - PINNED_RATIO) < 4 * se, (ratio.mean(), se)


@pytest.mark.parametrize("name", ["four_branch", "parabolic", "convex_linear",
                                  "sum_of_exponentials"])
def test_reference_problem_through_subset_simulation(name: str) -> None:
    """The published p_f within four standard errors of the mean of 16 runs (n_s = 500, where
    the bias is a few per cent); each run's c.o.v. estimate near the spread across runs."""
    problem = make_problem(name)
    ls = Vectorised(problem.g)
    res = [subset_simulation(ls, problem.dimension, problem.threshold, 500, seed=s)
           for s in range(16)]
    ratio = np.array([r.p_f for r in res]) / problem.p_f
    assert all(r.converged for r in res)
    assert abs(ratio.mean() - 1.0) < 4 * ratio.std(ddof=1) / math.sqrt(len(res)), ratio.mean()
    assert 0.5 < np.mean([r.cov for r in res]) / ratio.std(ddof=1) < 2.0
