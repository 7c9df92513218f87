# A world and N identical robot replicas on one network (the build context is the repository):
#   podman-compose -f deploy/compose.yaml up --scale robot=10      (podman-compose >= 1.6)
#   docker compose -f deploy/compose.yaml up --build --scale robot=10
# `make demo-containers` drives it (deploy/containers-demo.sh). The record lands in QS_RUNS
# (default: the repository's runs/). Every QS_ variable has a default; the robot count must
# be the scenario's (the world waits for that many).
x-quietswarm: &quietswarm
  image: ${QS_IMAGE:-localhost/quietswarm:latest}
  build:
    context: ..
    dockerfile: deploy/Dockerfile
    args: { BASE: "${QS_BASE:-python:3.11-slim}" }
  # Python as PID 1 ignores SIGTERM: an init passes it on (and `stop` does not wait 10 s).
  init: true

services:
  world:
    <<: *quietswarm
    command: ["world", "${QS_SCENARIO:-scenarios/paper_corridor.toml}", "--steps", "${QS_STEPS:-1200}",
              "--listen", "tcp/0.0.0.0:7447", "--record", "/runs/${QS_RECORD:-containers.qsrec}", "--quiet"]
    volumes: ["${QS_RUNS:-../runs}:/runs"]
    # Lets the world's stall watchers run SCHED_FIFO, so that time the host takes is given
    # back to late robots (docs/timing.md, "Host stalls"); without it they only record.
    cap_add: [SYS_NICE]
  robot:
    <<: *quietswarm
    command: ["robot", "--connect", "tcp/world:7447", "--join-timeout", "${QS_JOIN_TIMEOUT:-60}"]
    depends_on: [world]
