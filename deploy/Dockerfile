# One image for both sides: `swarm world ...`, `swarm robot ...` or `swarm router ...` (robots
# are identical replicas: they start without identity and the world hands each a slot).
# Build context: the repository root.
#   docker build -f deploy/Dockerfile .                                   (Python from a registry)
#   podman build -f deploy/Dockerfile --build-arg BASE=localhost/quietswarm-base:bookworm .
# BASE is any image with Python >= 3.11 and its venv module; deploy/base-image.sh makes one
# where no registry is reachable. With wheels in deploy/wheels/ (deploy/wheelhouse.sh), pip
# installs from them alone and the build needs no network; without, it uses the package index.
ARG BASE=python:3.11-slim
FROM ${BASE}
RUN python3 -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH PYTHONUNBUFFERED=1
WORKDIR /opt/quietswarm
# The dependencies (and the build backend) before the code, so a change to the code reuses
# their layer; pyproject.toml names them.
COPY deploy/wheels/ /tmp/wheels/
COPY pyproject.toml README.md ./
RUN deps=$(python3 -c "import tomllib; p = tomllib.load(open('pyproject.toml', 'rb')); \
                       print(' '.join(p['project']['dependencies'] + p['build-system']['requires']))") && \
    if ls /tmp/wheels/*.whl >/dev/null 2>&1; \
    then pip install --no-cache-dir --no-index --find-links /tmp/wheels $deps; \
    else pip install --no-cache-dir $deps; fi
COPY swarm_contract swarm_contract
COPY swarm_runtime swarm_runtime
COPY robot_agent robot_agent
COPY world_server world_server
COPY quietswarm quietswarm
COPY scenarios scenarios
# The dependencies are in place: the project alone, with no build isolation (and so no network).
RUN pip install --no-cache-dir --no-deps --no-build-isolation .
# The world's port (swarm world --listen tcp/0.0.0.0:7447; robots --connect to it).
EXPOSE 7447
ENTRYPOINT ["swarm"]
