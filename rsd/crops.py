"""Evaluation crops: image windows of the KITTI evaluation protocol (Garg, Eigen), as fractions.

A crop is ``(top, bottom, left, right)`` fractions of ``(H, H, W, W)``, or None for the whole
image; :func:`crop_bounds` turns one into integer rows and columns as monodepth2 does (truncation).
The metrics (:mod:`rsd.metrics`, which re-exports these names) and the sensor emulators
(:func:`rsd.sensors.projection.crop_density`) both use them, so they live below both.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rsd._registry import Registry
from rsd._validate import RsdInputError, check_choice, check_range

__all__ = ["CROPS", "crop_bounds", "crop_mask", "register_crop"]

#: Crop registry: name -> (top, bottom, left, right) fractions of (H, H, W, W), or None (no crop).
CROPS: Registry[tuple[float, float, float, float] | None] = Registry("crop")
# Garg et al. 2016, as monodepth2 evaluates KITTI (its "eigen" split evaluation).
CROPS.register(
    "garg",
    (0.40810811, 0.99189189, 0.03594771, 0.96405229),
    summary="Garg et al. 2016 (monodepth2)",
)
# Eigen et al. 2014, as BTS / ZoeDepth / Depth Anything V2 evaluate with eigen_crop.
CROPS.register(
    "eigen",
    (0.3324324, 0.91351351, 0.0359477, 0.96405229),
    summary="Eigen et al. 2014 (BTS, ZoeDepth)",
)
CROPS.register("none", None, summary="the whole image")


def register_crop(name: str, fractions: tuple[float, float, float, float] | None) -> None:
    """Add a crop to :data:`CROPS`: ``(top, bottom, left, right)`` fractions in [0, 1], or None."""
    if name in CROPS:
        raise RsdInputError(f"crop {name!r} is already registered")
    if fractions is not None:
        top, bottom, left, right = (float(f) for f in fractions)
        for label, f in zip(("top", "bottom", "left", "right"), (top, bottom, left, right)):
            check_range(f, name=f"crop {name!r} {label}", low=0.0, high=1.0)
        if not (top < bottom and left < right):
            raise RsdInputError(
                f"crop {name!r}: expected top < bottom and left < right, got {fractions}"
            )
        fractions = (top, bottom, left, right)
    CROPS.register(name, fractions)


def crop_bounds(shape: tuple[int, int], crop: str = "garg") -> tuple[int, int, int, int]:
    """Integer crop window ``(top, bottom, left, right)`` for an image of ``shape = (H, W)``.

    The window keeps rows ``top ≤ r < bottom`` and columns ``left ≤ c < right``, with
    ``top = int(f_top·H)`` and so on (truncation, as monodepth2). ``none`` gives ``(0, H, 0, W)``.
    """
    check_choice(crop, CROPS, name="crop")
    height, width = int(shape[0]), int(shape[1])
    fractions = CROPS[crop]
    if fractions is None:
        return 0, height, 0, width
    top, bottom, left, right = fractions
    return int(top * height), int(bottom * height), int(left * width), int(right * width)


def crop_mask(shape: tuple[int, int], crop: str = "garg") -> NDArray[np.bool_]:
    """Boolean (H, W) mask, True inside the crop window of :func:`crop_bounds`."""
    top, bottom, left, right = crop_bounds(shape, crop)
    mask = np.zeros((int(shape[0]), int(shape[1])), dtype=bool)
    mask[top:bottom, left:right] = True
    return mask
