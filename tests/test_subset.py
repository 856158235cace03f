"""Subset simulation engine, reference problems, persistence/resume, executors and the CLI."""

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

from kiteguard.analysis.cli import main
from kiteguard.analysis.executors import AnalyticModel, AWEModel, DaskExecutor, ProcessExecutor
from kiteguard.analysis.limit_states import PROBLEMS, linear, make_problem
from kiteguard.analysis.study import RunStore, StudyError, run_study
from kiteguard.analysis.subset import (
    Batch,
    OnResult,
    Vectorised,
    chain_gamma,
    level_cov,
    modified_metropolis,
    monte_carlo,
    subset_simulation,
)


def test_reference_problems_match_monte_carlo() -> None:
    """Every reference p_f agrees with a direct Monte Carlo estimate (4 sigma)."""
    rng = np.random.default_rng(11)
    for name in PROBLEMS:
        problem = make_problem(name, **({"dimension": 20, "beta": 2.5} if name == "linear"
                                        else {}))
        if problem.dimension > 2 and name != "linear":
            continue  # sum of exponentials: exact by construction, MC too costly here
        u = rng.standard_normal((2_000_000, problem.dimension))
        p = np.mean(problem.g(u) >= problem.threshold)
        sd = math.sqrt(problem.p_f * (1 - problem.p_f) / len(u))
        assert abs(p - problem.p_f) < 4 * sd, name


def test_linear_reproduces_pf_within_bounds() -> None:
    """Linear, d = 100, p_f = Phi(-3.5), n_s = 500: 8 runs average to p_f within 3 sigma."""
    problem = linear(100, 3.5)
    ls = Vectorised(problem.g)
    res = [subset_simulation(ls, 100, problem.threshold, 500, seed=s) for s in range(8)]
    ratios = np.array([r.p_f for r in res]) / problem.p_f
    cov_mean = np.mean([r.cov for r in res]) / math.sqrt(len(res))
    assert abs(ratios.mean() - 1.0) < 3 * cov_mean
    assert all(len(r.levels) == 4 and r.converged for r in res)
    assert all(0.2 < r.cov < 0.6 and r.cov <= r.cov_upper for r in res)
    assert all(r.n_evaluations == 500 + 3 * 450 for r in res)
    assert all(np.all(r.failure_g >= problem.threshold) for r in res)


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


def test_engine_lays_chains_out_per_chain() -> None:
    """Every MCMC candidate fails -> chains stay at their seeds -> gamma = length - 1.

    Also the failed-evaluation policy in chains: errors are rejected proposals,
    counted per level, never in the estimate.
    """

    def g(u: np.ndarray, on_result: OnResult | None = None) -> Batch:
        first = g.calls == 0  # type: ignore[attr-defined]
        g.calls += 1  # type: ignore[attr-defined]
        if first:
            return Batch(u[:, 0].copy(), [None] * len(u))
        return Batch(np.full(len(u), np.nan), ["boom"] * len(u))

    g.calls = 0  # type: ignore[attr-defined]
    res = subset_simulation(g, 3, 1.8, 100, seed=0)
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
        x = modified_metropolis(rng, x, np.array([1.0]))
    assert abs(x.mean()) < 0.03 and abs(x.var() - 1) < 0.04
    y = rng.standard_normal((20000, 2))
    for _ in range(5):
        y = modified_metropolis(rng, y, np.array([0.5, 2.0]))
    assert stats.kstest(y[:, 0], "norm").pvalue > 1e-3
    assert stats.kstest(y[:, 1], "norm").pvalue > 1e-3


def test_chains_in_trivial_domain_stay_standard_normal() -> None:
    """Domain g >= 0 with g = 0: every chain state (all accepted) is N(0, 1)."""
    seen: list[np.ndarray] = []

    def g(u: np.ndarray, on_result: OnResult | None = None) -> Batch:
        seen.append(u.copy())
        return Batch(np.zeros(len(u)), [None] * len(u))

    res = subset_simulation(g, 4, 1.0, 1000, seed=2, max_levels=3)
    assert not res.converged and res.p_f == 0.0
    mcmc = np.concatenate(seen[1:])
    assert len(mcmc) > 1000  # unmoved candidates (all components rejected) are not evaluated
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


_SLOW_STUDY = textwrap.dedent("""
    import sys, time
    import numpy as np
    from kiteguard.analysis.limit_states import linear
    from kiteguard.analysis.study import run_study
    from kiteguard.analysis.subset import Batch

    def g(u, on_result=None):  # streams one sample at a time, like a worker pool
        out = linear(10, 3.0).g(u)
        for i, v in enumerate(out):
            time.sleep(0.003)
            if on_result is not None:
                on_result(i, float(v), None)
        return Batch(out, [None] * len(u))

    run_study(sys.argv[1], g, 10, 3.0, n_per_level=200, seed=5)
""")


def _lines(path: Path) -> int:
    return path.read_bytes().count(b"\n") if path.exists() else 0


def test_study_resume_after_sigkill(tmp_path: Path) -> None:
    """SIGKILL mid-run, resume: no completed evaluation re-run, same result as uninterrupted."""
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


def test_store_refuses_other_settings(tmp_path: Path) -> None:
    """Resuming with different settings is an error, not a silent mix."""
    RunStore(tmp_path, {"seed": 1}).close()
    with pytest.raises(StudyError, match="settings differ"):
        RunStore(tmp_path, {"seed": 2}, resume=True)


def test_process_and_dask_executors_analytic() -> None:
    """Both executors give the vectorised g, row by row, streaming each result."""
    from distributed import Client, LocalCluster

    model = AnalyticModel("parabolic")
    u = np.random.default_rng(0).standard_normal((12, 2))
    expected = make_problem("parabolic").g(u)
    seen: list[int] = []
    with ProcessExecutor(model, 2) as ex:
        batch = ex(u, lambda i, g, e: seen.append(i))
    assert np.allclose(batch.g, expected) and batch.ok.all() and sorted(seen) == list(range(12))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        batch = DaskExecutor(model, client)(u)
    assert np.allclose(batch.g, expected) and batch.ok.all()


def test_awe_executors_agree(fmu_dir: Path) -> None:
    """One short AWE run (1 s) per sample: local process pool and Dask agree; bad model errors."""
    from distributed import Client, LocalCluster

    model = AWEModel("default", ("stop_time=1",), str(fmu_dir))
    assert model.dimension == 30
    u = np.random.default_rng(3).standard_normal((3, 30))
    with ProcessExecutor(model, 1) as ex:
        local = ex(u)
        again = ex(u[::-1])  # the worker's System is reused
        bad = ProcessExecutor(AWEModel("no-such-scenario"), 1)
        broken = bad(u[:2])
        bad.close()
    assert local.ok.all() and np.all(local.g > 0)
    assert np.array_equal(again.g, local.g[::-1])
    assert not broken.ok.any() and all("model build failed" in e for e in broken.errors)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        remote = DaskExecutor(model, client)(u)
    assert np.array_equal(remote.g, local.g)


def test_cli_ss_analytic(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``kiteguard ss problem.yaml`` writes summary.json; --resume reuses every record."""
    problem = tmp_path / "p.yaml"
    problem.write_text("problem: linear\ndimension: 20\nbeta: 3.0\nn_per_level: 200\n")
    out = tmp_path / "run"
    assert main(["ss", str(problem), "--out", str(out), "--seed", "3"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["problem"]["p_f_exact"] == pytest.approx(1.3499e-3, rel=1e-3)
    assert summary["thresholds"][-1] == 3.0 and summary["n_simulations"] > 200
    assert {"p_f", "cov", "cov_upper", "n_failure_samples", "levels"} <= summary.keys()
    assert main(["ss", str(problem), "--out", str(out), "--seed", "3"]) == 2
    assert main(["ss", str(problem), "--out", str(out), "--seed", "3", "--resume"]) == 0
    again = json.loads((out / "summary.json").read_text())
    assert again["p_f"] == summary["p_f"]
    assert again["n_reused_on_resume"] == summary["n_simulations"]
    capsys.readouterr()


def test_ss_command_runs_a_builtin_scenario_by_name(tmp_path) -> None:
    """``kiteguard ss default`` resolves the built-in scenario as ``run`` does; a failure
    threshold of 1 N is reached at level 0, so ten simulations end the study."""
    import json

    from kiteguard.analysis.cli import main

    out = tmp_path / "ss"
    assert main(["ss", "default", "--out", str(out), "--workers", "1", "--n-per-level", "10",
                 "--threshold", "1.0", "--set", "stop_time=1.0"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_evaluations"] == 10 and summary["p_f"] > 0.1
    assert main(["ss", "no_such_scenario", "--out", str(tmp_path / "x")]) == 2


def test_ss_keeps_the_csvs_the_setting_asks_for(tmp_path) -> None:
    """--keep-csv all: every run's CSV, named in its record, with g its max tension;
    --keep-csv failures: exactly the runs at or above the threshold."""
    import json

    from kiteguard.analysis.cli import main

    def study(name: str, *extra: str) -> tuple[Path, list[dict]]:
        out = tmp_path / name
        assert main(["ss", "default", "--out", str(out), "--workers", "1", "--n-per-level",
                     "10", "--set", "stop_time=1.0", *extra]) == 0
        records = [json.loads(line) for line in (out / "records.jsonl").read_text()
                   .splitlines()]
        return out, records

    out, records = study("all", "--keep-csv", "all", "--threshold", "1.0")  # all fail
    level0 = [r for r in records if r["level"] == 0]
    assert len(level0) == 10 and all(r["csv"] for r in level0)
    for r in level0:
        data = np.genfromtxt(out / r["csv"], delimiter=",", names=True, deletechars="")
        assert data["tether_winch.force_ground"].max() == r["g"]
    threshold = float(np.median([r["g"] for r in level0]))
    out, records = study("failures", "--keep-csv", "failures", "--threshold", str(threshold))
    level0 = [r for r in records if r["level"] == 0]
    assert [bool(r["csv"]) for r in level0] == [r["g"] >= threshold for r in level0]
    assert len(list((out / "csv").glob("*.csv"))) == sum(r["g"] >= threshold for r in level0)
    _, records = study("none")
    assert not any(r["csv"] for r in records)
