"""KITTI depth metrics: the Eigen/Garg evaluation protocol, per frame and aggregated over frames.

Protocol (as monodepth2, BTS, ZoeDepth, Marigold and Depth Anything V2 evaluate KITTI):

1. Crop: keep the pixels inside the crop window (``garg`` by default, see :data:`CROPS`).
2. Valid: a pixel counts when ``min_depth < gt < max_depth`` (defaults 1e-3 and 80 m), it lies
   inside the crop and, if given, inside the caller's extra ``mask``. Ground truth 0 (no LiDAR
   return), NaN and inf are therefore never valid.
3. Clip: predictions are clipped to ``[min_depth, max_depth]`` (so a 0 or a huge prediction is
   scored as the nearest or farthest allowed depth, not dropped).
4. Metrics per frame on the valid pixels (:func:`compute`), then the plain mean over frames with
   bootstrap percentile intervals (:func:`aggregate`).

Crop bounds are integers computed as monodepth2 does: ``top = int(f_top·H)``, ``bottom =
int(f_bottom·H)``, ``left = int(f_left·W)``, ``right = int(f_right·W)`` (truncation), and the crop
keeps rows ``top ≤ r < bottom`` and columns ``left ≤ c < right``. At KITTI's 375×1242:

========  ===================  ===================
crop      rows                 columns
========  ===================  ===================
garg      153 … 370 (218 rows)  44 … 1196 (1153 cols)
eigen     124 … 341 (218 rows)  44 … 1196 (1153 cols)
none      0 … 374              0 … 1241
========  ===================  ===================

Note that monodepth2 calls the Garg crop "eigen"; BTS/ZoeDepth's ``eigen_crop`` is rsd's ``eigen``.

Protocols for predictions that are not metric depth at the ground truth's size (used by
``rsd eval --resize-to-gt --pred-space --align``): :func:`resize_bilinear` resizes a map as
monodepth2's ``cv2.resize`` (bilinear, pixel centres at +0.5); :func:`to_space` turns depth into
disparity (1/d) or back; :func:`align` applies one of :data:`ALIGNMENTS` on the valid pixels:
``median`` (monodepth2's median scaling, depth·median(gt)/median(pred)), ``lsq`` (least-squares
scale and shift in depth) or ``lsq-disparity`` (least-squares scale and shift in disparity, as
MiDaS and Depth Anything evaluate affine-invariant disparity; the aligned disparity is capped
below at 1/max_depth before inversion).

The package: :mod:`rsd.metrics.errors` (the per-pixel error terms and the metrics made of them,
:class:`PixelErrors`), :mod:`rsd.metrics.frame` (valid mask, :func:`compute`), :mod:`rsd.metrics.pixels`
(one ground truth's valid pixels found once, :func:`valid_pixels`, and scored per prediction,
:func:`compute_at`, equal to :func:`compute` to the bit), :mod:`rsd.metrics.stats`
(:func:`aggregate`, :func:`paired_bootstrap`) and :mod:`rsd.metrics.protocols` (resize, space,
alignment); everything is re-exported here, so ``from rsd.metrics import compute`` is the import
to use.
"""

from __future__ import annotations

from rsd.crops import CROPS, crop_bounds, crop_mask, register_crop
from rsd.metrics.errors import METRIC_KEYS, PixelErrors, region_index
from rsd.metrics.frame import (
    EmptyFrameWarning,
    compute,
    compute_by_label,
    silog_dav2,
    valid_mask,
)
from rsd.metrics.pixels import (
    ValidPixels,
    compute_at,
    compute_within,
    pixel_errors,
    valid_pixels,
)
from rsd.metrics.protocols import ALIGNMENTS, align, resize_bilinear, to_space
from rsd.metrics.stats import PairedDifference, aggregate, paired_bootstrap

__all__ = [
    "ALIGNMENTS",
    "CROPS",
    "METRIC_KEYS",
    "EmptyFrameWarning",
    "PairedDifference",
    "PixelErrors",
    "ValidPixels",
    "aggregate",
    "align",
    "compute",
    "compute_at",
    "compute_by_label",
    "compute_within",
    "crop_bounds",
    "crop_mask",
    "paired_bootstrap",
    "pixel_errors",
    "region_index",
    "register_crop",
    "resize_bilinear",
    "silog_dav2",
    "to_space",
    "valid_mask",
    "valid_pixels",
]
