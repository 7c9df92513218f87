"""The run record: entries written are read back; unknown types are kept aside; a record cut
short reads up to its last whole entry and says so; a file that is no record is refused."""

from __future__ import annotations

from pathlib import Path

import msgpack
import numpy as np
import pytest

from swarm_contract.record import FORMAT, VERSION, RecordError, RecordWriter, read_record

HEADER = {"type": "header", "format": FORMAT, "version": VERSION, "n_robots": 2, "dim": 2,
          "leader": 1}


def step(k: int) -> dict:
    return {"type": "step", "step": k, "t": 0.1 * k,
            "positions": [[0.0, 0.0], [5.0 + k, 1.5 * k]], "applied": [k > 0, k > 0],
            "links": [[0, 1]]}


def write(path: Path, entries: list[dict]) -> Path:
    w = RecordWriter(path)
    for e in entries:
        w.write(e)
    w.close()
    return path


def test_round_trip(tmp_path):
    joins = [{"type": "join", "slot": s, "pid": 100 + s, "host": "h", "zid": f"z{s}", "t": 0.0}
             for s in range(2)]
    summary = {"type": "summary", "reason": "completed", "steps": 2}
    path = write(tmp_path / "sub" / "r.qsrec", [HEADER, *joins, step(0), step(1), step(2), summary])
    r = read_record(path)
    assert r.header == HEADER and r.n_robots == 2
    assert r.joins == joins
    assert [s["step"] for s in r.steps] == [0, 1, 2]
    assert r.summary == summary
    assert r.truncated is False and r.events == {}
    assert r.positions().shape == (3, 2, 2)
    assert r.positions()[2, 1].tolist() == [7.0, 3.0]
    assert r.applied().tolist() == [[False, False], [True, True], [True, True]]
    assert r.link_counts().tolist() == [1, 1, 1]


def test_empty_record_has_no_positions(tmp_path):
    r = read_record(write(tmp_path / "r.qsrec", [HEADER]))
    assert r.steps == [] and r.summary is None and not r.truncated
    assert r.positions().shape == (0, 2, 2)


def test_every_write_reaches_the_file_before_close(tmp_path):
    path = tmp_path / "r.qsrec"
    w = RecordWriter(path)
    w.write(HEADER)
    w.write(step(0))
    assert len(read_record(path).steps) == 1      # flushed, writer still open
    w.close()
    assert w.closed
    with pytest.raises(RecordError):
        w.write(step(1))


def test_unknown_entry_types_are_kept_and_do_not_disturb(tmp_path):
    leave = {"type": "leave", "slot": 0, "pid": 100, "host": "h", "t": 1.0, "reason": "gone"}
    odd = {"type": "from_the_future", "payload": {"nested": [1, 2, 3]}}
    path = write(tmp_path / "r.qsrec", [HEADER, step(0), leave, odd, step(1), odd,
                                        {"no_type": True}, {"type": 7}, [1, 2], 5, step(2)])
    r = read_record(path)
    assert [s["step"] for s in r.steps] == [0, 1, 2]
    assert r.events == {"leave": [leave], "from_the_future": [odd, odd]}
    assert not r.truncated


def test_cut_at_every_offset_inside_the_last_entry_keeps_the_earlier_ones(tmp_path):
    entries = [HEADER, step(0), step(1), step(2)]
    data = write(tmp_path / "full.qsrec", entries).read_bytes()
    last = len(msgpack.packb(step(2), use_bin_type=True))
    start = len(data) - last
    cut_path = tmp_path / "cut.qsrec"
    for cut in range(start, len(data)):
        cut_path.write_bytes(data[:cut])
        r = read_record(cut_path)
        assert [s["step"] for s in r.steps] == [0, 1], f"cut at byte {cut}"
        assert r.header == HEADER


def test_cut_at_every_offset_inside_the_last_entry_says_truncated(tmp_path):
    data = write(tmp_path / "full.qsrec", [HEADER, step(0), step(1), step(2)]).read_bytes()
    start = len(data) - len(msgpack.packb(step(2), use_bin_type=True))
    cut_path = tmp_path / "cut.qsrec"
    wrong = []
    for cut in range(start + 1, len(data)):
        cut_path.write_bytes(data[:cut])
        if not read_record(cut_path).truncated:
            wrong.append(cut - start)
    assert not wrong, f"cuts at these bytes into the last entry read back as whole: {wrong}"


def test_corrupt_tail_reads_up_to_it_and_says_truncated(tmp_path):
    data = write(tmp_path / "full.qsrec", [HEADER, step(0), step(1)]).read_bytes()
    path = tmp_path / "bad.qsrec"
    path.write_bytes(data + b"\xc1\x00garbage")        # 0xc1 is never valid msgpack
    r = read_record(path)
    assert [s["step"] for s in r.steps] == [0, 1] and r.truncated


def test_cut_between_entries_is_not_truncated(tmp_path):
    data = write(tmp_path / "full.qsrec", [HEADER, step(0), step(1)]).read_bytes()
    start = len(data) - len(msgpack.packb(step(1), use_bin_type=True))
    cut_path = tmp_path / "cut.qsrec"
    cut_path.write_bytes(data[:start])
    r = read_record(cut_path)
    assert len(r.steps) == 1 and not r.truncated


@pytest.mark.parametrize("first", [
    {"type": "step", "step": 0},
    {"type": "header", "format": "something-else", "version": VERSION},
    {"type": "header", "version": VERSION},
    {"format": FORMAT, "version": VERSION},
])
def test_wrong_header_is_refused(tmp_path, first):
    path = write(tmp_path / "r.qsrec", [first, step(0)])
    with pytest.raises(RecordError, match="not a quietswarm record"):
        read_record(path)


def test_wrong_version_is_refused(tmp_path):
    path = write(tmp_path / "r.qsrec", [{**HEADER, "version": VERSION + 1}])
    with pytest.raises(RecordError, match="version"):
        read_record(path)


@pytest.mark.parametrize("data", [b"", b"\x05", msgpack.packb([HEADER]), b"\x81\xa4ty"])
def test_no_header_at_all_is_refused(tmp_path, data):
    path = tmp_path / "r.qsrec"
    path.write_bytes(data)
    with pytest.raises(RecordError):
        read_record(path)


def test_header_cut_short_is_refused(tmp_path):
    data = write(tmp_path / "full.qsrec", [HEADER, step(0)]).read_bytes()
    path = tmp_path / "cut.qsrec"
    path.write_bytes(data[:len(msgpack.packb(HEADER, use_bin_type=True)) - 1])
    with pytest.raises(RecordError):
        read_record(path)


def test_missing_file_is_a_record_error(tmp_path):
    with pytest.raises(RecordError, match="no such record file"):
        read_record(tmp_path / "none.qsrec")


def test_an_unwritable_record_path_is_a_record_error(tmp_path):
    blocker = tmp_path / "a file"
    blocker.write_bytes(b"")
    with pytest.raises(RecordError, match="cannot write the record here"):
        RecordWriter(blocker / "run.qsrec")            # its directory would be a file
    with pytest.raises(RecordError, match="cannot write the record here"):
        RecordWriter(tmp_path)                         # a directory, not a file


def test_numpy_free_reader_agrees(tmp_path):
    """An outside tool with plain msgpack sees the same stream (docs/record-format.md)."""
    path = write(tmp_path / "r.qsrec", [HEADER, step(0), step(1)])
    with open(path, "rb") as f:
        entries = list(msgpack.Unpacker(f, raw=False))
    assert [e["type"] for e in entries] == ["header", "step", "step"]
    assert np.array_equal(np.array([e["positions"] for e in entries[1:]]),
                          read_record(path).positions())


def test_read_header_reads_the_header_alone(tmp_path):
    from swarm_contract.record import read_header
    path = write(tmp_path / "r.qsrec", [HEADER, step(0), step(1)])
    with open(path, "ab") as f:
        f.write(b"\xc1 not msgpack")         # the rest is never read
    assert read_header(path) == HEADER
    with pytest.raises(RecordError, match="not a quietswarm record"):
        read_header(write(tmp_path / "s.qsrec", [step(0)]))
    with pytest.raises(RecordError, match="no such record"):
        read_header(tmp_path / "missing.qsrec")
