"""KITTI calibration files and Velodyne scans: reading them, and projecting a scan into the camera.

:func:`project_velodyne` projects exactly as monodepth2's ``generate_depth_map`` (see
:mod:`rsd.datasets.kitti` for the ground-truth sources that use it).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rsd._validate import RsdInputError
from rsd.camera import Camera

__all__ = ["KittiCalibration", "project_velodyne", "read_calib_file", "read_velodyne"]


def read_calib_file(path: str | Path) -> dict[str, NDArray[np.float64]]:
    """Read a KITTI calibration text file (``key: v1 v2 ...`` per line) into float arrays.

    Non-numeric entries (``calib_time: 09-Jan-2012 ...``) are skipped.
    """
    path = Path(path)
    if not path.is_file():
        raise RsdInputError(f"{path}: KITTI calibration file not found")
    out: dict[str, NDArray[np.float64]] = {}
    for line in path.read_text().splitlines():
        if ":" not in line:
            continue
        key, value = line.split(":", 1)
        try:
            out[key.strip()] = np.array([float(v) for v in value.split()])
        except ValueError:
            continue
    return out


def _field(
    calib: dict[str, NDArray[np.float64]], key: str, size: int, path: Path
) -> NDArray[np.float64]:
    if key not in calib:
        raise RsdInputError(f"{path}: field {key!r} missing")
    if calib[key].size != size:
        raise RsdInputError(
            f"{path}: field {key!r}: expected {size} numbers, got {calib[key].size}"
        )
    return calib[key]


@dataclass(frozen=True)
class KittiCalibration:
    """The calibration of one KITTI recording day, for one colour camera.

    Attributes
    ----------
    P_rect : ndarray of shape (3, 4)
        Rectified projection matrix of the camera (``P_rect_02`` or ``P_rect_03``).
    R_rect : ndarray of shape (4, 4)
        Rectifying rotation ``R_rect_00`` padded to 4×4.
    cam0_from_velo : ndarray of shape (4, 4)
        Velodyne → unrectified cam 0 (``calib_velo_to_cam.txt``: R, T).
    image_size : (int, int)
        ``(width, height)`` of the rectified image (``S_rect_0c``).
    """

    P_rect: NDArray[np.float64]
    R_rect: NDArray[np.float64]
    cam0_from_velo: NDArray[np.float64]
    image_size: tuple[int, int]

    @classmethod
    def from_dir(cls, calib_dir: str | Path, camera_id: int = 2) -> KittiCalibration:
        """Read ``calib_cam_to_cam.txt`` and ``calib_velo_to_cam.txt`` of a date folder."""
        calib_dir = Path(calib_dir)
        c2c_path = calib_dir / "calib_cam_to_cam.txt"
        v2c_path = calib_dir / "calib_velo_to_cam.txt"
        c2c, v2c = read_calib_file(c2c_path), read_calib_file(v2c_path)
        p_rect = _field(c2c, f"P_rect_0{camera_id}", 12, c2c_path).reshape(3, 4)
        r_rect = np.eye(4)
        r_rect[:3, :3] = _field(c2c, "R_rect_00", 9, c2c_path).reshape(3, 3)
        velo = np.eye(4)
        velo[:3, :3] = _field(v2c, "R", 9, v2c_path).reshape(3, 3)
        velo[:3, 3] = _field(v2c, "T", 3, v2c_path)
        size = _field(c2c, f"S_rect_0{camera_id}", 2, c2c_path)
        return cls(p_rect, r_rect, velo, (int(size[0]), int(size[1])))

    @property
    def image_from_velo(self) -> NDArray[np.float64]:
        """3×4 projection of homogeneous Velodyne points to homogeneous image coordinates."""
        return self.P_rect @ self.R_rect @ self.cam0_from_velo

    def camera(self) -> Camera:
        """The rectified camera as an rsd :class:`~rsd.camera.Camera` (intrinsics of P_rect)."""
        w, h = self.image_size
        return Camera(
            w,
            h,
            float(self.P_rect[0, 0]),
            float(self.P_rect[1, 1]),
            float(self.P_rect[0, 2]),
            float(self.P_rect[1, 2]),
        )


def read_velodyne(path: str | Path) -> NDArray[np.float32]:
    """Read a KITTI Velodyne scan: float32 (N, 4) = x, y, z (metres, LiDAR frame), reflectance."""
    path = Path(path)
    try:
        raw = np.fromfile(path, dtype=np.float32)
    except OSError as exc:
        raise RsdInputError(f"{path}: cannot read Velodyne scan: {exc}") from exc
    if raw.size % 4:
        raise RsdInputError(
            f"{path}: Velodyne scan size {raw.size} floats is not a multiple of 4 (truncated?)"
        )
    return raw.reshape(-1, 4)


def project_velodyne(points: NDArray[np.floating], calib: KittiCalibration) -> NDArray[np.float32]:
    """Project a Velodyne scan into the camera as monodepth2's ``generate_depth_map`` does.

    Parameters
    ----------
    points : ndarray of shape (N, 3) or (N, 4)
        LiDAR-frame points, metres (a 4th column is ignored).
    calib : KittiCalibration

    Returns
    -------
    depth : ndarray of shape (H, W), float32, metres, 0 = no point
        Pixel ``(round(x) - 1, round(y) - 1)`` of each point in front of the LiDAR; the nearest
        point wins where several land on one pixel.
    """
    pts = np.asarray(points, dtype=np.float64)[:, :3]
    pts = pts[pts[:, 0] >= 0]
    hom = np.concatenate([pts, np.ones((len(pts), 1))], axis=1)
    img = hom @ calib.image_from_velo.T
    z = img[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        # np.round rounds half to even, as monodepth2 (which uses np.round too) does.
        u = np.round(img[:, 0] / z) - 1
        v = np.round(img[:, 1] / z) - 1
    w, h = calib.image_size
    ok = np.isfinite(u) & np.isfinite(v) & (u >= 0) & (v >= 0) & (u < w) & (v < h) & (z > 0)
    depth = np.full(h * w, np.inf)
    np.minimum.at(depth, v[ok].astype(np.int64) * w + u[ok].astype(np.int64), z[ok])
    depth[~np.isfinite(depth)] = 0.0
    return depth.reshape(h, w).astype(np.float32)
