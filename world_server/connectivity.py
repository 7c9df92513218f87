"""Connectivity of the link graph, from a list of pairs (the record's form)."""

from __future__ import annotations

from collections.abc import Iterable


def components(n: int, pairs: Iterable[Iterable[int]]) -> list[list[int]]:
    """Connected components of the graph on 0..n-1, each sorted, largest first."""
    parent = list(range(n))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]   # path halving keeps this near-linear
            a = parent[a]
        return a

    for i, j in pairs:
        ri, rj = find(int(i)), find(int(j))
        if ri != rj:
            parent[ri] = rj
    groups: dict[int, list[int]] = {}
    for a in range(n):
        groups.setdefault(find(a), []).append(a)
    return sorted(groups.values(), key=lambda g: (-len(g), g[0]))


def is_connected(n: int, pairs: Iterable[Iterable[int]]) -> bool:
    return n <= 1 or len(components(n, pairs)) == 1


def disconnected_steps(n: int, link_sets: Iterable[Iterable[Iterable[int]]]) -> int:
    """How many of the steps' link sets leave the n robots in more than one piece."""
    return sum(1 for links in link_sets if not is_connected(n, links))
