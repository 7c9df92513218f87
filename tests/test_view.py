"""`swarm view`: one line when it cannot reach its endpoint, and it keeps trying until Ctrl-C;
against a real run it serves the page and streams the world's public state (real processes,
real Zenoh over loopback). The browser's side of it: tests/test_browser.py."""

from __future__ import annotations

import json
import re
import signal
import threading
import time
import urllib.request


from quietswarm.processes.ports import free_tcp_port
from tests.helpers import ROOT, run_swarm, wait_until

OPEN_FIELD = str(ROOT / "scenarios" / "open_field.toml")


class Lines:
    """A child's stderr, line by line, read on a thread (no read ever blocks the test)."""

    def __init__(self, stream):
        self.lines: list[str] = []
        threading.Thread(target=self._read, args=(stream,), daemon=True).start()

    def _read(self, stream) -> None:
        for raw in iter(stream.readline, b""):
            self.lines.append(raw.decode(errors="replace").rstrip("\n"))

    def matching(self, pattern: str) -> list[str]:
        return [line for line in self.lines if re.search(pattern, line)]


def start_view(procs, *args: str):
    proc = procs.start(["view", "--port", "0", *args])
    err = Lines(proc.stderr)
    line = wait_until(lambda: err.matching(r"open http://127\.0\.0\.1:\d+/"), 20, "the page's address")[0]
    url = re.search(r"(http://127\.0\.0\.1:\d+)/", line).group(1)
    return proc, err, url


def status(url: str) -> dict:
    with urllib.request.urlopen(f"{url}/status.json", timeout=5) as r:
        return json.loads(r.read())


def test_unreachable_endpoint_is_one_line_and_it_keeps_trying(procs):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    proc, err, url = start_view(procs, "--connect", endpoint)
    wait_until(lambda: err.matching("cannot reach"), 20, "the one-line failure")
    assert status(url)["text"].startswith(f"cannot reach {endpoint}")
    time.sleep(2 * 2.0 + 0.5)       # two more attempts (RETRY_S): still one line, still up
    said = err.matching("cannot reach")
    assert len(said) == 1 and endpoint in said[0] and "Ctrl-C" in said[0], err.lines
    assert proc.poll() is None
    with urllib.request.urlopen(url + "/", timeout=5) as r:
        page = r.read().decode()
    assert "EventSource" in page and "http://" not in page and "https://" not in page
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=15) == 0


def test_bad_flags_are_one_line(procs):
    done = run_swarm(["view", "--prefix", "a*b", "--port", "0"], timeout=30)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "prefix" in done.stderr


def read_events(url: str, want: set[str], timeout_s: float) -> dict[str, dict]:
    """The first event of each kind in `want` from the page's stream."""
    found: dict[str, dict] = {}
    deadline = time.monotonic() + timeout_s
    with urllib.request.urlopen(f"{url}/events", timeout=timeout_s) as stream:
        name = None
        while want - set(found) and time.monotonic() < deadline:
            line = stream.readline().decode().rstrip("\n")
            if line.startswith("event: "):
                name = line[7:]
            elif line.startswith("data: ") and name in want and name not in found:
                found[name] = json.loads(line[6:])
    return found


def test_streams_a_running_world(procs, tmp_path):
    port = free_tcp_port()
    prefix = f"viewtest{port}"
    world = procs.start(["run", OPEN_FIELD, "--steps", "400", "--listen", f"tcp/127.0.0.1:{port}",
                         "--prefix", prefix, "--record", str(tmp_path / "run.qsrec"), "--quiet"])
    _, err, url = start_view(procs, "--connect", f"tcp/127.0.0.1:{port}", "--prefix", prefix)
    wait_until(lambda: status(url)["periods"] > 0, 60, "periods streamed to the viewer")
    events = read_events(url, {"scene", "state", "status"}, 30)
    scene, state = events["scene"], events["state"]
    n = scene["n"]
    assert scene["name"] == "open_field" and scene["costs"] and scene["dt_s"] == 0.05
    assert state["n"] == n and len(state["pos"]) == 4 * -(-8 * n // 3)       # base64 of 2n float32
    assert state["fig"]["links"] >= n - 1 and events["status"]["connected"]
    assert state["run"] == scene["run"]
    world.send_signal(signal.SIGINT)
    world.wait(timeout=30)
    wait_until(lambda: err.matching("lost"), 30, "the viewer saying it lost the world")


def test_streams_a_locked_world_with_the_observer_credential(procs, tmp_path):
    """On the locked bus the view reads the state with DIR/observer.json5, and nothing else."""
    material = tmp_path / "material"
    assert run_swarm(["secure", "init", str(material)]).returncode == 0
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    world = procs.start(["run", OPEN_FIELD, "--steps", "400", "--listen", endpoint, "--secure", str(material),
                         "--record", str(tmp_path / "run.qsrec"), "--quiet"])
    _, err, url = start_view(procs, "--secure", str(material), "--connect", endpoint)
    wait_until(lambda: status(url)["periods"] > 0, 60, "periods streamed to the viewer")
    events = read_events(url, {"scene", "state"}, 30)
    assert events["state"]["n"] == events["scene"]["n"] == 6
    world.send_signal(signal.SIGINT)
    world.wait(timeout=30)
