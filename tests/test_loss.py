"""The loss rate of Eq. (loss) and the paper's ranking (Table up_det_p, Fig. loss_over_downtime)."""

from __future__ import annotations

import numpy as np
import pytest

from kiteguard.analysis.avoidance import loss as ls
from kiteguard.analysis.avoidance import paper_reference as paper

PARAMS = paper.LOSS_PARAMETERS
DAYS = np.linspace(0.0, 60.0, 241)  # the window the paper's text describes lies inside this
ROWS = {r["predictor"]: (r["pr_fp"], r["pr_fn"]) for r in paper.DETECTION}
PREDICTORS = [name for name in ROWS if name != paper.NO_PREDICTOR]
PLOTTED = [name for name in PREDICTORS if name != "F_t,set+16%"]
"""The predictors of the paper's Fig. loss_over_downtime (it leaves out +16 %)."""


def curve(name: str, days: np.ndarray = DAYS, params: ls.LossParameters = PARAMS) -> np.ndarray:
    return ls.relative_loss(*ROWS[name], days * ls.DAY, params)


def test_defaults_are_the_paper_s_table_param_ranges() -> None:
    p = ls.LossParameters()
    assert (p.P_em, p.P_pc, p.t_pc, p.p_f, p.E_misc) == (0.4e3, 3.9e3, 2.5 * 60, 2e-7, 0.0)
    assert p.E_pc == pytest.approx(3.9e3 * 150.0)


def test_the_equations_one_by_one() -> None:
    lam = ls.lambda_fn(0.0144, 2e-7)
    assert lam == pytest.approx(2.88e-9)
    assert ls.n_pc(lam) == pytest.approx(1 / 2.88e-9)
    assert ls.n_pc(0.0) == np.inf
    assert ls.n_fp(1e-4, ls.n_pc(lam)) == pytest.approx(1e-4 / 2.88e-9)
    assert ls.n_fp(0.0, np.inf) == 0.0  # no false alarm ever, however long
    assert ls.n_mpc(ls.DAY, 150.0) == pytest.approx(576.0)
    with pytest.raises(ValueError, match="probability"):
        ls.lambda_fn(1.5, 2e-7)
    with pytest.raises(ValueError, match="downtime"):
        ls.n_mpc(-1.0, 150.0)


@pytest.mark.parametrize("seed", range(3))
def test_the_finite_form_is_eq_loss_where_that_is_defined(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pr_fp, pr_fn = rng.uniform(0, 0.01, 50), rng.uniform(1e-4, 1, 50)
    downtime = rng.uniform(0, 100 * ls.DAY, 50)
    params = ls.LossParameters(p_f=10 ** rng.uniform(-8, -2), E_misc=rng.uniform(0, 1e7))
    cycles = ls.n_pc(ls.lambda_fn(pr_fn, params.p_f))
    missed = ls.n_mpc(downtime, params.t_pc)
    literal = (ls.n_fp(pr_fp, cycles) * params.P_em / params.P_pc + missed
               + params.E_misc / params.E_pc) / (cycles + missed)
    np.testing.assert_allclose(ls.relative_loss(pr_fp, pr_fn, downtime, params), literal,
                               rtol=1e-12)
    np.testing.assert_allclose(ls.loss(pr_fp, pr_fn, downtime, params),
                               literal * params.P_pc * params.t_pc, rtol=1e-12)


def test_no_miss_leaves_the_false_alarm_term() -> None:
    """lambda_FN -> 0: n_pc is infinite and L / E_pc tends to lambda_FP P_em / P_pc."""
    days = np.array([0.0, 1.0, 1e3]) * ls.DAY
    floor = 0.0048 * 400.0 / 3900.0
    np.testing.assert_array_equal(ls.relative_loss(0.0048, 0.0, days), floor)
    for pr_fn in (1e-6, 1e-9, 1e-12):
        np.testing.assert_allclose(ls.relative_loss(0.0048, pr_fn, days[:2]), floor,
                                   rtol=1e-3 * pr_fn / 1e-6)
    e_misc = ls.LossParameters(E_misc=1e9)  # a miss's repair cost no longer matters either
    np.testing.assert_array_equal(ls.relative_loss(0.0048, 0.0, days, e_misc), floor)


def test_paper_thresholds_8_and_10_percent_are_flat() -> None:
    """Zero misses: the downtime has no impact on their loss (paper, Fig. loss_over_downtime)."""
    for name, pr_fp in (("F_t,set+8%", 0.0048), ("F_t,set+10%", 0.0013)):
        np.testing.assert_array_equal(curve(name), pr_fp * 0.4 / 3.9)
    assert curve("F_t,set+8%")[0] == pytest.approx(4.92e-4, rel=1e-3)
    assert curve("F_t,set+10%")[0] == pytest.approx(1.333e-4, rel=1e-3)


def test_paper_svm_is_the_lowest_predictor_in_the_window() -> None:
    others = np.array([curve(name) for name in PREDICTORS if name != "SVM"])
    assert np.all(curve("SVM")[1:] < others[:, 1:].min(axis=0))
    # with the table's rounded figures the SVM keeps first place until +12% %'s fewer misses
    # outweigh its rarer false alarms, past two months of downtime
    crossing = ls.break_even_downtime(ROWS["SVM"], ROWS["F_t,set+12%"]) / ls.DAY
    assert 65.0 < crossing < 70.0
    assert curve("SVM", np.array([crossing + 1])) > curve("F_t,set+12%", np.array([crossing + 1]))


def test_paper_no_predictor_rises_quickly_and_the_others_stay_nearly_flat() -> None:
    none = curve(paper.NO_PREDICTOR)
    assert none[0] == 0.0 and np.all(np.diff(none) > 0)
    worst = max(curve(name).max() for name in PREDICTORS)
    # above the costliest predictor (+8 %'s false alarms) after about four days of downtime ...
    assert ls.break_even_downtime(ROWS[paper.NO_PREDICTOR], ROWS["F_t,set+8%"]) / ls.DAY \
        == pytest.approx(4.28, abs=0.01)
    assert none[-1] > 10 * worst  # ... and an order of magnitude above it at 60 days
    # nearly constant: over the window every plotted predictor moves by < 2 % of "no
    # predictor"'s rise; +16 %, which the figure leaves out, misses 7.2 % and rises by 7 %
    for name in PLOTTED:
        assert np.ptp(curve(name)) < 0.02 * none[-1]
    assert np.ptp(curve("F_t,set+16%")) == pytest.approx(0.072 * none[-1], rel=0.01)


def test_break_even_downtime_is_where_the_losses_meet() -> None:
    a, b = (0.0004, 0.0026), (0.0, 0.0079)
    params = ls.LossParameters(E_misc=2e6, p_f=1e-5)
    t = ls.break_even_downtime(a, b, params)
    assert np.isfinite(t) and t > 0
    assert ls.relative_loss(*a, t, params) == pytest.approx(ls.relative_loss(*b, t, params),
                                                            rel=1e-9)
    assert ls.break_even_downtime((0.0, 0.0), (0.001, 0.1)) == np.inf  # better everywhere


def test_parameters_are_checked() -> None:
    with pytest.raises(ValueError, match="p_f"):
        ls.LossParameters(p_f=2.0)
    with pytest.raises(ValueError, match="positive"):
        ls.LossParameters(t_pc=0.0)
    with pytest.raises(ValueError, match=">= 0"):
        ls.LossParameters(P_em=-1.0)
