"""A child process that builds a model once and evaluates samples on request, under a time limit.

A simulation that hangs (a component that never returns from ``fmi2DoStep``)
cannot be interrupted inside its own process. So every evaluation runs in a
*sandbox*: a child process (``python -m kiteguard.analysis.runs.sandbox``) that
builds the model once (for the AWE system one
:class:`~kiteguard.orchestrator.master.System`, loaded once and reset per run)
and answers one request at a time. The parent waits at most the wall-time
limit; then it kills the child (the sample is a time-out) and the next request
gets a fresh sandbox. A child that dies (a segfault in an FMU) is noticed the
same way. Local workers and Dask workers both evaluate through sandboxes, so
both run the same code in the same kind of process and agree bit for bit.

Protocol, over two pipes (not stdin/stdout, which FMUs may write to):
length-prefixed pickles. The parent sends the model; the child builds it and
answers ``None`` or the build error; then each request is a sample, each
answer an :class:`~kiteguard.analysis.runs.outcomes.Outcome`. The child exits when
its request pipe closes or its parent process is gone (checked twice a
second), so a killed study leaves no process behind.
"""

from __future__ import annotations

import atexit
import math
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from .outcomes import ERROR, TIMEOUT, Outcome

BUILD_TIMEOUT = 900.0  # s: building a model (loading FMUs, compiling kernels) may take this long
_HEADER = struct.Struct("!Q")


class _Gone(Exception):
    """The other end of the pipe closed (the process died or exited)."""


class _Late(Exception):
    """No answer before the deadline."""


def _send(fd: int, obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(_HEADER.pack(len(data)) + data)
    while view:
        view = view[os.write(fd, view):]


def _read(fd: int, n: int, deadline: float | None) -> bytes:
    chunks, got = [], 0
    while got < n:
        if deadline is not None:
            wait = deadline - time.monotonic()
            if wait <= 0 or not select.select([fd], [], [], wait)[0]:
                raise _Late
        chunk = os.read(fd, n - got)
        if not chunk:
            raise _Gone
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def _recv(fd: int, deadline: float | None = None) -> Any:
    (size,) = _HEADER.unpack(_read(fd, _HEADER.size, deadline))
    return pickle.loads(_read(fd, size, deadline))


class Sandbox:
    """One child process holding one built model."""

    def __init__(self, model: Any) -> None:
        to_child, from_parent = os.pipe()
        to_parent, from_child = os.pipe()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "kiteguard.analysis.runs.sandbox", str(to_child),
             str(from_child)],
            pass_fds=(to_child, from_child), stdin=subprocess.DEVNULL)
        os.close(to_child)
        os.close(from_child)
        self._out, self._in = from_parent, to_parent
        self._built = False
        self.build_error: str | None = None
        _send(self._out, model)

    def evaluate(self, sample: Any, timeout: float | None) -> Outcome:
        """The sample's outcome; a time-out or a dead child kills this sandbox."""
        try:
            if not self._built:
                self.build_error = _recv(self._in, time.monotonic() + BUILD_TIMEOUT)
                self._built = True
            _send(self._out, sample)
            return _recv(self._in, None if timeout is None else time.monotonic() + timeout)
        except _Late:
            self.kill()
            if not self._built:
                return Outcome(math.nan, ERROR, f"model build took more than {BUILD_TIMEOUT} s")
            return Outcome(math.nan, TIMEOUT, f"wall-time limit of {timeout:g} s exceeded "
                                              f"(the worker was killed)")
        except (_Gone, BrokenPipeError):
            self.kill()
            return Outcome(math.nan, ERROR, f"worker process died (exit code "
                                            f"{self.proc.returncode})")

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None

    def kill(self) -> None:
        """Stop the child at once."""
        if self.alive:
            self.proc.kill()
        self.proc.wait()
        self._close_pipes()

    def close(self) -> None:
        """Let the child exit (its request pipe closes); kill it if it does not."""
        self._close_pipes()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.kill()

    def _close_pipes(self) -> None:
        for fd in (self._out, self._in):
            try:
                os.close(fd)
            except OSError:
                pass
        self._out = self._in = -1


class SandboxPool:
    """Idle sandboxes per model in this process; a request takes one or starts one."""

    def __init__(self) -> None:
        self._idle: dict[Any, list[Sandbox]] = {}
        self._lock = threading.Lock()

    def start(self, model: Any, n: int) -> None:
        """Start ``n`` more sandboxes now, so they build their models in parallel."""
        boxes = [Sandbox(model) for _ in range(n)]
        with self._lock:
            self._idle.setdefault(model, []).extend(boxes)

    def evaluate(self, model: Any, sample: Any, timeout: float | None) -> Outcome:
        """Evaluate ``sample`` in an idle sandbox of ``model`` (started if none is idle)."""
        with self._lock:
            idle = self._idle.setdefault(model, [])
            box = idle.pop() if idle else None
        if box is not None and not box.alive:  # died while idle: not this sample's fault
            box.kill()
            box = None
        if box is None:
            box = Sandbox(model)
        outcome = box.evaluate(sample, timeout)
        if box.alive:
            with self._lock:
                self._idle[model].append(box)
        return outcome

    def close(self, model: Any) -> None:
        """Stop the idle sandboxes of ``model``."""
        with self._lock:
            boxes = self._idle.pop(model, [])
        for box in boxes:
            box.close()

    def close_all(self) -> None:
        """Stop every idle sandbox (at exit: a Dask worker's pool has no one to close it)."""
        with self._lock:
            models = list(self._idle)
        for model in models:
            self.close(model)


POOL = SandboxPool()
"""This process's sandboxes (a Dask worker keeps its own between tasks)."""
atexit.register(POOL.close_all)


def evaluate(model: Any, sample: Any, timeout: float | None) -> Outcome:
    """Evaluate one sample in one of this process's sandboxes (what a Dask task runs)."""
    return POOL.evaluate(model, sample, timeout)


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:
            os._exit(1)


def _serve(requests: int, answers: int) -> None:
    """The child's loop: build the model, then answer one sample at a time."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()
    try:
        model = _recv(requests)
    except _Gone:
        return
    fn: Callable[[Any], Outcome] | None = None
    try:
        fn = model.build()
        error = None
    except Exception as exc:
        error = f"model build failed: {type(exc).__name__}: {exc}"
    _send(answers, error)
    while True:
        try:
            sample = _recv(requests)
        except _Gone:
            return
        if fn is None:
            outcome = Outcome(math.nan, ERROR, error)
        else:
            try:
                outcome = fn(sample)
            except Exception as exc:
                outcome = Outcome(math.nan, ERROR, f"{type(exc).__name__}: {exc}")
        try:
            _send(answers, outcome)
        except BrokenPipeError:
            return


if __name__ == "__main__":
    _serve(int(sys.argv[1]), int(sys.argv[2]))
