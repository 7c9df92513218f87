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
    assert slots.column_names == ["step", "sim_t_s", "wall_t_s", "slot", "x", "y", "vx", "vy", "speed",
                                  "heading_deg", "step_x", "step_y", "applied", "held", "latency_s",
                                  "compute_s", "mode", "leader"]
    assert slots.column("step_x").null_count == slots.num_rows      # no --record-scans: no step asked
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
    assert links.columns == ["step", "sim_t_s", "wall_t_s", "i", "j"] and (links["i"] < links["j"]).all()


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


def test_one_time_base_and_units_in_every_table(record, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    export_record(record, tmp_path / "p", "parquet")
    for name in ("slots", "links", "events", "steps"):
        table = pq.read_table(tmp_path / "p" / f"{name}.parquet")
        assert {"sim_t_s", "wall_t_s"} <= set(table.column_names), name
        units = json.loads(table.schema.metadata[b"units"])
        assert units["sim_t_s"] == units["wall_t_s"] == "s", name
        steps, sim = table.column("step").to_numpy(), table.column("sim_t_s").to_numpy()
        assert (abs(sim - steps * 0.05) < 1e-12).all(), name      # step x dt


def test_recorded_scans_become_tables(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    rec = synthetic_record(tmp_path / "s.qsrec", n=N, steps=STEPS, scans=True, beams=8)
    paths = export_record(rec, tmp_path / "p", "parquet")
    assert {"scans.parquet", "beams.parquet", "commands.parquet"} <= {p.name for p in paths}
    run = load_record(rec)
    scans = pq.read_table(tmp_path / "p" / "scans.parquet").to_pandas()
    k, slot = 10, 0
    mine = scans[(scans.step == k) & (scans.slot == slot)]
    # the points drawn from where the robot stood land on its neighbours' true positions
    assert len(mine) and ((mine[["world_x", "world_y"]].to_numpy()[:, None, :] - run.positions[k][None]) ** 2
                          ).sum(-1).min(axis=1).max() < 1e-18
    commands = pq.read_table(tmp_path / "p" / "commands.parquet").to_pandas()
    assert len(commands) == int(run.applied.sum()) and (commands.seq == commands.step - 1).all()
    assert commands.applied.all() and (commands.clamp_bound > 0).all()
    beams = pq.read_table(tmp_path / "p" / "beams.parquet")
    assert beams.num_rows == 8 * len(scans.groupby(["step", "slot"]).size())
    slots = pq.read_table(tmp_path / "p" / "slots.parquet").to_pandas()
    assert slots.step_x.notna().sum() == len(commands)


def test_mcap_has_poses_frames_labels_and_each_robots_scan(tmp_path):
    pytest.importorskip("foxglove")
    pytest.importorskip("google.protobuf")
    from tests.foxglove_decode import read_mcap
    rec = synthetic_record(tmp_path / "s.qsrec", n=N, steps=STEPS, scans=True, beams=8)
    (path,) = export_record(rec, tmp_path / "m", "mcap")
    run = load_record(rec)
    topics = read_mcap(path)
    leader = N - 1
    # one time base: log time = step x dt
    assert [t for t, _ in topics["/tf"]] == [round(k * 0.05 * 1e9) for k in range(STEPS + 1)]
    tf = topics["/tf"][7][1]
    assert [t.child_frame_id for t in tf.transforms] == [f"slot_{i}" for i in range(N)]
    assert abs(tf.transforms[3].translation.x - run.positions[7, 3, 0]) < 1e-12
    poses = topics["/swarm/poses"][7][1]
    assert poses.frame_id == "world" and len(poses.poses) == N
    assert topics["/swarm/leader"][7][1].pose.position.x == poses.poses[leader].position.x
    robots = topics["/swarm/robots"][7][1]
    labels = [e.texts[0].text for e in robots.entities]
    assert labels[leader] == f"{leader} leader" and labels[0] == "0"
    cloud = topics["/swarm/scans/slot_0"][7][1]
    assert cloud.frame_id == "slot_0" and cloud.point_stride == 12
    assert len(cloud.data) == 12 * len(load_seen_points(run, 7, 0))
    assert len(topics["/swarm/beams/slot_0"][7][1].ranges) == 8
    assert len(topics["/swarm/scans/slot_2"]) == 20          # slot 2 left at step 20: no more scans
    figures = topics["/swarm/figures"][7][1]
    assert figures["sim_t_s"] == 7 * 0.05 and figures["wall_t_s"] == run.t_s[7]
    layout = json.loads((tmp_path / "m" / "s.layout.json").read_text())
    panel = layout["content"]["items"][0]["content"]
    assert panel["panelType"] == "ThreeDee" and panel["config"]["cameraState"]["phi"] == 0.0
    assert panel["config"]["topics"]["/swarm/scans/slot_0"]["visible"]
    assert not panel["config"]["topics"]["/swarm/scans/slot_1"]["visible"]


def load_seen_points(run, k, slot):
    from quietswarm.analysis.scan_data import run_seen
    return run_seen(run).scans[k][slot].points


def test_rrd_is_a_rerun_recording_rerun_itself_verifies(tmp_path):
    pytest.importorskip("rerun")
    import shutil
    import subprocess
    import sys
    from pathlib import Path
    rerun = shutil.which("rerun", path=str(Path(sys.executable).parent))
    if rerun is None:
        pytest.skip("no rerun command beside this Python")
    rec = synthetic_record(tmp_path / "s.qsrec", n=N, steps=STEPS, scans=True)
    (path,) = export_record(rec, tmp_path / "r", "rrd")
    verified = subprocess.run([rerun, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120)
    assert verified.returncode == 0, verified.stderr[-2000:]
    printed = subprocess.run([rerun, "rrd", "print", str(path)], capture_output=True, text=True, timeout=120)
    for entity in ("/world/robots", "/world/links", "/world/arena", "/world/scans/slot_0", "/world/commands",
                   "/events", "/figures/links"):
        assert entity in printed.stdout, entity
