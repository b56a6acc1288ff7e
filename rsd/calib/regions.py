"""Fit regions: which pixels a calibration may use at all, and their registry.

A fit region is decided *before* the support strategy: the support percentiles (the paper's
p10/p90, Eq. 2) are taken over the fit region, and only fit-region pixels can be support.

=============  =======  ==========================================================================
name           oracle   pixels
=============  =======  ==========================================================================
``all``        no       every pixel where both teachers give a value (finite, metric > 0): the
                        paper's Ω taken literally, sky included
``uncapped``   no       ``all`` minus the pixels where the metric teacher is at its cap
                        (``metric >= metric_cap``, 80 m by default): what a metric network says
                        about sky and far range carries no scale information. Uses no ground
                        truth; **the default**
``eval``       yes      ``all`` within an explicit ``region`` mask, normally the evaluation
                        region (crop, ``0 < gt <= 80 m``). It uses ground truth, so it is an
                        oracle and is labelled so wherever it appears
=============  =======  ==========================================================================

Why ``uncapped`` is the default: a metric teacher trained for KITTI saturates at its maximum depth
on sky (80 m for the KITTI-trained networks and rsd's emulator), while Depth Anything's disparity
goes to ~0 there, so sky pixels are pairs (80 m, ~0) that no affine map of the structure explains.
With ``all`` they are a large share of the p10/p90 support (on rsd's quick frames 32 %) and pull
the fit; ``uncapped`` removes them without looking at ground truth. docs/calibration.md has the
measurements.

New regions plug in with ``FIT_REGIONS.register(name, FitRegion(...))``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rsd._validate import RsdInputError
from rsd.calib._registry import Registry

__all__ = [
    "DEFAULT_FIT_REGION",
    "DEFAULT_METRIC_CAP",
    "FIT_REGIONS",
    "FitRegion",
    "fit_region_mask",
]

#: The metric teacher's cap assumed by ``uncapped``, metres (KITTI's evaluation cap).
DEFAULT_METRIC_CAP = 80.0
#: The fit region of :func:`rsd.calib.calibrate` when none is given.
DEFAULT_FIT_REGION = "uncapped"

RegionFn = Callable[
    [NDArray[np.floating], NDArray[np.bool_], float, "NDArray[np.bool_] | None"], NDArray[np.bool_]
]


@dataclass(frozen=True)
class FitRegion:
    """A registered fit region.

    Attributes
    ----------
    name : str
    select : callable
        ``select(metric_depth, valid, metric_cap, region) -> mask``: ``valid`` (H, W) bool is
        "both teachers give a value" (and the caller's extra mask); returns a subset of it.
        Elementwise only (``&``, ``<``), so the torch engine applies it to (B, H, W) tensors too.
    oracle : bool
        True when the region uses ground truth (``eval``).
    summary : str
    """

    name: str
    select: RegionFn
    oracle: bool
    summary: str


def _all(
    metric: NDArray[np.floating],
    valid: NDArray[np.bool_],
    cap: float,
    region: NDArray[np.bool_] | None,
) -> NDArray[np.bool_]:
    return valid


def _uncapped(
    metric: NDArray[np.floating],
    valid: NDArray[np.bool_],
    cap: float,
    region: NDArray[np.bool_] | None,
) -> NDArray[np.bool_]:
    with np.errstate(invalid="ignore"):
        return valid & (metric < np.float32(cap))


def _eval(
    metric: NDArray[np.floating],
    valid: NDArray[np.bool_],
    cap: float,
    region: NDArray[np.bool_] | None,
) -> NDArray[np.bool_]:
    if region is None:
        raise RsdInputError(
            "fit_region 'eval': expected a region mask (e.g. the evaluation region: crop and "
            "0 < gt <= 80 m); it uses ground truth, so it is an oracle"
        )
    return valid & region


#: Registry of fit regions by name.
FIT_REGIONS: Registry[FitRegion] = Registry("fit region")
FIT_REGIONS.register(
    "all",
    FitRegion("all", _all, False, "every pixel both teachers give a value for (the paper's Ω)"),
)
FIT_REGIONS.register(
    "uncapped",
    FitRegion(
        "uncapped",
        _uncapped,
        False,
        "all minus pixels at the metric teacher's cap (sky, far range)",
    ),
)
FIT_REGIONS.register(
    "eval", FitRegion("eval", _eval, True, "the evaluation region (uses ground truth: an oracle)")
)


def fit_region_mask(
    name: str,
    metric_depth: NDArray[np.floating],
    valid: NDArray[np.bool_],
    *,
    metric_cap: float = DEFAULT_METRIC_CAP,
    region: NDArray[np.bool_] | None = None,
) -> NDArray[np.bool_]:
    """The pixels of fit region ``name``: a subset of ``valid``, bool of shape (H, W)."""
    return FIT_REGIONS[name].select(metric_depth, valid, float(metric_cap), region)
