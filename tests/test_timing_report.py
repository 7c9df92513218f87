"""`swarm timing`: percentiles, deadline misses and shares from a small synthetic record with
hand-computed values (None slots, a command exactly dt late, a slot that leaves), the figures,
and the one-line refusal of a record without timing entries."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from quietswarm.analysis.timing_plots import plot_timing
from quietswarm.analysis.timing_stats import NoTimingError, format_timing, timing_series, timing_stats
from quietswarm.commands.timing import EXIT_NO_TIMING, add_timing_parser, cmd_timing
from swarm_contract.record import FORMAT, VERSION, RecordWriter, read_record
from tests.helpers import run_swarm

N = 3
DT = 0.1
MS = 1e-3

# Per timed step k = 1..4: applied flags, latency_s, compute_s (None: no command), late_s,
# apply_s and publish_s; move 2 ms, sense 3 ms, record 0.5 ms everywhere.
APPLIED = [[True, True, True], [True, False, True], [True, True, False], [True, False, True]]
LATENCY = [[0.01, 0.02, 0.03], [0.05, None, 0.12], [0.10, 0.04, None], [0.02, None, 0.03]]
COMPUTE = [[1 * MS, 2 * MS, 3 * MS], [4 * MS, None, 5 * MS], [6 * MS, 7 * MS, None],
           [8 * MS, None, 9 * MS]]
LATE = [0.0, 0.02, 0.0, 0.005]
APPLY = [1 * MS, 2 * MS, 3 * MS, 4 * MS]
PUBLISH = [0.0, 1 * MS, 1 * MS, 1 * MS]
# busy = apply + 2 + 3 + publish + 0.5 ms = 6.5, 8.5, 9.5, 10.5 ms


def step_t(k: int) -> float:
    return 1.0 + k * DT


def write_record(path: Path, timing: bool = True, summary: dict | None = None,
                 leave: bool = True, mode: str = "realtime", cut: int = 0,
                 applied=APPLIED, latency=LATENCY, compute=COMPUTE, slip=None,
                 answer_window: float | None = None, refused=None, out=None, back=None,
                 host: dict | None = None) -> Path:
    """`host`: per-step `held_s` and `stall_s` lists, and the header's `host_stalls` and
    `stall_watch`."""
    w = RecordWriter(path)
    host_header = {k: host[k] for k in ("host_stalls", "stall_watch")} if host else {}
    timing_header = ({} if answer_window is None else {"answer_window": answer_window}) | host_header
    w.write({"type": "header", "format": FORMAT, "version": VERSION, "n_robots": N, "dt": DT,
             "mode": mode, "leader": N - 1, "dim": 2,
             **({"timing": timing_header} if timing_header else {})})
    for slot in range(N):
        w.write({"type": "join", "slot": slot, "pid": 100 + slot, "host": "h", "zid": str(slot),
                 "t": 0.5})
    w.write({"type": "step", "step": 0, "t": step_t(0), "positions": [[0.0, 0.0]] * N,
             "applied": [False] * N, "links": []})
    for k in range(1, len(applied) + 1):
        if leave and k == 4:            # slot 1's process goes between steps 3 and 4
            w.write({"type": "leave", "slot": 1, "pid": 101, "host": "h", "t": step_t(3) + 0.05,
                     "reason": "liveliness lost"})
        w.write({"type": "step", "step": k, "t": step_t(k), "positions": [[0.0, 0.0]] * N,
                 "applied": applied[k - 1], "links": []})
        if timing:
            w.write({"type": "timing", "step": k, "wait_s": 0.09, "late_s": LATE[k - 1],
                     "apply_s": APPLY[k - 1], "move_s": 2 * MS, "sense_s": 3 * MS,
                     "publish_s": PUBLISH[k - 1], "record_s": 0.5 * MS,
                     "latency_s": latency[k - 1], "compute_s": compute[k - 1],
                     **({} if slip is None else {"slip_s": slip[k - 1]}),
                     **({} if host is None else {"held_s": host["held_s"][k - 1],
                                                 "stall_s": host["stall_s"][k - 1]}),
                     **({} if refused is None else {"refused": refused[k - 1]}),
                     **({} if out is None else {"out_s": out[k - 1], "back_s": back[k - 1]})})
    if summary is not None:
        w.write({"type": "summary", "reason": "completed", "steps": len(applied), **summary})
    w.close()
    if cut:
        path.write_bytes(path.read_bytes()[:-cut])
    return path


def approx(x):
    return pytest.approx(x, rel=1e-9, abs=1e-12)


def test_percentiles_against_hand_computed_values(tmp_path):
    stats = timing_stats(read_record(write_record(tmp_path / "r.qsrec")))
    d = stats["distributions"]
    assert stats["periods"] == 4 and stats["dt_s"] == DT and stats["mode"] == "realtime"
    # latency pooled, sorted: .01 .02 .02 .03 .03 .04 .05 .10 .12 (linear interpolation)
    lat = d["latency"]
    assert lat["n"] == 9
    assert lat["p50"] == approx(0.03)
    assert lat["p90"] == approx(0.10 + 0.2 * 0.02)        # rank 7.2
    assert lat["p99"] == approx(0.10 + 0.92 * 0.02)       # rank 7.92
    assert lat["max"] == approx(0.12) and lat["mean"] == approx(0.42 / 9)
    # compute: 1..9 ms, the None slots left out
    assert d["compute"]["n"] == 9
    assert d["compute"]["p50"] == approx(5 * MS) and d["compute"]["max"] == approx(9 * MS)
    # world busy per period: 6.5 8.5 9.5 10.5 ms
    busy = d["busy"]
    assert busy["p50"] == approx(9.0 * MS)
    assert busy["p90"] == approx(10.2 * MS)               # rank 2.7
    assert busy["p99"] == approx(10.47 * MS)              # rank 2.97
    assert busy["max"] == approx(10.5 * MS) and busy["mean"] == approx(8.75 * MS)
    assert d["apply"]["mean"] == approx(2.5 * MS) and d["move"]["max"] == approx(2 * MS)
    assert d["publish"]["p50"] == approx(1 * MS) and d["record"]["mean"] == approx(0.5 * MS)
    # late: 0 0 .005 .02 -> p50 at rank 1.5
    assert d["late"]["p50"] == approx(0.0025) and d["late"]["max"] == approx(0.02)
    assert stats["busy_share"]["mean"] == approx(0.0875)
    assert stats["busy_share"]["max"] == approx(0.105)


def test_overruns_and_deadline_misses(tmp_path):
    stats = timing_stats(read_record(write_record(tmp_path / "r.qsrec")))
    assert stats["overruns"] == 2                  # late at k = 2 and k = 4
    # held slot-periods: 3 + 3 + 3 + 2 (slot 1 gone at step 4, so its None is no miss there)
    assert stats["slot_periods"] == 11
    # k=2: slot 1 without a command, slot 2 at 0.12 s; k=3: slot 0 at exactly dt, slot 2 without
    assert stats["misses_no_command"] == 2
    assert stats["misses_late"] == 2
    assert stats["deadline_misses"] == 4
    assert stats["miss_periods"] == {"periods": 2, "worst": [(2, 2, 3), (3, 2, 3)]}
    # no summary: counted from the steps, 9 applied, 2 missing among held slots
    assert stats["applied_share_source"] == "steps"
    assert (stats["commands_applied"], stats["commands_missing"]) == (9, 2)
    assert stats["applied_share"] == approx(9 / 11)


def test_a_stretched_period_gives_its_commands_the_longer_deadline(tmp_path):
    # Scan 2's period stretched by 30 ms: slot 0's answer at exactly dt (applied at step 3) was
    # in its own period; slot 2's 0.12 s answer at step 2 still missed (scan 1 had no stretch).
    path = write_record(tmp_path / "r.qsrec", slip=[0.0, 0.03, 0.0, 0.0], answer_window=0.75)
    stats = timing_stats(read_record(path))
    assert stats["misses_late"] == 1 and stats["deadline_misses"] == 3
    stretch = stats["stretch"]
    assert (stretch["periods"], stretch["answer_window"]) == (1, 0.75)
    assert stretch["total_s"] == approx(0.03) and stretch["max_s"] == approx(0.03)
    assert stretch["real_time_factor"] == approx(0.4 / 0.43)
    text = format_timing(stats)
    assert "stretched periods:             1 of 4, 30.00 ms in all" in text
    assert "real-time factor 0.930 (answer window 0.75 of dt)" in text


def test_a_period_held_for_the_host_gives_its_commands_the_longer_deadline(tmp_path):
    # Step 2's close was held 25 ms for the host: slot 2's 0.12 s answer came in its (longer)
    # period; slot 0's answer at exactly dt at step 3 did not. The holds count against real
    # time like the stretch.
    host = {"host_stalls": "give-back", "stall_watch": "realtime",
            "held_s": [0.0, 0.025, 0.0, 0.0], "stall_s": [0.0, 0.04, 0.01, 0.0]}
    stats = timing_stats(read_record(write_record(tmp_path / "r.qsrec", answer_window=0.75,
                                                  host=host)))
    assert stats["misses_late"] == 1 and stats["deadline_misses"] == 3
    assert stats["stretch"]["real_time_factor"] == approx(0.4 / 0.425)
    assert stats["host"] == {"host_stalls": "give-back", "stall_watch": "realtime",
                             "stalled_s": approx(0.05), "periods": 2, "max_s": approx(0.04),
                             "held_s": approx(0.025), "held_periods": 1}
    assert ("host stalls:                   50.00 ms in 2 of 4 periods (max 40.00; watch realtime);"
            " held open for the host: 1 periods, 25.00 ms") in format_timing(stats)


def test_stalls_only_recorded_or_not_watched(tmp_path):
    host = {"host_stalls": "record", "stall_watch": "normal", "held_s": [0.0] * 4,
            "stall_s": [0.0, 0.0, 0.01, 0.0]}
    text = format_timing(timing_stats(read_record(write_record(tmp_path / "a.qsrec", host=host))))
    assert "(max 10.00; watch normal) (recorded only)" in text
    assert "host stalls" not in format_timing(timing_stats(read_record(
        write_record(tmp_path / "b.qsrec"))))


def test_refused_answers_are_pooled_with_their_lateness_and_compute(tmp_path):
    refused = [[], [[1, 0, 0.004, 0.002]], [[1, 1, 0.030, 0.090], [2, 1, 0.010, 0.001]],
               [["junk"], [0, 3, "late", None]]]    # malformed rows are skipped, not trusted
    stats = timing_stats(read_record(write_record(tmp_path / "r.qsrec", refused=refused)))
    late, compute = stats["distributions"]["refused_late"], stats["distributions"]["refused_compute"]
    assert late["n"] == 3 and late["p50"] == approx(0.010) and late["max"] == approx(0.030)
    assert compute["max"] == approx(0.090) and compute["p50"] == approx(0.002)
    assert "refused: late by" in format_timing(stats)


def test_the_late_threshold_follows_steps_not_rows(tmp_path):
    # Step 3's timing entry is missing. Step 4's commands answer scan 3, whose stretch the record
    # does not hold: their period is dt, so slot 0's answer at exactly dt is late there, not
    # given step 2's 30 ms of stretch.
    path = write_record(tmp_path / "r.qsrec", slip=[0.0, 0.03, 0.0, 0.0],
                        latency=[LATENCY[0], LATENCY[1], LATENCY[2], [0.10, None, 0.03]])
    records = [e for e in read_record(path).events["timing"] if e["step"] != 3]
    w = RecordWriter(tmp_path / "gap.qsrec")
    source = read_record(path)
    w.write(source.header)
    for j in source.joins:
        w.write(j)
    for step in source.steps:
        w.write(step)
        w.write(next((e for e in records if e["step"] == step["step"]), {"type": "none"}))
    w.close()
    series = timing_series(read_record(tmp_path / "gap.qsrec"))
    assert list(series["step"]) == [1, 2, 4]
    assert bool(series["late_command"][2, 0])


def test_latency_splits_into_out_robot_and_back_on_one_clock(tmp_path):
    # slot 2 is not on our clock; slot 1 sent nothing at steps 2 and 4
    path = write_record(tmp_path / "r.qsrec",
                        out=[[0.004, 0.010, None], [0.004, None, None]] * 2,
                        back=[[0.002, 0.005, None], [0.002, None, None]] * 2)
    stats = timing_stats(read_record(path))
    d = stats["distributions"]
    assert d["out"]["n"] == 6 and d["back"]["n"] == 6
    assert d["out"]["max"] == approx(0.010) and d["back"]["p50"] == approx(0.002)
    text = format_timing(stats)
    assert text.index("of which: scan out") < text.index("  robot compute") < text.index("  command back")


def test_lockstep_has_no_answer_window_to_speak_of(tmp_path):
    stats = timing_stats(read_record(write_record(tmp_path / "r.qsrec", mode="lockstep",
                                                  answer_window=0.0)))
    assert "(no answer window in lockstep runs)" in format_timing(stats)


def test_refused_answers_sent_in_time_are_told_apart(tmp_path):
    refused = [[[0, 0, 0.004, 0.001, -0.08, -0.002], [1, 0, 0.02, 0.001, -0.01, 0.015]],
               [[2, 1, 0.01, 0.001, None, None]], [], []]
    stats = timing_stats(read_record(write_record(tmp_path / "r.qsrec", refused=refused)))
    assert (stats["refused_on_our_clock"], stats["refused_sent_in_time"]) == (2, 1)
    assert stats["distributions"]["refused_late"]["n"] == 3
    assert "1 were sent before their period closed" in format_timing(stats)


def test_a_record_without_stretch_reads_as_real_time(tmp_path):
    stats = timing_stats(read_record(write_record(tmp_path / "r.qsrec", answer_window=0.0)))
    assert stats["stretch"]["periods"] == 0 and stats["stretch"]["real_time_factor"] == 1.0
    assert "real-time factor 1.000 (strict wall clock)" in format_timing(stats)


def test_a_slot_that_never_leaves_counts_its_none_as_a_miss(tmp_path):
    stats = timing_stats(read_record(write_record(tmp_path / "r.qsrec", leave=False)))
    assert stats["slot_periods"] == 12
    assert stats["misses_no_command"] == 3 and stats["deadline_misses"] == 5
    assert stats["applied_share"] == approx(9 / 12)


def test_summary_counts_are_used_when_present(tmp_path):
    summary = {"commands_applied": 90, "commands_missing": 10, "commands_stale": 4, "overruns": 2}
    stats = timing_stats(read_record(write_record(tmp_path / "r.qsrec", summary=summary)))
    assert stats["applied_share_source"] == "summary"
    assert stats["applied_share"] == approx(0.9)
    assert stats["overruns_summary"] == 2 and stats["commands_stale"] == 4
    text = format_timing(stats)
    assert "90.00 %" in text and "4 refused as stale" in text and "from the summary" in text


def test_table_lists_every_row_in_milliseconds(tmp_path):
    text = format_timing(timing_stats(read_record(write_record(tmp_path / "r.qsrec"))))
    rows = {line[:30].strip(): line[30:].split() for line in text.splitlines()
            if line.startswith(("world:", "late", "scan", "  robot"))}
    assert set(rows) == {"world: apply commands", "world: move", "world: sense",
                         "world: publish scans", "world: write record",
                         "world: busy (sum of above)", "world: wait (idle)", "late at deadline",
                         "scan -> command latency", "robot compute"}
    assert rows["robot compute"][:2] == ["9", "5.000"]
    # n, p50, p90, p99, max, mean
    assert rows["world: busy (sum of above)"] == ["4", "9.000", "10.20", "10.47", "10.50", "8.750"]
    assert rows["scan -> command latency"][:3] == ["9", "30.00", "104.0"]
    assert "4 periods (steps 1..4), 3 robots, realtime mode, dt = 100.0 ms" in text
    assert "overruns (late > 0):           2 of 4 periods" in text
    assert "deadline misses:               4 of 11 slot-periods (36.36 %)" in text
    assert "busy share of the period:      mean 8.75 %" in text


def test_no_command_at_all_gives_dashes_and_still_draws(tmp_path):
    none = [[None] * N] * 4
    rec = write_record(tmp_path / "idle.qsrec", applied=[[False] * N] * 4, latency=none,
                       compute=none, leave=False, mode="lockstep")
    record = read_record(rec)
    stats = timing_stats(record)
    assert stats["distributions"]["latency"] == {"n": 0, "p50": None, "p90": None, "p99": None,
                                                 "max": None, "mean": None}
    assert stats["deadline_misses"] == 12 and stats["applied_share"] == 0.0
    line = next(row for row in format_timing(stats).splitlines() if row.startswith("scan"))
    assert line.split()[-6:] == ["0", "-", "-", "-", "-", "-"]
    assert len(plot_timing(record, rec)) == 2


def test_truncated_record_reads_up_to_its_last_timing(tmp_path):
    record = read_record(write_record(tmp_path / "cut.qsrec", cut=5))
    assert record.truncated
    stats = timing_stats(record)
    assert stats["periods"] == 3 and stats["last_step"] == 3
    assert "(record cut short)" in format_timing(stats)


def check_pngs(paths, folder: Path, stem: str) -> None:
    assert [p.name for p in paths] == [f"{stem}-timing-hist.png", f"{stem}-timing-series.png"]
    for p in paths:
        assert p.parent == folder
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000


def parse(argv):
    parser = argparse.ArgumentParser(prog="swarm")
    add_timing_parser(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(argv)


def test_cli_prints_the_table_and_writes_both_figures(tmp_path, capsys):
    rec = write_record(tmp_path / "run.qsrec")
    assert cmd_timing(parse(["timing", str(rec)])) == 0
    out = capsys.readouterr().out
    assert "scan -> command latency" in out and "deadline misses" in out
    check_pngs([tmp_path / "run-timing-hist.png", tmp_path / "run-timing-series.png"],
               tmp_path, "run")
    assert str(tmp_path / "run-timing-series.png") in out


def test_cli_out_dir(tmp_path, capsys):
    rec = write_record(tmp_path / "run.qsrec", mode="lockstep")
    out = tmp_path / "figs"
    assert cmd_timing(parse(["timing", str(rec), "--out", str(out)])) == 0
    check_pngs(sorted(out.iterdir(), key=lambda p: "series" in p.name), out, "run")
    assert not list(tmp_path.glob("*.png"))


def test_record_without_timing_is_refused_in_one_line(tmp_path, capsys):
    rec = write_record(tmp_path / "old.qsrec", timing=False, summary={"commands_applied": 9})
    with pytest.raises(NoTimingError):
        timing_stats(read_record(rec))
    assert cmd_timing(parse(["timing", str(rec)])) == EXIT_NO_TIMING == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "no timing entries" in lines[0] and str(rec) in lines[0]
    assert not list(tmp_path.glob("*.png"))


def test_missing_file_is_refused_in_one_line(tmp_path, capsys):
    assert cmd_timing(parse(["timing", str(tmp_path / "nope.qsrec")])) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_an_unwritable_output_folder_is_one_line_and_status_2(tmp_path):
    record = write_record(tmp_path / "r.qsrec")
    blocker = tmp_path / "a file"
    blocker.write_bytes(b"")
    for args in (["timing", str(record), "--out", str(blocker / "png")],
                 ["plot", str(record), "--out", str(blocker / "png")]):
        done = run_swarm(args)
        assert done.returncode == 2, (args, done.stderr)
        assert done.stderr.strip().count("\n") == 0 and str(blocker) in done.stderr, done.stderr
