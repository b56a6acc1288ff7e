"""Scale-shift calibration of relative depth to metric depth: estimators × support × fit space.

Public API
----------
fit_scale_shift(x, y, *, estimator="ransac", ...) -> ScaleShift
select_support(metric_depth, valid=None, *, strategy="percentile", low=10, high=90) -> bool (H, W)
calibrate(metric_depth, relative, options=None, *, valid=None, region=None, **overrides)
    -> CalibrationResult            (options: CalibrationOptions; overrides: method="mse", threshold=0.05, ...)
pseudo_label(metric_depth, relative, options=None, **overrides) -> (H, W) float32
CalibrationOptions(...), CalibrationOptions.from_mapping(m, source=..., table=...)
    the frozen, validated options; the one owner of every default (rsd.calib.options)
METHODS, ESTIMATORS, SUPPORTS, SPACES, FIT_REGIONS   registries (rsd._registry.Registry: name → entry;
    unknown names list the known ones)

The batched torch engine is :mod:`rsd.calib.torch` (not imported here: ``rsd.calib`` stays torch-free).
See docs/calibration.md.
"""

from rsd.calib._registry import Registry, UnknownNameError
from rsd.calib._scale_shift import CalibrationError, ScaleShift
from rsd.calib._warnings import (
    CalibrationFallbackWarning,
    CalibrationWarning,
    NonFiniteInputWarning,
)
from rsd.calib.estimators import ESTIMATORS, Estimator, FitConfig, fit_scale_shift
from rsd.calib.methods import METHODS, Method, seed_family
from rsd.calib.options import CalibrationOptions
from rsd.calib.pseudo import CalibrationResult, FrameCalibrator, calibrate, pseudo_label
from rsd.calib.regions import DEFAULT_FIT_REGION, FIT_REGIONS, FitRegion, fit_region_mask
from rsd.calib.spaces import DEFAULT_SPACE, SPACES, FitSpace
from rsd.calib.support import SUPPORTS, SupportStrategy, percentiles, select_support

__all__ = [
    "DEFAULT_FIT_REGION",
    "DEFAULT_SPACE",
    "ESTIMATORS",
    "FIT_REGIONS",
    "METHODS",
    "SPACES",
    "SUPPORTS",
    "CalibrationError",
    "CalibrationFallbackWarning",
    "CalibrationOptions",
    "CalibrationResult",
    "CalibrationWarning",
    "Estimator",
    "FitConfig",
    "FitRegion",
    "FitSpace",
    "FrameCalibrator",
    "Method",
    "NonFiniteInputWarning",
    "Registry",
    "ScaleShift",
    "SupportStrategy",
    "UnknownNameError",
    "calibrate",
    "fit_region_mask",
    "fit_scale_shift",
    "percentiles",
    "pseudo_label",
    "seed_family",
    "select_support",
]
