"""Benchmark limit states with exact or published failure probabilities.

All are functions of iid standard-normal ``u`` of shape (n, d), vectorised,
in the convention of :mod:`kiteguard.analysis.generation.subset`: failure when the
response ``g(u) >= threshold``. Problems published as ``G(u) <= 0`` use
``g = -G`` and threshold 0. ``scipy.stats`` and ``scipy.integrate`` are imported
where a p_f needs them: at module level they would double every worker's start-up.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import gammaincc, log_ndtr, ndtr

from ..runs.outcomes import Outcome, Sample, outcome_of

SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True)
class Problem:
    """A reference problem: response, failure threshold and exact/published p_f."""

    name: str
    dimension: int
    g: Callable[[np.ndarray], np.ndarray]
    threshold: float
    p_f: float
    source: str  # where p_f comes from


def linear(dimension: int = 1000, beta: float = 5.069) -> Problem:
    """G = beta - sum(u)/sqrt(d): response sum(u)/sqrt(d) ~ N(0, 1), p_f = Phi(-beta) exactly."""
    scale = 1.0 / math.sqrt(dimension)
    return Problem("linear", dimension, lambda u: u.sum(axis=1) * scale, beta,
                   float(ndtr(-beta)), "exact: Phi(-beta)")


def sum_of_exponentials(dimension: int = 100, level: float = 140.0) -> Problem:
    """sum of d Exp(1) > level, x_k = -log(1 - Phi(u_k)); p_f = Q(d, level) (Gamma(d, 1) tail)."""
    return Problem("sum_of_exponentials", dimension, lambda u: -log_ndtr(-u).sum(axis=1), level,
                   float(gammaincc(dimension, level)), "exact: Gamma(d, 1) survival")


def _four_branch(u: np.ndarray, k: float = 7.0) -> np.ndarray:
    u1, u2 = u[:, 0], u[:, 1]
    a = 3.0 + 0.1 * (u1 - u2) ** 2
    b = (u1 + u2) / SQRT2
    big = np.minimum(np.minimum(a - b, a + b), np.minimum(u1 - u2, u2 - u1) + k / SQRT2)
    return -big


def four_branch() -> Problem:
    """Waarts' four-branch series system (k = 7), 2-D; published p_f = 2.2228e-3."""
    return Problem("four_branch", 2, _four_branch, 0.0, 2.2228e-3,
                   "published (Waarts 2000; Au & Beck 2001)")


def parabolic() -> Problem:
    """G = 5 - u2 - 0.5 (u1 - 0.1)^2, 2-D; p_f = 3.0163e-3 by 1-D quadrature (published 3.01e-3)."""
    from scipy.integrate import quad
    from scipy.stats import norm

    p_f, _ = quad(lambda x: norm.pdf(x) * norm.sf(5.0 - 0.5 * (x - 0.1) ** 2), -12.0, 12.0,
                  points=[-3.1, 3.3], limit=500)
    return Problem("parabolic", 2, lambda u: u[:, 1] + 0.5 * (u[:, 0] - 0.1) ** 2 - 5.0, 0.0,
                   float(p_f), "exact by quadrature of Phi(-G | u1); published 3.01e-3")


def _convex_linear(u: np.ndarray) -> np.ndarray:
    s = (u[:, 0] + u[:, 1]) / SQRT2
    big = np.minimum(3.2 + s, 0.1 * (u[:, 0] - u[:, 1]) ** 2 - s + 2.5)
    return -big


def convex_linear() -> Problem:
    """Series system min(3.2 + (u1+u2)/sqrt2, 0.1(u1-u2)^2 - (u1+u2)/sqrt2 + 2.5); p_f = 4.90e-3."""
    return Problem("convex_linear", 2, _convex_linear, 0.0, 4.90e-3, "published")


def sphere(dimension: int = 200, beta: float = 4.7534) -> Problem:
    """Outside of a sphere: g = |u|^2 >= chi2_d quantile, so p_f = Phi(-beta) exactly.

    Every direction fails once the radius is large enough; the response has a
    chi-square tail, and a chain must move the radius, a sum over all d inputs.
    """
    from scipy.stats import chi2

    level = float(chi2.isf(ndtr(-beta), dimension))
    return Problem("sphere", dimension, lambda u: np.einsum("ij,ij->i", u, u), level,
                   float(chi2.sf(level, dimension)), "exact: chi-square(d) survival")


def two_modes(dimension: int = 100, beta: float = 5.0) -> Problem:
    """|sum(u)|/sqrt(d) >= beta: two opposite half-spaces no chain can cross; p_f = 2 Phi(-beta)."""
    scale = 1.0 / math.sqrt(dimension)
    return Problem("two_modes", dimension, lambda u: np.abs(u.sum(axis=1)) * scale, beta,
                   float(2.0 * ndtr(-beta)), "exact: 2 Phi(-beta)")


def paraboloid(dimension: int = 100, beta: float = 3.0, curvature: float = 0.05) -> Problem:
    """u_d - (curvature/2) sum_{k<d} u_k^2 >= beta: a curved failure domain in high dimension.

    The curvature term shifts the design point by ``curvature (d - 1) / 2``, so the
    domain is far from a half-space; p_f = E[Phi(-beta - curvature X / 2)],
    X ~ chi2_{d-1}, by 1-D quadrature.
    """
    from scipy.integrate import quad
    from scipy.stats import chi2, norm

    m = dimension - 1
    p_f, _ = quad(lambda x: chi2.pdf(x, m) * norm.sf(beta + 0.5 * curvature * x), 0.0,
                  math.inf, limit=500, epsabs=0.0, epsrel=1e-10)

    def g(u: np.ndarray) -> np.ndarray:
        rest = u[:, :-1]
        return u[:, -1] - 0.5 * curvature * np.einsum("ij,ij->i", rest, rest)

    return Problem("paraboloid", dimension, g, beta, float(p_f),
                   "exact by quadrature over the chi-square(d-1) of the curved part")


def hyperbolic(level: float = 9.0) -> Problem:
    """u1 u2 >= level, 2-D: two curved modes (first and third quadrant).

    p_f = 2 int_0^inf phi(x) Phi(-level/x) dx by quadrature.
    """
    from scipy.integrate import quad
    from scipy.stats import norm

    p_f, _ = quad(lambda x: norm.pdf(x) * norm.sf(level / x), 0.0, math.inf, limit=500,
                  epsabs=0.0, epsrel=1e-10)
    return Problem("hyperbolic", 2, lambda u: u[:, 0] * u[:, 1], level, float(2.0 * p_f),
                   "exact by quadrature of Phi(-level/u1)")


PROBLEMS: dict[str, Callable[..., Problem]] = {
    "linear": linear, "sum_of_exponentials": sum_of_exponentials, "four_branch": four_branch,
    "parabolic": parabolic, "convex_linear": convex_linear, "sphere": sphere,
    "two_modes": two_modes, "paraboloid": paraboloid, "hyperbolic": hyperbolic,
}


def make_problem(name: str, **params: Any) -> Problem:
    """Build a problem by name (``linear`` takes ``dimension``, ``beta``; see PROBLEMS)."""
    if name not in PROBLEMS:
        raise ValueError(f"unknown problem {name!r}; one of {sorted(PROBLEMS)}")
    return PROBLEMS[name](**params)


@dataclass(frozen=True)
class AnalyticModel:
    """One of these problems, as a per-sample model for the executors.

    ``delay_s`` makes every evaluation take that much longer (a stand-in for an
    expensive simulation in tests and benchmarks of the runner).
    """

    problem: str
    params: tuple[tuple[str, Any], ...] = ()
    delay_s: float = 0.0

    def build(self) -> Callable[[Sample], Outcome]:
        """The problem's vectorised g applied to one sample."""
        fn = make_problem(self.problem, **dict(self.params)).g

        def evaluate(sample: Sample) -> Outcome:
            if self.delay_s:
                time.sleep(self.delay_s)
            return outcome_of(fn(np.asarray(sample.u, dtype=float)[None, :])[0])

        return evaluate
