"""The run's noise input theta: 10 Hz standard-normal samples for eta_u, eta_v, eta_w."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from .scenario import NOISE_CHANNELS, NOISE_RATE


def samples_needed(stop_time: float) -> int:
    """Number of 10 Hz samples a run of ``stop_time`` seconds uses (d = 3 x that)."""
    return math.ceil(stop_time * NOISE_RATE - 1e-9)


def theta_from_seed(seed: int, stop_time: float) -> np.ndarray:
    """Samples of shape (n, 3) from numpy's default_rng(seed)."""
    return np.random.default_rng(seed).standard_normal((samples_needed(stop_time), 3))


def noise_samples(path: Path, stop_time: float) -> np.ndarray:
    """Samples from a ``.npy`` file of shape (n, 3) or a CSV with columns eta_u, eta_v, eta_w.

    Raises ValueError naming the file for anything else: no such file, not an array,
    pickled objects, a wrong shape or dtype, too few rows, non-finite values.
    """
    path = Path(path)
    needed = samples_needed(stop_time)
    try:
        if path.suffix == ".npy":
            theta = np.load(path, allow_pickle=False)
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("error")  # an empty or ragged CSV is an error here
                table = np.genfromtxt(path, delimiter=",", names=True)
            missing = [c for c in NOISE_CHANNELS if c not in (table.dtype.names or ())]
            if missing:
                raise ValueError(f"lacks the columns {missing}")
            theta = np.column_stack([np.atleast_1d(table[c]) for c in NOISE_CHANNELS])
    except (OSError, ValueError, UserWarning, EOFError) as exc:
        raise ValueError(f"{path}: cannot read theta: {exc}") from None
    if theta.dtype.kind not in "fiu":
        raise ValueError(f"{path}: theta must hold real numbers, got dtype {theta.dtype}")
    if theta.ndim != 2 or theta.shape[1] != 3 or theta.shape[0] < needed:
        raise ValueError(f"{path}: theta must have shape (>= {needed}, 3) for {stop_time} s, "
                         f"got {theta.shape}")
    theta = theta.astype(np.float64)
    if not np.isfinite(theta).all():
        row = int(np.flatnonzero(~np.isfinite(theta).all(axis=1))[0])
        raise ValueError(f"{path}: theta row {row} is not finite: {theta[row].tolist()}")
    return theta
