"""Synthetic labelled windows for the step-B tests and benchmarks.

Shared by tests/test_train*.py and tests/benchmarks/bench_svm_scale.py
(benchmarks put tests/ on ``sys.path``), so they all train on one problem.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def synthetic_windows(n_upset: int, n_nominal: int, seed: int, n: int = 50,
                      signals: Sequence[str] = ("F_t", "a_z_tau"), ramp: float = 30.0
                      ) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Windows of ``n`` samples per signal and labels (-1 upset first, then +1 nominal).

    F_t is noise (20 N) around 1.5 kN; in upset windows it ramps up by ``ramp``
    N per sample over the last 5-20 samples. Every other signal is unit noise.
    """
    rng = np.random.default_rng(seed)
    total = n_upset + n_nominal
    force = 1500.0 + 20.0 * rng.normal(size=(total, n))
    k = np.arange(n)
    for i in range(n_upset):
        onset = n - rng.integers(5, 21)
        force[i] += ramp * np.clip(k - onset, 0, None)
    noise = {s: rng.normal(size=(total, n)) for s in signals if s != "F_t"}
    labels = np.r_[-np.ones(n_upset, dtype=int), np.ones(n_nominal, dtype=int)]
    return {s: force if s == "F_t" else noise[s] for s in signals}, labels
