"""Headless Chromium driven over the DevTools protocol on a pipe (--remote-debugging-pipe): no
WebDriver, no websocket client, no package beyond the standard library. Messages are JSON,
each ended by a NUL byte; Chromium reads them on its fd 3 and writes on its fd 4.

    with Chromium() as browser:
        page = browser.open("file:///tmp/r.html")
        page.evaluate("window.quietswarm.state()")
        page.screenshot()               # PNG bytes

Every script error (an exception the page did not catch, a console error) is kept in
``page.errors``; every request the page made in ``page.requests``.
"""

from __future__ import annotations

import base64
import fcntl
import itertools
import json
import os
import shutil
import subprocess
import tempfile
import threading
import time
from pathlib import Path

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


class BrowserError(RuntimeError):
    pass


class Chromium:
    def __init__(self, width: int = 1280, height: int = 1000, timeout_s: float = 30.0):
        if CHROMIUM is None:
            raise BrowserError("no chromium on PATH (apt-get install chromium)")
        self.timeout_s = timeout_s
        self._ids = itertools.count(1)
        self._replies: dict[int, dict] = {}
        self._events: list[dict] = []
        self._cond = threading.Condition()
        self._profile = tempfile.mkdtemp(prefix="qs-chromium-")
        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()

        def fds():          # the protocol's pipes must be the child's fds 3 and 4
            read, write = os.dup(to_child_r), os.dup(from_child_w)   # neither may be 3 or 4 now
            read, write = (fcntl.fcntl(fd, fcntl.F_DUPFD, 10) for fd in (read, write))
            os.dup2(read, 3)
            os.dup2(write, 4)
        self.proc = subprocess.Popen(
            [CHROMIUM, "--headless=new", "--remote-debugging-pipe", "--no-sandbox",
             "--disable-gpu", "--no-first-run", "--no-default-browser-check",
             "--disable-extensions", "--disable-background-networking", "--disable-sync",
             "--mute-audio", "--hide-scrollbars", f"--window-size={width},{height}",
             f"--user-data-dir={self._profile}", "about:blank"],
            preexec_fn=fds, pass_fds=(3, 4), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL, process_group=0)
        os.close(to_child_r)
        os.close(from_child_w)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        buffer = b""
        while True:
            try:
                chunk = os.read(self._from_child, 1 << 16)
            except OSError:
                chunk = b""
            if not chunk:
                with self._cond:
                    self._closed = True
                    self._cond.notify_all()
                return
            buffer += chunk
            while b"\0" in buffer:
                raw, buffer = buffer.split(b"\0", 1)
                message = json.loads(raw)
                with self._cond:
                    if "id" in message:
                        self._replies[message["id"]] = message
                    else:
                        self._events.append(message)
                    self._cond.notify_all()

    _closed = False

    def send(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        ident = next(self._ids)
        message = {"id": ident, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self._to_child, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + self.timeout_s
        with self._cond:
            while ident not in self._replies:
                if self._closed:
                    raise BrowserError(f"chromium ended while waiting for {method}")
                if not self._cond.wait(timeout=max(deadline - time.monotonic(), 0)):
                    raise BrowserError(f"no answer to {method} within {self.timeout_s} s")
            reply = self._replies.pop(ident)
        if "error" in reply:
            raise BrowserError(f"{method}: {reply['error']}")
        return reply.get("result", {})

    def events(self, session: str, method: str | None = None) -> list[dict]:
        with self._cond:
            return [e for e in self._events if e.get("sessionId") == session
                    and (method is None or e.get("method") == method)]

    def wait_event(self, session: str, method: str, timeout_s: float) -> dict:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                for e in self._events:
                    if e.get("sessionId") == session and e.get("method") == method:
                        return e
                if not self._cond.wait(timeout=max(deadline - time.monotonic(), 0)):
                    raise BrowserError(f"no {method} within {timeout_s} s")

    def open(self, url: str) -> Page:
        target = self.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.send(f"{domain}.enable", session=session)
        self.send("Page.navigate", {"url": url}, session=session)
        self.wait_event(session, "Page.loadEventFired", self.timeout_s)
        return Page(self, session)

    def close(self) -> None:
        try:
            self.send("Browser.close")
        except BrowserError:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, 9)
            self.proc.wait()
        for fd in (self._to_child, self._from_child):
            try:
                os.close(fd)
            except OSError:
                pass
        shutil.rmtree(self._profile, ignore_errors=True)

    def __enter__(self) -> Chromium:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Page:
    def __init__(self, browser: Chromium, session: str):
        self.browser = browser
        self.session = session

    def evaluate(self, expression: str):
        result = self.browser.send("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                                        "awaitPromise": True}, session=self.session)
        if "exceptionDetails" in result:
            raise BrowserError(f"{expression}: {result['exceptionDetails'].get('text')} "
                               f"{result['exceptionDetails'].get('exception', {}).get('description', '')}")
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout_s: float, what: str):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            value = self.evaluate(expression)
            if value:
                return value
            time.sleep(0.1)
        raise AssertionError(f"timed out after {timeout_s} s waiting for {what} ({expression})")

    def screenshot(self) -> bytes:
        data = self.browser.send("Page.captureScreenshot", {"format": "png"}, session=self.session)["data"]
        return base64.b64decode(data)

    @property
    def errors(self) -> list[str]:
        out = [e["params"]["exceptionDetails"].get("exception", {}).get("description")
               or e["params"]["exceptionDetails"].get("text", "")
               for e in self.browser.events(self.session, "Runtime.exceptionThrown")]
        out += [e["params"]["entry"]["text"] for e in self.browser.events(self.session, "Log.entryAdded")
                if e["params"]["entry"].get("level") == "error"]
        return out

    @property
    def requests(self) -> list[str]:
        return [e["params"]["request"]["url"]
                for e in self.browser.events(self.session, "Network.requestWillBeSent")]


def colours_in(png: bytes) -> tuple[int, float]:
    """(distinct colours, share of the most common one) of a PNG screenshot."""
    import io

    from PIL import Image
    image = Image.open(io.BytesIO(png)).convert("RGB")
    counts = image.getcolors(maxcolors=1 << 24)
    top = max(c for c, _ in counts)
    return len(counts), top / (image.width * image.height)


def file_url(path: Path) -> str:
    return Path(path).resolve().as_uri()
