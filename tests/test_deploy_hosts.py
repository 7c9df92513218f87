"""Several hosts on one machine (network namespaces on our own bridge, root): routed and direct,
and faults between hosts. Each run's record is checked; nothing is left behind."""

from __future__ import annotations

import os
import shutil

import pytest

from deploy import host_faults
from deploy.hosts import Layout, run_layout
from deploy.netns import leftovers

pytestmark = [pytest.mark.deploy,
              pytest.mark.skipif(os.geteuid() != 0 or not all(shutil.which(t) for t in ("ip", "tc", "unshare")),
                                 reason="needs root, ip, tc and unshare")]


def no_namespace_left():
    assert leftovers(f"{os.getpid() % 100000}") == []


@pytest.mark.parametrize("routed", [True, False], ids=["routed", "direct"])
def test_a_run_on_three_hosts(tmp_path, routed):
    r = run_layout(Layout(30, 2, routed, steps=60), tmp_path)
    assert r["ok"], r["report"]
    assert r["world_status"] == 0 and all(v == [0] for v in r["exits"].values()), r["exits"]
    assert r["connections"] == (2 if routed else 30)     # one per robot host, or one per robot
    # routed, a robot host's one link is its router's to the world (routers do not mesh)
    assert r["leaving"] == ({"h1": 1, "h2": 1} if routed else {"h1": 15, "h2": 15}), r["leaving"]
    no_namespace_left()


@pytest.mark.parametrize("routed", [True, False], ids=["routed", "direct"])
def test_a_run_on_three_hosts_on_the_locked_bus(tmp_path, routed):
    """Direct, the world's router holds the lock; routed, each robot host's router holds it too."""
    from deploy.hosts import make_material
    r = run_layout(Layout(20, 2, routed, steps=40, secure=make_material(tmp_path / "material")), tmp_path)
    assert r["ok"], r["report"]
    assert r["world_status"] == 0 and all(v == [0] for v in r["exits"].values()), r["exits"]
    assert r["connections"] == (2 if routed else 20)
    no_namespace_left()


@pytest.mark.parametrize("mode", ["routed", "direct"])
def test_a_robot_host_cut_off_for_two_seconds(tmp_path, mode):
    r = host_faults.cut(mode, robots=30, steps=160, out=tmp_path)
    assert host_faults.verdict(r) == []
    # its robots missed their commands and stood still; the others carried on
    assert r["during"]["share"] == 0.0 and r["during"]["moved"] == 0.0, r["during"]
    assert r["during"]["others_share"] > 0.9, r["during"]
    assert r["gap_steps"] >= 15
    assert r["all_back"], r["back_s"]       # and every one of them applied commands again
    no_namespace_left()


def test_a_robot_host_squeezed_by_tbf(tmp_path):
    r = host_faults.squeeze("250kbit", "routed", robots=30, steps=120, out=tmp_path)
    assert host_faults.verdict(r) == []
    assert r["during"]["share"] < r["during"]["others_share"], r["during"]
    assert r["all_back"], r["back_s"]
    no_namespace_left()


def test_a_robot_hosts_router_killed_and_restarted(tmp_path):
    r = host_faults.router_restart(robots=30, steps=160, out=tmp_path)
    assert host_faults.verdict(r) == []
    h1 = len(r["h1_slots"])
    assert r["leaves"] == h1 and r["rejoins"] == h1     # every robot behind it left and came back
    assert r["during"]["moved"] == 0.0 and r["during"]["others_share"] > 0.9, r["during"]
    assert r["all_back"], r["back_s"]
    no_namespace_left()
