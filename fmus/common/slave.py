"""Thin pythonfmu wrapper that exposes a plain model under a role contract.

A component's ``slave.py`` subclasses :class:`RoleSlave`, names its role and
its model class, and nothing else. The variables (names, causality, units,
descriptions) come from the role contract and the model's ``PARAMETERS``;
the model object holds their values as attributes of the same names.

The model interface (duck-typed, see ``fmus/*/model.py``):
``PARAMETERS`` (tuple of :class:`Parameter`), ``initialize()`` after the
parameters and initial inputs are set, ``step(t, h)`` to advance from ``t``
to ``t + h``. Errors are raised as exceptions; the slave turns them into an
FMI error status and a logger message.

Outputs are ``initial="approx"``: their start value is what they hold before
initialisation (kiteguard's master starts its bus from it), and read in
initialisation mode they are calculated by ``initialize()`` from the
parameters and inputs set so far, as a master that iterates the initial
values (libcosim) needs; ``fmi2ExitInitializationMode`` initialises once more
if anything was set since.
"""

from __future__ import annotations

from operator import attrgetter
from typing import Any
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

from .roles import load_role
from .units import BASE_UNITS

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
LOADER_MARK = "behind kiteguard's loader"  # ends generationTool (orchestrator/fmu_cache.py)


class RoleSlave(Fmi2Slave):
    """FMI 2.0 co-simulation slave filling ``role`` with a ``model_class``."""

    role: str = ""
    model_class: Any = None
    author = "kiteguard"
    license = "MIT"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        contract = load_role(self.role)
        self.description = f"kiteguard {self.role} component (role {self.role} "
        self.description += f"v{contract['version']}): {contract['description']}"
        self.version = contract["version"]
        self.model = self.model_class()
        self._failure = ""  # why initialisation failed, if it did
        self._initializing = False  # in initialisation mode
        self._stale = False  # set in initialisation mode since the model last initialised
        self._units: dict[str, str] = {}
        self._name_type: dict[int, tuple[str, str]] = {}  # value reference -> (name, type)
        self._getters: dict[tuple[int, ...], Any] = {}
        self._setters: dict[tuple[int, ...], Any] = {}
        for p in self.model_class.PARAMETERS:
            self._register(p.name, p.type, "parameter", p.unit, p.description)
        for v in contract["variables"]:
            description = v["description"]
            self._register(v["name"], v["type"], v["causality"], v.get("unit"), description)

    def _register(self, name: str, type_: str, causality: str, unit: str | None,
                  description: str) -> None:
        model = self.model
        kwargs: dict[str, Any] = {
            "causality": Fmi2Causality[causality],
            "description": description,
            "getter": lambda: getattr(model, name),
        }
        if causality == "output":
            kwargs["initial"] = Fmi2Initial.approx
        else:
            kwargs["setter"] = lambda value: setattr(model, name, value)
        if causality == "parameter":
            kwargs["variability"] = Fmi2Variability.fixed
        elif type_ != "Real":
            kwargs["variability"] = Fmi2Variability.discrete
        variable = _TYPES[type_](name, **kwargs)
        self.register_variable(variable)
        self._name_type[variable.value_reference] = (name, type_)
        if type_ == "Real":
            self._units[name] = unit or "1"

    # Fast value access: the master asks for the same value references every step. A
    # list of outputs (or of inputs) is one indexed copy of the model's array; anything
    # else (parameters) goes through the attributes.
    def _get(self, vrs: list[int], type_: str) -> list[Any]:
        if self._stale:
            self._initialize()
        key = tuple(vrs)
        getter = self._getters.get(key)
        if getter is None:
            names = [self._checked_name(vr, type_) for vr in vrs]
            getter = self._positions(names, self.model.OUTPUTS)
            if getter is None:
                getter = attrgetter(*names) if names else (lambda model: ())
            self._getters[key] = getter
        if isinstance(getter, np.ndarray):
            return self.model.outputs[getter].tolist()
        values = getter(self.model)
        return list(values) if len(vrs) != 1 else [values]

    def _set(self, vrs: list[int], values: list[Any], type_: str) -> None:
        self._stale = self._initializing
        key = tuple(vrs)
        setter = self._setters.get(key)
        if setter is None:
            names = [self._checked_name(vr, type_) for vr in vrs]
            setter = self._positions(names, self.model.INPUTS)
            if setter is None:
                setter = names
            self._setters[key] = setter
        model = self.model
        if isinstance(setter, np.ndarray):
            model.inputs[setter] = values
            return
        for name, value in zip(setter, values, strict=True):
            setattr(model, name, value)

    @staticmethod
    def _positions(names: list[str], ports: tuple[str, ...]) -> np.ndarray | None:
        """Positions of ``names`` in the model's inputs or outputs, if all are there."""
        if not names or not all(n in ports for n in names):
            return None
        return np.asarray([ports.index(n) for n in names], dtype=np.intp)

    def _checked_name(self, vr: int, type_: str) -> str:
        name, actual = self._name_type[vr]
        if actual != type_:
            raise TypeError(f"variable {name!r} (valueReference {vr}) is {actual}, not {type_}")
        return name

    def get_real(self, vrs: list[int]) -> list[float]:
        return self._get(vrs, "Real")

    def get_integer(self, vrs: list[int]) -> list[int]:
        return [int(v) for v in self._get(vrs, "Integer")]

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return [bool(v) for v in self._get(vrs, "Boolean")]

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        self._set(vrs, values, "Real")

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set(vrs, values, "Integer")

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set(vrs, values, "Boolean")

    # Model errors are logged with status error, which the FMU's loader turns into
    # fmi2Error (an exception reaching pythonfmu 0.7.0 would cost the instance, see
    # orchestrator/fmu_loader.c); a failed initialisation also makes every later step fail.
    def enter_initialization_mode(self) -> None:
        self._initializing = self._stale = True

    def _initialize(self) -> None:
        """The model's ``initialize()`` on the parameters and inputs set so far."""
        self._stale = False
        self._failure = ""
        try:
            self.model.initialize()
        except Exception as exc:
            self._failure = f"{self.role}: initialization failed: {exc}"
            self.log(self._failure, Fmi2Status.error)

    def exit_initialization_mode(self) -> None:
        if self._stale:
            self._initialize()
        elif self._failure:
            self.log(self._failure, Fmi2Status.error)
        self._initializing = False

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._failure:
            self.log(self._failure, Fmi2Status.error)
            return False
        try:
            self.model.step(current_time, step_size)
        except Exception as exc:
            self.log(f"{self.role} at t = {current_time:.6g} s: {exc}", Fmi2Status.error)
            return False
        return True

    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """Model description with ``UnitDefinitions`` and a unit on every Real."""
        root = super().to_xml(model_options or {})
        # The binary is kiteguard's loader in front of pythonfmu's (orchestrator/build.py).
        root.set("generationTool", f"{root.get('generationTool')} {LOADER_MARK}")
        unit_defs = Element("UnitDefinitions")
        for unit in sorted(set(self._units.values())):
            node = Element("Unit", {"name": unit})
            node.append(Element("BaseUnit", {k: str(e) for k, e in BASE_UNITS[unit].items()}))
            unit_defs.append(node)
        children = list(root)
        cosim = next(i for i, c in enumerate(children) if c.tag == "CoSimulation")
        root.insert(cosim + 1, unit_defs)
        structure = root.find("ModelStructure")
        outputs = structure.find("Outputs")
        if outputs is not None:  # the approx outputs are the unknowns of initialisation
            initial = SubElement(structure, "InitialUnknowns")
            for unknown in outputs:
                initial.append(Element("Unknown", {"index": unknown.get("index")}))
        bounds = {p.name: p for p in self.model_class.PARAMETERS}
        for sv in root.iter("ScalarVariable"):
            real = sv.find("Real")
            if real is not None:
                real.set("unit", self._units[sv.get("name")])
            parameter = bounds.get(sv.get("name"))
            typed = real if real is not None else sv.find("Integer")
            if parameter is not None and typed is not None:
                for key, bound in (("min", parameter.minimum), ("max", parameter.maximum)):
                    if bound is not None:
                        typed.set(key, f"{bound:.16g}" if real is not None else str(int(bound)))
        return root
