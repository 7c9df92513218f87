"""The world's range finder: a ring of range beams per robot, read from ground truth.

Pure numpy, no IO, no clock; randomness only through an explicit ``np.random.Generator`` (the
world's stream 5, so a scenario without beams draws exactly what it drew before). Shapes:
positions (n, 2) world frame; walls (w, 2, 2) segments; readings (n, B), beam b along angle
2 pi b / B from +x, counter-clockwise (the robot's frame is parallel to the world's).

What a beam sees. A beam is a ray from the robot's centre. It returns the distance to the first
wall segment it meets and, with ``disks_block`` (the default: a real range finder sees the
nearest thing), the first other robot's disk. A beam that meets nothing within ``range`` reads
exactly ``range`` ("no return"). A return is off by an error uniform in [-range_error,
range_error] (bounded, never a raw Gaussian), drawn for every beam of every robot once a
period in slot order, and clipped to [0, range]: so a reading is never further from the truth
than the bound. Walls do not block the robot sensor (world_server/sensing.py), only beams.

The wire carries a reading as q = round(r / range * 65535), uint16 (swarm_contract.wire):
``quantize`` does that in bulk, with the very operations of wire.quantize_ranges, so the bytes
are the same (tests/test_rangefinder.py checks).
"""

from __future__ import annotations

import numpy as np

from swarm_contract.wall_specs import RANGE_STEPS, RangefinderSpec
from world_server.contact import check_walls, close_pairs

# Elements per block of (robots, beams, walls) tests: bounded scratch memory for big swarms.
_BLOCK_ELEMENTS = 1 << 18


def beam_directions(beams: int) -> np.ndarray:
    """(B, 2) unit vectors of the beams, beam b at angle 2 pi b / B."""
    angle = 2.0 * np.pi * np.arange(beams) / beams
    return np.stack([np.cos(angle), np.sin(angle)], axis=1)


def _wall_hits(x: np.ndarray, dirs: np.ndarray, walls: np.ndarray, reach: float) -> np.ndarray:
    """(n, B) distance along each beam to the first wall segment, inf where none.

    Ray o + t u against segment a + s d: with f = a - o and den = u x d, t = (f x d) / den and
    s = (f x u) / den; a hit needs den != 0, t >= 0 and 0 <= s <= 1. A beam parallel to a
    wall misses it (a centre is never on a wall: the world keeps it D/2 away)."""
    n, b = len(x), len(dirs)
    out = np.full((n, b), np.inf)
    if len(walls) == 0 or n == 0:
        return out
    a, d = walls[:, 0], walls[:, 1] - walls[:, 0]                    # (w, 2)
    den = dirs[:, 0, None] * d[None, :, 1] - dirs[:, 1, None] * d[None, :, 0]   # (B, w)
    rows = max(1, _BLOCK_ELEMENTS // max(1, b * len(walls)))
    for lo in range(0, n, rows):
        o = x[lo:lo + rows]                                          # (m, 2)
        f = a[None] - o[:, None]                                     # (m, w, 2)
        f_x_d = f[..., 0] * d[None, :, 1] - f[..., 1] * d[None, :, 0]     # (m, w)
        f_x_u = (f[:, None, :, 0] * dirs[None, :, 1, None]
                 - f[:, None, :, 1] * dirs[None, :, 0, None])             # (m, B, w)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t = f_x_d[:, None, :] / den[None]
            s = f_x_u / den[None]
        hit = (den[None] != 0.0) & (t >= 0.0) & (s >= 0.0) & (s <= 1.0)
        out[lo:lo + rows] = np.where(hit, t, np.inf).min(axis=2)
    # A hit beyond reach is no return (a wall that far cannot be hit nearer: t >= its distance).
    return np.where(out <= reach, out, np.inf)


def _disk_hits(x: np.ndarray, dirs: np.ndarray, radius: float, reach: float) -> np.ndarray:
    """(n, B) distance along each beam to the first other robot's disk, inf where none.

    With f = X_j - X_i, along = f . u and perp^2 = |f|^2 - along^2, the beam meets disk j iff
    along > 0 and perp^2 <= r^2, first at along - sqrt(r^2 - perp^2) (the viewer's centre is
    outside every other disk: the world keeps them apart)."""
    n, b = len(x), len(dirs)
    out = np.full((n, b), np.inf)
    i, j = close_pairs(x, reach + radius, sort=False)
    if len(i) == 0:
        return out
    viewer = np.concatenate([i, j])
    f = np.concatenate([x[j] - x[i], x[i] - x[j]])                   # (P, 2): viewer -> other
    along = f @ dirs.T                                               # (P, B)
    perp2 = np.einsum("pd,pd->p", f, f)[:, None] - along * along
    hit = (along > 0.0) & (perp2 <= radius * radius)
    t = np.where(hit, along - np.sqrt(np.maximum(radius * radius - perp2, 0.0)), np.inf)
    order = np.argsort(viewer, kind="stable")         # each viewer's pairs together: one
    rows = viewer[order]                               # reduceat instead of a slow minimum.at
    starts = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]])
    out[rows[starts]] = np.minimum.reduceat(t[order], starts, axis=0)
    return out


def true_ranges(positions: np.ndarray, spec: RangefinderSpec, walls: np.ndarray,
                diameter: float) -> np.ndarray:
    """(n, B) exact distance to the first thing each beam meets, inf where nothing."""
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 2:
        raise ValueError(f"a range finder needs (n, 2) positions, got {x.shape}")
    return _first_hits(x, beam_directions(spec.beams), spec, check_walls(walls, 2), diameter)


def _first_hits(x: np.ndarray, dirs: np.ndarray, spec: RangefinderSpec, walls: np.ndarray,
                diameter: float) -> np.ndarray:
    t = _wall_hits(x, dirs, walls, spec.range)
    if spec.disks_block:
        t = np.minimum(t, _disk_hits(x, dirs, diameter / 2.0, spec.range))
    return t


def noisy_readings(true: np.ndarray, spec: RangefinderSpec, rng: np.random.Generator) -> np.ndarray:
    """(n, B) readings: returns with bounded noise, clipped to [0, range]; no return: range."""
    noise = rng.uniform(-spec.range_error, spec.range_error, size=true.shape)   # every beam
    return np.where(true <= spec.range, np.clip(true + noise, 0.0, spec.range), spec.range)


def quantize(readings: np.ndarray, range_max: float) -> np.ndarray:
    """(n, B) little-endian uint16, q = round(r / range * 65535) as in wire.quantize_ranges."""
    q = np.rint(np.clip(readings, 0.0, range_max) / range_max * RANGE_STEPS)
    return q.astype("<u2")


class Rangefinder:
    """The world's range finder for one scenario: ground truth in, one period's readings out."""

    def __init__(self, spec: RangefinderSpec, walls: np.ndarray, diameter: float):
        self.spec = spec
        self.walls = check_walls(walls, 2)
        self.diameter = float(diameter)
        self.dirs = beam_directions(spec.beams)

    def read(self, positions: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """(n, B) uint16 readings as the wire carries them."""
        true = _first_hits(np.asarray(positions, dtype=np.float64), self.dirs, self.spec,
                           self.walls, self.diameter)
        return quantize(noisy_readings(true, self.spec, rng), self.spec.range)
