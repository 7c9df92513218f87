# A world and N identical robot replicas on one Docker network:
#   docker compose -f deploy/compose.yaml up --scale robot=10
# (build context is the repository root; the record lands in ./runs on the host)
services:
  world:
    build: { context: .., dockerfile: deploy/Dockerfile }
    entrypoint: ["swarm", "world", "scenarios/paper_corridor.toml",
                 "--listen", "tcp/0.0.0.0:7447", "--record", "/runs/paper_corridor.qsrec", "--quiet"]
    volumes: ["../runs:/runs"]
    # Lets the world's stall watchers run SCHED_FIFO, so that time the host takes is given
    # back to late robots (docs/timing.md, "Host stalls"); without it they only record.
    cap_add: [SYS_NICE]
  robot:
    build: { context: .., dockerfile: deploy/Dockerfile }
    entrypoint: ["swarm", "robot", "--connect", "tcp/world:7447", "--join-timeout", "120"]
    depends_on: [world]
