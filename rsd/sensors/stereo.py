"""A stereo-like depth of a frame, and KITTI's check of LiDAR points against it.

KITTI's annotated depth maps (Uhrig et al., "Sparsity Invariant CNNs", 3DV 2017, Sec. 5) keep an
accumulated LiDAR point only where it agrees with a semi-global-matching (SGM) stereo
reconstruction of the same frame: that removes the points seen behind foreground edges, the
smears of moving objects and the points that the nearest-point projection puts on the wrong side
of an edge. rsd renders no right image, so it emulates what SGM gives from the exact depth of the
frame (:func:`stereo_disparity`), at the native camera resolution:

1. disparity ``d = fx · baseline / z`` of the exact depth (nearest-upsampled to the native
   resolution when it is smaller; sky has none);
2. **occlusion** — pixels the right camera (``baseline`` to the right) cannot see are invalid,
   as SGM's left-right check leaves them: each row is forward-warped to the right image
   (``x_r = x − d``) and a pixel whose disparity is more than ``occlusion_tol_px`` below the
   largest one landing on its right-image pixel is hidden;
3. **smoothing** — the valid disparities are averaged over a ``(2·blur_radius_px + 1)²`` window
   (SGM's matching window and smoothness term blend the two sides of a depth jump); a pixel with
   fewer than half its window valid is invalid;
4. **noise** — Gaussian, ``noise_px`` std, per pixel (sub-pixel matching error).

:func:`stereo_consistent` then keeps a LiDAR point when the stereo disparity at its pixel is
valid and within ``tolerance_px`` of the point's own disparity ``fx · baseline / z_lidar``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rsd._validate import check_array, check_range
from rsd.camera import Camera

__all__ = ["KITTI_STEREO_BASELINE_M", "StereoCheck", "stereo_consistent", "stereo_disparity"]

#: Baseline between KITTI's colour cameras (cam 2 → cam 3), metres (Geiger et al. 2013: 0.54 m).
KITTI_STEREO_BASELINE_M = 0.54


@dataclass(frozen=True)
class StereoCheck:
    """Settings of the emulated stereo estimate and of the consistency test (module docstring).

    Attributes
    ----------
    baseline_m : float
        Stereo baseline, metres (0.54, KITTI's).
    blur_radius_px : int
        Half-size of the smoothing window, native pixels (2: a 5×5 window).
    noise_px : float
        Std of the disparity noise, native pixels (1.0: SGM's typical end-point error on KITTI).
    occlusion_tol_px : float
        Disparity margin of the occlusion test, pixels (1.0).
    tolerance_px : float
        Largest accepted ``|d_lidar − d_stereo|``, native pixels (1.0).
    """

    baseline_m: float = KITTI_STEREO_BASELINE_M
    blur_radius_px: int = 2
    noise_px: float = 1.0
    occlusion_tol_px: float = 1.0
    tolerance_px: float = 1.0

    def __post_init__(self) -> None:
        check_range(self.baseline_m, name="baseline_m", low=0.0, low_open=True)
        check_range(self.blur_radius_px, name="blur_radius_px", low=0, high=50)
        for name in ("noise_px", "occlusion_tol_px", "tolerance_px"):
            check_range(getattr(self, name), name=name, low=0.0)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings."""
        return asdict(self)


def _upsample_nearest(depth: NDArray[np.float32], shape: tuple[int, int]) -> NDArray[np.float32]:
    h, w = depth.shape
    big_h, big_w = shape
    if (h, w) == (big_h, big_w):
        return depth
    rows = np.minimum(np.floor((np.arange(big_h) + 0.5) * h / big_h).astype(np.int64), h - 1)
    cols = np.minimum(np.floor((np.arange(big_w) + 0.5) * w / big_w).astype(np.int64), w - 1)
    return depth[rows[:, None], cols[None, :]]


def _box_sum(a: NDArray[np.float64], r: int) -> NDArray[np.float64]:
    """Sum over the ``(2r + 1)²`` window around each pixel (zero padding), via an integral image."""
    if r == 0:
        return a
    pad = np.pad(a, ((r + 1, r), (r + 1, r)))
    ii = pad.cumsum(0).cumsum(1)
    k = 2 * r + 1
    return ii[k:, k:] - ii[:-k, k:] - ii[k:, :-k] + ii[:-k, :-k]


def stereo_disparity(
    exact_depth: NDArray[np.floating],
    camera: Camera,
    check: StereoCheck,
    rng: np.random.Generator,
) -> NDArray[np.float32]:
    """The emulated SGM disparity of a frame at ``camera``'s resolution (module docstring).

    Parameters
    ----------
    exact_depth : ndarray of shape (h, w)
        Exact z-depth of the frame, metres, 0 = sky; any resolution of the same camera (it is
        nearest-upsampled to ``camera``'s).
    camera : Camera
        The native camera (its ``fx`` converts depth to disparity).
    check : StereoCheck
    rng : numpy.random.Generator
        Draws the noise.

    Returns
    -------
    disparity : ndarray of shape camera.shape, float32, pixels, 0 = invalid.
    """
    e = check_array(exact_depth, name="exact_depth", ndim=2, dtype_kind="fiu").astype(np.float32)
    z = _upsample_nearest(e, camera.shape).astype(np.float64)
    h, w = camera.shape
    valid = z > 0
    disp = np.where(valid, camera.fx * check.baseline_m / np.where(valid, z, 1.0), 0.0)
    # Occlusion: forward-warp every row into the right image, keep the largest disparity per pixel.
    cols = np.arange(w)[None, :] + 0.5 - disp
    right = np.floor(cols).astype(np.int64)
    inside = valid & (right >= 0) & (right < w)
    flat = (np.arange(h)[:, None] * w + right)[inside]
    zbuf = np.zeros(h * w)
    np.maximum.at(zbuf, flat, disp[inside])
    visible = np.zeros_like(valid)
    visible[inside] = disp[inside] >= zbuf[flat] - check.occlusion_tol_px
    # Smoothing over the valid pixels of the window.
    r = check.blur_radius_px
    count = _box_sum(visible.astype(np.float64), r)
    total = _box_sum(np.where(visible, disp, 0.0), r)
    enough = visible & (count >= 0.5 * (2 * r + 1) ** 2)
    out = np.where(enough, total / np.maximum(count, 1.0), 0.0)
    if check.noise_px > 0:
        out = np.where(enough, out + rng.normal(0.0, check.noise_px, out.shape), 0.0)
    return np.where(enough & (out > 0), out, 0.0).astype(np.float32)


def stereo_consistent(
    depth: NDArray[np.floating], disparity: NDArray[np.floating], camera: Camera, check: StereoCheck
) -> NDArray[np.bool_]:
    """Pixels of a sparse LiDAR map that agree with the stereo disparity.

    ``keep = (z > 0) & (d_s > 0) & (|fx · baseline / z − d_s| <= tolerance_px)``.

    Parameters
    ----------
    depth : ndarray of shape camera.shape, metres, 0 = none.
    disparity : ndarray of shape camera.shape, pixels, 0 = invalid (:func:`stereo_disparity`).
    camera : Camera
    check : StereoCheck
    """
    z = np.asarray(depth, dtype=np.float64)
    ds = check_array(disparity, name="disparity", shape=z.shape, dtype_kind="fiu").astype(
        np.float64
    )
    has = z > 0
    d_lidar = np.where(has, camera.fx * check.baseline_m / np.where(has, z, 1.0), 0.0)
    return has & (ds > 0) & (np.abs(d_lidar - ds) <= check.tolerance_px)
