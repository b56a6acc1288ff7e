"""Metric teacher emulator: right scale on average, smooth errors (a model fine-tuned on synthetic data).

The prediction is built in log depth ``L = ln d`` from the exact depth, step by step:

1. **Sky**: sky pixels (depth 0) get the finite depth ``sky_depth_m`` (metric models predict a
   finite far depth there), so blurs mix buildings and sky as real models do.
2. **Detail loss**: ``blur="edge-preserving"`` applies a self-guided filter to ``L`` (radius
   ``blur_radius_px``, regularisation ``blur_eps`` in (ln m)²); ``blur="gaussian"`` a Gaussian of
   std ``blur_radius_px``; ``"none"`` skips it. Pixel sizes are at 1242 px image width and scale
   with the width.
3. **Far-range compression**: ``L ← L − c·softplus(L − ln pivot)``, ``c = far_compression``,
   ``pivot = far_pivot_m``, softplus width 0.25 (ln units): depths beyond the pivot are pulled
   in (``d ≈ pivot^c · d^(1−c)`` far beyond it).
4. **Low-frequency multiplicative field**: ``L += field_sigma·F`` with ``F`` a unit-std smooth
   random field of correlation length ``field_scale_px``.
5. **Local artefacts**: ``Poisson(artefact_rate)`` Gaussian bumps per frame, radius
   ``artefact_radius_px`` (× U[0.5, 1.5]), log amplitude ``N(0, artefact_sigma)``.
6. **Global scale error**: ``L += N(scale_bias, scale_sigma)`` per frame (ln units; 0.05 ≈ 5 %).

The output is ``exp(L)`` clipped to ``[min_depth_m, max_depth_m]``, float32, every pixel finite.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from rsd._validate import RsdInputError, check_array, check_choice, check_range
from rsd.teachers._fields import guided_filter, smooth_field
from rsd.teachers.base import Kind, TeacherFrame, TeacherOutput, frame_seed_rng
from rsd.teachers.registry import register

__all__ = ["METRIC_PRESETS", "MetricTeacherEmulator", "MetricTeacherParams", "emulate_metric"]

_REFERENCE_WIDTH = 1242.0
_STREAM = 0x3E7


@dataclass(frozen=True)
class MetricTeacherParams:
    """Parameters of :func:`emulate_metric` (units in the names; ln = natural-log units).

    Attributes
    ----------
    blur : {"edge-preserving", "gaussian", "none"}
    blur_radius_px : float
        Filter radius (guided filter) or std (Gaussian), px at 1242 px width.
    blur_eps : float
        Guided-filter regularisation, (ln m)²: local log-depth variance below it is flattened.
    scale_bias, scale_sigma : float
        Mean and std of the per-frame global log-scale error (ln units).
    far_pivot_m, far_compression : float
        Depth beyond which the range is compressed, metres; compression strength in [0, 1).
    field_sigma, field_scale_px : float
        Std (ln units) and correlation length (px at 1242 px) of the low-frequency field.
    artefact_rate, artefact_radius_px, artefact_sigma : float
        Mean artefacts per frame, their radius (px at 1242 px), log-amplitude std (ln units).
    sky_depth_m : float
        Depth predicted for sky, metres.
    min_depth_m, max_depth_m : float
        Output clip, metres.
    """

    blur: Literal["edge-preserving", "gaussian", "none"] = "edge-preserving"
    blur_radius_px: float = 6.0
    blur_eps: float = 0.01
    scale_bias: float = 0.0
    scale_sigma: float = 0.1
    far_pivot_m: float = 20.0
    far_compression: float = 0.2
    field_sigma: float = 0.1
    field_scale_px: float = 120.0
    artefact_rate: float = 1.0
    artefact_radius_px: float = 25.0
    artefact_sigma: float = 0.2
    sky_depth_m: float = 80.0
    min_depth_m: float = 0.5
    max_depth_m: float = 120.0

    def __post_init__(self) -> None:
        check_choice(self.blur, ("edge-preserving", "gaussian", "none"), name="blur")
        check_range(self.far_compression, name="far_compression", low=0.0, high=1.0, high_open=True)
        for name in ("blur_radius_px", "blur_eps", "scale_sigma", "field_sigma", "artefact_rate",
                     "artefact_sigma", "field_scale_px", "artefact_radius_px"):
            check_range(getattr(self, name), name=name, low=0.0)
        for name in ("far_pivot_m", "sky_depth_m", "min_depth_m", "max_depth_m"):
            check_range(getattr(self, name), name=name, low=0.0, low_open=True)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


#: Named parameter sets. ``kitti-vkitti2`` is fitted by ``bench/fit_metric_teacher.py`` so that its
#: errors against exact depth resemble the paper's Table 2 row T_met (d1 0.773, AbsRel 0.171,
#: RMSE 4.406, RMSE log 0.199); docs/noise.md records the fit and its figures.
METRIC_PRESETS: dict[str, MetricTeacherParams] = {
    "default": MetricTeacherParams(),
    "kitti-vkitti2": MetricTeacherParams(
        blur="edge-preserving",
        blur_radius_px=8.0,
        blur_eps=0.01,
        scale_bias=0.1234,
        scale_sigma=0.0340,
        far_pivot_m=20.0,
        far_compression=0.3170,
        field_sigma=0.1426,
        field_scale_px=150.0,
        artefact_rate=2.0,
        artefact_radius_px=30.0,
        artefact_sigma=1.0082,
        sky_depth_m=80.0,
    ),
}


def _softplus(x: NDArray[np.float64], width: float) -> NDArray[np.float64]:
    return width * np.logaddexp(0.0, x / width)


def emulate_metric(
    depth: NDArray[np.floating], params: MetricTeacherParams, rng: np.random.Generator
) -> tuple[NDArray[np.float32], dict[str, Any]]:
    """The metric teacher's prediction for exact ``depth`` (see the module docstring).

    Parameters
    ----------
    depth : ndarray of shape (H, W), float, metres, 0 = sky
    params : MetricTeacherParams
    rng : numpy.random.Generator

    Returns
    -------
    prediction : ndarray of shape (H, W), float32, metres, finite and > 0 everywhere
    draws : dict
        This frame's random draws (global log scale, artefact count), JSON-ready.
    """
    d = check_array(depth, name="depth", ndim=2, dtype_kind="fiu").astype(np.float64)
    h, w = d.shape
    px = w / _REFERENCE_WIDTH
    sky = ~(d > 0)
    logd = np.log(np.where(sky, params.sky_depth_m, d))
    if params.blur == "edge-preserving" and params.blur_radius_px > 0:
        logd = guided_filter(logd, max(1, round(params.blur_radius_px * px)), params.blur_eps)
    elif params.blur == "gaussian" and params.blur_radius_px > 0:
        logd = ndimage.gaussian_filter(logd, params.blur_radius_px * px, mode="reflect")
    if params.far_compression > 0:
        logd = logd - params.far_compression * _softplus(logd - np.log(params.far_pivot_m), 0.25)
    if params.field_sigma > 0:
        logd = logd + params.field_sigma * smooth_field((h, w), params.field_scale_px * px, rng)
    n_art = int(rng.poisson(params.artefact_rate)) if params.artefact_rate > 0 else 0
    if n_art:
        rr, cc = np.mgrid[0:h, 0:w]
        for _ in range(n_art):
            r0, c0 = rng.uniform(0, h), rng.uniform(0, w)
            rad = params.artefact_radius_px * px * rng.uniform(0.5, 1.5)
            amp = rng.normal(0.0, params.artefact_sigma)
            logd = logd + amp * np.exp(-0.5 * ((rr - r0) ** 2 + (cc - c0) ** 2) / rad**2)
    log_scale = float(rng.normal(params.scale_bias, params.scale_sigma))
    logd = logd + log_scale
    pred = np.clip(np.exp(logd), params.min_depth_m, params.max_depth_m).astype(np.float32)
    return pred, {"log_scale": log_scale, "scale": float(np.exp(log_scale)), "artefacts": n_art}


class MetricTeacherEmulator:
    """Teacher ``metric-emulator``: :func:`emulate_metric` with a preset and overrides.

    Parameters
    ----------
    preset : str
        A name in :data:`METRIC_PRESETS` (``"default"``, ``"kitti-vkitti2"``).
    **overrides
        Fields of :class:`MetricTeacherParams` replacing the preset's.
    """

    name = "metric-emulator"
    #: Frame inputs the teacher reads.
    needs: tuple[str, ...] = ("depth",)
    kind: Kind = "metric"

    def __init__(self, preset: str = "default", **overrides: Any) -> None:
        check_choice(preset, METRIC_PRESETS, name="metric teacher preset")
        known = {f.name for f in fields(MetricTeacherParams)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise RsdInputError(f"metric-emulator: unknown parameter(s) {unknown}; known: {', '.join(sorted(known))}")
        self.preset = preset
        self.settings = replace(METRIC_PRESETS[preset], **overrides)

    def params(self) -> dict[str, Any]:
        return {"teacher": self.name, "preset": self.preset, **self.settings.to_dict()}

    def predict(self, frame: TeacherFrame, *, seed: int = 0) -> TeacherOutput:
        if frame.depth is None:
            raise RsdInputError(f"metric-emulator: frame {frame.name!r} has no exact depth to emulate from")
        pred, draws = emulate_metric(frame.depth, self.settings, frame_seed_rng(seed, frame.index, _STREAM))
        return TeacherOutput(pred, "metric", "depth", info={"seed": seed, "frame": frame.name, **draws})

    def predict_batch(self, frames: Sequence[TeacherFrame], *, seed: int = 0) -> list[TeacherOutput]:
        return [self.predict(f, seed=seed) for f in frames]


register("metric-emulator", MetricTeacherEmulator, description="metric teacher emulator: smooth errors, right scale on average")
