# One image for both sides: `swarm world ...` or `swarm robot ...` (robots are identical
# replicas: they start without identity and the world hands each a slot).
FROM python:3.11-slim
WORKDIR /opt/quietswarm
COPY pyproject.toml README.md ./
COPY swarm_contract swarm_contract
COPY robot_agent robot_agent
COPY world_server world_server
COPY quietswarm quietswarm
COPY scenarios scenarios
RUN pip install --no-cache-dir .
ENV PYTHONUNBUFFERED=1
ENTRYPOINT ["swarm"]
