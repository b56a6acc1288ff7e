"""Synthetic data with known answers, shared by rsd's tests and the benchmark scripts in ``bench/``.

Everything here is seeded and needs no rendered data, downloaded model or KITTI copy:

- calibration: :func:`make_affine_points` (points on a line with gross outliers at known indices),
  :func:`make_calibration_frame` (a KITTI-sized road frame with a known affine map);
- ray casting: :class:`AnalyticCaster` (planes and boxes, exact to float64) and the synthetic
  street of :func:`street_caster` / :func:`street_frames`, for the sensor and teacher emulators;
- depth: :func:`road_depth` (a flat road seen by a level camera);
- students: :func:`student_frames`, whose depth can be read from their appearance, and
  :func:`corrupt_depth_labels`;
- KITTI: :func:`write_kitti_root`, a KITTI-layout folder with teacher predictions.

Only numpy is imported at module level; :mod:`rsd.render` and :mod:`rsd.io` are imported by the
functions that need them. One module per item above (:mod:`rsd.testing.calibration`,
:mod:`rsd.testing.street`, :mod:`rsd.testing.students`, :mod:`rsd.testing.kitti`), each
independent of the others; all are re-exported here, the one place ``tests/factories.py`` and the
``bench/`` scripts import from.
"""

from __future__ import annotations

from rsd.testing.calibration import CalibrationFrame, make_affine_points, make_calibration_frame
from rsd.testing.kitti import KITTI_FIXTURE_SIZE, write_kitti_root
from rsd.testing.street import (
    AnalyticCaster,
    render_depth_semantics,
    road_caster,
    road_depth,
    step_caster,
    street_caster,
    street_frames,
)
from rsd.testing.students import corrupt_depth_labels, student_frames

__all__ = [
    "KITTI_FIXTURE_SIZE",
    "AnalyticCaster",
    "CalibrationFrame",
    "corrupt_depth_labels",
    "make_affine_points",
    "make_calibration_frame",
    "render_depth_semantics",
    "road_caster",
    "road_depth",
    "step_caster",
    "street_caster",
    "street_frames",
    "student_frames",
    "write_kitti_root",
]
