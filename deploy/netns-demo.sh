#!/usr/bin/env bash
# Two "hosts" on one machine: the world in one network namespace, the robots in another, joined
# by a veth pair. Nothing crosses loopback: this is the multi-machine path (needs root and ip).
#   deploy/netns-demo.sh [SCENARIO] [STEPS]
set -euo pipefail
cd "$(dirname "$0")/.."
SCENARIO=${1:-scenarios/open_field.toml}
STEPS=${2:-100}
WORLD_NS=qs-world-$$ ROBOT_NS=qs-robots-$$
WORLD_IP=10.231.$(( $$ % 200 )).1 ROBOT_IP=10.231.$(( $$ % 200 )).2
SWARM="$(pwd)/.venv/bin/swarm"
RECORD=${RECORD:-runs/netns-demo.qsrec}

cleanup() {
  ip netns pids "$ROBOT_NS" 2>/dev/null | xargs -r kill -9 2>/dev/null || true
  ip netns pids "$WORLD_NS" 2>/dev/null | xargs -r kill -9 2>/dev/null || true
  ip netns del "$WORLD_NS" 2>/dev/null || true
  ip netns del "$ROBOT_NS" 2>/dev/null || true
}
trap cleanup EXIT

ip netns add "$WORLD_NS"
ip netns add "$ROBOT_NS"
ip link add "qw$$" type veth peer name "qr$$"
ip link set "qw$$" netns "$WORLD_NS"
ip link set "qr$$" netns "$ROBOT_NS"
ip -n "$WORLD_NS" addr add "$WORLD_IP/24" dev "qw$$"
ip -n "$ROBOT_NS" addr add "$ROBOT_IP/24" dev "qr$$"
for ns in "$WORLD_NS" "$ROBOT_NS"; do ip -n "$ns" link set lo up; done
ip -n "$WORLD_NS" link set "qw$$" up
ip -n "$ROBOT_NS" link set "qr$$" up

N=$("$(pwd)/.venv/bin/python" -c "from swarm_contract.scenario import load_scenario; print(load_scenario('$SCENARIO').robots.count)")
ip netns exec "$WORLD_NS" "$SWARM" world "$SCENARIO" --listen "tcp/$WORLD_IP:7447" \
    --steps "$STEPS" --record "$RECORD" --quiet &
WORLD=$!
for _ in $(seq "$N"); do
  ip netns exec "$ROBOT_NS" "$SWARM" robot --connect "tcp/$WORLD_IP:7447" --join-timeout 60 &
done
wait "$WORLD"
wait
"$SWARM" check "$RECORD"
