#!/usr/bin/env bash
# A Debian base image for deploy/Dockerfile on a machine that reaches no image registry:
# mmdebstrap makes a root filesystem (Python 3.11 and venv, nothing else) from this machine's
# own apt sources, and `podman import` turns it into an image. Kept once made.
#   deploy/base-image.sh [IMAGE]        (root; default localhost/quietswarm-base:bookworm)
set -euo pipefail
IMAGE=${1:-localhost/quietswarm-base:bookworm}
export CONTAINERS_CONF=${CONTAINERS_CONF:-$(cd "$(dirname "$0")" && pwd)/containers.conf}
if podman image exists "$IMAGE"; then
  echo "base image $IMAGE: already made"
  exit 0
fi
# The host's sources (deb822) if it has them, so the image comes from where the host's packages do.
SOURCES=()
[[ -f /etc/apt/sources.list.d/debian.sources ]] && SOURCES=(/etc/apt/sources.list.d/debian.sources)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mmdebstrap --quiet --variant=minbase --include=python3,python3-venv \
  bookworm "$work/rootfs.tar" "${SOURCES[@]}"
podman import --quiet --change 'CMD ["/bin/bash"]' "$work/rootfs.tar" "$IMAGE" >/dev/null
echo "base image $IMAGE: made ($(du -h "$work/rootfs.tar" | cut -f1) root filesystem)"
