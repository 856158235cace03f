"""A plain model's role variables held in two float64 arrays, readable by name.

Every built-in model subclasses :class:`Ports` and names its role. The role
contract (``fmus/roles/<role>.json``) then fixes two arrays, allocated once:

- ``inputs``: the role's inputs, in contract order;
- ``outputs``: the role's outputs, in contract order.

``step(t, h)`` reads ``inputs`` and writes ``outputs``; nothing else crosses
the component boundary. A master copies its signal bus into ``inputs`` and
``outputs`` back with one indexed copy each, which is what makes in-process
stepping cheap. Integer and Boolean variables are stored as float64 (0.0 /
1.0 for Booleans), as they are on the master's bus.

For tests and for reading, every role variable is also an attribute of the
same name (``model.position_O_x``, ``model.wind_O_x = 3.0``), typed as the
contract says. Parameters stay plain attributes; models read them in
``initialize()``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .roles import role_variables

_CASTS = {"Real": float, "Integer": int, "Boolean": bool}


def _port(array: str, index: int, type_: str, description: str) -> property:
    cast = _CASTS[type_]

    def get(self: Ports) -> Any:
        return cast(getattr(self, array)[index])

    def set_(self: Ports, value: Any) -> None:
        getattr(self, array)[index] = value

    return property(get, set_, doc=description)


class Ports:
    """Base of a built-in model: the role's inputs and outputs as arrays and attributes."""

    ROLE: str = ""
    INPUTS: tuple[str, ...] = ()  # input names in contract order (set from the role)
    OUTPUTS: tuple[str, ...] = ()  # output names in contract order

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if not cls.ROLE or "INPUTS" in cls.__dict__:
            return
        inputs, outputs = role_variables(cls.ROLE, "input"), role_variables(cls.ROLE, "output")
        cls.INPUTS = tuple(v["name"] for v in inputs)
        cls.OUTPUTS = tuple(v["name"] for v in outputs)
        for array, variables in (("inputs", inputs), ("outputs", outputs)):
            for index, v in enumerate(variables):
                setattr(cls, v["name"], _port(array, index, v["type"], v["description"]))

    def __init__(self) -> None:
        self.inputs = np.zeros(len(self.INPUTS))
        self.outputs = np.zeros(len(self.OUTPUTS))

    @classmethod
    def input_index(cls, name: str) -> int:
        """Position of input ``name`` in ``inputs``."""
        return cls.INPUTS.index(name)

    @classmethod
    def output_index(cls, name: str) -> int:
        """Position of output ``name`` in ``outputs``."""
        return cls.OUTPUTS.index(name)
