"""Closed-loop speed: one 150 s pumping cycle (wind, aircraft, tether_winch, controller).

Run as ``python tests/benchmarks/bench_closed_loop.py``. Prints, measured in one run
on one machine, the wall time and real-time factor of the ``nominal`` scenario

- in process (the built-in models stepped by the master's kernel, no FMI),
- through FMI (the same models inside their pythonfmu FMUs),
- as the floor: the plain models stepped in a bare Python loop (:mod:`plain_loop`),
  with each model's own cost per step,
- in libcosim, running the exported SSP of the same FMUs in a child process.

Ratios are to the in-process run. Every figure is the best of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from plain_loop import best_of

from kiteguard.orchestrator.master import System
from kiteguard.orchestrator.scenario import load_scenario
from kiteguard.orchestrator.ssp import export_ssp

STOP = 150.0

LIBCOSIM = """
import os, sys, time
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy._internal import get_last_error_message
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
log_output_level(CosimLogLevel.ERROR)
execution = CosimExecution.from_ssp_file(ssp_path=sys.argv[1], step_size=10_000_000)
started = time.perf_counter()
ok = execution.simulate_until(target_time=int(float(sys.argv[2]) * 1e9))
wall = time.perf_counter() - started
reached = execution.status().current_time * 1e-9
print(f"{wall} {reached} {'ok' if ok else get_last_error_message()!r}", flush=True)
os._exit(0)  # pythonfmu's unload hook must not run at the C runtime's exit (README)
"""


def master(execution: str, repeat: int) -> tuple[float, int]:
    system = System(load_scenario("nominal", [f"stop_time={STOP}"]), execution=execution)
    system.run(seed=1, stop_time=1.0)  # compile and warm up
    walls = []
    for _ in range(repeat):
        result = system.run(seed=1)
        assert result.summary["status"] == "ok", result.summary["error"]
        walls.append(result.summary["wall_time_s"])
    return min(walls), result.summary["steps"]


def libcosim(repeat: int) -> str:
    """libcosim's wall time for the exported SSP, or what stopped it."""
    try:
        import libcosimpy  # noqa: F401
    except ImportError:
        return "not installed (pip install -e '.[bench]')"
    with tempfile.TemporaryDirectory() as tmp:
        ssp = export_ssp(load_scenario("nominal"), Path(tmp) / "nominal.ssp",
                         noise_inputs=False)
        outcomes = []
        for _ in range(repeat):
            run = subprocess.run([sys.executable, "-c", LIBCOSIM, str(ssp), str(STOP)],
                                 capture_output=True, text=True, timeout=600)
            if run.returncode or not run.stdout.strip():
                return f"failed: {run.stderr.strip().splitlines()[-1:]}"
            wall, reached, status = run.stdout.strip().splitlines()[-1].split(maxsplit=2)
            outcomes.append((float(wall), float(reached), status))
    wall, reached, status = min(outcomes)
    if abs(reached - STOP) > 1e-6:
        return f"stopped at t = {reached:.2f} s: {status}"
    return f"{wall:7.3f} s wall"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs; the best counts")
    args = parser.parse_args()
    started = time.perf_counter()
    in_process, steps = master("in_process", args.repeat)
    fmi, _ = master("fmu", args.repeat)
    compute = best_of(args.repeat, "nominal", STOP, seed=1)
    floor = sum(compute.values())
    print(f"{STOP:.0f} s pumping cycle (nominal, seed 1), {steps} steps of {STOP / steps} s")
    for name, wall in (("in process", in_process), ("through FMI", fmi),
                       ("plain models", floor)):
        print(f"{name:13s} {wall:7.3f} s wall, real-time factor {STOP / wall:6.0f}, "
              f"{wall / in_process:5.2f} x in process")
    for name, seconds in compute.items():
        print(f"  model {name:13s} {seconds:7.3f} s  ({seconds / steps * 1e6:6.1f} us/step)")
    fmu_steps = steps * (3 + 0.1)  # the wind steps every 10th communication step
    print(f"  in-process master {(in_process - floor) / steps * 1e6:6.1f} us per base step, "
          f"FMI + master {(fmi - floor) / fmu_steps * 1e6:6.1f} us per FMU-step")
    cosim = libcosim(args.repeat)
    ratio = f", {float(cosim.split()[0]) / in_process:.0f} x in process" \
        if cosim.endswith("wall") else ""
    print(f"libcosim, exported SSP (no noise inputs): {cosim}{ratio}")
    print(f"(benchmark wall {time.perf_counter() - started:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
