from __future__ import annotations

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.camera import CAMERA_HEIGHT, Camera, cam_from_lidar_kitti, world_from_cam_pose
from rsd.sensors import (
    KITTI_DENSITY,
    LidarParams,
    consistency_filter,
    edge_errors,
    frame_rng,
    scan_annotated,
    scan_frame,
)
from tests.factories import render_depth_semantics, step_caster, street_caster

POSES = [world_from_cam_pose((-5.0 + i, 0.0, CAMERA_HEIGHT)) for i in range(11)]
COARSE = LidarParams(azimuth_step_deg=0.35)  # keeps the fast tests fast


def test_consistency_filter_drops_a_far_point_among_near_ones() -> None:
    depth = np.zeros((9, 9), dtype=np.float32)
    depth[2:7, 2:7] = 10.0
    depth[4, 4] = 30.0  # seen behind the foreground
    depth[0, 8] = 5.0  # isolated: no support
    keep = consistency_filter(depth, radius=2, rel_tol=0.1, min_support=2)
    assert not keep[4, 4] and not keep[0, 8]
    assert keep[2:7, 2:7].sum() == 24


@pytest.fixture(scope="module")
def box_scene() -> tuple[Camera, object, np.ndarray]:
    cam = Camera.kitti(621, 188)
    caster = step_caster(box_x=8.0)
    exact, _ = render_depth_semantics(caster, cam, POSES[5])
    return cam, caster, exact


def test_annotated_accumulates_neighbours_and_the_stereo_check_cleans_the_edge(box_scene) -> None:  # type: ignore[no-untyped-def]
    cam, caster, exact = box_scene
    scan = scan_annotated(
        lambda j: caster,
        cam,
        POSES,
        cam_from_lidar_kitti(),
        5,
        seed=1,
        params=COARSE,
        exact_depth=exact,
    )
    raw = scan_frame(
        caster,
        cam,
        POSES[5],
        cam_from_lidar_kitti(),
        rng=frame_rng(1, 5),
        params=COARSE,
        exact_depth=exact,
    )
    assert scan.mode == "annotated" and scan.extra["frames"] == list(range(-5, 6))
    assert scan.extra["cleaning"] == "stereo" and scan.extra["complete_window"]
    assert sorted(set(scan.frame_offset.tolist())) == list(range(-5, 6))
    assert scan.status.shape[0] == 11
    assert scan.density > 1.5 * raw.density
    # Sweep 5 inside the accumulation is the raw scan of frame 5 (same generator).
    own = scan.frame_offset == 0
    assert np.allclose(scan.points_lidar[own], raw.points_lidar, atol=1e-5)
    # Without cleaning, 11 nearest-wins sweeps are dirtier at the box edge than one sweep; the
    # stereo check and the sweeps' agreement make the annotated map cleaner there than the raw one.
    uncleaned = scan_annotated(
        lambda j: caster,
        cam,
        POSES,
        cam_from_lidar_kitti(),
        5,
        seed=1,
        params=COARSE,
        exact_depth=exact,
        cleaning="local",
        filter_rel_tol=np.inf,
        filter_min_support=0,
        agreement_rel_tol=np.inf,
        local_rel_tol=np.inf,
        pixel_winner="nearest",
    )
    raw_share, raw_n = edge_errors(raw.depth, exact)
    ann_share, ann_n = edge_errors(scan.depth, exact)
    unc_share, _ = edge_errors(uncleaned.depth, exact)
    assert raw_n > 20 and ann_n > 20
    assert ann_share < 0.5 * raw_share < unc_share
    assert scan.extra["filtered_out_pixels"] > 0
    assert np.count_nonzero(scan.parallax) < 0.5 * np.count_nonzero(uncleaned.parallax)


def test_annotated_window_clipped_or_dropped_at_the_drive_start_with_rendered_sweeps_only() -> None:
    cam = Camera.kitti(310, 94)
    params = LidarParams(azimuth_step_deg=0.5)
    exact1, _ = render_depth_semantics(step_caster(), cam, POSES[1])
    exact3, _ = render_depth_semantics(step_caster(), cam, POSES[3])
    kept = scan_annotated(
        lambda j: step_caster(),
        cam,
        POSES,
        cam_from_lidar_kitti(),
        1,
        seed=0,
        window=3,
        params=params,
        exact_depth=exact1,
        sweeps="drive",
    )
    assert kept.extra["frames"] == [-1, 0, 1, 2, 3] and not kept.extra["complete_window"]
    assert kept.density > 0
    # KITTI gives frames without `window` neighbours on each side no annotated map.
    dropped = scan_annotated(
        lambda j: step_caster(),
        cam,
        POSES,
        cam_from_lidar_kitti(),
        1,
        seed=0,
        window=3,
        params=params,
        exact_depth=exact1,
        incomplete="drop",
        sweeps="drive",
    )
    assert dropped.extra["dropped_incomplete"] and dropped.extra["frames"] == []
    assert dropped.n_points == 0 and not np.any(dropped.depth) and dropped.density == 0.0
    full = scan_annotated(
        lambda j: step_caster(),
        cam,
        POSES,
        cam_from_lidar_kitti(),
        3,
        seed=0,
        window=3,
        params=params,
        exact_depth=exact3,
        incomplete="drop",
        sweeps="drive",
    )
    assert full.extra["complete_window"] and full.density > 0
    with pytest.raises(RsdInputError, match="cleaning"):
        scan_annotated(
            lambda j: step_caster(),
            cam,
            POSES,
            cam_from_lidar_kitti(),
            3,
            seed=0,
            params=params,
            cleaning="median",
        )  # type: ignore[arg-type]


def _within(value: float, target: float, rel: float = 0.3) -> bool:
    return (1 - rel) * target <= value <= (1 + rel) * target


# Measured on the analytic street (seed 0), 1 m between frames: full 0.167-0.168, Garg 0.280-0.282
# at every size; edge errors 3.1 % / 1.7 % / 1.3 % against raw 29 % / 24 % / 17 % (docs/noise.md).
@pytest.mark.slow
@pytest.mark.parametrize("size", [(1242, 375), (621, 188), (416, 128)])
def test_annotated_density_is_kittis_and_cleaner_than_raw_at_jumps(size: tuple[int, int]) -> None:
    camera = Camera.kitti(*size)
    caster = street_caster(seed=0)
    poses = [world_from_cam_pose((float(i), 0.0, CAMERA_HEIGHT)) for i in range(11)]
    exact, _ = render_depth_semantics(caster, camera, poses[5])
    scan = scan_annotated(
        lambda j: caster, camera, poses, cam_from_lidar_kitti(), 5, seed=0, exact_depth=exact
    )
    raw = scan_frame(
        caster, camera, poses[5], cam_from_lidar_kitti(), rng=frame_rng(0, 5), exact_depth=exact
    )
    meta = scan.metadata()
    assert _within(meta["density_full"], KITTI_DENSITY["annotated"]["full"])
    assert _within(meta["density_garg"], KITTI_DENSITY["annotated"]["garg"])
    assert 3.0 * raw.density < scan.density
    ann_share, ann_n = edge_errors(scan.depth, exact)
    raw_share, raw_n = edge_errors(raw.depth, exact)
    assert ann_n > 100 and raw_n > 100
    assert ann_share < 0.7 * raw_share


def test_a_sweep_memo_gives_the_same_maps_and_traces_each_sweep_once(box_scene) -> None:  # type: ignore[no-untyped-def]
    from rsd.sensors import SweepMemo

    cam, caster, exact = box_scene
    traced: list[int] = []

    def caster_at(j: int) -> object:
        traced.append(j)
        return caster

    memo = SweepMemo(maxsize=8)
    for index in (4, 5, 6):
        kwargs = dict(seed=1, window=2, params=COARSE, exact_depth=exact)
        plain = scan_annotated(
            lambda j: caster, cam, POSES, cam_from_lidar_kitti(), index, **kwargs
        )  # type: ignore[arg-type]
        memoised = scan_annotated(
            caster_at, cam, POSES, cam_from_lidar_kitti(), index, memo=memo, **kwargs
        )  # type: ignore[arg-type]
        assert np.array_equal(plain.depth, memoised.depth)
        assert np.array_equal(plain.points_lidar, memoised.points_lidar)
        assert plain.metadata() == memoised.metadata()
    # Windows 2-6, 3-7, 4-8 share all but one sweep: 7 traced (plus the parallax test's frame).
    assert memo.misses == 7 and memo.hits == 8
    assert sorted(set(traced) - {4, 5, 6}) == [2, 3, 7, 8]
    # Another seed is another sweep, not a hit.
    scan_annotated(caster_at, cam, POSES, cam_from_lidar_kitti(), 5, seed=2, window=2,
                   params=COARSE, exact_depth=exact, memo=memo)  # fmt: skip
    assert memo.misses == 12


def test_the_raw_scan_shares_its_sweep_with_the_annotated_maps_through_the_memo(box_scene) -> None:  # type: ignore[no-untyped-def]
    from rsd.sensors import SweepMemo

    cam, caster, exact = box_scene
    memo = SweepMemo(maxsize=8)
    c_l = cam_from_lidar_kitti()
    plain = scan_frame(caster, cam, POSES[5], c_l, rng=frame_rng(1, 5), params=COARSE,
                       exact_depth=exact)  # fmt: skip
    shared = scan_frame(caster, cam, POSES[5], c_l, seed=1, frame=5, params=COARSE,
                        exact_depth=exact, memo=memo)  # fmt: skip
    assert np.array_equal(plain.depth, shared.depth)
    assert np.array_equal(plain.points_lidar, shared.points_lidar)
    assert (memo.hits, memo.misses) == (0, 1)
    scan_annotated(lambda j: caster, cam, POSES, c_l, 5, seed=1, window=1, params=COARSE,
                   exact_depth=exact, memo=memo)  # fmt: skip
    assert (memo.hits, memo.misses) == (1, 3)  # sweep 5 came from the raw scan
    with pytest.raises(RsdInputError, match="seed= and frame="):
        scan_frame(caster, cam, POSES[5], c_l, rng=frame_rng(1, 5), params=COARSE, memo=memo)
