"""Scale-shift calibration of relative depth to metric depth: estimators × support × fit space.

Public API
----------
fit_scale_shift(x, y, *, estimator="ransac", ...) -> ScaleShift
select_support(metric_depth, valid=None, *, strategy="percentile", low=10, high=90) -> bool (H, W)
calibrate(metric_depth, relative, *, method="masked_ransac", space="depth", ...) -> CalibrationResult
pseudo_label(metric_depth, relative, *, method="masked_ransac", space="depth", ...) -> (H, W) float32
METHODS, ESTIMATORS, SUPPORTS, SPACES   registries (name → entry; unknown names list the known)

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
from rsd.calib.methods import METHODS, Method
from rsd.calib.pseudo import CalibrationResult, calibrate, pseudo_label
from rsd.calib.spaces import SPACES, FitSpace
from rsd.calib.support import SUPPORTS, SupportStrategy, percentiles, select_support

__all__ = [
    "ESTIMATORS",
    "METHODS",
    "SPACES",
    "SUPPORTS",
    "CalibrationError",
    "CalibrationFallbackWarning",
    "CalibrationResult",
    "CalibrationWarning",
    "Estimator",
    "FitConfig",
    "FitSpace",
    "Method",
    "NonFiniteInputWarning",
    "Registry",
    "ScaleShift",
    "SupportStrategy",
    "UnknownNameError",
    "calibrate",
    "fit_scale_shift",
    "percentiles",
    "pseudo_label",
    "select_support",
]
