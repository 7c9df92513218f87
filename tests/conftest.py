"""Fixtures, the hypothesis profile and the test tiers. Shared helpers are in tests/helpers.py.

Every test gets exactly one tier marker (pyproject.toml lists them):
    pure      no process, no socket, well under a second: `make test-fast` runs these alone
    process   real OS processes or real Zenoh sessions over loopback; and in-process work of
              seconds (whole runs, figures drawn: HEAVY), which would make test-fast slow
    slow      long end-to-end runs (make test-slow)
    browser   headless Chromium (make test-browser)
    deploy    containers, network namespaces, root (make test-deploy)
A tier marker on the test or its module wins; else a test that reaches a process-starting name
(PROCESS_NAMES, through the module's own functions) or is listed in HEAVY is `process`; else its
file's FILE_TIERS entry. tests/test_tiers.py fails for a test file missing from FILE_TIERS, and a `pure` test
that starts a process or opens a Zenoh session fails on the spot.
"""

from __future__ import annotations

import ast
import functools
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from tests.helpers import Procs

# Property tests draw from a fixed seed (the same examples on every run, so CI cannot be
# flaky by luck) and have no per-example deadline nor a check that generation is fast (this
# 2-core machine is often loaded).
settings.register_profile("quietswarm", derandomize=True, deadline=None, database=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("quietswarm")
# `make test-fast` (--hypothesis-profile=fast) draws at most FAST_EXAMPLES per property, even
# where a test asks for more; `make test` draws every test's full count.
FAST_EXAMPLES = 10
settings.register_profile("fast", parent=settings.get_profile("quietswarm"), max_examples=FAST_EXAMPLES)

TIERS = ("pure", "process", "slow", "browser", "deploy")

# The tier of a file's tests that neither carry a marker nor reach PROCESS_NAMES.
FILE_TIERS = {
    "test_animate.py": "pure", "test_fast_answer.py": "pure", "test_wire_fast.py": "pure",
    "test_realtime_arm.py": "pure",
    "test_answer_memory.py": "pure", "test_api.py": "process",
    "test_autoswitch_math.py": "pure", "test_browser.py": "browser", "test_cli_errors.py": "pure",
    "test_clock_domain.py": "pure", "test_cone_kernel.py": "pure", "test_deploy.py": "deploy",
    "test_deploy_containers.py": "deploy", "test_deploy_hosts.py": "deploy", "test_end_to_end.py": "process",
    "test_export.py": "pure", "test_faults.py": "pure", "test_invariants.py": "pure", "test_layers.py": "pure",
    "test_locked_bus.py": "process", "test_maps.py": "pure", "test_memory_policy.py": "pure",
    "test_memtrace.py": "pure", "test_motion.py": "pure", "test_plots.py": "process", "test_ports.py": "pure",
    "test_proctitle.py": "process", "test_rangefinder.py": "pure", "test_record.py": "pure",
    "test_replay.py": "pure", "test_responder.py": "pure", "test_router.py": "process",
    "test_scenario.py": "pure", "test_scenario_walls.py": "pure", "test_secure_runs.py": "process",
    "test_sensing.py": "pure", "test_spawner.py": "process", "test_stall.py": "pure",
    "test_stallwatch.py": "process", "test_state_message.py": "pure", "test_steering_math.py": "pure",
    "test_tiers.py": "pure", "test_timing_report.py": "pure", "test_view.py": "process",
    "test_wall_math.py": "pure", "test_wire.py": "pure", "test_wire_conformance.py": "process",
    "test_wire_ranges.py": "pure", "test_world_finish.py": "process", "test_world_parts.py": "pure",
    "test_world_silence.py": "pure", "test_zenoh_session.py": "process",
    "test_kubernetes.py": "process", "test_fleet.py": "process", "test_deploy_kube.py": "deploy",
    "test_docs_links.py": "pure", "test_cli_reference.py": "pure", "test_ros2.py": "pure",
    "test_ros2_live.py": "process", "test_processes.py": "pure", "test_cluster.py": "process",
    "test_browser_seen.py": "browser", "test_live_events.py": "process", "test_record_scans.py": "process",
    "test_run_view.py": "browser", "test_view_foxglove.py": "process", "test_period_parts.py": "pure",
}
# A test that names one of these (or calls a function of its module that does) runs processes.
PROCESS_NAMES = frozenset({"procs", "run_swarm", "SWARM", "subprocess", "Popen", "open_session",
                           "run_scenario", "run_world", "WorldServer", "HostStalls"})
# In-process tests of a second or more (measured under `make test-fast`): whole runs and figures.
HEAVY = frozenset({
    "test_replay.py::test_a_thousand_robots_by_a_thousand_steps_stays_small",
    "test_maps.py::test_a_short_study_measures_and_tabulates",
    "test_timing_report.py::test_cli_out_dir",
    "test_timing_report.py::test_no_command_at_all_gives_dashes_and_still_draws",
    "test_timing_report.py::test_cli_prints_the_table_and_writes_both_figures",
    "test_cone_kernel.py::test_numpy_path_matches_reference_where_no_kernel_runs",
    "test_sensing.py::test_a_dense_swarm_takes_the_two_stage_test_and_matches_reference",
    "test_animate.py::test_gif_is_written",
})
UNTIERED = "process"    # a file missing from FILE_TIERS: kept out of test-fast until it is tiered


@functools.cache
def _process_functions(path: Path) -> frozenset[str]:
    """The module's functions that reach PROCESS_NAMES, directly or through one another."""
    tree = ast.parse(path.read_text())
    uses: dict[str, set[str]] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            uses[node.name] = {n.id if isinstance(n, ast.Name) else n.attr
                               for n in ast.walk(node) if isinstance(n, ast.Name | ast.Attribute)}
            uses[node.name] |= {a.arg for a in node.args.args}
    reaching = {name for name, names in uses.items() if names & PROCESS_NAMES}
    grew = True
    while grew:
        more = {name for name, names in uses.items() if names & reaching} - reaching
        reaching |= more
        grew = bool(more)
    return frozenset(reaching)


def tier_of(item: pytest.Item) -> str:
    marked = [m.name for m in item.iter_markers() if m.name in TIERS]
    if len(set(marked)) > 1:
        raise pytest.UsageError(f"{item.nodeid}: more than one tier marker ({', '.join(marked)})")
    if marked:
        return marked[0]
    path = Path(str(item.fspath))
    name = getattr(item, "originalname", item.name)
    if ("procs" in getattr(item, "fixturenames", ()) or name in _process_functions(path)
            or f"{path.name}::{name}" in HEAVY):
        return "process"
    return FILE_TIERS.get(path.name, UNTIERED)


@pytest.hookimpl(tryfirst=True)     # before -m deselects by marker
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    fast = config.getoption("hypothesis_profile", None) == "fast"
    for item in items:
        tier = tier_of(item)
        if not item.get_closest_marker(tier):
            item.add_marker(tier)
        if fast:
            _fewer_examples(item)


def _fewer_examples(item: pytest.Item) -> None:
    """A property test's own @settings(max_examples=...) capped at FAST_EXAMPLES. Hypothesis
    reads these settings from the test function when it runs (an attribute of its own making)."""
    test = getattr(item, "obj", None)
    own = getattr(test, "_hypothesis_internal_use_settings", None)
    if own is not None and own.max_examples > FAST_EXAMPLES:
        test._hypothesis_internal_use_settings = settings(own, max_examples=FAST_EXAMPLES)  # type: ignore[union-attr]


@pytest.fixture(autouse=True)
def _pure_starts_nothing(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    """A `pure` test that starts a process or a Zenoh session is in the wrong tier: say so."""
    if request.node.get_closest_marker("pure") is None:
        return

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError(f"{request.node.nodeid} is tiered pure but starts a process or a Zenoh session: "
                             "give it the process tier (tests/conftest.py)")
    monkeypatch.setattr(subprocess.Popen, "__init__", refuse)
    if "zenoh" in sys.modules:
        monkeypatch.setattr(sys.modules["zenoh"], "open", refuse)


@pytest.fixture
def procs():
    p = Procs()
    yield p
    p.kill_all()
