"""A trained SVM model flown by the monitor FMU inside a System: its logged score is the
offline decision of the same model on the run's logged signals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("imblearn")

from synthetic import synthetic_windows  # noqa: E402

from kiteguard.analysis.prediction import train as tr  # noqa: E402
from kiteguard.analysis.prediction.predictor import stack_windows  # noqa: E402
from kiteguard.fmus.monitor.model import Monitor  # noqa: E402
from kiteguard.orchestrator.master import System  # noqa: E402
from kiteguard.orchestrator.scenario import load_scenario  # noqa: E402

FS, N = 10.0, 50  # the model's sample rate and window (5 s), the scenario's logging interval
COLUMNS = {"F_t": "tether_winch.force_kite", "a_z_tau": "aircraft.a_z_tau"}


@pytest.mark.slow  # over 10 s (FMU builds or numba compiles in a new folder)
def test_svm_monitor_fmu_scores_the_run_as_the_offline_model(tmp_path: Path,
                                                             fmu_dir: Path) -> None:
    # F_t and a_z_tau are both read at the step's end in the default order (path_error, one
    # step old there, is left out so that the logged rows are exactly what the monitor saw)
    windows, labels = synthetic_windows(40, 400, seed=4, signals=tuple(COLUMNS))
    result = tr.train(windows, labels, FS, tmp_path / "model", n_splits=3, max_features=2,
                      n_components=50, seed=1)
    scenario = load_scenario("default", ["stop_time=12.0", "logging.interval=0.1",
                                         f"components.monitor.parameters.model_path="
                                         f"{result.path}"])
    run = System(scenario, fmu_dir).run(seed=2)
    assert run.summary["status"] == "ok", run.summary["error"]
    score = run.signal("monitor.upset_score")
    flag = run.signal("monitor.upset_flag")
    assert len(score) == 121 and np.all(score[:N - 1] == 0.0)  # no full window yet

    ends = np.arange(N - 1, len(score))
    windows_of_run = {s: np.stack([run.signal(c)[k - N + 1:k + 1] for k in ends])
                      for s, c in COLUMNS.items()}
    offline = -result.pipeline.decision_function(stack_windows(windows_of_run,
                                                                result.model.signals))
    np.testing.assert_allclose(score[ends], offline, rtol=0, atol=1e-9)
    assert np.array_equal(flag[ends] > 0.5, offline > 0)
    assert np.ptp(offline) > 0  # the score moves with the run


@pytest.mark.parametrize("shadow", [False, True])
def test_svm_monitor_steps_alike_with_and_without_compiled_steps(
        shadow: bool, tmp_path: Path, fmu_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """In process, the SVM's samples are compiled (the first step is Python's): the rows are
    those of the all-Python steps, bit for bit, and Python took only the first sample."""
    from kiteguard.fmus.common import compiled

    windows, labels = synthetic_windows(40, 400, seed=4, signals=tuple(COLUMNS))
    model = tr.train(windows, labels, FS, tmp_path / "model", n_splits=3, max_features=2,
                     n_components=50, seed=1).path
    overrides = ["stop_time=12.0", f"components.monitor.parameters.model_path={model}",
                 f"components.monitor.parameters.shadow={str(shadow).lower()}"]
    python_samples = []
    sample = Monitor._sample  # noqa: SLF001
    monkeypatch.setattr(Monitor, "_sample",
                        lambda self, svm: python_samples.append(1) or sample(self, svm))
    runs, taken = {}, {}
    for switch in ("1", "0"):
        monkeypatch.setenv(compiled.SWITCH, switch)
        python_samples.clear()
        runs[switch] = System(load_scenario("default", overrides), fmu_dir,
                              "in_process").run(seed=2)
        taken[switch] = len(python_samples)
    assert runs["1"].summary["status"] == "ok", runs["1"].summary["error"]
    assert np.ptp(runs["1"].signal("monitor.upset_score")) > 0  # it scored
    assert np.array_equal(runs["1"].data, runs["0"].data)
    assert taken == {"1": 1, "0": 121}  # the start's sample in Python, then 12 s at 10 Hz
