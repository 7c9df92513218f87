"""How links end: by range (the two robots moved apart beyond dmax: what Theorem 1 forbids) or
by occlusion (a third robot came between: the paper allows it, the occluder carries the
connection). Counted from a record's ground truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from world_server.connectivity import disconnected_steps


@dataclass(frozen=True)
class LinkStats:
    steps: int
    link_steps: int          # sum over steps of the number of links
    range_breaks: int        # links whose ends are farther than dmax one step later
    other_losses: int        # links gone for another reason (occlusion)
    disconnected_steps: int
    links_min: int

    @property
    def range_breaks_per_1000(self) -> float:
        return 1000.0 * self.range_breaks / max(1, self.link_steps)


def link_stats(record) -> LinkStats:
    return link_stats_of(record.positions(), [s["links"] for s in record.steps],
                         float(record.header["dmax"]))


def link_stats_of(positions: np.ndarray, links_per_step, dmax: float) -> LinkStats:
    """From (T, n, dim) positions and each step's (m, 2) link pairs."""
    n = positions.shape[1]
    link_sets = [set(map(tuple, np.asarray(links).tolist())) for links in links_per_step]
    range_breaks = other = 0
    for k in range(len(link_sets) - 1):
        gone = link_sets[k] - link_sets[k + 1]
        if not gone:
            continue
        pairs = np.array(sorted(gone))
        d = np.linalg.norm(positions[k + 1, pairs[:, 0]] - positions[k + 1, pairs[:, 1]], axis=1)
        far = int(np.sum(d > dmax))
        range_breaks += far
        other += len(gone) - far
    disconnected = disconnected_steps(n, link_sets)
    return LinkStats(len(link_sets), sum(len(s) for s in link_sets), range_breaks, other,
                     disconnected, min((len(s) for s in link_sets), default=0))
