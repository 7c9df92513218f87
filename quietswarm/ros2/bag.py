"""A record as a ROS 2 bag (`swarm export RECORD --format ros2bag`): a folder with metadata.yaml
and one MCAP file (ros2msg schemas, CDR messages), written with `rosbags`, which `ros2 bag play`
and Foxglove's ROS 2 support open.

The same topics as `swarm ros2` (quietswarm/ros2/messages.py), one message of each a recorded
step: /swarm/poses (PoseArray), /swarm/markers (MarkerArray), /tf (world -> slot_k) and /clock.
Messages are stamped with the simulated time (step x dt, as /clock says); they are logged at the
world's wall clock as a recording would be (the export's log times: quietswarm.analysis.mcap_export).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from quietswarm.analysis.frames import Frames
from quietswarm.analysis.mcap_export import log_times_ns
from quietswarm.ros2.messages import TOPICS, Arena, Period, Ros2Messages, sim_time_ns, topic_hashes
from swarm_contract.errors import BadInput


def arena_of_record(frames: Frames) -> Arena:
    h = frames.run.header
    dim = frames.positions.shape[-1]
    return Arena(n=frames.n, leader=int(h.get("leader", -1)), dt_s=float(h.get("dt") or 0.0),
                 robot_diameter=float(h.get("robot_diameter", 1.5)),
                 walls=np.array(h.get("walls") or [], dtype=float).reshape(-1, 2, 2),
                 waypoints=np.array(h.get("leader_path") or [], dtype=float).reshape(-1, dim),
                 costs=tuple(frames.mode_names))


def write_ros2bag(frames: Frames, path: Path, distro: str = "jazzy") -> Path:
    """Write the bag folder at `path` (replacing one there); returns it."""
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer
    except ImportError:
        raise BadInput("--format ros2bag needs rosbags (pip install 'quietswarm[export]')") from None
    from quietswarm.ros2.type_hash import type_store
    store = type_store(distro)
    messages = Ros2Messages(arena_of_record(frames), store)
    hashes = topic_hashes(store)
    if path.exists():
        shutil.rmtree(path)
    log_ns = log_times_ns(frames)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as bag:
        connections = {topic: bag.add_connection(topic, ros_type, msgdef=messages.msgdef(topic),
                                                 rihs01=hashes[topic])
                       for topic, ros_type in TOPICS.items()}
        for k in range(len(frames)):
            step = int(frames.step[k])
            period = Period(step, frames.positions[k], frames.run.links[k], frames.modes[k])
            stamp = sim_time_ns(messages.arena, step, float(frames.t_s[k]))
            for topic, payload in messages.all(period, stamp).items():
                bag.write(connections[topic], log_ns[k], payload)
    return path
