# The locked bus on top of deploy/compose.yaml (docs/security.md):
#   podman-compose -f deploy/compose.yaml -f deploy/compose.secure.yaml up --scale robot=10
# QS_SECURE: the folder `swarm secure init DIR --host world` wrote, mounted read-only into the
# world's container; QS_SECURE_ROBOT: a folder holding that folder's robot.json5 alone, mounted
# into the robots' (a robot needs nothing else). deploy/containers-demo.sh --secure DIR does it.
services:
  world:
    command: ["world", "${QS_SCENARIO:-scenarios/paper_corridor.toml}", "--steps", "${QS_STEPS:-1200}",
              "--listen", "tls/0.0.0.0:7447", "--record", "/runs/${QS_RECORD:-containers.qsrec}", "--quiet",
              "--secure", "/secure"]
    volumes: ["${QS_SECURE:?the locked bus's folder}:/secure:ro"]
  robot:
    command: ["robot", "--connect", "tls/world:7447", "--join-timeout", "${QS_JOIN_TIMEOUT:-60}",
              "--secure", "/secure"]
    volumes: ["${QS_SECURE_ROBOT:?a folder with robot.json5 alone}:/secure:ro"]
