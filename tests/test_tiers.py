"""Every test file has a tier (tests/conftest.py, FILE_TIERS), so `make test-fast` knows what is pure."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import FILE_TIERS, HEAVY, TIERS, tier_of

HERE = Path(__file__).parent


def test_every_test_file_has_a_tier():
    files = {p.name for p in HERE.glob("test_*.py")}
    assert not files - FILE_TIERS.keys(), f"add to FILE_TIERS in tests/conftest.py: {sorted(files - FILE_TIERS.keys())}"
    assert not FILE_TIERS.keys() - files, f"gone from tests/: {sorted(FILE_TIERS.keys() - files)}"
    assert set(FILE_TIERS.values()) <= set(TIERS)
    assert {name.split("::")[0] for name in HEAVY} <= files


def test_the_tiers_are_the_registered_markers(pytestconfig):
    registered = {line.split(":")[0] for line in pytestconfig.getini("markers")}
    assert set(TIERS) <= registered


def test_this_test_has_exactly_one_tier(request):
    assert [m.name for m in request.node.iter_markers() if m.name in TIERS] == ["pure"]
    assert tier_of(request.node) == "pure"


@pytest.mark.process
def test_a_marker_on_the_test_wins(request):
    assert tier_of(request.node) == "process"


def test_a_test_that_uses_procs_is_a_process_test(request, procs):
    assert tier_of(request.node) == "process"
