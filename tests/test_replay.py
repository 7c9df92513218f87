"""`swarm replay`: the page is self-contained (no address anywhere in it), its packed data decodes
back to the record (positions within a quantum, every step's links exactly), a cut-short record
says so, an unknown entry is skipped, and 1,000 robots x 1,000 steps stay small."""

from __future__ import annotations

import base64
import gzip
import json
import re

import numpy as np
import pytest

from quietswarm.analysis.frames import run_events, run_frames
from quietswarm.analysis.run_data import load_record
from quietswarm.cli import main
from quietswarm.web.replay import replay_html, write_replay
from quietswarm.web.replay_data import replay_data, varints
from swarm_contract.record import read_record
from tests.records import SWITCH_X, synthetic_record


def page_data(html: str) -> dict:
    block = re.search(r'<script type="application/json" id="qs-data">(.*?)</script>', html, re.S)
    return json.loads(block.group(1))


def blob(data: dict, key: str) -> bytes:
    return gzip.decompress(base64.b64decode(data["blobs"][key]))


def read_varints(raw: bytes) -> list[int]:
    out, value, shift = [], 0, 0
    for b in raw:
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            out.append(value)
            value, shift = 0, 0
    return out


def link_sets(data: dict, n: int, steps: int) -> list[set]:
    """The page's link stream decoded as replay.js does: keyframes and differences."""
    values, at, sets, current = read_varints(blob(data, "links")), 0, [], set()
    for k in range(steps):
        m = values[at]
        ids, last = [], -1
        for gap in values[at + 1: at + 1 + m]:
            last += gap + 1
            ids.append(last)
        at += 1 + m
        current = set(ids) if k % data["keyframe"] == 0 else current ^ set(ids)
        sets.append({(i // n, i % n) for i in current})
    assert at == len(values)
    return sets


def test_page_is_self_contained(tmp_path):
    rec = synthetic_record(tmp_path / "run.qsrec")     # its description holds an address
    info = write_replay(rec)
    html = info.path.read_text()
    assert info.path == tmp_path / "run.html" and info.robots == 6 and info.steps == 41
    assert "http://" not in html and "https://" not in html
    assert not re.search(r"<(link|img|iframe|object|embed)\b|<script[^>]*\bsrc=|@import|url\(", html)
    assert html.count("</script>") == 2                # the data block and the script, nothing else
    data = page_data(html)
    assert data["scene"]["description"].startswith("a test run; see https://example.invalid")


def test_packed_data_decodes_back_to_the_record(tmp_path):
    rec = synthetic_record(tmp_path / "run.qsrec", n=7, steps=150, links_per_robot=4)
    run = load_record(rec)
    data = replay_data(run_frames(run), run_events(run))
    T, n = len(run.step), run.n_robots
    x0, y0, x1, y1 = data["scene"]["box"]
    planes = np.frombuffer(blob(data, "pos"), np.uint8).reshape(2, T, n, 2).astype(np.uint16)
    q = (planes[0] | planes[1] << 8).cumsum(axis=0, dtype=np.uint16)
    xy = np.stack([x0 + q[..., 0] * (x1 - x0) / 65535, y0 + q[..., 1] * (y1 - y0) / 65535], -1)
    assert np.abs(xy - run.positions).max() <= max(x1 - x0, y1 - y0) / 65535
    assert link_sets(data, n, T) == [set(map(tuple, pairs.tolist())) for pairs in run.links]
    modes = np.frombuffer(blob(data, "modes"), np.uint8).reshape(T, n)
    names = data["scene"]["costs"]
    assert names == ["blob", "line"]
    assert ((modes == names.index("line")) == (np.maximum.accumulate(run.positions[..., 0] >= SWITCH_X))).all()
    applied = np.unpackbits(np.frombuffer(blob(data, "applied"), np.uint8).reshape(T, -1), axis=1,
                            count=n, bitorder="little").astype(bool)
    assert (applied == run.applied).all()
    lat = np.frombuffer(blob(data, "latency"), np.uint8).reshape(T, n)
    assert (lat[0] == 0).all() and ((lat[1:] > 0) == run.applied[1:]).all()
    assert data["series"]["links"] == run.link_counts.tolist()
    assert data["series"]["applied_share"][0] is None and data["series"]["latency_p99_ms"][0] is None
    kinds = {(e["type"], e["kind"]) for e in data["events"]}
    assert {("join", "join"), ("leave", "leave"), ("fault", "drop"), ("refused", "stale")} <= kinds


def test_cut_short_record_replays_to_its_last_whole_entry(tmp_path):
    rec = synthetic_record(tmp_path / "cut.qsrec", steps=30, summary=False, cut=600)
    html, info = replay_html(rec)
    data = page_data(html)
    assert info.truncated and data["record"]["truncated"]
    assert data["record"]["last_step"] == data["steps"][-1] == len(read_record(rec).steps) - 1 < 30
    assert data["record"]["summary"] is None
    assert "mystery" not in html                                      # unknown entries skipped


def test_varints_round_trip():
    values = np.array([0, 1, 127, 128, 300, 16383, 16384, 2**21, 2**28 + 5, 2**35 - 1])
    assert read_varints(varints(values)) == values.tolist()
    with pytest.raises(ValueError):
        varints(np.array([-1]))


def test_a_thousand_robots_by_a_thousand_steps_stays_small(tmp_path):
    """Bytes per robot-step of the page at the issue's size: a random walk with 3 links a robot
    (real runs change their links less between steps, and cost less: docs/seeing.md)."""
    from types import SimpleNamespace

    from quietswarm.analysis.frames import Frames
    rng = np.random.default_rng(1)
    T, n = 1001, 1000
    positions = np.cumsum(rng.uniform(-0.25, 0.25, (T, n, 2)), axis=0) + rng.uniform(0, 200, (1, n, 2))
    base = np.sort(rng.choice(n * n, 3 * n, replace=False))
    links = []
    for k in range(T):       # 2 % of the links change each step
        if k:
            base = base.copy()
            base[rng.integers(0, len(base), len(base) // 50)] = rng.integers(0, n * n, len(base) // 50)
        ids = np.unique(base)
        i, j = ids // n, ids % n
        keep = i < j
        links.append(np.stack([i[keep], j[keep]], 1))
    run = SimpleNamespace(header={"dt": 0.1, "robot_diameter": 1.5, "leader": 0, "walls": [],
                                  "leader_path": [[300.0, 0.0]], "scenario": {"name": "big"}},
                          links=tuple(links), summary=None, truncated=False,
                          path=tmp_path / "big.qsrec")
    applied = rng.random((T, n)) < 0.98
    lat = np.where(applied, rng.uniform(0.002, 0.03, (T, n)), np.nan)
    frames = Frames(run=run, step=np.arange(T), t_s=np.arange(T) * 0.1, positions=positions,
                    applied=applied, held=np.ones((T, n), bool), latency_s=lat, compute_s=lat,
                    modes=np.zeros((T, n), np.uint8), mode_names=["blob"], mode_kinds=["spacing"],
                    link_counts=np.array([len(x) for x in links]), applied_share=np.full(T, 0.98),
                    latency_p50_s=np.full(T, 0.01), latency_p99_s=np.full(T, 0.03),
                    refused=np.zeros(T, int))
    size = len(json.dumps(replay_data(frames, [])))
    assert size / (T * n) < 9.0, f"{size / (T * n):.2f} bytes per robot-step"


def test_cli_writes_and_reports_and_refuses_bad_input(tmp_path, capsys):
    rec = synthetic_record(tmp_path / "r.qsrec")
    assert main(["replay", str(rec), "--out", str(tmp_path / "out" / "page.html")]) == 0
    out = capsys.readouterr().out
    assert "page.html" in out and "bytes per robot-step" in out
    assert (tmp_path / "out" / "page.html").stat().st_size > 10_000
    assert main(["replay", str(tmp_path / "missing.qsrec")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no such record file" in err[0]


def test_recorded_scans_decode_back_from_the_page(tmp_path):
    """--record-scans: each robot's points come back within a quantum, its answer exactly (float32)."""
    from quietswarm.analysis.scan_data import run_seen
    from quietswarm.web.seen_data import seen_data
    rec = synthetic_record(tmp_path / "s.qsrec", steps=20, scans=True, beams=8)
    run = load_record(rec)
    seen = run_seen(run)
    data = seen_data(run_frames(run), seen)
    unzip = lambda key: gzip.decompress(base64.b64decode(data[key]))
    T, n = len(run.step), run.n_robots
    counts = np.frombuffer(unzip("counts"), "<u2").reshape(T, n)
    points = np.frombuffer(unzip("points"), "<i2").reshape(-1, 2) * data["points_quantum"]
    at = 0
    for k in range(T):
        for slot in range(n):
            if counts[k, slot] == 0xFFFF:
                assert slot not in seen.scans.get(k, {})
                continue
            mine = points[at:at + counts[k, slot]]
            at += counts[k, slot]
            assert np.abs(mine - seen.scans[k][slot].points).max() <= data["points_quantum"]
    answer = np.frombuffer(unzip("answer"), "<f4").reshape(T, n, 5)
    c = seen.commands[5][0]                         # applied at step 5, answering scan 4
    assert np.allclose(answer[4, 0, :2], c.step) and answer[4, 0, 4] == np.float32(c.latency_s)
    assert np.frombuffer(unzip("beams"), "<f4").reshape(T, n, 8).shape == (T, n, 8)
