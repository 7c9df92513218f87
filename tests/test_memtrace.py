"""The heap census a robot writes on request (robot_agent/memtrace.py), in-process."""

from __future__ import annotations

from robot_agent.memtrace import census


def test_census_names_the_free_lists_and_what_a_collection_frees():
    kept = [tuple([float(i)] * 13) for i in range(50)]
    del kept            # fifty 13-tuples, freed onto the free list for their size
    lines = census(collect=False)
    assert lines[0].startswith("uss ") and "pymalloc blocks" in lines[0]
    assert "13-sized PyTupleObjects" in lines[1]
    assert lines[2].startswith("tracked objects ")
    assert len(lines) == 3
    collected = census(collect=True)
    assert collected[-1].startswith("gc.collect() found ")
