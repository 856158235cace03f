"""A page loaded in headless Chromium, inspected over the DevTools protocol on a pipe.

``chromium --remote-debugging-pipe`` reads protocol commands from file descriptor 3 and
writes replies and events to descriptor 4, each a JSON message ended by a NUL byte: the
standard library is enough for a client (no websocket, no playwright). :func:`load`
opens a file in a fresh browser, waits for its load event, evaluates JavaScript
expressions in it, collects console errors, exceptions and failed loads, and takes a
full-page screenshot.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

TIMEOUT = 60.0  # s for the browser to start and load a page


def chromium() -> str | None:
    """The Chromium executable on PATH, or None."""
    return next((p for name in ("chromium", "chromium-browser", "google-chrome")
                 if (p := shutil.which(name))), None)


@dataclass
class Page:
    """What the browser reported about one loaded page."""

    values: dict[str, Any]
    errors: list[str] = field(default_factory=list)
    screenshot: bytes = b""


class _Pipe:
    """Request/response over the browser's pipe; events are kept in ``events``."""

    def __init__(self, to_browser: int, from_browser: int) -> None:
        self.to_browser, self.from_browser = to_browser, from_browser
        self.buffer, self.events, self.next_id = b"", [], 0

    def _read(self, deadline: float) -> dict[str, Any]:
        while b"\0" not in self.buffer:
            if time.monotonic() > deadline:
                raise TimeoutError("chromium did not answer in time")
            chunk = os.read(self.from_browser, 1 << 16)
            if not chunk:
                raise ConnectionError("chromium closed the pipe")
            self.buffer += chunk
        message, self.buffer = self.buffer.split(b"\0", 1)
        return json.loads(message)

    def send(self, method: str, session: str | None = None, **params: Any) -> dict[str, Any]:
        self.next_id += 1
        message = {"id": self.next_id, "method": method, "params": params}
        if session:
            message["sessionId"] = session
        os.write(self.to_browser, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + TIMEOUT
        while True:
            reply = self._read(deadline)
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]
            self.events.append(reply)

    def wait_for(self, method: str) -> dict[str, Any]:
        deadline = time.monotonic() + TIMEOUT
        for event in self.events:
            if event.get("method") == method:
                return event
        while True:
            event = self._read(deadline)
            self.events.append(event)
            if event.get("method") == method:
                return event


def _errors(events: list[dict[str, Any]]) -> list[str]:
    """Console errors, uncaught exceptions and failed loads among the page's events."""
    out = []
    for e in events:
        method, params = e.get("method"), e.get("params", {})
        if method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
            out.append("console: " + " ".join(str(a.get("value", a.get("description")))
                                              for a in params.get("args", [])))
        elif method == "Runtime.exceptionThrown":
            out.append("exception: " + params["exceptionDetails"].get("text", ""))
        elif method == "Log.entryAdded" and params["entry"].get("level") == "error":
            out.append(f"log ({params['entry'].get('source')}): {params['entry'].get('text')}")
        elif method == "Network.loadingFailed":
            out.append(f"load failed: {params.get('errorText')}")
    return out


def load(html_file: Path, expressions: dict[str, str], width: int = 1366,
         height: int = 768) -> Page:
    """Open ``html_file`` in a ``width`` x ``height`` window; evaluate each expression.

    Returns the expressions' values (JSON-serialisable results), the errors the page
    raised and a PNG screenshot of the whole page.
    """
    exe = chromium()
    if exe is None:
        raise FileNotFoundError("no chromium on PATH")
    to_r, to_w = os.pipe()
    from_r, from_w = os.pipe()
    profile = tempfile.mkdtemp(prefix="kiteguard-chromium-")
    args = [exe, "--headless", "--remote-debugging-pipe", f"--user-data-dir={profile}",
            "--no-first-run", "--no-default-browser-check", "--disable-gpu",
            "--disable-extensions", "--disable-background-networking", "about:blank"]
    if os.geteuid() == 0:
        args.insert(1, "--no-sandbox")  # Chromium refuses to run as root with its sandbox

    def descriptors_3_and_4() -> None:
        """In the child: its ends of the pipes as 3 and 4, via copies above both."""
        read, write = (fcntl.fcntl(fd, fcntl.F_DUPFD, 10) for fd in (to_r, from_w))
        os.dup2(read, 3)
        os.dup2(write, 4)

    proc = subprocess.Popen(args, pass_fds=(3, 4), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, preexec_fn=descriptors_3_and_4)
    os.close(to_r)
    os.close(from_w)
    pipe = _Pipe(to_w, from_r)
    try:
        target = pipe.send("Target.createTarget", url="about:blank")["targetId"]
        session = pipe.send("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network"):
            pipe.send(f"{domain}.enable", session)
        pipe.send("Emulation.setDeviceMetricsOverride", session, width=width, height=height,
                  deviceScaleFactor=1, mobile=False)
        pipe.send("Page.navigate", session, url=html_file.resolve().as_uri())
        pipe.wait_for("Page.loadEventFired")
        values = {}
        for name, expression in expressions.items():
            result = pipe.send("Runtime.evaluate", session, expression=expression,
                               returnByValue=True, awaitPromise=True)
            if "exceptionDetails" in result:
                raise RuntimeError(f"{name}: {result['exceptionDetails'].get('text')}")
            values[name] = result["result"].get("value")
        shot = pipe.send("Page.captureScreenshot", session, format="png",
                         captureBeyondViewport=True)
        page = Page(values, _errors(pipe.events), base64.b64decode(shot["data"]))
        pipe.send("Browser.close")
        return page
    finally:
        os.close(to_w)
        os.close(from_r)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        shutil.rmtree(profile, ignore_errors=True)
