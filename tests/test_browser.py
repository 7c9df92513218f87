"""The replay and the live view in a real browser (headless Chromium, Debian's `chromium`):
what the page shows is read back (robots drawn, the step after playing for a second, no script
errors, no request leaving the file), and a screenshot is neither blank nor one colour.

Behind the `browser` marker: `make test-browser` installs Chromium and runs these."""

from __future__ import annotations

import signal
import time

import pytest

from quietswarm.processes.ports import free_tcp_port
from tests.browser import CHROMIUM, Chromium, colours_in, file_url
from tests.helpers import ROOT, run_swarm
from tests.records import synthetic_record
from tests.test_view import start_view

pytestmark = [pytest.mark.browser,
              pytest.mark.skipif(CHROMIUM is None, reason="no chromium (make test-browser installs it)")]

READY = "window.quietswarm && window.quietswarm.state().ready && window.quietswarm.state()"


def check_screenshot(page, path) -> None:
    png = page.screenshot()
    path.write_bytes(png)
    colours, top = colours_in(png)
    assert colours > 50 and top < 0.95, f"{path}: {colours} colours, the commonest covers {top:.0%}"


@pytest.fixture(scope="module")
def corridor_replay(tmp_path_factory):
    """The paper's corridor run (short, lockstep), and its replay page from `swarm replay`."""
    tmp = tmp_path_factory.mktemp("corridor")
    record, page = tmp / "paper_corridor.qsrec", tmp / "r.html"
    done = run_swarm(["run", str(ROOT / "scenarios" / "paper_corridor.toml"), "--lockstep",
                      "--steps", "300", "--record", str(record), "--quiet"], timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    done = run_swarm(["replay", str(record), "--out", str(page)], timeout=60)
    assert done.returncode == 0, done.stderr
    return page


def test_replay_opens_and_plays_offline(corridor_replay, tmp_path):
    html = corridor_replay.read_text()
    assert "http://" not in html and "https://" not in html
    with Chromium() as browser:
        page = browser.open(file_url(corridor_replay))
        state = page.wait_for(READY, 30, "the replay to decode")
        assert state["robots"] == state["robotsDrawn"] == 10 and state["frames"] == 301
        assert state["step"] == 0 and state["linksDrawn"] > 9
        page.evaluate("window.quietswarm.play()")
        time.sleep(1.0)
        state = page.evaluate("window.quietswarm.state()")
        # 1x is one step a period (dt 0.04 s): a second of playing is about 25 steps
        assert 5 <= state["step"] <= 60 and state["playing"], state
        page.evaluate("window.quietswarm.pause(); window.quietswarm.seek(200)")
        state = page.wait_for("window.quietswarm.state().step === 200 && window.quietswarm.state()", 5, "the seek")
        assert state["robotsDrawn"] == 10
        time.sleep(0.3)
        check_screenshot(page, tmp_path / "replay.png")
        assert page.errors == [] and state["errors"] == []
        assert all(url.startswith(("file:", "data:", "blob:")) for url in page.requests), page.requests


def test_a_cut_short_replay_says_so(tmp_path):
    rec = synthetic_record(tmp_path / "cut.qsrec", n=8, steps=60, summary=False, cut=600)
    out = tmp_path / "cut.html"
    assert run_swarm(["replay", str(rec), "--out", str(out)], timeout=60).returncode == 0
    with Chromium() as browser:
        page = browser.open(file_url(out))
        state = page.wait_for(READY, 30, "the replay to decode")
        assert "cut short" in state["status"] and state["robotsDrawn"] == 8
        page.evaluate("window.quietswarm.seek(1e9)")
        assert page.wait_for("window.quietswarm.state().step", 5, "the last step") < 60
        assert page.errors == []


def test_live_view_shows_a_world_as_it_runs(procs, tmp_path):
    port = free_tcp_port()
    prefix = f"browser{port}"
    endpoint = f"tcp/127.0.0.1:{port}"
    view, err, url = start_view(procs, "--connect", endpoint, "--prefix", prefix)
    with Chromium() as browser:
        page = browser.open(url + "/")
        # before the world: the page says what it waits for
        page.wait_for("window.quietswarm && /cannot reach|connecting/.test(window.quietswarm.state().status)",
                      20, "the page to say it cannot reach the world yet")
        procs.start(["world", str(ROOT / "scenarios" / "open_field.toml"), "--steps", "2000",
                     "--listen", endpoint, "--prefix", prefix, "--record", str(tmp_path / "w.qsrec"),
                     "--quiet"])
        for _ in range(6):
            procs.start(["robot", "--connect", endpoint, "--prefix", prefix])
        state = page.wait_for(READY, 90, "the live view to show the run")
        assert state["robots"] == 6 and state["live"]
        first = state["step"]
        later = page.wait_for(f"window.quietswarm.state().step > {first} + 10 && window.quietswarm.state()",
                              20, "the view to follow the run")
        assert later["robotsDrawn"] == 6 and later["following"] and "connected" in later["status"]
        check_screenshot(page, tmp_path / "live.png")
        assert page.errors == [] and later["errors"] == []
    view.send_signal(signal.SIGINT)
    assert view.wait(timeout=15) == 0
