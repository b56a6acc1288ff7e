"""LiDAR emulation: an HDL-64E sweep traced from its own mount, projected into the camera.

``raw`` mode (:func:`scan_frame`) is one sweep, like KITTI's projected Velodyne; ``annotated``
mode (:func:`scan_annotated`) accumulates ±5 sweeps and cleans them against an emulated stereo
estimate, like KITTI's annotated depth maps. Both are projected at KITTI's native 1242×375 and
resampled to the output image. See ``docs/noise.md``.
"""

from rsd.sensors.annotated import (
    CLEANING_RULES,
    SWEEP_RULES,
    SweepMemo,
    consistency_filter,
    extend_poses,
    local_agreement,
    scan_annotated,
)
from rsd.sensors.drive import drive_sweeps, scan_drive, scan_drive_frame
from rsd.sensors.lidar import (
    KITTI_DENSITY,
    LIDAR_PRESETS,
    STATUS_CODES,
    LidarParams,
    LidarScan,
    artefact_rates,
    camera_depth_at,
    frame_rng,
    native_camera,
    scan_frame,
)
from rsd.sensors.pattern import (
    KITTI_AZIMUTH_STEP_DEG,
    ScanPattern,
    azimuth_step_at,
    hdl64e_elevations,
    hdl64e_pattern,
)
from rsd.sensors.projection import (
    RESAMPLE_RULES,
    crop_density,
    depth_spread,
    edge_errors,
    parallax_mask,
    pixel_of,
    project_points,
    resample_sparse,
)
from rsd.sensors.stereo import StereoCheck, stereo_consistent, stereo_disparity

__all__ = [
    "CLEANING_RULES",
    "KITTI_AZIMUTH_STEP_DEG",
    "KITTI_DENSITY",
    "LIDAR_PRESETS",
    "RESAMPLE_RULES",
    "STATUS_CODES",
    "SWEEP_RULES",
    "LidarParams",
    "LidarScan",
    "ScanPattern",
    "StereoCheck",
    "SweepMemo",
    "artefact_rates",
    "azimuth_step_at",
    "camera_depth_at",
    "consistency_filter",
    "crop_density",
    "depth_spread",
    "drive_sweeps",
    "edge_errors",
    "extend_poses",
    "frame_rng",
    "hdl64e_elevations",
    "hdl64e_pattern",
    "local_agreement",
    "native_camera",
    "parallax_mask",
    "pixel_of",
    "project_points",
    "resample_sparse",
    "scan_annotated",
    "scan_drive",
    "scan_drive_frame",
    "scan_frame",
    "stereo_consistent",
    "stereo_disparity",
]
