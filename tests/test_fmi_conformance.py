"""FMI 2.0 conformance of the built-in FMUs, as a compliance checker walks them: the model
description (causality/variability/initial, start values, units, initial unknowns) and the
status behaviour (errors, calls after an error, reset, several instances, instantiate and
free again), through the FMI functions themselves."""

from __future__ import annotations

import ctypes
import math
from ctypes import byref, c_char_p, c_double, c_int, c_uint, c_void_p
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from kiteguard.orchestrator.build import fmu_path
from kiteguard.orchestrator.fmu_cache import extracted
from kiteguard.orchestrator.registry import builtin_model_class, roles

OK, ERROR = 0, 3
# FMI 2.0, table of causality x variability -> the initial attributes allowed
LEGAL = {("parameter", "fixed"): {"exact"}, ("parameter", "tunable"): {"exact"},
         ("input", "continuous"): {None}, ("input", "discrete"): {None},
         ("output", "continuous"): {"calculated", "exact", "approx"},
         ("output", "discrete"): {"calculated", "exact", "approx"}}


@pytest.mark.parametrize("role", roles())
def test_model_description_follows_the_fmi_2_rules(fmu_dir: Path, role: str) -> None:
    md = read_model_description(str(fmu_path(role, fmu_dir)))
    units = {u.name for u in md.unitDefinitions}
    index = {v.name: i + 1 for i, v in enumerate(md.modelVariables)}
    for v in md.modelVariables:
        initial = None if v.causality == "input" else v.initial
        assert initial in LEGAL[(v.causality, v.variability)], v.name
        if v.causality in ("input", "parameter") or v.initial in ("exact", "approx"):
            assert v.start is not None, v.name
        if v.type == "Real":
            assert v.unit in units, v.name
    outputs = [index[v.name] for v in md.modelVariables if v.causality == "output"]
    assert [index[u.variable.name] for u in md.outputs] == outputs
    assert [index[u.variable.name] for u in md.initialUnknowns] == outputs  # all approx


class Raw:
    """An FMU's instances through its raw FMI functions, with the status of every call."""

    def __init__(self, path: Path) -> None:
        self.md = read_model_description(str(path))
        self.folder = extracted(path)
        self.dll = FMU2Slave(guid=self.md.guid, unzipDirectory=self.folder,
                             modelIdentifier=self.md.coSimulation.modelIdentifier).dll
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._log)

    def _log(self, env, name, status, category, message) -> None:  # noqa: ANN001 (callback)
        self.messages.append((status, message.decode().replace("%%", "%")))

    def instantiate(self, name: str = "x", logging: bool = False) -> c_void_p:
        f = self.dll.fmi2Instantiate
        f.restype = c_void_p
        uri = Path(self.folder, "resources").as_uri().encode()
        c = f(name.encode(), c_int(1), self.md.guid.encode(), uri, byref(self.callbacks),
              c_int(0), c_int(logging))
        assert c
        return c_void_p(c)

    def call(self, function: str, c: c_void_p, *args) -> int:  # noqa: ANN002
        return getattr(self.dll, f"fmi2{function}")(c, *args)

    def initialize(self, c: c_void_p, **reals: float) -> list[int]:
        statuses = [self.call("SetupExperiment", c, c_int(0), c_double(0), c_double(0),
                              c_int(0), c_double(0)),
                    self.call("EnterInitializationMode", c)]
        for name, value in reals.items():
            statuses.append(self.set_real(c, name, value))
        return statuses + [self.call("ExitInitializationMode", c)]

    def set_real(self, c: c_void_p, name: str, value: float) -> int:
        return self.call("SetReal", c, (c_uint * 1)(self.vr[name]), ctypes.c_size_t(1),
                         (c_double * 1)(value))

    def get_real(self, c: c_void_p, names: list[str]) -> tuple[int, list[float]]:
        values = (c_double * len(names))()
        status = self.call("GetReal", c, (c_uint * len(names))(*[self.vr[n] for n in names]),
                           ctypes.c_size_t(len(names)), values)
        return status, list(values)

    def step(self, c: c_void_p, t: float, h: float = 0.01) -> int:
        return self.call("DoStep", c, c_double(t), c_double(h), c_int(1))

    def outputs(self) -> list[str]:
        return [v.name for v in self.md.modelVariables
                if v.causality == "output" and v.type == "Real"]


@pytest.mark.parametrize("role", roles())
def test_instances_side_by_side_and_again_after_free(fmu_dir: Path, role: str) -> None:
    """pythonfmu's README issue "a second fmi2Instantiate hangs": two live instances of one
    FMU run alike, and after both are freed a third one does too."""
    fmu = Raw(fmu_path(role, fmu_dir))
    first, second = fmu.instantiate("a"), fmu.instantiate("b")
    results = []
    for c in (first, second):
        assert fmu.initialize(c) == [OK] * 3
        assert [fmu.step(c, 0.01 * i) for i in range(3)] == [OK] * 3
        results.append(fmu.get_real(c, fmu.outputs()))
    assert results[0] == results[1] and results[0][0] == OK
    assert all(math.isfinite(x) for x in results[0][1])
    for c in (first, second):
        assert fmu.call("Terminate", c) == OK
        fmu.call("FreeInstance", c)
    third = fmu.instantiate("c")
    assert fmu.initialize(third) == [OK] * 3 and fmu.step(third, 0.0) == OK
    fmu.call("FreeInstance", third)


@pytest.mark.parametrize("role", roles())
def test_a_python_exception_costs_no_memory_and_reset_recovers(fmu_dir: Path,
                                                               role: str) -> None:
    """pythonfmu's README issue "exceptions free the slave": fmi2GetString on a Real makes
    the slave raise; the call is fmi2Error, the instance refuses every call but reset and
    free, and fmi2Reset gives a working one (outputs as from a fresh instance)."""
    fmu = Raw(fmu_path(role, fmu_dir))
    c = fmu.instantiate()
    assert fmu.initialize(c) == [OK] * 3 and fmu.step(c, 0.0) == OK
    fresh = fmu.get_real(c, fmu.outputs())
    text = (c_char_p * 1)()
    real = next(v.valueReference for v in fmu.md.modelVariables if v.type == "Real")
    assert fmu.call("GetString", c, (c_uint * 1)(real), ctypes.c_size_t(1), text) == ERROR
    assert fmu.step(c, 0.01) == ERROR and fmu.get_real(c, fmu.outputs())[0] == ERROR
    assert "discarded after a Python exception" in fmu.messages[-1][1]
    assert fmu.call("Reset", c) == OK
    assert fmu.initialize(c) == [OK] * 3 and fmu.step(c, 0.0) == OK
    assert fmu.get_real(c, fmu.outputs()) == fresh
    fmu.call("FreeInstance", c)


def test_a_model_error_is_fmi2error_reported_with_logging_off(fmu_dir: Path) -> None:
    """The aircraft below the ground: the model's words reach the logger although logging
    is off, the step is fmi2Error (pythonfmu says fmi2Discard), further steps are refused
    and after fmi2Reset it runs again."""
    fmu = Raw(fmu_path("aircraft", fmu_dir))
    c = fmu.instantiate(logging=False)
    assert fmu.initialize(c, position0_O_z=-0.01, velocity0_O_z=5.0) == [OK] * 5
    statuses = [fmu.step(c, 0.01 * i) for i in range(20)]
    failed = statuses.index(ERROR)
    assert statuses[:failed] == [OK] * failed and set(statuses[failed:]) == {ERROR}
    assert any(s == ERROR and "below the ground" in m for s, m in fmu.messages)
    assert "refused: an earlier call returned fmi2Error" in fmu.messages[-1][1]
    assert fmu.get_real(c, ["position_O_z"])[0] == OK  # values stay readable
    assert fmu.call("Reset", c) == OK
    assert fmu.initialize(c) == [OK] * 3 and fmu.step(c, 0.0) == OK
    fmu.call("FreeInstance", c)


def test_outputs_are_calculated_in_initialisation_mode(fmu_dir: Path) -> None:
    """initial="approx": before initialisation an output holds its start value; read in
    initialisation mode it follows the parameters set so far."""
    fmu = Raw(fmu_path("wind", fmu_dir))
    c = fmu.instantiate()
    start = next(float(v.start) for v in fmu.md.modelVariables if v.name == "shear_speed_ref")
    assert fmu.get_real(c, ["shear_speed_ref"]) == (OK, [start])
    fmu.call("SetupExperiment", c, c_int(0), c_double(0), c_double(0), c_int(0), c_double(0))
    assert fmu.call("EnterInitializationMode", c) == OK
    assert fmu.set_real(c, "speed_ref", 5.0) == OK
    assert fmu.get_real(c, ["shear_speed_ref"]) == (OK, [5.0])
    assert fmu.set_real(c, "speed_ref", 6.0) == OK
    assert fmu.call("ExitInitializationMode", c) == OK
    assert fmu.get_real(c, ["shear_speed_ref"]) == (OK, [6.0])
    fmu.call("FreeInstance", c)


@pytest.mark.parametrize("role", roles())
def test_initialising_again_changes_nothing(role: str) -> None:
    """A master may read outputs in initialisation mode any number of times: the models'
    initialize() gives the same state and outputs however often it runs."""
    once, twice = builtin_model_class(role)(), builtin_model_class(role)()
    once.initialize()
    twice.initialize()
    twice.initialize()
    arrays = [k for k, v in vars(once).items() if isinstance(v, np.ndarray)]
    assert arrays
    for k in arrays:
        np.testing.assert_array_equal(getattr(once, k), getattr(twice, k), err_msg=k)
