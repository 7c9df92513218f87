# quietswarm: `make run` and `make test` do all set-up on a fresh machine.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
RUNS   := runs

.PHONY: install run test test-fast test-slow test-browser replay faults bench bench-state soak timing-study demo-netns deploy-setup demo-containers demo-kube demo-hosts demo-cluster test-deploy clean autonomous-study cli-doc

install: $(STAMP)

$(STAMP): pyproject.toml world_server/_cone.c robot_agent/_answer.c swarm_contract/_wire_fast.c
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,export,notebook]'
	touch $(STAMP)

# The paper's corridor scenario: a world server (the Zenoh router) and 10 robot processes on loopback.
run: install
	$(BIN)/swarm run scenarios/paper_corridor.toml --record $(RUNS)/paper_corridor.qsrec
	$(BIN)/swarm check $(RUNS)/paper_corridor.qsrec --require-leader-end
	$(BIN)/swarm plot $(RUNS)/paper_corridor.qsrec

# Lint, types, then every tier but slow, browser and deploy (tests/conftest.py assigns the tiers).
test: install
	$(BIN)/ruff check .
	$(BIN)/mypy
	$(BIN)/python -m pytest -q

# The pure tier alone (no process, no socket), property tests at 10 examples each: under 30 s.
test-fast: install
	$(BIN)/python -m pytest -q -m pure --hypothesis-profile=fast

# Long end-to-end runs, not part of `make test`.
test-slow: install
	$(BIN)/python -m pytest -q -m slow

# The replay and the live view in headless Chromium (Debian's chromium; installed here if missing, as root).
test-browser: install
	command -v chromium >/dev/null || (apt-get update -qq && apt-get install -y -qq chromium)
	$(BIN)/python -m pytest -q -m browser

# The corridor run as a page that plays offline, an animation and tables (docs/seeing.md).
replay: install
	test -f $(RUNS)/paper_corridor.qsrec || $(BIN)/swarm run scenarios/paper_corridor.toml --record $(RUNS)/paper_corridor.qsrec
	$(BIN)/swarm replay $(RUNS)/paper_corridor.qsrec --out $(RUNS)/paper_corridor.html
	$(BIN)/swarm plot $(RUNS)/paper_corridor.qsrec --animate $(RUNS)/paper_corridor.gif
	$(BIN)/swarm export $(RUNS)/paper_corridor.qsrec --format parquet --out $(RUNS)/paper_corridor-tables

# The fault campaign: 500 short seeded runs with random mixes of faults (about half an hour).
faults: install
	$(BIN)/swarm faults scenarios/open_field.toml --runs 500 --seed 1000 --report docs/results/faults-campaign.md

# World and robots in two network namespaces (root): the multi-machine path on one box.
demo-netns: install
	deploy/netns-demo.sh scenarios/open_field.toml 100

# Deploying for real (root; docs/deploy.md). deploy-setup installs what is missing: podman, runc,
# catatonit, mmdebstrap, iproute2 (apt-get) and podman-compose (PyPI, into the venv).
deploy-setup: install
	deploy/setup-host.sh $(VENV)

# The world and identical robot replicas in containers (compose --scale), built from this tree;
# the record checked, every container and the network removed. ARGS="--fresh --rm-image" to
# time it from nothing and leave no image.
demo-containers: deploy-setup
	deploy/containers-demo.sh $(ARGS)

# deploy/kubernetes/ under podman kube play (root; docs/deploy.md, "Kubernetes"): the world's pod
# and a fleet of N robot pods from the rendered overlay, one robot pod deleted mid-run and a new
# one taking its slot; the record copied out and checked; every pod, the network, the Secrets and
# the volume removed. OVERLAY=locked for the locked bus.
OVERLAY ?= open
demo-kube: deploy-setup
	$(BIN)/python -m deploy.kube_demo --overlay $(OVERLAY) $(ARGS)

# Three hosts and more (network namespaces on our own bridge): routers on the robot hosts, and
# robots straight to the world; 100 and 200 robots at 100 ms (the table in docs/deploy.md).
demo-hosts: install
	$(BIN)/python -m deploy.hosts --sizes 100 200 $(ARGS)

# A 40-run fault campaign on a Dask cluster of hosts (network namespaces, root): a scheduler and
# 3 workers, one host killed mid-campaign; checked against the same seeds one after another, and
# every namespace and process removed (docs/cluster.md). A few minutes.
demo-cluster: install
	$(BIN)/python -m deploy.cluster_demo --runs 40 --workers 3 $(ARGS)

# The deployment's own faults, in containers and between hosts (slow tests, root; about 8 min).
test-deploy: deploy-setup
	$(BIN)/python -m pytest -q -m deploy tests/test_deploy.py tests/test_deploy_hosts.py tests/test_deploy_containers.py tests/test_deploy_kube.py

# Benchmarks (not part of `make test`): tick, bare Zenoh floor, the real swarm, memory.
bench: install
	$(BIN)/python -m benchmarks.report --preface benchmarks/performance_preface.md \
		--afterword benchmarks/performance_afterword.md --out docs/performance.md

# What the world's public state costs its tick at 300 robots (docs/wire.md, section 12), a few minutes.
bench-state: install
	$(BIN)/python -m benchmarks.state_cost --robots 300

# The free-running timing study (docs/timing.md): 8 configurations x 2 seeds, about 6 minutes.
timing-study: install
	$(BIN)/python -m benchmarks.free_running --seeds 2 --steps 300 --out docs/results

# The corridor study (docs/autonomous.md): 10 map families x 4 group sizes x 20 seeds x 3 switching
# modes and today's rule with round_corners, in-process; about 9 CPU-hours (docs/autonomous.md): run it
# under the shared lock with --workers where cores are free, or in parts (--sizes, --families, --merge).
autonomous-study: install
	flock /tmp/qs-heavy.lock nice -n 10 $(BIN)/python -m benchmarks.autonomous_study --seeds 20 \
		--sizes 5,10,20,40 --modes autonomous,preloaded,none,autonomous_corners

# docs/cli.md from the parser's own --help (tests/test_cli_reference.py fails when it is stale).
cli-doc: install
	$(BIN)/python -m quietswarm.cli_reference --out docs/cli.md

clean:
	rm -rf $(RUNS) .pytest_cache

# An hour under load (docs/performance.md, "Soak"): 300 robots at Δt = 100 ms, memory and applied
# share over time, plots in docs/results/. A shorter soak: make soak SOAK_MINUTES=10
SOAK_MINUTES ?= 60
soak: install
	$(BIN)/python -m benchmarks.soak --minutes $(SOAK_MINUTES) --wait-quiet 300 --markdown
