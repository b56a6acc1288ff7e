"""Seeded random streams and lattice noise of the scene builder.

Every random number comes from a ``numpy.random.Generator`` seeded by
``SeedSequence([seed, stream, ...])`` (:func:`_rng`): global parameters use stream 0, roadside
content one stream per kind, 50 m chunk (:data:`CHUNK_LENGTH`) and side. The terrain's noise is a
hash of the integer lattice, a pure function of position.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: Road length per independently drawn chunk, metres.
CHUNK_LENGTH = 50.0
#: Road built behind the first camera position, metres (the LiDAR sees all round).
BEHIND = 40.0

_STREAM_GLOBAL, _STREAM_LOTS, _STREAM_TREES, _STREAM_PARKED, _STREAM_MOVING, _STREAM_SIGNS = range(
    6
)


def _draw(rng: np.random.Generator, span: tuple[float, float]) -> float:
    low, high = span
    return float(low) if low == high else float(rng.uniform(low, high))


def _draw_int(rng: np.random.Generator, span: tuple[int, int]) -> int:
    return int(rng.integers(span[0], span[1] + 1))


def _rng(seed: int, *stream: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, *stream]))


def _hash_noise(ix: NDArray[np.int64], iy: NDArray[np.int64], seed: int) -> NDArray[np.float64]:
    """Integer-lattice hash → [0, 1): a pure function of position (identical on every machine)."""
    h = (ix.astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)) ^ (
        iy.astype(np.uint64) * np.uint64(0xC2B2AE3D27D4EB4F)
    )
    h ^= np.uint64(((seed & 0xFFFFFFFF) * 0x165667B19E3779F9) & 0xFFFFFFFFFFFFFFFF)
    h ^= h >> np.uint64(33)
    h *= np.uint64(0xFF51AFD7ED558CCD)
    h ^= h >> np.uint64(33)
    return (h >> np.uint64(11)).astype(np.float64) / float(1 << 53)


def _smooth_noise(
    x: NDArray[np.float64], y: NDArray[np.float64], cell: float, seed: int
) -> NDArray[np.float64]:
    gx, gy = x / cell, y / cell
    ix, iy = np.floor(gx).astype(np.int64), np.floor(gy).astype(np.int64)
    fx, fy = gx - ix, gy - iy
    fx, fy = fx * fx * (3 - 2 * fx), fy * fy * (3 - 2 * fy)
    n00, n10 = _hash_noise(ix, iy, seed), _hash_noise(ix + 1, iy, seed)
    n01, n11 = _hash_noise(ix, iy + 1, seed), _hash_noise(ix + 1, iy + 1, seed)
    return (n00 * (1 - fx) + n10 * fx) * (1 - fy) + (n01 * (1 - fx) + n11 * fx) * fy
