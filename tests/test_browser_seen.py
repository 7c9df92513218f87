"""The replay of a run recorded with --record-scans, in headless Chromium: a click on a robot
draws what it sensed (its points from where it stood, their cones, its range, its beams) and
the command it answered with, and says so beside the picture; Escape closes it. Screenshots are
kept in the test's folder (look at them)."""

from __future__ import annotations

import pytest

from tests.browser import CHROMIUM, Chromium, colours_in, file_url
from tests.helpers import ROOT, run_swarm

pytestmark = [pytest.mark.browser,
              pytest.mark.skipif(CHROMIUM is None, reason="no chromium (make test-browser installs it)")]

READY = "window.quietswarm && window.quietswarm.state().ready && window.quietswarm.state()"


def click(page, x: float, y: float) -> None:
    for kind in ("mousePressed", "mouseReleased"):
        page.browser.send("Input.dispatchMouseEvent", {"type": kind, "x": x, "y": y, "button": "left",
                                                       "clickCount": 1}, session=page.session)


@pytest.mark.parametrize("scenario, steps, beams", [("paper_corridor", 120, False),
                                                    ("autonomous_corridors", 60, True)])
def test_a_click_shows_the_robots_scan_and_answer(tmp_path, scenario, steps, beams):
    record, out = tmp_path / f"{scenario}.qsrec", tmp_path / f"{scenario}.html"
    done = run_swarm(["run", str(ROOT / "scenarios" / f"{scenario}.toml"), "--lockstep", "--steps", str(steps),
                      "--record-scans", "--record", str(record), "--quiet"], timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    assert run_swarm(["replay", str(record), "--out", str(out)], timeout=60).returncode == 0
    with Chromium(width=1400, height=957) as browser:
        page = browser.open(file_url(out))
        page.wait_for(READY, 30, "the replay to decode")
        page.evaluate("window.quietswarm.seek(40)")
        page.wait_for("window.quietswarm.state().drawnStep === 40", 20, "step 40 drawn")
        # the follower drawn farthest from any other robot: a click there can only mean it
        slot, x, y = page.evaluate("""(() => {
            const q = window.quietswarm, n = q.state().robots, at = [...Array(n).keys()].map((i) => q.robotAt(i));
            let best = null, far = -1;
            for (let i = 0; i < n - 1; i++) {        // the leader is the last slot in both scenarios
                const gap = (p, j) => (j === i ? Infinity : Math.hypot(p[0] - at[i][0], p[1] - at[i][1]));
                const d = Math.min(...at.map(gap));
                if (d > far) { far = d; best = i; }
            }
            return [best, at[best][0], at[best][1]];
        })()""")
        click(page, x, y)
        state = page.wait_for(f"window.quietswarm.state().picked === {slot} && window.quietswarm.state().seenDrawn "
                              "&& window.quietswarm.state()", 20, f"the click to pick robot {slot}")
        seen = state["seenDrawn"]
        text = state["seenText"]
        assert seen["slot"] == slot and seen["points"] >= 1
        assert seen["arrow"] or "|step| 0.000" in text, text        # a step clamped to nothing has no arrow
        assert (seen["beams"] > 0) == beams
        assert f"slot {slot}" in text and "robots sensed" in text and "answer: step" in text, text
        png = page.screenshot()
        (tmp_path / f"{scenario}-picked.png").write_bytes(png)
        colours, top = colours_in(png)
        assert colours > 50 and top < 0.95
        page.evaluate("document.dispatchEvent(new KeyboardEvent('keydown', {key: 'Escape'}))")
        page.wait_for("window.quietswarm.state().picked === null", 20, "Escape to close it")
        assert page.errors == [] and state["errors"] == []


def test_polish_at_1400x957(tmp_path):
    """The strips all fit at 1400x957; the leader's red is not the late latency's colour; the
    events read as words; a grid and a scale bar are drawn (the screenshot shows them)."""
    from tests.records import synthetic_record
    rec = synthetic_record(tmp_path / "s.qsrec", n=8, steps=60, scans=True)
    out = tmp_path / "s.html"
    assert run_swarm(["replay", str(rec), "--out", str(out)], timeout=60).returncode == 0
    with Chromium(width=1400, height=957) as browser:
        page = browser.open(file_url(out))
        page.wait_for(READY, 30, "the replay to decode")
        bottom, height = page.evaluate("[document.getElementById('qs-strip-latency').getBoundingClientRect().bottom,"
                                       " window.innerHeight]")
        assert bottom <= height, (bottom, height)
        assert page.evaluate("QS.latencyColour(1.5) !== QS.LEADER && QS.latencyColour(1.5) === QS.LATE")
        page.evaluate("const c = document.getElementById('qs-colour'); c.value = 'latency'; c.onchange()")
        page.wait_for("/a period or longer/.test(document.getElementById('qs-legend').textContent)", 20,
                      "the latency legend")
        page.evaluate("window.quietswarm.seek(30)")     # the leave and the fault (steps // 2)
        page.wait_for("window.quietswarm.state().drawnStep === 30", 20, "step 30 drawn")
        label = page.wait_for("/this step/.test(document.getElementById('qs-timeline-label').textContent) && "
                              "document.getElementById('qs-timeline-label').textContent", 20, "the step's events")
        assert "slot 2 left" in label and "fault drop on slot 1" in label, label
        assert "leave leave" not in label and "join join" not in label
        png = page.screenshot()
        (tmp_path / "polish.png").write_bytes(png)
        assert colours_in(png)[0] > 50, colours_in(png)
        assert page.errors == [], page.errors
