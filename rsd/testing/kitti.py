"""A KITTI-layout folder with teacher predictions, for the KITTI adapter, command and bench part."""

from __future__ import annotations

import numpy as np

from rsd.testing.street import road_depth

__all__ = ["KITTI_FIXTURE_SIZE", "write_kitti_root"]


#: (width, height) of the KITTI-layout fixture of :func:`write_kitti_root`.
KITTI_FIXTURE_SIZE = (64, 24)


def write_kitti_root(  # type: ignore[no-untyped-def]
    root,
    frames,
    *,
    skip_relative: frozenset[int] = frozenset(),
    size: tuple[int, int] = KITTI_FIXTURE_SIZE,
) -> None:
    """A KITTI root holding ``frames`` (:class:`rsd.datasets.kitti.KittiFrame`): calibration,
    images, annotated depth, and teacher predictions under ``predictions/metric`` (gt·1.1 with 2 %
    noise) and ``predictions/relative`` (3/gt + 0.05), skipping the relative ones of ``skip_relative``.

    ``size = (W, H)`` sets the frames' size (S_rect_02/03); ``(1242, 375)`` is full KITTI
    resolution (about 0.2 s and 5 MB per frame; bench/perf_kitti.py)."""
    from rsd.io import write_depth, write_rgb

    W, H = size
    FX, CX, CY = 721.5377 * W / 1242, 609.5593 * W / 1242, 172.854 * H / 375
    for date in {f.date for f in frames}:
        d = root / date
        d.mkdir(parents=True, exist_ok=True)
        p2 = [FX, 0, CX, 0.0, 0, FX, CY, 0.0, 0, 0, 1, 0]
        p3 = [
            FX,
            0,
            CX,
            -0.54 * FX,
            0,
            FX,
            CY,
            0.0,
            0,
            0,
            1,
            0,
        ]  # the right camera, 0.54 m baseline
        (d / "calib_cam_to_cam.txt").write_text(
            f"R_rect_00: 1 0 0 0 1 0 0 0 1\nP_rect_02: {' '.join(map(str, p2))}\nS_rect_02: {W} {H}\n"
            f"P_rect_03: {' '.join(map(str, p3))}\nS_rect_03: {W} {H}\n"
        )
        (d / "calib_velo_to_cam.txt").write_text("R: 0 -1 0 0 0 -1 1 0 0\nT: 0.0 -0.08 -0.27\n")
    for i, f in enumerate(frames):
        rng = np.random.default_rng(i)
        dense = road_depth((H, W), seed=i)
        sparse = np.where(rng.random((H, W)) < 0.4, dense, 0.0).astype(np.float32)
        f.image_path(root).parent.mkdir(parents=True, exist_ok=True)
        write_rgb(f.image_path(root), rng.integers(0, 255, (H, W, 3), dtype=np.uint8))
        gt_path = f.annotated_paths(root)[0]
        gt_path.parent.mkdir(parents=True, exist_ok=True)
        write_depth(gt_path, sparse)
        metric = np.where(dense > 0, dense * 1.1 * (1 + 0.02 * rng.standard_normal((H, W))), 0.0)
        (root / "predictions" / "metric").mkdir(parents=True, exist_ok=True)
        np.save(root / "predictions" / "metric" / f"{f.file_stem}.npy", metric.astype(np.float32))
        (root / "predictions" / "relative").mkdir(parents=True, exist_ok=True)
        if i not in skip_relative:
            inv = np.where(dense > 0, 1.0 / np.where(dense > 0, dense, 1.0), 0.0)
            np.save(
                root / "predictions" / "relative" / f"{f.file_stem}.npy",
                (3.0 * inv + 0.05).astype(np.float32),
            )
