"""Native-resolution projection, resampling to smaller images, and the edge-error measure."""

from __future__ import annotations

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.sensors import edge_errors, resample_sparse


def test_nearest_takes_the_native_pixel_under_each_output_centre() -> None:
    native = np.zeros((6, 6), dtype=np.float32)
    native[1, 1] = 5.0  # under the centre of output pixel (0, 0): (0.5 · 3, 0.5 · 3) = (1.5, 1.5)
    native[0, 0] = 7.0  # in the same block but not under its centre: dropped
    native[4, 1] = 9.0  # under the centre of output pixel (1, 0)
    out, source = resample_sparse(native, (2, 2), rule="nearest")
    assert out.tolist() == [[5.0, 0.0], [9.0, 0.0]]
    assert source[0, 0] == 1 * 6 + 1 and source[1, 0] == 4 * 6 + 1 and source[0, 1] == -1


def test_min_keeps_the_nearest_point_of_each_block() -> None:
    native = np.zeros((6, 6), dtype=np.float32)
    native[0, 0], native[2, 2], native[5, 5] = 7.0, 4.0, 3.0
    out, source = resample_sparse(native, (2, 2), rule="min")
    assert out.tolist() == [[4.0, 0.0], [0.0, 3.0]]
    assert source[0, 0] == 2 * 6 + 2


@pytest.mark.parametrize("shape", [(188, 621), (128, 416)])
def test_nearest_keeps_the_fraction_of_the_image_with_a_depth(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(0)
    native = np.where(rng.random((375, 1242)) < 0.05, rng.uniform(2, 80, (375, 1242)), 0).astype(
        np.float32
    )
    nearest, _ = resample_sparse(native, shape, rule="nearest")
    pooled, _ = resample_sparse(native, shape, rule="min")
    assert np.mean(nearest > 0) == pytest.approx(0.05, rel=0.1)
    assert np.mean(pooled > 0) > 2 * np.mean(nearest > 0)  # min-pooling densifies


def test_same_shape_is_the_identity_and_bad_input_is_named() -> None:
    native = np.zeros((4, 4), dtype=np.float32)
    native[2, 3] = 1.5
    out, source = resample_sparse(native, (4, 4))
    assert np.array_equal(out, native) and source[2, 3] == 11 and np.count_nonzero(source >= 0) == 1
    with pytest.raises(RsdInputError, match="rule"):
        resample_sparse(native, (2, 2), rule="bilinear")  # type: ignore[arg-type]
    with pytest.raises(RsdInputError, match="positive"):
        resample_sparse(native, (0, 2))


def test_edge_errors_count_both_sides_of_a_jump() -> None:
    exact = np.full((20, 40), 30.0, dtype=np.float32)
    exact[:, :20] = 5.0  # a jump of 25 m between columns 19 and 20
    lidar = np.zeros_like(exact)
    lidar[5, 18] = 30.0  # background on a foreground pixel (2 px from the jump): off
    lidar[5, 21] = 5.0  # foreground spilled onto the background: off
    lidar[6, 19] = 5.02  # right: not off
    lidar[6, 20] = 30.1
    lidar[7, 30] = 5.0  # off, but far from the jump: not counted
    share, n = edge_errors(lidar, exact)
    assert (share, n) == (0.5, 4)
    assert edge_errors(lidar, exact, radius_px=0) == (0.0, 2)
    with pytest.raises(RsdInputError, match="same shape"):
        edge_errors(lidar, exact[:10])
