"""FMUs extracted and instantiated once per process, reused across runs.

Extracting an archive and instantiating its Python slave per run would
dominate short runs. So each FMU file gets one live instance, which every
:class:`System` that uses it shares; a run starts with ``fmi2Reset`` when
the instance has run before.

An FMU is extracted to ``<cache_dir()>/extracted/<content hash>``, the same
folder in every process, so the models' compiled numba kernels, cached per
source path (:mod:`kiteguard.fmus.numba_cache`), are compiled once per FMU
rather than once per process.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import os
import shutil
import tempfile
from ctypes import c_size_t, c_void_p
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy

from kiteguard.fmus.common.slave import LOADER_MARK

_LIBC = ctypes.CDLL(None)
_LIBC.calloc.restype = c_void_p
_LIBC.calloc.argtypes = [c_size_t, c_size_t]
_LIBC.free.argtypes = [c_void_p]
_MAX_MESSAGES = 20
_FMI_ERROR = 3


@dataclass
class LiveFMU:
    """An extracted, instantiated FMU and the messages its logger received."""

    description: Any
    folder: str
    slave: FMU2Slave
    messages: list[str] = field(default_factory=list)
    errors: int = 0  # messages logged with status fmi2Error or worse
    used: bool = False  # has run since instantiation: reset before the next run
    callbacks: Any = None


_LIVE: dict[tuple[str, int, int], LiveFMU] = {}


def _key(path: Path) -> tuple[str, int, int]:
    stat = path.stat()
    return (str(path.resolve()), stat.st_mtime_ns, stat.st_size)


def live_fmu(path: Path, instance_name: str) -> LiveFMU:
    """The process's live instance of the FMU at ``path`` (created on first use)."""
    key = _key(path)
    if key in _LIVE:
        return _LIVE[key]
    md = read_model_description(str(path), validate=False)
    folder = extracted(path)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                      modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=instance_name)
    live = LiveFMU(md, folder, slave)
    # FMI messages are printf formats with arguments, which a ctypes callback cannot read:
    # fmpy's C proxy formats them first (one proxy per process: the last FMU's logger gets
    # every message). pythonfmu passes its text as the format itself, so a '%' in it must
    # not be formatted: no proxy there; the built-in FMUs' loader doubles each '%'.
    tool = md.generationTool or ""
    loader = tool.endswith(LOADER_MARK)

    def logger(env, name, status, category, message):  # noqa: ANN001 (C callback)
        text = message.decode("utf-8", "replace") if message else ""
        live.messages.append(text.replace("%%", "%") if loader else text)
        live.errors += status >= _FMI_ERROR
        del live.messages[:-_MAX_MESSAGES]

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_LIBC.calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_LIBC.free)
    if "PythonFMU" not in tool:
        addLoggerProxy(ctypes.byref(callbacks))
    live.callbacks = callbacks  # the FMU keeps a pointer: keep it alive with the instance
    slave.instantiate(callbacks=callbacks, loggingOn=True)
    _LIVE[key] = live
    return live


def extracted(path: Path) -> str:
    """The FMU's extraction folder in the cache, extracted first if it is not there."""
    from .build import cache_dir

    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    folder = cache_dir() / "extracted" / digest
    if not folder.is_dir():
        folder.parent.mkdir(parents=True, exist_ok=True)
        scratch = tempfile.mkdtemp(prefix=f".{digest}-", dir=folder.parent)
        extract(str(path), scratch)
        try:
            os.rename(scratch, folder)  # atomic: a concurrent process may have won
        except OSError:
            shutil.rmtree(scratch, ignore_errors=True)
    return str(folder)


@atexit.register
def _cleanup() -> None:
    """Release pythonfmu's interpreter state while Python is alive.

    Left to the C runtime's exit, a pythonfmu 0.7.0 binary destroys its static
    interpreter-state pointer before its unload hook (``finalizePythonInterpreter``)
    resets it: a use after free that corrupts the heap (``corrupted double-linked
    list``, exit code 134, in about one exit in ten). Calling the hook here, while
    everything is alive, leaves nothing for the late calls to free.
    """
    for live in _LIVE.values():
        finalize = getattr(live.slave.dll, "finalizePythonInterpreter", None)
        if finalize is not None:
            finalize.restype = None
            finalize()
    _LIVE.clear()
