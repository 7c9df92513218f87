"""The world server's sensor model: range limit, occlusion, mutual links, bounded noise.

Pure functions of ground truth (no IO, no clock); randomness only through an explicit
``np.random.Generator``. Positions are one ``(n, dim)`` float64 array in world coordinates.
``sensing_reference.py`` holds the plain-loop oracle that the tests compare against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

OCCLUSION_RULES = ("cone", "line_of_sight")
# Elements per (chunk, K, K) block: ~0.5 MB of float64 keeps one chunk's work in cache.
_BLOCK_ELEMENTS = 1 << 18


@dataclass(frozen=True)
class SensorModel:
    """Sensor parameters (paper, section V: dmax 30, dr = 0.03 dmax, dtheta 12 deg, D 1.5)."""

    dmax: float  # sensing range, world units
    range_error: float  # bound on the additive range error, world units
    angle_error_deg: float  # bound on the bearing error, degrees
    robot_diameter: float  # world units; occluders are disks (balls) of this size
    occlusion: str = "cone"  # "cone" (the paper's rule) or "line_of_sight" (symmetric)

    def __post_init__(self) -> None:
        for name in ("dmax", "range_error", "angle_error_deg", "robot_diameter"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                raise ValueError(f"SensorModel.{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"SensorModel.{name} must be finite, got {value!r}")
        if self.dmax <= 0:
            raise ValueError(f"SensorModel.dmax must be > 0, got {self.dmax!r}")
        if not 0 <= self.range_error < self.dmax:
            raise ValueError(f"SensorModel.range_error must be in [0, dmax), got {self.range_error!r}")
        if not 0 <= self.angle_error_deg <= 180:
            raise ValueError(
                f"SensorModel.angle_error_deg must be in [0, 180], got {self.angle_error_deg!r}"
            )
        if self.robot_diameter < 0:
            raise ValueError(f"SensorModel.robot_diameter must be >= 0, got {self.robot_diameter!r}")
        if self.occlusion not in OCCLUSION_RULES:
            raise ValueError(
                f"SensorModel.occlusion must be one of {OCCLUSION_RULES}, got {self.occlusion!r}"
            )


@dataclass(frozen=True)
class SensorFrame:
    """One tick of sensing, from ground truth."""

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


def _neighbours(x: np.ndarray, radius: float):
    """Robots within ``radius`` of each robot, nearest first.

    Returns idx (n, K) int64 (-1 padded), dist (n, K) float64 (inf padded). Distances are
    sqrt(sum over axes of (X_j - X_i)^2), summed axis by axis in order: the reference does the
    same, so range and nearer-than decisions agree bit for bit.
    """
    n, dim = x.shape
    limit = radius * radius * (1 + 1e-9)  # loose prefilter; exact tests use dist below
    cols_t = [np.ascontiguousarray(x[:, ax]) for ax in range(dim)]  # (n,) per axis
    rows_l, cols_l, d2_l = [], [], []
    step = max(1, (1 << 15) // max(n, 1))  # rows per block: small blocks stay in cache
    for a in range(0, n, step):
        b = min(n, a + step)
        d2 = np.square(cols_t[0][None, :] - cols_t[0][a:b, None])  # (b - a, n)
        for ax in range(1, dim):
            t = cols_t[ax][None, :] - cols_t[ax][a:b, None]
            t *= t
            d2 += t
        d2[np.arange(b - a), np.arange(a, b)] = np.inf  # a robot is not its own neighbour
        flat = np.flatnonzero(d2 <= limit)
        rows_l.append(flat // n + a)
        cols_l.append(flat % n)
        d2_l.append(d2.ravel()[flat])
    rows = np.concatenate(rows_l)
    cols = np.concatenate(cols_l)
    dist = np.sqrt(np.concatenate(d2_l))
    counts = np.bincount(rows, minlength=n)
    k = int(counts.max()) if n else 0
    slot = np.arange(rows.size) - np.repeat(np.cumsum(counts) - counts, counts)
    pidx = np.full((n, k), -1, dtype=np.int64)
    pdist = np.full((n, k), np.inf)
    pidx[rows, slot] = cols
    pdist[rows, slot] = dist
    order = np.argsort(pdist, axis=1, kind="stable")  # stable: ties keep index order
    return np.take_along_axis(pidx, order, 1), np.take_along_axis(pdist, order, 1)


def _chunks(counts: np.ndarray, width: np.ndarray):
    """Viewer chunks, widest first, each sized so chunk * K * Kj stays near one block.

    counts (n,): in-range neighbours (j candidates); width (n,): occluder candidates (>= counts).
    Yields (rows, K, Kj) with K, Kj the chunk's largest width and count.
    """
    order = np.argsort(-width, kind="stable")
    a = 0
    while a < order.size:
        kk = int(width[order[a]])
        rows = order[a:a + max(1, _BLOCK_ELEMENTS // max(1, kk * kk))]
        yield rows, kk, int(counts[rows].max())
        a += rows.size


def _cone_hidden(rel, dist, kj, r):
    """Cone rule for one chunk. rel (c, kj, dim), dist (c, kj): the kj nearest, sorted.

    k hides j when k is strictly nearer and angle(k, j) < h_k + h_j with sin h = r / d.
    As cosines: u_k . u_j > cos(h_k + h_j) = c_k c_j - s_k s_j, i.e. w'_k . w_j > 0 with
    w' = (u, s, -c) and w = (u, s, c): one batched matmul instead of arccos per triple.
    Returns (c, kj) bool.
    """
    pos = dist > 0
    u = np.divide(rel, dist[..., None], out=np.zeros_like(rel), where=pos[..., None])
    # d < r (overlapping disks): half-width clipped to 90 deg; d = 0 (coincident): u = 0 and
    # s = 1 make w'_k . w_j = s_j > 0, so a coincident robot hides everything farther.
    s = np.minimum(np.divide(r, dist, out=np.ones_like(dist), where=pos), 1.0)  # pad: r/inf = 0
    c = np.sqrt(1.0 - s * s)
    wk = np.concatenate([u, s[..., None], -c[..., None]], axis=2)  # (c, kj, dim + 2)
    wj = np.concatenate([u, s[..., None], c[..., None]], axis=2)
    overlap = np.matmul(wk, wj.transpose(0, 2, 1)) > 0  # (c, k, j)
    # strictly nearer: k before the first slot holding j's distance (ties never hide).
    slots = np.arange(kj)
    new_run = np.ones(dist.shape, dtype=bool)
    new_run[:, 1:] = dist[:, 1:] != dist[:, :-1]
    first = np.maximum.accumulate(np.where(new_run, slots, 0), axis=1)  # (c, kj)
    overlap &= slots[None, :, None] < first[:, None, :]
    return overlap.any(axis=1)


def _los_hidden(rel, kj, r):
    """Line-of-sight rule for one chunk. rel (c, K, dim), nearest first, pads far away.

    j (one of the first kj) is hidden when some other k lies closer than r to segment i-j.
    Returns (c, kj) bool.
    """
    xj = rel[:, :kj]
    p = np.matmul(rel, xj.transpose(0, 2, 1))  # (c, K, kj): x_k . x_j
    lj = np.einsum("cjd,cjd->cj", xj, xj)[:, None, :]  # (c, 1, kj): |x_j|^2
    t = np.clip(np.divide(p, lj, out=np.zeros_like(p), where=lj > 0), 0.0, 1.0)
    nk = np.einsum("ckd,ckd->ck", rel, rel)[:, :, None]  # (c, K, 1): |x_k|^2
    seg2 = nk - t * (2.0 * p - t * lj)  # squared distance from x_k to the segment
    blocked = seg2 < r * r
    blocked[:, np.arange(kj), np.arange(kj)] = False  # j does not block itself
    return blocked.any(axis=1)


def visible(positions: np.ndarray, model: SensorModel) -> np.ndarray:
    """(n, n) bool, directed: [i, j] = "i sees j" (in range and not occluded)."""
    x = _as_positions(positions)
    n = x.shape[0]
    out = np.zeros((n, n), dtype=bool)
    if n < 2:
        return out
    r = model.robot_diameter / 2
    los = model.occlusion == "line_of_sight"
    # A line-of-sight blocker can sit up to r beyond j: widen the candidate disk for it.
    idx, dist = _neighbours(x, model.dmax + (model.robot_diameter + 1e-9 * model.dmax) * los)
    in_range = dist <= model.dmax  # (n, K): a prefix of each sorted row
    counts = in_range.sum(axis=1)
    width = np.isfinite(dist).sum(axis=1) if los else counts
    far = np.zeros(x.shape[1])
    far[0] = 4.0 * (model.dmax + model.robot_diameter) + 1.0  # pad slot: blocks nothing
    for rows, kk, kj in _chunks(counts, width):
        if kj == 0:
            continue
        cidx = idx[rows, :kk]  # (c, kk), -1 padded
        rel = x[cidx] - x[rows, None]  # (c, kk, dim): X_j - X_i, as in the reference
        pad = cidx < 0
        if r == 0:  # point robots occlude nothing (and rounding must not pretend they do)
            hidden = np.zeros((rows.size, kj), dtype=bool)
        elif los:
            rel[pad] = far
            hidden = _los_hidden(rel, kj, r)
        else:
            d = dist[rows, :kj]
            rel[pad] = 0.0
            hidden = _cone_hidden(rel, d, kj, r)
        seen = in_range[rows, :kj] & ~hidden  # (c, kj)
        ci, cj = np.nonzero(seen)
        out[rows[ci], cidx[ci, cj]] = True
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


def link_pairs(links: np.ndarray) -> np.ndarray:
    """(m, 2) int64 pairs i < j, lexicographically sorted, of symmetric ``links``."""
    return np.argwhere(np.triu(_check_links(links, True), 1)).astype(np.int64)


def link_count(links: np.ndarray) -> int:
    """Number of mutual links (the paper's Fig. 4 "links")."""
    return int(np.count_nonzero(np.triu(_check_links(links, True), 1)))


def _perturb(rel: np.ndarray, model: SensorModel, rng: np.random.Generator) -> np.ndarray:
    """Bounded bearing and range noise on every row of rel (E, dim), all at once."""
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
        g = rng.standard_normal((e, dim))
        perp = g - np.einsum("ed,ed->e", g, u)[:, None] * u
        norm = np.sqrt(np.einsum("ed,ed->e", perp, perp))
        bad = norm < 1e-12  # g (almost) parallel to u: tilt toward the least-aligned axis
        if bad.any():
            axis = np.eye(dim)[np.argmin(np.abs(u[bad]), axis=1)]
            perp[bad] = axis - np.einsum("ed,ed->e", axis, u[bad])[:, None] * u[bad]
            norm[bad] = np.sqrt(np.einsum("ed,ed->e", perp[bad], perp[bad]))
        u = np.cos(phi)[:, None] * u + (np.sin(phi) / norm)[:, None] * perp
    # A range can't be negative; clipping keeps |error| <= bound since dist >= 0.
    rng_err = rng.uniform(-model.range_error, model.range_error, e)
    return u * np.maximum(dist + rng_err, 0.0)[:, None]


def noisy_scans(
    positions: np.ndarray, links: np.ndarray, model: SensorModel, rng: np.random.Generator
) -> list[np.ndarray]:
    """Robot i's unlabeled scan: noisy X_j - X_i for every j with links[i, j], shuffled.

    Returns n arrays of shape (deg_i, dim), float64, in robot i's world-parallel frame.
    """
    x = _as_positions(positions)
    a = _check_links(links, False)
    if a.shape[0] != x.shape[0]:
        raise ValueError(f"links is {a.shape} but there are {x.shape[0]} positions")
    rows, cols = np.nonzero(a)  # row-major: grouped by observer
    meas = _perturb(x[cols] - x[rows], model, rng)  # (E, dim)
    keys = rng.random(rows.size)  # shuffle within each scan: order carries no identity
    meas = meas[np.lexsort((keys, rows))]
    counts = np.bincount(rows, minlength=x.shape[0])
    return np.split(meas, np.cumsum(counts)[:-1])


def localization_fixes(positions: np.ndarray, fix_error: float, rng: np.random.Generator) -> np.ndarray:
    """(n, dim) own world positions with noise uniform in the ball of radius fix_error.

    For formation-switch decisions and the leader's path only, never for relative steering.
    """
    x = _as_positions(positions)
    if not (math.isfinite(fix_error) and fix_error >= 0):
        raise ValueError(f"fix_error must be finite and >= 0, got {fix_error!r}")
    n, dim = x.shape
    g = rng.standard_normal((n, dim))
    norm = np.sqrt(np.einsum("nd,nd->n", g, g))
    g = np.divide(g, norm[:, None], out=np.zeros_like(g), where=norm[:, None] > 0)
    radius = fix_error * rng.random(n) ** (1.0 / dim)  # uniform in the ball, not the sphere
    return x + g * radius[:, None]


def sense(positions: np.ndarray, model: SensorModel, rng: np.random.Generator) -> SensorFrame:
    """Everything the world needs for one tick: links from ground truth, noisy scans."""
    x = _as_positions(positions)
    seen = visible(x, model)
    links = seen & seen.T
    pairs = np.argwhere(np.triu(links, 1)).astype(np.int64)
    return SensorFrame(visible=seen, links=links, pairs=pairs, scans=noisy_scans(x, links, model, rng))
