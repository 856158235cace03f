"""The economic loss rate of a predictor (paper Sec. "Upset Condition Prediction", Eq. loss).

False alarms (FP) and missed upsets (FN) are modelled as Poisson processes per
pumping cycle. With the paper's symbols and equations:

- (lambda_FN) ``lambda_FN = Pr(not prevented | rupture) p_f``: the rate of
  ruptures the predictor does not prevent, per cycle;
- (n_pc) ``n_pc = 1 / lambda_FN``: cycles until the first expected miss;
- (n_FP) ``n_FP = lambda_FP n_pc``: false alarms until then, lambda_FP = Pr(FP)
  per cycle;
- (n_mpc) ``n_mpc = Delta T_nop / t_pc``: cycles missed while the system is
  down after a miss;
- (loss) ``L / E_pc = (n_FP P_em / P_pc + n_mpc + E_misc / E_pc) / (n_pc + n_mpc)``
  with ``E_pc = P_pc t_pc``, the energy lost per cycle relative to the energy of
  one cycle.

lambda_FN = 0 (a predictor that prevents every rupture) makes n_pc infinite.
Multiplying (loss) through by lambda_FN gives the form computed here, finite
for every lambda_FN >= 0 and equal to (loss) where that is defined:

    L / E_pc = (lambda_FP P_em / P_pc + lambda_FN (n_mpc + E_misc / E_pc))
               / (1 + lambda_FN n_mpc)

At lambda_FN = 0 it is the false-alarm term lambda_FP P_em / P_pc alone, flat in
the downtime. "No predictor" is Pr(FP) = 0 and Pr(not prevented | rupture) = 1.

Pr(FP) is the paper's Pr(y_hat = -1, y = 1) per cycle; its Table up_det_p
counts false alarms among cycles without rupture, i.e. Pr(FP | no rupture),
which differs from the joint probability by the factor 1 - p_f (2e-7): the
same number here. Units are SI (W, s, J); the paper states P in kW and t_pc in
minutes (Table param_ranges, the defaults of :class:`LossParameters`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

DAY = 86400.0  # s
MAX_DOWNTIME_DAYS = 90.0  # d, end of the downtime axis (the paper's Fig. loss_over_downtime)


@dataclass(frozen=True)
class LossParameters:
    """The inputs of Eq. (loss) that do not depend on the predictor (paper Table param_ranges).

    ``p_f``: rupture probability per pumping cycle; ``P_em``: mean power lost over a
    cycle in which the avoidance manoeuvre flies (so a false alarm costs
    ``P_em t_pc``), W; ``P_pc``: mean power of a pumping cycle, W; ``t_pc``:
    mean duration of a pumping cycle, s; ``E_misc``: further cost of a miss (repair,
    parts), J. The defaults are the paper's (0.4 kW, 3.9 kW, 2.5 min, 2e-7; E_misc 0 as
    in its analysis).
    """

    p_f: float = 2e-7
    P_em: float = 400.0
    P_pc: float = 3900.0
    t_pc: float = 150.0
    E_misc: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.p_f <= 1.0:
            raise ValueError(f"p_f must be a probability, got {self.p_f}")
        if not (self.P_pc > 0 and self.t_pc > 0):
            raise ValueError(f"P_pc and t_pc must be positive, got {self.P_pc}, {self.t_pc}")
        if self.P_em < 0 or self.E_misc < 0:
            raise ValueError(f"P_em and E_misc must be >= 0, got {self.P_em}, {self.E_misc}")

    @property
    def E_pc(self) -> float:
        """Mean energy of one pumping cycle P_pc t_pc, J."""
        return self.P_pc * self.t_pc


def _probability(name: str, value: ArrayLike) -> np.ndarray:
    p = np.asarray(value, dtype=float)
    if np.any((p < 0) | (p > 1)) or np.any(np.isnan(p)):
        raise ValueError(f"{name} must be a probability in [0, 1], got {value}")
    return p


def lambda_fn(pr_fn: ArrayLike, p_f: float) -> np.ndarray:
    """Eq. (lambda_FN): rate of not-prevented ruptures per cycle, Pr(FN | rupture) p_f."""
    return _probability("Pr(not prevented | rupture)", pr_fn) * p_f


def n_pc(lam_fn: ArrayLike) -> np.ndarray:
    """Eq. (n_pc): cycles until the first expected miss, 1 / lambda_FN (inf at 0)."""
    lam = np.asarray(lam_fn, dtype=float)
    with np.errstate(divide="ignore"):
        return np.where(lam > 0, 1.0 / lam, np.inf)


def n_fp(pr_fp: ArrayLike, cycles: ArrayLike) -> np.ndarray:
    """Eq. (n_FP): false alarms in ``cycles`` cycles, lambda_FP n_pc (0 when Pr(FP) is 0)."""
    lam = _probability("Pr(FP)", pr_fp)
    with np.errstate(invalid="ignore"):
        return np.where(lam > 0, lam * np.asarray(cycles, dtype=float), 0.0)


def n_mpc(downtime: ArrayLike, t_pc: float) -> np.ndarray:
    """Eq. (n_mpc): pumping cycles missed in the downtime Delta T_nop (s) after a miss."""
    dt = np.asarray(downtime, dtype=float)
    if np.any(dt < 0):
        raise ValueError(f"the downtime must be >= 0, got {downtime}")
    return dt / t_pc


def relative_loss(pr_fp: ArrayLike, pr_fn: ArrayLike, downtime: ArrayLike,
                  params: LossParameters = LossParameters()) -> np.ndarray:
    """Eq. (loss): L / E_pc for Pr(FP), Pr(not prevented | rupture) and Delta T_nop (s).

    Broadcasts over its array arguments. Computed in the form multiplied through
    by lambda_FN (module docstring), so a predictor that misses no rupture gives
    its false-alarm term lambda_FP P_em / P_pc at every downtime.
    """
    lam = lambda_fn(pr_fn, params.p_f)
    fp_term = _probability("Pr(FP)", pr_fp) * (params.P_em / params.P_pc)
    missed = n_mpc(downtime, params.t_pc)
    return (fp_term + lam * (missed + params.E_misc / params.E_pc)) / (1.0 + lam * missed)


def loss(pr_fp: ArrayLike, pr_fn: ArrayLike, downtime: ArrayLike,
         params: LossParameters = LossParameters()) -> np.ndarray:
    """Eq. (eco_loss) with the paper's weights: L, the energy lost per pumping cycle, J."""
    return relative_loss(pr_fp, pr_fn, downtime, params) * params.E_pc


def break_even_downtime(a: tuple[float, float], b: tuple[float, float],
                        params: LossParameters = LossParameters()) -> float:
    """Delta T_nop (s) at which predictors a and b, each (Pr(FP), Pr(FN | rupture)), lose alike.

    Equating the two losses leaves an equation linear in n_mpc (the n_mpc^2 and
    n_mpc E_misc terms cancel). Returns inf when they never cross at a positive
    downtime (one is better at every downtime, or they are equal everywhere).
    """
    (fp_a, fn_a), (fp_b, fn_b) = a, b
    ratio, e_misc = params.P_em / params.P_pc, params.E_misc / params.E_pc
    f_a, f_b = fp_a * ratio, fp_b * ratio
    l_a, l_b = float(lambda_fn(fn_a, params.p_f)), float(lambda_fn(fn_b, params.p_f))
    num = f_b - f_a + (l_b - l_a) * e_misc
    den = l_a * (1.0 - f_b) - l_b * (1.0 - f_a)
    if den == 0.0 or num / den <= 0.0:
        return float("inf")
    return num / den * params.t_pc
