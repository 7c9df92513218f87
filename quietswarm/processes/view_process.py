"""`swarm run --view`: the browser view of the run it starts. A `swarm view` process on the
world's own endpoint and prefix (on the locked bus with the run's observer credential), whose
page opens in the default browser ($BROWSER, Python's webbrowser) once it is served; it ends
with the run (the record replays it: swarm replay RECORD)."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import threading
import webbrowser
from pathlib import Path

READY_S = 20.0


class RunView:
    def __init__(self, endpoint: str, prefix: str, secure: Path | None = None, foxglove: int | None = None):
        args = [sys.executable, "-m", "quietswarm.cli", "view", "--connect", endpoint, "--prefix", prefix,
                "--port", "0", *(["--secure", str(secure)] if secure is not None else []),
                *(["--foxglove", str(foxglove)] if foxglove is not None else [])]
        self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True, start_new_session=True)
        self.url: str | None = None
        self._ready = threading.Event()
        threading.Thread(target=self._read, name="view-lines", daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:           # its lines on ours: the address, what it says
            print(line.rstrip("\n"), file=sys.stderr, flush=True)
            found = re.search(r"open (http://\S+/)", line)
            if found and self.url is None:
                self.url = found.group(1)
                self._ready.set()
        self._ready.set()

    def open_browser(self) -> str | None:
        """Wait for the page to be served and open it; returns its address (None: no view)."""
        self._ready.wait(READY_S)
        if self.url is not None:
            try:
                webbrowser.open(self.url)
            except Exception:       # no browser here: the address is printed above
                pass
        return self.url

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
