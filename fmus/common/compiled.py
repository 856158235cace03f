"""Compiled steps: a model's ``step(t, h)`` as a C function the master's kernel calls itself.

In process, the master's stepping kernel (``orchestrator/_stepper.c``) would call each
built-in model's Python ``step`` method, which calls the model's numba kernel: a
Python call and a numba dispatch (unboxing every argument) per component and step.
A model that offers ``compiled_step()`` hands the kernel instead

- the address of a numba ``cfunc`` of the signature :data:`SIGNATURE`,
  ``int64 step(float64 t, float64 h, float64 **arrays)``, which wraps the very kernel its
  ``step`` method calls on views (``numba.carray``) of ``arrays``, and
- the float64 arrays (C order) the function reads and writes, in its order;

so a step is a C call into machine code, with the same arithmetic bit for bit. The
function returns :data:`OK`, :data:`PYTHON` to have this step taken by the Python ``step``
instead (the SVM monitor's first step and steps off its sample grid), a positive status of
the model's own (its ``failure(status)`` says what went wrong, in the words its ``step``
raises), or
:data:`EXCEPTION` when the kernel raised (numba passes no message out of a ``cfunc``; with
``KITEGUARD_COMPILED_STEPS=0`` the master calls the Python ``step``, whose exception names
it). The ``cfunc`` is compiled (or loaded from numba's cache) on first use only, so an FMU,
which steps through Python, never builds it.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from typing import Any

from numba import cfunc, types

SIGNATURE = types.int64(types.float64, types.float64,
                        types.CPointer(types.CPointer(types.float64)))
OK = 0
EXCEPTION = -1
PYTHON = -2  # this step is the Python step's: the kernel calls it (orchestrator/_stepper.c)
SWITCH = "KITEGUARD_COMPILED_STEPS"  # "0": step every built-in model through Python


def enabled() -> bool:
    """Whether in-process slaves use compiled steps (``$KITEGUARD_COMPILED_STEPS`` not "0")."""
    return os.environ.get(SWITCH, "1") != "0"


def compiled(function: Callable[..., Any]) -> Callable[[], int]:
    """A lazily compiled ``cfunc`` of ``function(t, h, arrays)``: returns its address.

    ``function`` must catch every exception of the kernel it calls and return
    :data:`EXCEPTION` for it (a ``cfunc`` cannot raise).
    """
    @functools.cache
    def address() -> int:
        return int(cfunc(SIGNATURE, cache=True)(function).address)

    return address
