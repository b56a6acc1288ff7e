import numpy as np
import pytest

from rsd._validate import RsdInputError
from rsd.camera import (
    CAMERA_HEIGHT,
    LIDAR_HEIGHT,
    Camera,
    cam_from_lidar_kitti,
    parse_size,
    world_from_cam_pose,
)


def test_kitti_defaults_and_exact_scaling():
    cam = Camera.kitti()
    assert cam.shape == (375, 1242)
    assert cam.fx == pytest.approx(721.5377) and cam.cy == pytest.approx(172.8540)
    small = Camera.kitti(416, 128)
    assert small.fx == pytest.approx(721.5377 * 416 / 1242)
    assert small.cy == pytest.approx(172.8540 * 128 / 375)
    # Scaling back and forth is exact in the [u, u+1) pixel convention.
    back = small.scaled(1242, 375)
    assert back.cx == pytest.approx(cam.cx) and back.fy == pytest.approx(cam.fy)


def test_pixel_directions_go_through_pixel_centres():
    cam = Camera(width=4, height=3, fx=2.0, fy=4.0, cx=2.0, cy=1.5)
    d = cam.pixel_directions()
    assert d.shape == (3, 4, 3)
    assert d[0, 0].tolist() == [(0.5 - 2.0) / 2.0, (0.5 - 1.5) / 4.0, 1.0]
    assert d[2, 3].tolist() == [(3.5 - 2.0) / 2.0, (2.5 - 1.5) / 4.0, 1.0]


def test_project_inverts_pixel_directions():
    cam = Camera.kitti(416, 128)
    dirs = cam.pixel_directions().reshape(-1, 3) * 7.0
    x, y, z = cam.project(dirs)
    u = np.floor(x).astype(int)
    v = np.floor(y).astype(int)
    uu, vv = np.meshgrid(np.arange(416), np.arange(128))
    assert np.array_equal(u, uu.ravel()) and np.array_equal(v, vv.ravel())
    assert np.allclose(z, 7.0)


def test_project_behind_camera_is_nan():
    x, y, _ = Camera.kitti().project(np.array([[0.0, 0.0, -1.0]]))
    assert np.isnan(x[0]) and np.isnan(y[0])


def test_camera_dict_round_trip():
    cam = Camera.kitti(640, 192)
    assert Camera.from_dict(cam.to_dict()) == cam
    with pytest.raises(RsdInputError, match="missing field 'fx'"):
        Camera.from_dict({"width": 1, "height": 1})


def test_world_from_cam_axes():
    pose = world_from_cam_pose((0.0, 0.0, CAMERA_HEIGHT))
    # Optical axis (cam z) looks along world +x; cam y (down) is world -z; cam x (right) is world -y.
    assert np.allclose(pose[:3, :3] @ [0, 0, 1], [1, 0, 0])
    assert np.allclose(pose[:3, :3] @ [0, 1, 0], [0, 0, -1])
    assert np.allclose(pose[:3, :3] @ [1, 0, 0], [0, -1, 0])
    left = world_from_cam_pose((0.0, 0.0, 1.0), yaw=np.pi / 2)
    assert np.allclose(left[:3, :3] @ [0, 0, 1], [0, 1, 0])


def test_cam_from_lidar_kitti_mount():
    cam_from_lidar = cam_from_lidar_kitti()
    origin = cam_from_lidar @ [0, 0, 0, 1]
    # LiDAR 0.27 m behind, 0.06 m right of and 0.08 m above the camera.
    assert np.allclose(origin[:3], [0.06, -(LIDAR_HEIGHT - CAMERA_HEIGHT), -0.27])
    # LiDAR forward (x) is camera forward (z); LiDAR up (z) is camera -y.
    assert np.allclose(cam_from_lidar[:3, :3] @ [1, 0, 0], [0, 0, 1])
    assert np.allclose(cam_from_lidar[:3, :3] @ [0, 0, 1], [0, -1, 0])


@pytest.mark.parametrize("text", ["1242", "axb", "4x4", "-5x10"])
def test_parse_size_rejects_bad_input(text):
    with pytest.raises(RsdInputError, match="size"):
        parse_size(text)


def test_parse_size():
    assert parse_size("1242x375") == (1242, 375)
