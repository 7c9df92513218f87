"""The world server's sensor model: range limit, occlusion, mutual links, bounded noise.

Pure functions of ground truth (no IO, no clock); randomness only through an explicit
``np.random.Generator``. Positions are one ``(n, dim)`` float64 array in world coordinates,
dim >= 2. ``sensing_reference.py`` holds the plain-loop oracle the tests compare against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

try:    # the cone rule's test in C (world_server/_cone.c), built by `pip install -e .` if it can be
    from world_server._cone import cone_visible as _cone_kernel
except ImportError:     # built without a C compiler: the numpy test below, the same answers
    _cone_kernel = None

OCCLUSION_RULES = ("cone", "line_of_sight")
# Elements per block of pair tests ((rows, occluders, j), as _chunks sizes them): 0.5 MB of
# float64 scratch, so a chunk stays in cache.
_BLOCK_ELEMENTS = 1 << 16


@dataclass(frozen=True)
class SensorModel:
    """Sensor parameters (paper, section V: dmax 30, dr = 0.03 dmax, dtheta 12 deg, D 1.5)."""

    dmax: float  # sensing range, world units
    range_error: float  # bound on the additive range error, world units
    angle_error_deg: float  # bound on the bearing error, degrees
    robot_diameter: float  # world units; occluders are disks (balls in 3D) of this size
    occlusion: str = "cone"  # "cone" (the paper's rule) or "line_of_sight" (symmetric)

    def __post_init__(self) -> None:
        for name in ("dmax", "range_error", "angle_error_deg", "robot_diameter"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) \
                    or not math.isfinite(value):
                raise ValueError(f"SensorModel.{name} must be a finite number, got {value!r}")
        rules = (
            ("dmax", self.dmax > 0, "> 0"),
            ("range_error", 0 <= self.range_error < self.dmax, "in [0, dmax)"),
            ("angle_error_deg", 0 <= self.angle_error_deg <= 180, "in [0, 180]"),
            ("robot_diameter", self.robot_diameter >= 0, ">= 0"),
            ("occlusion", self.occlusion in OCCLUSION_RULES, f"one of {OCCLUSION_RULES}"),
        )
        for name, ok, rule in rules:
            if not ok:
                raise ValueError(f"SensorModel.{name} must be {rule}, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class SensorFrame:
    """One tick of sensing from ground truth (arrays read-only)."""

    visible: np.ndarray  # (n, n) bool, directed: visible[i, j] = "i sees j"
    links: np.ndarray  # (n, n) bool, symmetric mutual links, diagonal False
    pairs: np.ndarray  # (m, 2) int64, the links as i < j, lexicographic
    scans: list[np.ndarray]  # n arrays (deg_i, dim): noisy relative positions, shuffled


def _as_positions(positions: np.ndarray) -> np.ndarray:
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] < 2:
        raise ValueError(f"positions must have shape (n, dim) with dim >= 2, got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("positions must be finite")
    return x


def _close_pairs(x: np.ndarray, radius: float):
    """Pairs a != b with |X_b - X_a| <= radius, each once, by sort-and-sweep on one axis.

    Robots are sorted along their widest axis, so robot p's partners lie in the next w
    sorted slots, read as an (n, w) sliding window: no gathers and no (n, n) matrix.
    Returns ia, ib (P,) int64 and dist (P,): sqrt of (X_b - X_a)^2 summed axis by axis in
    order, as the reference does, so range and nearer-than tests agree with it bit for bit.
    """
    n, dim = x.shape
    axis = int(np.argmax(np.ptp(x, axis=0)))
    order = np.argsort(x[:, axis], kind="stable")
    xs = x[order]  # (n, dim), sorted along the widest axis
    key = xs[:, axis]
    slack = (radius + np.abs(key)) * 1e-12  # rounding of key + radius must not cut a pair
    w = int((np.searchsorted(key, key + radius + slack, side="right") - np.arange(n)).max()) - 1
    if w <= 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0)
    d2 = np.zeros((n, w))
    for ax in range(dim):
        col = np.concatenate([xs[:, ax], np.full(w, np.nan)])  # nan pads fail every test
        t = sliding_window_view(col[1:], w) - xs[:, ax, None]  # (n, w): X_b - X_a on ax
        d2 += t * t
    flat = np.flatnonzero(d2 <= radius * radius * (1 + 1e-9))  # loose; exact test below
    dist = np.sqrt(d2.ravel()[flat])
    keep = dist <= radius
    p = flat[keep] // w
    return order[p], order[p + 1 + flat[keep] % w], dist[keep]


def _padded(n: int, ia: np.ndarray, ib: np.ndarray, dist: np.ndarray):
    """Per-viewer neighbour lists, nearest first, viewers permuted widest first so chunks
    of similar width are slices. Returns viewers (n,) (row v belongs to robot viewers[v]),
    idx (n, K) int64 (-1 padded), dist (n, K) (inf padded, ascending), width (n,) (desc.).
    """
    rows = np.concatenate([ia, ib])  # both directions of every pair
    cols = np.concatenate([ib, ia])
    dd = np.concatenate([dist, dist])
    group = np.argsort(rows.astype(np.uint16 if n <= 65535 else np.int64), kind="stable")
    rows, cols, dd = rows[group], cols[group], dd[group]
    counts = np.bincount(rows, minlength=n)
    viewers = np.argsort(-counts, kind="stable")
    rank = np.empty(n, dtype=np.int64)
    rank[viewers] = np.arange(n)
    k = int(counts.max()) if rows.size else 0
    flat = rank[rows] * k + np.arange(rows.size) - np.repeat(np.cumsum(counts) - counts, counts)
    pidx = np.full(n * k, -1, dtype=np.int64)
    pdist = np.full(n * k, np.inf)
    pidx[flat] = cols
    pdist[flat] = dd
    # Nearest first; the order among equal distances is irrelevant (see _cone_hidden).
    near = (np.argsort(pdist.reshape(n, k), axis=1) + (np.arange(n) * k)[:, None]).ravel()
    return viewers, pidx[near].reshape(n, k), pdist[near].reshape(n, k), counts[viewers]


def _chunks(width: np.ndarray, per_row=lambda k: k * k):
    """Row chunks [a, b) (rows sorted widest first), chunk * per_row(k) near _BLOCK_ELEMENTS,
    k = the chunk's widest row: bounded scratch memory and little padding per chunk."""
    a, n = 0, width.size
    while a < n and width[a] > 0:
        k = int(width[a])
        b = min(n, a + max(1, _BLOCK_ELEMENTS // max(1, per_row(k))))
        yield a, b, k
        a = b


# In a dense swarm most robots in range are hidden, nearly always by one of the nearest few,
# so above this many candidates per viewer (on average) the cone test runs in two stages:
# every j against the _NEAR_OCCLUDERS nearest, then only the still visible against the rest.
# sense() 1.1-1.2x faster with 127-158 in range (python -m benchmarks.tick, dense table), 4x
# on a 20 x 20 lattice 2 apart; at the paper's density (69 in range) one stage is faster.
# The same tests either way, so the same answer, up to how BLAS rounds a 4-term dot product
# for different block shapes (as chunk shapes already vary in one stage): a cone exactly
# tangent to another could come out either way. The benchmark's `agree` column checks.
_TWO_STAGE_MIN_WIDTH: float = 100
_NEAR_OCCLUDERS = 32


def _cone_hidden(rel: list[np.ndarray], dist: np.ndarray, width: np.ndarray, r: float) -> np.ndarray:
    """Cone rule. rel: dim arrays (n, K) of X_j - X_i, dist (n, K) ascending -> (n, K) bool.

    k hides j when d_k < d_j and angle(k, j) < h_k + h_j, sin h = r / d. With cosines:
    u_k . u_j > cos(h_k + h_j) = c_k c_j - s_k s_j, i.e. wk_k . wj_j > 0 for wk = (u, s, -c),
    wj = (u, s, c): one batched matmul per chunk instead of an arccos per triple.
    """
    n, kmax = dist.shape
    dim = len(rel)
    with np.errstate(divide="ignore"):
        s = np.minimum(r / dist, 1.0)  # (n, K) sin h; d <= r (overlap): 90 deg; pads: 0
    c = np.sqrt(1.0 - s * s)
    # d = 0 (coincident): u = 0 and s = 1 give wk . wj = s_j > 0: it hides all farther.
    d_u = np.where(dist > 0, dist, 1.0)
    wj = np.empty((n, dim + 2, kmax))  # (n, dim + 2, K): columns j, as matmul wants
    wk = np.empty((n, kmax, dim + 2))  # (n, K, dim + 2): rows k
    for ax, comp in enumerate(rel):
        np.divide(comp, d_u, out=wj[:, ax])  # pads: garbage / inf = 0
        wk[..., ax] = wj[:, ax]
    wj[:, dim], wk[..., dim] = s, s
    wj[:, dim + 1], wk[..., dim + 1] = c, -c
    # Strictly nearer = a slot before the first slot holding d_j (rows ascend). Without
    # ties that is k < j: one constant threshold, +inf where k >= j. Tied rows get the
    # exact mask (ties are common on lattices, and equal distances never hide).
    slots = np.arange(kmax)
    tie = np.zeros(dist.shape, dtype=bool)
    tie[:, 1:] = (dist[:, 1:] == dist[:, :-1]) & np.isfinite(dist[:, 1:])
    tied_row = np.asarray(tie.any(axis=1))
    first = np.maximum.accumulate(np.where(tie, 0, slots), axis=1)  # (n, K) slot of run start
    threshold = np.where(slots[:, None] < slots[None, :], 0.0, np.inf)  # [k, j]
    two_stage = width.size > 0 and width.mean() > _TWO_STAGE_MIN_WIDTH
    near = (lambda k: min(k, _NEAR_OCCLUDERS)) if two_stage else (lambda k: k)
    hidden = np.zeros((n, kmax), dtype=bool)
    for a, b, k in _chunks(width, lambda k: near(k) * k):
        m = near(k)   # occluders: the m nearest (all of them in one stage)
        overlap = np.matmul(wk[a:b, :m], wj[a:b, :, :k])  # (c, m, j): > 0 if cones overlap
        if tied_row[a:b].any():
            hit = (overlap > 0) & (slots[None, :m, None] < first[a:b, None, :k])
        else:
            hit = overlap > threshold[:m, :k]
        hidden[a:b, :k] = hit.any(axis=1)
    if two_stage:
        _hidden_by_farther(hidden, wk, wj, first, width, _NEAR_OCCLUDERS)
    return hidden


def _hidden_by_farther(hidden, wk, wj, first, width, m: int) -> None:
    """Second stage, in place: each j >= m not yet hidden, against occluders m .. j - 1."""
    slots = np.arange(hidden.shape[1])
    for a, b, k in _chunks(width, lambda k: max(1, k - m) * m):
        if k <= m:
            break
        open_j = ~hidden[a:b, :k] & (slots[None, :k] >= m) & (slots[None, :k] < width[a:b, None])
        most = int(open_j.sum(axis=1).max())
        if most == 0:
            continue
        # The chunk was sized for m open j per row; with more, split it to stay within budget.
        rows = max(1, _BLOCK_ELEMENTS // ((k - m) * most))
        for c in range(a, b, rows):
            _open_against_farther(hidden, wk, wj, first, open_j[c - a:c - a + rows], c, k, m)


def _open_against_farther(hidden, wk, wj, first, open_j, a: int, k: int, m: int) -> None:
    """Rows a .. a + len(open_j): their open j (gathered as columns, padded to the block's
    most) against occluders m .. k - 1, strictly nearer only."""
    b = a + open_j.shape[0]
    most = int(open_j.sum(axis=1).max())
    if most == 0:
        return
    cols = np.argsort(~open_j, axis=1, kind="stable")[:, :most]   # (c, most): open j first
    real = np.take_along_axis(open_j, cols, axis=1)               # False where padding
    wj_open = np.take_along_axis(wj[a:b, :, :k], cols[:, None, :], axis=2)  # (c, D, most)
    overlap = np.matmul(wk[a:b, m:k], wj_open)                    # (c, k - m, most)
    slots = np.arange(m, k)
    nearer = slots[None, :, None] < np.take_along_axis(first[a:b, :k], cols, axis=1)[:, None, :]
    hit = ((overlap > 0) & nearer).any(axis=1) & real
    rows, at = np.nonzero(hit)
    hidden[a + rows, cols[rows, at]] = True


def _los_hidden(rel: np.ndarray, width: np.ndarray, r: float) -> np.ndarray:
    """Line of sight: j is hidden when another k lies closer than r to the segment i-j.
    rel (n, K, dim) X_j - X_i, pads far from everything -> (n, K) bool."""
    n, kmax, _ = rel.shape
    sq = np.einsum("nkd,nkd->nk", rel, rel)  # (n, K): |x|^2
    rel_t = rel.transpose(0, 2, 1).copy()  # (n, dim, K)
    hidden = np.zeros((n, kmax), dtype=bool)
    for a, b, k in _chunks(width):
        p = np.matmul(rel[a:b, :k], rel_t[a:b, :, :k])  # (c, j, k): x_j . x_k
        lj = sq[a:b, :k, None]  # (c, j, 1): |x_j|^2
        t = np.clip(np.divide(p, lj, out=np.zeros_like(p), where=lj > 0), 0.0, 1.0)
        seg2 = sq[a:b, None, :k] - t * (2.0 * p - t * lj)  # |x_k - t x_j|^2, t x_j closest
        blocked = seg2 < r * r
        blocked[:, np.arange(k), np.arange(k)] = False  # j does not block itself
        hidden[a:b, :k] = blocked.any(axis=2)
    return hidden


def visible(positions: np.ndarray, model: SensorModel) -> np.ndarray:
    """(n, n) bool, directed: [i, j] = "i sees j" (j != i, within dmax, not occluded)."""
    x = _as_positions(positions)
    n, dim = x.shape
    out = np.zeros((n, n), dtype=bool)
    if n < 2:
        return out
    r = model.robot_diameter / 2
    los = model.occlusion == "line_of_sight"
    # Cone occluders are strictly nearer than j, so within dmax as j is; a line-of-sight
    # blocker may sit up to r beyond j, so its candidates reach further.
    reach = model.dmax + model.robot_diameter * (1 + 1e-9) if los else model.dmax
    pairs = _close_pairs(x, reach)
    if not los and r > 0 and _cone_kernel is not None:
        ia, ib, dist = pairs    # all within dmax
        _cone_kernel(np.ascontiguousarray(x), np.ascontiguousarray(ia, dtype=np.int64),
                     np.ascontiguousarray(ib, dtype=np.int64),
                     np.ascontiguousarray(dist, dtype=np.float64), out, n, dim, ia.size, r)
        return out
    viewers, idx, dist, width = _padded(n, *pairs)
    rel = [x[:, ax][idx] - x[viewers, ax][:, None] for ax in range(dim)]  # (n, K) per axis
    if r == 0:  # point robots occlude nothing (and rounding must not pretend they do)
        hidden = np.zeros(idx.shape, dtype=bool)
    elif los:
        rel3 = np.stack(rel, axis=2)  # (n, K, dim)
        rel3[idx < 0] = 0.0
        rel3[idx < 0, 0] = 4.0 * reach + 1.0  # pad slots: far from every segment
        hidden = _los_hidden(rel3, width, r)
    else:
        hidden = _cone_hidden(rel, dist, width, r)
    seen = np.flatnonzero((dist <= model.dmax) & ~hidden)  # pads are inf: never in range
    out.ravel()[viewers[seen // idx.shape[1]] * n + idx.ravel()[seen]] = True
    return out


def mutual_links(positions: np.ndarray, model: SensorModel) -> np.ndarray:
    """(n, n) bool, symmetric: i-j linked when i sees j and j sees i (paper, section II)."""
    seen = visible(positions, model)
    return seen & seen.T


def _check_links(links: np.ndarray, symmetric: bool) -> np.ndarray:
    a = np.asarray(links)
    if a.ndim != 2 or a.shape[0] != a.shape[1] or a.dtype != bool:
        raise ValueError(f"links must be a square (n, n) bool array, got {a.dtype} {a.shape}")
    if a.diagonal().any():
        raise ValueError("links must have a False diagonal (a robot never senses itself)")
    if symmetric and not np.array_equal(a, a.T):
        raise ValueError("links must be symmetric (use mutual_links, not visible)")
    return a


def _entries(links: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of the True entries, row-major (grouped by row, then by column)."""
    flat = np.flatnonzero(links)
    return flat // links.shape[0], flat % links.shape[0]


def _upper(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    keep = rows < cols  # row-major entries, so the kept pairs come out lexicographic
    return np.stack([rows[keep], cols[keep]], axis=1).astype(np.int64).reshape(-1, 2)


def link_pairs(links: np.ndarray) -> np.ndarray:
    """(m, 2) int64 pairs i < j, lexicographically sorted, of symmetric ``links``."""
    return _upper(*_entries(_check_links(links, True)))


def link_count(links: np.ndarray) -> int:
    """Number of mutual links (the paper's Fig. 4 "links")."""
    return int(np.count_nonzero(_check_links(links, True))) // 2


def _perturb(rel: np.ndarray, model: SensorModel, rng: np.random.Generator) -> np.ndarray:
    """Bounded bearing and range noise on every row of rel (E, dim) at once. Draws are
    uniform inside the bounds (never a raw Gaussian), so no reading ever leaves them."""
    e, dim = rel.shape
    dist = np.sqrt(np.einsum("ed,ed->e", rel, rel))  # (E,)
    u = np.divide(rel, dist[:, None], out=np.zeros_like(rel), where=dist[:, None] > 0)
    bound = math.radians(model.angle_error_deg)
    if dim == 2:
        phi = rng.uniform(-bound, bound, e)  # rotation, radians
        cs, sn = np.cos(phi), np.sin(phi)
        u = np.stack([cs * u[:, 0] - sn * u[:, 1], sn * u[:, 0] + cs * u[:, 1]], axis=1)
    else:
        phi = rng.uniform(0.0, bound, e)  # tilt toward a random perpendicular, radians
        g = rng.standard_normal((e, dim))  # a direction only: its length is divided out
        perp = g - np.einsum("ed,ed->e", g, u)[:, None] * u
        norm = np.sqrt(np.einsum("ed,ed->e", perp, perp))
        bad = norm < 1e-12  # g (almost) parallel to u: use the least-aligned axis instead
        if bad.any():
            axis = np.eye(dim)[np.argmin(np.abs(u[bad]), axis=1)]
            perp[bad] = axis - np.einsum("ed,ed->e", axis, u[bad])[:, None] * u[bad]
            norm[bad] = np.linalg.norm(perp[bad], axis=1)
        u = np.cos(phi)[:, None] * u + (np.sin(phi) / norm)[:, None] * perp
    # A range can't be negative; clipping at 0 keeps |error| <= bound since dist >= 0.
    rng_err = rng.uniform(-model.range_error, model.range_error, e)
    return u * np.maximum(dist + rng_err, 0.0)[:, None]


def _scans(x, rows, cols, model, rng) -> list[np.ndarray]:
    n = x.shape[0]
    meas = _perturb(x[cols] - x[rows], model, rng)  # (E, dim), grouped by observer
    # Unlabeled scans: order must carry no identity. A random permutation, then a stable
    # regroup by observer, leaves each scan's rows in random order.
    perm = rng.permutation(rows.size)
    perm = perm[np.argsort(rows[perm].astype(np.uint16 if n <= 65535 else np.int64), kind="stable")]
    meas = meas[perm]
    ends = np.cumsum(np.bincount(rows, minlength=n)).tolist()
    return [meas[a:b] for a, b in zip([0] + ends[:-1], ends)]


def noisy_scans(
    positions: np.ndarray, links: np.ndarray, model: SensorModel, rng: np.random.Generator
) -> list[np.ndarray]:
    """Robot i's unlabeled scan: noisy X_j - X_i for every j with links[i, j], shuffled.
    Returns n arrays (deg_i, dim) float64 in robot i's frame (axes parallel to the world's)."""
    x = _as_positions(positions)
    a = _check_links(links, False)
    if a.shape[0] != x.shape[0]:
        raise ValueError(f"links is {a.shape} but there are {x.shape[0]} positions")
    return _scans(x, *_entries(a), model, rng)


def localization_fixes(positions: np.ndarray, fix_error: float, rng: np.random.Generator) -> np.ndarray:
    """(n, dim) own world positions plus noise uniform in the ball of radius fix_error.
    For formation-switch decisions and the leader's path only, never for relative steering."""
    x = _as_positions(positions)
    if isinstance(fix_error, bool) or not (math.isfinite(fix_error) and fix_error >= 0):
        raise ValueError(f"fix_error must be a finite number >= 0, got {fix_error!r}")
    n, dim = x.shape
    g = rng.standard_normal((n, dim))  # uniform direction
    norm = np.sqrt(np.einsum("nd,nd->n", g, g))
    g = np.divide(g, norm[:, None], out=np.zeros_like(g), where=norm[:, None] > 0)
    radius = fix_error * rng.random(n) ** (1.0 / dim)  # uniform in the ball, not the shell
    return x + g * radius[:, None]


def sense(positions: np.ndarray, model: SensorModel, rng: np.random.Generator) -> SensorFrame:
    """One tick: visibility and mutual links from ground truth, then the noisy scans.
    Arrays are read-only: one frame may feed both the recorder and the publisher."""
    x = _as_positions(positions)
    seen = visible(x, model)
    links = seen & seen.T
    rows, cols = _entries(links)
    frame = SensorFrame(seen, links, _upper(rows, cols), _scans(x, rows, cols, model, rng))
    for arr in (frame.visible, frame.links, frame.pairs, *frame.scans):
        arr.flags.writeable = False
    return frame
