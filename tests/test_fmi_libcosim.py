"""The closed loop in another FMI master: libcosim runs the exported ``nominal`` SSP (all five
FMUs, no noise inputs) for its whole pumping cycle, and its tether force follows kiteguard's.

libcosim's fixed-step algorithm steps every component from the others' outputs of the
previous communication point (Jacobi); kiteguard's master resolves the chain wind ->
aircraft -> tether -> monitor -> controller within the step (Gauss-Seidel). So along the
loop libcosim adds a delay of one step h per coupling, and the two force histories differ by
a few steps' worth of the force's own change: the bounds are multiples of kiteguard's
per-step change |F(t + h) - F(t)| (its maximum for the pointwise bound, its RMS for the
RMS), after the first second, where the delays act on the start transient of the stiff
tether-aircraft coupling (measured: 137 N at 0.6 s, then 46 N max and 4.0 N RMS, i.e. 2.8
and 3.4 steps' worth; peak force 1622.5 N against 1620.2 N).

libcosim extracts the FMUs to a new folder per run, where numba compiles every kernel again:
the test takes 25-85 s, most of it compiling (37 s on a quiet 2-core machine). It is part of
the suite; the CI run stays well inside its budget with it (about 10 min of 20).
"""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from kiteguard.analysis.awe import awe_observers
from kiteguard.orchestrator.master import System
from kiteguard.orchestrator.scenario import load_scenario
from kiteguard.orchestrator.ssp import export_ssp

STEP = 0.01  # s, the scenario's base step and libcosim's
STEPS_WORTH = 5  # the bounds, in steps' worth of the force's change (measured: 2.8, 3.4)
SETTLE = 1.0  # s, start transient left out of the bounds

LIBCOSIM_RUN = """
import os, sys
import numpy as np
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy._internal import get_last_error_message
execution = CosimExecution.from_ssp_file(ssp_path=sys.argv[1], step_size=10_000_000)
steps = int(sys.argv[2])
tether = execution.slave_index_from_instance_name("tether_winch")
vr = next(v.reference for v in execution.slave_variables(tether) if v.name == b"force_ground")
observer = CosimObserver.create_time_series(buffer_size=steps + 10)
execution.add_observer(observer)
observer.start_time_series(tether, vr, CosimVariableType.REAL)
if not execution.simulate_until(target_time=steps * 10_000_000):
    sys.exit("libcosim stopped: " + get_last_error_message())
times, _, values = observer.time_series_real_samples(tether, vr, from_step=0,
                                                     sample_count=steps + 5)
np.save(sys.argv[3], np.array([np.asarray(times) * 1e-9, values]))
sys.stdout.flush()
os._exit(0)  # libcosim keeps the FMUs loaded to the end: leave without unloading them
"""


@pytest.mark.slow
def test_libcosim_runs_the_closed_loop_cycle_like_kiteguard(tmp_path: Path,
                                                            fmu_dir: Path) -> None:
    pytest.importorskip("libcosimpy")
    scenario = load_scenario("nominal", ["logging.interval=0.01",
                                         "logging.signals=[tether_winch.force_ground, "
                                         "controller.cycle_count]"])
    steps = round(scenario.stop_time / STEP)
    folder = tmp_path / "nominal"
    zipfile.ZipFile(export_ssp(scenario, tmp_path / "nominal.ssp", fmu_dir,
                               noise_inputs=False)).extractall(folder)
    samples = tmp_path / "force.npy"
    done = subprocess.run([sys.executable, "-c", LIBCOSIM_RUN, str(folder), str(steps),
                           str(samples)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    t, force = np.load(samples)
    assert len(t) == steps and t[-1] == pytest.approx(scenario.stop_time - STEP)

    # kiteguard's master on the same FMUs, the noise inputs at 0 as in the package
    run = System(scenario, fmu_dir, observers=awe_observers()).run(
        theta=np.zeros((steps // 10 + 1, 3)))
    assert run.summary["status"] == "ok" and run.summary["cycles_completed"] == 1
    ours = run.signal("tether_winch.force_ground")[:steps]  # row i: t = i h, as libcosim's
    settled = t >= SETTLE
    change = np.abs(np.diff(ours))[round(SETTLE / STEP):]
    difference = (force - ours)[settled]
    assert np.abs(difference).max() <= STEPS_WORTH * change.max()
    assert np.sqrt(np.mean(difference**2)) <= STEPS_WORTH * np.sqrt(np.mean(change**2))
    assert force.max() == pytest.approx(ours.max(), abs=STEPS_WORTH * change.max())
