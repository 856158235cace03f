"""Master overhead per communication step per FMU, against libcosim.

Run as ``python tests/benchmarks/bench_master_overhead.py [--steps N]``. Five
trivial C FMUs (``tests/cfmu.py``) fill the five roles with the roles' exact
variables and an empty ``doStep``, so the wall time is the master's own cost:
our master (``System.run``) and libcosim (libcosimpy, fixed step, the same
connections) step them for the same simulated time. For reference the
built-in pythonfmu FMUs run through our master too (that includes the Python
models and pythonfmu's own call overhead).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # tests/: the cfmu helper

from cfmu import CFmu, Var, build_fmu, find_compiler  # noqa: E402

from kiteguard.fmus.common.roles import load_role, role_variables  # noqa: E402
from kiteguard.orchestrator.master import System  # noqa: E402
from kiteguard.orchestrator.registry import roles  # noqa: E402
from kiteguard.orchestrator.scenario import Scenario, load_scenario  # noqa: E402

STEP = 0.01  # s, base communication step of every run


def trivial_fmus(out: Path) -> dict[str, Path]:
    """One C FMU per role with exactly the role's variables and an empty doStep."""
    paths = {}
    for role in roles():
        variables = tuple(
            Var(v["name"], v["causality"], v["type"], v.get("unit"),
                v.get("start", False if v["type"] == "Boolean" else 0),
                v["description"])
            for v in load_role(role)["variables"])
        paths[role] = build_fmu(CFmu(f"trivial_{role}", variables,
                                     description=f"trivial {role}"), out)
    return paths


def trivial_scenario(folder: Path, fmus: dict[str, Path], stop: float) -> Scenario:
    """The trivial FMUs in all five roles, ``STEP`` everywhere, (nearly) no logging."""
    path = folder / "bench.yaml"
    path.write_text(yaml.safe_dump({
        "name": "bench", "stop_time": stop, "step_size": STEP, "noise": {"seed": 1},
        "components": {role: {"fmu": str(fmu)} for role, fmu in fmus.items()},
        "logging": {"interval": stop, "signals": ["monitor.upset_score"]}}, sort_keys=False))
    return load_scenario(path)


def builtin_scenario(stop: float) -> Scenario:
    """The built-in default scenario with every component at ``STEP``, (nearly) no logging."""
    return load_scenario("default", [f"stop_time={stop}", f"step_size={STEP}",
                                     f"components.wind.step_size={STEP}",
                                     f"logging.interval={stop}",
                                     "logging.signals=[monitor.upset_score]"])


def bench_master(scenario: Scenario, fmu_dir: Path | None,
                 repeat: int) -> tuple[float, int, str]:
    """Best wall time of ``System.run`` (set-up excluded), its FMU steps and its status.

    A run that stops early (status error) counts the base steps it completed.
    """
    system = System(scenario, fmu_dir)
    system.run(stop_time=min(scenario.stop_time, 1.0), seed=1)  # warm-up
    walls = []
    for _ in range(repeat):
        started = time.perf_counter()
        result = system.run(seed=1)
        walls.append(time.perf_counter() - started)
    wall = min(walls)
    steps = result.summary["steps"]
    every = [round(s.component.step_size / scenario.step_size) for s in system.slaves]
    return wall, sum(-(-steps // k) for k in every), (
        "ok" if result.summary["status"] == "ok" else f"error at step {steps}")


def bench_libcosim(fmus: dict[str, Path], stop: float,
                   repeat: int) -> tuple[float, int, str] | None:
    """Best wall time of libcosim stepping the FMUs, default wiring (None if not installed)."""
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimSlave import CosimLocalSlave
    except ImportError:
        return None
    log_output_level(CosimLogLevel.ERROR)
    walls = []
    for _ in range(repeat):
        execution = CosimExecution.from_step_size(step_size=round(STEP * 1e9))
        slaves = [CosimLocalSlave(str(fmus[role]), role) for role in roles()]
        index = {role: execution.add_local_slave(slave)
                 for role, slave in zip(roles(), slaves, strict=True)}
        refs = {role: {v.name.decode(): v.reference for v in execution.slave_variables(i)}
                for role, i in index.items()}
        connect = {"Real": execution.connect_real_variables,
                   "Integer": execution.connect_integer_variables,
                   "Boolean": execution.connect_boolean_variables}
        for role in roles():
            for var in role_variables(role, "input"):
                src_role, src_var = var["source"].split(".", 1)
                if src_role == "noise":
                    continue  # no slave produces the noise: those inputs keep their starts
                connect[var["type"]](index[src_role], refs[src_role][src_var], index[role],
                                     refs[role][var["name"]])
        started = time.perf_counter()
        ok = execution.simulate_until(target_time=round(stop * 1e9))
        walls.append(time.perf_counter() - started)
        assert ok, "libcosim simulation failed"
        assert abs(execution.status().current_time * 1e-9 - stop) < 1e-6
        del execution, slaves  # the execution first: it still uses the slaves
    return min(walls), round(stop / STEP) * len(roles()), "ok"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000, help=f"base steps of {STEP} s")
    parser.add_argument("--repeat", type=int, default=5, help="runs per row; the best counts")
    parser.add_argument("--python-steps", type=int, default=2000,
                        help="base steps for the built-in pythonfmu FMUs")
    args = parser.parse_args()
    if find_compiler() is None:
        print("no C compiler (cc or gcc) found: cannot build the trivial FMUs")
        return 1
    stop = args.steps * STEP
    table = []
    with tempfile.TemporaryDirectory(prefix="bench_master_") as tmp:
        folder = Path(tmp)
        fmus = trivial_fmus(folder / "fmus")
        scenario = trivial_scenario(folder, fmus, stop)
        ours = bench_master(scenario, None, args.repeat)
        assert ours[2] == "ok", ours
        table.append(("our master, trivial C FMUs", *ours))
        cosim = bench_libcosim(fmus, stop, args.repeat)
        if cosim is not None:
            table.append(("libcosim (libcosimpy), trivial C FMUs", *cosim))
        table.append(("our master, built-in pythonfmu FMUs",
                      *bench_master(builtin_scenario(args.python_steps * STEP), None,
                                   args.repeat)))
    print(f"{'run':40s} {'FMU-steps':>10s} {'wall s':>8s} {'us/FMU-step':>12s}  status")
    for name, wall, fmu_steps, status in table:
        print(f"{name:40s} {fmu_steps:10d} {wall:8.3f} {wall / fmu_steps * 1e6:12.2f}  {status}")
    if cosim is None:
        print("(libcosimpy is not installed: pip install libcosimpy)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
