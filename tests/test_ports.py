"""The port `swarm run` gives its world: free now, and outside the range the kernel hands to
outgoing connections (so none of them, a robot's included, can be given it meanwhile)."""

from __future__ import annotations

import random
import socket

from quietswarm.processes.ports import LOWEST, TRIES, candidate_ports, ephemeral_range, free_tcp_port


def test_candidates_lie_below_the_ephemeral_range_where_there_is_room():
    ports = candidate_ports(random.Random(1), 32768, 60999)
    assert len(ports) == TRIES and all(LOWEST <= p < 32768 for p in ports)


def test_candidates_lie_above_it_when_it_starts_low():
    ports = candidate_ports(random.Random(1), 1024, 50000)
    assert ports and all(50000 < p <= 65535 for p in ports)


def test_no_candidates_when_the_range_takes_nearly_every_port():
    assert candidate_ports(random.Random(1), 1024, 65000) == []


def test_the_range_is_read_from_the_kernel_and_defaults_where_unreadable(tmp_path):
    kernel = tmp_path / "range"
    kernel.write_text("20000\t40000\n")
    assert ephemeral_range(str(kernel)) == (20000, 40000)
    assert ephemeral_range(str(tmp_path / "missing")) == (32768, 60999)
    kernel.write_text("garbage\n")
    assert ephemeral_range(str(kernel)) == (32768, 60999)


def test_the_port_is_free_and_outside_the_kernels_range():
    low, high = ephemeral_range()
    port = free_tcp_port(random.Random(7))
    assert not low <= port <= high
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", port))         # nothing holds it


def test_a_taken_candidate_is_passed_over():
    first = free_tcp_port(random.Random(3))
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as holder:
        holder.bind(("127.0.0.1", first))
        holder.listen()
        assert free_tcp_port(random.Random(3)) != first
