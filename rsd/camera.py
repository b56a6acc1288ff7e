"""Pinhole camera, KITTI defaults and the camera/LiDAR rig.

Axes
----
* camera: OpenCV (x right, y down, z forward); depth is z in this frame.
* world: x forward along the road at the start of a drive, y left, z up; the road surface is z = 0.
* LiDAR: Velodyne (x forward, y left, z up).

Pixel convention
----------------
Pixel ``(u, v)`` (column, row) covers the continuous image square ``[u, u+1) × [v, v+1)``; its
centre is ``(u + 0.5, v + 0.5)``. A ray through the centre of pixel ``(u, v)`` has camera-frame
direction ``((u + 0.5 - cx) / fx, (v + 0.5 - cy) / fy, 1)``. So a flat road ``h`` metres below the
camera is seen at ``z = fy·h / (v + 0.5 - cy)``. Projection maps a point to pixel
``(floor(x), floor(y))`` of its image coordinates ``(x, y) = (fx·X/Z + cx, fy·Y/Z + cy)``. With
this convention scaling K with the resolution is exact: ``fx' = fx·W'/W``, ``cx' = cx·W'/W``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rsd._validate import RsdInputError, check_range

__all__ = [
    "CAMERA_HEIGHT",
    "KITTI_HEIGHT",
    "KITTI_WIDTH",
    "LIDAR_HEIGHT",
    "WORLD_FROM_CAM_ROTATION",
    "Camera",
    "cam_from_lidar_kitti",
    "parse_size",
    "world_from_cam_pose",
]

KITTI_WIDTH = 1242
KITTI_HEIGHT = 375
KITTI_FX = 721.5377
KITTI_FY = 721.5377
KITTI_CX = 609.5593
KITTI_CY = 172.8540

#: Height of KITTI's cam 2 above the road, metres.
CAMERA_HEIGHT = 1.65
#: Height of KITTI's Velodyne HDL-64E above the road, metres.
LIDAR_HEIGHT = 1.73

#: Rotation taking camera-frame vectors (x right, y down, z forward) to the world frame
#: (x forward, y left, z up) for a camera looking along world +x, level.
WORLD_FROM_CAM_ROTATION = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: intrinsics and image size.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Focal lengths in pixels.
    cx, cy : float
        Principal point in pixels (continuous image coordinates, see the module docstring).
    """

    width: int = KITTI_WIDTH
    height: int = KITTI_HEIGHT
    fx: float = KITTI_FX
    fy: float = KITTI_FY
    cx: float = KITTI_CX
    cy: float = KITTI_CY

    def __post_init__(self) -> None:
        check_range(self.width, name="width", low=1)
        check_range(self.height, name="height", low=1)
        check_range(self.fx, name="fx", low=0, low_open=True)
        check_range(self.fy, name="fy", low=0, low_open=True)

    @classmethod
    def kitti(cls, width: int = KITTI_WIDTH, height: int = KITTI_HEIGHT) -> Camera:
        """KITTI's left colour camera (cam 2), with K scaled to ``width × height``."""
        sx, sy = width / KITTI_WIDTH, height / KITTI_HEIGHT
        return cls(width, height, KITTI_FX * sx, KITTI_FY * sy, KITTI_CX * sx, KITTI_CY * sy)

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` in pixels."""
        return self.width, self.height

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)``: the shape of a depth map of this camera."""
        return self.height, self.width

    @property
    def K(self) -> NDArray[np.float64]:
        """The 3×3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, width: int, height: int) -> Camera:
        """The same camera at another resolution (K scaled exactly)."""
        sx, sy = width / self.width, height / self.height
        return Camera(width, height, self.fx * sx, self.fy * sy, self.cx * sx, self.cy * sy)

    def pixel_directions(self) -> NDArray[np.float64]:
        """Camera-frame directions through every pixel centre, with z = 1.

        Returns
        -------
        dirs : ndarray of shape (H, W, 3), float64
            ``((u + 0.5 - cx)/fx, (v + 0.5 - cy)/fy, 1)``; a hit at ray distance ``r`` along the
            normalised direction has z-depth ``r / |dirs[v, u]|``.
        """
        u = (np.arange(self.width) + 0.5 - self.cx) / self.fx
        v = (np.arange(self.height) + 0.5 - self.cy) / self.fy
        dirs = np.empty((self.height, self.width, 3))
        dirs[..., 0] = u[None, :]
        dirs[..., 1] = v[:, None]
        dirs[..., 2] = 1.0
        return dirs

    def project(
        self, points_cam: NDArray[np.floating]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Project camera-frame points to continuous image coordinates.

        Parameters
        ----------
        points_cam : ndarray of shape (N, 3)
            Points in the camera frame, metres.

        Returns
        -------
        x, y : ndarray of shape (N,), float64
            Image coordinates; the pixel is ``(floor(x), floor(y))``. NaN where ``z <= 0``.
        z : ndarray of shape (N,), float64
            Depth, metres.
        """
        p = np.asarray(points_cam, dtype=np.float64)
        z = p[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(z > 0, self.fx * p[:, 0] / z + self.cx, np.nan)
            y = np.where(z > 0, self.fy * p[:, 1] / z + self.cy, np.nan)
        return x, y, z

    def to_dict(self) -> dict[str, float | int | list[list[float]]]:
        """JSON-ready description (the fields plus K)."""
        return {
            "width": self.width,
            "height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "K": self.K.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> Camera:
        """Inverse of :meth:`to_dict` (K is ignored; the fields are authoritative)."""
        try:
            return cls(
                int(data["width"]),  # type: ignore[call-overload]
                int(data["height"]),  # type: ignore[call-overload]
                float(data["fx"]),  # type: ignore[arg-type]
                float(data["fy"]),  # type: ignore[arg-type]
                float(data["cx"]),  # type: ignore[arg-type]
                float(data["cy"]),  # type: ignore[arg-type]
            )
        except KeyError as exc:
            raise RsdInputError(f"camera: missing field {exc.args[0]!r}") from exc


def parse_size(text: str) -> tuple[int, int]:
    """Parse ``"WIDTHxHEIGHT"`` (e.g. ``"1242x375"``) into ``(width, height)``."""
    try:
        w, h = text.lower().split("x")
        width, height = int(w), int(h)
    except ValueError as exc:
        raise RsdInputError(f"size: expected WIDTHxHEIGHT such as 1242x375, got {text!r}") from exc
    if width < 8 or height < 8:
        raise RsdInputError(f"size: width and height must be >= 8, got {text!r}")
    return width, height


def world_from_cam_pose(
    position: NDArray[np.floating] | tuple[float, float, float],
    yaw: float = 0.0,
    pitch: float = 0.0,
) -> NDArray[np.float64]:
    """4×4 ``world_from_cam`` for a camera at ``position`` (world, metres), heading ``yaw``.

    ``yaw`` (radians) turns the optical axis left about world z; ``pitch`` (radians) tilts it up.
    """
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    r_yaw = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    # Pitch about world y after yaw: positive pitch raises the optical axis.
    r_pitch = np.array([[cp, 0.0, -sp], [0.0, 1.0, 0.0], [sp, 0.0, cp]])
    pose = np.eye(4)
    pose[:3, :3] = r_yaw @ r_pitch @ WORLD_FROM_CAM_ROTATION
    pose[:3, 3] = np.asarray(position, dtype=np.float64)
    return pose


def cam_from_lidar_kitti(
    *, behind: float = 0.27, right: float = 0.06, above: float = LIDAR_HEIGHT - CAMERA_HEIGHT
) -> NDArray[np.float64]:
    """4×4 ``cam_from_lidar`` of KITTI's mount: the Velodyne ~0.27 m behind, 0.06 m right of and
    0.08 m above cam 2, axes aligned (LiDAR x forward = camera z)."""
    pose = np.eye(4)
    pose[:3, :3] = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    pose[:3, 3] = [right, -above, -behind]
    return pose
