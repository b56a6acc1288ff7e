"""Smooth random fields and filters in log depth, shared by the teacher emulators."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

__all__ = ["guided_filter", "smooth_field"]


def smooth_field(
    shape: tuple[int, int], scale_px: float, rng: np.random.Generator
) -> NDArray[np.float64]:
    """A zero-mean, unit-std Gaussian random field with correlation length ``scale_px`` pixels.

    White noise on a grid 8× coarser than ``shape`` is blurred (sigma ``scale_px/8`` cells) and
    bilinearly upsampled, which keeps it cheap at full resolution.
    """
    h, w = shape
    step = 8
    gh, gw = h // step + 2, w // step + 2
    coarse = ndimage.gaussian_filter(
        rng.standard_normal((gh, gw)), max(scale_px / step, 0.5), mode="reflect"
    )
    coarse = (coarse - coarse.mean()) / max(float(coarse.std()), 1e-12)
    rows = np.arange(h) / step
    cols = np.arange(w) / step
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    return ndimage.map_coordinates(coarse, [rr, cc], order=1, mode="nearest")


def guided_filter(image: NDArray[np.float64], radius: int, eps: float) -> NDArray[np.float64]:
    """Self-guided filter (He, Sun & Tang 2010): edge-preserving smoothing of ``image``.

    ``q = mean(a)·I + mean(b)`` with ``a = var/(var + eps)``, ``b = (1 − a)·mean`` over
    ``(2·radius + 1)²`` boxes: flat where the local variance is below ``eps``, edges kept above.
    """
    size = 2 * radius + 1
    mean = ndimage.uniform_filter(image, size, mode="reflect")
    var = np.maximum(ndimage.uniform_filter(image * image, size, mode="reflect") - mean * mean, 0.0)
    a = var / (var + eps)
    b = (1.0 - a) * mean
    return ndimage.uniform_filter(a, size, mode="reflect") * image + ndimage.uniform_filter(
        b, size, mode="reflect"
    )
