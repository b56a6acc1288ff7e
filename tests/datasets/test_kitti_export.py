"""Synthetic ↔ KITTI round trip: export rendered drives, read them back with the KITTI adapter."""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rsd._validate import RsdInputError
from rsd.camera import Camera
from rsd.datasets import RenderedDrive, render_drive
from rsd.datasets.kitti import (
    KittiCalibration,
    KittiDataset,
    project_velodyne,
    read_split,
    read_velodyne,
)
from rsd.datasets.kitti_export import (
    SPLIT_FILE,
    cam_to_cam_text,
    export_kitti,
    format_calib_value,
    projection_matrix,
)
from rsd.metrics import aggregate, compute
from rsd.scene import load_recipe
from rsd.sensors.projection import project_points
from tests.factories import make_drive_folder

CAMERA = Camera.kitti(96, 32)


@pytest.fixture(scope="module")
def drives(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A real 2-frame render (Mitsuba) and a copy of it with emulated annotated LiDAR maps."""
    rendered = tmp_path_factory.mktemp("rendered")
    render_drive(
        rendered, load_recipe("urban"), seed=1, frames=2, camera=CAMERA, spp=2, max_depth=2
    )
    with_lidar = tmp_path_factory.mktemp("with_lidar") / "drive"
    shutil.copytree(rendered, with_lidar)
    folder = with_lidar / "lidar" / "annotated"
    folder.mkdir(parents=True)
    reader = RenderedDrive(with_lidar)
    rng = np.random.default_rng(0)
    for name in reader.frame_names:
        depth = reader.read_depth(name)
        np.save(
            folder / f"{name}.npy",
            np.where(rng.random(depth.shape) < 0.3, depth * 1.01, 0).astype(np.float32),
        )
    return rendered, with_lidar


@pytest.fixture(scope="module")
def export(drives: tuple[Path, Path], tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    out = tmp_path_factory.mktemp("kitti")
    return export_kitti(list(drives), out)


def _dataset(export, gt: str = "annotated") -> KittiDataset:  # type: ignore[no-untyped-def]
    return KittiDataset(export.root, split=export.split_file, gt=gt)


def test_layout_split_and_manifest(export) -> None:  # type: ignore[no-untyped-def]
    root = export.root
    assert [d.drive for d in export.drives] == [
        "2000_01_01_drive_0001_sync",
        "2000_01_01_drive_0002_sync",
    ]
    assert [d.gt for d in export.drives] == ["exact", "annotated"]
    for d in export.drives:
        base = root / "2000_01_01" / d.drive
        assert sorted(p.name for p in (base / "image_02" / "data").iterdir()) == [
            "0000000000.png",
            "0000000001.png",
        ]
        gt_dir = (
            root
            / "data_depth_annotated"
            / "train"
            / d.drive
            / "proj_depth"
            / "groundtruth"
            / "image_02"
        )
        assert sorted(p.name for p in gt_dir.iterdir()) == ["0000000000.png", "0000000001.png"]
        stamps = (base / "image_02" / "timestamps.txt").read_text().splitlines()
        assert stamps == ["2000-01-01 00:00:00.000000000", "2000-01-01 00:00:00.100000000"]
        assert not (base / "velodyne_points").exists()
    assert (root / "2000_01_01" / "calib_cam_to_cam.txt").is_file()
    lines = (root / SPLIT_FILE).read_text().splitlines()
    assert lines[0] == "2000_01_01/2000_01_01_drive_0001_sync 0 l" and len(lines) == 4
    assert [f.name for f in read_split(root / SPLIT_FILE)][
        3
    ] == "kitti/2000_01_01_drive_0002_sync/0000000001/l"
    manifest = json.loads((root / "rsd_export.json").read_text())
    assert manifest["drives"][1]["gt"] == "annotated" and manifest["options"]["gt"] == "auto"
    assert any("velodyne_points not written" in n for n in export.notes)
    assert any("exported the exact depth" in n for n in export.notes)


def test_adapter_reads_every_frame_without_missing_pieces(export) -> None:  # type: ignore[no-untyped-def]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a missing piece would warn
        ds = _dataset(export)
    assert len(ds) == 4 and not ds.missing
    assert ds.summary().endswith("all 4 frames present (gt: annotated)")


def test_images_and_calibration_round_trip_exactly(export, drives) -> None:  # type: ignore[no-untyped-def]
    ds = _dataset(export)
    for frame, (source, index) in zip(ds, [(d, i) for d in drives for i in (0, 1)]):
        native = RenderedDrive(source)
        np.testing.assert_array_equal(ds.read_rgb(frame), native.read_rgb(index))
        assert (
            frame.image_path(ds.root).read_bytes()
            == (source / "rgb" / f"{index:06d}.png").read_bytes()
        )
        calib = ds.calibration(frame)
        assert ds.camera(frame) == native.camera  # fx, fy, cx, cy bit-exact: no half-pixel shift
        np.testing.assert_array_equal(calib.cam0_from_velo, native.cam_from_lidar)
        np.testing.assert_array_equal(calib.P_rect, projection_matrix(native.camera))
        np.testing.assert_array_equal(calib.R_rect, np.eye(4))
        assert calib.image_size == native.camera.size
    # cam 3 is the virtual right camera, 0.54 m to the right
    right = KittiCalibration.from_dir(ds.root / "2000_01_01", camera_id=3)
    assert right.P_rect[0, 3] == pytest.approx(-0.54 * CAMERA.fx)


def test_metrics_through_the_adapter_equal_the_native_metrics(export, drives) -> None:  # type: ignore[no-untyped-def]
    ds = _dataset(export)
    rng = np.random.default_rng(3)
    via_adapter, native_rows = [], []
    for frame, (source, index) in zip(ds, [(d, i) for d in drives for i in (0, 1)]):
        native = RenderedDrive(source)
        exact = native.read_depth(index)
        pred = (exact * rng.uniform(0.8, 1.2, exact.shape)).astype(np.float32) + 1.0
        gt = ds.read_gt(frame)
        if source == drives[0]:  # exact depth: the drive's own KITTI PNG, byte for byte
            native_gt = native.read_depth(index, png=True)
        else:  # annotated LiDAR map, quantised to KITTI's 1/256 m on export
            raw = np.load(source / "lidar" / "annotated" / f"{index:06d}.npy")
            native_gt = (np.rint(raw.astype(np.float64) * 256) / 256).astype(np.float32)
            assert compute(pred, gt) == pytest.approx(compute(pred, raw), rel=1e-3)
        np.testing.assert_array_equal(gt, native_gt)
        assert compute(pred, gt) == compute(pred, native_gt)
        via_adapter.append(compute(pred, gt))
        native_rows.append(compute(pred, native_gt))
        assert compute(pred, gt)["n_valid"] > 100
    assert aggregate(via_adapter) == aggregate(native_rows)


def test_velodyne_convention_equals_rsd_kitti_rounding(export) -> None:  # type: ignore[no-untyped-def]
    # Points written as a KITTI scan and projected by the adapter (monodepth2's round(x) - 1 on the
    # exported P_rect) land where rsd's own projection with rounding="kitti" puts them.
    ds = _dataset(export)
    frame = ds.frames[0]
    calib = ds.calibration(frame)
    native = RenderedDrive(export.drives[0].source)
    rng = np.random.default_rng(5)
    lidar = np.stack(
        [rng.uniform(2, 60, 20000), rng.uniform(-30, 30, 20000), rng.uniform(-2, 1.5, 20000)], 1
    )
    scan = np.zeros((len(lidar), 4), np.float32)
    scan[:, :3] = lidar
    path = ds.root / "scan.bin"
    scan.tofile(path)
    points = read_velodyne(path)[:, :3].astype(np.float64)
    adapter = project_velodyne(points, calib)
    cam = points @ native.cam_from_lidar[:3, :3].T + native.cam_from_lidar[:3, 3]
    ours, _ = project_points(cam, native.camera, rounding="kitti")
    assert np.count_nonzero(ours) > 500
    np.testing.assert_array_equal(adapter > 0, ours > 0)
    np.testing.assert_allclose(adapter, ours, rtol=1e-6)


def test_calibration_numbers_read_back_bit_exactly() -> None:
    for value in (721.5377, 55.771029951690814, -0.08000000000000007, 0.0, -0.0, 1e-300):
        text = format_calib_value(value)
        assert float(text) == value and not text.startswith("-0.0")
    assert format_calib_value(721.5377) == "7.215377e+02"  # KITTI's own spelling
    text = cam_to_cam_text(CAMERA, date="2011_09_26")
    assert text.splitlines()[0] == "calib_time: 26-Sep-2011 00:00:00"
    assert {line.split(":")[0] for line in text.splitlines()} >= {f"P_rect_0{c}" for c in range(4)}


def test_drives_with_other_calibrations_get_their_own_date(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    make_drive_folder(a, seed=0)
    make_drive_folder(b, seed=1, width=64, height=24)
    result = export_kitti([tmp_path], tmp_path / "out", gt="exact", date="2011_09_26")
    assert [(d.date, d.drive) for d in result.drives] == [
        ("2011_09_26", "2011_09_26_drive_0001_sync"), ("2011_09_27", "2011_09_27_drive_0002_sync"),
    ]  # fmt: skip
    ds = KittiDataset(result.root, split=result.split_file)
    assert [ds.camera(f).size for f in ds] == [(96, 32), (96, 32), (64, 24), (64, 24)]


def test_gt_choices_and_refusals(tmp_path: Path) -> None:
    plain, lidar = tmp_path / "plain", tmp_path / "lidar"
    make_drive_folder(plain)
    make_drive_folder(lidar, annotated=True)
    with pytest.raises(RsdInputError, match="lidar/annotated"):
        export_kitti([plain], tmp_path / "x", gt="annotated")
    result = export_kitti([lidar], tmp_path / "e", gt="exact")
    assert result.drives[0].gt == "exact"
    ds = KittiDataset(result.root, split=result.split_file)
    np.testing.assert_array_equal(
        ds.read_gt(ds.frames[0]), RenderedDrive(lidar).read_depth(0, png=True)
    )
    with pytest.raises(RsdInputError, match="earlier KITTI export"):
        export_kitti([lidar], tmp_path / "e")
    again = export_kitti([lidar], tmp_path / "e", gt="annotated", overwrite=True)
    assert again.drives[0].gt == "annotated"
    with pytest.raises(RsdInputError, match="YYYY_MM_DD"):
        export_kitti([lidar], tmp_path / "f", date="26.09.2011")
    with pytest.raises(RsdInputError, match="not a rendered drive"):
        export_kitti([tmp_path / "nothing"], tmp_path / "g")
    with pytest.raises(RsdInputError, match="twice"):
        export_kitti([lidar, lidar], tmp_path / "h")


def test_missing_pieces_of_an_export_are_reported(tmp_path: Path) -> None:
    make_drive_folder(tmp_path / "d", frames=3)
    result = export_kitti([tmp_path / "d"], tmp_path / "out")
    gt = result.drives[0].kitti_frames()[2].annotated_paths(result.root)[0]
    gt.unlink()
    with pytest.warns(UserWarning, match="1 without annotated depth; 2 frames remain"):
        ds = KittiDataset(result.root, split=result.split_file)
    assert len(ds) == 2


@pytest.mark.slow
def test_emulated_velodyne_scans_project_to_the_native_lidar_map(drives, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from rsd.sensors import LidarParams, frame_rng, scan_frame

    result = export_kitti([drives[0]], tmp_path / "out", velodyne=True, lidar_seed=4)
    # read_gt projects the points at the drive's own size (as KITTI's tools do), not at 1242x375
    # resampled: compare with a scan projected the same way (its points are the same).
    at_drive_size = LidarParams(native_width=0, native_height=0)
    assert not any("velodyne_points not written" in n for n in result.notes)
    ds = KittiDataset(result.root, split=result.split_file, gt="velodyne")
    native = RenderedDrive(drives[0])
    for frame in ds:
        scan = scan_frame(
            native.ray_caster(frame.index), native.camera, native.world_from_cam(frame.index),
            native.cam_from_lidar, rng=frame_rng(4, frame.index), exact_depth=native.read_depth(frame.index),
            params=at_drive_size,
        )  # fmt: skip
        points = read_velodyne(frame.velodyne_path(ds.root))
        np.testing.assert_array_equal(points[:, :3], scan.points_lidar)
        gt = ds.read_gt(frame)
        # the native map was projected from float64 points, the scan file holds float32 ones
        agree = (gt > 0) == (scan.depth > 0)
        assert agree.mean() > 0.995
        both = (gt > 0) & (scan.depth > 0)
        assert np.abs(gt[both] / scan.depth[both] - 1).max() < 1e-3


@settings(max_examples=200, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False))
def test_any_calibration_number_reads_back_bit_exactly(value: float) -> None:
    assert float(format_calib_value(value)) == value


@pytest.mark.slow
def test_annotated_maps_of_rsd_sensors_lidar_are_exported_byte_for_byte(
    drives, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    from rsd.cli import main

    drive = tmp_path / "drive"
    shutil.copytree(drives[0], drive)
    assert main(["sensors", "lidar", str(drive), "--mode", "annotated", "--seed", "0"]) == 0
    result = export_kitti([drive], tmp_path / "out")
    assert result.drives[0].gt == "annotated"
    ds = KittiDataset(result.root, split=result.split_file)
    for frame in ds:
        source = drive / "lidar" / "annotated" / f"{frame.index:06d}.png"
        assert frame.annotated_paths(ds.root)[0].read_bytes() == source.read_bytes()
        assert np.count_nonzero(ds.read_gt(frame)) > 100
