"""Deploying a swarm for real: hosts as network namespaces (netns.py, hosts.py, host_faults.py)
and containers (podman.py). Run as root; docs/deploy.md is the guide."""
