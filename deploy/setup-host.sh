#!/usr/bin/env bash
# What the deployment demos and tests need on this machine (root, Debian): podman with runc
# (crun fails on hybrid cgroups), catatonit (the containers' init), mmdebstrap (a base image
# where no registry is reachable), iproute2 (namespaces, veth, bridge, tbf, ss). Installs only
# what is missing; podman-compose >= 1.6 (for --scale) goes into the project's venv from PyPI.
#   deploy/setup-host.sh [VENV]        (default .venv)
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${1:-.venv}
[[ $(id -u) == 0 ]] || { echo "setup-host: needs root (apt-get, podman)" >&2; exit 2; }
want=(podman runc catatonit mmdebstrap iproute2)
missing=()
for pkg in "${want[@]}"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
if (( ${#missing[@]} )); then
  echo "setup-host: installing ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
fi
"$VENV/bin/python" -c "import podman_compose" 2>/dev/null ||
  "$VENV/bin/pip" install --quiet 'podman-compose>=1.6'
echo "setup-host: podman $(podman --version | awk '{print $3}'), $("$VENV/bin/podman-compose" --version | head -1)"
