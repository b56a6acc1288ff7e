"""Steps 1-3 of the relative-teacher emulator (:func:`rsd.teachers.relative.emulate_relative`):
the frame's target, warp, smooth fields and noise, and the affine draw, none of which an outlier
setting changes. An outlier sweep emulates one frame at every setting (29 in ``outlier-sweep``),
so each process keeps its last frames' clean targets (:data:`CLEAN_TARGETS`, keyed by
:func:`clean_key`: the depth's bytes, every non-outlier parameter, the generator's seed sequence)
and only step 4 runs again. The outputs are the same arrays to the bit, hit or miss (tested).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from rsd._memo import LruMemo
from rsd.teachers._fields import smooth_field

if TYPE_CHECKING:
    from rsd.teachers.relative import RelativeTeacherParams

__all__ = ["CLEAN_TARGETS", "CleanTarget", "clean_key", "clean_target"]

#: The image width the smooth fields' correlation length ``field_scale_px`` refers to.
_REFERENCE_WIDTH = 1242.0


def _window_extremes(
    g: NDArray[np.float64], valid: NDArray[np.bool_]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    big = np.where(valid, g, np.inf)
    small = np.where(valid, g, -np.inf)
    lo = ndimage.minimum_filter(big, size=5, mode="nearest")
    hi = ndimage.maximum_filter(small, size=5, mode="nearest")
    return lo, hi


@dataclass(eq=False)
class CleanTarget:
    """Steps 1-3 of one frame (target, warp, fields, noise: what no outlier setting changes), the
    affine draw, and the 5×5 window extremes of the target once an outlier model needs them."""

    g: NDArray[np.float64]
    a: float
    b: float
    gamma: float
    _extremes: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None

    def extremes(self, valid: NDArray[np.bool_]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        if self._extremes is None:
            self._extremes = _window_extremes(self.g, valid)
        return self._extremes


def clean_target(
    d: NDArray[np.float64],
    valid: NDArray[np.bool_],
    params: RelativeTeacherParams,
    frame_rng: np.random.Generator,
    noise_rng: np.random.Generator,
) -> CleanTarget:
    """Steps 1-3 and the affine draw of the module docstring."""
    h, w = d.shape
    if params.space == "disparity":
        g = np.where(valid, 1.0 / np.where(valid, d, 1.0), 0.0)
    else:
        g = np.where(valid, d, params.sky_depth_m)
    (a_lo, a_hi), (b_lo, b_hi) = params.ranges()
    a = float(np.exp(frame_rng.uniform(np.log(a_lo), np.log(a_hi))))
    b = float(frame_rng.uniform(b_lo, b_hi))
    gamma = (
        float(frame_rng.uniform(-params.warp_gamma, params.warp_gamma))
        if params.warp_gamma > 0
        else 0.0
    )
    m = float(np.median(g[valid])) if valid.any() else 1.0
    if gamma and valid.any():
        g = np.where(g > 0, m * (np.maximum(g, 1e-12) / m) ** (1.0 + gamma), 0.0)
    field_px = params.field_scale_px * w / _REFERENCE_WIDTH
    if params.field_sigma > 0:
        g = g * np.exp(params.field_sigma * smooth_field((h, w), field_px, noise_rng))
    if params.offset_sigma > 0:
        shifted = np.maximum(
            g + params.offset_sigma * m * smooth_field((h, w), field_px, noise_rng), 0.2 * g
        )
        g = np.where(valid, shifted, g)
    if params.noise_sigma > 0:
        g = g * np.exp(params.noise_sigma * noise_rng.standard_normal((h, w)))
    g.flags.writeable = False  # shared by every outlier setting of the frame
    return CleanTarget(g, a, b, gamma)


#: The fields of :class:`RelativeTeacherParams` that only step 4 (the outliers) reads.
_OUTLIER_FIELDS = (
    "outlier_rate", "outlier_model", "patch_radius_px", "outlier_classes", "edge_threshold",
    "outlier_min_factor", "outlier_max_factor",
)  # fmt: skip


def clean_key(
    d: NDArray[np.float64], params: RelativeTeacherParams, rng: np.random.Generator
) -> tuple[Any, ...] | None:
    """What steps 1-3 depend on: the depth's bytes, every other parameter, and the generator's
    seed sequence (its children, not its state, seed the streams). None: not from a SeedSequence."""
    seq = rng.bit_generator.seed_seq
    if not isinstance(seq, np.random.SeedSequence):
        return None
    rest = tuple(
        (f.name, getattr(params, f.name)) for f in fields(params) if f.name not in _OUTLIER_FIELDS
    )
    digest = hashlib.blake2b(d.tobytes(), digest_size=16).hexdigest()
    return (
        d.shape,
        digest,
        rest,
        repr(seq.entropy),
        seq.spawn_key,
        seq.pool_size,
        seq.n_children_spawned,
    )


#: This process's memo (two frames: 2 × 3 arrays of 3.7 MB at 1242×375).
CLEAN_TARGETS: LruMemo[CleanTarget] = LruMemo(2)
