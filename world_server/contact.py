"""Sweep and contact geometry for the world's motion step: pure numpy, no IO.

Everything here works on flat arrays of candidates (pairs, or robot/wall pairs) so that
`motion.apply_steps` never loops over robots. Lengths are world units; positions are
`(n, dim)` float64 in the world frame; walls are `(w, 2, 2)` float64 segments
`[[x1, y1], [x2, y2]]` and exist only in 2-D.

The helpers at the bottom (`overlapping_pairs`, `wall_clearance`, `crosses_wall`) are the
ground-truth checks the invariant checker shares with the tests.
"""

from __future__ import annotations

import itertools

import numpy as np

# The grid search buckets robots over at most this many axes (the widest ones). Distance
# in a projection never exceeds the full distance, so this still finds every close pair,
# and it keeps the neighbour-cell count at 3**3 however large dim is.
_MAX_GRID_AXES = 3
# Mixed-radix cell keys must fit in int64; a grid too fine for that gets coarser cells,
# which only adds candidates (never loses one).
_MAX_KEY = 2**62


def _empty_pairs() -> tuple[np.ndarray, np.ndarray]:
    return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)


def close_pairs(
    points: np.ndarray, cutoff: float, *, sort: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """All pairs i < j with |points[i] - points[j]| <= cutoff, found with a uniform grid.

    points: (n, dim) float64; returns two (m,) int64 arrays (i, j), sorted by (i, j) if
    `sort` (otherwise in a fixed order that depends only on the input, for callers that
    only reduce over pairs). Cost is O(n + m) numpy work for spread-out points, never an
    (n, n) matrix.
    """
    n, dim = points.shape
    if n < 2 or not cutoff >= 0.0:
        return _empty_pairs()
    lo = points.min(axis=0)
    extent = points.max(axis=0) - lo                                   # (dim,)
    axes = np.argsort(-extent, kind="stable")[: min(dim, _MAX_GRID_AXES)]
    sub = points[:, axes] - lo[axes]                                   # (n, g), >= 0
    ext = extent[axes]
    # A cell a hair wider than cutoff: a pair exactly cutoff apart can then never land
    # two cells apart through rounding in floor(x / cell).
    cell = max(float(cutoff) * (1.0 + 1e-9), float(ext.max()) * 1e-12, 1e-300)
    # Coarsen until (span + 2) per axis multiplies out below _MAX_KEY (a few dozen
    # doublings at most, since ext / cell <= 1e12 per axis).
    while np.prod(np.floor(ext / cell) + 3.0) > _MAX_KEY:
        cell *= 2.0
    coords = np.floor(sub / cell).astype(np.int64) + 1                 # (n, g), 1-padded
    radix = coords.max(axis=0) + 2                                     # room for +-1
    stride = np.concatenate(([1], np.cumprod(radix[:-1]))).astype(np.int64)
    key = coords @ stride                                              # (n,)
    order = np.argsort(key, kind="stable")
    skey = key[order]
    g = len(axes)
    # Half of the 3**g neighbour offsets (lexicographically positive) plus the own cell:
    # each unordered pair of cells is then visited exactly once.
    offsets = [o for o in itertools.product((-1, 0, 1), repeat=g) if o > (0,) * g]
    shift = np.array([int(np.dot(o, stride)) for o in offsets], dtype=np.int64)
    target = (skey[None, :] + shift[:, None]).ravel()                  # (len(offsets) * n,)
    pos = np.arange(n)
    # Own cell: only later entries in sorted order, so no self pairs and no duplicates.
    start = np.concatenate((pos + 1, np.searchsorted(skey, target, side="left")))
    stop = np.searchsorted(skey, np.concatenate((skey, target)), side="right")
    count = np.maximum(stop - start, 0)
    total = int(count.sum())
    if total == 0:
        return _empty_pairs()
    query = np.repeat(np.tile(pos, len(offsets) + 1), count)
    first = np.cumsum(count) - count
    other = np.repeat(start - first, count) + np.arange(total)
    a, b = order[query], order[other]
    d = points[a] - points[b]
    near = np.einsum("ij,ij->i", d, d) <= cutoff * cutoff
    a, b = a[near], b[near]
    i, j = np.minimum(a, b), np.maximum(a, b)
    if not sort:
        return i, j
    srt = np.lexsort((j, i))
    return i[srt], j[srt]


def approach_rate(d0: np.ndarray, v: np.ndarray) -> np.ndarray:
    """d0 . v per row: negative when the separation d0 (m, dim) shrinks under motion v."""
    return np.einsum("ij,ij->i", d0, v)


def disk_entry_time(rel: np.ndarray, v: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """First t >= 0 with |rel + t v| = radius, for a point starting outside that radius.

    rel, v: (m, dim); radius: (m,) or scalar. Returns (m,) float, inf if never. Uses the
    cancellation-free root c / (-b + sqrt(b^2 - a c)) of a t^2 + 2 b t + c = 0.
    """
    a = np.einsum("ij,ij->i", v, v)
    b = approach_rate(rel, v)
    c = np.einsum("ij,ij->i", rel, rel) - np.square(radius)
    disc = b * b - a * c
    hit = (b < 0.0) & (disc >= 0.0) & (c >= 0.0)
    out = np.full(len(rel), np.inf)
    out[hit] = c[hit] / (-b[hit] + np.sqrt(disc[hit]))
    return out


def _segment_frame(wa: np.ndarray, wb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit direction (m, 2) and length (m,) of segments wa -> wb; zero-length -> (1, 0)."""
    seg = wb - wa
    length = np.hypot(seg[:, 0], seg[:, 1])
    u = np.zeros_like(seg)
    u[:, 0] = 1.0
    ok = length > 0.0
    u[ok] = seg[ok] / length[ok, None]
    return u, length


def point_segment_offset(p: np.ndarray, wa: np.ndarray, wb: np.ndarray) -> np.ndarray:
    """p minus its closest point on segment wa-wb, all (m, dim); norm = distance."""
    seg = wb - wa
    den = np.einsum("ij,ij->i", seg, seg)
    num = np.einsum("ij,ij->i", p - wa, seg)
    t = np.divide(num, den, out=np.zeros_like(num), where=den > 0.0).clip(0.0, 1.0)
    return p - (wa + t[:, None] * seg)


def capsule_entry_time(p0, a, wa, wb, radius) -> np.ndarray:
    """First t >= 0 at which p0 + t a reaches distance `radius` from segment wa-wb (2-D).

    p0, a, wa, wb: (m, 2); radius: (m,). p0 must start farther than radius. The capsule is
    the union of two end disks and the band along the segment, so its first entry time is
    the minimum of theirs; from outside, the band can only be entered through a long side
    (its short sides lie inside the end disks). Returns (m,), inf if never.
    """
    t = np.minimum(disk_entry_time(p0 - wa, a, radius), disk_entry_time(p0 - wb, a, radius))
    u, length = _segment_frame(wa, wb)
    nrm = np.stack((-u[:, 1], u[:, 0]), axis=1)
    rel = p0 - wa
    x0, y0 = approach_rate(rel, u), approach_rate(rel, nrm)
    ax, ay = approach_rate(a, u), approach_rate(a, nrm)
    side = (length > 0.0) & (np.abs(y0) > radius) & (y0 * ay < 0.0)
    ts = np.full(len(p0), np.inf)
    ts[side] = (np.abs(y0[side]) - radius[side]) / np.abs(ay[side])
    xs = x0 + np.where(side, ts, 0.0) * ax
    side &= (xs >= 0.0) & (xs <= length)
    return np.where(side, np.minimum(t, ts), t)


def check_walls(walls, dim: int) -> np.ndarray:
    """Walls as a validated (w, 2, 2) float64 array; walls only exist in 2-D."""
    if walls is None:
        return np.empty((0, 2, 2))
    w = np.asarray(walls, dtype=np.float64)
    if w.size == 0:
        return np.empty((0, 2, 2))
    if w.ndim != 3 or w.shape[1:] != (2, 2):
        raise ValueError(f"walls must have shape (w, 2, 2), got {w.shape}")
    if dim != 2:
        raise ValueError(f"walls are 2-D segments; positions have dim={dim}: pass no walls")
    if not np.isfinite(w).all():
        raise ValueError("walls contain non-finite coordinates")
    return w


def overlapping_pairs(positions, diameter: float, tol: float = 0.0) -> np.ndarray:
    """(m, 2) int64 pairs i < j of disks whose centres are closer than diameter - tol.

    Sorted by (i, j). tol > 0 forgives tiny float overlaps; tol = 0 is exact.
    """
    p = np.asarray(positions, dtype=np.float64)
    limit = float(diameter) - float(tol)
    if limit <= 0.0:
        return np.empty((0, 2), dtype=np.int64)
    i, j = close_pairs(p, limit)
    d = p[i] - p[j]
    strict = np.einsum("ij,ij->i", d, d) < limit * limit
    return np.stack((i[strict], j[strict]), axis=1)


def wall_clearance(positions, walls) -> np.ndarray:
    """(n,) distance from each centre to its nearest wall segment; inf with no walls.

    Dense (n, w) work: meant for checks, not the hot path.
    """
    p = np.asarray(positions, dtype=np.float64)
    w = check_walls(walls, p.shape[1])
    if len(w) == 0:
        return np.full(len(p), np.inf)
    n, k = len(p), len(w)
    pp = np.repeat(p, k, axis=0)
    off = point_segment_offset(pp, np.tile(w[:, 0], (n, 1)), np.tile(w[:, 1], (n, 1)))
    return np.hypot(off[:, 0], off[:, 1]).reshape(n, k).min(axis=1)


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z of (a - o) x (b - o), broadcasting over leading axes of (..., 2) arrays."""
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (
        b[..., 0] - o[..., 0]
    )


def crosses_wall(start, end, walls) -> np.ndarray:
    """(n,) bool: the closed segment start[i] -> end[i] meets some closed wall segment.

    Touching counts as meeting. start, end: (n, 2). Dense (n, w) orientation tests.
    """
    p = np.asarray(start, dtype=np.float64)
    q = np.asarray(end, dtype=np.float64)
    w = check_walls(walls, p.shape[1])
    if len(w) == 0:
        return np.zeros(len(p), dtype=bool)
    P, Q = p[:, None, :], q[:, None, :]                      # (n, 1, 2)
    A, B = w[None, :, 0], w[None, :, 1]                      # (1, w, 2)
    o1, o2 = np.sign(_cross(A, B, P)), np.sign(_cross(A, B, Q))
    o3, o4 = np.sign(_cross(P, Q, A)), np.sign(_cross(P, Q, B))
    collinear = (o1 == 0) & (o2 == 0) & (o3 == 0) & (o4 == 0)
    general = (o1 * o2 <= 0) & (o3 * o4 <= 0) & ~collinear
    # Collinear (or degenerate) segments meet iff their bounding boxes overlap.
    boxes = (np.minimum(P, Q) <= np.maximum(A, B)) & (np.minimum(A, B) <= np.maximum(P, Q))
    return (general | (collinear & boxes.all(axis=-1))).any(axis=1)
