"""Many small subset-simulation runs of a linear problem: the sample of the bias tests.

``tests/test_subset_statistics.py`` checks their mean against exact theory and a pinned
value; ``tests/benchmarks/bench_subset_bias.py`` measures that pinned value over many more
seeds. The size is chosen for power per CPU second: at ``n_per_level = 20`` (two chains of ten)
one order statistic moves a level's estimate by a third, against a few per cent at 500.
"""

from __future__ import annotations

import math

import numpy as np

from kiteguard.analysis.generation.limit_states import linear
from kiteguard.analysis.generation.subset import subset_simulation
from kiteguard.analysis.runs.outcomes import Vectorised

PROBLEM = linear(dimension=10, beta=2.0)  # p_f = Phi(-2) = 0.02275: two or three levels
N_PER_LEVEL = 20
P_S = 0.1


def runs(seeds: range) -> tuple[np.ndarray, np.ndarray]:
    """Per seed: the level-0 threshold's exact exceedance Phi(-t_0), and p_hat / p_f."""
    limit_state = Vectorised(PROBLEM.g)
    q0, ratio = [], []
    for seed in seeds:
        res = subset_simulation(limit_state, PROBLEM.dimension, PROBLEM.threshold,
                                N_PER_LEVEL, P_S, seed=seed)
        q0.append(0.5 * math.erfc(res.levels[0].threshold / math.sqrt(2.0)))
        ratio.append(res.p_f / PROBLEM.p_f)
    return np.array(q0), np.array(ratio)
