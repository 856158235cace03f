"""Subset simulation (Au & Beck 2001) and direct Monte Carlo over iid standard-normal inputs.

Convention (used throughout ``kiteguard.analysis``): a limit state maps a
sample ``u`` (iid standard normal, any dimension) to a value ``g`` where a
larger value is closer to failure; **failure is ``g >= threshold``** (the AWE
value is the maximum tether force, failure at 2 kN). Reference problems
stated as ``G(u) <= 0`` are converted by ``g = -G`` with threshold 0, or to an
equivalent response (see :mod:`kiteguard.analysis.generation.limit_states`).

Every evaluation ends with a status:

- ``ok``: ``g`` is the value;
- ``crash``: a physical failure of its own kind (the aircraft hit the ground).
  It is a failure at every threshold: the engine's response is ``+inf``. At the
  end it is counted as an exceedance if its ``g`` (the peak before the crash)
  already reached the threshold, else as a crash, so
  ``p_f = P(exceed) + P(crash)``;
- ``error`` / ``timeout``: no information (a numerical failure, a hung run). It
  is never counted as safe or failed: at level 0 (and in direct Monte Carlo) it
  is left out of the counts (``p_0 = n_fail / n_valid``), in a chain it is a
  rejected proposal. Every level reports how many there were.

Algorithm (paper Sec. "Upset Condition Generation", Algorithm 1):

- level 0: ``n_s`` direct Monte Carlo samples;
- intermediate threshold: mean of the ``n_s p_s``-th and ``(n_s p_s + 1)``-th
  largest response (paper Eq. int_th); the ``n_c = n_s p_s`` samples above it
  seed ``n_c`` chains of ``1/p_s - 1`` new states each (the seed is the chain's
  first state), the candidate accepted only if its response reaches the
  threshold. Two proposals:

  - ``mma``, modified Metropolis (paper Algorithm 1): per component
    ``x~_k ~ N(u_k, sigma^2)``, kept with ratio ``phi(x~_k)/phi(u_k)``;
  - ``acs``, adaptive conditional sampling (Papaioannou et al. 2015):
    ``x~ = rho u + sqrt(1 - rho^2) z`` with ``sigma = min(lambda, 1)``,
    ``rho = sqrt(1 - sigma^2)``; it leaves N(0, I) invariant by itself. The
    default: it also holds on a strongly curved failure domain in high
    dimension, where modified Metropolis scatters from run to run;

- the spread adapts (Papaioannou et al. 2015): ``sigma = lambda`` for every
  component, chains run in groups of ``adapt_every`` (one step of a group is
  one batch), after each group ``log lambda += (a_hat - 0.44) / sqrt(i)``;
  lambda starts at 0.6 and is carried to the next level. The spread is one
  scalar, the same for every component and every chain of a group. Scaling
  component ``k`` by the spread of the seeds' component ``k`` (as the
  original aCS does) ties each chain's proposal to its own seed through
  ``d`` numbers estimated from ``n_c`` seeds; the chains then no longer keep
  the conditional distribution, and the estimate drifts low by a share that
  grows like ``d / n_c``;
- stop once the threshold reaches the failure threshold (equivalently, for a
  continuous ``g``, more than ``n_s p_s`` samples fail: the paper's rule);
  ``p_f = prod_j p_j * n_f / n_s``;
- c.o.v.: ``delta_j^2 = (1 - p_j) / (N p_j) (1 + gamma_j)`` with the chain
  correlation factor ``gamma_j`` (Au & Beck 2001, Eq. 27-29; 0 at level 0);
  ``cov`` is ``sqrt(sum delta_j^2)`` (levels uncorrelated, the usual estimate
  and a lower bound), ``cov_upper`` is ``sum delta_j`` (fully correlated levels).

A level with no more than ``n_c`` valid samples raises :class:`TooManyErrors`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from ..runs.outcomes import Batch, LimitState, OnResult

PROPOSALS = ("mma", "acs")
DEFAULT_PROPOSAL = "acs"
N_PER_LEVEL = 1000  # samples per level
P_S = 0.1  # conditional probability of a level (the paper's p_0)
MAX_LEVELS = 20
ADAPT_EVERY = 10  # chains per adaptation group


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
    p: float  # estimated conditional probability P(response >= threshold | previous level)
    gamma: float  # chain-correlation factor (0 at level 0)
    cov: float  # delta_j
    n_samples: int  # valid samples at this level
    n_evaluations: int  # evaluations made to populate this level
    n_errors: int  # of which gave no information (error or time-out)
    n_crashes: int  # of which crashed
    n_exceed: int  # samples with response >= threshold
    spread: float | None = None  # mean lambda of this level's chains (None at level 0)
    acceptance: float | None = None  # mean candidate acceptance of this level's chains

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly view."""
        return dict(self.__dict__)


@dataclass
class Estimate:
    """A probability with its c.o.v. (levels uncorrelated) and fully-correlated bound."""

    p: float
    cov: float
    cov_upper: float
    n: int  # samples of the final level in the event

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class SubsetResult:
    """Estimate and diagnostics of one subset-simulation run.

    ``p_f`` is P(failure) = P(exceed) + P(crash); ``exceed`` is g >= threshold
    (for the AWE study the tether rupture), ``crash`` a crash before that.
    ``ccdf`` holds P(response >= x) with its c.o.v. at points up to the last
    level (see :func:`ccdf_points`).
    """

    p_f: float
    cov: float  # sqrt(sum delta_j^2): levels uncorrelated (lower bound)
    cov_upper: float  # sum delta_j: fully correlated levels (upper bound)
    exceed: Estimate
    crash: Estimate
    levels: list[Level]
    threshold: float
    converged: bool  # False when max_levels stopped the run before reaching the threshold
    n_evaluations: int
    n_errors: int
    n_crashes: int
    n_failure_evaluations: int  # evaluations with response >= threshold over the whole run
    ccdf: list[dict[str, float]]
    failure_u: np.ndarray = field(repr=False)  # final-level states with response >= threshold
    failure_g: np.ndarray = field(repr=False)

    @property
    def thresholds(self) -> list[float]:
        """Intermediate thresholds, the last one being the failure threshold."""
        return [lv.threshold for lv in self.levels]

    def summary(self) -> dict[str, Any]:
        """JSON-friendly summary (no sample arrays)."""
        return {"method": "subset", "p_f": self.p_f, "cov": self.cov,
                "cov_upper": self.cov_upper, "p_exceed": self.exceed.as_dict(),
                "p_crash": self.crash.as_dict(), "threshold": self.threshold,
                "converged": self.converged, "n_levels": len(self.levels),
                "thresholds": self.thresholds, "n_evaluations": self.n_evaluations,
                "n_errors": self.n_errors, "n_crashes": self.n_crashes,
                "n_failure_samples": len(self.failure_g),
                "n_failure_evaluations": self.n_failure_evaluations,
                "levels": [lv.as_dict() for lv in self.levels]}


@dataclass
class MonteCarloResult:
    """Direct Monte Carlo estimate; evaluations without information are left out."""

    p_f: float
    cov: float
    exceed: Estimate
    crash: Estimate
    threshold: float
    n_evaluations: int
    n_errors: int
    n_crashes: int
    n_failures: int
    ccdf: list[dict[str, float]]

    def summary(self) -> dict[str, Any]:
        """JSON-friendly summary."""
        return {"method": "monte_carlo", "p_f": self.p_f, "cov": self.cov,
                "p_exceed": self.exceed.as_dict(), "p_crash": self.crash.as_dict(),
                "threshold": self.threshold, "n_evaluations": self.n_evaluations,
                "n_errors": self.n_errors, "n_crashes": self.n_crashes,
                "n_failures": self.n_failures}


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
                        sigma: float) -> np.ndarray:
    """Candidates by component-wise Metropolis steps targeting N(0, 1) (paper Alg. 1, l. 2-6)."""
    xi = current + sigma * rng.standard_normal(current.shape)
    log_ratio = 0.5 * (current * current - xi * xi)
    keep = np.log(rng.random(current.shape)) < log_ratio
    return np.where(keep, xi, current)


def conditional_sampling(rng: np.random.Generator, current: np.ndarray,
                         sigma: float) -> np.ndarray:
    """Candidates ``rho u + sigma z``, ``rho = sqrt(1 - sigma^2)``: N(0, I) is invariant."""
    sigma = min(sigma, 1.0)
    return math.sqrt(1.0 - sigma * sigma) * current + sigma * rng.standard_normal(current.shape)


_PROPOSE = {"mma": modified_metropolis, "acs": conditional_sampling}


def _estimate(levels: list[Level], p_last: float, n_last: int, gamma_last: float,
              count: int) -> Estimate:
    """The estimate ``prod_{j<m} p_j * p_last`` with the c.o.v. of the levels before the last."""
    before = [lv.cov for lv in levels[:-1]]
    d_last = level_cov(p_last, n_last, gamma_last)
    p = float(np.prod([lv.p for lv in levels[:-1]])) * p_last
    return Estimate(p, float(math.sqrt(sum(d * d for d in before) + d_last * d_last)),
                    float(sum(before) + d_last), count)


def ccdf_points(levels: list[Level], level_samples: list[np.ndarray],
                per_level: int = 40) -> list[dict[str, float]]:
    """P(response >= x) at up to ``per_level`` points of every level, with its c.o.v.

    ``level_samples[j]`` holds level j's valid responses in chain layout (n_chains,
    length; level 0 one column). Level j answers for x from its own threshold
    (level 0: its smallest sample) up to the next level's threshold (the last
    level: its largest finite sample): ``P_j * #(y >= x) / N_j`` with ``P_j`` the
    product of the earlier levels' p, and ``delta^2 = sum_{i<j} delta_i^2 +
    (1 - f) / (N_j f) (1 + gamma_j(x))``.
    """
    points: list[dict[str, float]] = []
    base, var = 1.0, 0.0
    for j, (level, chains) in enumerate(zip(levels, level_samples, strict=True)):
        y = chains.reshape(-1)
        finite = np.sort(y[np.isfinite(y)])
        if not finite.size:
            break
        low = finite[0] if j == 0 else levels[j - 1].threshold
        last = j == len(levels) - 1
        high = finite[-1] if last else level.threshold
        inside = finite[(finite >= low) & ((finite <= high) if last else (finite < high))]
        marks = [low] + ([level.threshold] if last and math.isfinite(level.threshold) else [])
        grid = np.unique(np.concatenate([np.quantile(inside, np.linspace(0.0, 1.0, per_level),
                                                     method="inverted_cdf"), marks])
                         if inside.size else marks)
        for x in grid:
            ind = chains >= x
            f = float(ind.mean())
            gamma = chain_gamma(ind) if chains.shape[1] > 1 else 0.0
            d = level_cov(f, y.size, gamma)
            points.append({"g": float(x), "p": base * f, "cov": math.sqrt(var + d * d),
                           "level": j})
        base *= level.p
        var += level.cov ** 2
    return points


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
        tick = None if self.bar is None else (lambda i, outcome: self.bar.update(1))
        if self.recorder is None:
            batch = self.limit_state(u, tick)
        else:
            batch = self.recorder.evaluate(self.limit_state, u, ids, tick)
        self.n_failures += int(np.sum(batch.response[batch.ok] >= threshold))
        return batch


def subset_simulation(limit_state: LimitState, dimension: int, threshold: float,
                      n_per_level: int = N_PER_LEVEL, p_s: float = P_S, seed: int = 0,
                      max_levels: int = MAX_LEVELS, adapt_every: int = ADAPT_EVERY,
                      spread0: float = 0.6,
                      target_acceptance: float = 0.44, proposal: str = DEFAULT_PROPOSAL,
                      recorder: Recorder | None = None, progress: bool = False) -> SubsetResult:
    """Estimate ``P(g(U) >= threshold or crash)``, ``U ~ N(0, I_d)``, by subset simulation.

    All random numbers come from ``numpy.random.default_rng(seed)`` in a fixed
    order, so a run is reproduced exactly from its seed and its evaluations
    (which is what :mod:`kiteguard.analysis.generation.subset_study` relies on to resume).
    """
    n_chains = round(n_per_level * p_s)
    if n_chains < 1 or n_per_level % n_chains or not 0.0 < p_s < 1.0:
        raise ValueError(f"n_per_level * p_s must be a positive divisor of n_per_level "
                         f"(got n_per_level={n_per_level}, p_s={p_s})")
    if proposal not in _PROPOSE:
        raise ValueError(f"proposal must be one of {', '.join(PROPOSALS)}, got {proposal!r}")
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
    u, y, g = u[ok], batch.response[ok], batch.g[ok]
    chains_y = y[:, None]  # the current level's responses in chain layout
    n_eval, n_err, n_crash = n_per_level, int(np.sum(~ok)), int(np.sum(batch.crashed))
    spread, acceptance = None, None
    lam = spread0
    levels: list[Level] = []
    samples: list[np.ndarray] = []
    while True:
        j = len(levels)
        n_valid = len(y)
        if n_valid <= n_chains:
            raise TooManyErrors(f"level {j}: only {n_valid} valid samples for {n_chains} chains")
        order = np.argsort(-y, kind="stable")
        t_int = 0.5 * (y[order[n_chains - 1]] + y[order[n_chains]])
        final = t_int >= threshold or j == max_levels - 1
        level_t = threshold if final else float(t_int)
        n_exceed = int(np.sum(y >= level_t))
        p = n_exceed / n_valid if final else n_chains / n_valid
        gamma = float(chain_gamma(chains_y >= level_t)) if j else 0.0
        level = Level(j, level_t, p, gamma, level_cov(p, n_valid, gamma), n_valid, n_eval,
                      n_err, n_crash, n_exceed, spread, acceptance)
        levels.append(level)
        samples.append(chains_y)
        if recorder is not None:
            recorder.level_done(level)
        if final:
            break
        top = order[:n_chains][rng.permutation(n_chains)]
        grown = _grow_chains(run, rng, u[top], y[top], g[top], ids[top], level_t, j + 1,
                             length, lam, adapt_every, target_acceptance, proposal, threshold)
        u, y, g, ids, chains_y, lam = grown[:6]
        spread, acceptance, n_eval, n_err, n_crash = grown[6]

    fail = y >= threshold
    exceed = fail & (g >= threshold)
    crash = fail & ~exceed
    chains_fail = chains_y >= threshold

    def kind(mask: np.ndarray) -> Estimate:
        layout = mask.reshape(chains_fail.shape)
        gam = chain_gamma(layout) if len(levels) > 1 else 0.0
        return _estimate(levels, float(mask.sum()) / len(y), len(y), gam, int(mask.sum()))

    deltas = np.array([lv.cov for lv in levels])
    return SubsetResult(
        p_f=float(np.prod([lv.p for lv in levels])), cov=float(np.sqrt(np.sum(deltas**2))),
        cov_upper=float(np.sum(deltas)), exceed=kind(exceed), crash=kind(crash),
        levels=levels, threshold=threshold, converged=bool(t_int >= threshold),
        n_evaluations=run.next_id, n_errors=sum(lv.n_errors for lv in levels),
        n_crashes=sum(lv.n_crashes for lv in levels), n_failure_evaluations=run.n_failures,
        ccdf=ccdf_points(levels, samples), failure_u=u[fail], failure_g=g[fail])


def _grow_chains(run: _Runner, rng: np.random.Generator, seeds_u: np.ndarray,
                 seeds_y: np.ndarray, seeds_g: np.ndarray, seeds_id: np.ndarray,
                 level_t: float, level: int, length: int, lam: float, adapt_every: int,
                 target: float, proposal: str, threshold: float) -> tuple[Any, ...]:
    """Populate the next level: ``len(seeds)`` chains of ``length`` states in the domain y >= t.

    Returns the states (u, response, g, id) in chain order, the responses in chain
    layout, the carried lambda and (mean lambda, acceptance, evaluations, errors,
    crashes) of the level.
    """
    n_chains, dim = seeds_u.shape
    propose = _PROPOSE[proposal]
    chain_u = np.empty((n_chains, length, dim))
    chain_y = np.empty((n_chains, length))
    chain_g = np.empty((n_chains, length))
    chain_id = np.empty((n_chains, length), dtype=np.int64)
    chain_u[:, 0], chain_y[:, 0], chain_g[:, 0] = seeds_u, seeds_y, seeds_g
    chain_id[:, 0] = seeds_id
    lam_used, n_acc_total, n_eval, n_err, n_crash = [], 0, 0, 0, 0
    run.open_bar(n_chains * (length - 1), f"level {level}")
    for i, start in enumerate(range(0, n_chains, adapt_every), start=1):
        group = np.arange(start, min(start + adapt_every, n_chains))
        lam_used.append(lam)
        cur_u, cur_y = seeds_u[group].copy(), seeds_y[group].copy()
        cur_g, cur_id = seeds_g[group].copy(), seeds_id[group].copy()
        n_acc = 0
        for k in range(1, length):
            cand = propose(rng, cur_u, lam)
            moved = np.any(cand != cur_u, axis=1)
            accept = np.zeros(len(group), dtype=bool)
            if moved.any():
                rows = np.flatnonzero(moved)
                batch = run.evaluate(cand[rows], level, k, group[rows], cur_id[rows],
                                     seeds_id[group[rows]], threshold)
                n_eval += len(rows)
                n_err += int(np.sum(~batch.ok))
                n_crash += int(np.sum(batch.crashed))
                response = batch.response
                good = batch.ok & (response >= level_t)
                accept[rows[good]] = True
                cur_y[rows[good]] = response[good]
                cur_g[rows[good]] = batch.g[good]
                cur_id[rows[good]] = run.next_id - len(rows) + np.flatnonzero(good)
            cur_u[accept] = cand[accept]
            n_acc += int(accept.sum())
            chain_u[group, k], chain_y[group, k] = cur_u, cur_y
            chain_g[group, k], chain_id[group, k] = cur_g, cur_id
        a_hat = n_acc / (len(group) * (length - 1))
        n_acc_total += n_acc
        lam = math.exp(math.log(lam) + (a_hat - target) / math.sqrt(i))
    run.close_bar()
    stats = (float(np.mean(lam_used)), n_acc_total / (n_chains * (length - 1)), n_eval, n_err,
             n_crash)
    return (chain_u.reshape(-1, dim), chain_y.reshape(-1), chain_g.reshape(-1),
            chain_id.reshape(-1), chain_y, lam, stats)


def monte_carlo(limit_state: LimitState, dimension: int, threshold: float, n: int,
                seed: int = 0, batch_size: int = 10_000, recorder: Recorder | None = None,
                progress: bool = False) -> MonteCarloResult:
    """Direct Monte Carlo estimate of ``P(g(U) >= threshold or crash)`` with ``n`` samples."""
    rng = np.random.default_rng(seed)
    run = _Runner(limit_state, recorder, progress)
    run.open_bar(n, "monte carlo")
    y_parts, g_parts = [], []
    for start in range(0, n, batch_size):
        m = min(batch_size, n - start)
        u = rng.standard_normal((m, dimension))
        idx = np.arange(start, start + m)
        batch = run.evaluate(u, 0, 0, idx, np.full(m, -1), np.full(m, -1), threshold)
        y_parts.append(batch.response[batch.ok])
        g_parts.append(batch.g[batch.ok])
    run.close_bar()
    return monte_carlo_result(np.concatenate(y_parts), np.concatenate(g_parts), threshold, n)


def monte_carlo_result(response: np.ndarray, g: np.ndarray, threshold: float,
                       n_evaluations: int) -> MonteCarloResult:
    """Direct Monte Carlo figures of the valid responses (+inf: crash) and their values."""
    n_ok = len(response)
    fail = response >= threshold
    exceed = fail & (g >= threshold)
    crash = fail & ~exceed

    def est(mask: np.ndarray) -> Estimate:
        p = float(mask.sum()) / n_ok if n_ok else math.nan
        c = level_cov(p, n_ok, 0.0) if n_ok else math.nan
        return Estimate(p, c, c, int(mask.sum()))

    either = est(fail)
    level = Level(0, threshold, either.p, 0.0, either.cov, n_ok, n_evaluations,
                  n_evaluations - n_ok, int(np.sum(np.isinf(response))), int(fail.sum()))
    return MonteCarloResult(either.p, either.cov, est(exceed), est(crash), threshold,
                            n_evaluations, n_evaluations - n_ok, int(np.sum(np.isinf(response))),
                            int(fail.sum()),
                            ccdf_points([level], [response[:, None]]) if n_ok else [])
