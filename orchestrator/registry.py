"""The roles and their built-in components, found from the role contracts alone.

A role is one contract file ``fmus/roles/<role>.json`` (its ``order`` key places it
in the default stepping order) and, for a built-in component, one folder
``fmus/<role>/`` whose ``slave.py`` holds one :class:`RoleSlave` subclass naming its
model class. The build, the scenario schema's role list, the default stepping order
and the in-process slaves all come from here, so a sixth role is one folder and one
JSON file.
"""

from __future__ import annotations

import importlib
from functools import cache

from kiteguard.fmus.common.roles import load_role, role_names
from kiteguard.fmus.common.slave import RoleSlave


@cache
def roles() -> tuple[str, ...]:
    """Every role, in the default stepping order of the contracts' ``order`` keys."""
    return tuple(sorted(role_names(), key=lambda role: load_role(role)["order"]))


@cache
def builtin_slave_class(role: str) -> type[RoleSlave]:
    """The pythonfmu slave class of the built-in component of ``role``."""
    module = importlib.import_module(f"kiteguard.fmus.{role}.slave")
    found = [c for c in vars(module).values() if isinstance(c, type)
             and issubclass(c, RoleSlave) and c is not RoleSlave and c.role == role]
    if len(found) != 1:
        raise LookupError(f"fmus/{role}/slave.py must define one RoleSlave for role {role!r}, "
                          f"found {len(found)}")
    return found[0]


def builtin_model_class(role: str) -> type:
    """The plain model class of the built-in component of ``role``."""
    return builtin_slave_class(role).model_class
