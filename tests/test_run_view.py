"""`swarm run --view`: the run opens its browser view ($BROWSER is handed the page's address),
which shows the run live in headless Chromium and ends with it, saying the run is over."""

from __future__ import annotations

import os
import subprocess
import time

import pytest

from tests.browser import CHROMIUM, Chromium, colours_in
from tests.helpers import ROOT, SWARM, wait_until

pytestmark = [pytest.mark.browser,
              pytest.mark.skipif(CHROMIUM is None, reason="no chromium (make test-browser installs it)")]


def test_run_view_opens_the_runs_page(tmp_path):
    opened = tmp_path / "opened.txt"
    env = {**os.environ, "BROWSER": f'sh -c "echo %s >> {opened}"'}
    run = subprocess.Popen([*SWARM, "run", str(ROOT / "scenarios" / "open_field.toml"), "--steps", "300",
                            "--view", "--quiet", "--record", str(tmp_path / "r.qsrec")], cwd=ROOT, env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                           process_group=0)
    try:
        url = wait_until(lambda: opened.exists() and opened.read_text().strip(), 30, "the browser to be opened")
        with Chromium(width=1400, height=957) as browser:
            page = browser.open(url)
            state = page.wait_for("window.quietswarm && window.quietswarm.state().ready && "
                                  "window.quietswarm.state().robotsDrawn === 6 && window.quietswarm.state()",
                                  60, "the run live")
            assert state["live"]
            end = page.wait_for("/run over/.test(window.quietswarm.state().status) && window.quietswarm.state()",
                                60, "the page to say the run is over")
            time.sleep(1.5)
            state = page.evaluate("window.quietswarm.state()")
            assert "run over (completed)" in state["status"] and "reconnecting" not in state["status"], state
            png = page.screenshot()
            (tmp_path / "run-view-end.png").write_bytes(png)
            assert colours_in(png)[0] > 50
            # once the view has stopped the browser's EventSource retries, and says so on its console
            assert [e for e in page.errors if "ERR_CONNECTION_REFUSED" not in e] == [] and end["errors"] == []
        assert run.wait(timeout=60) == 0
    finally:
        if run.poll() is None:
            run.kill()
        run.communicate()
