"""`swarm plot`: the figures are written from small synthetic records, with and without walls,
faults, a summary, or a whole last entry."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from quietswarm.analysis.plots import plot_record, snapshot_indices
from quietswarm.commands.plot import add_plot_parser, cmd_plot
from swarm_contract.record import FORMAT, VERSION, RecordWriter, read_record

N = 4
ARENA = [[[-20.0, -10.0], [20.0, -10.0]], [[20.0, -10.0], [20.0, 10.0]],
         [[20.0, 10.0], [-20.0, 10.0]], [[-20.0, 10.0], [-20.0, -10.0]]]


def write_record(path: Path, walls=ARENA, steps: int = 12, summary: bool = True,
                 faults: bool = False, cut: int = 0) -> Path:
    start = np.array([[-15.0, 0.0], [-12.0, 3.0], [-12.0, -3.0], [-9.0, 0.0]])
    w = RecordWriter(path)
    w.write({"type": "header", "format": FORMAT, "version": VERSION, "n_robots": N, "leader": 3,
             "dim": 2, "dt": 0.05, "steps": steps, "dmax": 30.0, "dm": 29.1,
             "robot_diameter": 1.5, "walls": walls, "leader_path": [[0.0, 0.0], [10.0, 5.0]],
             "initial_positions": start.tolist()})
    for k in range(steps + 1):
        pos = start + [k * 0.8, 0.1 * k]
        links = [[0, 1], [0, 2], [1, 3], [2, 3]] + ([[1, 2]] if k % 3 else [])
        w.write({"type": "step", "step": k, "t": k * 0.05, "positions": pos.tolist(),
                 "applied": [k > 0] * N, "links": links})
        if faults and k in (4, 9):
            w.write({"type": "fault", "step": k, "kind": "kill" if k == 4 else "drop", "slot": 1})
    if summary:
        w.write({"type": "summary", "reason": "completed", "steps": steps})
    w.close()
    if cut:
        data = path.read_bytes()
        path.write_bytes(data[:-cut])
    return path


def check_pngs(paths, folder: Path, stem: str) -> None:
    assert [p.name for p in paths] == [f"{stem}-snapshots.png", f"{stem}-links.png"]
    for p in paths:
        assert p.parent == folder
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 2000


def test_writes_both_figures_next_to_the_record(tmp_path):
    rec = write_record(tmp_path / "run.qsrec", faults=True)
    check_pngs(plot_record(rec), tmp_path, "run")


def test_out_dir_steps_and_no_links(tmp_path):
    rec = write_record(tmp_path / "run.qsrec")
    out = tmp_path / "figs"
    check_pngs(plot_record(rec, out_dir=out, snapshot_steps=[0, 5, 12], links=False), out, "run")


def test_record_without_walls(tmp_path):
    rec = write_record(tmp_path / "open.qsrec", walls=[])
    check_pngs(plot_record(rec, snapshots=3), tmp_path, "open")


def test_truncated_record_without_summary(tmp_path):
    rec = write_record(tmp_path / "cut.qsrec", summary=False, cut=7)
    record = read_record(rec)
    assert record.summary is None and len(record.steps) == 12     # the cut last step is gone
    check_pngs(plot_record(rec), tmp_path, "cut")


def test_snapshot_choice(tmp_path):
    record = read_record(write_record(tmp_path / "r.qsrec"))
    assert snapshot_indices(record) == [0, 3, 6, 9, 12]
    assert snapshot_indices(record, count=1) == [0]
    assert snapshot_indices(record, steps=[12, 2]) == [12, 2]
    with pytest.raises(ValueError):
        snapshot_indices(record, steps=[99])


def test_cli_parser_and_command(tmp_path, capsys):
    rec = write_record(tmp_path / "cli.qsrec")
    parser = argparse.ArgumentParser(prog="swarm")
    add_plot_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["plot", str(rec), "--at", "0,6,12", "--no-links",
                              "--out", str(tmp_path / "o")])
    assert args.at == [0, 6, 12] and not args.links
    assert cmd_plot(args) == 0
    printed = capsys.readouterr().out.split()
    assert [Path(p).name for p in printed] == ["cli-snapshots.png", "cli-links.png"]
    with pytest.raises(SystemExit):
        parser.parse_args(["plot", str(rec), "--at", "1", "--snapshots", "3"])
