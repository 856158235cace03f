"""The ensemble runner on real scenarios: crashes, errors, time-outs and dead workers, local
sandboxes against Dask, the compact kept data, and studies killed at random and resumed."""

from __future__ import annotations

import gzip
import json
import math
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from cfmu import CFmu, Var, build_fmu, require_compiler
from kill_harness import compare, kill_and_resume, kiteguard, sandboxes, wait_for_no_sandboxes

from kiteguard.analysis.cli import main
from kiteguard.analysis.generation.limit_states import AnalyticModel
from kiteguard.analysis.prediction.segmentation import DEFAULT_SIGNALS, read_csv, segment_runs
from kiteguard.analysis.prediction.train import result_csvs
from kiteguard.analysis.runs import rundata
from kiteguard.analysis.runs.executors import AWEModel, DaskExecutor, LocalExecutor
from kiteguard.analysis.runs.outcomes import CRASH, ERROR, OK, TIMEOUT, Sample
from kiteguard.analysis.runs.runner import Journal, StudyError, read_records, run_ensemble
from kiteguard.fmus.common.roles import load_role
from kiteguard.orchestrator.scenario import builtin_scenarios

SHORT = "stop_time=1.0"
DIVE = ["--set", "components.aircraft.parameters.position0_O_z=-0.5",  # z points down:
        "--set", "components.aircraft.parameters.velocity0_O_z=20.0"]  # 0.5 m up, diving


def _run(*args: str) -> int:
    return main(list(args))


def test_a_dive_into_the_ground_is_a_crash_not_an_error(tmp_path: Path, fmu_dir: Path,
                                                        capsys: pytest.CaptureFixture) -> None:
    """Every run hits the ground in its first steps: P(crash) = P(either) = 1 with no error,
    in mc and in ss."""
    common = ["--set", SHORT, *DIVE, "--fmu-dir", str(fmu_dir), "--workers", "1"]
    assert _run("mc", "default", "--out", str(tmp_path / "mc"), "--seeds", "2", *common) == 0
    stats = json.loads((tmp_path / "mc" / "campaign.json").read_text())
    assert stats["crashed_runs"] == [0, 1] and stats["error_runs"] == []
    p = stats["probabilities"]
    assert p["p_f"] == 1.0 and p["p_crash"]["p"] == 1.0 and p["p_exceed"]["p"] == 0.0
    assert stats["errors"]["error_fraction"] == 0.0
    assert _run("ss", "default", "--out", str(tmp_path / "ss"), "--n-per-level", "10",
                *common) == 0
    summary = json.loads((tmp_path / "ss" / "summary.json").read_text())
    assert summary["n_levels"] == 1 and summary["p_f"] == 1.0
    assert summary["p_crash"]["p"] == 1.0 and summary["n_crashes"] == 10
    record = json.loads((tmp_path / "ss" / "records.jsonl").read_text().splitlines()[0])
    assert record["status"] == CRASH and "below the ground" in record["error"]
    assert record["run"]["crashed"] is True
    capsys.readouterr()


def test_numerical_errors_are_reported_and_a_study_full_of_them_says_so(
        tmp_path: Path, fmu_dir: Path, capsys: pytest.CaptureFixture) -> None:
    """A NaN theta sample is an error with the master's message, never a value; a campaign
    whose every run ends in NaN warns on stderr and exits with 1."""
    model = AWEModel("default", (SHORT,), str(fmu_dir))
    theta = np.random.default_rng(0).standard_normal((10, 3))
    bad = theta.copy()
    bad[4, 1] = np.nan
    with LocalExecutor(model, 1) as executor:
        good, nan = executor.map([Sample(u=theta.reshape(-1)), Sample(u=bad.reshape(-1))])
    assert good.status == OK and good.g > 0
    assert nan.status == ERROR and math.isnan(nan.g) and "theta sample 4 is nan" in nan.error
    nan_monitor = _c_monitor(tmp_path, "nan_monitor", "if (inst->time >= 0.5) upset_score = NAN;")
    code = _run("mc", str(nan_monitor), "--out", str(tmp_path / "mc"), "--seeds", "3", "--set",
                SHORT, "--fmu-dir", str(fmu_dir), "--workers", "1")
    assert code == 1 and "WARNING" in capsys.readouterr().err
    stats = json.loads((tmp_path / "mc" / "campaign.json").read_text())
    assert stats["error_runs"] == [0, 1, 2] and stats["errors"]["over_limit"]
    assert "not finite" in stats["errors"]["first"][0]["error"]


def _c_monitor(folder: Path, name: str, do_step: str) -> Path:
    """The default scenario with a C FMU of the monitor role whose step runs ``do_step``."""
    require_compiler()
    variables = tuple(Var(v["name"], v["causality"], v["type"],
                          v.get("unit") if v["type"] == "Real" else None,
                          False if v["type"] == "Boolean" else 0.0)
                      for v in load_role("monitor")["variables"])
    fmu = build_fmu(CFmu(name, variables, description=f"a monitor for the tests: {name}",
                         do_step=do_step), folder)
    data = yaml.safe_load(builtin_scenarios()["default"].read_text())
    data["components"]["monitor"] = {"fmu": fmu.name}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _sleepy_monitor(folder: Path) -> Path:
    """A monitor that sleeps in fmi2DoStep once the vertical wind passes 0.5 m/s (never
    without turbulence)."""
    return _c_monitor(folder, "sleepy_monitor",
                      "if (fabs(wind_O_z) > 0.5) { extern unsigned int sleep(unsigned int);"
                      " sleep(600); }")


@pytest.mark.slow
def test_a_component_that_sleeps_becomes_a_recorded_time_out(tmp_path: Path,
                                                             fmu_dir: Path) -> None:
    """Calm, turbulent, calm: the turbulent run hangs and is killed at the limit; the next
    run gets a fresh sandbox and the same value as the first."""
    model = AWEModel(str(_sleepy_monitor(tmp_path)), (SHORT,), str(fmu_dir))
    calm = Sample(u=np.zeros(30))
    gusty = Sample(u=np.random.default_rng(1).standard_normal(30) * 3)
    journal = Journal(tmp_path / "study", {"what": "time-out"})
    started = time.monotonic()
    with LocalExecutor(model, 1, timeout=6.0) as executor:
        outcomes = [run_ensemble(journal, executor, [(i, s, {})])[0]
                    for i, s in enumerate((calm, gusty, calm))]
    journal.close()
    assert [o.status for o in outcomes] == [OK, TIMEOUT, OK]
    assert outcomes[0].g == outcomes[2].g and "wall-time limit of 6 s" in outcomes[1].error
    assert time.monotonic() - started < 300
    assert [r["status"] for r in journal.records()] == [OK, TIMEOUT, OK]


def test_a_dead_worker_is_an_error_and_is_replaced() -> None:
    """SIGKILL the sandbox mid-evaluation: that sample is an error, the pool carries on."""
    before = sandboxes()
    model = AnalyticModel("linear", (("dimension", 4), ("beta", 2.0)), delay_s=1.5)
    u = np.ones(4)
    with LocalExecutor(model, 1) as executor:
        executor.map([Sample(u=u)])  # built and warm

        def kill() -> None:
            time.sleep(0.5)
            for pid in sandboxes() - before:
                os.kill(pid, signal.SIGKILL)

        killer = threading.Thread(target=kill)
        killer.start()
        dead = executor.map([Sample(u=u)])[0]
        killer.join()
        again = executor.map([Sample(u=u)])[0]
    assert dead.status == ERROR and "worker process died" in dead.error
    assert again.status == OK and again.g == pytest.approx(2.0)
    assert not wait_for_no_sandboxes(before)


def test_the_process_pool_stops_its_idle_sandboxes_at_exit() -> None:
    """What a Dask task leaves in a worker's pool (no executor closes it) ends with it."""
    import subprocess
    import sys

    code = ("from kiteguard.analysis.runs import sandbox\n"
            "from kiteguard.analysis.generation.limit_states import AnalyticModel\n"
            "from kiteguard.analysis.runs.outcomes import Sample\n"
            "model = AnalyticModel('linear', (('dimension', 2), ('beta', 1.0)))\n"
            "print(sandbox.evaluate(model, Sample(u=[1.0, 1.0]), None).status)\n")
    done = subprocess.run([sys.executable, "-W", "always::ResourceWarning", "-c", code],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == OK, done.stderr
    assert "ResourceWarning" not in done.stderr and "still running" not in done.stderr


@pytest.mark.slow
def test_local_sandboxes_and_dask_agree_bit_for_bit(fmu_dir: Path) -> None:
    """One short AWE run per sample: 1 and 2 local workers and a Dask LocalCluster give
    identical values; a model that cannot be built makes every sample an error."""
    model = AWEModel("default", (SHORT,), str(fmu_dir))
    assert model.dimension == 30
    u = np.random.default_rng(3).standard_normal((4, 30))
    with LocalExecutor(model, 1) as one:
        local = one(u)
        again = one(u[::-1])  # the sandbox's System is reused
    with LocalExecutor(model, 2) as two:
        pair = two(u)
    with LocalExecutor(AWEModel("no-such-scenario"), 1) as bad:
        broken = bad(u[:2])
    assert local.ok.all() and np.all(local.g > 0)
    assert np.array_equal(again.g, local.g[::-1]) and np.array_equal(pair.g, local.g)
    assert not broken.ok.any() and all("model build failed" in e for e in broken.errors)
    distributed = pytest.importorskip("distributed", reason="the Dask half needs distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = DaskExecutor(model, client)(u)
    assert np.array_equal(remote.g, local.g)


@pytest.mark.slow
def test_kept_data_is_compact_and_step_b_reads_it(tmp_path: Path, fmu_dir: Path,
                                                  capsys: pytest.CaptureFixture) -> None:
    """--keep-csv all: one .csv.gz per run with the kept signals, named in its record, whose
    force has the recorded g as its maximum; the segmentation of step B reads every file;
    --keep-csv failures keeps exactly the runs at or above the threshold; a declared signal
    the scenario lacks is refused."""
    def study(name: str, *extra: str) -> tuple[Path, list[dict]]:
        out = tmp_path / name
        assert _run("ss", "default", "--out", str(out), "--workers", "2", "--n-per-level",
                    "10", "--set", "stop_time=6.0", "--fmu-dir", str(fmu_dir), *extra) == 0
        return out, [json.loads(line) for line in (out / "records.jsonl").read_text()
                     .splitlines()]

    out, records = study("all", "--keep-csv", "all", "--threshold", "1.0")  # all fail
    assert len(records) == 10 and all(r["csv"].endswith(".csv.gz") for r in records)
    for r in records:
        cols = read_csv(out / r["csv"])
        assert list(cols) == ["time", *(s for s in rundata.KEPT_SIGNALS)]
        # g is the maximum of the tether force at the aircraft (the default upset)
        assert cols["tether_winch.force_kite"].max() == pytest.approx(r["g"], rel=1e-8)
        assert cols["tether_winch.force_ground"].max() > 0  # the ground tension beside it
    sizes = [(out / r["csv"]).stat().st_size for r in records]
    assert max(sizes) < 10_000  # 6 s of 17 signals at 10 Hz
    with gzip.open(out / records[0]["csv"], "rt") as f:
        assert f.readline().startswith("time,wind.wind_O_x,")
    files = result_csvs([out])
    assert len(files) == 10
    segments = segment_runs(files)
    assert set(segments.windows) == {s.name for s in DEFAULT_SIGNALS}
    assert len(segments.labels) >= 10

    threshold = float(np.median([r["g"] for r in records]))
    out, records = study("failures", "--keep-csv", "failures", "--threshold", str(threshold),
                         "--max-levels", "1")
    assert [bool(r["csv"]) for r in records] == [r["g"] >= threshold for r in records]
    assert len(list((out / "csv").glob("*.csv.gz"))) == sum(r["g"] >= threshold
                                                            for r in records)
    out, records = study("declared", "--keep-csv", "all", "--threshold", "1.0", "--signals",
                         "tether_winch.force_ground,tether_winch.force_kite")
    assert list(read_csv(out / records[0]["csv"])) == ["time", "tether_winch.force_ground",
                                                       "tether_winch.force_kite"]
    _, records = study("none", "--threshold", "1.0")
    assert not any(r["csv"] for r in records)
    assert _run("ss", "default", "--out", str(tmp_path / "typo"), "--workers", "1",
                "--n-per-level", "10", "--set", SHORT, "--fmu-dir", str(fmu_dir),
                "--keep-csv", "all", "--signals", "tether_winch.force_grund") == 1
    first = json.loads((tmp_path / "typo" / "records.jsonl").read_text().splitlines()[0])
    assert "force_grund" in first["error"]
    capsys.readouterr()


@pytest.mark.slow
def test_an_ss_study_survives_twenty_random_sigkills(tmp_path: Path) -> None:
    """Twenty SIGKILLs of ``kiteguard ss`` (with two sandbox workers), most during --resume:
    the final records and summary equal an uninterrupted study's, each id exactly once."""
    text = "problem: linear\ndimension: 10\nbeta: 3.5\nn_per_level: 200\n"
    (tmp_path / "fast.yaml").write_text(text)
    (tmp_path / "slow.yaml").write_text(text + "delay_s: 0.005\n")  # same study, slower
    before = sandboxes()
    assert _run("ss", str(tmp_path / "fast.yaml"), "--out", str(tmp_path / "reference"),
                "--workers", "2") == 0
    command = kiteguard("ss", str(tmp_path / "slow.yaml"), "--workers", "2")
    result = kill_and_resume(command, tmp_path / "killed", 20, seed=1, step=(1, 45))
    assert result["exit_code"] == 0 and result["kills"] == 20, result
    assert 0 < result["records_after_each_kill"][-1] < 740
    check = compare(tmp_path / "reference", tmp_path / "killed", "summary.json")
    assert all(check.values()), check
    assert not wait_for_no_sandboxes(before)


@pytest.mark.slow
def test_an_mc_campaign_survives_random_sigkills(tmp_path: Path, fmu_dir: Path) -> None:
    """Five SIGKILLs of ``kiteguard mc`` on a real scenario: same records and statistics as
    an uninterrupted campaign, each seed exactly once."""
    args = ("mc", "default", "--seeds", "30", "--set", "stop_time=2.0", "--fmu-dir",
            str(fmu_dir), "--workers", "2")
    before = sandboxes()
    assert _run(*args, "--out", str(tmp_path / "reference")) == 0
    result = kill_and_resume(kiteguard(*args), tmp_path / "killed", 5, seed=2, step=(1, 6))
    assert result["exit_code"] == 0 and result["kills"] == 5, result
    check = compare(tmp_path / "reference", tmp_path / "killed", "campaign.json")
    assert all(check.values()), check
    assert not wait_for_no_sandboxes(before)


def test_a_study_s_records_read_by_id_as_the_journal_holds_them(tmp_path: Path) -> None:
    """read_records: the journal's records by id (a resumed id's last line wins), a line cut
    by a kill left out, the study left as it was; a folder without records is an error."""
    journal = Journal(tmp_path, {"kind": "test"})
    for key in (3, 1, 2, 1):
        journal.append({"id": key, "g": float(10 * key + len(journal.done))})
    journal.close()
    with journal.layout.records.open("a") as f:
        f.write('{"id": 4, "g"')  # a kill mid-line
    text = journal.layout.records.read_bytes()
    records = read_records(tmp_path)
    assert journal.layout.records.read_bytes() == text  # a running study is not touched
    assert [(r["id"], r["g"]) for r in records] == [(1, 13.0), (2, 22.0), (3, 30.0)]
    resumed = Journal(tmp_path, {"kind": "test"}, resume=True)
    resumed.close()
    assert records == resumed.records()
    with pytest.raises(StudyError, match="none: no records.jsonl"):
        read_records(tmp_path / "none")
    assert read_records(tmp_path / "none", missing_ok=True) == []
