"""Subset simulation (Au & Beck 2001) and direct Monte Carlo over iid standard-normal inputs.

Convention (used throughout ``kiteguard.analysis``): a limit state maps a
sample ``u`` (iid standard normal, any dimension) to a response ``g`` where a
larger value is closer to failure; **failure is ``g >= threshold``** (the AWE
response is the maximum tether force, failure at 2 kN). Reference problems
stated as ``G(u) <= 0`` are converted by ``g = -G`` with threshold 0, or to an
equivalent response (see :mod:`kiteguard.analysis.limit_states`).

Algorithm (paper Sec. "Upset Condition Generation", Algorithm 1):

- level 0: ``n_s`` direct Monte Carlo samples;
- intermediate threshold: mean of the ``n_s p_s``-th and ``(n_s p_s + 1)``-th
  largest ``g`` (paper Eq. int_th); the ``n_c = n_s p_s`` samples above it seed
  ``n_c`` chains of ``1/p_s - 1`` new states each (the seed is the chain's first
  state) by the modified Metropolis algorithm: component-wise Gaussian proposal
  ``N(u_k, sigma_k^2)``, component accepted with ratio ``phi(x~)/phi(x)``, the
  candidate accepted only if its ``g`` reaches the current threshold;
- proposal spread adaptive (Papaioannou et al. 2015): ``sigma_k = lambda *
  sigma_hat_k`` (``sigma_hat_k``: std of the seeds' component ``k``), chains run
  in groups of ``adapt_every`` chains (one step of a group is one batch), and
  after each group ``log lambda += (a_hat - 0.44) / sqrt(i)``; lambda starts at
  0.6 and is carried to the next level;
- stop once the threshold reaches the failure threshold (equivalently, for a
  continuous ``g``, more than ``n_s p_s`` samples fail: the paper's rule);
  ``p_f = prod_j p_j * n_f / n_s`` (``= p_s^(m-1) n_f / n_s`` without failed
  evaluations);
- c.o.v.: ``delta_j^2 = (1 - p_j) / (N p_j) (1 + gamma_j)`` with the chain
  correlation factor ``gamma_j`` (Au & Beck 2001, Eq. 27-29; 0 at level 0);
  ``cov`` is ``sqrt(sum delta_j^2)`` (levels uncorrelated, the usual estimate
  and a lower bound), ``cov_upper`` is ``sum delta_j`` (fully correlated levels).

Failed evaluations (status error) are never counted as safe or failed: at
level 0 (and in direct Monte Carlo) they are excluded, so ``p_0 = n_c / n_valid``
and the probability is conditional on a successful evaluation; in a chain a
failed candidate is a rejected proposal (the chain stays). Each level reports
how many evaluations failed. A level with no more than ``n_c`` valid samples
raises :class:`TooManyErrors`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

OnResult = Callable[[int, float, "str | None"], None]
"""Called as each sample of a batch completes: ``(row, g, error)``, error ``None`` when ok."""


@dataclass
class Batch:
    """Results of one batch: ``g`` (NaN where the evaluation failed) and per-row errors."""

    g: np.ndarray
    errors: list[str | None]

    @property
    def ok(self) -> np.ndarray:
        """Boolean mask of the successful evaluations."""
        return np.fromiter((e is None for e in self.errors), dtype=bool, count=len(self.errors))


class LimitState(Protocol):
    """Batch limit state: evaluates all rows of ``u`` (shape (n, d)) together."""

    def __call__(self, u: np.ndarray, on_result: OnResult | None = None) -> Batch: ...


class Vectorised:
    """A :class:`LimitState` from a vectorised ``g(u) -> (n,)``; non-finite values are errors."""

    def __init__(self, fn: Callable[[np.ndarray], np.ndarray]) -> None:
        self.fn = fn

    def __call__(self, u: np.ndarray, on_result: OnResult | None = None) -> Batch:
        g = np.asarray(self.fn(u), dtype=float).reshape(len(u))
        errors: list[str | None] = [None if math.isfinite(v) else f"non-finite g: {v}"
                                    for v in g]
        g = np.where(np.isfinite(g), g, np.nan)
        if on_result is not None:
            for i, (v, e) in enumerate(zip(g, errors, strict=True)):
                on_result(i, float(v), e)
        return Batch(g, errors)


@dataclass
class SampleIds:
    """Who the rows of a batch are: level, MCMC step, chain and parent evaluation ids.

    Evaluation ids are consecutive: row ``i`` of the batch has id ``first_id + i``.
    At level 0 (and in Monte Carlo) ``chain`` is the sample index, ``step`` 0 and
    ``parent`` -1; in a chain, ``parent`` is the id of the state the candidate
    was proposed from and ``origin`` the id of the chain's seed.
    """

    level: int
    step: int
    first_id: int
    chain: np.ndarray
    parent: np.ndarray
    origin: np.ndarray


class Recorder(Protocol):
    """Hook for persistence: evaluates a batch (possibly from stored records) and logs levels."""

    def evaluate(self, limit_state: LimitState, u: np.ndarray, ids: SampleIds,
                 on_result: OnResult | None) -> Batch: ...

    def level_done(self, level: Level) -> None: ...


class TooManyErrors(RuntimeError):
    """A level kept no more valid samples than the number of chains it must seed."""


@dataclass
class Level:
    """One subset level: its threshold, conditional probability and c.o.v. contribution."""

    index: int
    threshold: float  # intermediate threshold (the failure threshold at the last level)
    p: float  # estimated conditional probability P(g >= threshold | previous level)
    gamma: float  # chain-correlation factor (0 at level 0)
    cov: float  # delta_j
    n_samples: int  # valid samples at this level
    n_evaluations: int  # evaluations made to populate this level
    n_errors: int  # of which failed
    n_exceed: int  # samples with g >= threshold
    spread: float | None = None  # lambda used by the chains of this level (None at level 0)
    acceptance: float | None = None  # mean candidate acceptance of this level's chains

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly view."""
        return dict(self.__dict__)


@dataclass
class SubsetResult:
    """Estimate and diagnostics of one subset-simulation run."""

    p_f: float
    cov: float  # sqrt(sum delta_j^2): levels uncorrelated (lower bound)
    cov_upper: float  # sum delta_j: fully correlated levels (upper bound)
    levels: list[Level]
    threshold: float
    converged: bool  # False when max_levels stopped the run before reaching the threshold
    n_evaluations: int
    n_errors: int
    n_failure_evaluations: int  # evaluations with g >= threshold over the whole run
    failure_u: np.ndarray = field(repr=False)  # final-level states with g >= threshold
    failure_g: np.ndarray = field(repr=False)

    @property
    def thresholds(self) -> list[float]:
        """Intermediate thresholds, the last one being the failure threshold."""
        return [lv.threshold for lv in self.levels]

    def summary(self) -> dict[str, Any]:
        """JSON-friendly summary (no sample arrays)."""
        return {"method": "subset", "p_f": self.p_f, "cov": self.cov,
                "cov_upper": self.cov_upper, "threshold": self.threshold,
                "converged": self.converged, "n_levels": len(self.levels),
                "thresholds": self.thresholds, "n_evaluations": self.n_evaluations,
                "n_errors": self.n_errors, "n_failure_samples": len(self.failure_g),
                "n_failure_evaluations": self.n_failure_evaluations,
                "levels": [lv.as_dict() for lv in self.levels]}


@dataclass
class MonteCarloResult:
    """Direct Monte Carlo estimate; failed evaluations are excluded from the counts."""

    p_f: float
    cov: float
    threshold: float
    n_evaluations: int
    n_errors: int
    n_failures: int

    def summary(self) -> dict[str, Any]:
        """JSON-friendly summary."""
        return {"method": "monte_carlo", **self.__dict__}


def level_cov(p: float, n: int, gamma: float) -> float:
    """Au & Beck c.o.v. of a level's estimate ``p`` from ``n`` samples with correlation factor."""
    if p <= 0.0:
        return math.inf
    # gamma estimated from few short chains can come out below -1, where the variance
    # factor 1 + gamma would be negative: it is held at 0
    return math.sqrt((1.0 - p) / (n * p) * max(1.0 + gamma, 0.0))


def chain_gamma(indicator: np.ndarray) -> float:
    """Chain-correlation factor gamma of Au & Beck (2001), Eq. 27-29.

    ``indicator`` has shape (n_chains, chain_length): row ``j`` is chain ``j``
    in the order its states were generated (seed first). The lag-``k``
    covariance pairs states ``k`` steps apart *within* a chain only.
    """
    ind = np.asarray(indicator, dtype=float)
    n_chains, length = ind.shape
    n = n_chains * length
    p = ind.mean()
    r0 = p * (1.0 - p)
    if r0 <= 0.0:
        return 0.0
    gamma = 0.0
    for k in range(1, length):
        r_k = float(np.sum(ind[:, :-k] * ind[:, k:])) / (n - k * n_chains) - p * p
        gamma += 2.0 * (1.0 - k / length) * r_k / r0
    return float(gamma)


def modified_metropolis(rng: np.random.Generator, current: np.ndarray,
                        sigma: np.ndarray) -> np.ndarray:
    """Candidates by component-wise Metropolis steps targeting N(0, 1) (paper Alg. 1, l. 2-6)."""
    xi = current + sigma * rng.standard_normal(current.shape)
    log_ratio = 0.5 * (current * current - xi * xi)
    keep = np.log(rng.random(current.shape)) < log_ratio
    return np.where(keep, xi, current)


class _Runner:
    """Evaluation plumbing shared by subset simulation and Monte Carlo."""

    def __init__(self, limit_state: LimitState, recorder: Recorder | None,
                 progress: bool) -> None:
        self.limit_state = limit_state
        self.recorder = recorder
        self.progress = progress
        self.next_id = 0
        self.n_failures = 0
        self.bar: Any = None

    def open_bar(self, total: int, desc: str) -> None:
        if self.progress:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=desc, unit="eval", leave=True)

    def close_bar(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def evaluate(self, u: np.ndarray, level: int, step: int, chain: np.ndarray,
                 parent: np.ndarray, origin: np.ndarray, threshold: float) -> Batch:
        ids = SampleIds(level, step, self.next_id, chain, parent, origin)
        self.next_id += len(u)
        tick = None if self.bar is None else (lambda i, g, e: self.bar.update(1))
        if self.recorder is None:
            batch = self.limit_state(u, tick)
        else:
            batch = self.recorder.evaluate(self.limit_state, u, ids, tick)
        self.n_failures += int(np.sum(batch.g[batch.ok] >= threshold))
        return batch


def subset_simulation(limit_state: LimitState, dimension: int, threshold: float,
                      n_per_level: int = 1000, p_s: float = 0.1, seed: int = 0,
                      max_levels: int = 20, adapt_every: int = 10, spread0: float = 0.6,
                      target_acceptance: float = 0.44, recorder: Recorder | None = None,
                      progress: bool = False) -> SubsetResult:
    """Estimate ``P(g(U) >= threshold)``, ``U ~ N(0, I_d)``, by subset simulation.

    All random numbers come from ``numpy.random.default_rng(seed)`` in a fixed
    order, so a run is reproduced exactly from its seed and its ``g`` values
    (which is what :mod:`kiteguard.analysis.study` relies on to resume).
    """
    n_chains = round(n_per_level * p_s)
    if n_chains < 1 or n_per_level % n_chains or not 0.0 < p_s < 1.0:
        raise ValueError(f"n_per_level * p_s must be a positive divisor of n_per_level "
                         f"(got n_per_level={n_per_level}, p_s={p_s})")
    length = n_per_level // n_chains
    rng = np.random.default_rng(seed)
    run = _Runner(limit_state, recorder, progress)

    run.open_bar(n_per_level, "level 0")
    u = rng.standard_normal((n_per_level, dimension))
    idx = np.arange(n_per_level)
    batch = run.evaluate(u, 0, 0, idx, np.full(n_per_level, -1), np.full(n_per_level, -1),
                         threshold)
    run.close_bar()
    ok = batch.ok
    ids = idx[ok]  # evaluation ids of the valid samples
    u, g = u[ok], batch.g[ok]
    chains_g: np.ndarray | None = None  # (n_chains, length) layout of the current level
    n_eval, n_err = n_per_level, int(np.sum(~ok))
    spread, acceptance = None, None
    lam = spread0
    levels: list[Level] = []
    while True:
        j = len(levels)
        n_valid = len(g)
        if n_valid <= n_chains:
            raise TooManyErrors(f"level {j}: only {n_valid} valid samples for {n_chains} chains")
        order = np.argsort(-g, kind="stable")
        t_int = 0.5 * (g[order[n_chains - 1]] + g[order[n_chains]])
        final = t_int >= threshold or j == max_levels - 1
        level_t = threshold if final else float(t_int)
        n_exceed = int(np.sum(g >= level_t))
        p = n_exceed / n_valid if final else n_chains / n_valid
        gamma = 0.0 if chains_g is None else float(chain_gamma(chains_g >= level_t))
        level = Level(j, level_t, p, gamma, level_cov(p, n_valid, gamma), n_valid, n_eval,
                      n_err, n_exceed, spread, acceptance)
        levels.append(level)
        if recorder is not None:
            recorder.level_done(level)
        if final:
            break
        top = order[:n_chains][rng.permutation(n_chains)]
        u, g, ids, chains_g, lam, stats = _grow_chains(
            run, rng, u[top], g[top], ids[top], level_t, j + 1, length, lam, adapt_every,
            target_acceptance, threshold)
        spread, acceptance, n_eval, n_err = stats

    deltas = np.array([lv.cov for lv in levels])
    fail = g >= threshold
    return SubsetResult(
        p_f=float(np.prod([lv.p for lv in levels])), cov=float(np.sqrt(np.sum(deltas**2))),
        cov_upper=float(np.sum(deltas)), levels=levels, threshold=threshold,
        converged=bool(t_int >= threshold), n_evaluations=run.next_id,
        n_errors=sum(lv.n_errors for lv in levels), n_failure_evaluations=run.n_failures,
        failure_u=u[fail], failure_g=g[fail])


def _grow_chains(run: _Runner, rng: np.random.Generator, seeds_u: np.ndarray,
                 seeds_g: np.ndarray, seeds_id: np.ndarray, level_t: float, level: int,
                 length: int, lam: float, adapt_every: int, target: float,
                 threshold: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                            float, tuple[float, float, int, int]]:
    """Populate the next level: ``len(seeds)`` chains of ``length`` states in the domain g >= t."""
    n_chains, dim = seeds_u.shape
    sigma_hat = seeds_u.std(axis=0, ddof=1) if n_chains > 1 else np.ones(dim)
    chain_u = np.empty((n_chains, length, dim))
    chain_g = np.empty((n_chains, length))
    chain_id = np.empty((n_chains, length), dtype=np.int64)
    chain_u[:, 0], chain_g[:, 0], chain_id[:, 0] = seeds_u, seeds_g, seeds_id
    lam_used, n_acc_total, n_prop_total, n_eval, n_err = [], 0, 0, 0, 0
    run.open_bar(n_chains * (length - 1), f"level {level}")
    for i, start in enumerate(range(0, n_chains, adapt_every), start=1):
        group = np.arange(start, min(start + adapt_every, n_chains))
        sigma = lam * sigma_hat
        lam_used.append(lam)
        cur_u, cur_g = seeds_u[group].copy(), seeds_g[group].copy()
        cur_id = seeds_id[group].copy()
        n_acc = 0
        for k in range(1, length):
            cand = modified_metropolis(rng, cur_u, sigma)
            moved = np.any(cand != cur_u, axis=1)
            accept = np.zeros(len(group), dtype=bool)
            if moved.any():
                rows = np.flatnonzero(moved)
                batch = run.evaluate(cand[rows], level, k, group[rows], cur_id[rows],
                                     seeds_id[group[rows]], threshold)
                n_eval += len(rows)
                n_err += int(np.sum(~batch.ok))
                good = batch.ok & (batch.g >= level_t)
                accept[rows[good]] = True
                cur_g[rows[good]] = batch.g[good]
                cur_id[rows[good]] = run.next_id - len(rows) + np.flatnonzero(good)
            cur_u[accept] = cand[accept]
            n_acc += int(accept.sum())
            chain_u[group, k], chain_g[group, k], chain_id[group, k] = cur_u, cur_g, cur_id
        a_hat = n_acc / (len(group) * (length - 1))
        n_acc_total += n_acc
        n_prop_total += len(group) * (length - 1)
        lam = math.exp(math.log(lam) + (a_hat - target) / math.sqrt(i))
    run.close_bar()
    stats = (float(np.mean(lam_used)), n_acc_total / max(n_prop_total, 1), n_eval, n_err)
    return (chain_u.reshape(-1, dim), chain_g.reshape(-1), chain_id.reshape(-1), chain_g,
            lam, stats)


def monte_carlo(limit_state: LimitState, dimension: int, threshold: float, n: int,
                seed: int = 0, batch_size: int = 10_000, recorder: Recorder | None = None,
                progress: bool = False) -> MonteCarloResult:
    """Direct Monte Carlo estimate of ``P(g(U) >= threshold)`` with ``n`` samples in batches."""
    rng = np.random.default_rng(seed)
    run = _Runner(limit_state, recorder, progress)
    run.open_bar(n, "monte carlo")
    n_ok = n_fail = 0
    for start in range(0, n, batch_size):
        m = min(batch_size, n - start)
        u = rng.standard_normal((m, dimension))
        idx = np.arange(start, start + m)
        batch = run.evaluate(u, 0, 0, idx, np.full(m, -1), np.full(m, -1), threshold)
        n_ok += int(batch.ok.sum())
        n_fail += int(np.sum(batch.g[batch.ok] >= threshold))
    run.close_bar()
    p = n_fail / n_ok if n_ok else math.nan
    return MonteCarloResult(p, level_cov(p, n_ok, 0.0) if n_ok else math.nan, threshold, n,
                            n - n_ok, n_fail)
