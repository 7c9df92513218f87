"""`swarm export`: tidy tables whose per-slot table has (steps + 1) x robots rows, the same in
Parquet and CSV, loadable as docs/seeing.md says (pandas, polars); an MCAP file with Foxglove's
schemas and one message per step on each scene topic."""

from __future__ import annotations

import json

import pytest

from quietswarm.analysis.export import export_record
from quietswarm.analysis.run_data import load_record
from quietswarm.cli import main
from tests.records import synthetic_record

N, STEPS = 6, 40


@pytest.fixture
def record(tmp_path):
    return synthetic_record(tmp_path / "run.qsrec", n=N, steps=STEPS)


def test_parquet_tables(record, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    paths = export_record(record, tmp_path / "out", "parquet")
    assert sorted(p.name for p in paths) == ["events.parquet", "links.parquet", "run.json",
                                             "slots.parquet", "steps.parquet"]
    run = load_record(record)
    slots = pq.read_table(tmp_path / "out" / "slots.parquet")
    assert slots.num_rows == (STEPS + 1) * N
    assert slots.column_names == ["step", "t_s", "slot", "x", "y", "applied", "held", "latency_s",
                                  "compute_s", "mode", "leader"]
    assert set(slots.column("mode").to_pylist()) == {"blob", "line"}
    assert slots.column("latency_s").null_count == int((~run.applied).sum())   # no command: null
    links = pq.read_table(tmp_path / "out" / "links.parquet")
    assert links.num_rows == int(run.link_counts.sum())
    steps = pq.read_table(tmp_path / "out" / "steps.parquet")
    assert steps.num_rows == STEPS + 1 and steps.column("busy_s").null_count == 1     # step 0
    events = pq.read_table(tmp_path / "out" / "events.parquet")
    assert set(events.column("type").to_pylist()) == {"join", "leave", "fault", "refused"}
    info = json.loads((tmp_path / "out" / "run.json").read_text())
    assert info["n_robots"] == N and info["steps_recorded"] == STEPS + 1 and not info["truncated"]


def test_csv_matches_parquet_and_the_documented_loads_work(record, tmp_path):
    pd = pytest.importorskip("pandas")
    pl = pytest.importorskip("polars")
    export_record(record, tmp_path / "p", "parquet")
    export_record(record, tmp_path / "c", "csv")
    # as docs/seeing.md loads them
    slots = pd.read_parquet(tmp_path / "p" / "slots.parquet")
    from_csv = pd.read_csv(tmp_path / "c" / "slots.csv")
    assert len(slots) == len(from_csv) == (STEPS + 1) * N
    assert (slots["x"].to_numpy() == from_csv["x"].to_numpy()).all()          # repr: exact
    assert slots["latency_s"].isna().sum() == from_csv["latency_s"].isna().sum()
    lazy = pl.scan_parquet(tmp_path / "p" / "slots.parquet")
    per_mode = lazy.filter(pl.col("step") == STEPS).group_by("mode").len().collect()
    assert per_mode["len"].sum() == N
    links = pl.read_csv(tmp_path / "c" / "links.csv")
    assert links.columns == ["step", "i", "j"] and (links["i"] < links["j"]).all()


def test_a_cut_short_record_exports_its_whole_steps(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    rec = synthetic_record(tmp_path / "cut.qsrec", n=N, steps=STEPS, summary=False, cut=600)
    export_record(rec, tmp_path / "out", "parquet")
    steps = len(load_record(rec).step)
    assert pq.read_table(tmp_path / "out" / "slots.parquet").num_rows == steps * N
    assert json.loads((tmp_path / "out" / "run.json").read_text())["truncated"]


def test_mcap_opens_with_foxglove_schemas(record, tmp_path):
    pytest.importorskip("foxglove")
    reader = pytest.importorskip("mcap.reader")
    (path,) = export_record(record, tmp_path / "m", "mcap")
    with open(path, "rb") as f:
        summary = reader.make_reader(f).get_summary()
    counts = {c.topic: (summary.schemas[c.schema_id].name, summary.statistics.channel_message_counts[c.id])
              for c in summary.channels.values()}
    events = len([1 for _ in range(N)]) + 1 + 1 + 4      # joins, a leave, a fault, refused (k % 10 == 5)
    assert counts["/swarm/robots"] == ("foxglove.SceneUpdate", STEPS + 1)
    assert counts["/swarm/links"] == ("foxglove.SceneUpdate", STEPS + 1)
    assert counts["/swarm/arena"] == ("foxglove.SceneUpdate", 1)
    assert counts["/swarm/events"] == ("foxglove.Log", events)
    assert counts["/swarm/figures"][1] == STEPS + 1


def test_cli(record, tmp_path, capsys):
    assert main(["export", str(record), "--format", "csv", "--out", str(tmp_path / "x")]) == 0
    assert len(capsys.readouterr().out.split()) == 5
    assert main(["export", str(tmp_path / "nothing.qsrec")]) == 2
    assert "no such record file" in capsys.readouterr().err
