"""Subset simulation engine, reference problems, crash accounting, CCDF and resumable studies."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from scipy.special import ndtr

from kiteguard.analysis.cli import main
from kiteguard.analysis.generation.limit_states import PROBLEMS, linear, make_problem
from kiteguard.analysis.generation.subset import (
    PROPOSALS,
    chain_gamma,
    conditional_sampling,
    level_cov,
    modified_metropolis,
    monte_carlo,
    monte_carlo_result,
    subset_simulation,
)
from kiteguard.analysis.generation.subset_study import run_study
from kiteguard.analysis.runs.outcomes import (
    CRASH,
    ERROR,
    Batch,
    Evaluator,
    OnResult,
    Outcome,
    Sample,
    Vectorised,
)
from kiteguard.analysis.runs.runner import Journal, StudyError

SMALL = {"linear": {"dimension": 20, "beta": 2.5}, "sphere": {"dimension": 20, "beta": 2.5},
         "two_modes": {"dimension": 20, "beta": 2.8},
         "paraboloid": {"dimension": 10, "beta": 2.0, "curvature": 0.2},
         "hyperbolic": {"level": 5.0}}


@pytest.mark.parametrize("name", sorted(set(PROBLEMS) - {"sum_of_exponentials"}))
def test_reference_problems_match_monte_carlo(name: str) -> None:
    """Every reference p_f agrees with a direct Monte Carlo estimate (4 sigma), at a size MC
    can check (the exponentials are exact by construction and too rare for MC here)."""
    problem = make_problem(name, **SMALL.get(name, {}))
    u = np.random.default_rng(11).standard_normal((2_000_000, problem.dimension))
    p = np.mean(problem.g(u) >= problem.threshold)
    sd = math.sqrt(problem.p_f * (1 - problem.p_f) / len(u))
    assert abs(p - problem.p_f) < 4 * sd, (p, problem.p_f)


def test_new_classes_have_their_closed_forms() -> None:
    """sphere: Phi(-beta) for any d; two modes: 2 Phi(-beta); the quadratures at the paper's
    sizes are smooth integrals that two integrators agree on."""
    for d in (20, 200):
        assert make_problem("sphere", dimension=d, beta=4.0).p_f == pytest.approx(ndtr(-4.0),
                                                                                   rel=1e-9)
    assert make_problem("two_modes", beta=5.0).p_f == pytest.approx(2 * ndtr(-5.0), rel=1e-12)
    para = make_problem("paraboloid")
    x = stats.chi2(99).ppf(np.linspace(1e-9, 1 - 1e-12, 400_001))
    mid = np.mean(stats.norm.sf(3.0 + 0.025 * x))  # E over the chi-square by its quantiles
    assert para.p_f == pytest.approx(mid, rel=1e-3)


@pytest.mark.parametrize("proposal", PROPOSALS)
def test_linear_reproduces_pf_within_bounds(proposal: str) -> None:
    """Linear, d = 100, p_f = Phi(-3.5), n_s = 500: 8 runs average to p_f within 3 sigma."""
    problem = linear(100, 3.5)
    ls = Vectorised(problem.g)
    res = [subset_simulation(ls, 100, problem.threshold, 500, seed=s, proposal=proposal)
           for s in range(8)]
    ratios = np.array([r.p_f for r in res]) / problem.p_f
    cov_mean = np.mean([r.cov for r in res]) / math.sqrt(len(res))
    assert abs(ratios.mean() - 1.0) < 3 * cov_mean
    assert all(len(r.levels) in (4, 5) and r.converged for r in res)
    assert all(0.2 < r.cov < 0.7 and r.cov <= r.cov_upper for r in res)
    assert all(r.n_evaluations == 500 + (len(r.levels) - 1) * 450 for r in res)
    assert all(np.all(r.failure_g >= problem.threshold) for r in res)
    assert all(r.exceed.p == r.p_f and r.crash.p == 0.0 for r in res)


@pytest.mark.parametrize("proposal", PROPOSALS)
def test_sphere_is_unbiased_in_high_dimension(proposal: str) -> None:
    """Outside of a sphere, d = 200, p_f = 1e-6: the mean of 16 runs is within 3 sigma of p_f.

    A per-component proposal spread taken from the seeds (the engine before the fix)
    put this mean at 0.43 p_f; an unbiased engine has c.o.v. about 0.4 per run.
    """
    problem = make_problem("sphere", dimension=200)
    ls = Vectorised(problem.g)
    p = np.array([subset_simulation(ls, 200, problem.threshold, 1000, seed=s,
                                    proposal=proposal).p_f for s in range(16)]) / problem.p_f
    assert abs(p.mean() - 1.0) < 3 * 0.5 / 4, p.mean()


def test_cov_formula_known_gamma() -> None:
    """Independent samples: gamma ~ 0; constant chains: gamma = length - 1 exactly."""
    assert level_cov(0.1, 1000, 0.0) == pytest.approx(math.sqrt(0.9 / 100))
    rng = np.random.default_rng(0)
    iid = rng.random((2000, 10)) < 0.1
    assert abs(chain_gamma(iid)) < 0.1
    const = np.repeat(rng.random((100, 1)) < 0.3, 10, axis=1)
    assert chain_gamma(const) == pytest.approx(9.0)
    # a fully correlated chain of length L is worth one sample: delta as for N / L samples
    p = const.mean()
    assert level_cov(p, 1000, 9.0) == pytest.approx(math.sqrt((1 - p) / (100 * p)))
    assert level_cov(p, 10, -1.5) == 0.0  # a gamma estimate below -1 from tiny chains


def test_chain_layout_hand_example() -> None:
    """Two chains (rows) of three states: gamma = 1/2 by hand; the transposed layout is wrong."""
    ind = np.array([[1, 1, 0], [0, 0, 0]], dtype=bool)
    # p = 1/3, R0 = 2/9; R1 = 1/4 - 1/9 = 5/36 (rho 5/8); R2 = 0 - 1/9 (rho -1/2)
    # gamma = 2 [(2/3)(5/8) + (1/3)(-1/2)] = 1/2
    assert chain_gamma(ind) == pytest.approx(0.5)
    assert chain_gamma(ind.T) != pytest.approx(0.5)


class _Scripted(Evaluator):
    """Level 0: g = u_0; every later candidate fails with an error."""

    def __init__(self) -> None:
        self.calls = 0

    def map(self, samples: list[Sample], on_result: OnResult | None = None) -> list[Outcome]:
        self.calls += 1
        if self.calls == 1:
            return [Outcome(float(s.u[0])) for s in samples]
        return [Outcome(math.nan, ERROR, "boom") for _ in samples]


def test_engine_lays_chains_out_per_chain() -> None:
    """Every MCMC candidate fails -> chains stay at their seeds -> gamma = length - 1.

    Also the error policy in chains: errors are rejected proposals, counted per
    level, never in the estimate.
    """
    res = subset_simulation(_Scripted(), 3, 1.8, 100, seed=0)
    lv0, lv1 = res.levels
    assert lv0.threshold < 1.8 and lv1.threshold == 1.8
    assert lv1.gamma == pytest.approx(9.0)
    assert lv1.n_errors == lv1.n_evaluations == 90 and res.n_errors == 90
    assert lv1.n_exceed % 10 == 0 and res.p_f == pytest.approx(0.1 * lv1.n_exceed / 100)


def test_modified_metropolis_targets_standard_normal() -> None:
    """From a point mass at 3 the chains converge to N(0, 1); from N(0, 1) they stay there."""
    rng = np.random.default_rng(1)
    x = np.full((20000, 1), 3.0)
    for _ in range(200):
        x = modified_metropolis(rng, x, 1.0)
    assert abs(x.mean()) < 0.03 and abs(x.var() - 1) < 0.04
    for propose, sigma in ((modified_metropolis, 2.0), (conditional_sampling, 0.5)):
        y = rng.standard_normal((20000, 2))
        for _ in range(5):
            y = propose(rng, y, sigma)
        assert stats.kstest(y[:, 0], "norm").pvalue > 1e-3
        assert abs(np.corrcoef(y.T)[0, 1]) < 0.03


@pytest.mark.parametrize("proposal", PROPOSALS)
def test_chains_in_trivial_domain_stay_standard_normal(proposal: str) -> None:
    """Domain g >= 0 with g = 0: every chain state (all accepted) is N(0, 1)."""
    seen: list[np.ndarray] = []

    def g(u: np.ndarray) -> np.ndarray:
        seen.append(u.copy())
        return np.zeros(len(u))

    res = subset_simulation(Vectorised(g), 4, 1.0, 1000, seed=2, max_levels=3,
                            proposal=proposal)
    assert not res.converged and res.p_f == 0.0
    mcmc = np.concatenate(seen[1:])
    assert len(mcmc) > 1000
    assert abs(mcmc.mean()) < 0.05 and abs(mcmc.var() - 1) < 0.08
    assert res.levels[1].acceptance == res.levels[1].n_evaluations / 900  # all accepted


def test_determinism() -> None:
    """Same seed, same result bit for bit; another seed differs."""
    problem = linear(50, 3.0)
    ls = Vectorised(problem.g)
    a, b = (subset_simulation(ls, 50, 3.0, 200, seed=7) for _ in range(2))
    c = subset_simulation(ls, 50, 3.0, 200, seed=8)
    assert a.p_f == b.p_f and a.thresholds == b.thresholds
    assert np.array_equal(a.failure_u, b.failure_u)
    assert a.thresholds != c.thresholds


def test_failed_evaluations_excluded_at_level_zero() -> None:
    """Errors (non-finite g) are excluded from the level-0 counts and reported."""
    def g(u: np.ndarray) -> np.ndarray:
        return np.where(u[:, 1] > 1.2816, np.nan, u[:, 0])

    res = subset_simulation(Vectorised(g), 2, 2.0, 500, seed=4)
    lv0 = res.levels[0]
    assert lv0.n_errors > 0 and lv0.n_samples == 500 - lv0.n_errors
    assert lv0.p == pytest.approx(50 / lv0.n_samples)
    assert res.n_errors >= lv0.n_errors
    assert np.all(np.isfinite(res.failure_g))
    mc = monte_carlo(Vectorised(g), 2, 2.0, 20000, seed=1, batch_size=5000)
    assert mc.n_errors > 0 and mc.p_f == pytest.approx(mc.n_failures / (20000 - mc.n_errors))


class _Crashing(Evaluator):
    """g = u_1; the run crashes when u_0 >= 3 (g then is the value before the crash)."""

    def map(self, samples: list[Sample], on_result: OnResult | None = None) -> list[Outcome]:
        out = [Outcome(float(s.u[1]), CRASH if s.u[0] >= 3.0 else "ok") for s in samples]
        for i, o in enumerate(out):
            if on_result is not None:
                on_result(i, o)
        return out


def test_crashes_are_failures_of_their_own_kind() -> None:
    """P(exceed) = Phi(-3) whatever crashes; P(crash) = Phi(-3)(1 - Phi(-3)); P(either) the sum.

    Leaving crashes out (the policy before) would have given P(either) = Phi(-3).
    """
    q = float(ndtr(-3.0))
    res = [subset_simulation(_Crashing(), 2, 3.0, 500, seed=s) for s in range(12)]
    for name, exact in (("exceed", q), ("crash", q * (1 - q)), ("either", 1 - (1 - q) ** 2)):
        p = np.array([r.p_f if name == "either" else getattr(r, name).p for r in res])
        cov = np.mean([r.cov if name == "either" else getattr(r, name).cov for r in res])
        assert abs(p.mean() / exact - 1) < 3 * cov / math.sqrt(len(res)), name
    assert all(r.exceed.p + r.crash.p == pytest.approx(r.p_f) for r in res)
    assert any(r.n_crashes > 0 for r in res)
    batch = Batch.of([Outcome(1.0, CRASH), Outcome(5.0), Outcome(math.nan, ERROR, "x")])
    assert batch.ok.tolist() == [True, True, False]
    assert batch.response[0] == math.inf and math.isnan(batch.response[2])


def test_ccdf_passes_through_every_level_threshold() -> None:
    """The CCDF is non-increasing, equals prod p_j at each threshold and p_f at the last, and
    its c.o.v. there equals the levels' c.o.v.; beyond, it follows Phi(-x) (linear problem)."""
    problem = linear(50, 4.0)
    res = subset_simulation(Vectorised(problem.g), 50, 4.0, 1000, seed=1)
    pts = res.ccdf
    x = np.array([p["g"] for p in pts])
    p = np.array([p["p"] for p in pts])
    assert np.all(np.diff(x) > 0) and np.all(np.diff(p) <= 1e-15)
    prod, var = 1.0, 0.0
    for lv in res.levels[:-1]:
        prod *= lv.p
        var += lv.cov ** 2
        at = next(q for q in pts if q["g"] == lv.threshold)
        assert at["p"] == pytest.approx(prod) and at["cov"] == pytest.approx(math.sqrt(var))
    last = next(q for q in pts if q["g"] == 4.0)
    assert last["p"] == pytest.approx(res.p_f) and last["cov"] == pytest.approx(res.cov)
    ratio = p / ndtr(-x)
    assert np.all(np.abs(np.log(ratio)) < 3 * np.array([q["cov"] for q in pts]) + 0.05)


_SLOW_STUDY = textwrap.dedent("""
    import sys, time
    import numpy as np
    from kiteguard.analysis.generation.limit_states import linear
    from kiteguard.analysis.generation.subset_study import run_study
    from kiteguard.analysis.runs.outcomes import Evaluator, outcome_of

    class Slow(Evaluator):  # streams one sample at a time, like a worker pool
        def map(self, samples, on_result=None):
            out = [outcome_of(v) for v in linear(10, 3.0).g(np.stack([s.u for s in samples]))]
            for i, o in enumerate(out):
                time.sleep(0.003)
                on_result(i, o)
            return out

    run_study(sys.argv[1], Slow(), 10, 3.0, n_per_level=200, seed=5)
""")


def _lines(path: Path) -> int:
    return path.read_bytes().count(b"\n") if path.exists() else 0


def test_study_resume_after_sigkill(tmp_path: Path) -> None:
    """SIGKILL mid-run, resume: no recorded evaluation re-run, same result as uninterrupted."""
    problem = linear(10, 3.0)
    full, _ = run_study(tmp_path / "full", Vectorised(problem.g), 10, 3.0, n_per_level=200,
                        seed=5)
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-c", _SLOW_STUDY, str(out)])
    records = out / "records.jsonl"
    deadline = time.monotonic() + 30
    while _lines(records) < 320 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = _lines(records)
    assert 320 <= before < full.n_evaluations
    calls = []

    def counting(u: np.ndarray) -> np.ndarray:
        calls.append(len(u))
        return problem.g(u)

    with pytest.raises(StudyError):
        run_study(out, Vectorised(counting), 10, 3.0, n_per_level=200, seed=5)
    resumed, summary = run_study(out, Vectorised(counting), 10, 3.0, n_per_level=200, seed=5,
                                 resume=True)
    assert resumed.p_f == full.p_f and resumed.thresholds == full.thresholds
    ids = [json.loads(line)["id"] for line in records.read_text().splitlines()]
    assert sorted(ids) == list(range(full.n_evaluations))  # each sample exactly once
    assert sum(calls) == full.n_evaluations - before == summary["n_evaluated_this_session"]
    assert summary["n_reused_on_resume"] == before
    rec = json.loads(records.read_text().splitlines()[-1])
    theta = np.load(out / "theta" / f"b{rec['batch']:06d}.npy")[rec["row"]]
    assert problem.g(theta[None])[0] == rec["g"]
    assert json.loads((out / "summary.json").read_text())["p_f"] == full.p_f


def test_journal_refuses_other_settings_and_drops_a_cut_line(tmp_path: Path) -> None:
    """Resuming with different settings is an error, not a silent mix; a half-written last
    record (a kill during the write) is dropped and its evaluation redone."""
    Journal(tmp_path, {"seed": 1}).close()
    with pytest.raises(StudyError, match="settings differ"):
        Journal(tmp_path, {"seed": 2}, resume=True)
    journal = Journal(tmp_path, {"seed": 1}, resume=True)
    journal.append({"id": 0, "g": 1.0, "status": "ok", "error": None})
    journal.close()
    with (tmp_path / "records.jsonl").open("a") as f:
        f.write('{"id": 1, "g": 2.')
    journal = Journal(tmp_path, {"seed": 1}, resume=True)
    assert list(journal.done) == [0]
    journal.close()
    assert (tmp_path / "records.jsonl").read_text().count("\n") == 1


def test_cli_ss_analytic(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``kiteguard ss problem.yaml`` writes summary.json and the CCDF; --resume reuses every
    record; the proposal is part of the study's settings."""
    problem = tmp_path / "p.yaml"
    problem.write_text("problem: linear\ndimension: 20\nbeta: 3.0\nn_per_level: 200\n")
    out = tmp_path / "run"
    assert main(["ss", str(problem), "--out", str(out), "--seed", "3"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["problem"]["p_f_exact"] == pytest.approx(1.3499e-3, rel=1e-3)
    assert summary["thresholds"][-1] == 3.0 and summary["n_simulations"] > 200
    assert {"p_f", "cov", "cov_upper", "p_exceed", "p_crash", "errors", "levels"} <= \
        summary.keys()
    assert summary["errors"]["error_fraction"] == 0.0
    curve = json.loads((out / "ccdf.json").read_text())
    assert curve["points"][-1]["p"] <= summary["p_f"] and (out / "ccdf.png").stat().st_size
    assert main(["ss", str(problem), "--out", str(out), "--seed", "3"]) == 2
    assert main(["ss", str(problem), "--out", str(out), "--seed", "3", "--resume",
                 "--proposal", "mma"]) == 2  # other settings (the default is acs)
    assert main(["ss", str(problem), "--out", str(out), "--seed", "3", "--resume"]) == 0
    again = json.loads((out / "summary.json").read_text())
    assert again["p_f"] == summary["p_f"]
    assert again["n_reused_on_resume"] == summary["n_simulations"]
    capsys.readouterr()


def test_failure_is_at_or_above_the_threshold_and_one_chain_is_enough() -> None:
    """g == threshold fails (the convention of the module); n_s p_s = 1 runs one chain, below
    one chain is refused."""
    mc = monte_carlo_result(np.array([1.0, 2.0, 3.0]), np.array([1.0, 2.0, 3.0]), 2.0, 3)
    assert mc.n_failures == 2 and mc.p_f == pytest.approx(2 / 3)
    problem = linear(5, 1.0)
    res = subset_simulation(Vectorised(problem.g), 5, 1.0, 10, seed=1)
    assert res.levels[0].n_samples == 10 and res.n_evaluations >= 10
    with pytest.raises(ValueError, match="positive divisor"):
        subset_simulation(Vectorised(problem.g), 5, 1.0, 5, seed=1)


@pytest.mark.parametrize(("beta", "levels"), [(0.5, 1), (3.0, 3)])
def test_without_crashes_the_exceedance_estimate_is_the_failure_estimate(beta: float,
                                                                         levels: int) -> None:
    """p, c.o.v. and its upper bound of ``exceed`` equal the run's own, at one level (the
    threshold below the level-0 quantile: plain Monte Carlo, gamma 0) and at three."""
    problem = linear(10, beta)
    res = subset_simulation(Vectorised(problem.g), 10, beta, 100, seed=3)
    assert len(res.levels) == levels and res.crash.p == 0.0
    assert (res.exceed.p, res.exceed.cov, res.exceed.cov_upper) == pytest.approx(
        (res.p_f, res.cov, res.cov_upper), rel=1e-12)
    if levels == 1:
        assert res.cov == pytest.approx(level_cov(res.p_f, 100, 0.0))


def test_records_say_where_each_sample_came_from(tmp_path: Path) -> None:
    """Level 0: parent and origin -1, chain = id; in a chain: the parent is an earlier state of
    the same chain or its seed, the origin a state of an earlier level."""
    problem = linear(5, 2.0)
    result, _ = run_study(tmp_path, Vectorised(problem.g), 5, 2.0, n_per_level=20, seed=4)
    records = {r["id"]: r for r in map(json.loads,
                                       (tmp_path / "records.jsonl").read_text().splitlines())}
    assert len(records) == result.n_evaluations
    for i, r in records.items():
        if r["level"] == 0:
            assert (r["parent"], r["origin"], r["chain"], r["step"]) == (-1, -1, i, 0)
        else:
            assert 0 <= r["origin"] <= r["parent"] < i
            assert records[r["origin"]]["level"] < r["level"]
    run_study(tmp_path / "mc", Vectorised(problem.g), 5, 2.0, method="monte_carlo",
              n_samples=30, seed=4)
    mc = [json.loads(line) for line in (tmp_path / "mc" / "records.jsonl").read_text()
          .splitlines()]
    assert sorted((r["id"], r["parent"], r["origin"], r["level"]) for r in mc) == \
        [(i, -1, -1, 0) for i in range(30)]
