"""`swarm view`: a running world, live, in any browser that can reach this process.

Two halves on two threads. The observer opens a Zenoh session and subscribes to one exact key,
``{prefix}/state`` (on a locked bus the only key an observer may read; no wildcard, which a
deny-by-default access list refuses), decodes every message as swarm_contract/state.py says
(a malformed one is counted and dropped) and keeps the newest periods in a ``Feed``. The page
server serves the page (the replay's, fed differently: assets/live.js) and streams the feed to
it as Server-Sent Events.

Why Server-Sent Events on the standard library's http.server: the data flows one way, server to
page, which is all SSE does; the browser's EventSource reconnects by itself when the viewer
restarts; it is plain HTTP, so it crosses the same proxies and tunnels a page does; and it needs
no package (a websocket server would, for nothing this page uses).

A slow page never slows the observer: each page is sent the periods it has not had, and one
that falls more than MAX_BEHIND periods behind skips to the newest.
"""

from __future__ import annotations

import base64
import json
import signal
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import numpy as np

from quietswarm.analysis.frames import period_figures
from quietswarm.analysis.plots import _xy      # the x-y plane, as swarm plot draws it
from quietswarm.web.page import inline_json, render
from swarm_contract.errors import BadInput
from swarm_runtime.drop_counter import DropCounter
from swarm_contract.keys import Keys
from swarm_contract.event_words import event_sentence
from swarm_contract.state import End, Events, Scene, State, decode_observation
from swarm_contract.wire import WireError
from swarm_runtime.zenoh_session import ZenohArgs, close_session, open_session

SCRIPTS = ["core.js", "app.js", "live.js"]
BACKLOG = 600           # periods a newly opened page is sent at once
MAX_BEHIND = 50         # a page further behind than this skips to the newest period
RETRY_S = 2.0           # between attempts to reach the endpoint
LOST_AFTER_S = 3.0      # no router (or peer) for this long: the session is opened anew


def _b64(array: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(array, dtype=dtype).tobytes()).decode("ascii")



def scene_event(m: Scene) -> dict:
    return {"run": m.run, "name": m.name, "n": m.n, "dim": m.dim, "leader": m.leader,
            "dt_s": m.dt_s, "steps_planned": m.steps, "mode": m.mode,
            "robot_diameter": m.robot_diameter,
            "walls": m.walls.reshape(-1, 4).astype(float).round(4).tolist(),
            "waypoints": _xy(m.waypoints.astype(float)).round(4).tolist() if len(m.waypoints) else [],
            "costs": list(m.costs), "kinds": list(m.kinds)}


def state_event(m: State) -> dict:
    """A period for the page: arrays as base64 little-endian, the strip's figures computed here
    exactly as the replay computes them (quietswarm.analysis.frames.period_figures)."""
    latency = m.latency_s.astype(float)
    figures = period_figures(len(m.links), m.applied, m.held, latency)
    if m.step == 0:
        figures["applied_share"] = None         # nothing was commanded yet (as in the replay)
    return {"run": m.run, "step": m.step, "t_s": m.t_s, "n": m.n,
            "pos": _b64(_xy(m.positions), "<f4"), "pairs": _b64(m.links, "<u2"),
            "applied": _b64(m.applied, "u1"), "held": _b64(m.held, "u1"),
            "modes": _b64(m.modes, "u1"), "lat": _b64(latency, "<f4"),
            "fig": figures,
            "refused": m.refused, "timing": m.timing}


@dataclass
class Feed:
    """What the observer has heard, for the pages: the scene, the newest periods, a status."""
    endpoint: str
    scene: str | None = None                    # the scene event's JSON
    periods: deque = field(default_factory=lambda: deque(maxlen=BACKLOG))   # (seq, JSON)
    seq: int = 0                                # of the newest period
    status: dict = field(default_factory=dict)
    status_seq: int = 0
    run: str | None = None
    events: deque = field(default_factory=lambda: deque(maxlen=BACKLOG))    # (seq, JSON): joins, leaves, faults
    event_seq: int = 0
    cond: threading.Condition = field(default_factory=threading.Condition)

    def set_status(self, text: str, cls: str, connected: bool) -> None:
        with self.cond:
            status = {"text": text, "cls": cls, "connected": connected, "endpoint": self.endpoint}
            if status == self.status:
                return
            self.status = status
            self.status_seq += 1
            self.cond.notify_all()

    def heard(self, message) -> None:
        with self.cond:
            if isinstance(message, Scene):
                if message.run != self.run:         # a new run: the old periods are not its
                    self.run = message.run
                    self.periods.clear()
                    self.events.clear()
                self.scene = inline_json(scene_event(message))
            elif isinstance(message, State):
                if message.run != self.run:
                    return                          # its scene comes within a second
                self.seq += 1
                self.periods.append((self.seq, inline_json(state_event(message))))
            elif isinstance(message, Events) and message.run == self.run:
                self.event_seq += 1
                self.events.append((self.event_seq, inline_json([
                    {"step": message.step, "type": e.type, "kind": e.kind, "slot": e.slot if e.slot >= 0 else None,
                     "detail": e.detail, "text": event_sentence(message.step, e.type, e.kind, e.slot, e.detail)}
                    for e in message.events])))
            elif isinstance(message, End) and message.run == self.run:
                self.seq += 1
                self.periods.append((self.seq, inline_json({"end": True, "step": message.step,
                                                            "reason": message.reason})))
            self.cond.notify_all()


class Observer:
    """The Zenoh half: connect (again and again until it works), subscribe, watch the link."""

    NAME = "swarm view"     # the tool its lines speak for (swarm ros2 observes the same way)

    def __init__(self, zargs: ZenohArgs, keys: Keys, feed: Feed, say=print, also=None):
        self.zargs, self.keys, self.feed, self.say = zargs, keys, feed, say
        self.also = also                # a second listener (the Foxglove server), or None
        self.drops = DropCounter(self.NAME)
        self.stopping = threading.Event()

    def _on_sample(self, sample) -> None:
        try:
            message = decode_observation(sample.payload.to_bytes())
        except WireError as exc:
            self.drops.drop(exc.kind, f"on {self.keys.state}: {exc}")
            return
        self.feed.heard(message)
        if self.also is not None:
            self.also.heard(message)

    def run(self) -> None:
        where = self.feed.endpoint
        said_unreachable = False
        while not self.stopping.is_set():
            try:
                session = open_session(self.zargs)
            except (ConnectionError, ValueError) as exc:
                if not said_unreachable:    # one line, then quiet retries
                    self.say(f"{self.NAME}: cannot reach {where} ({_short(exc)}); retrying every "
                             f"{RETRY_S:g} s until Ctrl-C")
                    said_unreachable = True
                self.feed.set_status(f"cannot reach {where}: retrying every {RETRY_S:g} s", "bad", False)
                self.stopping.wait(RETRY_S)
                continue
            said_unreachable = False
            try:
                self._watch(session)
            finally:
                close_session(session, 3.0)

    def run_until_stopped(self) -> None:
        """run() until Ctrl-C or SIGTERM (which ends it as Ctrl-C does); stopping is set after."""
        signal.signal(signal.SIGTERM, _interrupt)
        try:
            self.run()
        except KeyboardInterrupt:
            pass
        finally:
            self.stopping.set()

    def _watch(self, session) -> None:
        where = self.feed.endpoint
        subscriber = session.declare_subscriber(self.keys.state, self._on_sample)
        self.say(f"{self.NAME}: connected to {where}, reading {self.keys.state}")
        self.feed.set_status(f"connected to {where}", "ok", True)
        alone_since = None
        try:
            while not self.stopping.wait(0.5):
                info = session.info
                linked = bool(info.routers_zid() or info.peers_zid())
                if linked:
                    alone_since = None
                    continue
                alone_since = alone_since or time.monotonic()
                self.feed.set_status(f"lost {where}: reconnecting", "bad", False)
                if time.monotonic() - alone_since >= LOST_AFTER_S:
                    self.say(f"{self.NAME}: lost {where}; reconnecting")
                    return
        finally:
            try:
                subscriber.undeclare()
            except Exception:       # a broken session: nothing left to undo
                pass


def _short(exc: Exception) -> str:
    """Zenoh's reason, without what the line says already (the endpoint) nor its source."""
    text = str(exc).split(" at /")[0].rstrip(" !.")
    text = text.split(": ", 1)[1] if text.startswith("cannot open a Zenoh") and ": " in text else text
    return text if len(text) < 120 else text[:117] + "..."


class PageServer(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, address, feed: Feed):
        self.feed = feed
        self.page = render("quietswarm: live view", SCRIPTS).encode()
        super().__init__(address, _Handler)


class _Handler(BaseHTTPRequestHandler):
    server: PageServer

    def log_message(self, *args) -> None:       # the terminal is for the one-line status
        pass

    def do_GET(self) -> None:
        path = self.path.split("?")[0]
        if path in ("/", "/index.html"):
            self._send(200, "text/html; charset=utf-8", self.server.page)
        elif path == "/events":
            self._stream()
        elif path == "/favicon.ico":
            self.send_response(204)
            self.end_headers()
        elif path == "/status.json":
            feed = self.server.feed
            with feed.cond:
                body = json.dumps({**feed.status, "run": feed.run, "periods": feed.seq}).encode()
            self._send(200, "application/json", body)
        else:
            self._send(404, "text/plain; charset=utf-8", b"not here: / is the live view\n")

    def _send(self, code: int, kind: str, body: bytes) -> None:
        self.send_response(code)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def _stream(self) -> None:
        feed = self.server.feed
        self.send_response(200)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        sent_seq, sent_status, sent_scene, sent_events = 0, -1, None, 0
        try:
            self.wfile.write(b"retry: 1000\n\n")
            while True:
                with feed.cond:
                    feed.cond.wait_for(lambda: feed.seq != sent_seq or feed.status_seq != sent_status  # noqa: B023
                                       or feed.scene != sent_scene or feed.event_seq != sent_events,  # noqa: B023
                                       timeout=10.0)
                    status, status_seq, scene = feed.status, feed.status_seq, feed.scene
                    fresh = [(s, text) for s, text in feed.periods if s > sent_seq]
                    news = [text for s, text in feed.events if s > sent_events]
                    newest, newest_event = feed.seq, feed.event_seq
                out = []
                if status_seq != sent_status:
                    out.append(_event("status", json.dumps(status)))
                if scene != sent_scene and scene is not None:
                    out.append(_event("scene", scene))
                if len(fresh) > MAX_BEHIND and sent_seq:    # behind: the newest only
                    fresh = fresh[-1:]
                out += [_event("events", text) for text in news]     # before the state they precede
                out += [_event("state", text) for _, text in fresh]
                if not out:
                    out.append(b": still here\n\n")         # keeps proxies from timing out
                self.wfile.write(b"".join(out))
                self.wfile.flush()
                sent_seq, sent_status, sent_scene, sent_events = newest, status_seq, scene, newest_event
        except (BrokenPipeError, ConnectionResetError, TimeoutError, OSError):
            return


def _event(name: str, data: str) -> bytes:
    return f"event: {name}\ndata: {data}\n\n".encode()


def serve(zargs: ZenohArgs, keys: Keys, bind: str, port: int, say=print, foxglove_port: int | None = None,
          on_ready=None) -> int:
    """Serve the live view until Ctrl-C (with `foxglove_port`, Foxglove's WebSocket too);
    `on_ready(url)` is called once the page is served. Returns the exit status."""
    endpoint = endpoint_of(zargs)
    feed = Feed(endpoint)
    feed.set_status(f"connecting to {endpoint}", "warn", False)
    try:
        server = PageServer((bind, port), feed)
    except OSError as exc:
        raise BadInput(f"--bind {bind} --port {port}: cannot serve the page here ({exc.strerror})") from None
    host, bound = str(server.server_address[0]), server.server_address[1]     # (an IP socket's)
    shown = f"[{host}]" if ":" in host else host
    say(f"swarm view: open http://{'127.0.0.1' if host in ('0.0.0.0', '') else shown}:{bound}/ "
        f"(serving on {shown}:{bound}; Ctrl-C to stop)")
    threading.Thread(target=server.serve_forever, name="page-server", daemon=True).start()
    fox = None
    if foxglove_port is not None:
        from quietswarm.web.foxglove_live import FoxgloveFeed
        try:
            fox = FoxgloveFeed(bind, foxglove_port)
        except BadInput:
            server.shutdown()
            server.server_close()
            raise
        say(f"swarm view: Foxglove: open connection ws://{'127.0.0.1' if host in ('0.0.0.0', '') else shown}:"
            f"{fox.port} (Foxglove WebSocket)")
    if on_ready is not None:
        on_ready(f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else shown}:{bound}/")
    observer = Observer(zargs, keys, feed, say, also=fox)
    try:
        observer.run_until_stopped()
    finally:
        server.shutdown()
        server.server_close()
        if fox is not None:
            fox.close()
    return 0


def endpoint_of(zargs: ZenohArgs) -> str:
    """Where a session goes, for its status lines."""
    return ", ".join(zargs.connect) or (f"the endpoints in {zargs.config_file}"
                                        if zargs.config_file else "the default endpoint")


def _interrupt(*_args) -> None:
    raise KeyboardInterrupt


def say_stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)
