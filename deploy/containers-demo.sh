#!/usr/bin/env bash
# A world and N identical robot replicas in real containers (podman, as root): build the image
# from this repository, start them with compose (--scale robot=N), wait for the run's end,
# check the record, and remove every container and the network (the image too with --rm-image).
#   deploy/containers-demo.sh [--fresh] [--rm-image] [--secure DIR] [SCENARIO [STEPS]]
#     --fresh      start from nothing: remove the base image, the image and the wheels first
#     --rm-image   remove the image at the end (the base image is kept unless --fresh)
#     --secure DIR the locked bus (docs/security.md): DIR (made if missing, for the name `world`)
#                  mounted into the world's container, its robot.json5 alone into the robots'
# Prints the time from its start to a checked record. RECORD=path sets where the record goes.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
FRESH=0 RM_IMAGE=0 SECURE=""
while [[ $# -gt 0 ]]; do
  case $1 in
    --fresh) FRESH=1; shift ;;
    --rm-image) RM_IMAGE=1; shift ;;
    --secure) SECURE=${2:?--secure needs a directory}; shift 2 ;;
    -*) echo "containers-demo: unknown option $1" >&2; exit 2 ;;
    *) break ;;
  esac
done
SCENARIO=${1:-scenarios/paper_corridor.toml}
STEPS=${2:-}
RECORD=${RECORD:-runs/containers-demo.qsrec}
BASE=${BASE:-localhost/quietswarm-base:bookworm}
IMAGE=${IMAGE:-localhost/quietswarm:demo}
PROJECT=qs-demo-$$
PY="$ROOT/.venv/bin/python"
export CONTAINERS_CONF="$ROOT/deploy/containers.conf"
COMPOSE=("$ROOT/.venv/bin/podman-compose" --project-name "$PROJECT" -f deploy/compose.yaml)
cleanup() {
  "${COMPOSE[@]}" down --timeout 5 >/dev/null 2>&1 || true
  # compose down leaves nothing of a finished run; this catches a half-started one.
  podman ps -aq --filter "label=io.podman.compose.project=$PROJECT" | xargs -r podman rm -f >/dev/null 2>&1 || true
  podman network rm -f "${PROJECT}_default" >/dev/null 2>&1 || true
  if (( RM_IMAGE )); then podman rmi -f "$IMAGE" >/dev/null 2>&1 || true; fi
  [[ -z ${QS_SECURE_ROBOT:-} ]] || rm -rf "$QS_SECURE_ROBOT"
}
trap cleanup EXIT

if [[ -n $SECURE ]]; then
  # The locked bus: the world's container gets the whole folder, the robots' robot.json5 alone
  # (deploy/compose.secure.yaml). A folder that does not exist yet is made, for the name `world`.
  [[ -e $SECURE ]] || "$ROOT/.venv/bin/swarm" secure init "$SECURE" --host world >/dev/null
  [[ -f $SECURE/robot.json5 ]] || { echo "containers-demo: --secure $SECURE: no robot.json5 (swarm secure init)" >&2; exit 2; }
  export QS_SECURE=$(cd "$SECURE" && pwd)
  export QS_SECURE_ROBOT=$(mktemp -d)
  cp "$SECURE/robot.json5" "$QS_SECURE_ROBOT/"
  COMPOSE+=(-f deploy/compose.secure.yaml)
fi
for tool in podman "$ROOT/.venv/bin/podman-compose" mmdebstrap; do
  command -v "$tool" >/dev/null || { echo "containers-demo: $tool missing (make deploy-setup)" >&2; exit 2; }
done

START=$(date +%s.%N)
elapsed() { awk -v a="$START" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }'; }
if (( FRESH )); then
  podman rmi -f "$IMAGE" "$BASE" >/dev/null 2>&1 || true
  rm -f deploy/wheels/*.whl deploy/wheels/.built-from-pyproject
fi
deploy/base-image.sh "$BASE"
deploy/wheelhouse.sh
previous=$(podman image inspect --format '{{.Id}}' "$IMAGE" 2>/dev/null || true)
podman build --quiet -f deploy/Dockerfile --build-arg BASE="$BASE" -t "$IMAGE" . >/dev/null
# A rebuild moves the tag: the image it leaves untagged is ours, and of no more use.
if [[ -n $previous && $previous != $(podman image inspect --format '{{.Id}}' "$IMAGE") ]]; then
  podman rmi "$previous" >/dev/null 2>&1 || true
fi
echo "image $IMAGE: built at $(elapsed) s"

read -r N SCENARIO_STEPS DT < <("$PY" -c "import sys; from swarm_contract.scenario import load_scenario
s = load_scenario(sys.argv[1]); print(s.robots.count, s.run.steps, s.run.dt_s)" "$SCENARIO")
STEPS=${STEPS:-$SCENARIO_STEPS}
mkdir -p "$(dirname "$RECORD")"
rm -f "$RECORD"
export QS_IMAGE=$IMAGE QS_SCENARIO=$SCENARIO QS_STEPS=$STEPS QS_RUNS=$(cd "$(dirname "$RECORD")" && pwd)
export QS_RECORD=$(basename "$RECORD")
"${COMPOSE[@]}" up --detach --no-build --scale robot="$N" >/dev/null 2>&1
echo "world and $N robot containers: started at $(elapsed) s"

# The world ends when the run does; each robot on the world's stop (status 0, swarm robot --help).
world=${PROJECT}_world_1
timeout_s=$(awk -v n="$STEPS" -v dt="$DT" 'BEGIN { printf "%d", 60 + 3 * n * dt }')
WORLD_STATUS=$(timeout "$timeout_s" podman wait "$world") || { echo "containers-demo: the world did not end within $timeout_s s" >&2; podman logs --tail 20 "$world" >&2; exit 1; }
podman logs "$world" 2>&1 | sed 's/^/[world] /'
failed=0
for c in $(podman ps -aq --filter "label=io.podman.compose.project=$PROJECT" --filter "label=io.podman.compose.service=robot"); do
  status=$(timeout 30 podman wait "$c") || status="still running"
  [[ $status == 0 ]] || { echo "robot container $(podman inspect --format '{{.Name}}' "$c"): status $status" >&2; failed=1; }
done
[[ $WORLD_STATUS == 0 ]] || { echo "containers-demo: the world's status: $WORLD_STATUS" >&2; exit 1; }
(( failed == 0 )) || exit 1
"$ROOT/.venv/bin/swarm" check "$RECORD"
echo "from nothing to a checked record: $(elapsed) s ($N robots, $STEPS steps; record $RECORD)"
