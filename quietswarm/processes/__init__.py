"""The processes of a run on this machine: the world and its robot fleet.

    launch.py          `swarm run` / `swarm world`: the world, and the fleet when asked for
    supervisor.py      the fleet: start, label output, shut down (SIGINT, SIGTERM, SIGKILL)
    spawner.py         the small process that forks robots (no Zenoh session, one thread)
    process_faults.py  late, crashed, restarted and paused robots at given steps
    ports.py           a free port outside the kernel's ephemeral range
"""
