# The locked bus on top of deploy/compose.yaml (docs/security.md; issue 13):
#   podman-compose -f deploy/compose.yaml -f deploy/compose.secure.yaml up --scale robot=10
# QS_SECURE is the directory `swarm secure init DIR --host world` wrote; it is mounted
# read-only at /secure in every container. deploy/containers-demo.sh --secure DIR adds this file.
# TODO(issue 13): exercised once `swarm world/robot --secure` exist; until then the demo refuses
# --secure in one line.
services:
  world:
    command: ["world", "${QS_SCENARIO:-scenarios/paper_corridor.toml}", "--steps", "${QS_STEPS:-1200}",
              "--listen", "tls/0.0.0.0:7447", "--record", "/runs/${QS_RECORD:-containers.qsrec}", "--quiet",
              "--secure", "/secure"]
    volumes: ["${QS_SECURE:?QS_SECURE: the --secure directory}:/secure:ro"]
  robot:
    command: ["robot", "--connect", "tls/world:7447", "--join-timeout", "${QS_JOIN_TIMEOUT:-60}",
              "--secure", "/secure"]
    volumes: ["${QS_SECURE:?QS_SECURE: the --secure directory}:/secure:ro"]
