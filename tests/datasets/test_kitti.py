"""KITTI adapter on KITTI-layout fixtures written here (no real KITTI on this machine)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.datasets.kitti import (
    KittiCalibration,
    KittiDataset,
    KittiFrame,
    find_kitti_root,
    parse_split_line,
    project_velodyne,
    read_calib_file,
    read_split,
    read_velodyne,
)

FX, CX, CY, W, H = 700.0, 600.5, 170.25, 1242, 375
BASELINE_TERM = 44.8  # P_rect_02[0, 3]: fx * 0.064 m, cam 2 is offset from cam 0


def write_calib(date_dir: Path) -> None:
    date_dir.mkdir(parents=True, exist_ok=True)
    p2 = [FX, 0, CX, BASELINE_TERM, 0, FX, CY, 0.0, 0, 0, 1, 0]
    (date_dir / "calib_cam_to_cam.txt").write_text(
        "calib_time: 09-Jan-2012 13:57:47\n"
        "R_rect_00: 1 0 0 0 1 0 0 0 1\n"
        f"P_rect_02: {' '.join(map(str, p2))}\n"
        f"S_rect_02: {W} {H}\n"
    )
    # Velodyne (x fwd, y left, z up) -> camera (x right, y down, z fwd), 0.27 m behind, 0.08 m up.
    (date_dir / "calib_velo_to_cam.txt").write_text("R: 0 -1 0 0 0 -1 1 0 0\nT: 0.0 -0.08 -0.27\n")


def test_shipped_splits_have_the_published_sizes():
    assert len(read_split("eigen_test")) == 697
    assert len(read_split("eigen_benchmark")) == 652
    assert len(read_split("eigen_train")) == 45_200
    assert len(read_split("eigen_val")) == 1_776
    bench = {(f.drive, f.index) for f in read_split("eigen_benchmark")}
    test = {(f.drive, f.index) for f in read_split("eigen_test")}
    assert bench < test


def test_parse_split_line_and_errors():
    f = parse_split_line("2011_09_26/2011_09_26_drive_0002_sync 0000000069 l")
    assert f == KittiFrame("2011_09_26", "2011_09_26_drive_0002_sync", 69, "l")
    assert f.name == "kitti/2011_09_26_drive_0002_sync/0000000069/l"
    for bad in ["2011_09_26 69 l", "a/b x l", "a/b 3 q"]:
        with pytest.raises(RsdInputError, match=r"expected|integer"):
            parse_split_line(bad, source="s.txt", lineno=3)
    with pytest.raises(RsdInputError, match="neither a known split"):
        read_split("no_such_split")


def test_calibration_reads_fields_and_camera(tmp_path):
    write_calib(tmp_path / "2011_09_26")
    calib = KittiCalibration.from_dir(tmp_path / "2011_09_26")
    assert calib.image_size == (W, H)
    cam = calib.camera()
    assert (cam.fx, cam.cx, cam.cy, cam.width, cam.height) == (FX, CX, CY, W, H)
    assert read_calib_file(tmp_path / "2011_09_26" / "calib_cam_to_cam.txt")[
        "S_rect_02"
    ].tolist() == [W, H]


def test_calibration_missing_field_names_file_and_field(tmp_path):
    d = tmp_path / "2011_09_26"
    write_calib(d)
    (d / "calib_velo_to_cam.txt").write_text("R: 1 0 0 0 1 0 0 0 1\n")
    with pytest.raises(RsdInputError, match=r"calib_velo_to_cam\.txt: field 'T' missing"):
        KittiCalibration.from_dir(d)


def test_project_velodyne_matches_hand_computation(tmp_path):
    write_calib(tmp_path / "d")
    calib = KittiCalibration.from_dir(tmp_path / "d")
    # A point 10 m ahead of the LiDAR, 1 m left, 0.5 m up: camera coords (-1, -0.58, 9.73).
    pts = np.array([[10.0, 1.0, 0.5, 0.3]])
    xc, yc, zc = -1.0, -0.5 - 0.08, 10.0 - 0.27
    u = np.round((FX * xc + CX * zc + BASELINE_TERM) / zc) - 1
    v = np.round((FX * yc + CY * zc) / zc) - 1
    depth = project_velodyne(pts, calib)
    assert depth.shape == (H, W) and depth.dtype == np.float32
    assert np.count_nonzero(depth) == 1
    assert depth[int(v), int(u)] == pytest.approx(zc, rel=1e-6)


def test_project_velodyne_nearest_wins_and_behind_dropped():
    calib = KittiCalibration(
        P_rect=np.array([[FX, 0, CX, 0], [0, FX, CY, 0], [0, 0, 1, 0]], dtype=float),
        R_rect=np.eye(4),
        cam0_from_velo=np.array(
            [[0, -1, 0, 0], [0, 0, -1, 0], [1, 0, 0, 0], [0, 0, 0, 1]], dtype=float
        ),
        image_size=(W, H),
    )
    # Two points on one camera ray (same pixel) and one behind the LiDAR.
    near, far, behind = [10.0, 1.0, 0.5, 1], [20.0, 2.0, 1.0, 1], [-5.0, 0.0, 0.0, 1]
    depth = project_velodyne(np.array([far, near, behind]), calib)
    assert np.count_nonzero(depth) == 1
    assert depth.max() == pytest.approx(10.0, rel=1e-6)


def test_read_velodyne_truncated(tmp_path):
    p = tmp_path / "0000000000.bin"
    np.arange(8, dtype=np.float32).tofile(p)
    assert read_velodyne(p).shape == (2, 4)
    np.arange(7, dtype=np.float32).tofile(p)
    with pytest.raises(RsdInputError, match="truncated"):
        read_velodyne(p)


def test_dataset_reports_missing_pieces_once(tmp_path):
    root = tmp_path / "kitti"
    frames = read_split("eigen_benchmark")[:3]
    write_calib(root / frames[0].date)
    for f in frames[:2]:  # third frame's drive image absent
        img = f.image_path(root)
        img.parent.mkdir(parents=True, exist_ok=True)
        img.write_bytes(b"")
        vel = f.velodyne_path(root)
        vel.parent.mkdir(parents=True, exist_ok=True)
        np.zeros((4, 4), np.float32).tofile(vel)
    split = tmp_path / "split.txt"
    split.write_text("\n".join(f"{f.date}/{f.drive} {f.index} l" for f in frames) + "\n")
    with pytest.warns(UserWarning, match="3 frames in split") as rec:
        ds = KittiDataset(root, split=split, gt="annotated")
    assert len(rec) == 1
    assert len(ds) == 0 and ds.missing == {"annotated depth": 2, "image (drive absent)": 1}
    with pytest.warns(UserWarning, match="1 without image"):
        ds = KittiDataset(root, split=split, gt="velodyne")
    assert len(ds) == 2 and "2 of 3 frames usable" in ds.summary()
    assert ds.read_gt(ds.frames[0]).shape == (H, W)


def test_find_kitti_root(tmp_path, monkeypatch):
    monkeypatch.delenv("RSD_KITTI_ROOT", raising=False)
    assert find_kitti_root() is None
    monkeypatch.setenv("RSD_KITTI_ROOT", str(tmp_path))
    assert find_kitti_root() == tmp_path
    with pytest.raises(RsdInputError, match="--kitti"):
        find_kitti_root(tmp_path / "absent")
