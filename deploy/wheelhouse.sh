#!/usr/bin/env bash
# Wheels of the project's dependencies (and its build backend) in deploy/wheels/, built with
# this machine's pip: an image build then installs from them alone, with no network and no
# certificates (deploy/Dockerfile). The wheels match the image's Python only if the host's is
# the same minor version (3.11 here and in deploy/base-image.sh's Debian 12).
#   deploy/wheelhouse.sh [PIP]      (default .venv/bin/pip)
set -euo pipefail
cd "$(dirname "$0")/.."
PIP=${1:-.venv/bin/pip}
PY=$(dirname "$PIP")/python
STAMP=deploy/wheels/.built-from-pyproject
if [[ $STAMP -nt pyproject.toml ]]; then
  echo "wheels: up to date in deploy/wheels/"
  exit 0
fi
read -r -a DEPS < <("$PY" -c "import tomllib; p = tomllib.load(open('pyproject.toml', 'rb')); \
                               print(' '.join(p['project']['dependencies'] + p['build-system']['requires']))")
"$PIP" wheel --quiet --wheel-dir deploy/wheels "${DEPS[@]}"
touch "$STAMP"
echo "wheels: $(ls deploy/wheels/*.whl | wc -l) in deploy/wheels/ ($(du -sh deploy/wheels | cut -f1))"
