"""LiDAR emulation: an HDL-64E sweep traced from its own mount, projected into the camera.

``raw`` mode (:func:`scan_frame`) is one sweep, like KITTI's projected Velodyne; ``annotated``
mode (:func:`scan_annotated`) accumulates ±5 sweeps and filters them, like KITTI's annotated
depth maps. See ``docs/noise.md``.
"""

from rsd.sensors.annotated import consistency_filter, scan_annotated
from rsd.sensors.drive import scan_drive, scan_drive_frame
from rsd.sensors.lidar import (
    STATUS_CODES,
    LidarParams,
    LidarScan,
    camera_depth_at,
    frame_rng,
    scan_frame,
)
from rsd.sensors.pattern import ScanPattern, hdl64e_elevations, hdl64e_pattern
from rsd.sensors.projection import crop_density, parallax_mask, pixel_of, project_points

__all__ = [
    "STATUS_CODES",
    "LidarParams",
    "LidarScan",
    "ScanPattern",
    "camera_depth_at",
    "consistency_filter",
    "crop_density",
    "frame_rng",
    "hdl64e_elevations",
    "hdl64e_pattern",
    "parallax_mask",
    "pixel_of",
    "project_points",
    "scan_annotated",
    "scan_drive",
    "scan_drive_frame",
    "scan_frame",
]
