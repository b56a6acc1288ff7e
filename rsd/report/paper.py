"""The paper's published KITTI numbers, shown beside ours as a reference (never as our results).

Source: the "RANSAC-scaled depth" paper (not shipped with rsd), KITTI Eigen
split. Table 2: pseudo-labels of each calibration method against KITTI ground truth (train and
test). Table 3: a DepthAnything V2 Small student trained on each label source, on the Eigen test
set (652 annotated frames). Table 3's header prints "δ1 ↓", a typo: δ1 is higher-is-better.
The paper writes its Eq. 1 as d = s·rel + t; rsd's validation (docs/validation.md) found that its
rows are reproduced by fitting Depth Anything's output in disparity space (threshold 0.1 1/m), so
ours are shown from disparity-space fits, the default space.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Final

__all__ = [
    "PAPER_GT",
    "PAPER_METHODS",
    "PAPER_PSEUDO_LABELS",
    "PAPER_SPACE",
    "PAPER_STUDENTS",
    "PAPER_TITLE",
]

PAPER_METHODS: Final = ("baseline", "mse", "masked_mse", "ransac", "masked_ransac")
"""The paper's five methods: the headline rows of every table and figure; other estimators come second."""
PAPER_TITLE: Final = "paper (real KITTI)"
PAPER_SPACE: Final = (
    "disparity"  # the space that reproduced the paper's rows (rsd.calib.DEFAULT_SPACE)
)
PAPER_GT: Final = "KITTI Eigen split, LiDAR-based ground truth"

_COLUMNS = ("d1", "d2", "d3", "abs_rel", "rmse", "rmse_log")


def _rows(
    table: dict[str, tuple[float, ...]],
) -> MappingProxyType[str, MappingProxyType[str, float]]:
    return MappingProxyType(
        {m: MappingProxyType(dict(zip(_COLUMNS, vals, strict=True))) for m, vals in table.items()}
    )


PAPER_PSEUDO_LABELS: Final = _rows(
    {  # Table 2, keyed by rsd method name
        "baseline": (0.773, 0.953, 0.990, 0.171, 4.406, 0.199),
        "mse": (0.806, 0.962, 0.991, 0.152, 4.501, 0.186),
        "masked_mse": (0.836, 0.969, 0.993, 0.134, 4.047, 0.168),
        "ransac": (0.809, 0.965, 0.992, 0.153, 4.308, 0.183),
        "masked_ransac": (0.836, 0.970, 0.994, 0.134, 4.043, 0.167),
    }
)

PAPER_STUDENTS: Final = _rows(
    {  # Table 3, keyed by label source
        "baseline": (0.815, 0.959, 0.989, 0.151, 4.032, 0.181),
        "masked_ransac": (0.863, 0.971, 0.994, 0.115, 4.055, 0.156),
    }
)
