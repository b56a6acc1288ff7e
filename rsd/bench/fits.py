"""One calibration fit of the pseudo-label stage and what is recorded of it: the fit itself
(:func:`calibrate_fit`, :class:`rsd.calib.FrameCalibrator`), its ``calibrations`` row with the error
against the relative teacher's true map (:func:`calibration_row`), and the calibration-scatter
sample of a preview fit (:func:`scatter_sample`)."""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from rsd.calib import FrameCalibrator

__all__ = [
    "SCATTER_METHOD",
    "SCATTER_PIXELS",
    "calibrate_fit",
    "calibration_row",
    "scatter_sample",
    "true_map",
]


def true_map(truth: Mapping[str, Any], space: str) -> tuple[float | None, float | None]:
    """The relative teacher's true ``target ≈ scale·rel + shift`` in ``space`` (None if not affine there)."""
    if truth.get("space") != space or truth.get("scale") is None:
        return None, None
    return float(truth["scale"]), float(truth["shift"])


def calibrate_fit(
    frame: FrameCalibrator,
    *,
    method: str,
    space: str,
    region: str,
    seed: int,
    calib: Mapping[str, Any],
) -> Any:
    """One fit of a frame's relative map to its metric map (``frame``: a
    :class:`~rsd.calib.FrameCalibrator`, the frame's maps and, for the ``eval`` fit region, its
    mask; the result a :class:`~rsd.calib.CalibrationResult`); its warnings are silenced, a
    fallback is recorded in the fit's row instead. ``calib`` are the suite's options."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # fallbacks are recorded in the row instead
        return frame.calibrate(method=method, space=space, fit_region=region, seed=seed, **calib)


def calibration_row(
    p: Mapping[str, Any],
    result: Any,
    truth: Mapping[str, Any],
    *,
    method: str,
    space: str,
    region: str,
) -> dict[str, Any]:
    """The ``calibrations`` row of one fit (with its error against the teacher's true map)."""
    true_scale, true_shift = true_map(truth, space)
    scale_error = None
    if true_scale and result.scale is not None:
        scale_error = result.scale / true_scale - 1.0
    return {
        "frame_id": p["frame_id"], "method": method, "space": space,
        "fit_region": "-" if method == "baseline" else region,
        "outlier_model": p["outlier_model"], "outlier_rate": p["outlier_rate"],
        "status": "fallback" if result.fallback else "ok",
        "scale": result.scale, "shift": result.shift,
        "true_scale": true_scale, "true_shift": true_shift, "scale_error": scale_error,
        "inlier_fraction": result.inlier_fraction, "n_support": result.n_support,
        "n_invalidated": result.n_invalidated,
        "calib_ms": 1000.0 * result.timings.get("total", 0.0), "error": result.reason,
    }  # fmt: skip


#: The method whose preview fits get a calibration-scatter artifact (the paper's headline).
SCATTER_METHOD = "masked_ransac"
#: At most this many pixels in a scatter artifact.
SCATTER_PIXELS = 5000


def scatter_sample(
    metric: NDArray[np.float32],
    relative: NDArray[np.float32],
    result: Any,
    truth: Mapping[str, Any],
    *,
    seed: int,
) -> dict[str, Any]:
    """The arrays of a ``scatter:<method>:<space>`` artifact: one fit's points in its fit space.

    A uniform subsample (at most :data:`SCATTER_PIXELS`, seeded) of the pixels with a finite
    relative value and a finite metric depth > 0: ``metric`` (the metric teacher in the fit
    space's unit, m or 1/m), ``relative`` (no unit), ``support`` (the fit used the pixel) and
    ``inlier`` (a support pixel with ``|metric - (s·relative + t)| <= threshold``, the definition
    of the row's ``inlier_fraction``); the fitted ``scale``, ``shift`` (the ``calibrations`` row;
    NaN on fallback), the teacher's ``true_scale``, ``true_shift`` (NaN where it is not affine
    in this space), ``threshold``, ``n_valid`` (pixels sampled from), ``space`` and ``unit``.
    """
    from rsd.calib.spaces import SPACES

    fit_space = SPACES[result.space]
    with np.errstate(invalid="ignore", divide="ignore"):
        valid = np.isfinite(relative) & np.isfinite(metric) & (metric > 0)
    index = np.flatnonzero(valid)
    if index.size > SCATTER_PIXELS:
        index = np.sort(np.random.default_rng(seed).choice(index, SCATTER_PIXELS, replace=False))
    rel = relative.ravel()[index].astype(np.float64)
    target = fit_space.to_target(metric.ravel()[index].astype(np.float64))
    support = (
        result.support.ravel()[index] if result.support is not None else np.zeros(index.size, bool)
    )
    nan = float("nan")
    scale = nan if result.scale is None else float(result.scale)
    shift = nan if result.shift is None else float(result.shift)
    threshold = nan if result.threshold is None else float(result.threshold)
    inlier = support & (np.abs(target - (scale * rel + shift)) <= threshold)
    true_scale, true_shift = true_map(truth, result.space)
    return {
        "metric": target.astype(np.float32), "relative": rel.astype(np.float32),
        "support": support.astype(bool), "inlier": inlier.astype(bool),
        "scale": np.float64(scale), "shift": np.float64(shift),
        "true_scale": np.float64(nan if true_scale is None else true_scale),
        "true_shift": np.float64(nan if true_shift is None else true_shift),
        "threshold": np.float64(threshold), "n_valid": np.int64(np.count_nonzero(valid)),
        "space": np.str_(result.space), "unit": np.str_(fit_space.unit),
    }  # fmt: skip
